"""``thesis fit-sensor DIR --out MODEL [--json]``: chapter 8's models from a calibration."""

from __future__ import annotations

import sys

from thesis_lib import paths
from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "fit-sensor", "fit the chapter 8 sonar models (rough walls, specular "
                  "walls, sharp edges; 8.3-8.4) to a calibration directory and write a "
                  "sensor model file with 95 percent intervals",
                  "thesis fit-sensor data/raw/calibration --out data/derived/sensor_model.json")
    p.add_argument("dir", metavar="DIR", help="a calibration directory (environment files "
                   "and traces with true_pose, docs/cli.md)")
    p.add_argument("--out", required=True, metavar="MODEL", help="the sensor model file")
    p.add_argument("--partial", action="store_true",
                   help="keep the thesis's values for a reflector type with no usable data "
                        "(recorded under fit.not_fitted) instead of failing")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib.outputs import check_file
    from thesis_lib.sonar.fit import fit_sensor

    check_file(args.out)

    result = fit_sensor(args.dir, partial=args.partial)
    model = result.model
    model.save(args.out)
    for w in result.warnings:
        print(f"thesis: warning: {w}", file=sys.stderr)
    values = {g: dict(vars(getattr(model, g))) for g in ("rough", "specular", "edge")}
    if args.json:
        print_json({**values, "ci95": {k: list(v) for k, v in model.ci95.items()},
                    "readings": model.fit["readings"], "out": paths.relative(args.out)})
    elif not args.quiet:
        print(f"{paths.relative(args.out)}: fitted {len(model.ci95)} values from "
              f"{model.fit['readings']} readings of {model.fit['source']}")
        for key, (lo, hi) in model.ci95.items():
            g, k = key.split(".")
            print(f"  {key:18s} {getattr(getattr(model, g), k):+.5g}  [{lo:+.5g}, {hi:+.5g}]")
    return 0
