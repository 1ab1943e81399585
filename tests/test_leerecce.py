"""Lee and Recce's map-maker (4.5.2-4.5.4) and line merging (6.1.1) on hand-made scans."""

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.mapping.features import Feature, fit_line, merge_lines, overlap
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED
from thesis_lib.mapping.leerecce import (
    LeeRecceMapper,
    LeeRecceParams,
    Viewpoint,
    beam_interval,
    build_map,
    circle_test,
    extract_rcds,
)
from thesis_lib.trace import Scan

ANGLES = np.radians(np.arange(20) * 18.0)  # 20 readings 18 degrees apart (4.5.2)
P = LeeRecceParams()
HALF = np.radians(15.0)


def scan_of(position, heading, wall_y=None, point=None):
    """An ideal specular scan: a reading wherever the target's bearing is in the beam."""
    s = np.asarray(position, float)
    r = np.full(20, np.nan)
    for k, a in enumerate(ANGLES):
        b = heading + a
        if wall_y is not None and abs(geometry.wrap_angle(b - np.pi / 2)) <= HALF:
            r[k] = round(wall_y - s[1], 2)
        if point is not None:
            v = np.asarray(point) - s
            if abs(geometry.wrap_angle(b - np.arctan2(v[1], v[0]))) <= HALF:
                r[k] = round(float(np.hypot(*v)), 2)
    return r


# ---- RCDs ---------------------------------------------------------------------------------
def test_rcd_groups_neighbours_within_3cm():
    r = np.full(20, np.nan)
    r[2:6] = [1.00, 1.02, 1.03, 1.05]  # 1.05 - 1.00 > 3 cm: a new RCD starts at 1.05
    r[9] = 2.0
    rc = rcds_of(r)
    assert rc.count.tolist() == [3, 1, 1]
    assert rc.range.tolist() == [1.0, 1.05, 2.0]
    assert rc.lo[0] == pytest.approx(ANGLES[2]) and rc.hi[0] == pytest.approx(ANGLES[4])


def test_rcd_wraps_round_a_full_scan_and_skips_no_echo():
    r = np.full(20, np.nan)
    r[[18, 19, 0, 1]] = [0.5, 0.51, 0.5, 0.52]
    r[10] = 2.53  # the maximum: no echo
    rc = rcds_of(r)
    assert len(rc) == 1 and rc.count[0] == 4 and rc.first[0] == 18
    assert rc.bearing[0] == pytest.approx(np.radians(-9.0))  # 324..18 degrees


def test_rcd_of_an_empty_scan():
    assert len(rcds_of(np.full(20, np.nan))) == 0


# ---- circle test --------------------------------------------------------------------------
def views(positions, scans, heading=0.0):
    out = []
    for k, (p, r) in enumerate(zip(positions, scans, strict=True)):
        rc = rcds_of(r)
        c, h = beam_interval(rc, heading, HALF)
        out.append(Viewpoint(np.asarray(p, float), rc, c, h, k))
    return out


def rcds_of(ranges):
    """The scan's RCDs at the map-maker's tolerance and range."""
    return extract_rcds(ANGLES, ranges, P.rcd_tolerance, P.max_range)


def circle(v):
    """The circle test at the map-maker's settings."""
    return circle_test(v, P.circle_tolerance, P.min_baseline, P.max_baseline)


def test_circle_test_finds_a_line_from_three_viewpoints():
    pos = [[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]
    found = circle(views(pos, [scan_of(p, 0.0, wall_y=1.2) for p in pos]))
    assert len(found) == 1
    kind, idx, res, contacts = found[0]
    assert kind == "line" and res < 1e-9
    np.testing.assert_allclose(contacts, [[0.0, 1.2], [0.3, 1.2], [0.6, 1.2]], atol=1e-9)


def test_circle_test_finds_a_point_where_three_circles_meet():
    pos = [[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]
    target = [0.3, 1.0]
    found = circle(views(pos, [scan_of(p, 0.0, point=target) for p in pos]))
    assert [f[0] for f in found] == ["point"]
    np.testing.assert_allclose(found[0][3], [target] * 3, atol=0.01)


def test_circle_test_rejects_inconsistent_readings_and_no_motion():
    pos = [[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]
    scans = [scan_of(p, 0.0, wall_y=1.2) for p in pos]
    scans[1] = scan_of(pos[1], 0.0, wall_y=1.3)  # 10 cm off: neither line nor point
    assert circle(views(pos, scans)) == []
    same = [[0.0, 0.0]] * 3  # turning on the spot gives no baseline
    assert circle(views(same, [scan_of(p, 0.0, wall_y=1.2) for p in same])) == []


def test_circle_test_needs_closely_spaced_viewpoints():
    """9.5.3: "three closely-spaced viewpoints": 30 cm steps (0.6 m from first to last)
    make a feature, 60 cm steps (1.2 m, n = 2 of figure 9.14) do not, however consistent
    the readings."""
    assert LeeRecceParams().max_baseline == pytest.approx(0.7)
    p = LeeRecceParams()
    for step, found in ((0.3, 1), (0.6, 0)):
        pos = [[0.0, 0.0], [step, 0.0], [2 * step, 0.0]]
        got = circle_test(views(pos, [scan_of(q, 0.0, wall_y=1.2) for q in pos]),
                          p.circle_tolerance, p.min_baseline, p.max_baseline)
        assert len(got) == found, step
    pos = [[0.0, 0.0], [0.6, 0.0], [1.2, 0.0]]  # no maximum: the same readings make a line
    assert len(circle_test(views(pos, [scan_of(q, 0.0, wall_y=1.2) for q in pos]),
                           p.circle_tolerance, p.min_baseline, np.inf)) == 1


def test_mapper_makes_no_feature_from_60cm_steps():
    """The map-maker at n = 2 (9.5.3): a wall passed in 60 cm steps is never mapped; in
    30 cm steps it is."""
    for step, mapped in ((0.3, True), (0.6, False)):
        m = LeeRecceMapper()
        for k in range(6):
            q = [k * step, 0.0]
            m.add_scan([q[0], q[1], 0.0], ANGLES, scan_of(q, 0.0, wall_y=1.2))
        assert (len(m.features) > 0) == mapped, step


# ---- features -----------------------------------------------------------------------------
def test_overlap_of_figure_6_1():
    assert overlap([[0, 0], [1, 0]], [[0, 0], [1, 0]]) == pytest.approx(1.0)
    # a line half over the other: omega = 0.5
    assert overlap([[0.5, 0], [1.5, 0]], [[0, 0], [1, 0]]) == pytest.approx(0.5)
    # 10 degrees apart (= C): exp(-1) times the overlapped fraction
    l = [[0.0, 0.0], [np.cos(np.radians(10)), np.sin(np.radians(10))]]
    d = np.sin(np.radians(10))
    expect = np.cos(np.radians(10)) * np.exp(-1.0 - d ** 2 / 0.2 ** 2)
    assert overlap(l, [[0, 0], [1, 0]]) == pytest.approx(expect)
    # parallel, 10 cm apart: exp(-(0.1 + 0.1)^2 / D^2) = exp(-1)
    assert overlap([[0, 0.1], [1, 0.1]], [[0, 0], [1, 0]]) == pytest.approx(np.exp(-1.0))
    assert overlap([[2, 0], [3, 0]], [[0, 0], [1, 0]]) == 0.0


def test_fit_line_by_regression_and_projection():
    pts = [[1.0, 0.0], [1.01, 1.0], [0.99, 2.0]]  # a vertical wall
    a, b, n = fit_line(pts)
    assert abs(np.cos(n)) == pytest.approx(1.0, abs=1e-3)
    assert {round(a[1], 2), round(b[1], 2)} == {0.0, 2.0}
    # head-on points carry no direction: the prior normal is kept
    a, b, n = fit_line([[0.0, 1.0], [0.0, 1.001], [0.001, 1.0]], prior_normal=np.pi / 2)
    assert n == pytest.approx(np.pi / 2)


def test_merge_cull_keeps_every_line_that_could_merge():
    """merge_lines' cull (issue 21) only drops lines whose mutual overlap cannot exceed
    the threshold: among random lines near a changed one, many just above and just below
    it, every line above is kept, and most far ones are dropped."""
    from thesis_lib.mapping.features import OverlapParams, _may_merge, mutual_overlap

    rng = np.random.default_rng(11)
    params = OverlapParams()
    changed = Feature("line", [np.array([0.0, 0.0]), np.array([1.0, 0.0])])
    changed.refit()
    lines = []
    for _ in range(3000):
        c = rng.uniform(-0.5, 1.5, 2) * [1.0, 0.3]
        ang = rng.normal(0.0, 0.25)
        half = rng.uniform(0.0, 0.8) * np.array([np.cos(ang), np.sin(ang)])
        f = Feature("line", [c - half, c + half])
        f.refit()
        lines.append(f)
    kept = {id(f) for f in _may_merge(changed, lines, params)}
    over = [mutual_overlap(changed.segment, f.segment, params) for f in lines]
    assert sum(o > params.merge_threshold for o in over) > 50
    assert all(id(f) in kept for f, o in zip(lines, over, strict=True)
               if o > params.merge_threshold)
    near_miss = [f for f, o in zip(lines, over, strict=True) if 0.2 < o <= 0.3]
    assert near_miss and all(id(f) in kept for f in near_miss)  # the slack keeps these
    assert len(kept) < len(lines) / 2


def test_merging_is_recursive():
    def line(x0, x1, y=0.0):
        f = Feature("line", [np.array([x, y]) for x in np.linspace(x0, x1, 5)])
        f.normal_angle = np.pi / 2
        f.refit()
        return f

    a, b, c = line(0.0, 1.0), line(0.5, 1.5), line(1.1, 2.1)  # c overlaps a only via b
    far = line(0.0, 1.0, y=1.0)
    feats = [a, c, far, b]
    merged = merge_lines(feats, b)
    assert len(feats) == 2 and far in feats and merged in feats
    assert merged.a[0] == pytest.approx(0.0) or merged.b[0] == pytest.approx(0.0)
    assert merged.length == pytest.approx(2.1)
    assert len(merged.points) == 15


# ---- the map-maker ------------------------------------------------------------------------
def test_wall_is_found_after_three_viewpoints_then_readings_are_ascribed():
    m = LeeRecceMapper()
    created = []
    for x in (0.0, 0.3, 0.6, 0.9, 1.2):
        rep = m.add_scan([x, 0.0, 0.0], ANGLES, scan_of([x, 0.0], 0.0, wall_y=1.0))
        created.append(rep.created)
    assert created == [0, 0, 1, 0, 0]
    assert len(m.features) == 1 and m.features[0].kind == "line"
    assert m.totals.ascribed == 2
    f = m.features[0]
    assert f.a[1] == pytest.approx(1.0) and f.b[1] == pytest.approx(1.0)
    assert sorted([f.a[0], f.b[0]]) == pytest.approx([0.0, 1.2])


def test_reading_that_two_features_fit_is_ignored():
    m = LeeRecceMapper()
    for x in (0.0, 0.3, 0.6):
        m.add_scan([x, 0.0, 0.0], ANGLES, scan_of([x, 0.0], 0.0, wall_y=1.0))
    twin = Feature("line", [np.array([x, 1.02]) for x in (0.0, 0.6)], normal_angle=np.pi / 2)
    twin.refit()
    m.features.append(twin)  # a second line 2 cm away: every reading now fits both
    rep = m.add_scan([0.3, 0.0, 0.0], ANGLES, scan_of([0.3, 0.0], 0.0, wall_y=1.0))
    assert rep.ascribed == 0 and rep.ambiguous == 1


def test_free_space_map_marks():
    scans = [Scan(k, 0.0, np.array([x, 0.0, 0.0]), None, None, ANGLES,
                  scan_of([x, 0.0], 0.0, wall_y=1.0)) for k, x in enumerate((0, .3, .6, .9))]
    mp = build_map(scans)
    g = mp.grid
    assert mp.method == "leerecce" and mp.scans == 4 and len(mp.features) == 1
    assert mp.features[0]["kind"] == "wall"

    def mark(x, y):
        i, j, ok = g.cell_of([[x, y]])
        return int(g.marks[i[0], j[0]]) if ok[0] else None

    assert mark(0.45, 1.0) == OCCUPIED  # the wall's cells
    assert mark(0.45, 0.85) == DANGEROUS  # free by the beam, but within 0.25 m of the wall
    assert mark(0.3, 0.35) == FREE  # beam of an ascribed reading, far from the wall
    assert mark(0.85, 0.05) == FREE  # the robot's own path
    assert mark(0.45, 1.15) == 0  # behind the wall: never seen
    # world-aligned: the origin is a multiple of 10 cm
    np.testing.assert_allclose(g.origin / 0.1, np.round(g.origin / 0.1), atol=1e-9)


def test_nothing_found_from_an_empty_room():
    scans = [Scan(k, 0.0, np.array([0.3 * k, 0.0, 0.0]), None, None, ANGLES,
                  np.full(20, np.nan)) for k in range(5)]
    mp = build_map(scans)
    assert mp.features == []
    assert (mp.grid.marks == FREE).sum() > 0  # the path only


# ---- chapter 6's consistent neocortex (options, off by default) ----------------------------
CONSISTENT = LeeRecceParams(rough_lines=True, point_chains=True, merge_fragments=True)


PHI = np.radians(3.4)  # equation 8.1's dead zone


def rough_scan(position, heading, wall_y, phi=PHI):
    """A rough wall y = wall_y answering every beam that points at it, by equation 8.1."""
    s = np.asarray(position, float)
    d = wall_y - s[1]
    r = np.full(20, np.nan)
    for k, a in enumerate(ANGLES):
        tb = float(geometry.wrap_angle(heading + a - np.pi / 2))
        if abs(tb) < np.radians(70):
            tr = np.sign(tb) * max(abs(tb) - phi, 0.0)
            r[k] = round(d / np.cos(tr), 2)
    return r


def test_oblique_rough_returns_join_the_line_only_with_the_option():
    out = {}
    for name, prm in (("faithful", LeeRecceParams()), ("consistent", CONSISTENT)):
        m = LeeRecceMapper(prm)
        for x in (0.0, 0.3, 0.6, 0.9, 1.2):
            m.add_scan([x, 0.0, 0.0], ANGLES, rough_scan([x, 0.0], 0.0, 0.8))
        out[name] = m
    lines = [f for f in out["consistent"].features if f.kind == "line"]
    more = out["consistent"].totals.ascribed - out["faithful"].totals.ascribed
    assert len(lines) == 1 and more >= 4
    # an oblique reading put its contact on the wall behind the first viewpoint, where
    # the robot never was: the line reaches there, on the wall
    assert min(lines[0].a[0], lines[0].b[0]) < -0.05
    pts = np.array(lines[0].points)
    assert np.abs(pts[:, 1] - 0.8).max() < 0.02 and pts[:, 0].min() < -0.05
    faithful = [f for f in out["faithful"].features if f.kind == "line"]
    assert len(faithful) == 1  # only the head-on part
    assert min(faithful[0].a[0], faithful[0].b[0]) > -0.01


def test_collinear_point_features_become_one_line():
    from thesis_lib.mapping.leerecce import chain_points

    def point(x, y):
        f = Feature("point", [np.array([x, y]) + d for d in ([0.01, 0], [-0.01, 0])])
        f.refit()
        return f

    feats = [point(0.0, 2.0), point(0.5, 2.01), point(1.0, 1.99), point(3.0, 0.0)]
    assert chain_points(feats, CONSISTENT) == 3
    assert [f.kind for f in feats] == ["line", "point"]
    assert feats[0].length == pytest.approx(1.02, abs=0.02)
    # points too far apart, or off the line, stay points
    far = [point(0.0, 2.0), point(1.0, 2.0), point(2.0, 2.0)]
    assert chain_points(far, CONSISTENT) == 0 and len(far) == 3
    bent = [point(0.0, 2.0), point(0.5, 2.2), point(1.0, 2.0)]
    assert chain_points(bent, CONSISTENT) == 0


def test_fragments_and_near_doubles_of_one_wall_merge():
    from thesis_lib.mapping.leerecce import merge_fragments

    def line(x0, x1, y):
        f = Feature("line", [np.array([x, y]) for x in np.linspace(x0, x1, 4)],
                    normal_angle=np.pi / 2)
        f.refit()
        return f

    feats = [line(0.0, 1.0, 1.0), line(1.2, 2.0, 1.0), line(0.2, 0.9, 1.2),
             line(0.0, 1.0, 0.0)]
    # the thesis's criterion merges none of them (no overlap, or 0.2 m apart)
    for a in feats:
        for b in feats:
            if a is not b:
                assert max(overlap(a.segment, b.segment), overlap(b.segment, a.segment)) < 0.3
    assert merge_fragments(feats, CONSISTENT) == 2
    assert len(feats) == 2
    wall = max(feats, key=lambda f: f.length)
    assert wall.length == pytest.approx(2.0, abs=0.01)
    assert min(f.a[1] for f in feats) == pytest.approx(0.0)


def test_a_line_that_readings_see_through_is_deleted_only_with_the_option():
    """A line (made by a far point reflector, say) that beams holding its normal see past
    is deleted with ``cut_lines`` (chapter 6); a wall that echoes at its distance stays."""
    import dataclasses

    from thesis_lib.mapping.leerecce import cut_lines

    def line(y):
        f = Feature("line", [np.array([x, y]) for x in np.linspace(-1.0, 1.0, 6)],
                    normal_angle=np.pi / 2)
        f.refit()
        return f

    cut = dataclasses.replace(CONSISTENT, cut_lines=True)
    far = scan_of([0.0, 0.0], 0.0, wall_y=2.0)  # the sonar sees a wall 2 m away
    rcds = rcds_of(far)
    feats = [line(1.0)]
    assert cut_lines(feats, [0.0, 0.0, 0.0], rcds, cut) == 0  # one scan is not enough
    assert feats[0].cuts == 1
    assert cut_lines(feats, [0.3, 0.0, 0.0], rcds_of(scan_of([0.3, 0.0], 0.0, wall_y=2.0)),
                     cut) == 1
    assert feats == []
    # the wall itself echoes at its distance: never cut
    wall = [line(2.0)]
    for x in (0.0, 0.3, 0.6):
        cut_lines(wall, [x, 0.0, 0.0], rcds_of(scan_of([x, 0.0], 0.0, 2.0)), cut)
    assert len(wall) == 1 and wall[0].cuts == 0
    # a line hidden behind a mapped line is not observable: not cut
    hidden = [line(1.0), line(0.5)]
    for x in (0.0, 0.3):
        cut_lines(hidden, [x, 0.0, 0.0], rcds_of(scan_of([x, 0.0], 0.0, 2.0)),
                  cut)
    assert len(hidden) == 1 and hidden[0].a[1] == pytest.approx(1.0)
    # the map-maker applies it only with the option (the default stays Lee and Recce's)
    assert not LeeRecceParams().cut_lines
    for prm, kept in ((CONSISTENT, 1), (cut, 0)):
        m = LeeRecceMapper(prm)
        m.features.append(line(1.0))
        for x in (0.0, 0.3):
            m.add_scan([x, 0.0, 0.0], ANGLES, scan_of([x, 0.0], 0.0, wall_y=2.0))
        assert sum(f.kind == "line" and abs(f.a[1] - 1.0) < 0.01 for f in m.features) == kept
