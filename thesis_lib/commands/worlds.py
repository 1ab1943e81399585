"""``thesis worlds``: every chapter 7 and 9 claim judged in the physical and the model world
(issue 18), from the pipeline's outputs of both, to ``data/derived/worlds/``."""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "worlds", "the chapter 7 and 9 claims' verdicts in the physical world "
                  "and in the model world (same rooms, starts and seeds), as a table",
                  "thesis worlds --out data/derived/worlds")
    p.add_argument("--out", required=True, metavar="DIR")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib.experiments import worlds
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    df = worlds.compare()
    summary = worlds.write(df, args.out)
    if args.json:
        print_json({k: summary[k] for k in ("claims", "same", "changed", "holds")})
    elif not args.quiet:
        print(f"{summary['claims']} claims: {summary['same']} with the same verdict in both "
              f"worlds; holds {summary['holds']['physical']} physical, "
              f"{summary['holds']['model']} model; changed: "
              f"{', '.join(summary['changed']) or 'none'}")
    return 0
