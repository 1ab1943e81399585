"""Simulated exploration runs: ARNE, the wall follower and a trace file (``simulate run``).

The same :class:`~thesis_lib.robot.explore.Explorer` drives a captured run through the
link (:mod:`thesis_lib.robot.capture`), so both write the same records; only the header's
``source`` (``simulated`` / ``serial``), ``t`` and ``true_pose`` differ.
"""

from __future__ import annotations

from pathlib import Path

from thesis_lib import trace
from thesis_lib.errors import InputError
from thesis_lib.robot.arne import ArneParams, SimulatedArne
from thesis_lib.robot.explore import Explorer, WallFollowParams


def start_pose(env, k: int):
    """Start pose ``k`` of ``env`` (its ``starts`` list), as an InputError if missing."""
    if not env.starts:
        raise InputError("the environment lists no start poses", path=env.path,
                         field="starts")
    if not 0 <= k < len(env.starts):
        raise InputError(f"start {k} does not exist (0..{len(env.starts) - 1})",
                         path=env.path, field="starts")
    return env.starts[k]


def simulate_run(env, start: int, steps: int, seed: int, out: str | Path, *, model=None,
                 arne: ArneParams | None = None, follow: WallFollowParams | None = None,
                 sonar=None, on_step=None, header_extra: dict | None = None,
                 policy=None, world=None) -> dict:
    """Write a simulated wall-following run of ``steps`` scans from start ``start``.

    Odometry begins at the true start pose (the operator puts the robot down there).
    ``sonar`` replaces the model world's sonar (e.g. ``sonar.physics.PhysicalSonar``), and
    ``header_extra`` adds header fields (the physical world records ``world`` and ``sonar``),
    and ``policy`` replaces the wall follower (:mod:`thesis_lib.robot.strategies`).
    ``world`` (a :class:`thesis_lib.sonar.worlds.World`) sets both the sonar and the
    header's world keys, in place of ``model``, ``sonar`` and ``header_extra``; without it
    the run is in the model world (the library's low-level default; the command line and
    the pipeline default to the physical world). Returns a summary: steps, moves, bumps,
    readings.
    """
    if world is not None:
        if sonar is not None or model is not None:
            raise ValueError("give either world or sonar/model")
        sonar = world.sonar(env)
        header_extra = {**world.header(), **(header_extra or {})}
    if steps < 1:
        raise InputError("must be at least 1", field="--steps")
    pose = start_pose(env, start)
    robot = SimulatedArne(env, pose, seed, arne, sonar=sonar, model=model)
    explorer = Explorer(pose, follow, policy=policy)
    header = trace.make_header("simulated", environment=env.name, seed=int(seed),
                               start=int(start), steps_planned=int(steps),
                               firmware=robot_firmware(), **(header_extra or {}))
    counts = {"moves": 0, "bumps": 0, "readings": 0}

    with trace.TraceWriter(out, header) as w:
        def emit(rec):
            w.write(rec)
            if rec["record"] == "move":
                counts["moves"] += 1
                counts["bumps"] += bool(rec.get("bumped"))
            else:
                counts["readings"] += len(rec["ranges"])

        n = explorer.run(robot, steps, emit, on_step=on_step)
        w.end(n, "completed")
    return {"out": str(out), "environment": env.name, "start": start, "seed": seed,
            "steps": n, **counts}


def robot_firmware() -> str:
    from thesis_lib.robot.arne import FIRMWARE

    return FIRMWARE
