"""Benchmark: the chapter 9 mapper on a `walls` run: median per-map time for 1, 5, 10, 20,
40 and 80 scans (one core, mapping alone; target <= 0.1 s at 40), peak memory, and a
cProfile breakdown of the 40-scan map.

Until ``thesis simulate run`` is used here, the run is a loop of viewpoints 30 cm apart
inside the room (a wall-following-like path), scanned with the chapter 8 simulator.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cProfile  # noqa: E402
import pstats  # noqa: E402
import resource  # noqa: E402

import numpy as np  # noqa: E402

from thesis_lib.mapping import bayes  # noqa: E402
from thesis_lib.sonar.simulate import Sonar  # noqa: E402
from thesis_lib.trace import Scan  # noqa: E402
from thesis_lib.world import load_environment  # noqa: E402

LOOP = [(0.45, 0.45), (1.9, 0.45), (1.9, 1.35), (0.5, 1.35), (0.5, 2.2), (1.9, 2.2),
        (1.9, 2.95), (3.4, 2.95), (3.9, 2.3), (3.7, 0.45), (2.7, 0.45), (2.7, 2.1)]


def walls_run(n: int = 80, seed: int = 0) -> list[Scan]:
    env = load_environment("walls")
    sonar = Sonar(env)
    rng = np.random.default_rng(seed)
    pts = []
    for p, q in zip(LOOP, LOOP[1:] + LOOP[:1], strict=True):
        p, q = np.array(p), np.array(q)
        k = max(1, int(np.hypot(*(q - p)) / 0.3))
        pts += [p + (q - p) * i / k for i in range(k)]
    ang = np.arange(20) * np.radians(18)
    scans = []
    for k in range(n):
        x, y = pts[k % len(pts)] + rng.normal(0, 0.02, 2)
        pose = np.array([x, y, 0.0])
        s = np.column_stack([np.full(20, x), np.full(20, y), ang])
        scans.append(Scan(k, float(k), pose, pose, pose, ang, sonar.ping(s, rng)))
    return scans


def main() -> None:
    scans = walls_run()
    for n in (1, 5, 10, 20, 40, 80):
        times, parts = [], []
        for _ in range(5):
            res = bayes.build(scans[:n])
            times.append(res.timings["total"])
            parts.append(res.timings)
        med = parts[int(np.argsort(times)[len(times) // 2])]
        detail = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in med.items() if k != "total")
        print(f"{n:>3} scans ({len(res.readings):>4} readings kept): median "
              f"{np.median(times) * 1e3:6.1f} ms  [{detail} ms]; "
              f"{len(res.candidates)} candidates, {len(res.sonar_map.features)} features")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {peak:.0f} MB")
    prof = cProfile.Profile()
    prof.enable()
    bayes.build(scans[:40])
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
