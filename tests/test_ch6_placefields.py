"""Place fields of chapter 6's place units on a revisit (issue 17): a unit scored over a
neighbourhood of poses re-fires near the place and angle that trained it, with a heading
drift of a few degrees, and stays silent at a wrong angle, far away or in another room."""

from __future__ import annotations

import numpy as np
import pytest
from test_hippocampus import room_map_of, rotated_frame  # the shared ideal-map helpers

from thesis_lib import geometry
from thesis_lib.hippocampus.frames import egocentric_map, room_map
from thesis_lib.hippocampus.place import Hippocampus, HippocampusParams

STEP = 2 * np.pi / 32  # the head-direction search's step (6.3)
PHIS = STEP * np.arange(32)
HERE = np.array([1.0, 0.6])  # in the watermaze room, 0.6 m from the south wall
FAITHFUL = HippocampusParams(angle_subdivisions=1, shift_cells=0)
HP = HippocampusParams()  # the stored maps' lattice: resolution and window (6.1.3)


def trained(params: HippocampusParams | None = None):
    """One unit trained on the watermaze room's ideal map at ``HERE``, angle 0."""
    _env, lines, grid = room_map_of("watermaze")
    hip = Hippocampus(params)
    hip.train(egocentric_map(lines, grid, None, HERE, 0.0, HP.resolution, HP.window))
    return hip, lines, grid


def revisit(lines, grid, offset, drift):
    """The room as a map-maker whose frame is turned by ``drift`` (rad) holds it, and the
    robot ``offset`` (m) from ``HERE``: ``(lines, grid, robot position)`` in that frame."""
    rl, rg = rotated_frame(lines, grid, drift)
    return rl, rg, geometry.rotation(-drift) @ (HERE + np.asarray(offset, float))


@pytest.mark.parametrize("offset, drift_deg", [((0.08, -0.06), 4.0), ((0.12, 0.10), -5.0),
                                               ((-0.1, 0.0), 3.0), ((0.0, 0.0), 5.0)])
def test_unit_refires_near_its_place_at_the_right_angle(offset, drift_deg):
    hip, lines, grid = trained()
    rl, rg, rx = revisit(lines, grid, offset, np.radians(drift_deg))
    scores = hip.scores_at(rl, rg, rx, PHIS)[:, 0]
    assert scores[0] > hip.params.fire_threshold  # the correct angle fires
    # the thesis's score at exactly that angle and position does not (why the neighbourhood)
    faithful, _, _ = trained(FAITHFUL)
    assert faithful.scores_at(rl, rg, rx, PHIS[:1])[0, 0] < FAITHFUL.fire_threshold


@pytest.mark.parametrize("offset, drift_deg", [((0.0, 0.0), 0.0), ((0.08, -0.06), 4.0),
                                               ((0.12, 0.10), -5.0)])
def test_wrong_angles_far_places_and_another_room_stay_silent(offset, drift_deg):
    hip, lines, grid = trained()
    thr = hip.params.fire_threshold
    rl, rg, rx = revisit(lines, grid, offset, np.radians(drift_deg))
    scores = hip.scores_at(rl, rg, rx, PHIS)[:, 0]
    assert scores[2:31].max() < thr  # two or more search steps (22.5 deg) off
    # far from the place (0.6 m): silent at every angle
    far = revisit(lines, grid, np.asarray(offset) + [0.6, 0.0], np.radians(drift_deg))
    assert hip.scores_at(*far, PHIS)[:, 0].max() < thr
    # another room, seen from each of its starts at every angle: silent
    env_b, lb, gb = room_map_of("room-b")
    for start in env_b.starts:
        assert hip.scores_at(lb, gb, np.array(start[:2]), PHIS).max() < thr


def test_a_recalled_map_returns_from_the_pose_at_which_it_matched():
    hip, lines, grid = trained()
    drift = np.radians(-4.0)
    rl, rg, rx = revisit(lines, grid, (0.09, 0.07), drift)
    score, offs, disp = hip.scores_at(rl, rg, rx, PHIS[:1], poses=True)
    assert score[0, 0] > hip.params.fire_threshold
    xy, phi = hip.matched_pose(rx, 0.0, offs[0, 0], disp[0, 0])
    back = room_map(hip.units[0].stored, xy, phi, HP.resolution)[0]
    naive = room_map(hip.units[0].stored, rx, 0.0, HP.resolution)[0]
    assert np.abs(back - rl).max() < 0.06  # the walls come back where the map has them
    assert np.abs(naive - rl).max() > 0.15  # at the given pose they would not


def test_faithful_scores_are_the_thesis_score_at_the_given_pose():
    hip, lines, grid = trained(FAITHFUL)
    local = egocentric_map(lines, grid, None, HERE + [0.05, 0.0], 0.1, HP.resolution,
                           HP.window)
    assert hip.score_map(lines, grid, HERE + [0.05, 0.0], 0.1)[0] == \
        pytest.approx(hip.scores(local)[0], abs=1e-12)
    assert hip.scores_at(lines, grid, HERE + [0.05, 0.0], [0.1])[0, 0] == \
        pytest.approx(hip.scores(local)[0], abs=1e-12)


def test_no_unit_fires_on_a_map_of_fewer_than_two_lines_in_any_mode():
    """6.3's problem 3: a one-line map is a fragment of many stored maps (issue 17: in
    recall mode such a map made a dozen units fire, most of them another room's)."""
    from test_hippocampus import _one_step, _system_with_units

    from thesis_lib.hippocampus import control
    from thesis_lib.hippocampus.modes import EXPLORATION, RECALL

    for gate, mode in ((True, EXPLORATION), (True, RECALL), (False, RECALL)):
        system, lines, _grid = _system_with_units(2)
        system.params = control.ControlParams(gate_all_modes=gate)
        system.x = None
        system.mode = mode
        system.hippocampus.score_map = lambda *a, **k: np.ones(2)  # both would fire
        system.hippocampus_lines = lambda lines=lines: lines[:1]  # the map's one line
        info = _one_step(system)
        assert len(info.firing) == (0 if gate else 2)
