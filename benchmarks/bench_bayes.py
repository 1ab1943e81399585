"""Benchmark: the chapter 9 mapper on simulated `walls` runs (issue 7, item 3).

Prints the cold compile time of the numba kernels (a fresh process with an empty cache),
then, warm, for maps from the first 1, 5, 10, 20, 40 and 80 scans of each run, the median
time per map (one core, the mapping alone: ``bayes.build``; CPU time and wall time) and
where it goes (the ``timings`` of :func:`~thesis_lib.mapping.bayes.build`), the peak
resident memory, a cProfile of the 40-scan maps, and the figure 9.13 grid: every scan
count 1..100 of the 10 runs of one room timed on 2 processes, times 3 rooms. Target: <= 0.1 s
median at 40 scans, < 1 GB, the grid <= 5 minutes on 2 cores.

Maps are built from what ``thesis map bayes`` reads by default (issue 21, item 5): the
pipeline's localised walls runs (``data/derived/localised/walls/run-KK.jsonl``, committed,
so this runs from a clean checkout; poses ``Scan.best_pose``, i.e. the EKF's) and the
CLI's default sensor model (``data/derived/sensor_model.json``, fitted to the physical
world's calibration). Without those files the runs are simulated here in the physical
world (``thesis simulate run --env walls --start K --steps 100 --seed K``) and mapped
from odometry with the thesis's model; the first line says which.

    .venv/bin/python benchmarks/bench_bayes.py [--runs 10] [--repeat 1] [--no-grid] [--one-thread]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import multiprocessing  # noqa: E402
import pstats  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from thesis_lib import trace  # noqa: E402
from thesis_lib.mapping import bayes  # noqa: E402
from thesis_lib.mapping.bayes import plausible  # noqa: E402
from thesis_lib.robot.runs import simulate_run  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402

COUNTS = (1, 5, 10, 20, 40, 80)


_COLD = """
import time
t0 = time.perf_counter()
from thesis_lib.mapping import bayes
from thesis_lib.robot.runs import simulate_run
from thesis_lib import trace
from thesis_lib.sonar.model import load_default_model
from thesis_lib.world import load_environment
import tempfile, pathlib
with tempfile.TemporaryDirectory() as tmp:
    path = pathlib.Path(tmp) / "w.jsonl"
    simulate_run(load_environment("walls"), 0, 12, 0, path)
    scans = trace.read_trace(path).scans
model = load_default_model(None)
t1 = time.perf_counter()
bayes.build(scans, model=model)
t2 = time.perf_counter()
bayes.build(scans, model=model)
t3 = time.perf_counter()
print(t2 - t1 - (t3 - t2))
"""

LOCALISED = Path(__file__).resolve().parent.parent / "data" / "derived" / "localised"


def model():
    """The CLI's default sensor model (``thesis map``'s ``--model`` default)."""
    from thesis_lib.sonar.model import load_default_model

    return load_default_model(None)


def first_build_overhead(cache_dir: str | None, jit: bool = False) -> float:
    """Seconds the first ``bayes.build`` of a fresh process takes beyond a warm one: the
    kernels' compilation (``cache_dir`` empty) or loading them from numba's cache (``jit``),
    else from the ahead-of-time module where it is current."""
    env = dict(os.environ)
    if jit:
        env["THESIS_KERNELS"] = "jit"
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.split()[-1])


def walls_runs(n_runs: int, steps: int = 100, room: str = "walls") -> tuple[list[list], str]:
    """``n_runs`` runs of a room: the pipeline's localised traces when they are there,
    else simulated wall-following runs (start K, seed K, physical world); and which."""
    files = [LOCALISED / room / f"run-{k:02d}.jsonl" for k in range(n_runs)]
    if all(f.exists() for f in files):
        return ([trace.read_trace(f).scans[:steps] for f in files],
                f"{LOCALISED.relative_to(LOCALISED.parents[2])}/{room} (EKF poses)")
    from thesis_lib.sonar.worlds import PHYSICAL_WORLD

    env = load_environment(room)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n_runs):
            path = Path(tmp) / f"{room}-{k}.jsonl"
            simulate_run(env, k % len(env.starts), steps, k, path, world=PHYSICAL_WORLD)
            out.append(trace.read_trace(path).scans)
    return out, f"{room} simulated here (physical world, odometry poses)"


def time_map(scans, repeat: int, sensor):
    """Median (cpu s, wall s) of ``repeat`` builds, and the timings of the last."""
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        res = bayes.build(scans, model=sensor)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return float(np.median(cpu)), float(np.median(wall)), res


def _grid_job(job):
    """One run of the figure 9.13 grid: a map for every scan count (CPU seconds)."""
    room, k, steps = job
    path = LOCALISED / room / f"run-{k:02d}.jsonl"
    if path.exists():
        scans = trace.read_trace(path).scans[:steps]
    else:
        from thesis_lib.sonar.worlds import PHYSICAL_WORLD

        env = load_environment(room)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{room}-{k}.jsonl"
            simulate_run(env, k % len(env.starts), steps, k, path, world=PHYSICAL_WORLD)
            scans = trace.read_trace(path).scans
    sensor = model()
    c0 = time.process_time()
    for n in range(1, len(scans) + 1):
        bayes.build(scans[:n], model=sensor)
    return time.process_time() - c0


def time_grid(room: str, n_runs: int, steps: int = 100) -> tuple[float, float]:
    """Wall time (s) and summed CPU time of the grid for one room on 2 processes."""
    ctx = multiprocessing.get_context("spawn")
    w0 = time.perf_counter()
    with ctx.Pool(2) as pool:
        cpu = pool.map(_grid_job, [(room, k, steps) for k in range(n_runs)], chunksize=1)
    return time.perf_counter() - w0, float(sum(cpu))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="walls runs (start/seed 0..runs-1)")
    ap.add_argument("--repeat", type=int, default=1, help="builds per map (median)")
    ap.add_argument("--no-grid", action="store_true", help="skip timing the figure 9.13 grid")
    ap.add_argument("--one-thread", action="store_true",
                    help="the edge and wall searches one after the other (as on one core)")
    args = ap.parse_args()
    if args.one_thread:
        plausible._cores = lambda: 1
    with tempfile.TemporaryDirectory() as cache:
        cold = first_build_overhead(cache, jit=True)
    warm_load = first_build_overhead(None, jit=True)
    aot = first_build_overhead(None)
    print(f"numba kernels: cold compile {cold:.1f} s (JIT, empty cache); first build of a "
          f"later process +{warm_load:.2f} s (JIT, loading numba's cache), +{aot:.2f} s "
          f"(the ahead-of-time module of make setup, when current)")
    t0 = time.perf_counter()
    runs, source = walls_runs(args.runs)
    sensor = model()
    print(f"{args.runs} walls runs of 100 scans: {source}, read in "
          f"{time.perf_counter() - t0:.1f} s; sensor model: the CLI's default "
          f"(fitted to {sensor.fit.get('source', 'unknown')})")
    t0 = time.perf_counter()
    bayes.build(runs[0][:10], model=sensor)  # warm-up: lookup tables, imports
    print(f"first build in this process (10 scans): {time.perf_counter() - t0:.2f} s")
    medians = {}
    threads = 2 if plausible._cores() > 1 else 1
    for n in COUNTS:
        cpu, wall, parts, kept, cands, feats = [], [], [], [], [], []
        for scans in runs:
            c, w, res = time_map(scans[:n], args.repeat, sensor)
            cpu.append(c)
            wall.append(w)
            parts.append(res.timings)
            kept.append(len(res.kept_scans))
            cands.append(len(res.candidates))
            feats.append(len(res.sonar_map.features))
        medians[n] = float(np.median(cpu))
        detail = ", ".join(f"{k} {np.median([p.get(k, 0.0) for p in parts]) * 1e3:.1f}"
                           for k in ("readings", "edges", "walls", "combine", "grid"))
        print(f"{n:>3} scans: median {np.median(cpu) * 1e3:6.1f} ms cpu "
              f"(min {min(cpu) * 1e3:6.1f}, max {max(cpu) * 1e3:6.1f}); wall median "
              f"{np.median(wall) * 1e3:6.1f} ms (min {min(wall) * 1e3:6.1f}, max "
              f"{max(wall) * 1e3:6.1f}; edges and walls on {threads} thread(s))  "
              f"[{detail} ms]; scans kept {np.median(kept):.0f}, "
              f"candidates {np.median(cands):.0f}, features {np.median(feats):.0f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {peak:.0f} MB")
    ns = np.arange(1, 101)
    per = np.interp(ns, list(medians), list(medians.values()))
    print(f"figure 9.13 grid estimate from the medians: {per.sum() * 30 / 2:.0f} s on 2 cores")
    if not args.no_grid:
        wall, cpu = time_grid("walls", args.runs)
        print(f"figure 9.13 grid, walls room, {args.runs} runs x 100 scan counts on 2 "
              f"processes: {wall:.1f} s wall ({cpu:.1f} s cpu); x3 rooms: {3 * wall:.0f} s")
    prof = cProfile.Profile()
    prof.enable()
    for scans in runs:
        bayes.build(scans[:40], model=sensor)
    prof.disable()
    print(f"profile of the {len(runs)} 40-scan maps:")
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
