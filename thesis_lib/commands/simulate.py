"""``thesis simulate run`` (and ``simulate runs``, the pipeline's batch of them).

``simulate calibration`` lives in ``_simulate_calibration.py`` and is added to this group
when that module exists.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import InputError


def register(sub) -> None:
    p = subparser(sub, "simulate", "simulated experiments: exploration runs, calibration",
                  "thesis simulate run --env walls --start 0 --steps 100 --seed 0 "
                  "--out run.jsonl")
    s = p.add_subparsers(dest="simulate_command", metavar="SUBCOMMAND")
    r = subparser(s, "run", "a wall-following exploration run of ARNE, as a simulated trace",
                  "thesis simulate run --env walls --start 3 --steps 100 --seed 3 "
                  "--out data/raw/runs/walls/run-03.jsonl")
    r.add_argument("--env", required=True, metavar="ENV", help="bundled name or file")
    r.add_argument("--start", required=True, type=int, metavar="K",
                   help="index into the environment's start poses")
    r.add_argument("--steps", type=int, default=100, metavar="N",
                   help="scans in the run (default 100)")
    r.add_argument("--seed", type=int, default=0, metavar="S", help="the robot's seed")
    r.add_argument("--out", required=True, metavar="TRACE")
    _model_option(r)
    add_common(r)
    r.set_defaults(func=_run)
    b = subparser(s, "runs", "the chapter 9 data sets: a run from every start pose of "
                  "each room, to DIR/ROOM/run-KK.jsonl (seed S + K)",
                  "thesis simulate runs --env empty walls columns --steps 100 --seed 0 "
                  "--out data/raw/runs")
    b.add_argument("--env", required=True, nargs="+", metavar="ENV")
    b.add_argument("--steps", type=int, default=100, metavar="N")
    b.add_argument("--seed", type=int, default=0, metavar="S")
    b.add_argument("--out", required=True, metavar="DIR")
    _model_option(b)
    add_common(b)
    b.set_defaults(func=_runs)
    if importlib.util.find_spec("thesis_lib.commands._simulate_calibration") is not None:
        importlib.import_module("thesis_lib.commands._simulate_calibration").register(s)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _model_option(p) -> None:
    p.add_argument("--model", metavar="MODEL", default=None,
                   help="the model world's true sensor (a sensor model file; needs --world "
                        "model); default: the thesis's published values (not the fitted "
                        "model: this is the world)")
    p.add_argument("--can-model", choices=("surface", "knife-edge"), default="surface",
                   help="the model world's cylinders (needs --world model): a convex mirror "
                        "(default) or a knife edge at the facing point (the chapter 9 column "
                        "test, 9.6.3)")
    world_options(p)


def world_options(p) -> None:
    """``--world physical|model`` and ``--sonar KEY=VALUE,...`` (issue 18)."""
    p.add_argument("--world", choices=("physical", "model"), default="physical",
                   help="physical: echoes computed from acoustics (thesis_lib.sonar.physics; "
                        "the default); model: echoes drawn from chapter 8's models")
    p.add_argument("--sonar", metavar="KEY=VALUE,...", default=None,
                   help="the physical world's settings, e.g. radius=0.015,frequency=49400 "
                        "(metres, Hz; any field of PhysicsParams); only with --world physical")


def world_of(args):
    """The :class:`~thesis_lib.sonar.worlds.World` of ``--world``, ``--sonar``, ``--model``
    and ``--can-model`` (a UsageError naming the option that does not fit the world)."""
    from thesis_lib.sonar.worlds import world_from

    return world_from(args.world, args.sonar, getattr(args, "model", None),
                      getattr(args, "can_model", "surface"))


def physics_params(args):
    """The physical world's parameters, or None for the model world (usage checked)."""
    w = world_of(args)
    return w.physics_params() if w.physical else None


def _simulate(env, start, steps, seed, out, world, on_step):
    """One run of ARNE in ``world``."""
    from thesis_lib.robot.runs import simulate_run

    return simulate_run(env, start, steps, seed, out, world=world, on_step=on_step)


def _run(args) -> int:
    from thesis_lib.outputs import check_file

    check_file(args.out)
    w = world_of(args)
    from thesis_lib import world

    env = world.load_environment(args.env)
    bar = _bar(args, args.steps, f"{env.name} start {args.start}")
    try:
        summary = _simulate(env, args.start, args.steps, args.seed, args.out, w,
                            bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(f"{args.out}: {summary['steps']} scans, {summary['moves']} moves "
              f"({summary['bumps']} bumps), {summary['readings']} readings")
    return 0


def _runs(args) -> int:
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    w = world_of(args)
    from thesis_lib import world

    done = []
    for name in args.env:
        env = world.load_environment(name)
        if not env.starts:
            raise InputError("the environment lists no start poses", path=env.path,
                             field="starts")
        for k in range(len(env.starts)):
            out = Path(args.out) / env.name / f"run-{k:02d}.jsonl"
            bar = _bar(args, args.steps, f"{env.name} run {k}")
            try:
                done.append(_simulate(env, k, args.steps, args.seed + k, out, w,
                                      bar.update if bar else None))
            finally:
                if bar:
                    bar.close()
    if args.json:
        print_json({"runs": done})
    elif not args.quiet:
        for d in done:
            print(f"{d['out']}: {d['steps']} scans, {d['bumps']} bumps")
    return 0


def _bar(args, total: int, desc: str):
    if not progress_enabled(args):
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="scan", leave=False)
