"""``thesis ch9 grid --runs DIR --out DIR [--counts ...] [--rooms ...] [--runs-per-room N]``;
``thesis ch9 baselines --runs DIR --out CSV``;
``thesis ch9 localise --runs DIR --out DIR [--counts ...] [--rooms ...] [--runs-per-room N]``.

Chapter 9's evaluation (figures 9.12-9.14): both mappers on identical localised runs,
scored after n scans, and the decimation experiment; see :mod:`thesis_lib.experiments.ch9`.
"""

from __future__ import annotations

from dataclasses import replace

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "ch9", "chapter 9's experiments (the Bayesian mapper against Lee and "
                  "Recce's)", "thesis ch9 grid --runs data/derived/localised --out "
                  "data/derived/ch9")
    s = p.add_subparsers(dest="ch9_command", metavar="SUBCOMMAND")
    g = subparser(s, "grid", "map quality of both methods after n scans of every run "
                  "(figure 9.13), the decimation experiment (figure 9.14) and the figure 9.12 "
                  "maps, as tidy CSVs and map files",
                  "thesis ch9 grid --runs data/derived/localised --out data/derived/ch9 "
                  "--rooms empty walls --runs-per-room 3 --counts 1 5 10 40 100")
    g.add_argument("--runs", required=True, metavar="DIR",
                   help="localised runs, DIR/ROOM/run-NN.jsonl")
    g.add_argument("--out", required=True, metavar="DIR", help="output folder")
    g.add_argument("--counts", nargs="+", metavar="N", default=None,
                   help="scan counts the Bayesian maps are built at (default a subset: 1-10, "
                        "12, 15, 20, 25, 30, 40, 50, 60, ..., 100; also 'default'), or 'all' "
                        "(about 5x slower); the run's last scan is always added; Lee and "
                        "Recce's map is scored after every scan")
    g.add_argument("--rooms", nargs="+", metavar="ROOM", default=None,
                   help="rooms (default: empty walls columns)")
    g.add_argument("--runs-per-room", type=int, default=None, metavar="N",
                   help="the first N runs of each room (default 10)")
    g.add_argument("--decimate", nargs="+", type=int, default=None, metavar="N",
                   help="n of the decimation experiment, new method (default 1 2 8)")
    g.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default 2)")
    g.add_argument("--timing", default=None, metavar="CSV",
                   help="also write per-map mapping times here (not byte-reproducible)")
    g.add_argument("--model", default=None, metavar="MODEL",
                   help="sensor model file (default data/derived/sensor_model.json if it "
                        "exists, else the thesis's values)")
    add_common(g)
    g.set_defaults(func=_grid)
    b = subparser(s, "baselines", "Lee and Recce's map quality and features at n = 1 and n = 2 "
                  "(figure 9.14) for several maximum circle-test baselines (9.5.3): a "
                  "sensitivity table", "thesis ch9 baselines --runs data/derived/localised "
                  "--out baselines.csv --runs-per-room 10")
    b.add_argument("--runs", required=True, metavar="DIR",
                   help="localised runs, DIR/ROOM/run-NN.jsonl")
    b.add_argument("--out", required=True, metavar="CSV", help="the table to write")
    b.add_argument("--room", default="empty", metavar="ROOM",
                   help="the decimation room (default empty, figure 9.14)")
    b.add_argument("--runs-per-room", type=int, default=10, metavar="N",
                   help="the first N runs (default 10)")
    b.add_argument("--max-baselines", nargs="+", type=float, default=None, metavar="M",
                   help="maxima (m) to try (default 0.6 0.65 0.7 0.8 1.0 inf)")
    add_common(b)
    b.set_defaults(func=_baselines)
    lo = subparser(s, "localise", "beyond the thesis (9.7.1): odometry, the EKF, joint "
                   "estimation of poses and map, and true poses, each mapped by both methods: "
                   "map quality, wall accuracy within 5 cm and pose error",
                   "thesis ch9 localise --runs data/derived/localised --out "
                   "data/derived/ch9_localise --runs-per-room 2 --counts 20 60")
    lo.add_argument("--runs", required=True, metavar="DIR",
                    help="localised runs (EKF pose, odometry and true_pose), "
                         "DIR/ROOM/run-NN.jsonl")
    lo.add_argument("--out", required=True, metavar="DIR", help="output folder")
    lo.add_argument("--counts", nargs="+", metavar="N", default=None,
                    help="scan counts (default 20 40 60 100; the claims use 60)")
    lo.add_argument("--rooms", nargs="+", metavar="ROOM", default=None,
                    help="rooms (default: empty walls columns)")
    lo.add_argument("--runs-per-room", type=int, default=None, metavar="N",
                    help="the first N runs of each room (default 10)")
    lo.add_argument("--timing", default=None, metavar="CSV",
                    help="also write the joint estimate's times here (not byte-reproducible)")
    lo.add_argument("--model", default=None, metavar="MODEL",
                    help="sensor model file (default data/derived/sensor_model.json if it "
                         "exists, else the thesis's values)")
    add_common(lo)
    lo.set_defaults(func=_localise)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def parse_counts(values: list[str] | None, max_count: int = 100) -> tuple[int, ...] | None:
    """``--counts`` values: integers (space- or comma-separated), ``all`` (1..max_count) or
    ``default`` (the experiment's subset, :data:`~thesis_lib.experiments.ch9.DEFAULT_COUNTS`)."""
    if values is None or [v.lower() for v in values] == ["default"]:
        return None
    if [v.lower() for v in values] == ["all"]:
        return tuple(range(1, max_count + 1))
    out = []
    for v in values:
        for part in v.split(","):
            if not part:
                continue
            try:
                n = int(part)
            except ValueError:
                raise UsageError(f"not an integer: {part!r}", field="--counts") from None
            if n < 1:
                raise UsageError("scan counts must be at least 1", field="--counts")
            out.append(n)
    if not out:
        raise UsageError("no scan counts given", field="--counts")
    return tuple(sorted(set(out)))


def _grid(args) -> int:
    from thesis_lib.experiments import ch9
    from thesis_lib.experiments.runs import summary_line
    from thesis_lib.outputs import check_dir, check_file

    check_dir(args.out)
    check_file(args.timing, "--timing")
    params = ch9.Ch9Params()
    changes = {}
    counts = parse_counts(args.counts)
    if counts is not None:
        changes["bayes_counts"] = counts
    if args.rooms is not None:
        changes["rooms"] = tuple(dict.fromkeys(args.rooms))
    if args.runs_per_room is not None:
        changes["runs_per_room"] = args.runs_per_room
    if args.decimate is not None:
        if min(args.decimate) < 1:
            raise UsageError("must be at least 1", field="--decimate")
        changes["bayes_every"] = tuple(sorted(set(args.decimate) | {1}))
    if args.jobs is not None:
        if args.jobs < 1:
            raise UsageError("must be at least 1", field="--jobs")
        changes["jobs"] = args.jobs
    params = replace(params, **changes)
    summary = ch9.run_grid(args.runs, args.out, params, model_path=args.model,
                           timing_path=args.timing,
                           progress=progress_enabled(args))
    if args.json:
        print_json({"out": str(args.out), "rows": summary["rows"], "runs": len(summary["runs"]),
                    "maps": len(summary["maps"]), "seconds": summary["seconds"]})
    elif not args.quiet:
        print(summary_line("ch9 grid", [f"{len(summary['runs'])} runs",
                                        f"{summary['rows']['quality']} quality rows",
                                        f"{summary['rows']['decimation']} decimation rows",
                                        f"{len(summary['maps'])} maps"],
                           summary["seconds"], args.out))
    return 0


def _baselines(args) -> int:
    from thesis_lib.experiments import ch9_checks
    from thesis_lib.outputs import check_file

    check_file(args.out, "--out")
    if args.runs_per_room < 1:
        raise UsageError("must be at least 1", field="--runs-per-room")
    kw = {}
    if args.max_baselines is not None:
        if min(args.max_baselines) <= 0:
            raise UsageError("maxima must be positive", field="--max-baselines")
        kw["baselines"] = tuple(args.max_baselines)
    table = ch9_checks.run_baselines(args.runs, args.out, room=args.room,
                                     runs_per_room=args.runs_per_room, **kw)
    if args.json:
        print_json({"out": str(args.out), "rows": table})
    elif not args.quiet:
        for r in table:
            print(f"max {r['max_baseline']:g} m, n = {r['every']}: quality {r['quality']:.3f}, "
                  f"{r['features']:.1f} features")
    return 0


def _localise(args) -> int:
    from thesis_lib.experiments import ch9_localise
    from thesis_lib.experiments.runs import summary_line
    from thesis_lib.outputs import check_dir, check_file

    check_dir(args.out)
    check_file(args.timing, "--timing")
    changes = {}
    counts = parse_counts(args.counts)
    if counts is not None:
        changes["counts"] = counts
    if args.rooms is not None:
        changes["rooms"] = tuple(dict.fromkeys(args.rooms))
    if args.runs_per_room is not None:
        if args.runs_per_room < 1:
            raise UsageError("must be at least 1", field="--runs-per-room")
        changes["runs_per_room"] = args.runs_per_room
    params = replace(ch9_localise.LocaliseExperimentParams(), **changes)
    summary = ch9_localise.run_localise(args.runs, args.out, params, model_path=args.model,
                                        timing_path=args.timing,
                                        progress=progress_enabled(args))
    if args.json:
        print_json({"out": str(args.out), "rows": summary["rows"],
                    "runs": len(summary["runs"]), "seconds": summary["seconds"]})
    elif not args.quiet:
        print(summary_line("ch9 localise", [f"{len(summary['runs'])} runs",
                                            f"{summary['rows']} rows"],
                           summary["seconds"], args.out))
    return 0
