"""``thesis notebook run NAME [-p KEY VALUE ...]``: execute a chapter notebook into reports/.

This is the one way the committed copies are written: it passes the notebook its committed
figure and metrics paths (:data:`thesis_lib.notebooks_run.PIPELINE_OUTPUTS`); ``-p``
overrides them."""

from __future__ import annotations

import json

from thesis_lib.cli import add_common, print_json, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "notebook", "run the chapter notebooks",
                  "thesis notebook run 01_ch8_sensor_model -p subsample 5")
    s = p.add_subparsers(dest="notebook_command", metavar="SUBCOMMAND")
    r = subparser(s, "run", "execute notebooks/NAME.ipynb with papermill; write the executed "
                  "copy and HTML (inputs hidden) to reports/notebooks/",
                  "thesis notebook run 03_ch9_bayesian_mapping -p runs 2")
    r.add_argument("name", metavar="NAME", help="notebook name without .ipynb")
    r.add_argument("-p", "--parameter", nargs=2, action="append", default=[],
                   metavar=("KEY", "VALUE"), help="a papermill parameter (JSON value)")
    r.add_argument("--out-dir", default=None, help="default reports/notebooks")
    r.add_argument("--no-html", action="store_true")
    add_common(r)
    r.set_defaults(func=_run)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _run(args) -> int:
    from thesis_lib import paths
    from thesis_lib.notebooks_run import pipeline_parameters, run_notebook
    from thesis_lib.outputs import check_dir

    if not (paths.NOTEBOOKS / f"{args.name}.ipynb").exists():
        raise UsageError(f"no notebook notebooks/{args.name}.ipynb", field="NAME")
    check_dir(args.out_dir, "--out-dir")
    params = {}
    for key, value in args.parameter:
        try:
            params[key] = json.loads(value)
        except json.JSONDecodeError:
            params[key] = value
    # the pipeline's run: figures and metrics go to their committed places in reports/
    # (a notebook opened by hand writes to the scratch folder instead)
    out = run_notebook(args.name, pipeline_parameters(args.name, params),
                       out_dir=args.out_dir, html=not args.no_html)
    if args.json:
        print_json({"executed": str(out)})
    elif not args.quiet:
        print(f"executed {args.name} -> {out}")
    return 0
