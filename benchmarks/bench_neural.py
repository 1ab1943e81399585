"""Speed of the chapter 7 mappers: time per network step, and per full run of each method.

Run: ``.venv/bin/python benchmarks/bench_neural.py [TRACE]``. Without a trace it simulates
a 100-step loop round the figure 7.4 room (``mixed``) with the project's sonar simulator.
Prints figures only; nothing is asserted.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from thesis_lib import trace
from thesis_lib.mapping import certainty, neural
from thesis_lib.sonar.simulate import Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import load_environment

ANGLES = np.radians(np.arange(20) * 18.0)


def simulated_scans(n: int = 100, seed: int = 0) -> list[Scan]:
    env = load_environment("mixed")
    sonar = Sonar(env)
    rng = np.random.default_rng(seed)
    corners = np.array([(0.5, 0.5), (3.5, 0.5), (3.5, 2.7), (0.5, 2.7), (0.5, 0.5)])
    poses = []
    for a, b in zip(corners, corners[1:], strict=False):
        k = int(round(np.linalg.norm(b - a) / 0.3))
        h = float(np.arctan2(*(b - a)[::-1]))
        poses += [[*(a + (b - a) * i / k), h] for i in range(k)]
    scans = []
    for step in range(n):
        pose = np.array(poses[step % len(poses)])
        s = np.column_stack([np.full(20, pose[0]), np.full(20, pose[1]), pose[2] + ANGLES])
        scans.append(Scan(step, float(step), pose, None, pose, ANGLES, sonar.ping(s, rng)))
    return scans


def timed(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    scans = trace.read_trace(sys.argv[1]).scans if len(sys.argv) > 1 else simulated_scans()
    print(f"{len(scans)} scans, {sum(len(s.ranges) for s in scans)} readings")
    p = neural.NeuralParams()
    print(f"network: {p.size} x {p.size} cells x {p.orientations + 1} neurons")
    mapper = neural.NeuralMapper(p)
    sc = scans[len(scans) // 2]
    t = timed(lambda: neural.feedforward_input(sc.angles, sc.ranges, p))
    print(f"  feed-forward input  {1e3 * t:7.2f} ms")
    y_line, y_fs = mapper.firing()
    t = timed(lambda: neural.recurrent_input(y_line, y_fs, mapper.kernels, p))
    print(f"  recurrent step      {1e3 * t:7.2f} ms")
    t = timed(lambda: neural.feedforward_input(sc.angles, sc.ranges, p, (0.03, -0.04), 0.7))
    print(f"  input off-centre    {1e3 * t:7.2f} ms (robot 3/-4 cm from the centre, turned)")
    # the lossless shift (7.3.6): whole cells, the remainder and the turn carried
    print(f"  follow a move       {1e3 * timed(lambda: mapper.move([0.3, 0.0, 0.2])):7.2f} ms")
    t_step = timed(lambda: mapper.step(sc.angles, sc.ranges))
    print(f"  network step        {1e3 * t_step:7.2f} ms (input, fire, recurrent)")
    for name, fn in [("neural", lambda: neural.build_map(scans)),
                     ("limcho", lambda: certainty.build_map(scans, method="limcho")),
                     ("elfes", lambda: certainty.build_map(scans, method="elfes"))]:
        t = timed(fn, repeat=2)
        print(f"full run {name:7s} {t:7.3f} s  ({1e3 * t / len(scans):6.2f} ms per scan)")


if __name__ == "__main__":
    main()
