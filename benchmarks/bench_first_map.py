"""Benchmark: the first ``thesis map bayes`` a user runs after ``make setup`` (issue 14).

Each measurement uses its own empty numba cache (``NUMBA_CACHE_DIR``), so the project's
cache is left alone and nothing is warm by accident:

- ``cold``: the first map with no set-up warm-up (numba compiles every kernel);
- ``warm-up``: what ``make setup`` spends on ``python -m thesis_lib.mapping.warmup``;
- ``first after set-up``: the next ``thesis map bayes`` (target: at most 3 s);
- ``later``: median, min and max of 5 more calls (interpreter, imports, cached kernels).

Every call is a whole command, 40 scans of a simulated ``walls`` run (``thesis simulate run
--env walls --start 0 --seed 0``, made first), timed as wall time on one core. Prints one
line per measurement and a summary line.

    .venv/bin/python benchmarks/bench_first_map.py
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_FIRST = 3.0  # s, issue 14


def _env(cache: str) -> dict:
    return {**os.environ, "NUMBA_CACHE_DIR": cache, "OMP_NUM_THREADS": "1",
            "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}


def _timed(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    thesis = [sys.executable, "-m", "thesis_lib"]
    with tempfile.TemporaryDirectory() as tmp:
        out, run = str(Path(tmp) / "map.json"), str(Path(tmp) / "run.jsonl")
        subprocess.run([*thesis, "simulate", "run", "--env", "walls", "--start", "0",
                        "--steps", "40", "--seed", "0", "--out", run, "--quiet"], cwd=ROOT,
                       check=True)
        mapcmd = [*thesis, "map", "bayes", run, "--scans", "40", "--out", out, "--quiet"]
        cold = _timed(mapcmd, _env(str(Path(tmp) / "cold")))
        print(f"cold (no warm-up, compiles):  {cold:6.2f} s")
        env = _env(str(Path(tmp) / "setup"))
        warm = _timed([sys.executable, "-m", "thesis_lib.mapping.warmup"], env)
        print(f"warm-up in make setup:        {warm:6.2f} s")
        first = _timed(mapcmd, env)
        print(f"first map after set-up:       {first:6.2f} s (target <= {TARGET_FIRST:g} s)")
        later = [_timed(mapcmd, env) for _ in range(5)]
        print(f"later maps (5): median {statistics.median(later):.2f} s, "
              f"min {min(later):.2f}, max {max(later):.2f}")
    ok = first <= TARGET_FIRST
    print(f"first bayes map after set-up {first:.2f} s vs cold {cold:.2f} s: "
          f"{'meets' if ok else 'misses'} the {TARGET_FIRST:g} s target")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
