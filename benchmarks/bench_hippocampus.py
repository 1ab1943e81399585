"""Speed of the simulated hippocampus (chapter 6): scoring place units, the 32-angle search.

Prints figures; asserts nothing. Run: .venv/bin/python benchmarks/bench_hippocampus.py
"""

from __future__ import annotations

import time

import numpy as np

from thesis_lib.hippocampus.control import run_session
from thesis_lib.hippocampus.place import Hippocampus
from thesis_lib.world import load_environment


def main() -> None:
    env = load_environment("watermaze")
    hip = Hippocampus()
    t0 = time.perf_counter()
    res = run_session(env, (env.goal[0], env.goal[1], 0.0), hip, 120, 1)
    t1 = time.perf_counter()
    system = res.system
    lines, grid = system.confirmed_lines(), system.mapper.grid()
    local = system.local_map()
    n = 20
    t2 = time.perf_counter()
    for _ in range(n):
        hip.scores(local)
    t3 = time.perf_counter()
    for _ in range(5):
        hip.search(lines, grid, None, system.x[:2])
    t4 = time.perf_counter()
    print(f"closed-loop training, 120 steps: {t1 - t0:.2f} s ({hip.trained} units trained)")
    print(f"scores of {hip.trained} units for a {len(local.cells)}-cell, {local.n_lines}-line "
          f"map: {1e3 * (t3 - t2) / n:.1f} ms")
    print(f"head-direction search (32 angles): {1e3 * (t4 - t3) / 5:.1f} ms")
    from thesis_lib.hippocampus.control import established_lines

    t5 = time.perf_counter()
    for _ in range(n):
        established_lines(system.mapper.features, system.params, system.x[:2])
    t6 = time.perf_counter()
    print(f"established lines for the hippocampus ({len(system.mapper.features)} features): "
          f"{1e3 * (t6 - t5) / n:.2f} ms")
    print(f"stored maps: {hip._stack[:hip.trained].nbytes / 1e6:.1f} MB of lattice, "
          f"{len(hip._lines)} lines; nonzero cells {int(np.count_nonzero(hip._stack))}")


if __name__ == "__main__":
    main()
