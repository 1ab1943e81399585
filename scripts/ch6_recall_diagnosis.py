"""Chapter 6 diagnosis: what each firing place unit recalls in the water maze (issue 17).

Trains the water-maze hippocampus as ``thesis watermaze`` does (same seeds, same control
system), then runs test trials and prints, at every recall-mode step with units firing,
each firing unit's score, the error of the goal it recalls (m, against the room's goal)
and the distance from the robot to the place the unit was trained (m, true positions).
With ``--angles`` it also prints every step's rotational-angle error and the per-angle
running averages of the units firing at the correct and at the best angle.

It is how the measurements of issue 17's fifth pass in docs/decisions.md (chapter 6) were
made; nothing in the pipeline imports it. Simulated data only.

    python scripts/ch6_recall_diagnosis.py --seed 1 --trials 0,4
"""

from __future__ import annotations

import argparse
import copy
import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--trials", default="0,1,2,3,4,5",
                    help="comma-separated test-start indices (default all six)")
    ap.add_argument("--train-steps", type=int, default=120)
    ap.add_argument("--max-steps", type=int, default=60)
    ap.add_argument("--angles", action="store_true",
                    help="also print every step's angle error and running averages")
    args = ap.parse_args(argv)

    from thesis_lib.experiments.ch6 import WaterMazeParams, angle_error, to_world
    from thesis_lib.experiments.runs import child_seeds
    from thesis_lib.hippocampus.control import run_session
    from thesis_lib.hippocampus.frames import from_egocentric
    from thesis_lib.hippocampus.modes import RECALL
    from thesis_lib.hippocampus.place import Hippocampus
    from thesis_lib.robot.arne import SimulatedArne
    from thesis_lib.world import load_environment

    params = WaterMazeParams()
    env = load_environment("watermaze")
    seeds = child_seeds(args.seed, 2 + len(env.starts) + params.extra_starts)
    train_start = ((env.goal[0], env.goal[1], 0.0) if params.train_at_goal  # as water_maze
                   else env.starts[params.train_start_index])
    hip = Hippocampus(params.hippocampus)
    train = run_session(env, train_start, hip, args.train_steps, seeds[0],
                        params=params.control, world=params.world)
    trained_at = {i.trained: train.true_poses[t, :2] for t, i in enumerate(train.infos)
                  if i.trained >= 0}
    goal = np.asarray(env.goal[:2], float)
    n = hip.params.head_directions
    print(f"simulated; seed {args.seed}: {hip.trained} units trained in "
          f"{args.train_steps} steps")
    for k in (int(s) for s in args.trials.split(",")):
        st = env.starts[k]
        robot = SimulatedArne(env, st, seeds[2 + k], sonar=params.world.sonar(env))
        where = {"xy": np.asarray(st[:2], float)}  # the true position at this step's scan
        correct = int(round(((train.system.phi + st[2] - train_start[2]) % (2 * np.pi))
                            * n / (2 * np.pi))) % n
        print(f"== start {k} {tuple(st)}; correct angle index {correct}")

        def on_step(step, info, system, _st=st, _where=where, _correct=correct,
                    _robot=robot):
            here = _where["xy"]
            _where["xy"] = _robot.true_pose[:2].copy()  # after this step's move
            err = np.degrees(angle_error(info.phi, _st, train.system.phi, train_start))
            if args.angles:
                avg = system.angle_avg
                top = int(np.argmax(avg))
                print(f"{step:3d} {info.mode:11s} lines {info.lines} firing "
                      f"{len(info.firing):2d} angle error {err:+5.0f} deg; average at "
                      f"correct {avg[_correct]:.2f}, best {top} {avg[top]:.2f}")
            if info.mode != RECALL or not len(info.firing):
                return
            h = system.hippocampus
            sc, offs, disp = h.scores_at(system.hippocampus_lines(), system.mapper.grid(),
                                         system.x[:2], [system.phi], poses=True)
            rows = []
            for u in info.firing:
                u = int(u)
                xy, phi = h.matched_pose(system.x[:2], system.phi, offs[0, u], disp[0, u])
                if not np.isfinite(h.goals[u]).all():
                    continue
                g = to_world(from_egocentric(h.goals[u][None], xy, phi), _st)[0]
                rows.append((float(sc[0, u]), u, float(np.hypot(*(g - goal))),
                             float(np.hypot(*(trained_at[u] - here)))))
            rows.sort(key=lambda r: -r[0])
            cells = "; ".join(f"unit {u} score {s:.2f} goal off {e:.2f} m trained "
                              f"{d:.2f} m away" for s, u, e, d in rows)
            print(f"{step:3d} recall, angle error {err:+.0f} deg: {cells}")

        res = run_session(env, st, copy.deepcopy(hip), args.max_steps, seeds[2 + k],
                          params=params.control, world=params.world, stop_at_goal=True,
                          on_step=on_step, robot=robot)
        print(f"start {k}: " + (f"reached at step {res.goal_step}" if res.goal_step
                                is not None else f"not reached in {args.max_steps} steps"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
