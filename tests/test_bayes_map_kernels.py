"""The compiled kernels of the chapter 9 mapper's combination step and free-space grid
(``mapping/bayes/map_kernels.py``) equal the numpy reference (``BayesParams(compiled=
False)``): the chapter 8 models of every (reading, feature) pair (8.5.1, figure 9.3), the
bin probabilities (9.3.1), the hill-climbing of 9.3.4 and the free-space map of 9.4.1."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import numpy_reference
from scipy.special import ndtr

from thesis_lib import geometry, trace
from thesis_lib.mapping import bayes
from thesis_lib.mapping.bayes import combine, echoes, freespace
from thesis_lib.mapping.bayes import map_kernels as mk
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, UNKNOWN, Grid
from thesis_lib.mapping.mapfile import edge, wall
from thesis_lib.robot.runs import simulate_run
from thesis_lib.sonar.model import THESIS_MODEL, beam_meets_wall, return_angle, wall_incidence
from thesis_lib.world import load_environment


@pytest.fixture(scope="module")
def walls_run(tmp_path_factory):
    """A 40-scan simulated wall-following run of the `walls` room (as bench_bayes.py) and
    its map: noisy readings with multipath returns, censored readings, and the mapper's
    own plausible features (whose ends sit on readings' beam edges)."""
    path = tmp_path_factory.mktemp("h17") / "walls.jsonl"
    simulate_run(load_environment("walls"), 1, 40, 1, path)
    scans = trace.read_trace(path).scans
    res = bayes.build(scans)
    cands = [{k: v for k, v in f.items() if k != "score"} for f in res.candidates]
    return scans, res, cands


def _odd_features():
    """Walls and edges in odd places for a sensor near (0.5, 1.0): a wall seen end-on
    (collinear with the sensor) and nearly so, one behind the sensor (the endpoint beam's
    wrap-around case), one the sensor stands on, an unknown-surface wall, far features,
    an edge at the sensor."""
    return [wall([1.0, 1.0], [2.0, 1.0], "rough"), wall([1.0, 1.0], [2.0, 1.0], "specular"),
            wall([1.0, 1.001], [2.0, 1.02], "rough"), wall([0.2, 0.3], [0.2, 1.7], "specular"),
            wall([0.3, 0.4], [0.9, 0.4], "rough"), wall([0.5, 0.5], [0.5, 1.5], "rough"),
            {"kind": "wall", "surface": "unknown", "a": [1.5, 0.0], "b": [1.5, 2.0]},
            wall([-3.0, 1.0], [-3.0, 2.0], "specular"), wall([0.0, 1.3], [1.0, 1.3], "specular"),
            edge([0.5, 1.0]), edge([1.2, 1.1]), edge([0.5, 2.2]), edge([-2.5, 1.0]),
            edge([0.45, 1.0])]


def _odd_readings():
    """Hand-made readings around (0.5, 1.0): every heading, ranges in the first bin (its
    bin reaches down to -inf), no echo (NaN and the maximum), typical, beyond the maximum."""
    rng = np.random.default_rng(0)
    head = geometry.wrap_angle(np.linspace(-np.pi, np.pi, 36, endpoint=False))
    r = np.tile([0.0, 0.004, np.nan, 2.53, 0.48, 1.0, 0.7, 2.6, 0.3], 4)
    sensor = np.column_stack([np.full(36, 0.5), np.full(36, 1.0), head])
    sensor[18:, :2] += rng.normal(0, 0.05, 2)  # a second viewpoint
    return bayes.Readings(sensor, r, np.repeat([0, 1], 18))


def test_walls_run_covers_the_cases(walls_run):
    """The fixture has what the equality tests need: censored readings, both wall
    surfaces, edges, walls behind and beside the sensor, ends on beam edges."""
    _, res, cands = walls_run
    r = res.readings
    assert r.censored.sum() >= 10 and (~r.censored).sum() > 200
    kinds = [(f["kind"], f.get("surface")) for f in cands]
    for k in (("wall", "rough"), ("wall", "specular"), ("edge", None)):
        assert kinds.count(k) >= 5, kinds
    _, tb, _ = wall_incidence(r.sensor, *bayes.feature_arrays(cands)[:2])
    assert (np.abs(tb) >= np.pi / 2).any()


def _beam_edge_walls(r, rows):
    """For each reading ``rows[k]``, a wall (rough, then specular, in turn) whose end lies
    exactly (to rounding) on the edge ray of its figure 9.3 endpoint beam: the case the
    search's wall ends create, where the endpoint test compares two values equal to
    rounding."""
    out = []
    for k, i in enumerate(rows):
        sx, sy, head = r.sensor[i]
        spec = k % 2 == 1
        n = head + (0.3 if k % 3 else -0.2)  # the wall's normal direction from the sensor
        dist = 0.5 + 0.1 * (k % 7)
        tb = geometry.wrap_angle(head - n)
        centre = n if spec else n + return_angle(tb, r.model.rough.phi)
        side = 1 if k % 4 < 2 else -1
        phi = centre + side * r.model.endpoint_half_width
        end = np.array([sx, sy]) + dist / np.cos(phi - n) * np.array([np.cos(phi), np.sin(phi)])
        along = np.array([-np.sin(n), np.cos(n)]) * side  # away from the beam
        out.append(wall(end, end + 0.8 * along, "specular" if spec else "rough"))
    return out


def _case(walls_run, case):
    """``(readings, features)`` of a test case."""
    if case == "odd":
        return _odd_readings(), _odd_features()
    _, res, feats = walls_run
    r = res.readings
    if case == "beam edge":
        return r, _beam_edge_walls(r, np.arange(0, len(r), 7))
    return r, feats


def test_beam_edge_walls_are_on_the_edge(walls_run):
    """The constructed walls do sit on their readings' beam edges, to rounding."""
    r, feats = _case(walls_run, "beam edge")
    rows = np.arange(0, len(r), 7)
    a, b, spec, _ = bayes.feature_arrays(feats)
    s = r.sensor[rows]
    _, tb, normal = wall_incidence(s, a, b)
    centre = np.where(spec, normal, normal + return_angle(tb, r.model.rough.phi))
    u = geometry.wrap_angle(np.arctan2(a[None, :, 1] - s[:, 1:2], a[None, :, 0] - s[:, 0:1])
                            - centre)
    margin = np.abs(np.abs(np.diag(u)) - r.model.endpoint_half_width)
    assert len(rows) > 50 and np.all(margin < 1e-13)


CASES = ["walls run", "odd", "beam edge"]


@pytest.mark.parametrize("case", CASES)
def test_bin_probabilities_equal_reference(walls_run, case):
    """P(X >= r), P(X > r) (9.3.1) of every (reading, feature) pair as the numpy models:
    to 1e-12, and exactly 1 (no effect on the reading) for the same pairs."""
    r, feats = _case(walls_run, case)
    ge, gt = bayes.feature_bin_probabilities(r, feats)
    ref_ge, ref_gt = bayes.feature_bin_probabilities(numpy_reference(r), feats)
    assert ge.shape == ref_ge.shape == (len(r), len(feats))
    np.testing.assert_allclose(ge, ref_ge, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gt, ref_gt, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ge == 1.0, ref_ge == 1.0)
    np.testing.assert_array_equal(gt == 1.0, ref_gt == 1.0)
    np.testing.assert_array_equal(gt[r.censored], 0.0)
    assert ((ge < 0.5) & ~r.censored[:, None]).sum() > 10  # readings a feature explains
    assert (r.censored[:, None] & (ge < 0.99)).sum() > 3  # no-echo evidence against


@pytest.mark.parametrize("case", CASES)
def test_feature_echoes_equal_reference(walls_run, case):
    """``(p, mu, sigma)`` of each echo (8.5.1 with the figure 9.3 endpoint beam and the
    reach cut): p = 0 for the same pairs, the values to 1e-12 (relative for mu, sigma:
    grazing rough walls have mu of many metres)."""
    r, feats = _case(walls_run, case)
    got = bayes.feature_echoes(r, feats)
    want = bayes.feature_echoes(numpy_reference(r), feats)
    np.testing.assert_array_equal(got[0] == 0, want[0] == 0)
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-12)
    for g, w in zip(got[1:], want[1:], strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)
    p = got[0]
    spec = np.array([f["kind"] == "wall" and f["surface"] == "specular" for f in feats])
    assert ((p > 0) & (p < 1) & spec).sum() > 5 and (p == 1).sum() > 5
    assert (p == 0).sum() > 10


def test_wall_facing_and_behind_values():
    """Known values through the kernel: a rough wall met at normal incidence echoes with
    p = 1 at mu = d (8.5.1); behind the sensor it cannot echo (p = 0)."""
    r = bayes.Readings(np.array([[0.5, 1.0, 0.0], [0.5, 1.0, np.pi]]), np.array([0.5, 0.5]),
                       np.array([0, 0]))
    p, mu, sigma = bayes.feature_echoes(r, [wall([1.0, 0.5], [1.0, 1.5], "rough")])
    assert p[0, 0] == 1.0 and p[1, 0] == 0.0
    assert mu[0, 0] == pytest.approx(0.5, abs=1e-15)
    assert sigma[0, 0] == pytest.approx(THESIS_MODEL.rough.dr0, abs=1e-15)


def test_hill_climbing_equals_reference(walls_run):
    """The hill-climbing of 9.3.4 (kernel ``hill_climb``) adds the same candidates in the
    same order with the same map scores (equation 9.4) as the numpy version."""
    _, res, cands = walls_run
    r = res.readings
    got = bayes.combine_features(r, cands)
    want = bayes.combine_features(numpy_reference(r), cands)
    assert got.chosen == want.chosen and len(got.chosen) > 10
    np.testing.assert_allclose(got.scores, want.scores, rtol=0, atol=1e-9)
    assert all(np.diff(got.scores) > 0)
    # a subset, and none at all
    sub = cands[::3]
    got = bayes.combine_features(r, sub)
    want = bayes.combine_features(numpy_reference(r), sub)
    assert got.chosen == want.chosen
    np.testing.assert_allclose(got.scores, want.scores, rtol=0, atol=1e-9)
    none = bayes.Readings(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int))
    one = [edge([0.0, 0.0])]
    got = bayes.combine_features(none, one)
    want = bayes.combine_features(numpy_reference(none), one)
    assert got.chosen == want.chosen == [0]  # the prior alone (lambda = 10) favours it
    assert got.scores == want.scores
    empty = bayes.combine_features(r, [])
    assert empty.chosen == [] and empty.scores == pytest.approx(
        bayes.combine_features(numpy_reference(r), []).scores, abs=1e-9)


def test_log_prior_table_equals_log_poisson():
    table = combine._log_prior_table(200, 10.0)
    assert [float(v) for v in table] == [bayes.log_poisson(k, 10.0) for k in range(201)]


def _grid_case(res, feats, path):
    r = res.readings
    got = bayes.free_space_grid(r, feats, path)
    want = bayes.free_space_grid(numpy_reference(r), feats, path)
    np.testing.assert_array_equal(got.origin, want.origin)
    np.testing.assert_array_equal(got.marks, want.marks)
    return got


def test_free_space_grid_equals_reference(walls_run):
    """The free-space map of 9.4.1 (kernels ``swept_free``, ``mark_dangerous``) has the
    same mark in every cell as the numpy version: for the map, for walls only, edges only,
    many candidates (rays stopped by many walls) and no features."""
    scans, res, cands = walls_run
    path = np.array([np.asarray(s.best_pose, float)[:2] for s in scans])
    feats = res.sonar_map.features
    g = _grid_case(res, feats, path)
    counts = {m: int((g.marks == m).sum()) for m in (UNKNOWN, FREE, DANGEROUS, OCCUPIED)}
    assert min(counts.values()) > 20, counts
    for sub in ([f for f in feats if f["kind"] == "wall"],
                [f for f in feats if f["kind"] == "edge"], cands, []):
        _grid_case(res, sub, path)


def test_swept_free_reach_equals_free_reach(walls_run):
    """The kernel's reach of each beam equals ``freespace.free_reach`` exactly and its
    cells those of ``beam_free_cells``."""
    _, res, _ = walls_run
    r = res.readings
    feats = res.sonar_map.features
    ge, gt = bayes.feature_bin_probabilities(r, feats)
    a, b, _, _ = bayes.feature_arrays(feats)
    want = freespace.free_reach(r, feats, ge, gt, bayes.FREE_RAYS)
    grid = Grid.empty(np.array([-1.3, -1.6]), (70, 64), 0.1)
    off = np.linspace(-r.params.beam_half_width, r.params.beam_half_width, bayes.FREE_RAYS)
    u = geometry.unit((r.sensor[:, 2:3] + off[None, :]).reshape(-1))
    rd, c = echoes.kernel_readings(r)
    kind, index, ka, kb, _, pts, vp, angles = echoes.kernel_features(r, feats)
    prob = np.where(r.censored[:, None], ge, ge - gt)
    mask, reach = mk.swept_free(rd, c, u, bayes.FREE_RAYS, prob > r.params.p_min, kind, index,
                                ka, kb, pts, vp, angles, r.params.beam_half_width,
                                grid.origin, 0.1, 70, 64)
    np.testing.assert_array_equal(reach, want)
    assert (reach == 0).sum() > 10 and (reach == r.model.max_range).sum() > 0
    assert ((reach > 0) & (reach < r.model.max_range)).sum() > 100
    cells = freespace.beam_free_cells(r, want, a, b, grid.origin, 0.1, (70, 64),
                                   r.params.beam_half_width, bayes.FREE_RAYS)
    np.testing.assert_array_equal(np.flatnonzero(mask), cells)


def test_mark_dangerous_equals_distances():
    """Free cells within one robot width (9.4.1, 4.5.4) of a wall or an edge become
    dangerous, as the numpy distances say; other marks are left alone."""
    rng = np.random.default_rng(3)
    marks = rng.choice(np.array([UNKNOWN, FREE, FREE, OCCUPIED], np.uint8), (40, 50))
    origin = np.array([-0.35, 0.2])
    a = rng.uniform([-0.5, 0.0], [5.0, 4.0], (8, 2))
    b = a + rng.normal(0, 0.8, (8, 2))
    b[0] = a[0]  # a wall of no length: its one point
    pts = rng.uniform([-1.0, -0.5], [6.0, 5.0], (5, 2))
    g = Grid(origin, 0.1, marks.copy())
    centres = g.centres()
    dist = np.minimum(geometry.point_segment_distance(centres, a, b).min(axis=1),
                      np.hypot(*(centres[:, None] - pts[None]).transpose(2, 0, 1)).min(axis=1))
    want = marks.copy().ravel()
    want[(want == FREE) & (dist < 0.25)] = DANGEROUS
    got = marks.copy()
    n = mk.mark_dangerous(got, origin, 0.1, a, b, pts, 0.25)
    np.testing.assert_array_equal(got.ravel(), want)
    assert n == (want == DANGEROUS).sum() > 30


def test_segment_samples_equal_linspace_loop():
    """The path and feature samples of the free-space map are those of the per-segment
    ``np.linspace`` loop."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        m = int(rng.integers(0, 12))
        p = rng.uniform(-3, 3, (m, 2))
        q = p + rng.normal(0, rng.choice([0.0, 0.01, 0.3, 2.0]), (m, 2))
        step = float(rng.choice([0.025, 0.01]))
        want = [np.zeros((0, 2))]
        for s, e in zip(p, q, strict=True):
            n = max(2, int(np.ceil(np.hypot(*(e - s)) / step)) + 1)
            want.append(s + np.linspace(0.0, 1.0, n)[:, None] * (e - s))
        np.testing.assert_array_equal(freespace._segment_samples(p, q, step), np.vstack(want))


def test_exact_shortcuts():
    """The numerical facts the bin-probability kernel's shortcuts rest on: ``1 - ndtr(z)``
    is exactly 1 below z = -9 and 0 above 9, and ``p * 1 + (1 - p) == 1`` for any p."""
    z = np.concatenate([np.linspace(-40, 40, 4001), [-9.0, 9.0, -np.inf, np.inf]])
    got = np.array([mk._above(v) for v in z])
    far = np.abs(z) > 9
    np.testing.assert_array_equal(got[far], 1.0 - ndtr(z[far]))
    np.testing.assert_array_equal(got[far], np.where(z[far] < 0, 1.0, 0.0))
    np.testing.assert_allclose(got, 1.0 - ndtr(z), rtol=0, atol=2.3e-16)
    p = np.random.default_rng(1).uniform(0, 1, 200_000) ** 3
    assert np.all(p * 1.0 + (1.0 - p) == 1.0)


def test_viewpoint_angles_are_the_references():
    """The angles handed to the kernels are bit for bit those the numpy models compute."""
    r = _odd_readings()
    a, b, _, pts = bayes.feature_arrays(_odd_features())
    vp, angles = mk.viewpoint_angles(r.sensor[:, :2], a, b, pts)
    assert vp.max() == 1
    _, _, normal = wall_incidence(r.sensor, a, b)
    np.testing.assert_array_equal(angles[0][vp, :len(a)], normal)
    want = np.arctan2(a[None, :, 1] - r.sensor[:, 1:2], a[None, :, 0] - r.sensor[:, 0:1])
    np.testing.assert_array_equal(angles[1][vp, :len(a)], want)
    seen = beam_meets_wall(r.sensor, normal, a, b, 0.25)
    assert seen.any() and not seen.all()


def _same_features(got, want, tol=1e-9):
    """The same features in the same order, coordinates to ``tol`` (m; a wall's two ends
    in either order)."""
    assert len(got) == len(want)
    for f, g in zip(got, want, strict=True):
        assert (f["kind"], f.get("surface")) == (g["kind"], g.get("surface"))
        if f["kind"] == "edge":
            np.testing.assert_allclose(f["position"], g["position"], rtol=0, atol=tol)
            continue
        ends = np.array([f["a"], f["b"]])
        other = np.array([g["a"], g["b"]])
        if np.abs(ends - other).max() > tol:
            other = other[::-1]
        np.testing.assert_allclose(ends, other, rtol=0, atol=tol)


def test_build_with_kernels_equals_reference(walls_run):
    """A whole ``bayes.build`` map (searches, combination, grid) from the kernels is the
    numpy reference's: the same features (to rounding: the searches' kernels round
    differently) and grid marks; and from the same candidates, the same map file."""
    scans, _, _ = walls_run
    got = bayes.build(scans[:12])
    want = bayes.build(scans[:12], params=dataclasses.replace(bayes.DEFAULT_PARAMS,
                                                                compiled=False))
    _same_features(got.sonar_map.features, want.sonar_map.features)
    assert len(got.sonar_map.features) > 5
    np.testing.assert_array_equal(got.sonar_map.grid.marks, want.sonar_map.grid.marks)
    # the combination and the grid alone, on the kernel build's candidates
    r = got.readings
    cands = [{k: v for k, v in f.items() if k != "score"} for f in got.candidates]
    path = np.array([np.asarray(s.best_pose, float)[:2] for s in scans[:12]])

    def after_search(r):
        comb = bayes.combine_features(r, cands)
        feats = [cands[k] for k in comb.chosen]
        grid = bayes.free_space_grid(r, feats, path, ge=comb.ge[:, comb.chosen],
                                     gt=comb.gt[:, comb.chosen])
        return feats, grid.to_json(), round(comb.scores[-1], 6)

    assert after_search(r) == after_search(numpy_reference(r))
    assert after_search(r)[0] == got.sonar_map.features


def test_kernels_deterministic(walls_run):
    _, res, cands = walls_run
    r = res.readings
    a = bayes.combine_features(r, cands)
    b = bayes.combine_features(r, cands)
    assert a.chosen == b.chosen and a.scores == b.scores
    np.testing.assert_array_equal(a.ge, b.ge)
    assert THESIS_MODEL == r.model
