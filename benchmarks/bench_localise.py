"""Benchmark: a 40-scan chapter 9 map with joint localisation (issue 25, item 4).

Simulates wall-following runs (the library call behind ``thesis simulate run``: ``--env
ROOM --start 0 --steps 40 --seed 0``; simulated data), warms the numba kernel cache with
one small joint estimate, then times
:func:`thesis_lib.mapping.bayes.localise.localise` on the 40 scans from odometry alone,
in-process on one core, ``--repeat`` times per room. Prints the median, minimum and
maximum wall time, where the time goes (forward passes, one per sonar weight: map and pose
steps), the maps built, the pass kept and the peak resident memory. Target: at most 1 s
for 40 scans.

    .venv/bin/python benchmarks/bench_localise.py [--repeat 5] [--rooms walls empty columns]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from thesis_lib import trace  # noqa: E402
from thesis_lib.mapping.bayes import localise  # noqa: E402
from thesis_lib.robot.runs import simulate_run  # noqa: E402
from thesis_lib.sonar.model import load_default_model  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402

SCANS = 40
TARGET = 1.0  # s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rooms", nargs="+", default=["walls", "empty", "columns"])
    args = ap.parse_args()
    model = load_default_model(None)
    with tempfile.TemporaryDirectory(prefix="bench-localise-") as tmp:
        runs = {}
        for room in args.rooms:
            path = Path(tmp) / f"{room}.jsonl"
            simulate_run(load_environment(room), 0, SCANS, 0, path)
            runs[room] = trace.read_trace(path).scans
    t0 = time.perf_counter()
    localise.localise(runs[args.rooms[0]][:8], model=model)  # compile / load kernels
    print(f"warm-up (kernel cache): {time.perf_counter() - t0:.2f} s")
    worst = 0.0
    for room, scans in runs.items():
        times, parts = [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            est = localise.localise(scans, model=model)
            times.append(time.perf_counter() - t)
            parts.append(est.timings)
        med = float(np.median(times))
        worst = max(worst, med)
        fwd = float(np.median([p["forward"] for p in parts]))
        print(f"{room}: {SCANS} scans, median {med:.3f} s, min {min(times):.3f} s, max "
              f"{max(times):.3f} s (forward passes {fwd:.3f} s, {est.maps_built} maps built, "
              f"sonar weights {list(localise.DEFAULT_LOCALISE.sonar_weights)}, kept "
              f"{est.sonar_map.extra['bayes']['localised']['sonar_weight']})")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    print(f"peak resident memory {peak:.0f} MiB")
    print(f"summary: worst median {worst:.3f} s for {SCANS} scans (target {TARGET:.1f} s: "
          f"{'met' if worst <= TARGET else 'not met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
