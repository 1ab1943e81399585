"""Speed of Lee and Recce's map quality metric (4.5.6): one map of the walls room.

The target (issue 5) is at most 50 ms for one map, on one core. Prints milliseconds for
preparing a room's test journeys (once per room) and for scoring one map, and the
full ``assess`` (quality plus the modern measures).

    .venv/bin/python benchmarks/bench_quality.py
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from thesis_lib.mapping import quality  # noqa: E402
from thesis_lib.mapping.mapfile import SonarMap, wall  # noqa: E402
from thesis_lib.world import Environment, load_environment  # noqa: E402


def best_of(fn, repeat: int = 20) -> float:
    """Fastest of ``repeat`` calls, in milliseconds."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> None:
    env = load_environment("walls")
    open_room = Environment(env.name, "", [w for w in env.walls
                                           if not w.id.startswith("divider")],
                            env.cylinders, env.edges, env.starts)
    robot = SonarMap("leerecce", 0, [wall(w.a, w.b) for w in open_room.walls],
                     open_room.ideal_grid())
    js = quality.make_journeys(env)
    q = quality.map_quality(robot.grid, js)
    print(f"walls: {len(js.points)} journey points, {len(js.pairs)} test journeys; "
          f"map without the divider scores {q[0]:.3f}")
    rows = [("prepare journeys (per room)", lambda: quality.make_journeys(env)),
            ("map quality of one map", lambda: quality.map_quality(robot.grid, js)),
            ("assess one map (all measures)", lambda: quality.assess(robot, env, js)),
            ("assess one map from scratch", lambda: quality.assess(robot, env))]
    for label, fn in rows:
        print(f"{label + ':':<36}{best_of(fn):7.2f} ms")


if __name__ == "__main__":
    main()
