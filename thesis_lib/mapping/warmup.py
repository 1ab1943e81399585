"""Compile the chapter 9 mapper's numba kernels once, at set-up, not on a user's first map.

``make setup`` runs ``python -m thesis_lib.mapping.warmup``: it simulates a short run of
ARNE in the bundled ``walls`` room (labelled simulated, written to a temporary folder and
deleted) and maps it with the Bayesian mapper, which compiles every kernel the mapper calls
and stores it in numba's cache (``__pycache__`` beside the sources; machine-specific,
ignored by git and DVC). Later processes load the cached code instead of compiling it:
the first ``thesis map bayes`` after set-up then takes seconds, not half a minute.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def warm_up(scans: int = 40) -> float:
    """Build one Bayesian map from a simulated run; returns the seconds it took."""
    from thesis_lib import trace, world
    from thesis_lib.mapping import bayes
    from thesis_lib.robot.runs import simulate_run
    from thesis_lib.sonar.model import load_default_model

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="thesis-warmup-") as tmp:
        path = Path(tmp) / "warmup.jsonl"
        simulate_run(world.load_environment(world.resolve("walls")), 0, scans, 0, path)
        bayes.build_map(trace.read_trace(path).scans, model=load_default_model())
    return time.perf_counter() - t0


def main() -> int:
    seconds = warm_up()
    print(f"thesis: the Bayesian mapper's compiled kernels are cached ({seconds:.1f} s)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
