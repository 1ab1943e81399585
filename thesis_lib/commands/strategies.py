"""``thesis strategies``: exploration strategies x step lengths x rooms x runs x mappers, as a
sweep on a dask.distributed cluster (9.6.6, issue 24; :mod:`thesis_lib.experiments.strategies`).

By default the tasks run on a LocalCluster of ``--workers`` processes (one thread each);
``--scheduler tcp://HOST:PORT`` sends the same tasks to a running cluster (``dask scheduler``
and ``dask worker`` processes anywhere that has this package installed). The results are
identical either way. Re-running with the same ``--out`` skips the finished tasks.
"""

from __future__ import annotations

import os
import sys
import time

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.commands.simulate import world_options
from thesis_lib.errors import UsageError

EXAMPLE = ("thesis strategies --rooms empty,walls,columns --strategies wall,random,frontier "
           "--steps 0.3,0.6,0.9 --runs 10 --scans 100 --mappers bayes,leerecce "
           "--out sweep")


def register(sub) -> None:
    p = subparser(sub, "strategies", "beyond the thesis (9.6.6): exploration strategies and "
                  "step lengths mapped by both methods, as a sweep on a dask cluster; writes "
                  "DIR/results.csv and DIR/summary.json", EXAMPLE)
    p.add_argument("--rooms", default="empty,walls,columns", metavar="R,R,...",
                   help="rooms, bundled names (default empty,walls,columns)")
    p.add_argument("--strategies", default="wall,random,frontier", metavar="S,S,...",
                   help="of wall, random, frontier, hybrid (default wall,random,frontier)")
    p.add_argument("--steps", default="0.3,0.6,0.9", metavar="M,M,...",
                   help="step lengths in metres (default 0.3,0.6,0.9)")
    p.add_argument("--runs", type=int, default=10, metavar="N",
                   help="runs per room: start poses 0..N-1, robot seeds SEED+K (default 10)")
    p.add_argument("--scans", type=int, default=100, metavar="N",
                   help="scans per run (default 100)")
    p.add_argument("--mappers", default="bayes,leerecce", metavar="M,M",
                   help="of bayes, leerecce (default both)")
    p.add_argument("--counts", default=None, metavar="N,N,...",
                   help="scan counts the maps are scored at (default 1,5,10,...,100); the "
                        "run's last scan is always added")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="base seed (default 0)")
    p.add_argument("--model", default=None, metavar="MODEL",
                   help="the mappers' sensor model file (default data/derived/"
                        "sensor_model.json if it exists, else the thesis's values)")
    world_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a running dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a "
                        "LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="the LocalCluster's worker processes (default: the machine's cores)")
    add_common(p)
    p.set_defaults(func=_run)


def _list(value: str, field: str, cast=str) -> tuple:
    items = [v.strip() for v in value.split(",")]
    if not value.strip() or any(not v for v in items):
        raise UsageError(f"expected a comma-separated list, got {value!r}", field=field)
    try:
        return tuple(cast(v) for v in items)
    except ValueError:
        raise UsageError(f"expected numbers, got {value!r}", field=field) from None


def parse_args(args):
    """The sweep's parameters from the command line (every problem a UsageError)."""
    from thesis_lib.experiments.strategies import DEFAULT_COUNTS, SweepParams

    counts = DEFAULT_COUNTS if args.counts is None else _list(args.counts, "--counts", int)
    if args.scheduler is not None:
        if args.workers is not None:
            raise UsageError("--workers sets the local cluster's size; a --scheduler's "
                             "cluster has its own workers", field="--workers")
        if "://" not in args.scheduler and ":" not in args.scheduler:
            raise UsageError(f"expected an address like tcp://HOST:PORT, got "
                             f"{args.scheduler!r}", field="--scheduler")
    if args.workers is not None and args.workers < 1:
        raise UsageError("must be at least 1", field="--workers")
    return SweepParams(rooms=_list(args.rooms, "--rooms"),
                       strategies=_list(args.strategies, "--strategies"),
                       steps=_list(args.steps, "--steps", float), runs=args.runs,
                       scans=args.scans, mappers=_list(args.mappers, "--mappers"),
                       counts=tuple(sorted(set(counts))), seed=args.seed, world=args.world,
                       sonar=args.sonar or "")


def _environments(params) -> dict:
    """Every room's environment file, validated, as plain data (it travels to workers)."""
    from thesis_lib import world
    from thesis_lib.errors import InputError
    from thesis_lib.jsonio import load_json

    envs = {}
    for name in params.rooms:
        path = world.resolve(name)
        obj = load_json(path)
        env = world.parse_environment(obj, path=path)
        if len(env.starts) < params.runs:
            raise InputError(f"{env.name} has {len(env.starts)} start poses, fewer than "
                             f"--runs {params.runs}", path=path, field="starts")
        envs[name] = obj
    return envs


def _client(args, stack):
    """A dask client: of the given scheduler, or of a new LocalCluster (closed by ``stack``)."""
    import logging

    from dask.distributed import Client, LocalCluster

    from thesis_lib.errors import InputError

    if args.scheduler is not None:
        try:
            return stack.enter_context(Client(args.scheduler, timeout="10s"))
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the dask scheduler at {args.scheduler}: {exc}",
                             field="--scheduler") from None
    # every worker single-threaded in its numerics too (determinism, and no oversubscription)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    workers = args.workers or os.cpu_count() or 1
    cluster = stack.enter_context(LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
        silence_logs=logging.ERROR))
    return stack.enter_context(Client(cluster))


def _run(args) -> int:
    from contextlib import ExitStack

    from thesis_lib.experiments import strategies as S
    from thesis_lib.experiments.runs import Progress, summary_line
    from thesis_lib.jsonio import load_json
    from thesis_lib.outputs import check_dir
    from thesis_lib.sonar.model import load_default_model

    check_dir(args.out)
    params = parse_args(args)
    envs = _environments(params)
    model_json = load_default_model(args.model).to_json()
    S.check_settings(args.out, params.settings(model_json))  # before starting a cluster
    t0 = time.perf_counter()
    bar = Progress(0, "", enabled=False)
    with ExitStack() as stack:
        client = _client(args, stack)

        def total(n):
            nonlocal bar
            bar = Progress(n, "strategies", "task", progress_enabled(args) and n > 0)
            stack.callback(bar.close)

        outcome = S.run_sweep(params, args.out, model_json, envs, client=client,
                              progress=lambda k: bar.update(k), on_total=total)
    seconds = time.perf_counter() - t0
    summary = load_json(os.path.join(args.out, "summary.json"))
    for name, err in outcome.failed:
        print(f"thesis: task {name} failed: {err}", file=sys.stderr)
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(summary_line("strategies", [
            f"{summary['tasks']} tasks ({outcome.ran} ran, {outcome.skipped} already done, "
            f"{len(outcome.failed)} failed)", f"{summary['rows']} rows"], seconds,
            f"{args.out}/results.csv"))
    return 1 if outcome.failed else 0
