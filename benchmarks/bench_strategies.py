"""Benchmark: the exploration-strategy sweep (issue 24, ``thesis strategies``).

Two figures:

- one task in-process (``experiments.strategies.run_task``: simulate a 100-scan run, the
  EKF, both mappers scored at 21 scan counts), per strategy, walls room, run 0, 30 cm
  steps: CPU seconds, median of ``--repeat`` (default 3);
- a small sweep as a user runs it (``thesis strategies`` in its own process, on a new
  LocalCluster): 2 rooms x 2 strategies x 2 steps x 2 runs x 40 scans = 16 tasks, with 1
  and with 2 workers: wall seconds and the speed-up (the cluster's start-up included).

Nothing is asserted; ends with a one-line summary.

    .venv/bin/python benchmarks/bench_strategies.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SWEEP = ["--rooms", "walls,columns", "--strategies", "wall,frontier", "--steps", "0.3,0.6",
         "--runs", "2", "--scans", "40", "--quiet"]


def task_seconds(strategy: str, repeat: int) -> list[float]:
    from thesis_lib import world
    from thesis_lib.experiments import strategies as S
    from thesis_lib.jsonio import load_json
    from thesis_lib.sonar.model import load_default_model

    params = S.SweepParams(rooms=("walls",), strategies=(strategy,), steps=(0.3,), runs=1)
    spec = S.task_spec(params, {"walls": load_json(world.resolve("walls"))},
                       load_default_model().to_json())
    out = []
    for _ in range(repeat):
        t0 = time.process_time()
        S.run_task(("walls", strategy, 0.3, 0), spec)
        out.append(time.process_time() - t0)
    return out


def sweep_seconds(workers: int) -> float:
    exe = Path(sys.executable).parent / "thesis"
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([str(exe), "strategies", *SWEEP, "--workers", str(workers), "--out",
                        str(Path(tmp) / "sweep")], check=True, cwd=ROOT)
        return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from thesis_lib.mapping.warmup import warm_up

    warm_up()
    medians = {}
    for strategy in ("wall", "random", "frontier", "hybrid"):
        s = task_seconds(strategy, args.repeat)
        medians[strategy] = statistics.median(s)
        print(f"task {strategy:9s} CPU median {medians[strategy]:.2f} s "
              f"(min {min(s):.2f}, max {max(s):.2f}, {len(s)} runs)")
    one, two = sweep_seconds(1), sweep_seconds(2)
    print(f"sweep of 16 tasks: 1 worker {one:.1f} s, 2 workers {two:.1f} s "
          f"(speed-up {one / two:.2f}x)")
    print(f"bench_strategies: a task takes {min(medians.values()):.1f}-"
          f"{max(medians.values()):.1f} s of CPU; 2 workers run a sweep {one / two:.2f}x "
          "faster than 1")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
