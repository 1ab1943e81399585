"""Issue 17: behaviour that chapter 6's robot needs beyond the thesis's letter.

- The search round a recalled goal (``ControlParams.search_points``): a provisional goal
  recalled 0.35 m from the platform is not given up on arrival; the robot looks round it
  and the camera sees it on a goal-directed move.
- The wall follower counts only turning round an object as circling
  (``WallFollowParams.circle_direction``): it follows room B's walls round the divider
  instead of looping in the bay between the west wall and the divider.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.experiments import ch6
from thesis_lib.hippocampus.control import ControlParams, ControlSystem, run_session
from thesis_lib.hippocampus.modes import RECALL
from thesis_lib.hippocampus.place import Hippocampus
from thesis_lib.robot.arne import SimulatedArne
from thesis_lib.robot.explore import Explorer, WallFollowParams
from thesis_lib.world import load_environment

START = (1.2, 0.8, 0.0)  # in the water-maze room, 1.7 m from the platform


def recall_trial(offset, params: ControlParams, steps: int = 14, drift=None):
    """ARNE in recall mode with a provisional goal ``offset`` (m, room frame) from the
    platform and no place units (nothing else recalls a goal), driven by the closed loop of
    the water-maze trials until the camera sees it: ``(SessionResult, measures)``. With
    ``drift`` the goal jumps to and fro by it after every step of a search."""
    env = load_environment("watermaze")
    system = ControlSystem(Hippocampus(), params)
    system.mode = RECALL
    goal_room = np.asarray(env.goal, float) + np.asarray(offset, float)
    system.overlay.goal = geometry.to_robot(np.asarray(START), goal_room[None])[0]
    jump = None if drift is None else np.asarray(drift, float)

    def move_goal(k, info, sys_):
        nonlocal jump
        if jump is not None and sys_._search_anchor is not None:
            jump = -jump  # the search restarts round it at the next step
            sys_.overlay.goal = sys_.overlay.goal + jump

    res = run_session(env, START, system.hippocampus, steps, 3, system=system,
                      stop_at_goal=True, on_step=move_goal)
    return res, ch6.trial_measures(res, env.goal, START)


def searched_steps(res) -> list[int]:
    return [i.step for i in res.infos if i.searching]


# across the line of approach from START, so the way there passes the camera's 0.25 m
@pytest.mark.parametrize("offset", [(-0.19, 0.30), (0.19, -0.30), (-0.21, 0.34)])
def test_a_goal_recalled_035_m_off_is_found_by_the_search_round_it(offset):
    res, m = recall_trial(offset, ControlParams())
    assert m["reached"], "the camera never saw ARNE"
    # the arrival was a planned move of the search
    assert m["goal_directed_arrival"] and m["arrival_in_search"]
    assert res.system.overlay.counts.goals_disproved == 0


def test_without_the_search_a_goal_recalled_035_m_off_is_disproved_and_missed():
    params = dataclasses.replace(ControlParams(), search_points=0)
    res, m = recall_trial((-0.19, 0.30), params, steps=8)
    assert res.system.overlay.counts.goals_disproved == 1
    assert not searched_steps(res)
    assert not m["goal_directed_arrival"]  # never reached by a goal-directed move


def test_the_search_gives_up_where_there_is_no_platform():
    """A goal recalled 1.2 m off (a wrong angle's twin) is searched round, then disproved:
    the search is bounded, it does not sweep the room."""
    res, _ = recall_trial((-1.2, 0.0), ControlParams(), steps=16)
    searched = searched_steps(res)
    assert searched and res.system.overlay.counts.goals_disproved >= 1
    assert len(searched) <= ControlParams().search_points + 2


def test_a_goal_that_keeps_moving_is_searched_round_for_a_bounded_number_of_moves():
    """A pooled goal that moves more than goal_exclusion restarts the ring; the search
    still ends (search_max_moves) and the goal is disproved."""
    res, _ = recall_trial((-1.2, 0.0), ControlParams(), steps=60, drift=(0.4, 0.0))
    assert res.system.overlay.counts.goals_disproved >= 1
    # without the bound the same goal is searched round to the end
    endless = dataclasses.replace(ControlParams(), search_max_moves=10 ** 6)
    res, _ = recall_trial((-1.2, 0.0), endless, steps=60, drift=(0.4, 0.0))
    assert res.system.overlay.counts.goals_disproved == 0


def test_a_bump_on_the_way_to_a_search_point_drops_that_point():
    from thesis_lib.robot.explore import Command

    system = ControlSystem(Hippocampus(), ControlParams())
    a, b = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    system._search_anchor, system._search_left = np.zeros(2), [a, b]
    cmd = Command.forward(0.3)
    system._plan, system._plan_source = [cmd], "goal"
    system.outcome(cmd, 0.1, bumped=True)
    assert system._plan == [] and len(system._search_left) == 1
    assert system._search_left[0] is b


def test_the_pooled_goal_forgets_a_vote_goal_memory_steps_old():
    from thesis_lib.hippocampus.recall import Overlay, RecallParams

    none = (np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0))
    for later, want in ((4, [1.0, 0.5]), (5, [2.0, 1.0])):
        ov = Overlay(RecallParams(goal_memory=5))
        ov.now = 0
        ov.merge(*none, np.array([[0.0, 0.0]]), np.zeros((0, 2, 2)), None)
        ov.now = later
        ov.merge(*none, np.array([[2.0, 1.0]]), np.zeros((0, 2, 2)), None)
        assert ov.goal.tolist() == want  # 4 steps on: both pooled; 5 on: the old one gone


def room_b_path(direction: int | None = None, steps: int = 60) -> np.ndarray:
    env = load_environment("room-b")
    start = env.starts[0]
    robot = SimulatedArne(env, start, 1454127163)
    params = WallFollowParams() if direction is None else \
        dataclasses.replace(WallFollowParams(), circle_direction=direction)
    ex = Explorer(np.asarray(start, float), params)
    path = []
    ex.run(robot, steps, lambda rec: path.append(rec["true_pose"][:2])
           if rec["record"] == "scan" else None)
    return np.array(path)


def test_the_follower_goes_round_room_bs_divider():
    """Room B (6.4): a 1.5 m bay between the west wall and a divider from the north wall.
    Going round its three inside corners turns the robot by 270 degrees in 12 steps; a
    follower that takes that for circling drives back into the bay and loops there."""
    def halves(path):
        east_of_divider = (path[:, 0] > 2.2) & (path[:, 1] > 1.9)
        in_bay = (path[:, 0] < 2.0) & (path[:, 1] > 1.5)
        return bool(in_bay.any()), bool(east_of_divider.any())

    assert halves(room_b_path()) == (True, True)
    assert halves(room_b_path(0)) == (True, False)  # the check either way: stuck in the bay


def test_the_provisional_goal_pools_the_goals_recalled_over_the_last_steps():
    """Issue 17: alternate steps' units recalled goals 2 m apart and the robot stepped to
    and fro between them; pooled over 5 steps the goal holds still."""
    from thesis_lib.hippocampus.recall import Overlay, RecallParams

    def goal_after(memory):
        ov = Overlay(RecallParams(goal_memory=memory))
        none = (np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0))
        for step, goals in enumerate(([[2.0, 0.5], [2.1, 0.5], [2.2, 0.6]], [[0.0, 0.6]],
                                      [[2.1, 0.55], [2.0, 0.6], [2.2, 0.5]], [[0.0, 0.6]])):
            ov.now = step
            ov.merge(*none, np.array(goals), np.zeros((0, 2, 2)), None)
        return ov

    pooled, alone = goal_after(5), goal_after(1)
    assert np.hypot(*(pooled.goal - [2.1, 0.55])) < 0.1
    assert alone.goal.tolist() == [0.0, 0.6]  # this step's unit only
    pooled.disprove_goal()
    assert pooled.goal is None and pooled.goal_votes == []
    # votes older than goal_memory steps drop out
    pooled.now = 10
    pooled.merge(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0), np.array([[1.0, 1.0]]),
                 np.zeros((0, 2, 2)), None)
    assert pooled.goal.tolist() == [1.0, 1.0]
