"""``thesis simulate calibration --out DIR --seed S [--world physical|model] [--sonar ...]
[--model MODEL]``: section 8.2, simulated.

Added to the ``simulate`` group by :mod:`thesis_lib.commands.simulate`. In the physical
world (the default) the echoes are computed by :mod:`thesis_lib.sonar.physics` (``--sonar``
sets its constants). In the model world (``--world model``) MODEL is the *true* sensor; it
defaults to the thesis's published values, never to the fitted
``data/derived/sensor_model.json`` (fitting a calibration simulated with the last fit would
be circular).
"""

from __future__ import annotations

from pathlib import Path

from thesis_lib import paths
from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import UsageError


def register(s) -> None:
    c = subparser(s, "calibration", "the chapter 8 calibration experiment (section 8.2, "
                  "figure 8.1), simulated: environment files and one trace per position in "
                  "DIR, laid out as `thesis fit-sensor` reads them",
                  "thesis simulate calibration --out data/raw/calibration --seed 8")
    c.add_argument("--out", required=True, metavar="DIR")
    c.add_argument("--seed", type=int, default=0, metavar="S")
    c.add_argument("--model", default=None, metavar="MODEL",
                   help="with --world model: the true sensor (a sensor model file); "
                        "default: the thesis's published values, never the fitted model "
                        "(that would be circular)")
    c.add_argument("--scans", type=int, default=None, metavar="N",
                   help="complete scans per position (default 50, as in 8.2)")
    from thesis_lib.commands.simulate import world_options

    world_options(c)
    add_common(c)
    c.set_defaults(func=_run)


def _run(args) -> int:
    import numpy as np

    from thesis_lib.commands.simulate import physics_params
    from thesis_lib.outputs import check_dir
    from thesis_lib.sonar.calibration import CalibrationDesign, experiment, simulate_calibration
    from thesis_lib.sonar.model import THESIS_MODEL, load_model

    check_dir(args.out)
    params = physics_params(args)

    design = CalibrationDesign()
    if args.scans is not None:
        if args.scans < 1:
            raise UsageError(f"--scans must be at least 1, got {args.scans}", field="--scans")
        design = CalibrationDesign(scans=args.scans)
    model = THESIS_MODEL if args.model is None else load_model(args.model)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError("exists and is not a folder", path=args.out, field="--out")
    runs = experiment(design)
    ours = {f"{name}.jsonl" for name, _, _ in runs} | {f"{e.name}.json" for _, e, _ in runs}
    if out.is_dir():
        stale = sorted(p.name for p in out.iterdir()
                       if p.suffix in (".json", ".jsonl") and p.name not in ours)
        if stale:
            raise UsageError(f"holds other calibration files ({', '.join(stale[:3])}"
                             f"{', ...' if len(stale) > 3 else ''}), which fit-sensor would "
                             "read too: use an empty folder", path=args.out, field="--out")
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=len(runs), desc="calibration", unit="trace", leave=False)
    try:
        if params is not None:
            from thesis_lib.sonar import physics

            files = physics.simulate_calibration(out, np.random.default_rng(args.seed),
                                                 seed=args.seed, params=params,
                                                 design=design,
                                                 progress=bar.update if bar else None)
        else:
            files = simulate_calibration(out, np.random.default_rng(args.seed),
                                         seed=args.seed, model=model, design=design,
                                         progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    traces = [f for f in files if f.suffix == ".jsonl"]
    summary = {"out": paths.relative(out), "environments": len(files) - len(traces),
               "traces": len(traces), "scans_per_position": design.scans,
               "readings": len(traces) * design.scans * len(_bearings(design))}
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(f"{summary['out']}: {summary['environments']} environment files, "
              f"{summary['traces']} traces of {design.scans} scans, "
              f"{summary['readings']} readings")
    return 0


def _bearings(design):
    from thesis_lib.sonar.calibration import scan_bearings

    return scan_bearings(design)
