"""``thesis map METHOD TRACE --out MAP [--scans N] [--every N] [--model MODEL] [--json]``.

Each method is built through :mod:`thesis_lib.mapping.registry` (the one dispatch); scans
are placed at their ``pose`` (a localised trace) or at their ``odometry`` where ``pose`` is
null.

The grid mappers and Lee and Recce's read the trace as a stream, one scan at a time, so a
trace of any length is mapped in memory bounded by the map (issue 21 item 6); the
certainty grids read it twice, first the poses alone to lay out their grid. The chapter 9
mapper needs every reading at once and reads the whole trace.

``thesis map bayes TRACE --localise [--poses-out EST.jsonl]`` estimates every scan's pose
together with the map (:mod:`thesis_lib.mapping.bayes.localise`, beyond the thesis: 9.7.1);
``--poses-out`` writes the trace again with each used scan's ``pose`` set to the estimate.
"""

from __future__ import annotations

import time

from thesis_lib.cli import add_common, print_json, subparser
from thesis_lib.errors import UsageError
from thesis_lib.mapping import METHODS


def register(sub) -> None:
    p = subparser(sub, "map", "build a map from a trace with one of the mapping methods",
                  "thesis map bayes data/derived/localised/walls/run-00.jsonl --out map.json "
                  "--scans 40")
    p.add_argument("method", choices=METHODS, metavar="METHOD",
                   help=f"one of {', '.join(METHODS)}")
    p.add_argument("trace", metavar="TRACE")
    p.add_argument("--out", required=True, metavar="MAP")
    p.add_argument("--scans", type=int, default=None, metavar="N",
                   help="use the first N scans (default all)")
    p.add_argument("--every", type=int, default=1, metavar="N",
                   help="keep every N-th scan (decimation, 9.5.3); default 1")
    p.add_argument("--model", default=None, metavar="MODEL",
                   help="sensor model file (default data/derived/sensor_model.json if it "
                        "exists, else the thesis's values)")
    p.add_argument("--localise", action="store_true",
                   help="bayes only: estimate each scan's pose together with the map "
                        "(section 9.7.1), from odometry or the trace's pose")
    p.add_argument("--poses-out", default=None, metavar="EST.jsonl",
                   help="with --localise: write the trace again with each used scan's pose "
                        "set to the estimate (the other scans' pose null)")
    add_common(p)
    p.set_defaults(func=_run)


def iter_selected(scans, n: int | None, every: int):
    """The first ``n`` scans of a run (all when ``n`` is None), then every ``every``-th of
    them (9.5.3), lazily from any iterable of scans."""
    for k, sc in enumerate(scans):
        if n is not None and k >= n:
            return
        if k % every == 0:
            yield sc


def select_scans(scans, n: int | None, every: int) -> list:
    """:func:`iter_selected` as a list."""
    return list(iter_selected(scans, n, every))


def stream(method: str, path, n: int | None, every: int):
    """``method``'s map (not ``bayes``) of the scans of the trace at ``path`` that
    :func:`select_scans` keeps, fed one at a time as :func:`thesis_lib.trace.iter_scans`
    reads them: the same map as :func:`build` of the whole trace's selection, in memory
    bounded by the map (the certainty grids also hold the kept scans' poses, 24 bytes
    each). Returns ``(SonarMap, seconds, scans)``, the seconds those of the mapper alone."""
    from array import array

    import numpy as np

    from thesis_lib import trace
    from thesis_lib.mapping import registry

    def kept():
        return iter_selected(trace.iter_scans(path), n, every)

    poses = None
    if method in ("limcho", "elfes"):  # the grid is laid round every pose of the run
        flat = array("d")  # 24 bytes a pose, no object per scan
        for sc in kept():
            flat.extend(float(v) for v in sc.best_pose)
        poses = np.frombuffer(flat, dtype=float).reshape(-1, 3)
        if not len(poses):
            return (*build(method, []), 0)
    mapper = registry.incremental(method, poses)
    seconds, count = 0.0, 0
    for sc in kept():
        t0 = time.perf_counter()
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
        seconds += time.perf_counter() - t0
        count += 1
    if count == 0:
        return (*build(method, []), 0)
    t0 = time.perf_counter()
    result = mapper.to_map()
    return result, seconds + time.perf_counter() - t0, count


def build(method: str, scans: list, model=None):
    """``method``'s map of ``scans`` (:func:`thesis_lib.mapping.registry.build_map`);
    returns ``(SonarMap, seconds)``."""
    from thesis_lib.mapping import registry

    registry.module(method)  # import the method's module before the clock starts
    t0 = time.perf_counter()
    result = registry.build_map(method, scans, model)
    return result, time.perf_counter() - t0


def write_poses(src, out, scans, poses, extra: dict | None = None) -> None:
    """Write trace ``src`` again to ``out`` with the ``pose`` of each of ``scans`` (read
    from ``src``) set to the matching row of ``poses`` (N, 3) and every other scan's
    ``pose`` null; the header gains ``localised`` (``extra``). Written to a temporary file
    and moved into place, so a failure leaves no half trace."""
    from thesis_lib import SOFTWARE, trace

    by_line = {sc.line: p for sc, p in zip(scans, poses, strict=True)}
    trace.write_with_poses(src, out, by_line, {"method": "bayes-joint", "software": SOFTWARE,
                                               "scans": len(scans), **(extra or {})})


def _run(args) -> int:
    from pathlib import Path

    from thesis_lib import trace
    if args.scans is not None and args.scans < 0:
        raise UsageError("must not be negative", field="--scans")
    if args.every < 1:
        raise UsageError("must be at least 1", field="--every")
    if args.localise and args.method != "bayes":
        raise UsageError(f"only the bayes method localises, not {args.method}",
                         field="--localise")
    if args.poses_out is not None and not args.localise:
        raise UsageError("needs --localise", field="--poses-out")
    from thesis_lib.outputs import check_file
    from thesis_lib.sonar.model import load_default_model

    check_file(args.out)
    if args.poses_out is not None:
        check_file(args.poses_out, "--poses-out")
        if Path(args.poses_out).resolve() in (Path(args.out).resolve(),
                                              Path(args.trace).resolve()):
            raise UsageError("must differ from TRACE and --out", field="--poses-out")
    model = load_default_model(args.model)
    if args.method != "bayes":
        result, seconds, used = stream(args.method, args.trace, args.scans, args.every)
        return _finish(args, result, seconds, used)
    tr = trace.read_trace(args.trace)
    scans = select_scans(tr.scans, args.scans, args.every)
    if args.localise:
        from thesis_lib.mapping.bayes import localise

        t0 = time.perf_counter()
        est = localise.localise(scans, model=model)
        seconds = time.perf_counter() - t0
        result = est.sonar_map
        if args.poses_out is not None:
            write_poses(args.trace, args.poses_out, scans, est.poses,
                        {"maps_built": est.maps_built,
                         "sonar_weight": result.extra["bayes"]["localised"]["sonar_weight"]})
    else:
        result, seconds = build(args.method, scans, model)
    return _finish(args, result, seconds, len(scans))


def _finish(args, result, seconds: float, used: int) -> int:
    """Write the map and say what was made."""
    result.save(args.out)
    if args.json:
        print_json({"features": len(result.features), "seconds": round(seconds, 6)})
    elif not args.quiet:
        print(f"{args.method}: {len(result.features)} features from {used} scans "
              f"in {seconds:.3f} s -> {args.out}")
    return 0
