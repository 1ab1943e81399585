"""Chapter 9's Bayesian mapper: the scores, the mean field, the searches and the maps."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from conftest import numpy_reference

from thesis_lib import geometry
from thesis_lib.mapping import bayes
from thesis_lib.mapping.bayes import edges as edge_search
from thesis_lib.mapping.bayes import freespace, plausible, search
from thesis_lib.mapping.bayes import walls as wall_search
from thesis_lib.mapping.grid import FREE, OCCUPIED
from thesis_lib.mapping.mapfile import edge, wall
from thesis_lib.sonar.model import THESIS_MODEL, bin_probabilities
from thesis_lib.sonar.simulate import SimulatorParams, Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import parse_environment

ROOM = {"format": "thesis-environment", "version": 1, "name": "t", "description": "test",
        "features": [
            {"id": "s", "kind": "wall", "surface": "rough", "a": [0.0, 0.0], "b": [2.5, 0.0]},
            {"id": "e", "kind": "wall", "surface": "specular", "a": [2.5, 0.0], "b": [2.5, 2.0]},
            {"id": "n", "kind": "wall", "surface": "specular", "a": [2.5, 2.0], "b": [0.0, 2.0]},
            {"id": "w", "kind": "wall", "surface": "rough", "a": [0.0, 2.0], "b": [0.0, 0.0]},
            {"id": "d", "kind": "wall", "surface": "rough", "a": [1.2, 0.0], "b": [1.2, 0.8]}],
        "starts": [[0.5, 1.0, 0.0]]}
SHARP = THESIS_MODEL.with_values(specular={"sigma": 0.002}, edge={"sigma": 0.002},
                                 rough={"dr0": 0.002, "dtheta_r": 0.002})
ANGLES = np.arange(20) * np.radians(18)
_NOISY_VIEWS = [(0.5, 0.5, 0.0), (1.8, 1.2, 0.3), (0.6, 1.5, 0.1), (2.2, 0.4, 0.2),
                (0.3, 1.8, 0.5)]


def _scans(env, model, viewpoints, seed=0):
    sonar = Sonar(env, model, SimulatorParams(max_bounces=0))
    rng = np.random.default_rng(seed)
    out = []
    for k, (x, y, off) in enumerate(viewpoints):
        pose = np.array([x, y, off])
        s = np.column_stack([np.full(20, x), np.full(20, y), ANGLES + off])
        out.append(Scan(k, float(k), pose, pose, pose, ANGLES, sonar.ping(s, rng)))
    return out


@pytest.fixture(scope="module")
def noise_free():
    env = parse_environment(ROOM)
    views = [(x, y, off) for y in (0.4, 1.0, 1.6) for x in (0.4, 0.8, 1.7, 2.1)
             for off in (0.0, np.radians(9))]
    scans = _scans(env, SHARP, views)
    params = bayes.BayesParams(filter_radius=0.0)
    return env, scans, bayes.build(scans, model=SHARP, params=params)


# ---- the five checks of the issue ----------------------------------------------------------
def test_noise_free_room_every_feature_found(noise_free):
    env, _, res = noise_free
    walls = res.sonar_map.walls
    for w in env.walls:
        a, b = np.array(w.a), np.array(w.b)
        u = (b - a) / np.hypot(*(b - a))
        nrm = np.array([-u[1], u[0]])
        ok = False
        for f in walls:
            fa, fb = np.array(f["a"]), np.array(f["b"])
            v = fb - fa
            ang = abs(math.atan2(u[0] * v[1] - u[1] * v[0], u @ v))
            ang = min(ang, math.pi - ang)
            off = max(abs((fa - a) @ nrm), abs((fb - a) @ nrm))
            t = sorted([(fa - a) @ u, (fb - a) @ u])
            overlap = min(t[1], np.hypot(*(b - a))) - max(t[0], 0.0)
            if (f["surface"] == w.surface and off <= 0.02 and ang <= np.radians(1.0)
                    and overlap > 0.1):
                ok = True
        assert ok, f"wall {w.id} not found: {walls}"
    for e in env.edge_reflectors():
        d = [np.hypot(*(np.array(f["position"]) - e.position)) for f in res.sonar_map.edges]
        assert min(d) <= 0.02, (e, res.sonar_map.edges)


def _true_features(env):
    return [wall(w.a, w.b, w.surface) for w in env.walls]


def test_true_map_beats_spurious_and_missing_walls(noise_free):
    env, _, res = noise_free
    r = res.readings
    true = _true_features(env) + [edge(e.position) for e in env.edge_reflectors()]
    s_true = bayes.map_score(r, true)
    spurious = true + [wall((0.6, 0.7), (0.6, 1.3), "rough")]  # explored free space
    assert s_true > bayes.map_score(r, spurious)
    for k in range(len(env.walls)):
        assert s_true > bayes.map_score(r, true[:k] + true[k + 1:])


def test_endpoint_choice_figure_9_9():
    # A: two readings too far apart for one edge: a wall between their beams
    g, l1, l2 = wall_search.best_subline([0.0, 2.0], [1.0, 3.0], [5.0, 5.0])
    assert (g, l1, l2) == (10.0, 1.0, 2.0)
    # B: overlapping beams: no endpoint pair qualifies, no wall
    g, l1, l2 = wall_search.best_subline([0.0, 1.0], [2.0, 3.0], [5.0, 5.0])
    assert g == -np.inf and np.isnan(l1) and np.isnan(l2)
    # a reading with a negative score inside is paid for; one outside is not
    g, _, _ = wall_search.best_subline([0.0, 2.0, 1.4, 5.0], [1.0, 3.0, 1.6, 6.0],
                                  [5.0, 5.0, -3.0, -4.0])
    assert g == pytest.approx(7.0)
    # the vectorised version agrees, line by line
    out = wall_search._grouped_best(np.array([0, 0, 1, 1, 2, 2, 2, 2]),
                               np.array([0.0, 2.0, 0.0, 1.0, 0.0, 2.0, 1.4, 5.0]),
                               np.array([1.0, 3.0, 2.0, 3.0, 1.0, 3.0, 1.6, 6.0]),
                               np.array([5.0, 5.0, 5.0, 5.0, 5.0, 5.0, -3.0, -4.0]), 3)
    np.testing.assert_allclose(out, [10.0, -np.inf, 7.0])


def test_wall_ends_only_at_readings_it_produces():
    """9.3.3: the wall is as short as the readings that support it allow. A reading the
    wall does not produce (figure 9.2 C: a rounding-size positive gain from the Gaussian's
    tail) cannot stretch the wall to reach its beam, however far away."""
    left, right = [0.0, 2.0, 9.0], [1.0, 3.0, 10.0]
    gain = [5.0, 5.0, 1e-7]
    g, l1, l2 = wall_search.best_subline(left, right, gain, [True, True, False])
    assert (g, l1, l2) == (10.0, 1.0, 2.0)
    out = wall_search._grouped_best(np.zeros(3, int), np.array(left), np.array(right),
                               np.array(gain), 1, np.array([True, True, False]))
    assert out[0] == 10.0
    # without the support rule (every positive gain an end) the wall ran 7 m further
    assert wall_search.best_subline(left, right, gain)[2] == 9.0


def test_found_walls_end_at_supporting_readings(noisy_readings):
    """Every plausible wall (9.3.3) ends at the beam ends of readings it produces with
    probability above p_min, and none runs far past the room's walls (the readings are
    the chapter 8 model's, no multiple reflections)."""
    r = noisy_readings
    walls = wall_search.find_walls(r)
    assert len(walls) > 5
    env = parse_environment(ROOM)
    ta = np.array([w.a for w in env.walls])
    tb = np.array([w.b for w in env.walls])
    for a, b, spec, gain in walls:
        u = (b - a) / np.hypot(*(b - a))
        th = math.atan2(-u[0], u[1])
        rh = a @ np.array([math.cos(th), math.sin(th)])
        if rh < 0:
            rh, th = -rh, th + math.pi
        _, ridx, g, left, right, sup = wall_search._line_pairs(r, np.array([rh]), np.array([th]),
                                                          spec)
        got, l1, l2 = wall_search.best_subline(left, right, g, sup)
        assert got == pytest.approx(gain, abs=1e-6)
        assert (sup & (np.abs(right - l1) < 1e-9)).any()
        assert (sup & (np.abs(left - l2) < 1e-9)).any()
        # the supporting readings are really made by the finite wall: P(X = r) > p_min
        # (the wall stretched by 1 um: its ends touch the beams' edges)
        ge, gt = bayes.feature_bin_probabilities(
            r, [wall(a - 1e-6 * u, b + 1e-6 * u, "specular" if spec else "rough")])
        produced = (~r.censored) & ((ge - gt)[:, 0] > r.params.p_min)
        on = sup & (left <= l2) & (right >= l1)  # the beams the finite wall meets
        assert on.sum() >= 2 and produced[ridx[on]].all()
    res = bayes.build(_scans(env, THESIS_MODEL, _NOISY_VIEWS), model=THESIS_MODEL,
                      params=bayes.BayesParams(filter_radius=0.0))
    for f in res.sonar_map.walls:
        pts = np.array(f["a"]) + np.linspace(0, 1, 50)[:, None] * (np.array(f["b"]) - f["a"])
        assert geometry.point_segment_distance(pts, ta, tb).min(axis=1).max() < 1.0, f


def test_mean_field_equals_brute_force_sum_over_maps():
    """Appendix C: for each reading, sum P(R = r | map) P(map | f0 in map) over every map
    (multisets of the candidates, N up to 60) with a discrete prior P_f; C.1 is the sum of
    the logs."""
    lam = 3.0
    ge0 = np.array([0.9, 1.0])  # the feature f0, for two readings
    gt0 = np.array([0.2, 1.0])  # reading 1 is censored: no second product
    censored = np.array([False, True])
    ge = np.array([[0.3, 1.0, 0.8], [0.5, 0.95, 1.0]])  # three candidates f_1..f_3
    gt = np.array([[0.1, 0.9, 0.7], [0.0, 0.0, 0.0]])
    pf = np.array([0.5, 0.3, 0.2])
    x = ge @ pf
    y = np.where(censored, 0.0, gt @ pf)
    A, B = bayes.mean_field_coefficients(x, y, lam)
    B = np.where(censored, 0.0, B)
    brute = np.zeros(2)
    for n in range(61):
        w = math.exp(-lam) * lam ** (n + 1) / math.factorial(n + 1)
        for c in itertools.combinations_with_replacement(range(3), n):
            counts = np.bincount(np.array(c, int), minlength=3)
            mult = math.factorial(n) / np.prod([math.factorial(k) for k in counts])
            prior = mult * np.prod(pf ** counts)
            pge = ge0 * np.prod(ge ** counts, axis=1)
            pgt = np.where(censored, 0.0, gt0 * np.prod(gt ** counts, axis=1))
            brute += w * prior * (pge - pgt)
    np.testing.assert_allclose(A * ge0 - B * gt0, brute, rtol=1e-10)
    sc = bayes.mean_field_term(ge0, gt0, A, B, p_min=1e-12).sum()
    assert sc == pytest.approx(np.log(brute).sum(), rel=1e-10)


def test_reading_filter_keeps_newest_per_20cm():
    pos = np.array([[0.0, 0.0], [0.1, 0.0], [0.5, 0.0], [0.55, 0.0], [0.05, 0.0]])
    # newest first: 4 kept; 3 kept; 2 (5 cm from 3) dropped; 1 (5 cm from 4) dropped;
    # 0 (5 cm from 4) dropped
    np.testing.assert_array_equal(bayes.filter_viewpoints(pos, 0.2), [3, 4])
    np.testing.assert_array_equal(bayes.filter_viewpoints(pos, 0.01), [0, 1, 2, 3, 4])


# ---- units -------------------------------------------------------------------------------
def test_mean_field_coefficients():
    r = np.array([0.0, 1.0, 2.52, np.nan])
    x, y = bayes.expected_echo_probabilities(r)
    assert x[0] == pytest.approx(1.0) and y[0] == pytest.approx(1 - 0.4 / 253)
    assert x[3] == pytest.approx(0.6) and y[3] == 0.0
    assert x[2] == pytest.approx(0.6 + 0.4 / 253) and y[2] == pytest.approx(0.6)
    A, _ = bayes.mean_field_coefficients(np.array([1.0, 1e-300, 0.0]), np.array([1.0] * 3),
                                         bayes.DEFAULT_PARAMS.lam)
    assert A[0] == pytest.approx(1 - math.exp(-10))
    assert A[2] == pytest.approx(10 * math.exp(-10)) and A[1] == pytest.approx(A[2])


def test_reading_score_empty_map_and_floor():
    # empty map: an echo has probability 0 -> floored; a no-echo reading probability 1
    s = bayes.reading_score(np.ones(2), np.ones(2), np.array([False, True]),
                            bayes.DEFAULT_PARAMS.p_min)
    np.testing.assert_allclose(s, [math.log(1e-4), 0.0])
    assert bayes.log_poisson(0, bayes.DEFAULT_PARAMS.lam) == pytest.approx(-10.0)
    assert bayes.log_poisson(3, bayes.DEFAULT_PARAMS.lam) == pytest.approx(
        -10 + 3 * math.log(10) - math.log(6))


def _readings(env, model, views):
    scans = _scans(env, model, views, seed=3)
    return bayes.readings_from_scans(scans, model)


def test_fast_edge_gains_equal_model():
    env = parse_environment(ROOM)
    r = _readings(env, THESIS_MODEL, [(0.5, 0.5, 0.0), (1.8, 1.2, 0.3)])
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.5, -0.5], [3.0, 2.5], (300, 2))
    ref = bayes.mean_field_score(r, [edge(p) for p in pts])
    # pruning pairs with echo probability < p_negligible costs at most ~1e-4 a pair
    np.testing.assert_allclose(bayes.mean_field_edge_scores(r, pts), ref, atol=1e-2)
    grid, origin = edge_search.edge_grid_gains(r)
    i, j = np.unravel_index(np.argsort(grid.ravel())[-5:], grid.shape)
    gp = origin + np.column_stack([j, i]) * r.params.edge_grid
    np.testing.assert_allclose(grid[i, j] + r.base.sum(),
                               bayes.mean_field_score(r, [edge(p) for p in gp]), atol=1e-2)


def test_fast_wall_gains_equal_model():
    env = parse_environment(ROOM)
    r = _readings(env, THESIS_MODEL, [(0.5, 0.5, 0.0), (1.8, 1.2, 0.3), (0.6, 1.5, 0.1)])
    for spec, surface in ((False, "rough"), (True, "specular")):
        rh = np.array([0.0, 2.0, 2.5, 1.2, 0.7])
        th = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.3])
        score, l1, l2 = bayes.mean_field_wall_scores(r, rh, th, surface)
        for k in np.flatnonzero(np.isfinite(score)):
            a, b = wall_search.line_endpoints(rh[k], th[k], l1[k], l2[k])
            # a hair longer so the beams touching the endpoints count in the model too
            u = (b - a) / np.hypot(*(b - a))
            ref = bayes.mean_field_score(r, [wall(a - 1e-9 * u, b + 1e-9 * u, surface)])
            assert score[k] == pytest.approx(ref[0], abs=2e-3)
        # the grid pass agrees with the per-line version
        grid, rr, tt = wall_search.wall_grid_gains(r, spec)
        ti, ji = np.nonzero(np.isfinite(grid))
        pick = np.argsort(grid[ti, ji])[-6:]
        g2, _, _ = wall_search.wall_line_gains(r, rr[ji[pick]], tt[ti[pick]], spec)
        np.testing.assert_allclose(grid[ti[pick], ji[pick]], g2, atol=1e-9)


def test_gain_terms_match_bin_probabilities():
    r = bayes.Readings(np.zeros((4, 3)), [0.5, 1.0, np.nan, 0.0], np.zeros(4, int))
    p, mu, sig = np.array([0.7, 1.0, 0.5, 0.9]), np.array([0.51, 0.8, 2.0, 0.01]), \
        np.array([0.01, 0.05, 0.02, 0.01])
    _, ge, gt = bin_probabilities(np.array([0.5, 1.0, np.nan, 0.0]), p, mu, sig)
    ref = np.log(np.maximum(r.A * ge - r.B * gt, 1e-4)) - r.base
    np.testing.assert_allclose(search.gain_terms(r, np.arange(4), p, mu, sig), ref,
                               atol=1e-12)


def test_nelder_mead_batch_finds_minima():
    centres = np.array([[0.3, -0.2], [1.0, 1.0]])

    def f(x, which):
        return np.sum((x - centres[which]) ** 2, axis=1) + 1.0

    x, fv, conv = search.nelder_mead_batch(f, np.zeros((2, 2)), np.array([0.1, 0.1]),
                                           ftol=1e-8, max_iter=200)
    assert conv.all()
    np.testing.assert_allclose(x, centres, atol=1e-3)
    _, _, conv = search.nelder_mead_batch(f, np.zeros((2, 2)), np.array([0.1, 0.1]),
                                          ftol=1e-12, max_iter=3)
    assert not conv.any()  # abandoned after too many iterations


def test_hill_climbing_prefers_one_explaining_wall():
    """Figure 9.10: one long wall explains the readings; the map is not all maxima.

    The fragments re-explain the wall's readings; under a flat prior over a few square
    metres (log P_f = -2 per feature, eq. 9.2) each costs more than it adds, so the climb
    stops at the one wall, the best of every subset on the map score."""
    env = parse_environment(ROOM)
    scans = _scans(env, SHARP, [(0.6, 1.0, 0.0), (1.8, 1.4, 0.0)], seed=3)
    north = wall((2.5, 2.0), (0.0, 2.0), "specular")
    bits = [wall((0.2 + k * 0.4, 2.0), (0.4 + k * 0.4, 2.0), "specular") for k in range(5)]
    cands = [*bits, north]
    assert bayes.combine_features(bayes.readings_from_scans(scans, SHARP), cands).chosen[0] == 5
    r = bayes.readings_from_scans(scans, SHARP, bayes.BayesParams(feature_log_prior=-2.0))
    comb = bayes.combine_features(r, cands)
    assert comb.chosen == [5]  # the wall alone: not every local maximum
    best = max((bayes.map_score(r, [cands[k] for k in sub]), sub)
               for n in range(len(cands) + 1) for sub in itertools.combinations(range(6), n))
    assert best[1] == (5,) and comb.scores[-1] == pytest.approx(best[0])


def test_per_feature_prior_charges_each_feature_and_is_off_by_default():
    """Eq. 9.2's prod_i P_f(f_i): log P_f added once per feature to the map score, in both
    hill-climbing paths; 0 (the default) leaves every score exactly as it was."""
    env = parse_environment(ROOM)
    scans = _scans(env, SHARP, [(0.6, 1.0, 0.0), (1.8, 1.4, 0.0)], seed=3)
    feats = [wall((2.5, 2.0), (0.0, 2.0), "specular"), edge((2.5, 2.0))]
    flat = bayes.readings_from_scans(scans, SHARP)
    lp = bayes.readings_from_scans(scans, SHARP, bayes.BayesParams(feature_log_prior=-3.0))
    assert bayes.map_score(lp, feats) == pytest.approx(bayes.map_score(flat, feats) - 6.0)
    assert bayes.BayesParams().feature_log_prior == 0.0
    assert bayes.map_score(flat, feats) == (float(bayes.reading_scores(flat, feats).sum())
                                            + bayes.log_poisson(2, 10.0))
    bits = [wall((0.2 + k * 0.4, 2.0), (0.4 + k * 0.4, 2.0), "specular") for k in range(5)]
    slow = bayes.combine_features(numpy_reference(lp), [*bits, *feats])
    fast = bayes.combine_features(lp, [*bits, *feats])
    assert fast.chosen == slow.chosen
    np.testing.assert_allclose(fast.scores, slow.scores, rtol=0, atol=1e-9)


def test_free_space_grid_and_map_file(noise_free):
    env, scans, res = noise_free
    g = res.sonar_map.grid
    assert np.allclose(np.round(g.origin / 0.1) * 0.1, g.origin)
    i, j, _ = g.cell_of(np.array([[1.0, 1.0], [0.8, 0.4]]))
    assert (g.marks[i, j] == FREE).all()  # open space and the robot's path
    i, j, _ = g.cell_of(np.array([[2.55, 1.0]]))
    assert g.marks[i[0], j[0]] != FREE  # behind the east wall
    i, j, _ = g.cell_of(np.array([[1.0, 2.0 - 1e-3]]))
    assert g.marks[i[0], j[0]] == OCCUPIED
    obj = res.sonar_map.to_json()
    assert obj["method"] == "bayes" and obj["scans"] == len(scans)


def test_deterministic_and_build_map_smoke(noise_free):
    _, scans, _ = noise_free
    a = bayes.build_map(scans[:6], model=SHARP).to_json()
    b = bayes.build_map(scans[:6], model=SHARP).to_json()
    assert a == b
    assert bayes.build_map([], model=SHARP).features == []


# ---- the fast paths (issue 7, item 3) equal their reference versions ----------------------
@pytest.fixture(scope="module")
def noisy_readings():
    env = parse_environment(ROOM)
    return _readings(env, THESIS_MODEL, _NOISY_VIEWS)


def test_wall_prefilter_is_a_necessary_condition(noisy_readings):
    """Every (line, reading) pair within reach passes the cheap prefilter, at every
    incidence (grazing included), for both surfaces, so pruning by it changes nothing."""
    r = noisy_readings
    rh, th = np.meshgrid(np.arange(0.0, 4.0, 0.031), np.linspace(0, 2 * np.pi, 73))
    rh, th = rh.ravel(), th.ravel()
    li = np.repeat(np.arange(len(rh)), len(r))
    ridx = np.tile(np.arange(len(r)), len(rh))
    cth, sth = np.cos(th[li]), np.sin(th[li])
    diff = rh[li] - (r.sensor[ridx, 0] * cth + r.sensor[ridx, 1] * sth)
    side, d = np.where(diff > 0, 1, -1), np.abs(diff)
    for spec in (False, True):
        c = wall_search._wall_constants(r, th[li], ridx, side, spec)
        within = c["ok"] & (d <= c["dcap"]) & (d > 1e-9)
        pre = wall_search._wall_prefilter(r, ridx, side, d, cth, sth, spec)
        assert within.sum() > 1000
        assert not (within & ~pre).any()
        assert pre.mean() < 0.5  # and it does prune


def test_grouped_best_equals_reference():
    rng = np.random.default_rng(1)
    for trial in range(200):
        m, ng = int(rng.integers(1, 300)), int(rng.integers(1, 20))
        g = rng.integers(0, ng, m)
        if trial % 2:
            g = np.sort(g)
        left = rng.uniform(-3, 3, m)
        right = left + rng.uniform(0, 1, m)
        for arr, src in ((left, left), (right, left), (right, right)):  # exact ties
            dup = rng.random(m) < 0.3
            arr[dup] = src[rng.integers(0, m, dup.sum())]
        right[rng.random(m) < 0.05] = np.inf
        left[rng.random(m) < 0.05] = -np.inf
        gain = rng.normal(0.5, 2, m)
        sup = None if trial % 4 < 2 else rng.random(m) < 0.6
        # the batched version against the one-line reference, line by line
        ref = np.array([wall_search.best_subline(left[g == k], right[g == k], gain[g == k],
                                            None if sup is None else sup[g == k])[0]
                        for k in range(ng)])
        np.testing.assert_allclose(wall_search._grouped_best(g, left, right, gain, ng, sup), ref,
                                   atol=1e-9)


def _combine_dense(readings, candidates):
    """The hill-climbing of 9.3.4 over every (reading, candidate) pair (reference)."""
    params = readings.params
    ge, gt = bayes.feature_bin_probabilities(readings, candidates)
    kb = (~readings.censored).astype(float)
    G, H = np.ones(len(readings)), np.ones(len(readings))
    cur = bayes.reading_score(G, H, readings.censored, params.p_min)
    scores, chosen = [float(cur.sum()) + bayes.log_poisson(0, params.lam)], []
    free = np.ones(len(candidates), dtype=bool)
    while free.any():
        new = np.log(np.maximum(G[:, None] * ge - (H * kb)[:, None] * (gt * kb[:, None]),
                                params.p_min))
        gain = (new - cur[:, None]).sum(axis=0)
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        n = len(chosen)
        delta = gain[k] + bayes.log_poisson(n + 1, params.lam) - bayes.log_poisson(n, params.lam)
        if not delta > 0:
            break
        chosen.append(k)
        free[k] = False
        G, H, cur = G * ge[:, k], H * gt[:, k], new[:, k]
        scores.append(scores[-1] + float(delta))
    return chosen, scores


def test_sparse_combination_equals_dense(noisy_readings):
    r = noisy_readings
    cands = [{k: v for k, v in f.items() if k != "score"} for f in bayes.plausible_features(r)]
    assert len(cands) > 10
    comb = bayes.combine_features(r, cands)
    chosen, scores = _combine_dense(r, cands)
    assert comb.chosen == chosen and len(chosen) > 3
    np.testing.assert_allclose(comb.scores, scores, rtol=0, atol=1e-9)


def test_dedupe_equals_pairwise_loop():
    rng = np.random.default_rng(2)
    cands = []
    for k in range(60):
        p = rng.choice([0.0, 0.01, 0.5, 1.0], 2)
        if k % 3 == 0:
            f = edge(p + rng.normal(0, 0.005, 2))
        else:
            f = wall(p, p + [1.0, 0.0] + rng.normal(0, 0.01, 2),
                     "rough" if k % 3 == 1 else "specular")
        f["score"] = float(rng.integers(0, 5))  # ties: the earlier candidate wins
        cands.append(f)
    tol = bayes.DEFAULT_PARAMS.same_feature
    kept = []
    for i in sorted(range(len(cands)), key=lambda i: (-cands[i]["score"], i)):
        f = cands[i]
        dup = False
        for g in kept:
            if f["kind"] == g["kind"] == "edge":
                dup = dup or np.hypot(*np.subtract(f["position"], g["position"])) < tol
            elif f["kind"] == g["kind"] == "wall" and f["surface"] == g["surface"]:
                fa, fb, ga, gb = (np.asarray(x) for x in (f["a"], f["b"], g["a"], g["b"]))
                dup = dup or min(max(np.hypot(*(fa - ga)), np.hypot(*(fb - gb))),
                                 max(np.hypot(*(fa - gb)), np.hypot(*(fb - ga)))) < tol
        if not dup:
            kept.append(f)
    out = plausible._dedupe(cands, bayes.DEFAULT_PARAMS)
    assert out == kept and 5 < len(out) < len(cands)


def test_edge_grid_equals_every_pair(noisy_readings):
    """The pruned grid pass gives every grid point the gain of the full pair test.

    Points within ``near_range`` (10 cm, inside the robot) of a viewpoint are left out: the
    grid pass enumerates each reading's sector only to the angular reach at 10 cm, while
    the pair test accepts any angle below 90 degrees nearer than that."""
    r = noisy_readings
    grid, origin = edge_search.edge_grid_gains(r)
    i, j = np.indices(grid.shape)
    g = r.params.edge_grid  # grid points as the pass makes them: integer multiples of g
    pts = (np.round(origin / g).astype(int) + np.column_stack([j.ravel(), i.ravel()])) * g
    near = np.hypot(pts[:, None, 0] - r.sensor[None, :, 0],
                    pts[:, None, 1] - r.sensor[None, :, 1]).min(axis=1)
    far = near >= r.params.near_range + 1e-9
    assert far.sum() > 1000
    np.testing.assert_allclose(grid.ravel()[far], edge_search.edge_gains(r, pts[far]), atol=1e-9)


def test_shared_ray_distances_same_free_space(noisy_readings):
    r = noisy_readings
    env = parse_environment(ROOM)
    feats = _true_features(env)
    a, b, _, _ = bayes.feature_arrays(feats)
    ge, gt = bayes.feature_bin_probabilities(r, feats)
    t = freespace.beam_wall_distances(r, a, b)
    reach = freespace.free_reach(r, feats, ge, gt)
    np.testing.assert_array_equal(freespace.free_reach(r, feats, ge, gt, ray_t=t), reach)
    args = (r, reach, a, b, np.zeros(2), 0.1, (30, 30), r.params.beam_half_width)
    cells = freespace.beam_free_cells(*args)
    assert len(cells) > 50
    np.testing.assert_array_equal(freespace.beam_free_cells(*args, ray_t=t), cells)


# ---- the compiled kernels (search_kernels) equal the numpy reference -----------------------
def test_kernel_special_functions_match_scipy():
    from scipy.special import j1, ndtr

    from thesis_lib.mapping.bayes import search_kernels as kern

    x = np.concatenate([np.linspace(-16.0, 16.0, 2001), [0.0, 1e-9, 4.999999, 5.0, 5.000001]])
    got = np.array([kern.bessel_j1(v) for v in x])
    np.testing.assert_allclose(got, j1(x), rtol=1e-13, atol=1e-16)
    z = np.concatenate([np.linspace(-40.0, 40.0, 2001), [-np.inf, np.inf, 1.0, -1.0]])
    np.testing.assert_allclose([kern.normal_cdf(v) for v in z], ndtr(z), rtol=1e-13, atol=1e-300)


def test_edge_kernels_equal_reference(noisy_readings):
    r = noisy_readings
    grid, origin = edge_search.edge_grid_gains(r)
    ref, ref_origin = edge_search.edge_grid_gains(numpy_reference(r))
    np.testing.assert_array_equal(origin, ref_origin)
    assert (grid != 0).sum() > 500
    np.testing.assert_allclose(grid, ref, rtol=0, atol=1e-9)
    pts = np.random.default_rng(4).uniform([-0.5, -0.5], [3.0, 2.5], (400, 2))
    got = edge_search.edge_gains(r, pts)
    np.testing.assert_allclose(got, edge_search.edge_gains(numpy_reference(r), pts),
                               rtol=0, atol=1e-9)
    assert (got != 0).sum() > 100


def test_edge_search_pairs_kernel_selects_the_reference_pairs(noisy_readings):
    """The readings each edge search may need (``find_edges``): the kernel picks exactly
    the pairs ``_edge_pairs_relevant`` keeps, in the same order, start after start."""
    from thesis_lib.mapping.bayes import search_kernels as kern

    r = noisy_readings
    starts = np.random.default_rng(6).uniform([-1.0, -1.0], [4.0, 3.5], (300, 2))
    rho = r.params.nm_max_move + r.params.nm_edge_step
    n = len(r)
    sidx, ridx = np.repeat(np.arange(len(starts)), n), np.tile(np.arange(n), len(starts))
    rd, c, table = search.kernel_inputs(r)
    for slack in (rho, 0.0):
        ok = edge_search._edge_pairs_relevant(r, ridx, starts[sidx, 0], starts[sidx, 1],
                                              slack=slack)
        counts, got = kern.edge_search_pairs(rd, c, table, search.f64(starts[:, 0]),
                                             search.f64(starts[:, 1]), float(slack))
        np.testing.assert_array_equal(counts, np.bincount(sidx[ok], minlength=len(starts)))
        np.testing.assert_array_equal(got, ridx[ok])
        assert 0 < ok.sum() < ok.size  # some pairs kept, some pruned
    counts, got = kern.edge_search_pairs(rd, c, table, np.zeros(0), np.zeros(0), float(rho))
    assert len(counts) == 0 and len(got) == 0


def test_searches_on_two_threads_equal_one_after_the_other(noise_free, monkeypatch):
    """``plausible_features`` runs the edge search on a second thread: the same candidates,
    bit for bit, as on one."""
    readings = noise_free[2].readings
    threads = []
    start = plausible._edge_thread
    monkeypatch.setattr(plausible, "_edge_thread", lambda: threads.append(1) or start())
    monkeypatch.setattr(plausible, "_cores", lambda: 2)
    two = plausible.plausible_features(readings)
    assert threads == [1]  # the edge search ran on the second thread
    monkeypatch.setattr(plausible, "_cores", lambda: 1)
    one = plausible.plausible_features(readings)
    assert threads == [1]  # ... and here on this one
    assert len(one) > 3 and repr(two) == repr(one)


def test_a_wall_search_error_is_the_one_raised_and_nothing_outlives_it(noise_free,
                                                                         monkeypatch):
    """An error in the wall search (this thread) is the one raised; the edge search on the
    other thread is cancelled or waited for, never left running; the next map is normal."""
    readings = noise_free[2].readings
    started, finished = [], []

    def edges(r):
        started.append(1)
        out = edge_search.find_edges(r)
        finished.append(1)
        raise RuntimeError("edge search failed too")  # not the one the caller sees
        return out

    def walls(r):
        raise ValueError("wall search failed")

    want = repr(plausible.plausible_features(readings))
    monkeypatch.setattr(plausible, "_cores", lambda: 2)
    monkeypatch.setattr(plausible, "find_edges", edges)
    monkeypatch.setattr(plausible, "find_walls", walls)
    for _ in range(5):
        with pytest.raises(ValueError, match="wall search failed"):
            plausible.plausible_features(readings)
        assert len(started) == len(finished)
    monkeypatch.setattr(plausible, "find_edges", edge_search.find_edges)
    monkeypatch.setattr(plausible, "find_walls", wall_search.find_walls)
    assert repr(plausible.plausible_features(readings)) == want


def _map_features(scans):
    return repr(bayes.build_map(scans, model=SHARP).features)


def test_a_forked_worker_maps_after_its_parent_did(noise_free, monkeypatch):
    """The edge search's thread belongs to the process that started it: a worker forked
    after its parent mapped starts its own (instead of waiting for ever on the parent's)."""
    import multiprocessing

    monkeypatch.setattr(plausible, "_cores", lambda: 2)
    scans = noise_free[1][:8]
    here = _map_features(scans)
    assert plausible._POOL is not None  # the parent's thread is running
    with multiprocessing.get_context("fork").Pool(1) as pool:
        there = pool.apply_async(_map_features, (scans,)).get(timeout=120)
    assert there == here


def test_wall_kernels_equal_reference(noisy_readings):
    r = noisy_readings
    rng = np.random.default_rng(5)
    n = len(r)
    for spec in (False, True):
        grid, _, _ = wall_search.wall_grid_gains(r, spec)
        ref, _, _ = wall_search.wall_grid_gains(numpy_reference(r), spec)
        fin = np.isfinite(ref)
        assert fin.sum() > 30
        np.testing.assert_array_equal(np.isfinite(grid), fin)
        np.testing.assert_allclose(grid[fin], ref[fin], rtol=0, atol=1e-9)
        # the Nelder-Mead objective: random lines, each over a random subset of readings
        b = 3000
        rh, th = rng.uniform(0.0, 3.5, b), rng.uniform(0.0, 2 * np.pi, b)
        counts = rng.integers(0, n + 1, b)
        offsets = np.cumsum(counts) - counts
        flat = np.concatenate([np.sort(rng.choice(n, k, replace=False)) for k in counts])
        args = (r, rh, th, spec, (offsets, counts, flat))
        got = wall_search._wall_objective_gains(*args)
        want = wall_search._wall_objective_gains(numpy_reference(r), *args[1:])
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
        ok = np.isfinite(want)
        assert ok.sum() > 30
        np.testing.assert_allclose(got[ok], want[ok], rtol=0, atol=1e-9)


def test_grouped_best_exact_on_far_lines():
    """The per-line running minimum does not round with the line's index (a line far down
    the batch gets the same best gain as alone)."""
    left, right = np.array([0.0, 2.0]), np.array([1.0, 3.0])
    gain = np.array([5.0 + 1e-9, 5.0])
    alone = wall_search._grouped_best(np.zeros(2, int), left, right, gain, 1)
    far = wall_search._grouped_best(np.full(2, 899), left, right, gain, 900)
    assert far[899] == alone[0] == wall_search.best_subline(left, right, gain)[0]


def test_kernel_map_equals_reference_map(noise_free):
    _, scans, _ = noise_free
    params = bayes.BayesParams(filter_radius=0.0)
    a = bayes.build(scans[:8], model=SHARP, params=params)
    b = bayes.build(scans[:8], model=SHARP,
                    params=dataclasses.replace(params, compiled=False))
    # the same features, to rounding (the kernels' libm and angle-sum identities; two
    # additions that raise the map score by amounts equal to rounding may swap places)
    def key(f):
        return (f["kind"], f.get("surface", ""),
                tuple(np.round(np.ravel([f[k] for k in ("a", "b", "position") if k in f]), 6)))

    fa, fb = sorted(a.sonar_map.features, key=key), sorted(b.sonar_map.features, key=key)
    assert len(fa) == len(fb) > 3
    for x, y in zip(fa, fb, strict=True):
        assert sorted(x) == sorted(y) and x["kind"] == y["kind"]
        assert x.get("surface") == y.get("surface")
        for key in ("a", "b", "position"):
            if key in x:
                np.testing.assert_allclose(x[key], y[key], rtol=0, atol=1e-9)
    assert a.combination.scores[-1] == pytest.approx(b.combination.scores[-1], abs=1e-9)


def _kernel_vs_batch_simplex(r, kind, x0, steps, specular):
    """The compiled simplex (kernel ``nelder_mead``) and ``nelder_mead_batch`` with the
    kernels' objective, each search over a random subset of the readings."""
    from thesis_lib.mapping.bayes import search_kernels as kern

    rd, c, table = search.kernel_inputs(r)
    n = len(r)
    rng = np.random.default_rng(11 + kind)
    counts = rng.integers(n // 2, n + 1, len(x0))
    offsets = np.cumsum(counts) - counts
    flat = np.concatenate([np.sort(rng.choice(n, k, replace=False)) for k in counts])

    def fun(x, which):
        if kind == kern.EDGE:
            return -kern.edge_point_gains(rd, c, table, search.f64(x[:, 0]),
                                          search.f64(x[:, 1]), offsets[which],
                                          counts[which], flat, False)
        g = kern.wall_line_gains(rd, c, search.f64(x[:, 0]), search.f64(x[:, 1]),
                                 offsets[which], counts[which], flat, specular)
        return -np.where(np.isfinite(g), g, -1e6)

    p = r.params
    want = search.nelder_mead_batch(fun, x0, steps, p.nm_ftol, p.nm_max_iter)
    got = kern.nelder_mead(kind, search.f64(x0), search.f64(steps), float(p.nm_ftol),
                           int(p.nm_max_iter), rd, c, offsets, counts, flat, specular)
    return got, want


def test_kernel_simplex_equals_batch_simplex(noisy_readings):
    """The compiled Nelder-Mead of the searches takes the same steps as the batched numpy
    one (9.3.3): the same best vertices, values and convergence flags, bit for bit."""
    from thesis_lib.mapping.bayes import search_kernels as kern

    r = noisy_readings
    rng = np.random.default_rng(7)
    p = r.params
    pts = rng.uniform([-0.3, -0.3], [2.8, 2.3], (150, 2))
    got, want = _kernel_vs_batch_simplex(r, kern.EDGE, pts, np.array([p.nm_edge_step] * 2),
                                         False)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    assert got[2].sum() > 50 and np.abs(got[0] - pts).max() > 0.01
    lines = np.column_stack([rng.uniform(0.0, 3.0, 150), rng.uniform(0.0, 2 * np.pi, 150)])
    for spec in (False, True):
        got, want = _kernel_vs_batch_simplex(r, kern.WALL, lines,
                                             np.array([p.nm_r_step, p.nm_theta_step]), spec)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
        # some searches find a wall, and they move
        assert (got[1] < 0).sum() >= 5 and np.abs(got[0] - lines).max() > 0.01


def test_beam_cells_kernel_equals_reference(noise_free):
    """The compiled ray marching of the free-space grid (9.4.1) sweeps the same cells as
    the numpy reference, walls stopping the rays."""
    _, _, res = noise_free
    r = res.readings
    feats = res.sonar_map.features
    a, b, _, _ = bayes.feature_arrays(feats)
    reach = np.random.default_rng(3).uniform(0.0, r.model.max_range, len(r))
    args = (r, reach, a, b, np.array([-1.0, -1.2]), 0.1, (45, 52), r.params.beam_half_width)
    got = freespace.beam_free_cells(*args)
    want = freespace.beam_free_cells(numpy_reference(r), *args[1:])
    np.testing.assert_array_equal(got, want)
    assert got.dtype == want.dtype and len(got) > 200
    assert len(got) < len(freespace.beam_free_cells(r, reach, a[:0], b[:0], *args[4:]))


def test_wall_line_ends_kernel_equals_reference(noisy_readings):
    """The compiled best sub-line with its endpoints (the searches' last step and
    ``mean_field_wall_scores``) equals ``best_subline`` over ``_line_pairs``: the same
    gains, the same ends (the shortest of the best walls), ``-inf`` and NaN alike."""
    r = noisy_readings
    rng = np.random.default_rng(9)
    rh, th = rng.uniform(0.0, 3.5, 2000), rng.uniform(0.0, 2 * np.pi, 2000)
    for spec in (False, True):
        got = wall_search.wall_line_gains(r, rh, th, spec)
        want = wall_search.wall_line_gains(numpy_reference(r), rh, th, spec)
        ok = np.isfinite(want[0])
        assert ok.sum() > 100 and (~ok).sum() > 100
        np.testing.assert_array_equal(np.isfinite(got[0]), ok)
        np.testing.assert_array_equal(np.isnan(got[1]), np.isnan(want[1]))
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g[ok], w[ok], rtol=0, atol=1e-9)


def test_kernel_step_functions_ties_equal_best_subline():
    """The compiled f(l), g(l) sweep (summed per candidate end) on ties: repeated left and
    right ends, an l1 equal to an l2 (not allowed: l1 < l2), unsupported and negative
    entries, gives ``best_subline``'s gain and ends."""
    from thesis_lib.mapping.bayes import search_kernels as kern

    rng = np.random.default_rng(21)
    for _ in range(300):
        m = int(rng.integers(1, 12))
        left = rng.integers(0, 6, m).astype(float) * 0.5
        right = left + rng.integers(0, 4, m) * 0.5
        gain = rng.choice([-1.0, -0.25, 0.5, 1.0, 2.0], m)
        sup = rng.random(m) < 0.7
        want = wall_search.best_subline(left, right, gain, sup)
        got = kern._line_best(left.copy(), right.copy(), gain.copy(), sup.copy(), m, -1.0)
        assert got == pytest.approx(want[0], abs=1e-12) or (got == want[0] == -np.inf)
        ends = kern._line_ends_into(left, right, gain, sup, m, np.empty((4, m + 1)))
        np.testing.assert_allclose(ends, want, rtol=0, atol=1e-12)
