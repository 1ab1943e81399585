"""Benchmark: simulated pings per second in the `walls` room on one core (target >= 20,000)."""

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from thesis_lib.sonar.simulate import Sonar  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402


def main() -> None:
    env = load_environment("walls")
    t0 = time.perf_counter()
    sonar = Sonar(env)
    build = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    g = env.ideal_grid()
    free = g.centres()[(g.marks == 1).ravel()]
    for batch in (20, 1000, 20000):
        n_total = 40000 if batch > 20 else 4000
        times = []
        for _ in range(3):
            done = 0
            t = time.perf_counter()
            while done < n_total:
                k = rng.integers(0, len(free), batch)
                s = np.column_stack([free[k], rng.uniform(-np.pi, np.pi, batch)])
                sonar.ping(s, rng)
                done += batch
            times.append((time.perf_counter() - t) / done)
        print(f"walls room, batches of {batch:>5} pings: {1 / min(times):>9,.0f} pings/s")
    print(f"reflectors: {len(sonar.ref.order)} ({sonar.n_virtual} virtual); "
          f"set-up {build * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
