"""Chapter 9: the Bayesian feature-based sonar mapper.

A map is a set of features (specular walls, rough walls, edges; 9.3.1). Its *map score*
(equation 9.4) is the log posterior of the map given every reading: the sum of the
*reading scores* (equation 9.5) plus the log Poisson prior on the number of features
(equation 9.2, lambda = 10). Searching all maps is intractable, so the *mean-field score*
(equation 9.6, appendix C) of a single feature is searched instead (9.3.3: edges on a
10 cm grid, walls in Hough coordinates), every local maximum is refined by Nelder-Mead,
and the plausible features are combined by hill-climbing on the map score (9.3.4). The
readings are first filtered by viewpoint (9.3.5); the free-space map of 9.4.1 is built
from the feature map so that every map can be scored with Lee and Recce's quality.

The exhaustive searches and the simplex live in :mod:`thesis_lib.mapping.bayes_search`;
this module holds the formulas, the readings, the combination step and ``build_map``.

Conventions: metres, radians, natural logs; a reading's range is NaN when no echo came
back (the sensor's censored maximum, 2.53 m; ``docs/decisions.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaln

from thesis_lib import geometry
from thesis_lib.mapping import bayes_map_kernels as mk
from thesis_lib.mapping import bayes_search as search
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, UNKNOWN, Grid
from thesis_lib.mapping.mapfile import SonarMap
from thesis_lib.mapping.mapfile import edge as edge_feature
from thesis_lib.mapping.mapfile import wall as wall_feature
from thesis_lib.sonar.model import (
    THESIS_MODEL,
    SensorModel,
    bin_probabilities,
    edge_echo,
    wall_echo,
)


@dataclass(frozen=True)
class BayesParams:
    """Every constant of the chapter 9 mapper, with the thesis's values."""

    lam: float = 10.0  # Poisson mean of the number of features, lambda (9.2.1, eq. 9.2)
    feature_log_prior: float = 0.0  # log P_f(f) of each feature (eq. 9.2): 0 = the thesis's
    #   flat reference prior; negative values charge each feature (a sensitivity run, 9.3.4)
    p_min: float = 1e-4  # probability floor limit (9.2.1)
    p_expect: float = 0.4  # echo probability of an "average" feature (appendix C; errata)
    edge_grid: float = 0.1  # m, exhaustive edge search spacing (9.3.3)
    r_h_step: float = 0.1  # m, Hough r_h spacing of the wall search (9.3.3)
    theta_h_step: float = float(np.radians(30.0))  # rad, Hough theta_h spacing (9.3.3)
    nm_ftol: float = 0.05  # Nelder-Mead fractional tolerance (9.3.3)
    nm_max_iter: int = 50  # Nelder-Mead searches taking longer are abandoned (9.3.3)
    nm_edge_step: float = 0.05  # m, initial simplex size: half the edge grid (impl.)
    nm_r_step: float = 0.05  # m, initial simplex size in r_h (impl.)
    nm_theta_step: float = float(np.radians(15.0))  # rad, initial simplex in theta_h (impl.)
    filter_radius: float = 0.2  # m, reading filter: one viewpoint per 20 cm (9.3.5)
    robot_width: float = 0.25  # m, "dangerous" within one ARNE width (9.4.1, 4.5.4)
    free_grid: float = 0.1  # m, the free-space map's cells (9.4.1)
    beam_half_width: float = 0.2618  # rad, sonar beam swept free in 9.4.1 (15 deg, 4.5.1)
    # -- implementation: which (reading, feature) pairs can matter --------------------------
    p_negligible: float = 1e-4  # echo probabilities below this leave a reading unchanged
    n_sigma: float = 6.0  # an echo mean more than this many s.d. past a bin cannot reach it
    reach_margin: float = 0.1  # m: no echo from a feature farther than max range + this
    near_range: float = 0.1  # m: edges closer than this are never pruned by angle
    min_gain: float = 0.0  # a refined feature is plausible only above this gain
    grid_min_gain: float = 0.0  # grid local maxima with no gain start no search (impl.)
    nm_max_move: float = 0.3  # m: a search that wanders farther than this is abandoned
    same_feature: float = 0.02  # m: refined features this close are one candidate
    same_angle: float = float(np.radians(2.0))  # rad: ... and walls this parallel


DEFAULT_PARAMS = BayesParams()


# ---- readings ------------------------------------------------------------------------------
@dataclass
class Readings:
    """Readings flattened from scans, with the per-reading terms of appendix C.

    ``sensor`` (N, 3) is ``[x, y, beam heading]`` (m, rad); ``r`` (N,) the range (m, NaN
    = no echo); ``scan`` (N,) the index of the scan each came from. Derived: ``censored``
    (no echo), the bin edges ``lo, hi`` (m), and ``A, B`` (appendix C) with ``base`` the
    mean-field term of a reading that the candidate feature cannot reach.
    """

    sensor: np.ndarray
    r: np.ndarray
    scan: np.ndarray
    model: SensorModel = field(default=THESIS_MODEL, repr=False)
    params: BayesParams = field(default=DEFAULT_PARAMS, repr=False)

    def __post_init__(self):
        self.sensor = np.asarray(self.sensor, dtype=float).reshape(-1, 3)
        self.r = np.asarray(self.r, dtype=float).reshape(-1)
        self.scan = np.asarray(self.scan, dtype=np.int64).reshape(-1)
        m = self.model
        h = m.resolution / 2
        self.censored = ~np.isfinite(self.r) | (self.r >= m.max_range - h)
        rr = np.where(self.censored, m.max_range, self.r)
        self.lo = np.where(rr <= h, -np.inf, rr - h)
        self.hi = np.where(self.censored, np.inf, rr + h)
        # an echo mean must come below `top` to change P(X >= r) or P(X > r)
        self.top = np.where(self.censored, self.lo, self.hi)
        x, y = expected_echo_probabilities(self.r, self.params, m)
        self.A, self.B = mean_field_coefficients(x, y, self.params.lam)
        self.B = np.where(self.censored, 0.0, self.B)
        self.base = np.log(np.maximum(self.A - self.B, self.params.p_min))
        self.cos_heading = np.cos(self.sensor[:, 2])
        self.sin_heading = np.sin(self.sensor[:, 2])

    def __len__(self) -> int:
        return len(self.r)

    def subset(self, keep) -> Readings:
        keep = np.asarray(keep)
        return Readings(self.sensor[keep], self.r[keep], self.scan[keep], self.model,
                        self.params)


def readings_from_scans(scans, model: SensorModel = THESIS_MODEL,
                        params: BayesParams = DEFAULT_PARAMS) -> Readings:
    """Flatten :class:`~thesis_lib.trace.Scan` objects into :class:`Readings`.

    Each scan sits at its ``best_pose``; the sonar is at the robot centre, so a reading's
    sensor pose is ``(x, y, theta + bearing)``.
    """
    sensor, r, idx = [], [], []
    for k, sc in enumerate(scans):
        pose = np.asarray(sc.best_pose, dtype=float)
        ang = np.asarray(sc.angles, dtype=float)
        sensor.append(np.column_stack([np.full(len(ang), pose[0]), np.full(len(ang), pose[1]),
                                       geometry.wrap_angle(pose[2] + ang)]))
        r.append(np.asarray(sc.ranges, dtype=float))
        idx.append(np.full(len(ang), k))
    if not sensor:
        return Readings(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), model, params)
    return Readings(np.vstack(sensor), np.concatenate(r), np.concatenate(idx), model, params)


def filter_viewpoints(positions, radius: float = 0.2) -> np.ndarray:
    """The reading filter of 9.3.5 on viewpoints: indices of the scans kept.

    Scans are examined newest first; a scan is kept unless a kept scan was taken within
    ``radius`` (m) of it (errata: every return of a scan shares its viewpoint, so the filter
    keeps or drops whole scans). Returns the kept indices in increasing order.
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    kept: list[int] = []
    for k in range(len(pos) - 1, -1, -1):
        if kept:
            d = np.hypot(*(pos[kept] - pos[k]).T)
            if np.any(d < radius):
                continue
        kept.append(k)
    return np.array(sorted(kept), dtype=np.int64)


# ---- appendix C: the mean-field coefficients -----------------------------------------------
def expected_echo_probabilities(r, params: BayesParams = DEFAULT_PARAMS,
                                model: SensorModel = THESIS_MODEL):
    """``x_alpha, y_alpha`` of appendix C: an average feature's ``P(X >= r)``, ``P(X > r)``.

    The average feature echoes with probability ``p_expect`` (0.4) and, if it does, every
    reading bin below the maximum (0, 0.01, ..., 2.52 m: 253 bins) is equally likely
    (appendix C; errata). A no-echo reading (NaN or at the maximum) gets ``x = 1 - p_expect``
    and ``y = 0`` (censored: its ``B`` term vanishes).
    """
    r = np.asarray(r, dtype=float)
    n = int(round(model.max_range / model.resolution))
    h = model.resolution / 2
    censored = ~np.isfinite(r) | (r >= model.max_range - h)
    k = np.clip(np.round(np.where(censored, 0.0, r) / model.resolution), 0, n - 1)
    pe = params.p_expect
    x = np.where(censored, 1.0 - pe, (1.0 - pe) + pe * (n - k) / n)
    y = np.where(censored, 0.0, (1.0 - pe) + pe * (n - k - 1) / n)
    return x, y


def mean_field_coefficients(x, y, lam: float = 10.0):
    """``A_alpha = e^-lambda (e^(lambda x) - 1) / x`` and the same for ``B`` in ``y``
    (appendix C): the sum over the Poisson number of other features of their averaged
    products. ``x = 0`` gives the limit ``lambda e^-lambda``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)

    def coef(v):
        safe = np.where(v > 0, v, 1.0)
        return np.where(v > 0, np.exp(-lam) * np.expm1(lam * safe) / safe, lam * np.exp(-lam))

    return coef(x), coef(y)


# ---- the reading, map and mean-field scores ------------------------------------------------
def reading_score(ge_products, gt_products, censored, p_min: float = 1e-4):
    """Equation 9.5: ``log[prod_i P(X_i >= r) - prod_i P(X_i > r)]``, floored at ``p_min``.

    ``ge_products``, ``gt_products`` are the products over the map's features (1 for an
    empty map). A censored (no-echo) reading has no second product (errata): its score is
    ``log prod_i P(X_i >= max)``. The floor ``p_min`` (9.2.1) applies to the bracket, the
    predicted probability of the reading.
    """
    ge = np.asarray(ge_products, dtype=float)
    gt = np.where(censored, 0.0, np.asarray(gt_products, dtype=float))
    return np.log(np.maximum(ge - gt, p_min))


def log_poisson(n: int, lam: float = 10.0) -> float:
    """``log P(N_f = n)`` of the Poisson prior (equation 9.2)."""
    return float(-lam + n * math.log(lam) - gammaln(n + 1))


def mean_field_term(ge, gt, A, B, p_min: float = 1e-4):
    """One reading's term of equation 9.6 / C.1: ``log[A P(X >= r) - B P(X > r)]``, with the
    floor ``p_min`` on the bracket (``B = 0`` for a censored reading)."""
    return np.log(np.maximum(A * ge - B * gt, p_min))


def feature_arrays(features):
    """Split map feature dicts into wall endpoints ``a, b`` (K, 2), ``specular`` (K,) and
    edge positions (E, 2)."""
    walls = [f for f in features if f["kind"] == "wall"]
    edges = [f for f in features if f["kind"] == "edge"]
    a = np.array([f["a"] for f in walls], float).reshape(-1, 2)
    b = np.array([f["b"] for f in walls], float).reshape(-1, 2)
    spec = np.array([f.get("surface") == "specular" for f in walls], bool)
    pts = np.array([f["position"] for f in edges], float).reshape(-1, 2)
    return a, b, spec, pts


def _kernel_readings(readings: Readings):
    """``(reading table, constants)`` of :mod:`~thesis_lib.mapping.bayes_map_kernels`,
    cached on the readings object."""
    cache = readings.__dict__.get("_map_kernel_inputs")
    if cache is None:
        reach = readings.model.max_range + readings.params.reach_margin
        cache = (mk.reading_table(readings), mk.constants(readings.model, reach))
        readings.__dict__["_map_kernel_inputs"] = cache
    return cache


def _kernel_features(readings: Readings, features):
    """Features as the kernels take them: ``(kind, index, a, b, specular, pts, vp,
    angles)``, column k being wall ``index[k]`` of ``a, b, specular`` or edge ``index[k]``
    of ``pts``, with ``bayes_map_kernels.viewpoint_angles`` of the readings."""
    kind = np.array([mk.WALL if f["kind"] == "wall" else mk.EDGE for f in features],
                    np.int64)
    index = np.zeros(len(features), np.int64)
    for w in (mk.WALL, mk.EDGE):
        index[kind == w] = np.arange(int((kind == w).sum()))
    a, b, spec, pts = (np.ascontiguousarray(x) for x in feature_arrays(features))
    vp, angles = mk.viewpoint_angles(readings.sensor[:, :2], a, b, pts)
    return kind, index, a, b, spec, pts, vp, angles


def feature_echoes(readings: Readings, features) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p, mu, sigma)`` (N, K) of each feature's echo for each reading (9.3.1).

    The chapter 8 models with the endpoint model of figure 9.3 (``sonar.model.wall_echo``,
    ``edge_echo``), in the order of ``features``, plus one physical cut: a feature whose
    nearest point is farther than the maximum range (+ ``reach_margin``) cannot return an
    echo within range (the rough-wall model's grazing-incidence tail would otherwise).
    ``surface: unknown`` walls are taken as rough. Runs as the kernel
    ``bayes_map_kernels.feature_echoes`` unless ``bayes_search.KERNELS`` is False.
    """
    n, k = len(readings), len(features)
    if search.KERNELS:
        rd, c = _kernel_readings(readings)
        return mk.feature_echoes(rd, c, *_kernel_features(readings, features))
    p = np.zeros((n, k))
    mu = np.zeros((n, k))
    sigma = np.ones((n, k))
    if k == 0 or n == 0:
        return p, mu, sigma
    model, params = readings.model, readings.params
    reach = model.max_range + params.reach_margin
    s = readings.sensor
    iw = [i for i, f in enumerate(features) if f["kind"] == "wall"]
    ie = [i for i, f in enumerate(features) if f["kind"] == "edge"]
    a, b, spec, pts = feature_arrays(features)
    if iw:
        pw, mw, sw = wall_echo(s, a, b, spec, model)
        dist = geometry.point_segment_distance(s[:, :2], a, b)
        p[:, iw], mu[:, iw], sigma[:, iw] = pw * (dist <= reach), mw, sw
    if ie:
        pe, me, se = edge_echo(s, pts, model)
        dist = np.hypot(pts[None, :, 0] - s[:, 0:1], pts[None, :, 1] - s[:, 1:2])
        p[:, ie], mu[:, ie], sigma[:, ie] = pe * (dist <= reach), me, se
    return p, mu, sigma


def feature_bin_probabilities(readings: Readings, features):
    """``P(X_i >= r_alpha)``, ``P(X_i > r_alpha)`` (N, K) for each reading and feature:
    :func:`feature_echoes` through ``sonar.model.bin_probabilities`` (9.3.1), in one pass
    per pair as the kernel ``bayes_map_kernels.bin_probabilities`` unless
    ``bayes_search.KERNELS`` is False."""
    if search.KERNELS:
        rd, c = _kernel_readings(readings)
        return mk.bin_probabilities(rd, c, *_kernel_features(readings, features))
    p, mu, sigma = feature_echoes(readings, features)
    r = np.where(readings.censored, np.nan, readings.r)[:, None]
    _, ge, gt = bin_probabilities(r, p, mu, sigma, readings.model)
    return ge, gt


def reading_scores(readings: Readings, features) -> np.ndarray:
    """Equation 9.5 for every reading (N,), given a map (a list of feature dicts)."""
    ge, gt = feature_bin_probabilities(readings, features)
    return reading_score(ge.prod(axis=1), gt.prod(axis=1), readings.censored,
                         readings.params.p_min)


def map_score(readings: Readings, features) -> float:
    """Equation 9.4 without its constant: the sum of the reading scores plus ``log P(N_f)``."""
    out = float(reading_scores(readings, features).sum()
                + log_poisson(len(features), readings.params.lam))
    if readings.params.feature_log_prior:  # prod_i P_f(f_i) of eq. 9.2 (0: flat)
        out += len(features) * readings.params.feature_log_prior
    return out


def mean_field_score(readings: Readings, features) -> np.ndarray:
    """Equation 9.6 / C.1 for each single feature (K,): ``sum_alpha log[A P(X >= r) -
    B P(X > r)]`` over every reading, by the chapter 8 models (the reference version)."""
    ge, gt = feature_bin_probabilities(readings, features)
    terms = mean_field_term(ge, gt, readings.A[:, None], readings.B[:, None],
                            readings.params.p_min)
    return terms.sum(axis=0)


def mean_field_edge_scores(readings: Readings, points) -> np.ndarray:
    """Mean-field score (9.6) of an edge at each point ``(M, 2)``: the landscape of
    figures 9.4-9.6 and 9.15. Fast: only the readings whose beam can reach a point count,
    the rest add their feature-free term."""
    gain = search.edge_gains(readings, np.asarray(points, float).reshape(-1, 2))
    return gain + float(readings.base.sum())


def mean_field_wall_scores(readings: Readings, r_h, theta_h, surface: str = "rough"):
    """Best finite sub-line of each infinite line ``(r_h, theta_h)`` (m, rad; Hough
    coordinates about the world origin, figure 9.7) by the ``f(l), g(l)`` method of
    figures 9.8 and 9.9. Returns ``(score, l1, l2)``: the mean-field score (9.6) of the
    best sub-line (``-inf`` where no sub-line qualifies) and its endpoints along the line
    (m from the foot of the origin)."""
    r_h = np.atleast_1d(np.asarray(r_h, float))
    theta_h = np.atleast_1d(np.asarray(theta_h, float))
    gain, l1, l2 = search.wall_line_gains(readings, r_h, theta_h, surface == "specular")
    return gain + float(readings.base.sum()), l1, l2


# ---- 9.3.4: combining the plausible features ----------------------------------------------
@dataclass
class Combination:
    """The result of the hill-climbing of 9.3.4."""

    chosen: list[int]  # indices of the candidates added, in order
    scores: list[float]  # the map score after each addition (the first: the empty map)
    ge: np.ndarray  # (N, K) P(X_i >= r) of every candidate, cached
    gt: np.ndarray  # (N, K) P(X_i > r)


def combine_features(readings: Readings, candidates: list[dict]) -> Combination:
    """Hill-climbing of 9.3.4 from the empty map.

    On each iteration, the change in map score (equation 9.4, Poisson prior included) of
    adding each remaining plausible feature is computed from the cached ``P(X >= r)``,
    ``P(X > r)`` of every candidate and reading and the running products of the map
    (errata: the products over the map's features take the place of ``A``, ``B``); the
    best is added if it raises the score, else the search stops. Runs as the kernel
    ``bayes_map_kernels.hill_climb`` (the same sums in the same order) unless
    ``bayes_search.KERNELS`` is False.
    """
    params = readings.params
    ge, gt = feature_bin_probabilities(readings, candidates)
    keep_b = ~readings.censored
    G = np.ones(len(readings))
    H = np.ones(len(readings))
    cur = reading_score(G, H, readings.censored, params.p_min)
    total = float(cur.sum())
    scores = [total + log_poisson(0, params.lam)]
    if search.KERNELS:
        chosen, sc = mk.hill_climb(ge, gt, np.ascontiguousarray(keep_b), cur.copy(),
                                   float(params.p_min),
                                   _log_prior_table(len(candidates), params.lam,
                                                    params.feature_log_prior), scores[0])
        return Combination([int(k) for k in chosen], [float(v) for v in sc], ge, gt)
    chosen: list[int] = []
    free = np.ones(len(candidates), dtype=bool)
    # A candidate with P(X >= r) = 1 and (or no second product) P(X > r) = 1 leaves a
    # reading's term exactly as it is, so only the other (reading, candidate) pairs are
    # summed; in reading order, as the dense sum over readings would.
    rows, cols = np.nonzero((ge != 1.0) | (keep_b[:, None] & (gt != 1.0)))
    pge = ge[rows, cols]
    pgtb = gt[rows, cols] * keep_b[rows]
    kb = keep_b.astype(float)
    while free.any():
        new = np.log(np.maximum(G[rows] * pge - (H[rows] * kb[rows]) * pgtb, params.p_min))
        gain = np.bincount(cols, weights=new - cur[rows],
                           minlength=len(candidates)).astype(float)  # float if no pairs
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        n = len(chosen)
        delta = gain[k] + log_poisson(n + 1, params.lam) - log_poisson(n, params.lam)
        if params.feature_log_prior:
            delta += params.feature_log_prior
        if not delta > 0:
            break
        chosen.append(k)
        free[k] = False
        G = G * ge[:, k]
        H = H * gt[:, k]
        mine = cols == k
        cur[rows[mine]] = new[mine]
        scores.append(scores[-1] + float(delta))
    return Combination(chosen, scores, ge, gt)


def _log_prior_table(n_max: int, lam: float, feature_log_prior: float = 0.0) -> np.ndarray:
    """:func:`log_poisson` of ``n = 0 .. n_max`` (equation 9.2), the same arithmetic, plus
    ``n`` times the per-feature ``log P_f`` when that is not 0."""
    n = np.arange(n_max + 1)
    out = -lam + n * math.log(lam) - gammaln(n + 1)
    if feature_log_prior:
        out = out + n * feature_log_prior
    return out


# ---- 9.4.1: the free-space map ---------------------------------------------------------------
FREE_RAYS = 13  # rays per swept beam (impl.: 2.5 degrees apart across the 30 degree beam)


def free_space_grid(readings: Readings, features: list[dict], path, *, ge=None, gt=None,
                    bounds=None) -> Grid:
    """The free-space map of 9.4.1 built from a feature map.

    Every cell starts unknown; cells a feature lies in are occupied. For each (filtered)
    reading, the nearest feature in its beam whose probability of producing the reading
    exceeds ``p_min`` sets how far the beam is swept free (a no-echo reading with no such
    feature is swept to the maximum range; an echo that no feature explains frees
    nothing). Each ray of the beam stops at the first mapped wall it meets, so no cell
    behind a wall is freed. Free cells within one robot width of a feature become
    dangerous, and the cells of the robot's path are free.

    ``path`` is the (K, 2) sequence of robot positions (m); ``ge, gt`` may pass the cached
    bin probabilities of ``features``; ``bounds`` (lo, hi) fixes the box the grid covers.
    The beams and the dangerous band run as the kernels ``bayes_map_kernels.swept_free``
    and ``mark_dangerous`` unless ``bayes_search.KERNELS`` is False.
    """
    params, model = readings.params, readings.model
    res = params.free_grid
    path = np.asarray(path, float).reshape(-1, 2)
    a, b, _, pts = feature_arrays(features)
    if bounds is None:
        boxes = [readings.sensor[:, :2] - model.max_range, readings.sensor[:, :2] + model.max_range,
                 path, a, b, pts]
        allp = np.vstack([x for x in boxes if len(x)] or [np.zeros((1, 2))])
        bounds = (allp.min(axis=0), allp.max(axis=0))
    grid = Grid.covering(bounds[0], bounds[1], res, margin=res)
    marks = grid.marks
    occupied = np.zeros(grid.shape, dtype=bool)
    samples = _feature_samples(a, b, pts, res / 4)
    if len(samples):
        i, j, ok = grid.cell_of(samples)
        occupied[i[ok], j[ok]] = True
    # beams swept free
    if len(readings):
        if ge is None or gt is None:
            ge, gt = feature_bin_probabilities(readings, features)
        if search.KERNELS:
            _sweep_free_kernel(readings, features, ge, gt, grid)
        else:
            ray_t = (search.beam_wall_distances(readings, a, b, FREE_RAYS) if len(a)
                     else None)
            reach = search.free_reach(readings, features, ge, gt, FREE_RAYS, ray_t=ray_t)
            cells = search.beam_free_cells(readings, reach, a, b, grid.origin, res,
                                           grid.shape, params.beam_half_width, FREE_RAYS,
                                           ray_t=ray_t)
            free = np.zeros(grid.shape, dtype=bool)
            free.ravel()[cells] = True
            marks[free] = FREE
    # dangerous: within one robot width of a feature
    if search.KERNELS:
        mk.mark_dangerous(marks, grid.origin, res, np.ascontiguousarray(a),
                          np.ascontiguousarray(b), np.ascontiguousarray(pts),
                          float(params.robot_width))
    else:
        fr = np.flatnonzero(marks.ravel() == FREE)
        if len(fr) and (len(a) or len(pts)):
            c = grid.centres()[fr]
            dist = np.full(len(c), np.inf)
            if len(a):
                dist = np.minimum(dist, geometry.point_segment_distance(c, a, b).min(axis=1))
            if len(pts):
                dist = np.minimum(dist, np.hypot(c[:, None, 0] - pts[None, :, 0],
                                                 c[:, None, 1] - pts[None, :, 1]).min(axis=1))
            marks.ravel()[fr[dist < params.robot_width]] = DANGEROUS
    # the robot's own path is free
    if len(path):
        i, j, ok = grid.cell_of(np.vstack([path[:1],
                                           _segment_samples(path[:-1], path[1:], res / 4)]))
        marks[i[ok], j[ok]] = FREE
    marks[occupied] = OCCUPIED
    assert set(np.unique(marks)) <= {UNKNOWN, FREE, DANGEROUS, OCCUPIED}
    return grid


def _sweep_free_kernel(readings: Readings, features: list[dict], ge, gt, grid: Grid) -> None:
    """Mark free the cells the readings' beams sweep (9.4.1) with the kernel
    ``bayes_map_kernels.swept_free``: what ``bayes_search.beam_wall_distances``,
    ``free_reach`` and ``beam_free_cells`` do, in one pass over the readings."""
    params = readings.params
    rd, c = _kernel_readings(readings)
    off = np.linspace(-params.beam_half_width, params.beam_half_width, FREE_RAYS)
    u = geometry.unit((readings.sensor[:, 2:3] + off[None, :]).reshape(-1))
    prob = np.where(readings.censored[:, None], ge, ge - gt)
    kind, index, a, b, _, pts, vp, angles = _kernel_features(readings, features)
    mask, _ = mk.swept_free(rd, c, np.ascontiguousarray(u), FREE_RAYS,
                            np.ascontiguousarray(prob > params.p_min), kind, index, a, b, pts,
                            vp, angles, float(params.beam_half_width),
                            np.asarray(grid.origin, float), float(params.free_grid),
                            int(grid.shape[0]), int(grid.shape[1]))
    grid.marks.ravel()[mask] = FREE


def _feature_samples(a, b, pts, step: float) -> np.ndarray:
    """Points (m) on every feature: the edges ``pts`` and :func:`_segment_samples` of the
    walls ``a-b``."""
    return np.vstack([pts, _segment_samples(a, b, step)])


def _segment_samples(p, q, step: float) -> np.ndarray:
    """Points along each segment ``p-q`` (M, 2), every ``step`` (m) or closer, both ends
    included: for each segment in turn ``p + np.linspace(0, 1, n)[:, None] * (q - p)``,
    ``n = max(2, ceil(|q - p| / step) + 1)``, the same values without the loop."""
    p = np.asarray(p, float).reshape(-1, 2)
    q = np.asarray(q, float).reshape(-1, 2)
    d = q - p
    n = np.maximum(2, np.ceil(np.hypot(d[:, 0], d[:, 1]) / step).astype(np.int64) + 1)
    seg = np.repeat(np.arange(len(p)), n)
    last = np.cumsum(n) - 1
    k = np.arange(len(seg)) - np.repeat(last + 1 - n, n)
    t = k * (1.0 / (n - 1))[seg]  # np.linspace: k * step, the last exactly 1
    t[last] = 1.0
    return p[seg] + t[:, None] * d[seg]


# ---- the whole mapper ----------------------------------------------------------------------
@dataclass
class BayesResult:
    """Everything the mapper found, for notebooks: the map and the steps leading to it."""

    sonar_map: SonarMap
    readings: Readings  # the filtered readings the map was built from
    kept_scans: np.ndarray
    candidates: list[dict]  # plausible features (9.3.3), with their mean-field scores
    combination: Combination
    timings: dict = field(default_factory=dict)


def plausible_features(readings: Readings, timings: dict | None = None) -> list[dict]:
    """The local maxima of the mean-field score (9.3.3): edges and walls of both surfaces,
    each a feature dict with its ``score`` (equation 9.6), refined and de-duplicated."""
    import time

    t0 = time.perf_counter()
    edges = search.find_edges(readings)
    t1 = time.perf_counter()
    walls = search.find_walls(readings)
    t2 = time.perf_counter()
    if timings is not None:
        timings["edges"] = t1 - t0
        timings["walls"] = t2 - t1
    base = float(readings.base.sum())
    out = []
    for pos, gain in edges:
        f = edge_feature(canonical_point(pos))
        f["score"] = gain + base
        out.append(f)
    for a, b, spec, gain in walls:
        f = wall_feature(*canonical_ends(a, b), "specular" if spec else "rough")
        f["score"] = gain + base
        out.append(f)
    return _dedupe(out, readings.params)


FEATURE_DIGITS = 6  # decimals (m) a found feature is rounded to: 1 micrometre


def canonical_point(p) -> np.ndarray:
    """``p`` (m) rounded to :data:`FEATURE_DIGITS` decimals, ``-0.0`` written as ``0.0``.

    impl.: the simplex searches end at maxima known to about 1e-12 m, and the last digits
    depend on the CPU's vector loops (numpy's AVX2/AVX-512 trigonometry differs from its
    baseline loops by an ulp). Rounding here, before the combination and the free-space
    grid use a feature, keeps those digits out of every map and every count derived from it
    (docs/decisions.md, Reproducibility)."""
    return np.round(np.asarray(p, float), FEATURE_DIGITS) + 0.0


def canonical_ends(a, b) -> tuple[np.ndarray, np.ndarray]:
    """A wall's ends rounded by :func:`canonical_point` and ordered so that ``a`` is the
    lexicographically smaller (x, then y): the same wall always has the same ends, whichever
    way round the search (or a sign of zero in ``arctan2``) described it."""
    a, b = canonical_point(a), canonical_point(b)
    return (a, b) if (a[0], a[1]) <= (b[0], b[1]) else (b, a)


def _dedupe(cands: list[dict], params: BayesParams) -> list[dict]:
    """Drop candidates that are the same feature as a better-scoring one (impl.: several
    simplex searches can converge on one maximum). Best first, a candidate is kept unless
    a kept one of its kind (and surface) lies within ``same_feature`` of it: edges by
    position, walls by the farther of their two matched endpoints."""
    if not cands:
        return []
    order = sorted(range(len(cands)), key=lambda i: (-cands[i]["score"], i))
    same = _same_feature_matrix(cands, params.same_feature)
    kept = np.zeros(len(cands), dtype=bool)
    for i in order:
        if not (same[i] & kept).any():
            kept[i] = True
    return [cands[i] for i in order if kept[i]]


def _same_feature_matrix(cands: list[dict], tol: float) -> np.ndarray:
    """(K, K) whether candidates i and j count as one feature for :func:`_dedupe`."""
    k = len(cands)
    kind = np.array([f["kind"] == "edge" for f in cands])
    surf = np.array([f.get("surface", "") for f in cands])
    pa = np.array([f["position"] if f["kind"] == "edge" else f["a"] for f in cands], float)
    pb = np.array([f["position"] if f["kind"] == "edge" else f["b"] for f in cands], float)

    def dist(p, q):
        return np.hypot(p[:, None, 0] - q[None, :, 0], p[:, None, 1] - q[None, :, 1])

    ends = np.minimum(np.maximum(dist(pa, pa), dist(pb, pb)),
                      np.maximum(dist(pa, pb), dist(pb, pa)))
    edge_pair = kind[:, None] & kind[None, :]
    wall_pair = ~kind[:, None] & ~kind[None, :] & (surf[:, None] == surf[None, :])
    same = np.where(edge_pair, dist(pa, pa) < tol, wall_pair & (ends < tol))
    same[np.arange(k), np.arange(k)] = False
    return same


def build(scans, *, model: SensorModel | None = None,
          params: BayesParams | None = None) -> BayesResult:
    """The chapter 9 mapper on a list of :class:`~thesis_lib.trace.Scan`, with its workings."""
    import time

    model = model or THESIS_MODEL
    params = params or DEFAULT_PARAMS
    timings: dict = {}
    t0 = time.perf_counter()
    positions = np.array([np.asarray(s.best_pose, float)[:2] for s in scans]).reshape(-1, 2)
    kept = filter_viewpoints(positions, params.filter_radius)
    readings = readings_from_scans([scans[k] for k in kept], model, params)
    timings["readings"] = time.perf_counter() - t0
    cands = plausible_features(readings, timings) if len(readings) else []
    t1 = time.perf_counter()
    clean = [{k: v for k, v in f.items() if k != "score"} for f in cands]
    comb = combine_features(readings, clean)
    t2 = time.perf_counter()
    timings["combine"] = t2 - t1
    features = [clean[k] for k in comb.chosen]
    grid = free_space_grid(readings, features, positions, ge=comb.ge[:, comb.chosen],
                           gt=comb.gt[:, comb.chosen])
    timings["grid"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    smap = SonarMap("bayes", len(scans), features, grid,
                    {"bayes": {"map_score": round(comb.scores[-1], 6),
                               "scans_kept": int(len(kept)), "candidates": len(cands)}})
    return BayesResult(smap, readings, kept, cands, comb, timings)


def build_map(scans, *, model: SensorModel | None = None,
              params: BayesParams | None = None) -> SonarMap:
    """The chapter 9 map of a list of :class:`~thesis_lib.trace.Scan` (``thesis map bayes``).

    Scans sit at their ``best_pose``; the readings are filtered by viewpoint (9.3.5), the
    plausible features found by the mean-field searches (9.3.3), combined by hill-climbing
    on the map score (9.3.4) and the free-space grid drawn from them (9.4.1).
    """
    return build(scans, model=model, params=params).sonar_map
