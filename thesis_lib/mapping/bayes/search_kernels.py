"""Compiled (numba) kernels for the hot loops of the chapter 9 mapper (issue 7, item 3).

Each kernel fuses, per candidate feature, what :mod:`~thesis_lib.mapping.bayes.edges` and
:mod:`~thesis_lib.mapping.bayes.walls` do with numpy over flat (feature, reading) pair
arrays: the cheap reach tests, the chapter 8 model (8.4, 8.5.1) and the reading's change
of mean-field term (equation 9.6), and for walls the best finite sub-line by the
``f(l), g(l)`` step functions (figures 9.8, 9.9), its ends placed only at readings the wall
produces (``P(X_0 = r) > p_min``). The numpy functions stay the reference implementation
(``BayesParams(compiled=False)`` runs them); the tests
check that each kernel equals them to rounding, ~1e-12, not bit for bit: ``exp``, ``log``,
``erf`` and ``j1`` here are libm's and a port of Cephes's, not numpy's SIMD loops and
SciPy's; the model's angles come from the cosines and sines of the headings by the
angle-sum identities, not from ``atan2`` and trigonometric calls; and the step functions are
summed per candidate end, not in sorted order.

Seven entry points, one signature each (float64 / int64 C arrays, a bool flag), each
beside the numpy reference it must equal:

- :func:`edge_grid` -- the exhaustive edge search of 9.3.3 on the 10 cm grid
  (``edges.edge_grid_gains``);
- :func:`edge_point_gains` -- the gain of an edge at arbitrary points, over each point's
  readings (the Nelder-Mead objective of ``edges.find_edges``) or every reading within
  reach (``edges.edge_gains``);
- :func:`edge_search_pairs` -- the readings each edge search may need
  (``edges._edge_pairs_relevant`` over every start and reading);
- :func:`wall_grid` -- the exhaustive wall search over the Hough grid, figure 9.7
  (``walls.wall_grid_gains``);
- :func:`wall_line_gains` -- the best sub-line gain of arbitrary lines, the objective
  (``walls._wall_objective_gains``);
- :func:`wall_line_ends` -- the same over every reading, with the sub-line's endpoints
  (``walls.wall_line_gains``);
- :func:`nelder_mead` -- the searches' downhill simplex (``search.nelder_mead_batch``'s
  steps, search by search) with the edge or wall objective evaluated inside it.

Readings come as one ``(N, 11)`` table (:func:`reading_table`), the model and mapper
constants as one vector (:func:`constants`). ``cache=True``: later processes load the
machine code from ``__pycache__``; no ``fastmath``, no ``parallel``: deterministic. The
entry points are declared with ``compiled.export``, the kernels they call with
``compiled.jit``: after ``make setup`` they run compiled ahead of time, without numba's
start-up (:mod:`~thesis_lib.mapping.bayes.compiled`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from thesis_lib.mapping.bayes import bounds, compiled
from thesis_lib.mapping.bayes.bounds import BEAM_END_SPAN
from thesis_lib.sonar.model import MAX_RETURN_ANGLE

# ---- the packed inputs ------------------------------------------------------------------------
# reading table columns
X, Y, HEAD, COS, SIN, LO, HI, TOP, A, B, BASE = range(11)
# constants vector entries
(KA, FLOOR, REACH, P_MIN, N_SIGMA, E_WAVE, E_ALPHA, E_BETA, E_ETA, E_ZETA, E_SIGMA, NEAR,
 TABLE_STEP, E_MU_OFFSET, S_ALPHA, S_BETA, S_ETA, S_ZETA, S_SIGMA, S_MU0_MIN, PHI, DR0,
 DTHETA_R, END_HALF_WIDTH, P_NEGLIGIBLE, COS_LIMIT, F_LO, COS_PHI, SIN_PHI, COS_W, SIN_W, TAN_W,
 COS_MAX_RETURN, SIN_MAX_RETURN, N_CONST) = range(35)

_HALF_PI = math.pi / 2
_TWO_PI = 2 * math.pi


def reading_table(readings) -> np.ndarray:
    """The ``(N, 11)`` table of a :class:`~thesis_lib.mapping.bayes.Readings`: sensor
    ``x, y, heading`` (m, rad), ``cos, sin`` of the heading, the bin edges ``lo, hi``, the
    reach limit ``top`` (m) and the appendix C terms ``A, B, base``."""
    s = readings.sensor
    return np.ascontiguousarray(np.column_stack([
        s[:, 0], s[:, 1], s[:, 2], readings.cos_heading, readings.sin_heading, readings.lo,
        readings.hi, readings.top, readings.A, readings.B, readings.base]), dtype=np.float64)


@lru_cache(maxsize=16)
def _constants(model, params) -> tuple:
    step, _ = bounds.edge_reach_table(model, params)
    lp_min = float(np.log(model.power_floor))
    e, s, r = model.edge, model.specular, model.rough
    c = [0.0] * N_CONST
    c[KA], c[FLOOR] = model.ka, model.power_floor
    c[REACH], c[P_MIN], c[N_SIGMA] = model.max_range + params.reach_margin, params.p_min, \
        params.n_sigma
    c[E_WAVE], c[E_ALPHA], c[E_BETA], c[E_ETA], c[E_ZETA], c[E_SIGMA] = \
        e.wavelength, e.alpha, e.beta, e.eta, e.zeta, e.sigma
    c[NEAR], c[TABLE_STEP] = params.near_range, step
    c[E_MU_OFFSET] = bounds.edge_mu_offset(model, params)
    c[S_ALPHA], c[S_BETA], c[S_ETA], c[S_ZETA], c[S_SIGMA] = s.alpha, s.beta, s.eta, s.zeta, \
        s.sigma
    c[S_MU0_MIN] = s.eta + min(0.0, s.zeta) * lp_min * lp_min
    c[PHI], c[DR0], c[DTHETA_R] = r.phi, r.dr0, r.dtheta_r
    c[END_HALF_WIDTH], c[P_NEGLIGIBLE] = model.endpoint_half_width, params.p_negligible
    c[COS_LIMIT], c[F_LO] = bounds.rough_range_bound(model, params)
    # for the angle-sum identities of _wall_terms
    w = model.endpoint_half_width
    c[COS_PHI], c[SIN_PHI] = math.cos(r.phi), math.sin(r.phi)
    c[COS_W], c[SIN_W], c[TAN_W] = math.cos(w), math.sin(w), math.tan(w)
    c[COS_MAX_RETURN], c[SIN_MAX_RETURN] = math.cos(MAX_RETURN_ANGLE), math.sin(MAX_RETURN_ANGLE)
    return tuple(float(v) for v in c)


def constants(model, params) -> np.ndarray:
    """The model (chapter 8) and mapper (9.3) constants the kernels need, as one vector."""
    return np.array(_constants(model, params), dtype=np.float64)


# ---- scalar pieces (compiled into their callers) ----------------------------------------------
_RP = np.array([-8.99971225705559398224E8, 4.52228297998194034323E11,
                -7.27494245221818276015E13, 3.68295732863852883286E15])
_RQ = np.array([6.20836478118054335476E2, 2.56987256757748830383E5, 8.35146791431949253037E7,
                2.21511595479792499675E10, 4.74914122079991414898E12, 7.84369607876235854894E14,
                8.95222336184627338078E16, 5.32278620332680085395E18])
_PP = np.array([7.62125616208173112003E-4, 7.31397056940917570436E-2, 1.12719608129684925192E0,
                5.11207951146807644818E0, 8.42404590141772420927E0, 5.21451598682361504063E0,
                1.00000000000000000254E0])
_PQ = np.array([5.71323128072548699714E-4, 6.88455908754495404082E-2, 1.10514232634061696926E0,
                5.07386386128601488557E0, 8.39985554327604159757E0, 5.20982848682361821619E0,
                9.99999999999999997461E-1])
_QP = np.array([5.10862594750176621635E-2, 4.98213872951233449420E0, 7.58238284132545283818E1,
                3.66779609360150777800E2, 7.10856304998926107277E2, 5.97489612400613639965E2,
                2.11688757100572135698E2, 2.52070205858023719784E1])
_QQ = np.array([7.42373277035675149943E1, 1.05644886038262816351E3, 4.98641058337653607651E3,
                9.56231892404756170795E3, 7.99704160447350683650E3, 2.82619278517639096600E3,
                3.36093607810698293419E2])
_Z1 = 1.46819706421238932572E1
_Z2 = 4.92184563216946036703E1
_THPIO4 = 2.35619449019234492885
_SQ2OPI = 0.79788456080286535588


@compiled.jit()
def _polevl(x, coef):
    ans = coef[0]
    for i in range(1, len(coef)):
        ans = ans * x + coef[i]
    return ans


@compiled.jit()
def _p1evl(x, coef):
    ans = x + coef[0]
    for i in range(1, len(coef)):
        ans = ans * x + coef[i]
    return ans


@compiled.jit()
def bessel_j1(x):
    """Bessel function ``J1(x)`` (Cephes ``j1.c``, as ``scipy.special.j1``)."""
    if x < 0.0:
        return -bessel_j1(-x)
    if x <= 5.0:
        z = x * x
        w = _polevl(z, _RP) / _p1evl(z, _RQ)
        return w * x * (z - _Z1) * (z - _Z2)
    w = 5.0 / x
    z = w * w
    p = _polevl(z, _PP) / _polevl(z, _PQ)
    q = _polevl(z, _QP) / _p1evl(z, _QQ)
    xn = x - _THPIO4
    p = p * math.cos(xn) - w * q * math.sin(xn)
    return p * _SQ2OPI / math.sqrt(x)


@compiled.jit()
def normal_cdf(a):
    """Standard normal CDF (Cephes ``ndtr``, as ``scipy.special.ndtr``)."""
    x = a * 0.70710678118654752440
    z = abs(x)
    if z < 0.70710678118654752440:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@compiled.jit()
def wrap_angle(a):
    """An angle (rad) wrapped into ``[-pi, pi)``."""
    return (a + math.pi) % _TWO_PI - math.pi


@compiled.jit()
def _log_power(theta, c):
    """``log P(theta)`` of the piston (8.3.3), ``P`` floored (sonar.model.log_power)."""
    x = c[KA] * math.sin(theta)
    g = 1.0 if abs(x) < 1e-8 else 2.0 * bessel_j1(x) / x
    return math.log(max(g * g, c[FLOOR]))


@compiled.jit()
def _gain_cdfs(rd, i, p, mu, sigma, p_min):
    """One reading's change of mean-field term (9.6), search.gain_terms, with the
    two normal CDFs it used: ``(gain, ndtr((mu - lo) / sigma), ndtr((mu - hi) / sigma))``;
    the second is not computed, and 0 is returned, where the gain does not need it (a
    censored reading, ``B = 0``) or the floor ``p_min`` decides the term (then the gain is
    not positive, so the reading cannot support the feature)."""
    sig = max(sigma, 1e-9)
    q = 1.0 - p
    n_lo = normal_cdf((mu - rd[i, LO]) / sig)
    ge = p * n_lo + q
    if rd[i, A] * ge <= p_min:  # then A ge - B gt <= p_min too: the floor decides
        g = math.log(p_min) - rd[i, BASE]
        if not g > 0:  # (no support, so the third value is never used)
            return g, n_lo, 0.0
    if rd[i, HI] == np.inf:  # censored: B = 0, P(X > r) = 0 for the feature
        return math.log(max(rd[i, A] * ge, p_min)) - rd[i, BASE], n_lo, 0.0
    n_hi = normal_cdf((mu - rd[i, HI]) / sig)
    gt = p * n_hi + q
    val = rd[i, A] * ge - rd[i, B] * gt
    return math.log(max(val, p_min)) - rd[i, BASE], n_lo, n_hi


@compiled.jit()
def _gain(rd, i, p, mu, sigma, p_min):
    """One reading's change of mean-field term (9.6): search.gain_terms."""
    return _gain_cdfs(rd, i, p, mu, sigma, p_min)[0]


@compiled.jit()
def _gain_support(rd, i, p, mu, sigma, p_min):
    """One reading's gain (:func:`_gain`) and whether the feature supports it: produces
    it with probability ``P(X_0 = r) > p_min`` and raises its term
    (search.produces)."""
    g, n_lo, n_hi = _gain_cdfs(rd, i, p, mu, sigma, p_min)
    if not (g > 0 and rd[i, HI] < np.inf):
        return g, False
    in_bin = p * (n_lo - n_hi)
    return g, in_bin > p_min


@compiled.jit()
def _edge_geometry(rd, i, px, py):
    """Distance (m) of ``(px, py)`` from reading ``i`` and the cosine and sine of its
    signed off-axis angle ``theta = heading - bearing`` (from the heading's cosine and sine
    by the angle-difference identities; ``theta = heading`` for a point at the sensor, as
    ``atan2(0, 0) = 0``)."""
    vx = px - rd[i, X]
    vy = py - rd[i, Y]
    d = math.sqrt(vx * vx + vy * vy)
    if not d > 0.0:
        return d, rd[i, COS], rd[i, SIN]
    return d, (rd[i, COS] * vx + rd[i, SIN] * vy) / d, (rd[i, SIN] * vx - rd[i, COS] * vy) / d


@compiled.jit()
def _edge_gain_at(rd, i, d, cos_th, sin_th, c):
    """:func:`_edge_gain` from the point's :func:`_edge_geometry`: the 8.4 model with
    ``log P_r = log(lambda / d) + log P(theta)`` taken as one logarithm."""
    x = c[KA] * sin_th
    g = 1.0 if abs(x) < 1e-8 else 2.0 * bessel_j1(x) / x
    lp = math.log(c[E_WAVE] * max(g * g, c[FLOOR]) / max(d, 1e-6))
    p = 1.0 / (1.0 + math.exp(-(c[E_ALPHA] + c[E_BETA] * lp)))
    mu = d + c[E_ETA] + c[E_ZETA] * lp * lp
    if not (cos_th > 1e-12 and d <= c[REACH]):  # |theta| < pi/2, within range
        p = 0.0
    return _gain(rd, i, p, mu, c[E_SIGMA], c[P_MIN])


@compiled.jit()
def _edge_relevant_at(rd, i, d, cos_th, c, cos_table):
    """:func:`_edge_relevant` from the point's :func:`_edge_geometry` (``cos_table``: the
    cosines of the reach table's angles)."""
    dtop = rd[i, TOP] - c[E_MU_OFFSET] + c[N_SIGMA] * c[E_SIGMA]
    dd = max(d, 0.0)
    k = min(int(dd / c[TABLE_STEP]), len(cos_table) - 1)
    ang_ok = dd < c[NEAR] or cos_th >= cos_table[k]
    return dd <= min(dtop, c[REACH]) and ang_ok and cos_th > 1e-12


@compiled.jit()
def _edge_gain(rd, i, px, py, c):
    """Gain of an edge at ``(px, py)`` for reading ``i`` (8.4 model; _edge_gain_pairs)."""
    d, cos_th, sin_th = _edge_geometry(rd, i, px, py)
    return _edge_gain_at(rd, i, d, cos_th, sin_th, c)


# ---- edges ------------------------------------------------------------------------------------
@compiled.export()
def edge_grid(rd, c, table, ilo, ihi, gmin, nx, ny, radius, g):
    """The exhaustive edge search of 9.3.3 (``edges.edge_grid_gains``): each
    reading's box ``ilo..ihi`` of grid indices (N, 2), pruned by its reach ``radius``
    (N,) and the exact reach test, adds its gain to the (ny * nx) grid of points
    ``(gmin + (j, i)) * g``, readings in order."""
    out = np.zeros(ny * nx)
    cos_table = np.cos(table)
    for r in range(rd.shape[0]):
        cx = ihi[r, 0] - ilo[r, 0] + 1
        cy = ihi[r, 1] - ilo[r, 1] + 1
        rad = radius[r] + 1e-9
        for flat in range(max(cx * cy, 0)):
            ix = ilo[r, 0] + flat % cx
            iy = ilo[r, 1] + flat // cx
            px = ix * g
            py = iy * g
            vx = px - rd[r, X]
            vy = py - rd[r, Y]
            if not (vx * vx + vy * vy <= rad * rad
                    and vx * rd[r, COS] + vy * rd[r, SIN] > -1e-9):
                continue
            d, cos_th, sin_th = _edge_geometry(rd, r, px, py)
            if not _edge_relevant_at(rd, r, d, cos_th, c, cos_table):
                continue
            out[(iy - gmin[1]) * nx + (ix - gmin[0])] += _edge_gain_at(rd, r, d, cos_th,
                                                                       sin_th, c)
    return out


@compiled.export()
def edge_point_gains(rd, c, table, px, py, offsets, counts, ridx, within_reach):
    """Gain (9.6 minus its feature-free value) of an edge at each point ``(px, py)``
    summed over the readings ``ridx[offsets[k]:offsets[k] + counts[k]]`` of point k, in
    order; with ``within_reach`` only over those the reach test keeps (``edge_gains``)."""
    out = np.zeros(len(px))
    cos_table = np.cos(table)
    for k in range(len(px)):
        s = 0.0
        for m in range(offsets[k], offsets[k] + counts[k]):
            r = ridx[m]
            d, cos_th, sin_th = _edge_geometry(rd, r, px[k], py[k])
            if within_reach and not _edge_relevant_at(rd, r, d, cos_th, c, cos_table):
                continue
            s += _edge_gain_at(rd, r, d, cos_th, sin_th, c)
        out[k] = s
    return out


@compiled.export()
def edge_search_pairs(rd, c, table, sx, sy, slack):
    """The readings each edge search from ``(sx[k], sy[k])`` may need
    (``edges._edge_pairs_relevant`` with ``slack``, the farthest a search may move, over
    every (start, reading) pair): ``(counts (K,), ridx)``, each start's readings in order,
    start after start. The same arithmetic as the numpy version (``atan2``, ``hypot``,
    ``asin``), so the same pairs."""
    n = rd.shape[0]
    ns = sx.shape[0]
    counts = np.zeros(ns, np.int64)
    ridx = np.empty(ns * n, np.int64)
    m = 0
    last = len(table) - 1
    for k in range(ns):
        first = m
        for r in range(n):
            vx = sx[k] - rd[r, X]
            vy = sy[k] - rd[r, Y]
            d = math.hypot(vx, vy)
            dd = max(d - slack, 0.0)
            if not dd <= min(rd[r, TOP] - c[E_MU_OFFSET] + c[N_SIGMA] * c[E_SIGMA], c[REACH]):
                continue  # out of reach: the angles need not be computed
            theta = abs(wrap_angle(rd[r, HEAD] - math.atan2(vy, vx)))
            widen = math.asin(min(1.0, slack / max(d, 1e-9))) if slack > 0 else 0.0
            if not theta < _HALF_PI + widen:
                continue
            if dd < c[NEAR] or theta <= table[min(int(dd / c[TABLE_STEP]), last)] + widen:
                ridx[m] = r
                m += 1
        counts[k] = m - first
    return counts, ridx[:m].copy()


# ---- walls ------------------------------------------------------------------------------------
@compiled.jit()
def _wall_terms(rd, i, cos_tb, sin_tb, specular, c):
    """The wall model's terms for reading ``i`` and a wall met at incidence ``theta_b``,
    given as ``cos_tb, sin_tb`` (walls._wall_constants): ``(ok, dcap, p, mu0, mu1,
    s0, s1, tan_lo, tan_hi)``, all zero where not ``ok``.

    The angles of the model come from ``cos_tb, sin_tb`` by the angle-sum identities, not by
    trigonometric calls: the rough wall's return angle ``theta_r = theta_b -+ phi`` (8.5.2;
    0 within ``phi`` of the normal), clamped to 89 degrees, and the tangents of the figure
    9.3 beam's edge rays ``theta_r -+ w`` from the normal (``-inf``/``+inf`` where an edge ray
    never meets the line); the specular wall's ``log P(theta_b)`` from ``sin theta_b``."""
    # |theta_b| < pi/2: the beam faces the wall (not met exactly side-on, where the angle
    # form's wrap(heading - normal) = +-pi/2 and the product form leaves a rounding remnant)
    if not cos_tb > 1e-12:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    k = c[N_SIGMA]
    top = rd[i, TOP]
    if specular:
        x = c[KA] * sin_tb
        g = 1.0 if abs(x) < 1e-8 else 2.0 * bessel_j1(x) / x
        lp = math.log(max(g * g, c[FLOOR]))
        p = 1.0 / (1.0 + math.exp(-(c[S_ALPHA] + c[S_BETA] * lp)))
        if not p > c[P_NEGLIGIBLE]:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        mu0 = 0.0 + c[S_ETA] + c[S_ZETA] * lp * lp
        s0 = c[S_SIGMA]
        dcap = min(top - mu0 + k * s0, c[REACH])
        return dcap > 0, dcap, p, mu0, 1.0, s0, 0.0, -c[TAN_W], c[TAN_W]
    # the return angle theta_r: |theta_r| = |theta_b| - phi, its sign that of theta_b
    abs_s = abs(sin_tb)
    sin_c = abs_s * c[COS_PHI] - cos_tb * c[SIN_PHI]
    if sin_c > 0.0:
        cos_c = cos_tb * c[COS_PHI] + abs_s * c[SIN_PHI]
    else:
        sin_c = 0.0
        cos_c = 1.0
    if sin_tb < 0.0:
        sin_c = -sin_c
    cr, sr = cos_c, abs(sin_c)
    if cr < c[COS_MAX_RETURN]:
        cr, sr = c[COS_MAX_RETURN], c[SIN_MAX_RETURN]
    mu1 = 1.0 / cr
    s1 = c[DR0] + c[DTHETA_R] * 1.0 * sr / (cr * cr) - c[DR0]
    s0 = c[DR0]
    coef = mu1 - k * s1
    dmax = (top + k * s0) / coef if coef > 0 else np.inf
    dcap = min(dmax, c[REACH])
    if not dcap > 0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # tan(theta_r - w), tan(theta_r + w); cos <= 0 where the edge ray passes +-pi/2
    cw, sw = c[COS_W], c[SIN_W]
    den_lo = cos_c * cw + sin_c * sw
    den_hi = cos_c * cw - sin_c * sw
    tan_lo = (sin_c * cw - cos_c * sw) / den_lo if den_lo > 0.0 else -np.inf
    tan_hi = (sin_c * cw + cos_c * sw) / den_hi if den_hi > 0.0 else np.inf
    return True, dcap, 1.0, 0.0, mu1, s0, s1, tan_lo, tan_hi


@compiled.jit()
def _insertion_sort(v, n):
    """Sort ``v[:n]`` in place (few entries: a line's candidate ends)."""
    for i in range(1, n):
        x = v[i]
        j = i - 1
        while j >= 0 and v[j] > x:
            v[j + 1] = v[j]
            j -= 1
        v[j + 1] = x


@compiled.jit()
def _count_below(v, n, x, inclusive):
    """How many of the sorted ``v[:n]`` are ``< x`` (``<= x`` if ``inclusive``)."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if v[mid] < x or (inclusive and v[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@compiled.jit()
def _line_best(left, right, gain, sup, m, tiny):
    """:func:`_line_best_into` with scratch of its own."""
    return _line_best_into(left, right, gain, sup, m, tiny, np.empty((4, m + 1)))


@compiled.jit()
def _line_best_into(left, right, gain, sup, m, tiny, work):
    """Best sub-line gain ``max f(l2) - g(l1)`` over ``l1 < l2`` of one line's ``m``
    (reading) entries (figures 9.8, 9.9; walls._grouped_best): ``f(l)`` sums the
    gains with left end ``<= l``, ``g(l)`` those with right end ``< l``; ``l1`` is a right
    end and ``l2`` a left end of supporting entries (``sup``, positive gain; ends clipped
    to +-450 m count in the sums but are no candidates). Entries with ``|gain| <= tiny``
    are dropped. ``-inf`` if no pair qualifies. ``work``: float scratch, (4, >= m + 1).

    The step functions are needed only at the candidate ends, so only those are sorted:
    each entry's gain goes to the step of ``f`` (``g``) its end falls in, found by
    bisection among the sorted candidates, and the steps are summed up in order."""
    cl = work[0]  # candidate l2: supporting left ends, sorted
    cr = work[1]  # candidate l1: supporting right ends, sorted
    nl = 0
    nr = 0
    for i in range(m):
        g = gain[i]
        if g > 0 and g > tiny and sup[i]:
            if abs(left[i]) < BEAM_END_SPAN:
                cl[nl] = left[i]
                nl += 1
            if abs(right[i]) < BEAM_END_SPAN:
                cr[nr] = right[i]
                nr += 1
    if nl == 0 or nr == 0:
        return -np.inf
    _insertion_sort(cl, nl)
    _insertion_sort(cr, nr)
    fs = work[2]  # fs[b]: gains with (clipped) left end in (cl[b - 1], cl[b]]
    gs = work[3]  # gs[b]: gains with right end in [cr[b - 1], cr[b])
    for b in range(nl + 1):
        fs[b] = 0.0
    for b in range(nr + 1):
        gs[b] = 0.0
    for i in range(m):
        g = gain[i]
        if not abs(g) > tiny:
            continue
        fs[_count_below(cl, nl, min(max(left[i], -BEAM_END_SPAN), BEAM_END_SPAN), False)] += g
        gs[_count_below(cr, nr, min(max(right[i], -BEAM_END_SPAN), BEAM_END_SPAN), True)] += g
    # sweep the l2 candidates up, keeping min g(l1) over the l1 candidates below
    best = -np.inf
    gmin = np.inf
    f = 0.0
    gsum = 0.0
    jr = 0
    for j in range(nl):
        f += fs[j]
        while jr < nr and cr[jr] < cl[j]:
            gsum += gs[jr]
            if gsum < gmin:
                gmin = gsum
            jr += 1
        if gmin < np.inf and f - gmin > best:
            best = f - gmin
    return best


@compiled.jit()
def _pair_ends(d, side, st, tan_lo, tan_hi):
    """Where the figure 9.3 beam meets the line: ``(left, right)`` along it (m)."""
    e_lo = d * tan_lo
    e_hi = d * tan_hi
    if side > 0:
        return st + e_lo, st + e_hi
    return st - e_hi, st - e_lo


@compiled.export()
def wall_grid(rd, c, thetas, n_r, dr, specular):
    """The exhaustive wall search of 9.3.3 (``walls.wall_grid_gains``): the best
    sub-line gain of every Hough line ``(j dr, thetas[t])``, ``j < n_r``, as a flat
    (T * n_r) array; per (direction, reading, side) the model is evaluated once and the
    lines within reach enumerated as an interval of ``j``."""
    n = rd.shape[0]
    T = len(thetas)
    # pass 1: the model per (direction, reading, side), and how many pairs each line gets
    nc = T * n * 2
    okv = np.zeros(nc, np.bool_)
    jlo_v = np.zeros(nc, np.int64)
    jhi_v = np.zeros(nc, np.int64)
    par = np.zeros((nc, 9))
    counts = np.zeros(T * n_r, np.int64)
    for t in range(T):
        cth = math.cos(thetas[t])
        sth = math.sin(thetas[t])
        for r in range(n):
            sn = rd[r, X] * cth + rd[r, Y] * sth
            st = -rd[r, X] * sth + rd[r, Y] * cth
            for si in range(2):
                side = 1 if si == 0 else -1
                q = (t * n + r) * 2 + si
                cos_tb = side * (rd[r, COS] * cth + rd[r, SIN] * sth)
                sin_tb = side * (rd[r, SIN] * cth - rd[r, COS] * sth)
                ok, dcap, p, mu0, mu1, s0, s1, tlo, thi = _wall_terms(rd, r, cos_tb, sin_tb,
                                                                      specular, c)
                if not ok:
                    continue
                if side > 0:
                    jlo = math.floor(sn / dr + 1e-12) + 1
                    jhi = math.floor((sn + dcap) / dr + 1e-12)
                else:
                    jlo = math.ceil((sn - dcap) / dr - 1e-12)
                    jhi = math.ceil(sn / dr - 1e-12) - 1
                jlo = max(jlo, 0)
                jhi = min(jhi, n_r - 1)
                if jhi < jlo:
                    continue
                okv[q] = True
                jlo_v[q] = jlo
                jhi_v[q] = jhi
                par[q, 0], par[q, 1], par[q, 2], par[q, 3], par[q, 4] = p, mu0, mu1, s0, s1
                par[q, 5], par[q, 6], par[q, 7], par[q, 8] = tlo, thi, sn, st
                for j in range(jlo, jhi + 1):
                    counts[t * n_r + j] += 1
    start = np.zeros(T * n_r + 1, np.int64)
    for g in range(T * n_r):
        start[g + 1] = start[g] + counts[g]
    total = start[T * n_r]
    left = np.empty(total)
    right = np.empty(total)
    gain = np.empty(total)
    sup = np.zeros(total, np.bool_)
    fill = start[:-1].copy()
    # pass 2: every (line, reading) pair within reach
    for q in range(nc):
        if not okv[q]:
            continue
        t = q // (2 * n)
        r = (q // 2) % n
        side = 1 if q % 2 == 0 else -1
        p, mu0, mu1, s0, s1 = par[q, 0], par[q, 1], par[q, 2], par[q, 3], par[q, 4]
        tlo, thi, sn, st = par[q, 5], par[q, 6], par[q, 7], par[q, 8]
        for j in range(jlo_v[q], jhi_v[q] + 1):
            g = t * n_r + j
            d = abs(j * dr - sn)
            m = fill[g]
            fill[g] += 1
            if not d > 1e-9:
                gain[m] = 0.0  # dropped below (|gain| <= 1e-12)
                left[m] = 0.0
                right[m] = 0.0
                continue
            gain[m], sup[m] = _gain_support(rd, r, p, mu0 + mu1 * d, s0 + s1 * d, c[P_MIN])
            left[m], right[m] = _pair_ends(d, side, st, tlo, thi)
    out = np.empty(T * n_r)
    for g in range(T * n_r):
        a, b = start[g], start[g + 1]
        out[g] = _line_best(left[a:b], right[a:b], gain[a:b], sup[a:b], b - a, 1e-12)
    return out


@compiled.jit()
def _wall_gather(rd, c, ridx, specular):
    """What the wall objective's prefilter reads of each entry of ``ridx``, gathered in
    order as one ``(len(ridx), 5)`` table: sensor ``x, y``, ``cos, sin`` of the heading and
    the range limit of ``walls._wall_prefilter`` (m; the same expression, so the
    same value)."""
    kk = c[N_SIGMA]
    out = np.empty((len(ridx), 5))
    for q in range(len(ridx)):
        r = ridx[q]
        out[q, 0] = rd[r, X]
        out[q, 1] = rd[r, Y]
        out[q, 2] = rd[r, COS]
        out[q, 3] = rd[r, SIN]
        if specular:
            out[q, 4] = rd[r, TOP] - c[S_MU0_MIN] + kk * c[S_SIGMA] + 1e-6
        elif c[F_LO] > 0:
            out[q, 4] = (rd[r, TOP] + kk * c[DR0]) / c[F_LO] + 1e-6
        else:
            out[q, 4] = np.inf
    return out


@compiled.jit()
def _line_buffers(m):
    """Scratch for one line's entries at a time (:func:`_wall_line_entries` and the
    step functions): ``left, right, gain`` (m,), ``sup`` (m,) bool and ``work`` (4, m + 1)."""
    return (np.empty(m), np.empty(m), np.empty(m), np.zeros(m, np.bool_),
            np.empty((4, m + 1)))


@compiled.jit()
def _wall_line_gain(rd, c, r_h, theta_h, ridx, gathered, first, stop, specular, left, right,
                    gain, sup, work):
    """Best sub-line gain of the line ``(r_h, theta_h)`` over the readings
    ``ridx[first:stop]`` (one line of :func:`wall_line_gains`; ``gathered``: their
    :func:`_wall_gather`; the buffers hold at least ``stop - first``
    entries, ``work`` (4, ``stop - first + 1``))."""
    m = _wall_line_entries(rd, c, r_h, theta_h, ridx, gathered, first, stop, specular, left,
                           right, gain, sup)
    return _line_best_into(left, right, gain, sup, m, -1.0, work)


@compiled.jit()
def _wall_line_entries(rd, c, r_h, theta_h, ridx, gathered, first, stop, specular, left,
                       right, gain, sup):
    """The (line, reading) pairs within reach of the line ``(r_h, theta_h)`` among the
    readings ``ridx[first:stop]`` (``gathered``: their :func:`_wall_gather`): each one's
    gain, beam interval ``[left, right]`` and support written to the buffers in order
    (``walls._line_pairs``); returns how many."""
    reach = c[REACH] + 1e-9
    cos_limit = c[COS_LIMIT] + 1e-9
    bounded = c[F_LO] > 0
    cth = math.cos(theta_h)
    sth = math.sin(theta_h)
    m = 0
    for q in range(first, stop):
        x = gathered[q, 0]
        y = gathered[q, 1]
        sn = x * cth + y * sth
        diff = r_h - sn
        side = 1 if diff > 0 else -1
        d = abs(diff)
        # cheap necessary conditions (walls._wall_prefilter), then the model
        if not (d > 1e-9 and d <= reach):
            continue
        cos_tb = side * (gathered[q, 2] * cth + gathered[q, 3] * sth)
        if not cos_tb > -1e-9:
            continue
        if specular:
            if not d <= gathered[q, 4]:
                continue
        elif bounded and not (cos_tb < cos_limit or d <= gathered[q, 4]):
            continue
        r = ridx[q]
        sin_tb = side * (rd[r, SIN] * cth - rd[r, COS] * sth)
        ok, dcap, p, mu0, mu1, s0, s1, tlo, thi = _wall_terms(rd, r, cos_tb, sin_tb, specular,
                                                              c)
        if not (ok and d <= dcap):
            continue
        st = -x * sth + y * cth
        gain[m], sup[m] = _gain_support(rd, r, p, mu0 + mu1 * d, s0 + s1 * d, c[P_MIN])
        left[m], right[m] = _pair_ends(d, side, st, tlo, thi)
        m += 1
    return m


@compiled.export()
def wall_line_gains(rd, c, r_h, theta_h, offsets, counts, ridx, specular):
    """Best sub-line gain of each line ``(r_h, theta_h)`` (B,) over its readings
    ``ridx[offsets[k]:offsets[k] + counts[k]]`` (``walls._wall_objective_gains``):
    ``-inf`` where no sub-line qualifies."""
    nb = len(r_h)
    out = np.empty(nb)
    left, right, gain, sup, work = _line_buffers(max(1, counts.max()) if nb else 1)
    gathered = _wall_gather(rd, c, ridx, specular)
    for k in range(nb):
        out[k] = _wall_line_gain(rd, c, r_h[k], theta_h[k], ridx, gathered, offsets[k],
                                 offsets[k] + counts[k], specular, left, right, gain, sup,
                                 work)
    return out


@compiled.jit()
def _sorted_unique(v, n):
    """Sort ``v[:n]`` in place and drop repeats; returns how many are left."""
    _insertion_sort(v, n)
    k = 0
    for i in range(n):
        if k == 0 or v[i] != v[k - 1]:
            v[k] = v[i]
            k += 1
    return k


@compiled.jit()
def _line_ends_into(left, right, gain, sup, m, work):
    """The best sub-line ``(gain, l1, l2)`` of one line's ``m`` entries, as
    ``walls.best_subline``: ``l1`` among the finite right ends and ``l2`` among the
    finite left ends of supporting entries with positive gain, ``l1 < l2``, score
    ``f(l2) - g(l1)``; of the pairs within 1e-12 of the best, the shortest wall (the first
    in ``(l1, l2)`` order). ``(-inf, nan, nan)`` if no pair qualifies."""
    cl = work[0]
    cr = work[1]
    nl = 0
    nr = 0
    for i in range(m):
        if gain[i] > 0 and sup[i]:
            if np.isfinite(left[i]):
                cl[nl] = left[i]
                nl += 1
            if np.isfinite(right[i]):
                cr[nr] = right[i]
                nr += 1
    nl = _sorted_unique(cl, nl)
    nr = _sorted_unique(cr, nr)
    if nl == 0 or nr == 0:
        return -np.inf, np.nan, np.nan
    f = work[2]
    g = work[3]
    for b in range(nl + 1):
        f[b] = 0.0
    for b in range(nr + 1):
        g[b] = 0.0
    for i in range(m):
        f[_count_below(cl, nl, left[i], False)] += gain[i]
        g[_count_below(cr, nr, right[i], True)] += gain[i]
    for b in range(1, nl):
        f[b] += f[b - 1]
    for b in range(1, nr):
        g[b] += g[b - 1]
    best = -np.inf
    for i in range(nr):
        for j in range(nl):
            if cr[i] < cl[j] and f[j] - g[i] > best:
                best = f[j] - g[i]
    if best == -np.inf:
        return -np.inf, np.nan, np.nan
    length = np.inf
    l1 = np.nan
    l2 = np.nan
    for i in range(nr):
        for j in range(nl):
            if cr[i] < cl[j] and f[j] - g[i] >= best - 1e-12 and cl[j] - cr[i] < length:
                length = cl[j] - cr[i]
                l1 = cr[i]
                l2 = cl[j]
    return best, l1, l2


@compiled.export()
def wall_line_ends(rd, c, r_h, theta_h, specular):
    """Best sub-line ``(gain, l1, l2)`` (B,) of each line ``(r_h, theta_h)`` over every
    reading (``walls.wall_line_gains``): its gain and its endpoints along the line
    (m from the foot of the origin), by :func:`_line_ends_into`."""
    n = rd.shape[0]
    nb = len(r_h)
    ridx = np.arange(n)
    gathered = _wall_gather(rd, c, ridx, specular)
    left, right, gain, sup, work = _line_buffers(n)
    out = np.empty(nb)
    l1 = np.empty(nb)
    l2 = np.empty(nb)
    for k in range(nb):
        m = _wall_line_entries(rd, c, r_h[k], theta_h[k], ridx, gathered, 0, n, specular, left,
                               right, gain, sup)
        out[k], l1[k], l2[k] = _line_ends_into(left, right, gain, sup, m, work)
    return out, l1, l2


# ---- the searches' downhill simplex -----------------------------------------------------------
EDGE, WALL = 0, 1  # the objective of :func:`nelder_mead`


@compiled.jit()
def _objective(kind, k, x0, x1, rd, c, offsets, counts, ridx, gathered, specular, left,
               right, gain, sup, work):
    """Search ``k``'s objective at ``(x0, x1)`` over its readings: minus the edge gain at
    the point ``(x0, x1)`` (``kind == EDGE``; ``edges.find_edges``) or minus the best
    sub-line gain of the line ``(r_h, theta_h) = (x0, x1)``, ``1e6`` where none qualifies
    (``kind == WALL``; ``walls.find_walls``)."""
    first = offsets[k]
    stop = first + counts[k]
    if kind == EDGE:
        s = 0.0
        for m in range(first, stop):
            s += _edge_gain(rd, ridx[m], x0, x1, c)
        return -s
    g = _wall_line_gain(rd, c, x0, x1, ridx, gathered, first, stop, specular, left, right,
                        gain, sup, work)
    if not np.isfinite(g):
        g = -1e6
    return -g


@compiled.jit()
def _before(a, b):
    """``a`` sorts before ``b`` (numpy's order: NaN last)."""
    if math.isnan(a):
        return False
    return math.isnan(b) or a < b


@compiled.export()
def nelder_mead(kind, x0, steps, ftol, max_iter, rd, c, offsets, counts, ridx, specular):
    """The downhill simplex of ``search.nelder_mead_batch`` (Press et al. 1993,
    10.4; fractional tolerance ``ftol``, at most ``max_iter`` iterations, 9.3.3), run
    search by search over the 2-D starts ``x0`` (B, 2) with the objective
    :func:`_objective` inside; the same arithmetic in the same order, so the same result.
    Returns ``(x_best (B, 2), f_best (B,), converged (B,))``."""
    nb = x0.shape[0]
    dim = 2
    tiny = 1e-10
    xb = np.empty((nb, dim))
    fb = np.empty(nb)
    conv = np.zeros(nb, np.bool_)
    left, right, gain, sup, work = _line_buffers(max(1, counts.max()) if nb else 1)
    gathered = _wall_gather(rd, c, ridx if kind == WALL else ridx[:0], specular)
    sim = np.empty((dim + 1, dim))
    fv = np.empty(dim + 1)
    cen = np.empty(dim)
    xr = np.empty(dim)
    x2 = np.empty(dim)
    for b in range(nb):
        for v in range(dim + 1):
            for j in range(dim):
                sim[v, j] = x0[b, j]
        for j in range(dim):
            sim[j + 1, j] += steps[j]
        for v in range(dim + 1):
            fv[v] = _objective(kind, b, sim[v, 0], sim[v, 1], rd, c, offsets, counts, ridx,
                               gathered, specular, left, right, gain, sup, work)
        for it in range(max_iter + 1):
            # stable sort of the vertices by value
            for i in range(1, dim + 1):
                j = i
                while j > 0 and _before(fv[j], fv[j - 1]):
                    fv[j], fv[j - 1] = fv[j - 1], fv[j]
                    for q in range(dim):
                        sim[j, q], sim[j - 1, q] = sim[j - 1, q], sim[j, q]
                    j -= 1
            lo = fv[0]
            hi = fv[dim]
            if 2.0 * abs(hi - lo) <= ftol * (abs(hi) + abs(lo)) + tiny:
                conv[b] = True
                break
            if it == max_iter:
                break
            for j in range(dim):
                acc = sim[0, j]
                for v in range(1, dim):
                    acc = acc + sim[v, j]
                cen[j] = acc / dim
            for j in range(dim):
                xr[j] = 2.0 * cen[j] - sim[dim, j]
            fr = _objective(kind, b, xr[0], xr[1], rd, c, offsets, counts, ridx, gathered,
                            specular, left, right, gain, sup, work)
            fbest = fv[0]
            fsecond = fv[dim - 1]
            fworst = fv[dim]
            expand = fr < fbest
            accept_r = fr >= fbest and fr < fsecond
            contract = fr >= fsecond
            outside = contract and fr < fworst
            for j in range(dim):
                if expand:
                    x2[j] = 3.0 * cen[j] - 2.0 * sim[dim, j]
                elif outside:
                    x2[j] = 0.5 * (cen[j] + xr[j])
                else:
                    x2[j] = 0.5 * (cen[j] + sim[dim, j])
            f2 = np.inf
            if expand or contract:
                f2 = _objective(kind, b, x2[0], x2[1], rd, c, offsets, counts, ridx,
                                gathered, specular, left, right, gain, sup, work)
            e_ok = expand and f2 < fr
            take_r = (expand and not e_ok) or accept_r
            c_ok = contract and ((f2 <= fr) if outside else (f2 < fworst))
            if c_ok or e_ok:
                for j in range(dim):
                    sim[dim, j] = x2[j]
                fv[dim] = f2
            elif take_r:
                for j in range(dim):
                    sim[dim, j] = xr[j]
                fv[dim] = fr
            if contract and not c_ok:
                for v in range(1, dim + 1):
                    for j in range(dim):
                        sim[v, j] = sim[0, j] + 0.5 * (sim[v, j] - sim[0, j])
                for v in range(1, dim + 1):
                    fv[v] = _objective(kind, b, sim[v, 0], sim[v, 1], rd, c, offsets, counts,
                                       ridx, gathered, specular, left, right, gain, sup,
                                       work)
        # the best vertex (np.argmin: the first minimum, or the first NaN)
        o = 0
        for v in range(dim + 1):
            if math.isnan(fv[v]):
                o = v
                break
            if fv[v] < fv[o]:
                o = v
        for j in range(dim):
            xb[b, j] = sim[o, j]
        fb[b] = fv[o]
    return xb, fb, conv
