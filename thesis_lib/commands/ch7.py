"""``thesis ch7 compare --runs DIR --env ENV --out DIR [--poses P] [--sensitivity P] [--json]``.

Chapter 7's comparison (section 7.4): every mapping method over every run of a folder,
scored after each time step; see :mod:`thesis_lib.experiments.ch7`.
"""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "ch7", "chapter 7's experiments (the grid-mapping comparison, 7.4)",
                  "thesis ch7 compare --runs data/raw/runs/mixed --env mixed "
                  "--out data/derived/ch7")
    s = p.add_subparsers(dest="ch7_command", metavar="SUBCOMMAND")
    c = subparser(s, "compare", "map every run with the five methods (neural, limcho, elfes, "
                  "leerecce, bayes) and score the map after each step: quality, spurious "
                  "obstacles, wall position, coherence and collinearity, wall coverage",
                  "thesis ch7 compare --runs data/raw/runs/mixed --env mixed "
                  "--out data/derived/ch7")
    c.add_argument("--runs", required=True, metavar="DIR",
                   help="folder of traces (*.jsonl), one per run, read in name order")
    c.add_argument("--env", required=True, metavar="ENV",
                   help="the room the runs were made in: bundled name or file")
    c.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: quality.csv, walls.csv, timing.csv, maps/, "
                        "sensitivity/, summary.json")
    c.add_argument("--steps-every", type=int, default=1, metavar="K",
                   help="score the incremental mappers after every K-th step (default 1)")
    c.add_argument("--rebuild-every", type=int, default=5, metavar="K",
                   help="rebuild chapter 9's mapper (no incremental form) every K steps "
                        "(default 5)")
    c.add_argument("--snapshots", type=int, nargs="+", default=[10, 30], metavar="N",
                   help="steps after which the first run's maps are kept for figure 7.5 "
                        "(default 10 30)")
    c.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help="a subset of neural limcho elfes leerecce bayes (default all)")
    c.add_argument("--poses", choices=("ekf", "best", "true"), default="ekf",
                   help="the poses every mapper places the scans at: Lee and Recce's EKF "
                        "localisation (4.5.5) run over each trace (ekf, default, as chapter "
                        "9's stages), the trace's pose or else odometry as `thesis map` "
                        "does (best), or the simulator's true pose (true)")
    c.add_argument("--sensitivity", choices=("ekf", "best", "true", "none"), default="true",
                   help="run figure 7.5's three methods again on these poses and write "
                        "them beside, under sensitivity/ (default true; none to skip)")
    c.add_argument("--model", default=None, metavar="MODEL",
                   help="sensor model for chapter 9's mapper (default "
                        "data/derived/sensor_model.json if it exists, else the thesis's)")
    c.add_argument("--jobs", type=int, default=2, metavar="N",
                   help="processes to share the runs among (default 2)")
    c.add_argument("--timing", action="store_true",
                   help="also write timing.csv, the mapping seconds (not reproducible)")
    add_common(c)
    c.set_defaults(func=_compare)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _compare(args) -> int:
    from thesis_lib.experiments import ch7
    from thesis_lib.experiments.runs import summary_line
    from thesis_lib.outputs import check_dir

    check_dir(args.out)

    if args.jobs < 1:
        raise UsageError("must be at least 1", field="--jobs")
    if args.steps_every < 1:
        raise UsageError("must be at least 1", field="--steps-every")
    if args.rebuild_every < 1:
        raise UsageError("must be at least 1", field="--rebuild-every")
    if any(n < 1 for n in args.snapshots):
        raise UsageError("must be at least 1", field="--snapshots")
    kw = {}
    if args.methods:
        kw["methods"] = tuple(dict.fromkeys(args.methods))
    params = ch7.CompareParams(steps_every=args.steps_every, rebuild_every=args.rebuild_every,
                               snapshots=tuple(sorted(set(args.snapshots))),
                               poses=args.poses,
                               sensitivity=None if args.sensitivity == "none"
                               else args.sensitivity, **kw)
    summary = ch7.compare(args.runs, args.env, args.out, params, model_path=args.model,
                          jobs=args.jobs, progress=progress_enabled(args),
                          timing=args.timing)
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(summary_line("ch7 compare", [
            f"{len(summary['runs'])} runs x {len(summary['methods'])} methods",
            f"{summary['rows']} scored maps"], summary["seconds"], args.out))
    return 0
