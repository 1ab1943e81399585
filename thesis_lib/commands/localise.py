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


def localise_trace(src: str | Path, out: str | Path) -> dict:
    """Localise one trace file into ``out``; returns a summary (errors vs ``true_pose``)."""
    import numpy as np

    from thesis_lib import SOFTWARE, trace
    from thesis_lib.mapping.ekf import localise, pose_errors

    tr = trace.read_trace(src)
    result = localise(tr.scans)
    poses = {sc.line: pose for sc, pose in zip(tr.scans, result.poses, strict=True)}
    trace.write_with_poses(src, out, poses, {"method": "ekf", "software": SOFTWARE,
                                             "features": len(result.mapper.features)})
    summary = {"trace": str(out), "scans": len(tr.scans),
               "features": len(result.mapper.features),
               "readings_used": int(sum(c.used for c in result.corrections))}
    truth = [sc.true_pose for sc in tr.scans]
    if tr.scans and all(t is not None for t in truth):
        odo = np.array([sc.odometry for sc in tr.scans])
        pe, he = pose_errors(result.poses, truth)
        po, ho = pose_errors(odo, truth)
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
