"""``thesis localise TRACE --out TRACE2``: Lee and Recce's localisation (4.5.5) over a trace.

Every record is written again in order; each scan's ``pose`` is filled with the EKF's
estimate; the header gains ``"localised": {"method": "ekf", ...}``. With a directory
as TRACE, every ``ROOM/run-NN.jsonl`` under it is localised into the same layout under
``--out`` (the pipeline's ``data/raw/runs`` -> ``data/derived/localised`` stage).
"""

from __future__ import annotations

from pathlib import Path

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import InputError


def register(sub) -> None:
    p = subparser(sub, "localise",
                  "run Lee and Recce's EKF localisation (4.5.5) over a trace and write it "
                  "again with each scan's pose filled in",
                  "thesis localise data/raw/runs/walls/run-00.jsonl "
                  "--out data/derived/localised/walls/run-00.jsonl")
    p.add_argument("trace", metavar="TRACE",
                   help="a trace, or a directory of ROOM/*.jsonl traces")
    p.add_argument("--out", required=True, metavar="TRACE2",
                   help="the localised trace (a directory when TRACE is one)")
    add_common(p)
    p.set_defaults(func=_run)


class _PosesByLine:
    """Each localised scan's pose by its line number, packed (32 bytes a scan) for
    :func:`~thesis_lib.trace.write_with_poses`."""

    def __init__(self):
        from array import array

        self.lines, self.poses = array("q"), array("d")

    def add(self, line: int, pose) -> None:
        self.lines.append(line)
        self.poses.extend(pose)

    def get(self, line: int):
        from bisect import bisect_left

        k = bisect_left(self.lines, line)
        if k == len(self.lines) or self.lines[k] != line:
            return None
        return self.poses[3 * k:3 * k + 3].tolist()


def localise_trace(src: str | Path, out: str | Path) -> dict:
    """Localise one trace file into ``out``; returns a summary (errors vs ``true_pose``).

    The scans are streamed (:func:`~thesis_lib.trace.iter_scans`) through the EKF
    (:class:`~thesis_lib.mapping.ekf.Localiser`), which keeps its map; of each scan only
    its line, its pose estimate and, for the summary, its errors are kept, so the memory
    is set by the map, not by the trace's length (issue 21, item 6)."""
    from array import array

    import numpy as np

    from thesis_lib import SOFTWARE, trace
    from thesis_lib.mapping.ekf import Localiser, pose_errors

    loc = Localiser()
    poses = _PosesByLine()
    errors = {k: array("d") for k in ("pe", "he", "po", "ho")}
    n = used = 0
    truth = True  # every scan has a true pose
    for sc in trace.iter_scans(src):
        x, _, note = loc.step(sc.odometry, sc.angles, sc.ranges)
        poses.add(sc.line, x)
        n += 1
        used += note.used
        truth = truth and sc.true_pose is not None
        if truth:
            for (pos, head), key in ((pose_errors(x, sc.true_pose), "e"),
                                     (pose_errors(sc.odometry, sc.true_pose), "o")):
                errors["p" + key].append(pos[0])
                errors["h" + key].append(head[0])
    trace.write_with_poses(src, out, poses, {"method": "ekf", "software": SOFTWARE,
                                             "features": len(loc.mapper.features)})
    summary = {"trace": str(out), "scans": n, "features": len(loc.mapper.features),
               "readings_used": int(used)}
    if n and truth:
        rms = {k: float(np.sqrt(np.mean(np.square(np.frombuffer(v))))) for k, v in
               errors.items()}
        summary |= {"position_rms_odometry": rms["po"], "position_rms_ekf": rms["pe"],
                    "heading_rms_odometry": rms["ho"], "heading_rms_ekf": rms["he"]}
    return summary


def _run(args) -> int:
    from thesis_lib.outputs import check_dir, check_file

    src = Path(args.trace)
    (check_dir if src.is_dir() else check_file)(args.out)
    if src.is_dir():
        files = sorted(src.glob("*/*.jsonl"))
        if not files:
            raise InputError("no ROOM/*.jsonl traces in this directory", path=src)
        pairs = [(f, Path(args.out) / f.relative_to(src)) for f in files]
    else:
        pairs = [(src, Path(args.out))]
    bar = None
    if progress_enabled(args) and len(pairs) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(pairs), unit="trace", file=__import__("sys").stderr)
    summaries = []
    for f, out in pairs:
        out.parent.mkdir(parents=True, exist_ok=True)
        summaries.append(localise_trace(f, out))
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    if args.json:
        print_json(summaries[0] if len(summaries) == 1 and not src.is_dir()
                   else {"traces": summaries})
    elif not args.quiet:
        for s in summaries:
            line = f"{s['trace']}: {s['scans']} scans, {s['features']} features"
            if "position_rms_ekf" in s:
                line += (f"; position RMS error odometry {s['position_rms_odometry']:.3f} m, "
                         f"EKF {s['position_rms_ekf']:.3f} m")
            print(line)
    return 0
