"""Chapter 6's localisation in closed loop (issue 17, deliverable 2): the water maze's
120-step training run, the EKF's pose against odometry alone (simulated)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.hippocampus.control import ControlParams, run_session
from thesis_lib.hippocampus.place import Hippocampus
from thesis_lib.world import load_environment


def training_errors(seed: int, params: ControlParams | None = None) -> tuple[float, float]:
    """Mean position error (m) of the pose estimate and of the odometry over the run."""
    env = load_environment("watermaze")
    start = (env.goal[0], env.goal[1], 0.0)
    odo = []
    res = run_session(env, start, Hippocampus(), 120, seed, params=params or ControlParams(),
                      on_step=lambda k, info, system: odo.append(system._prev_odo[:2].copy()))
    truth = res.true_poses[:, :2]

    def err(xy):
        return float(np.hypot(*(geometry.to_world(start, np.array(xy)) - truth).T).mean())

    return err([i.pose[:2] for i in res.infos]), err(odo)


@pytest.mark.slow
def test_water_maze_training_run_is_localised_within_0_1m_and_beats_odometry():
    seed = int(np.random.SeedSequence(1).spawn(1)[0].generate_state(1)[0])  # as water_maze
    ekf, odo = training_errors(seed)
    assert ekf < 0.1 and ekf < 0.5 * odo


def test_without_localisation_the_pose_is_the_odometry():
    """The measure itself: with the EKF off, the estimate is the odometry (a short run)."""
    env = load_environment("watermaze")
    start = (env.goal[0], env.goal[1], 0.0)
    odo = []
    params = dataclasses.replace(ControlParams(), localise=False)
    res = run_session(env, start, Hippocampus(), 5, 3, params=params,
                      on_step=lambda k, info, system: odo.append(system._prev_odo.copy()))
    assert np.allclose([i.pose for i in res.infos], odo)
