"""The simulated hippocampus of chapter 6: frames, place units, recall, modes (6.1-6.3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.hippocampus import control
from thesis_lib.hippocampus.frames import (
    LocalMap,
    camera_sees,
    egocentric_map,
    from_egocentric,
    room_map,
    to_egocentric,
)
from thesis_lib.hippocampus.modes import (
    EXPLORATION,
    ORIENTATION,
    RECALL,
    ModeParams,
    RunningAverage,
    next_mode,
)
from thesis_lib.hippocampus.place import Hippocampus, HippocampusParams, overlap_matrix
from thesis_lib.hippocampus.recall import Overlay
from thesis_lib.mapping.features import overlap
from thesis_lib.mapping.grid import FREE, OCCUPIED, UNKNOWN, Grid
from thesis_lib.mapping.leerecce import LeeRecceParams, extract_rcds
from thesis_lib.world import load_environment

STEP = 2 * np.pi / 32  # the head-direction search's step (6.3)
HP = HippocampusParams()  # the stored maps' lattice: resolution and window (6.1.3)


def _posed(fake):
    """A mock of ``Hippocampus.scores_at`` from one returning scores ``(P, U)`` only: with
    ``poses``, every unit matched at the given pose (no angle offset, no shift)."""
    def scores_at(ln, g, xy, phis, poses=False):
        s = fake(ln, g, xy, phis)
        return (s, np.zeros(s.shape), np.zeros(s.shape + (2,))) if poses else s
    return scores_at


def room_map_of(name: str):
    """A room's "perfect map-maker" map: its walls as lines and its ideal free-space map."""
    env = load_environment(name)
    return env, np.stack([env.wall_a, env.wall_b], axis=1), env.ideal_grid()


def rotated_frame(lines, grid: Grid, alpha: float):
    """The same map as a map-maker whose frame is turned by ``alpha`` (rad) would hold it:
    ``p' = R(-alpha) p``; the grid is resampled onto an axis-aligned grid of that frame."""
    rot_lines = (lines.reshape(-1, 2) @ geometry.rotation(-alpha).T).reshape(-1, 2, 2)
    corners = grid.origin + np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) * \
        np.array(grid.shape[::-1]) * grid.resolution
    c = corners @ geometry.rotation(-alpha).T
    g = Grid.covering(c.min(axis=0), c.max(axis=0), grid.resolution, margin=0.1)
    back = g.centres() @ geometry.rotation(alpha).T
    i, j, ok = grid.cell_of(back)
    flat = g.marks.ravel()
    flat[ok] = grid.marks[i[ok], j[ok]]
    return rot_lines, g


# ---- figure 6.1 and the coordinate conversion (6.1.3) ------------------------------------
def test_overlap_matrix_is_figure_6_1s_function():
    rng = np.random.default_rng(3)
    a = rng.uniform(-2, 2, (25, 2, 2))
    b = rng.uniform(-2, 2, (15, 2, 2))
    b[:6] = a[:6] + rng.normal(0, 0.03, (6, 2, 2))  # some nearly collinear pairs
    want = np.array([[overlap(x, y) for y in b] for x in a])
    assert np.allclose(overlap_matrix(a, b), want, atol=1e-12)
    # a line overlapping half of a twice-as-long collinear line (figure 6.1: omega = 0.5)
    assert overlap_matrix([[[0, 0], [1, 0]]], [[[0, 0], [2, 0]]])[0, 0] == pytest.approx(0.5)


def test_egocentric_conversion_inverts_and_is_robot_centred():
    xy, phi = np.array([1.2, -0.4]), 0.7
    p = np.array([[1.2, -0.4], [2.2, -0.4], [0.0, 3.0]])
    q = to_egocentric(p, xy, phi)
    assert np.allclose(q[0], 0.0)  # the robot is at the origin
    assert np.allclose(q[1], [np.cos(phi), np.sin(phi)])  # rotated by phi
    assert np.allclose(from_egocentric(q, xy, phi), p)


def test_stored_map_returns_to_room_coordinates():
    _env, lines, grid = room_map_of("room-a")
    xy, phi = np.array([0.5, 0.5]), 1.1
    local = egocentric_map(lines, grid, np.array([2.0, 1.0]), xy, phi, HP.resolution,
                           HP.window)
    back_lines, centres, marks, goal = room_map(local, xy, phi, HP.resolution)
    assert np.allclose(back_lines, lines)
    assert np.allclose(goal, [2.0, 1.0])
    # every returned cell centre lies in a cell of the original map with the same mark
    i, j, ok = grid.cell_of(centres)
    assert ok.mean() > 0.99
    assert (grid.marks[i[ok], j[ok]] == marks[ok]).mean() > 0.97


def test_camera_sees_the_robot_passing_under_it():
    assert camera_sees([0, 0], [1, 0], [0.5, 0.1], 0.15)  # passes under mid-move
    assert not camera_sees([0, 0], [1, 0], [0.5, 0.2], 0.15)
    assert not camera_sees([0, 0], [1, 0], None, 0.15)


# ---- place units (6.2.1) -----------------------------------------------------------------
def test_place_unit_fires_for_own_map_a_fragment_but_not_the_other_room():
    env_a, la, ga = room_map_of("room-a")
    env_b, lb, gb = room_map_of("room-b")
    xa = np.array(env_a.starts[0][:2])
    hip = Hippocampus()
    own = egocentric_map(la, ga, None, xa, 0.0, HP.resolution, HP.window)
    unit = hip.train(own)
    assert unit.state == "trained" and hip.trained == 1
    # its own map, same frame: the input is a subset of the stored map
    assert hip.scores(own)[0] == pytest.approx(1.0)
    assert hip.firing(own)[0]
    # a large fragment: the cells within 2 m of the robot and three of the walls
    near = np.hypot(*((own.cells + 0.5) * 0.1).T) < 2.0
    fragment = LocalMap(own.lines[:3], own.cells[near], own.marks[near])
    assert 0.3 < near.mean() < 0.9
    assert hip.scores(fragment)[0] > 0.9
    assert hip.firing(fragment)[0]
    # the other room, seen from any of its starts and at any of the 32 angles: silent
    for start in env_b.starts:
        _phi, scores, counts = hip.search(lb, gb, None, np.array(start[:2]))
        assert counts.max() == 0
        assert scores[0] < HippocampusParams().fire_threshold


def test_trained_unit_is_never_altered():
    env, lines, grid = room_map_of("room-a")
    hip = Hippocampus()
    first = egocentric_map(lines, grid, None, np.array(env.starts[0][:2]), 0.0,
                           HP.resolution, HP.window)
    hip.train(first)
    before = hip.scores(first)[0]
    hip.train(egocentric_map(lines[:2], grid, None, np.array(env.starts[1][:2]), 0.0,
                             HP.resolution, HP.window))
    assert hip.trained == 2
    assert hip.scores(first)[0] == before
    first.lines[:] = 0.0  # the unit stored a copy
    assert np.allclose(hip.units[0].stored.lines[0], to_egocentric(
        lines[0], env.starts[0][:2], 0.0))


def test_naive_units_run_out():
    env, lines, grid = room_map_of("room-a")
    hip = Hippocampus(HippocampusParams(capacity=1))
    local = egocentric_map(lines, grid, None, np.array(env.starts[0][:2]), 0.0,
                           HP.resolution, HP.window)
    assert hip.naive == 1 and hip.train(local) is not None
    assert hip.naive == 0 and hip.train(local) is None


@pytest.mark.parametrize("alpha", [0.0, 4 * STEP, -11 * STEP, 1.0, 2.5, -2.0])
def test_head_direction_search_recovers_a_rotation(alpha):
    env, lines, grid = room_map_of("room-a")
    x = np.array(env.starts[0][:2])
    hip = Hippocampus()
    hip.train(egocentric_map(lines, grid, None, x, 0.0, HP.resolution, HP.window))
    rl, rg = rotated_frame(lines, grid, alpha)
    rx = geometry.rotation(-alpha) @ x
    phi, scores, counts = hip.search(rl, rg, None, rx)
    assert abs(float(geometry.wrap_angle(phi - alpha))) <= STEP + 1e-9
    assert len(counts) == 32
    if abs(alpha / STEP - round(alpha / STEP)) < 1e-9:  # on the search's grid: it fires
        assert counts.max() == 1 and scores[0] > 0.6
        assert abs(float(geometry.wrap_angle(phi - alpha))) < 1e-9


# ---- recall: provisional elements (6.2.1) -------------------------------------------------
def test_provisional_line_cut_by_a_sonar_reading_is_deleted():
    ov = Overlay()
    ov.lines = np.array([[[1.0, -0.5], [1.0, 0.5]],  # crossed by the beam at 1 m
                         [[2.5, -0.5], [2.5, 0.5]],  # beyond the echo at 2 m
                         [[1.0, 2.0], [1.0, 3.0]]])  # off the beam
    rcds = extract_rcds(np.array([0.0, np.pi / 2]), np.array([2.0, np.nan]),
                        LeeRecceParams().rcd_tolerance, LeeRecceParams().max_range)
    ov.contradict(None, np.zeros((0, 2, 2)), [0.0, 0.0], 0.0, rcds)
    assert ov.lines.shape[0] == 2
    assert np.allclose(ov.lines[:, 0, 0], [2.5, 1.0])
    assert ov.counts.lines_cut == 1


def test_returned_elements_with_a_confirmed_counterpart_are_ignored():
    grid = Grid.empty([0.0, 0.0], (10, 10))
    grid.marks[2, 3] = FREE  # confirmed cell (i=2, j=3): centre (0.35, 0.25)
    conf = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    ov = Overlay()
    ov.merge(np.array([[[0.1, 0.01], [0.9, 0.01]], [[0.0, 0.5], [1.0, 0.9]]]),
             np.array([[0.35, 0.25], [0.55, 0.25]]), np.array([OCCUPIED, OCCUPIED]),
             np.zeros((0, 2)), conf, grid)
    assert len(ov.lines) == 1 and ov.counts.lines_ignored == 1
    assert ov.cells.tolist() == [[2, 5]] and ov.counts.cells_ignored == 1
    merged = ov.merged_grid(grid)
    i, j, _ = merged.cell_of(np.array([[0.35, 0.25], [0.55, 0.25]]))
    assert merged.marks[i[0], j[0]] == FREE and merged.confirmed[i[0], j[0]]
    assert merged.marks[i[1], j[1]] == OCCUPIED and not merged.confirmed[i[1], j[1]]
    # the map-maker marks the provisional cell: the provisional mark goes
    grid.marks[2, 5] = FREE
    ov.contradict(grid, conf)
    assert len(ov.cells) == 0 and ov.counts.cells_overwritten == 1
    # and a confirmed line that merges with the provisional one drops it
    ov.contradict(grid, np.array([[[0.0, 0.5], [1.0, 0.9]]]))
    assert len(ov.lines) == 0 and ov.counts.lines_dropped == 1


def test_provisional_elements_are_never_sent_to_the_hippocampus():
    env, lines, grid = room_map_of("room-a")
    hip = Hippocampus()
    hip.train(egocentric_map(lines, grid, None, np.array(env.starts[0][:2]), 0.0,
                             HP.resolution, HP.window))
    seen = []
    real_scores, real_at = hip.scores, hip.scores_at
    hip.scores = lambda local: (seen.append(local.lines.copy()), real_scores(local))[1]
    hip.scores_at = lambda ln, g, xy, phis, **kw: (seen.append(np.array(ln)),
                                                   real_at(ln, g, xy, phis, **kw))[1]
    # without the 2-line gate, so that the empty map is scored at all
    system = control.ControlSystem(hip, control.ControlParams(gate_all_modes=False))
    system.overlay.lines = np.array([[[5.0, 5.0], [6.0, 5.0]]])
    system.overlay.cells = np.array([[50, 50]])
    system.overlay.marks = np.array([OCCUPIED], np.uint8)
    system.mode = EXPLORATION  # scores at the fixed angle
    system.process_scan([0.0, 0.0, 0.0], np.radians(np.arange(0, 360, 18)),
                        np.full(20, np.nan))
    system.mode = ORIENTATION  # the 32-angle search
    system.process_scan([0.0, 0.0, 0.0], np.radians(np.arange(0, 360, 18)),
                        np.full(20, np.nan))
    assert seen and all(len(x) == 0 for x in seen)  # the map-maker has no line yet
    local = system.local_map()
    assert len(local.lines) == 0 and len(local.cells) < 5
    assert not any((c == [50, 50]).all() for c in local.cells)


# ---- behavioural modes (6.3, figure 6.4) --------------------------------------------------
def test_running_average():
    a = RunningAverage(ModeParams().keep)
    assert a.update(1.0) == pytest.approx(0.3)
    assert a.update(1.0) == pytest.approx(0.7 * 0.3 + 0.3)


def test_mode_transitions_at_the_thesis_thresholds():
    p = ModeParams()
    o = ORIENTATION
    # orientation -> exploration: map quality >= 0.4, >= 2 lines, recall quality <= 1.0
    assert next_mode(o, 0.4, 0.0, 2, p) == EXPLORATION
    assert next_mode(o, 0.4, 1.0, 2, p) == EXPLORATION  # both hold at exactly 1.0
    assert next_mode(o, 0.3999, 0.0, 2, p) == ORIENTATION
    assert next_mode(o, 0.9, 0.0, 1, p) == ORIENTATION
    # orientation -> recall: map quality >= 0.2, >= 2 lines, recall quality >= 1.0
    assert next_mode(o, 0.2, 1.0, 2, p) == RECALL
    assert next_mode(o, 0.3, 1.0001, 2, p) == RECALL
    assert next_mode(o, 0.1999, 5.0, 2, p) == ORIENTATION
    assert next_mode(o, 0.2, 0.9999, 2, p) == ORIENTATION
    assert next_mode(o, 0.5, 5.0, 1, p) == ORIENTATION
    assert next_mode(o, 0.5, 1.0001, 2, p) == RECALL
    # exploration -> recall: recall quality > 3.0
    assert next_mode(EXPLORATION, 0.0, 3.0, 0, p) == EXPLORATION
    assert next_mode(EXPLORATION, 0.0, 3.0001, 0, p) == RECALL
    # recall is kept
    assert next_mode(RECALL, 0.0, 0.0, 0, p) == RECALL
    with pytest.raises(ValueError):
        next_mode("sleep", 0, 0, 0, p)


def test_goal_commands_head_straight_for_a_goal_in_free_space():
    hip = Hippocampus()
    system = control.ControlSystem(hip)
    system.x = np.array([0.05, 0.05, 0.0])
    system._last_scan = (np.radians(np.arange(0, 360, 18)), np.full(20, np.nan))
    g = Grid.empty([-1.0, -1.0], (30, 30))
    g.marks[:] = FREE
    cmds = system.goal_commands(g, np.array([0.05, 1.05]))
    assert [c.kind for c in cmds] == ["turn", "forward"]
    assert cmds[0].value == pytest.approx(np.pi / 2, abs=0.02)
    assert cmds[1].value == pytest.approx(0.3, abs=0.011)
    assert UNKNOWN == 0  # unknown cells are not free space: the planner avoids them


# ---- orientation that settles (6.3, issue 17) ---------------------------------------------
def _system_with_units(n_units=3, params: HippocampusParams | None = None):
    env, lines, grid = room_map_of("room-a")
    hip = Hippocampus(params)
    for _ in range(n_units):
        hip.train(egocentric_map(lines, grid, None, np.array(env.starts[0][:2]), 0.0,
                                 HP.resolution, HP.window))
    system = control.ControlSystem(hip)
    system.x = np.array([0.0, 0.0, 0.0])
    return system, lines, grid


def test_orientation_keeps_the_angle_with_the_best_running_average():
    system, lines, grid = _system_with_units(3)
    n = system.hippocampus.params.head_directions
    steps = []

    def fake_scores(ln, g, xy, phis):
        s = np.zeros((n, 3))
        s[steps[-1]] = 0.9  # every unit fires at this step's angles only
        return s

    system.hippocampus.scores_at = _posed(fake_scores)
    for _ in range(2):
        steps.append([5])  # 3 units fire at angle 5
        system._orient(lines, grid)
    assert system.phi == pytest.approx(5 * STEP)
    steps.append([9])  # one step where another angle fires (a chance match)
    system._orient(lines, grid)
    # angle 5's average (0.7 * 1.53) still beats angle 9's (0.3 * 3): it is kept
    assert system.angle_avg[5] == pytest.approx(1.071) and system.angle_avg[9] == \
        pytest.approx(0.9)
    assert system.phi == pytest.approx(5 * STEP)
    steps.append([9])
    system._orient(lines, grid)  # angle 9 now fires steadily: it takes over
    assert system.phi == pytest.approx(9 * STEP)


def test_no_firing_is_counted_before_the_map_has_two_lines():
    system, _lines, _grid = _system_with_units(1)
    system.x = None  # a fresh visit
    called = []
    system.hippocampus.scores_at = _posed(lambda *a: called.append(1) or np.ones((32, 1)))
    for k in range(4):
        info = system.process_scan([0.3 * k, 0.0, 0.0], np.radians(np.arange(0, 360, 18)),
                                   np.full(20, np.nan))
        assert info.mode == ORIENTATION and info.recall_quality == 0.0
    assert not called and not system.angle_avg.any()


def test_a_disproved_goal_may_be_recalled_again_later():
    ov = Overlay()
    ov.merge(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0), np.array([[1.0, 1.0]]),
             np.zeros((0, 2, 2)), None)
    ov.disprove_goal()
    assert ov.goal is None
    for now in (1, 2):
        ov.now = now
        ov.merge(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0), np.array([[1.05, 1.0]]),
                 np.zeros((0, 2, 2)), None)
        assert ov.goal is None  # just disproved: ignored for a few steps
    ov.now = ov.params.exclusion_steps
    ov.merge(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0), np.array([[1.05, 1.0]]),
             np.zeros((0, 2, 2)), None)
    assert ov.goal is not None and ov.goal[0] == pytest.approx(1.05)


# ---- the order of storing and scoring, and recognition in exploration (issue 17) ---------
def _exploring_system(store_before_scoring=True, explore_search=True, n_units=0):
    # the thesis's score at the given pose, of the (mocked) local map
    system, lines, grid = _system_with_units(n_units, HippocampusParams(
        angle_subdivisions=1, shift_cells=0))
    system.params = control.ControlParams(store_before_scoring=store_before_scoring,
                                          explore_search=explore_search)
    system.mode = EXPLORATION
    system.x = None
    env, room_lines, room_grid = room_map_of("room-a")
    here = np.array(env.starts[0][:2])
    system.hippocampus_lines = lambda: lines  # the map-maker's established lines
    system.local_map = lambda phi=None, grid=None: egocentric_map(
        room_lines, room_grid, None, here, 0.0 if phi is None else phi, HP.resolution, HP.window)
    return system


def _one_step(system):
    return system.process_scan([0.0, 0.0, 0.0], np.radians(np.arange(0, 360, 18)),
                               np.full(20, np.nan))


def test_exploration_stores_before_scoring_so_a_unit_fires_where_it_was_trained():
    info = _one_step(_exploring_system(store_before_scoring=True))
    assert info.trained == 0 and list(info.firing) == [0]  # its own map scores 1.0
    info = _one_step(_exploring_system(store_before_scoring=False))
    assert info.trained == 0 and len(info.firing) == 0  # first scored at the next step


def test_exploration_in_a_known_room_at_a_wrong_angle_turns_to_recall_at_the_right_one():
    system = _exploring_system(n_units=4)
    n = system.hippocampus.params.head_directions
    system.hippocampus.scores = lambda local: np.zeros(system.hippocampus.trained)

    def fake_scores(ln, g, xy, phis):
        s = np.zeros((n, system.hippocampus.trained))
        s[7, :4] = 0.9  # the 4 units of the earlier visit fire at angle 7 only
        return s

    system.hippocampus.scores_at = _posed(fake_scores)
    modes = []
    for _ in range(8):
        modes.append(_one_step(system).mode)
    # 4 units of an earlier visit at another angle: recall mode's revision rule (an average
    # of at least 1.0, 0.5 above the current angle's) holds after one step
    assert modes[0] == RECALL and system.phi == pytest.approx(7 * STEP)
    # units stored on this visit do not count: they were stored at this visit's angle
    system = _exploring_system(n_units=4)
    system._units_before = 0
    system.hippocampus.scores = lambda local: np.zeros(system.hippocampus.trained)
    system.hippocampus.scores_at = _posed(fake_scores)
    assert all(_one_step(system).mode == EXPLORATION for _ in range(8))
    assert system.phi == 0.0
    system = _exploring_system(n_units=4, explore_search=False)
    system.hippocampus.scores = lambda local: np.zeros(system.hippocampus.trained)
    system.hippocampus.scores_at = _posed(fake_scores)
    assert all(_one_step(system).mode == EXPLORATION for _ in range(8))  # the thesis alone


def test_exploration_in_a_known_room_at_its_own_angle_turns_to_recall_by_orientations_rule():
    """Issue 17: the earlier visit's units fire at the current angle (0) -- 2 of them, so
    never above exploration's own 3.0 -- and at no other: orientation mode's rule (an
    average of at least 1.0, settled against the rivals) starts recall there."""
    def exploring(recognises, firing_units=2, rival=None):
        system = _exploring_system(n_units=4)
        system.params = dataclasses.replace(system.params, explore_recognises=recognises)
        n = system.hippocampus.params.head_directions
        system.hippocampus.scores = lambda local: np.zeros(system.hippocampus.trained)

        def fake_scores(ln, g, xy, phis):
            sc = np.zeros((n, system.hippocampus.trained))
            sc[0, :firing_units] = 0.9
            if rival is not None:
                sc[rival, :firing_units] = 0.9  # a twin angle as strong
            return sc

        system.hippocampus.scores_at = _posed(fake_scores)
        return [_one_step(system).mode for _ in range(8)], system

    modes, system = exploring(True)
    assert RECALL in modes and system.phi == 0.0
    assert modes.index(RECALL) <= 3  # 0.6, 1.02 after two steps: recall at the third
    modes, _ = exploring(False)
    assert RECALL not in modes  # only above 3.0, which 2 units never reach
    modes, _ = exploring(True, rival=16)
    assert RECALL not in modes  # tied with the 180 degree twin: not settled


def test_recall_at_a_wrong_angle_moves_to_the_angle_where_units_fire():
    """Recall mode keeps the per-angle averages (issue 17): a lock at a corner's 90 degree
    twin moves to the angle where the units fire, and what the wrong angle recalled goes."""
    def recalling(recall_search):
        system = _exploring_system(n_units=4)
        system.params = control.ControlParams(recall_search=recall_search)
        system.mode = RECALL
        system.hippocampus.scores = lambda local: np.zeros(system.hippocampus.trained)
        system.overlay.goal = np.array([1.0, 1.0])  # recalled at the wrong angle
        return system

    n = Hippocampus().params.head_directions

    def fake_scores(ln, g, xy, phis):
        s = np.zeros((n, 4))
        s[8, :3] = 0.9  # 3 units of the earlier visit fire at angle 8 only
        return s

    system = recalling(True)
    system.hippocampus.scores_at = _posed(fake_scores)
    phis = []
    for _ in range(4):
        info = _one_step(system)
        phis.append(info.phi)
        assert info.mode == RECALL
    assert phis[0] == 0.0  # one step's firing does not yet reach recall's threshold 1.0
    assert phis[-1] == pytest.approx(8 * STEP) and system.revisions == 1
    assert system.overlay.goal is None  # recalled at the rejected angle: dropped
    system = recalling(False)
    system.hippocampus.scores_at = _posed(fake_scores)
    assert all(_one_step(system).phi == 0.0 for _ in range(4))  # the thesis alone
    assert system.overlay.goal is not None


def test_a_disproved_goal_moves_the_angle_to_the_rival_where_units_fired():
    """Issue 17: at a rotational twin the robot reaches the twin's goal and the camera sees
    nothing; the angle that recalled that goal is discredited and the angle moves to the
    rival at which most units fired this visit (not to a neighbour of the wrong one)."""
    def arriving(revises):
        system = _exploring_system(n_units=4)
        # no search round the goal (search_points=0): the arrival disproves it at once
        system.params = control.ControlParams(disproved_goal_revises=revises, search_points=0)
        system.mode = RECALL
        system.x = np.array([1.0, 1.0, 0.0])
        system.overlay.goal = np.array([1.05, 1.0])  # within goal_reached: arrived
        system.overlay.lines = np.array([[[0.0, 0.0], [1.0, 0.0]]])  # recalled with it
        system.angle_evidence[[0, 1, 31]] = [9.0, 8.0, 7.0]  # the wrong angle and its band
        system.angle_evidence[16] = 3.0  # the correct one, 180 degrees away
        system.angle_evidence[12] = 2.0
        return system

    system = arriving(True)
    info = control.StepInfo(0, RECALL, 0.0, 0.0, 0.0, np.zeros(0, int), 0.0, 2, -1,
                            system.x.copy())
    system._decide(info)
    assert system.phi == pytest.approx(16 * STEP) and system.revisions == 1
    assert system.overlay.goal is None and len(system.overlay.lines) == 0
    # the goal the rival angle's units recalled is taken up at once (not one within the
    # exclusion radius of the goal just disproved)
    for remembered, taken in (([3.0, 0.5], True), ([1.1, 1.0], False)):
        system = arriving(True)
        system._angle_goal[16] = np.array(remembered)
        system._decide(info)
        assert system.phi == pytest.approx(16 * STEP)
        assert (system.overlay.goal is not None) == taken
        if taken:
            assert system.overlay.goal.tolist() == remembered
    system = arriving(True)
    system._decide(info)
    assert system.discredited[[31, 0, 1]].all() and not system.discredited[16]
    # a second disproved goal at 16 moves on to the next rival, 12
    system.overlay.goal = system.x[:2].copy()
    system._decide(info)
    assert system.phi == pytest.approx(12 * STEP) and system.revisions == 2
    # a discredit lasts discredit_steps time steps: then the angle may be revised to again
    system.steps += system.params.discredit_steps
    assert not system.discredited.any()
    # the thesis alone: the goal is deleted, the angle stays
    system = arriving(False)
    system._decide(info)
    assert system.phi == 0.0 and system.revisions == 0 and system.overlay.goal is None


def test_discrediting_every_angle_with_firing_clears_the_marks_and_keeps_the_angle():
    system = _exploring_system(n_units=4)
    system.mode = RECALL
    system.angle_evidence[[0, 1]] = [5.0, 1.0]  # only the current angle's band fired
    assert system._discredit_angle() is False
    assert system.phi == 0.0 and not system.discredited.any()


def test_each_angle_remembers_the_goal_its_firing_units_would_recall():
    system, _lines, _grid = _system_with_units(2)
    system.hippocampus.units[0].stored.goal = np.array([1.0, 0.0])  # 1 m ahead when stored
    n = system.hippocampus.params.head_directions
    phis = 2 * np.pi * np.arange(n) / n
    older = np.zeros((n, 2), bool)
    older[4] = True  # both units fire at angle 4; only unit 0 stored a goal
    older[9, 1] = True  # only the goal-less unit fires at angle 9
    system._note_angle_goals(older, phis, np.zeros((n, 2)), np.zeros((n, 2, 2)))
    assert set(system._angle_goal) == {4}
    expected = from_egocentric(np.array([[1.0, 0.0]]), system.x[:2], phis[4])[0]
    assert system._angle_goal[4] == pytest.approx(expected)
