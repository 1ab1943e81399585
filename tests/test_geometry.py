"""Poses, frames and ray geometry against hand-computed cases (formats.md conventions)."""

from __future__ import annotations

import doctest

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from thesis_lib import geometry as g

PI = np.pi


def test_docstring_examples():
    result = doctest.testmod(g)
    assert result.attempted >= 2 and result.failed == 0


# ---- angles and frames ------------------------------------------------------------------
@pytest.mark.parametrize("a, expected", [
    (0.0, 0.0), (PI / 2, PI / 2), (3 * PI / 2, -PI / 2), (-3 * PI / 2, PI / 2),
    (PI, -PI), (-PI, -PI), (2 * PI, 0.0), (5 * PI + 0.25, -PI + 0.25), (-0.1, -0.1),
])
def test_wrap_angle_to_minus_pi_pi(a, expected):
    assert float(g.wrap_angle(a)) == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_is_vectorised_and_in_range():
    a = np.linspace(-20, 20, 1001).reshape(7, 11, 13)
    w = g.wrap_angle(a)
    assert w.shape == a.shape
    assert np.all((w >= -PI) & (w < PI))
    assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


def test_unit_vectors():
    assert_allclose(g.unit([0.0, PI / 2, PI]), [[1, 0], [0, 1], [-1, 0]], atol=1e-15)
    assert g.unit(np.zeros((3, 4))).shape == (3, 4, 2)


def test_to_world_robot_frame_convention():
    # robot at (1, 2) facing north: its forward (x) is world +y, its left (y) is world -x
    pose = [1.0, 2.0, PI / 2]
    assert_allclose(g.to_world(pose, [[1.0, 0.0], [0.0, 1.0]]), [[1.0, 3.0], [0.0, 2.0]],
                    atol=1e-12)
    assert_allclose(g.to_robot(pose, [[1.0, 3.0], [0.0, 2.0]]), [[1.0, 0.0], [0.0, 1.0]],
                    atol=1e-12)


def test_to_world_to_robot_round_trip():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-5, 5, size=(50, 2))
    for pose in rng.uniform([-3, -3, -4], [3, 3, 4], size=(10, 3)):
        assert_allclose(g.to_world(pose, g.to_robot(pose, pts)), pts, atol=1e-12)
        assert_allclose(g.to_robot(pose, g.to_world(pose, pts)), pts, atol=1e-12)
        # rotations keep distances
        r = g.to_robot(pose, pts)
        assert_allclose(np.hypot(*(r - g.to_robot(pose, pose[None, :2])).T),
                        np.hypot(*(pts - pose[:2]).T), atol=1e-12)


def test_compose():
    # forward 1 m facing north, then turn by 3/4 of a turn: heading wraps to -pi (= pi)
    p = g.compose([1.0, 2.0, PI / 2], [1.0, 0.0, PI])
    assert_allclose(p[:2], [1.0, 3.0], atol=1e-12)
    assert float(p[2]) == pytest.approx(-PI / 2)
    # a sideways step (robot y is left): facing east, left is north
    assert_allclose(g.compose([0, 0, 0], [0, 0.5, 0]), [0, 0.5, 0], atol=1e-12)
    # composing agrees with to_world on the position
    pose, delta = np.array([0.3, -0.2, 2.0]), np.array([0.4, 0.1, 1.0])
    assert_allclose(g.compose(pose, delta)[:2], g.to_world(pose, delta[None, :2])[0])


# ---- rays against segments -------------------------------------------------------------
def test_ray_segment_hits_and_misses():
    o = [[0, 0], [0, 0], [0, 0], [0, 0], [0, 3]]
    s2 = np.sqrt(0.5)
    d = [[1, 0], [-1, 0], [s2, s2], [0, 1], [1, 0]]
    a, b = [[2, -1]], [[2, 1]]  # the segment x = 2, -1 <= y <= 1
    t = g.ray_segment_distance(o, d, a, b)
    assert t.shape == (5, 1)
    assert t[0, 0] == pytest.approx(2.0)  # straight ahead
    assert t[1, 0] == np.inf  # pointing away
    assert t[2, 0] == np.inf  # 45 degrees: reaches x = 2 at y = 2, beyond the segment's end
    assert t[3, 0] == np.inf  # parallel to the segment
    assert t[4, 0] == np.inf  # passes above its end


def test_ray_segment_endpoint_and_beyond():
    # a 45-degree ray reaches x = 2 at y = 2: on a segment ending at y = 2, off one ending at 1.9
    s2 = np.sqrt(0.5)
    t = g.ray_segment_distance([[0, 0]], [[s2, s2]], [[2, 0], [2, 0]], [[2, 2], [2, 1.9]])
    assert t[0, 0] == pytest.approx(2 * np.sqrt(2))
    assert t[0, 1] == np.inf


def test_ray_segment_parallel_and_collinear_rays_miss():
    t = g.ray_segment_distance([[0, 0], [0, 1]], [[1, 0], [1, 0]], [[1, 0], [1, 0]],
                               [[3, 0], [3, 0]])
    assert np.all(np.isinf(t))  # collinear (first) and parallel offset (second)


def test_ray_starting_on_segment_gives_zero():
    # a sensor exactly on a wall, looking away from it, meets it at distance 0
    t = g.ray_segment_distance([[2, 0.5]], [[1, 0]], [[2, -1]], [[2, 1]])
    assert t[0, 0] == 0.0


def test_ray_segment_vectorised_shapes_and_values():
    rng = np.random.default_rng(1)
    o = rng.uniform(-1, 1, (40, 2))
    th = rng.uniform(-PI, PI, 40)
    d = g.unit(th)
    a = rng.uniform(-3, 3, (7, 2))
    b = rng.uniform(-3, 3, (7, 2))
    t = g.ray_segment_distance(o, d, a, b)
    assert t.shape == (40, 7)
    hit = np.isfinite(t)
    assert hit.any() and (~hit).any()
    # every hit point lies on its segment
    n, m = np.nonzero(hit)
    p = o[n] + t[n, m][:, None] * d[n]
    assert_allclose(g.point_segment_distance(p, a, b)[np.arange(len(n)), m], 0.0, atol=1e-9)
    # and one-by-one calls agree with the vectorised one
    for k in range(0, 40, 9):
        assert_array_equal(g.ray_segment_distance(o[k:k + 1], d[k:k + 1], a, b), t[k:k + 1])


# ---- rays against circles --------------------------------------------------------------
def test_ray_circle_cases():
    o = [[0, 0], [0, 0], [0, 0], [0, 0.5], [3, 0]]
    d = [[1, 0], [-1, 0], [0, 1], [1, 0], [1, 0]]
    t = g.ray_circle_distance(o, d, [[3, 0]], [0.5])
    assert t.shape == (5, 1)
    assert t[0, 0] == pytest.approx(2.5)  # the near side of the circle
    assert t[1, 0] == np.inf  # behind
    assert t[2, 0] == np.inf  # misses
    assert t[3, 0] == pytest.approx(3.0)  # grazes it at the top (tangent)
    assert t[4, 0] == np.inf  # starts inside


def test_ray_circle_vectorised_over_circles():
    t = g.ray_circle_distance([[0, 0]], [[1, 0]], [[2, 0], [5, 0.3], [5, 2]], [0.1, 0.5, 0.5])
    assert t.shape == (1, 3)
    assert t[0, 0] == pytest.approx(1.9)
    assert t[0, 1] == pytest.approx(5 - np.sqrt(0.25 - 0.09))
    assert t[0, 2] == np.inf


# ---- points and segments ---------------------------------------------------------------
def test_point_segment_distance():
    a, b = [[0, 0], [1, 1]], [[2, 0], [1, 1]]  # the second segment is a single point
    p = [[1, 1], [-3, 4], [3, -1], [1, 0]]
    d = g.point_segment_distance(p, a, b)
    assert d.shape == (4, 2)
    assert_allclose(d[:, 0], [1.0, 5.0, np.sqrt(2), 0.0])
    assert_allclose(d[:, 1], [0.0, 5.0, np.sqrt(8), 1.0])


def test_perpendicular_foot_and_fraction():
    foot, s = g.perpendicular_foot([[1, 2], [4, -1]], [[0, 0]], [[2, 0]])
    assert_allclose(foot[:, 0], [[1, 0], [4, 0]])
    assert_allclose(s[:, 0], [0.5, 2.0])  # the second foot lies beyond b


def test_mirror_points():
    m = g.mirror_points([[1, 2], [3, 0.5]], [[0, 0], [0, 0]], [[1, 0], [1, 1]])
    assert m.shape == (2, 2, 2)
    assert_allclose(m[0, 0], [1, -2])  # in the x axis
    assert_allclose(m[0, 1], [2, 1])  # in the line y = x
    assert_allclose(m[1, 1], [0.5, 3])
    # mirroring twice gives the point back
    twice = g.mirror_points(m[:, 1], [[0, 0]], [[1, 1]])[:, 0]
    assert_allclose(twice, [[1, 2], [3, 0.5]])


def test_segments_intersect():
    p = [[0, 0], [0, 0], [0, 0], [0, 0], [0, 2]]
    q = [[2, 2], [1, 0.9], [1, 1], [1.9, 0], [3, 2]]
    a, b = [[0, 2]], [[2, 0]]  # the anti-diagonal x + y = 2
    x = g.segments_intersect(p, q, a, b)
    assert x.shape == (5, 1)
    assert x[:, 0].tolist() == [True, False, True, False, True]
    # crossing; short of it; ending on a-b (touching); stopping short of its end b; starting
    # at its end a (touching). A collinear overlap does not count as crossing, nor does a
    # parallel segment:
    x = g.segments_intersect([[0, 0]], [[2, 0]], [[1, 0], [0, 1]], [[3, 0], [2, 1]])
    assert x.tolist() == [[False, False]]


def dense_segments_intersect(p, q, a, b):
    """segments_intersect as first written: the exact test on every pair."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = q - p
    length = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(length[:, None] > 0, d / np.maximum(length, 1e-300)[:, None], 0.0)
    return g.ray_segment_distance(p, u, a, b) <= length[:, None] + 1e-12


def test_segments_intersect_cull_gives_the_dense_answer():
    """The bounding-box cull (issue 21) changes no answer: random segments, axis-aligned
    ones (a box of zero width), shared and touching endpoints, T-junctions, collinear and
    parallel pairs, zero-length segments, on a coarse lattice so that exact contacts are
    common."""
    rng = np.random.default_rng(5)
    pts = np.round(rng.uniform(0, 2, (400, 2)) * 4) / 4  # a 0.25 m lattice
    p, q = pts[:200], pts[200:]
    q[:20] = p[:20]  # zero length
    q[20:60, 0] = p[20:60, 0]  # vertical
    q[60:100, 1] = p[60:100, 1]  # horizontal
    a, b = p[::-1].copy(), rng.uniform(0, 2, (200, 2))
    b[:50] = q[:50]  # shared endpoints
    b[50:80] = (p[50:80] + q[50:80]) / 2  # ending on the sight segments' midpoints
    got = g.segments_intersect(p, q, a, b)
    want = dense_segments_intersect(p, q, a, b)
    assert 200 < got.sum() < got.size  # crossings and misses both
    assert_array_equal(got, want)
    # the sight lines of a scan against a map, the map-maker's use
    s = np.array([1.0, 1.0])
    ends = s + rng.uniform(-3, 3, (300, 2))
    a2, b2 = rng.uniform(-2, 4, (150, 2)), rng.uniform(-2, 4, (150, 2))
    assert_array_equal(g.segments_intersect(np.repeat(s[None], 300, 0), ends, a2, b2),
                       dense_segments_intersect(np.repeat(s[None], 300, 0), ends, a2, b2))


def test_reflect_in_one_line():
    m = g.reflect([[1, 2], [3, 0.5], [2, 2]], [0, 0], [2, 2])  # the line y = x
    assert_allclose(m, [[2, 1], [0.5, 3], [2, 2]])  # a point on the line stays
    assert_allclose(g.reflect([[0, 1]], [5, 0], [6, 0]), [[0, -1]])
    # agrees with mirror_points for the same line
    assert_allclose(g.mirror_points([[1, 2]], [[0, 0]], [[2, 2]])[:, 0], m[:1])


def test_reflect_angle():
    # a beam heading north-east bounces off a horizontal wall heading south-east
    assert float(g.reflect_angle(PI / 4, [0, 0], [1, 0])) == pytest.approx(-PI / 4)
    # off a vertical wall, east becomes west (wrapped to -pi)
    assert float(g.reflect_angle(0.0, [0, 0], [0, 1])) == pytest.approx(-PI)
    assert g.reflect_angle(np.zeros((2, 3)), [0, 0], [1, 1]).shape == (2, 3)


def test_crossing_elementwise():
    p = np.array([[0, 0], [0, 0], [0, 0], [0, 2]])
    q = np.array([[2, 2], [1, 0.9], [4, 0], [3, 2]])
    ok, u = g.crossing(p, q, [0, 2], [2, 0])  # the anti-diagonal, broadcast
    assert ok.tolist() == [True, False, True, True]
    assert_allclose(u[:3], [0.5, 2 / 1.9, 0.5])
    assert u[3] == pytest.approx(0.0)
    ok, u = g.crossing([0, 0], [1, 0], [0, 1], [1, 1])  # parallel
    assert not ok and np.isnan(u)
