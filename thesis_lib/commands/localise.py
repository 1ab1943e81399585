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
    its line, its pose estimate and, for the summary, its odometry and true pose are kept
    (80 bytes), so the memory is set by the map, not by the trace's length (issue 21,
    item 6)."""
    from array import array

    import numpy as np

    from thesis_lib import SOFTWARE, trace
    from thesis_lib.mapping.ekf import Localiser, pose_errors

    loc = Localiser()
    poses = _PosesByLine()
    odo, truth = array("d"), array("d")  # truth: None once a scan has no true pose
    used = 0
    for sc in trace.iter_scans(src):
        x, _, note = loc.step(sc.odometry, sc.angles, sc.ranges)
        poses.add(sc.line, x)
        used += note.used
        if truth is not None and sc.true_pose is None:
            truth = None
        elif truth is not None:
            odo.extend(sc.odometry)
            truth.extend(sc.true_pose)
    trace.write_with_poses(src, out, poses, {"method": "ekf", "software": SOFTWARE,
                                             "features": len(loc.mapper.features)})
    n = len(poses.lines)
    summary = {"trace": str(out), "scans": n, "features": len(loc.mapper.features),
               "readings_used": int(used)}
    if n and truth is not None:
        def rows(v):
            return np.frombuffer(v).reshape(-1, 3)

        pe, he = pose_errors(rows(poses.poses), rows(truth))
        po, ho = pose_errors(rows(odo), rows(truth))
        summary |= {"position_rms_odometry": float(np.sqrt(np.mean(po ** 2))),
                    "position_rms_ekf": float(np.sqrt(np.mean(pe ** 2))),
                    "heading_rms_odometry": float(np.sqrt(np.mean(ho ** 2))),
                    "heading_rms_ekf": float(np.sqrt(np.mean(he ** 2)))}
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
