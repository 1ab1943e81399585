"""``thesis fit-sensor DIR --out MODEL [--json]``: chapter 8's models from a calibration;
``thesis fit-sensor --trace TRACE --env ENV --out MODEL [--headings SOURCE]``: the sensor
learned from any trace of a known room (9.7.2, :func:`thesis_lib.experiments.real.
learn_from_trace`)."""

from __future__ import annotations

import sys

from thesis_lib import paths
from thesis_lib.cli import add_common, print_json, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "fit-sensor", "fit the chapter 8 sonar models (rough walls, specular "
                  "walls, sharp edges; 8.3-8.4) to a calibration directory and write a "
                  "sensor model file with 95 percent intervals",
                  "thesis fit-sensor data/raw/calibration --out data/derived/sensor_model.json")
    p.add_argument("dir", metavar="DIR", nargs="?", default=None,
                   help="a calibration directory (environment files and traces with "
                        "true_pose, docs/cli.md); or give --trace and --env instead")
    p.add_argument("--trace", default=None, metavar="TRACE",
                   help="learn from this trace of a known room instead (9.7.2): the "
                        "readings corresponded with the room's walls by the 10 cm "
                        "criterion, fitted with the rough and specular families, the "
                        "endpoint beam by maximum likelihood given the room")
    p.add_argument("--env", default=None, metavar="ENV",
                   help="the environment file of the room the trace was recorded in")
    p.add_argument("--headings", choices=("map", "scans", "trace"), default="map",
                   metavar="SOURCE", help="with --trace: each scan's heading fitted to the "
                   "room's walls (map; default), from the map-free joint search (scans) or "
                   "as the trace has it (trace); recorded in the file's fit")
    p.add_argument("--out", required=True, metavar="MODEL", help="the sensor model file")
    p.add_argument("--partial", action="store_true",
                   help="keep the thesis's values for a reflector type with no usable data "
                        "(recorded under fit.not_fitted) instead of failing")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib.outputs import check_file
    from thesis_lib.sonar.fit import fit_sensor

    if args.trace is not None or args.env is not None:
        return _run_trace(args)
    if args.dir is None:
        raise UsageError("give a calibration directory DIR, or --trace and --env",
                         field="DIR")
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


def _run_trace(args) -> int:
    import numpy as np

    from thesis_lib.experiments.real import learn_from_trace
    from thesis_lib.outputs import check_file

    if args.dir is not None:
        raise UsageError("give either DIR or --trace and --env, not both", field="DIR")
    for name in ("trace", "env"):
        if getattr(args, name) is None:
            raise UsageError(f"--trace and --env go together: --{name} is missing",
                             field=f"--{name}")
    check_file(args.out)
    model, summary, df, headings = learn_from_trace(args.trace, args.env,
                                                    headings=args.headings)
    model = model.rounded()
    model.save(args.out)
    if args.json:
        print_json({"rough": dict(vars(model.rough)), "specular": dict(vars(model.specular)),
                    "endpoint_half_width": model.endpoint_half_width,
                    "ci95": {k: list(v) for k, v in model.ci95.items()},
                    "readings": int(len(df)), "direct": int(df["direct"].sum()),
                    "headings": args.headings,
                    "headings_deg": [round(float(np.degrees(h)), 3) for h in headings],
                    "max_range": model.max_range, "out": paths.relative(args.out)})
    elif not args.quiet:
        print(f"{paths.relative(args.out)}: learned from {len(df)} readings "
              f"({int(df['direct'].sum())} direct) of {paths.relative(args.trace)}, headings "
              f"from {args.headings!r}: ka {model.ka:.4g}, endpoint beam "
              f"{model.endpoint_half_width:g} rad")
        for key, (lo, hi) in model.ci95.items():
            g, k = key.split(".")
            print(f"  {key:18s} {getattr(getattr(model, g), k):+.5g}  [{lo:+.5g}, {hi:+.5g}]")
    return 0
