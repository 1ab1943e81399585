"""Benchmark: the chapter 9 mapper on simulated `walls` runs (issue 7, item 3).

Prints the cold compile time of the numba kernels (a fresh process with an empty cache),
then, warm, for maps from the first 1, 5, 10, 20, 40 and 80 scans of each run, the median
time per map (one core, the mapping alone: ``bayes.build``; CPU time and wall time) and
where it goes (the ``timings`` of :func:`~thesis_lib.mapping.bayes.build`), the peak
resident memory, a cProfile of the 40-scan maps, and the figure 9.13 grid: every scan
count 1..100 of the 10 runs of one room timed on 2 processes, times 3 rooms. Target: <= 0.1 s
median at 40 scans, < 1 GB, the grid <= 5 minutes on 2 cores.

The runs are made here with the library call behind ``thesis simulate run`` (wall
following, ``--env walls --start K --steps 100 --seed K``), so this runs from a clean
checkout; maps use the odometry poses (``Scan.best_pose``).

    .venv/bin/python benchmarks/bench_bayes.py [--runs 10] [--repeat 1] [--no-grid]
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
from thesis_lib.robot.runs import simulate_run  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402

COUNTS = (1, 5, 10, 20, 40, 80)


_COLD = """
import time
t0 = time.perf_counter()
from thesis_lib.mapping import bayes
from thesis_lib.robot.runs import simulate_run
from thesis_lib import trace
from thesis_lib.world import load_environment
import tempfile, pathlib
with tempfile.TemporaryDirectory() as tmp:
    path = pathlib.Path(tmp) / "w.jsonl"
    simulate_run(load_environment("walls"), 0, 12, 0, path)
    scans = trace.read_trace(path).scans
t1 = time.perf_counter()
bayes.build(scans)
t2 = time.perf_counter()
bayes.build(scans)
t3 = time.perf_counter()
print(t2 - t1 - (t3 - t2))
"""


def first_build_overhead(cache_dir: str | None) -> float:
    """Seconds the first ``bayes.build`` of a fresh process takes beyond a warm one: the
    kernels' compilation (``cache_dir`` empty) or loading them from the cache."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.split()[-1])


def walls_runs(n_runs: int, steps: int = 100, room: str = "walls") -> list[list]:
    """``n_runs`` simulated wall-following runs of a room (start K, seed K)."""
    env = load_environment(room)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n_runs):
            path = Path(tmp) / f"{room}-{k}.jsonl"
            simulate_run(env, k % len(env.starts), steps, k, path)
            out.append(trace.read_trace(path).scans)
    return out


def time_map(scans, repeat: int):
    """Median (cpu s, wall s) of ``repeat`` builds, and the timings of the last."""
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        res = bayes.build(scans)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return float(np.median(cpu)), float(np.median(wall)), res


def _grid_job(job):
    """One run of the figure 9.13 grid: a map for every scan count (CPU seconds)."""
    room, k, steps = job
    env = load_environment(room)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{room}-{k}.jsonl"
        simulate_run(env, k % len(env.starts), steps, k, path)
        scans = trace.read_trace(path).scans
    c0 = time.process_time()
    for n in range(1, len(scans) + 1):
        bayes.build(scans[:n])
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
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        cold = first_build_overhead(cache)
    warm_load = first_build_overhead(None)
    print(f"numba kernels: cold compile {cold:.1f} s (empty cache); first build of a later "
          f"process +{warm_load:.2f} s (loading the cache)")
    t0 = time.perf_counter()
    runs = walls_runs(args.runs)
    print(f"{args.runs} walls runs of 100 scans simulated in {time.perf_counter() - t0:.1f} s")
    bayes.build(runs[0][:10])  # warm-up: lookup tables, imports
    medians = {}
    for n in COUNTS:
        cpu, wall, parts, kept, cands, feats = [], [], [], [], [], []
        for scans in runs:
            c, w, res = time_map(scans[:n], args.repeat)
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
              f"({np.median(wall) * 1e3:6.1f} ms wall, max {max(cpu) * 1e3:6.1f} ms)  "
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
        bayes.build(scans[:40])
    prof.disable()
    print(f"profile of the {len(runs)} 40-scan maps:")
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
