"""Benchmark: physical-world pings per second on one core (issue 18; target >= 5,000).

Random poses in the open space of the bundled rooms, batches as the calibration and a
scan send them. Reported per CPU second of this process (``time.process_time``), so a
machine shared with other jobs measures the one core's rate, not its share of it; the
wall-clock rate is printed beside it.
"""

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from thesis_lib.sonar.physics import PhysicalSonar  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402


def main() -> None:
    for name in ("walls", "empty", "columns"):
        env = load_environment(name)
        t0 = time.perf_counter()
        sonar = PhysicalSonar(env)
        build = time.perf_counter() - t0
        rng = np.random.default_rng(0)
        g = env.ideal_grid()
        free = g.centres()[(g.marks == 1).ravel()]
        sonar.ping(np.column_stack([free[:2], [0.0, 1.0]]), rng)  # compile or load the cache
        for batch in (20, 5000):
            n_total = 20000 if batch > 20 else 4000
            cpu, wall = [], []
            for _ in range(3):
                done = 0
                c, w = time.process_time(), time.perf_counter()
                while done < n_total:
                    k = rng.integers(0, len(free), batch)
                    s = np.column_stack([free[k], rng.uniform(-np.pi, np.pi, batch)])
                    sonar.ping(s, rng)
                    done += batch
                cpu.append((time.process_time() - c) / done)
                wall.append((time.perf_counter() - w) / done)
            print(f"{name:8s} physical world, batches of {batch:>5} pings: "
                  f"{1 / min(cpu):>8,.0f} pings per CPU s ({1 / min(wall):>8,.0f} wall)")
        print(f"{name:8s} facets {len(sonar.fac_p)}, reflector entries "
              f"{len(sonar.order)}; set-up {build * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
