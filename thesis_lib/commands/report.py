"""``thesis report``: build reports/README.md and reports/index.html from the claims, and
the files DVC shows: reports/curves/*.csv (``dvc plots``) and reports/headline/*.json
(``dvc metrics``)."""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "report", "build the reproduction scorecard (reports/README.md and "
                  "reports/index.html) from reports/metrics/*.json",
                  "thesis report --headline figures/ch9/fig9_13.png")
    p.add_argument("--out-dir", default=None, help="default reports/")
    p.add_argument("--headline", action="append", default=[], metavar="FIGURE",
                   help="a figure (path relative to reports/) to show at the top; repeatable")
    p.add_argument("--update-readme", action="store_true",
                   help="also rewrite the results block of the project README")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib import report
    from thesis_lib.outputs import check_dir

    check_dir(args.out_dir, "--out-dir")
    summary = report.build(args.out_dir, headline=args.headline)
    dvc = report.write_dvc_files(args.out_dir)
    summary.update({"curves": len(dvc["curves"]), "headline_files": len(dvc["headline"])})
    if args.update_readme:
        summary["readme_changed"] = report.update_readme()
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(", ".join(f"{k}: {v}" for k, v in summary.items()))
    return 0
