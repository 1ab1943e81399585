"""The bundled rooms meet the issue's constraints (sections 9.4.3, 7.4, 6.4; figures 9.11, 7.4,
6.5, 6.7)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import ndimage

from thesis_lib import trace, world
from thesis_lib.mapping.grid import FREE

ROOMS = world.bundled_names()
MAX_RANGE = trace.SENSOR["max_range"]  # 2.53 m, the Polaroid sensor's maximum (4.5.1)


def _env(name) -> world.Environment:
    return world.load_environment(name)


def _walls(env) -> set:
    return {(w.a, w.b, w.surface) for w in env.walls}


def _cell_marks(grid, points):
    i, j, ok = grid.cell_of(np.asarray(points, float)[:, :2])
    assert ok.all()
    return grid.marks[i, j]


def _free_components(grid):
    labels, _ = ndimage.label(grid.marks == FREE)  # 4-connected: the robot's moves
    return labels


def test_the_seven_rooms_are_bundled():
    assert set(ROOMS) >= {"empty", "columns", "walls", "mixed", "watermaze", "room-a",
                          "room-b"}


# ---- the rooms of chapter 9 (9.4.3, figure 9.11) -------------------------------------------
def test_empty_columns_and_walls_share_the_outer_room():
    outer = _walls(_env("empty"))
    assert outer <= _walls(_env("columns"))
    assert outer <= _walls(_env("walls"))
    assert _walls(_env("columns")) == outer  # columns adds only cans


def test_empty_is_not_rectangular():
    env = _env("empty")
    lo, hi = env.bounds()
    # the shoelace area of the closed outline is less than that of its bounding box
    a, b = env.wall_a, env.wall_b
    area = 0.5 * abs(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
    assert area < 0.95 * np.prod(hi - lo)
    # and it has a wall at neither 0 nor 90 degrees (the chamfered corner)
    angles = np.mod(np.arctan2(*(b - a).T[::-1]), np.pi / 2)
    assert np.any((angles > 0.1) & (angles < np.pi / 2 - 0.1))


def test_empty_mixes_specular_and_rough_walls():
    surfaces = [w.surface for w in _env("empty").walls]
    assert "specular" in surfaces and "rough" in surfaces


@pytest.mark.parametrize("name", ["empty", "columns", "walls"])
def test_ten_starts_spread_around_in_free_space(name):
    env = _env(name)
    s = np.array(env.starts)
    assert s.shape == (10, 3)
    xy = s[:, :2]
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert d[~np.eye(10, dtype=bool)].min() > 0.5
    grid = env.ideal_grid()
    assert (_cell_marks(grid, xy) == FREE).all()
    # spread around: a start in each quarter of the room
    lo, hi = env.bounds()
    mid = (lo + hi) / 2
    quarters = {(bool(x >= mid[0]), bool(y >= mid[1])) for x, y in xy}
    assert len(quarters) == 4


def test_columns_has_three_cans_about_10_cm_across():
    env = _env("columns")
    assert len(env.cylinders) == 3
    assert all(0.07 <= 2 * c.radius <= 0.13 for c in env.cylinders)


def test_walls_has_six_cans_and_dividing_walls():
    env = _env("walls")
    assert len(env.cylinders) == 6
    dividers = _walls(env) - _walls(_env("empty"))
    assert len(dividers) >= 2


def test_walls_narrow_passage_still_lets_a_path_through():
    env = _env("walls")
    grid = env.ideal_grid()
    labels = _free_components(grid)
    starts = np.array(env.starts)[:, :2]
    i, j, _ = grid.cell_of(starts)
    # every start, west and east of the central divider, in one free region
    assert (starts[:, 0] < 2.3).any() and (starts[:, 0] > 2.3).any()
    assert len(set(labels[i, j].tolist())) == 1 and labels[i[0], j[0]] > 0
    # and the way through the divider's line is narrow: free cells only in its gap
    c = grid.centres().reshape(*grid.shape, 2)
    on_line = (np.abs(c[..., 0] - 2.3) < 0.1) & (grid.marks == FREE)
    y = c[..., 1][on_line]
    assert y.size > 0 and y.min() > 1.75 and y.max() < 2.55
    assert y.max() - y.min() < 0.5


def test_mixed_has_specular_and_rough_surfaces():
    surfaces = {w.surface for w in _env("mixed").walls}
    assert surfaces == {"specular", "rough"}


# ---- the rooms of chapter 6 (6.4, figures 6.5 and 6.7) ------------------------------------
def test_watermaze_has_a_goal_in_free_space_and_six_starts():
    env = _env("watermaze")
    assert env.goal is not None and env.goal_radius == 0.25  # the camera field, 6.4
    assert len(env.starts) == 6
    grid = env.ideal_grid()
    assert _cell_marks(grid, [env.goal])[0] == FREE
    # the goal has no sonar signature: no feature within it
    assert env.distance_to_features([env.goal])[0] > env.goal_radius
    # the start poses are far from the goal (the task is to find it)
    assert np.hypot(*(np.array(env.starts)[:, :2] - env.goal).T).min() > 1.0


def test_room_a_and_room_b_differ():
    a, b = _env("room-a"), _env("room-b")
    assert _walls(a) != _walls(b)
    ga, gb = a.ideal_grid(), b.ideal_grid()
    assert ga.shape != gb.shape or not np.array_equal(ga.marks, gb.marks)
    assert a.summary()["free_area_m2"] != b.summary()["free_area_m2"]


# ---- every room ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROOMS)
def test_description_cites_a_section_or_figure(name):
    assert re.search(r"\b(section|figure) \d+\.\d+", _env(name).description, re.IGNORECASE)


@pytest.mark.parametrize("name", ROOMS)
def test_every_start_is_clear_of_every_feature(name):
    env = _env(name)
    assert env.starts
    d = env.distance_to_features(np.array(env.starts)[:, :2])
    assert d.min() >= world.ROBOT_DIAMETER
    assert (_cell_marks(env.ideal_grid(), env.starts) == FREE).all()


@pytest.mark.parametrize("name", ROOMS)
def test_sonar_range_fits_the_room(name):
    """The room is larger than the sonar's range but less than twice it, and from every free
    cell some feature is in range: readings mix echoes and no-echo maxima."""
    env = _env(name)
    lo, hi = env.bounds()
    size = hi - lo
    assert MAX_RANGE < size.max() < 2 * MAX_RANGE
    grid = env.ideal_grid()
    free = grid.centres()[(grid.marks == FREE).ravel()]
    assert env.distance_to_features(free).max() < MAX_RANGE


@pytest.mark.parametrize("name", ROOMS)
def test_every_room_mixes_surfaces_and_is_closed(name):
    env = _env(name)
    grid = env.ideal_grid()
    # closed: the free space does not reach the grid's border (margin cells stay unknown)
    free = grid.marks != 0
    assert not (free[0].any() or free[-1].any() or free[:, 0].any() or free[:, -1].any())
    assert {w.surface for w in env.walls} == {"specular", "rough"}
