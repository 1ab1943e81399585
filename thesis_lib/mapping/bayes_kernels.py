"""Compiled (numba) kernels for the hot loops of the chapter 9 mapper (issue 7, item 3).

Each kernel fuses, per candidate feature, what :mod:`thesis_lib.mapping.bayes_search` does
with numpy over flat (feature, reading) pair arrays: the cheap reach tests, the chapter 8
model (8.4, 8.5.1) and the reading's change of mean-field term (equation 9.6), and for
walls the best finite sub-line by the ``f(l), g(l)`` step functions (figures 9.8, 9.9),
its ends placed only at readings the wall produces (``P(X_0 = r) > p_min``).
The numpy functions of ``bayes_search`` stay the reference implementation; the tests
check that each kernel equals them (to rounding: ``exp``, ``log``, ``erf`` and ``j1`` here
are libm's and a port of Cephes's, not numpy's SIMD loops and SciPy's, so values agree to
~1e-12, not bit for bit).

Five entry points, one signature each (float64 / int64 C arrays, a bool flag):

- :func:`edge_grid` -- the exhaustive edge search of 9.3.3 on the 10 cm grid;
- :func:`edge_point_gains` -- the gain of an edge at arbitrary points, over each point's
  readings (the Nelder-Mead objective) or every reading within reach (``edge_gains``);
- :func:`wall_grid` -- the exhaustive wall search over the Hough grid (figure 9.7);
- :func:`wall_line_gains` -- the best sub-line gain of arbitrary lines (the objective);
- :func:`nelder_mead` -- the searches' downhill simplex (``nelder_mead_batch``'s steps,
  search by search) with the edge or wall objective evaluated inside it.

Readings come as one ``(N, 11)`` table (:func:`reading_table`), the model and mapper
constants as one vector (:func:`constants`). ``cache=True``: later processes load the
machine code from ``__pycache__``; no ``fastmath``, no ``parallel``: deterministic.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

# ---- the packed inputs ------------------------------------------------------------------------
# reading table columns
X, Y, HEAD, COS, SIN, LO, HI, TOP, A, B, BASE = range(11)
# constants vector entries
(KA, FLOOR, REACH, P_MIN, N_SIGMA, E_WAVE, E_ALPHA, E_BETA, E_ETA, E_ZETA, E_SIGMA, NEAR,
 TABLE_STEP, E_MU_OFFSET, S_ALPHA, S_BETA, S_ETA, S_ZETA, S_SIGMA, S_MU0_MIN, PHI, DR0,
 DTHETA_R, END_HALF_WIDTH, P_NEGLIGIBLE, COS_LIMIT, F_LO, N_CONST) = range(28)

_HALF_PI = math.pi / 2
_TWO_PI = 2 * math.pi
_MAX_RETURN_ANGLE = float(np.radians(89.0))  # as sonar.model.rough_wall
_SPAN = 450.0  # m: beam ends beyond this are "never" (as bayes_search._grouped_best)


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
    from thesis_lib.mapping import bayes_search as search

    step, _ = search._edge_reach_table(model, params)
    lp_min = float(np.log(model.power_floor))
    e, s, r = model.edge, model.specular, model.rough
    c = [0.0] * N_CONST
    c[KA], c[FLOOR] = model.ka, model.power_floor
    c[REACH], c[P_MIN], c[N_SIGMA] = model.max_range + params.reach_margin, params.p_min, \
        params.n_sigma
    c[E_WAVE], c[E_ALPHA], c[E_BETA], c[E_ETA], c[E_ZETA], c[E_SIGMA] = \
        e.wavelength, e.alpha, e.beta, e.eta, e.zeta, e.sigma
    c[NEAR], c[TABLE_STEP] = params.near_range, step
    c[E_MU_OFFSET] = search._edge_mu_offset(model, params)
    c[S_ALPHA], c[S_BETA], c[S_ETA], c[S_ZETA], c[S_SIGMA] = s.alpha, s.beta, s.eta, s.zeta, \
        s.sigma
    c[S_MU0_MIN] = s.eta + min(0.0, s.zeta) * lp_min * lp_min
    c[PHI], c[DR0], c[DTHETA_R] = r.phi, r.dr0, r.dtheta_r
    c[END_HALF_WIDTH], c[P_NEGLIGIBLE] = model.endpoint_half_width, params.p_negligible
    c[COS_LIMIT], c[F_LO] = search._rough_range_bound(model, params)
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


@numba.njit(cache=True)
def _polevl(x, coef):
    ans = coef[0]
    for i in range(1, len(coef)):
        ans = ans * x + coef[i]
    return ans


@numba.njit(cache=True)
def _p1evl(x, coef):
    ans = x + coef[0]
    for i in range(1, len(coef)):
        ans = ans * x + coef[i]
    return ans


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _ndtr(a):
    """Standard normal CDF (Cephes ``ndtr``, as ``scipy.special.ndtr``)."""
    x = a * 0.70710678118654752440
    z = abs(x)
    if z < 0.70710678118654752440:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@numba.njit(cache=True)
def _wrap(a):
    return (a + math.pi) % _TWO_PI - math.pi


@numba.njit(cache=True)
def _log_power(theta, c):
    """``log P(theta)`` of the piston (8.3.3), ``P`` floored (sonar.model.log_power)."""
    x = c[KA] * math.sin(theta)
    g = 1.0 if abs(x) < 1e-8 else 2.0 * bessel_j1(x) / x
    return math.log(max(g * g, c[FLOOR]))


@numba.njit(cache=True)
def _gain_cdfs(rd, i, p, mu, sigma, p_min):
    """One reading's change of mean-field term (9.6), bayes_search._gain_terms, with the
    two normal CDFs it used: ``(gain, ndtr((mu - lo) / sigma), ndtr((mu - hi) / sigma))``."""
    sig = max(sigma, 1e-9)
    q = 1.0 - p
    n_lo = _ndtr((mu - rd[i, LO]) / sig)
    n_hi = _ndtr((mu - rd[i, HI]) / sig)
    ge = p * n_lo + q
    gt = p * n_hi + q
    val = rd[i, A] * ge - rd[i, B] * gt
    return math.log(max(val, p_min)) - rd[i, BASE], n_lo, n_hi


@numba.njit(cache=True)
def _gain(rd, i, p, mu, sigma, p_min):
    """One reading's change of mean-field term (9.6): bayes_search._gain_terms."""
    return _gain_cdfs(rd, i, p, mu, sigma, p_min)[0]


@numba.njit(cache=True)
def _gain_support(rd, i, p, mu, sigma, p_min):
    """One reading's gain (:func:`_gain`) and whether the feature supports it: produces
    it with probability ``P(X_0 = r) > p_min`` and raises its term
    (bayes_search._produces)."""
    g, n_lo, n_hi = _gain_cdfs(rd, i, p, mu, sigma, p_min)
    if not (g > 0 and rd[i, HI] < np.inf):
        return g, False
    in_bin = p * (n_lo - n_hi)
    return g, in_bin > p_min


@numba.njit(cache=True)
def _edge_geometry(rd, i, px, py):
    """Distance (m) and signed off-axis angle (rad) of ``(px, py)`` from reading ``i``."""
    vx = px - rd[i, X]
    vy = py - rd[i, Y]
    return math.hypot(vx, vy), _wrap(rd[i, HEAD] - math.atan2(vy, vx))


@numba.njit(cache=True)
def _edge_gain_at(rd, i, d, theta, c):
    """:func:`_edge_gain` from the point's :func:`_edge_geometry`."""
    lp = math.log(c[E_WAVE] / max(d, 1e-6)) + _log_power(theta, c)
    p = 1.0 / (1.0 + math.exp(-(c[E_ALPHA] + c[E_BETA] * lp)))
    mu = d + c[E_ETA] + c[E_ZETA] * lp * lp
    if not (abs(theta) < _HALF_PI and d <= c[REACH]):
        p = 0.0
    return _gain(rd, i, p, mu, c[E_SIGMA], c[P_MIN])


@numba.njit(cache=True)
def _edge_relevant_at(rd, i, d, theta, c, table):
    """:func:`_edge_relevant` from the point's :func:`_edge_geometry`."""
    theta = abs(theta)
    dtop = rd[i, TOP] - c[E_MU_OFFSET] + c[N_SIGMA] * c[E_SIGMA]
    dd = max(d, 0.0)
    k = min(int(dd / c[TABLE_STEP]), len(table) - 1)
    ang_ok = dd < c[NEAR] or theta <= table[k]
    return dd <= min(dtop, c[REACH]) and ang_ok and theta < _HALF_PI


@numba.njit(cache=True)
def _edge_gain(rd, i, px, py, c):
    """Gain of an edge at ``(px, py)`` for reading ``i`` (8.4 model; _edge_gain_pairs)."""
    d, theta = _edge_geometry(rd, i, px, py)
    return _edge_gain_at(rd, i, d, theta, c)


@numba.njit(cache=True)
def _edge_relevant(rd, i, px, py, c, table):
    """Whether an edge at ``(px, py)`` is within reach of reading ``i``
    (bayes_search._edge_pairs_relevant with no slack)."""
    d, theta = _edge_geometry(rd, i, px, py)
    return _edge_relevant_at(rd, i, d, theta, c, table)


# ---- edges ------------------------------------------------------------------------------------
@numba.njit(cache=True)
def edge_grid(rd, c, table, ilo, ihi, gmin, nx, ny, radius, g):
    """The exhaustive edge search of 9.3.3 (``bayes_search.edge_grid_gains``): each
    reading's box ``ilo..ihi`` of grid indices (N, 2), pruned by its reach ``radius``
    (N,) and the exact reach test, adds its gain to the (ny * nx) grid of points
    ``(gmin + (j, i)) * g``, readings in order."""
    out = np.zeros(ny * nx)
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
            d, theta = _edge_geometry(rd, r, px, py)
            if not _edge_relevant_at(rd, r, d, theta, c, table):
                continue
            out[(iy - gmin[1]) * nx + (ix - gmin[0])] += _edge_gain_at(rd, r, d, theta, c)
    return out


@numba.njit(cache=True)
def edge_point_gains(rd, c, table, px, py, offsets, counts, ridx, within_reach):
    """Gain (9.6 minus its feature-free value) of an edge at each point ``(px, py)``
    summed over the readings ``ridx[offsets[k]:offsets[k] + counts[k]]`` of point k, in
    order; with ``within_reach`` only over those the reach test keeps (``edge_gains``)."""
    out = np.zeros(len(px))
    for k in range(len(px)):
        s = 0.0
        for m in range(offsets[k], offsets[k] + counts[k]):
            r = ridx[m]
            d, theta = _edge_geometry(rd, r, px[k], py[k])
            if within_reach and not _edge_relevant_at(rd, r, d, theta, c, table):
                continue
            s += _edge_gain_at(rd, r, d, theta, c)
        out[k] = s
    return out


# ---- walls ------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _wall_model(rd, i, normal, specular, c):
    """The wall model's terms for reading ``i`` and a wall with this outward ``normal``
    (bayes_search._wall_constants) but the beam-edge tangents: ``(ok, dcap, p, mu0, mu1,
    s0, s1, centre)`` (``centre``: the return angle, for :func:`_wall_tangents`)."""
    tb = _wrap(rd[i, HEAD] - normal)
    if not abs(tb) < _HALF_PI:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    k = c[N_SIGMA]
    top = rd[i, TOP]
    if specular:
        lp = _log_power(tb, c)
        p = 1.0 / (1.0 + math.exp(-(c[S_ALPHA] + c[S_BETA] * lp)))
        mu0 = 0.0 + c[S_ETA] + c[S_ZETA] * lp * lp
        mu1 = 1.0
        s0 = c[S_SIGMA]
        s1 = 0.0
        centre = 0.0
        if not p > c[P_NEGLIGIBLE]:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        dmax = top - mu0 + k * s0
    else:
        phi = c[PHI]
        centre = tb + phi if tb <= -phi else (tb - phi if tb >= phi else 0.0)
        tr = min(max(centre, -_MAX_RETURN_ANGLE), _MAX_RETURN_ANGLE)
        cr = math.cos(tr)
        mu1 = 1.0 / cr
        sig1 = c[DR0] + c[DTHETA_R] * 1.0 * abs(math.sin(tr)) / (cr * cr)
        p = 1.0
        mu0 = 0.0
        s0 = c[DR0]
        s1 = sig1 - c[DR0]
        coef = mu1 - k * s1
        dmax = (top + k * s0) / coef if coef > 0 else np.inf
    dcap = min(dmax, c[REACH])
    return dcap > 0, dcap, p, mu0, mu1, s0, s1, centre


@numba.njit(cache=True)
def _wall_tangents(centre, c):
    """``(tan_lo, tan_hi)``: the tangents of the figure 9.3 beam's edge rays from the
    normal (``-inf``/``+inf`` where an edge ray never meets the line)."""
    a_lo = centre - c[END_HALF_WIDTH]
    a_hi = centre + c[END_HALF_WIDTH]
    tan_lo = -np.inf if a_lo <= -_HALF_PI else math.tan(max(a_lo, -_HALF_PI + 1e-12))
    tan_hi = np.inf if a_hi >= _HALF_PI else math.tan(min(a_hi, _HALF_PI - 1e-12))
    return tan_lo, tan_hi


@numba.njit(cache=True)
def _wall_constants(rd, i, normal, specular, c):
    """The wall model's terms for reading ``i`` and a wall with this outward ``normal``
    (bayes_search._wall_constants): ``(ok, dcap, p, mu0, mu1, s0, s1, tan_lo, tan_hi)``,
    all zero where not ``ok``."""
    ok, dcap, p, mu0, mu1, s0, s1, centre = _wall_model(rd, i, normal, specular, c)
    if not ok:  # the terms of a pair out of reach are never used
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    tan_lo, tan_hi = _wall_tangents(centre, c)
    return ok, dcap, p, mu0, mu1, s0, s1, tan_lo, tan_hi


@numba.njit(cache=True)
def _argsort(keys, idx, tmp):
    """Stable argsort of ``keys`` into ``idx`` (which holds 0..k-1): bottom-up merge sort
    (``tmp``: scratch of the same length)."""
    k = len(idx)
    width = 1
    while width < k:
        for lo in range(0, k, 2 * width):
            mid = min(lo + width, k)
            hi = min(lo + 2 * width, k)
            i, j, o = lo, mid, lo
            while i < mid and j < hi:
                if keys[idx[j]] < keys[idx[i]]:
                    tmp[o] = idx[j]
                    j += 1
                else:
                    tmp[o] = idx[i]
                    i += 1
                o += 1
            while i < mid:
                tmp[o] = idx[i]
                i += 1
                o += 1
            while j < hi:
                tmp[o] = idx[j]
                j += 1
                o += 1
        for t in range(k):
            idx[t] = tmp[t]
        width *= 2


@numba.njit(cache=True)
def _line_best(left, right, gain, sup, m, tiny):
    """:func:`_line_best_into` with scratch of its own."""
    n = max(m, 1)
    return _line_best_into(left, right, gain, sup, m, tiny, np.empty(n, np.int64),
                           np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n))


@numba.njit(cache=True)
def _line_best_into(left, right, gain, sup, m, tiny, tmp, o_l, o_r, g_at):
    """Best sub-line gain ``max f(l2) - g(l1)`` over ``l1 < l2`` of one line's ``m``
    (reading) entries (figures 9.8, 9.9; bayes_search._grouped_best): ``f(l)`` sums the
    gains with left end ``<= l``, ``g(l)`` those with right end ``< l``; ``l1`` is a right
    end and ``l2`` a left end of supporting entries (``sup``, positive gain; ends clipped
    to +-450 m count in the sums but are no candidates). Entries with ``|gain| <= tiny``
    are dropped first. ``-inf`` if no pair qualifies. Overwrites the buffers; ``tmp,
    o_l, o_r`` (int64) and ``g_at`` are scratch of at least ``m`` entries."""
    k = 0
    for i in range(m):
        if abs(gain[i]) > tiny:
            left[k] = min(max(left[i], -_SPAN), _SPAN)
            right[k] = min(max(right[i], -_SPAN), _SPAN)
            gain[k] = gain[i]
            sup[k] = sup[i]
            k += 1
    if k == 0:
        return -np.inf
    L = left[:k]
    R = right[:k]
    G = gain[:k]
    S = sup[:k]
    tmp = tmp[:k]
    oL = o_l[:k]
    oR = o_r[:k]
    for t in range(k):
        oL[t] = t
        oR[t] = t
    _argsort(L, oL, tmp)
    _argsort(R, oR, tmp)
    # g at each right end (R order): sum of the gains strictly before its tie run
    s = 0.0
    run_val = -np.inf
    run_sum = 0.0
    for j in range(k):
        v = R[oR[j]]
        if j == 0 or v != run_val:
            run_val = v
            run_sum = s
        g_at[j] = run_sum
        s += G[oR[j]]
    best = -np.inf
    gmin = np.inf
    jr = 0
    i = 0
    s = 0.0
    while i < k:
        # the tie run of left ends at L[oL[i]]: f includes all of it
        v = L[oL[i]]
        e = i
        while e < k and L[oL[e]] == v:
            s += G[oL[e]]
            e += 1
        if abs(v) < _SPAN:
            while jr < k and R[oR[jr]] < v:
                q = oR[jr]
                if G[q] > 0 and S[q] and abs(R[q]) < _SPAN and g_at[jr] < gmin:
                    gmin = g_at[jr]
                jr += 1
            if gmin < np.inf:
                for t in range(i, e):
                    if G[oL[t]] > 0 and S[oL[t]] and s - gmin > best:
                        best = s - gmin
        i = e
    return best


@numba.njit(cache=True)
def _pair_ends(d, side, st, tan_lo, tan_hi):
    """Where the figure 9.3 beam meets the line: ``(left, right)`` along it (m)."""
    e_lo = d * tan_lo
    e_hi = d * tan_hi
    if side > 0:
        return st + e_lo, st + e_hi
    return st - e_hi, st - e_lo


@numba.njit(cache=True)
def wall_grid(rd, c, thetas, n_r, dr, specular):
    """The exhaustive wall search of 9.3.3 (``bayes_search.wall_grid_gains``): the best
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
                normal = thetas[t] if side > 0 else thetas[t] + math.pi
                ok, dcap, p, mu0, mu1, s0, s1, tlo, thi = _wall_constants(rd, r, normal,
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


@numba.njit(cache=True)
def _wall_gather(rd, c, ridx, specular):
    """What the wall objective's prefilter reads of each entry of ``ridx``, gathered in
    order as one ``(len(ridx), 5)`` table: sensor ``x, y``, ``cos, sin`` of the heading and
    the range limit of ``bayes_search._wall_prefilter`` (m; the same expression, so the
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


@numba.njit(cache=True)
def _wall_line_gain(rd, c, r_h, theta_h, ridx, gathered, first, stop, specular, left, right,
                    gain, sup, scratch, g_at):
    """Best sub-line gain of the line ``(r_h, theta_h)`` over the readings
    ``ridx[first:stop]`` (one line of :func:`wall_line_gains`; ``gathered``: their
    :func:`_wall_gather`; the buffers, and the (3, .) int64 ``scratch``, hold at least
    ``stop - first`` entries)."""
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
        # cheap necessary conditions (bayes_search._wall_prefilter), then the model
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
        normal = theta_h if side > 0 else theta_h + math.pi
        ok, dcap, p, mu0, mu1, s0, s1, centre = _wall_model(rd, r, normal, specular, c)
        if not (ok and d <= dcap):
            continue
        tlo, thi = _wall_tangents(centre, c)
        st = -x * sth + y * cth
        gain[m], sup[m] = _gain_support(rd, r, p, mu0 + mu1 * d, s0 + s1 * d, c[P_MIN])
        left[m], right[m] = _pair_ends(d, side, st, tlo, thi)
        m += 1
    return _line_best_into(left, right, gain, sup, m, -1.0, scratch[0], scratch[1],
                           scratch[2], g_at)


@numba.njit(cache=True)
def wall_line_gains(rd, c, r_h, theta_h, offsets, counts, ridx, specular):
    """Best sub-line gain of each line ``(r_h, theta_h)`` (B,) over its readings
    ``ridx[offsets[k]:offsets[k] + counts[k]]`` (``bayes_search._wall_objective_gains``):
    ``-inf`` where no sub-line qualifies."""
    nb = len(r_h)
    out = np.empty(nb)
    mmax = 1
    for k in range(nb):
        mmax = max(mmax, counts[k])
    left = np.empty(mmax)
    right = np.empty(mmax)
    gain = np.empty(mmax)
    sup = np.zeros(mmax, np.bool_)
    scratch = np.empty((3, mmax), np.int64)
    g_at = np.empty(mmax)
    gathered = _wall_gather(rd, c, ridx, specular)
    for k in range(nb):
        out[k] = _wall_line_gain(rd, c, r_h[k], theta_h[k], ridx, gathered, offsets[k],
                                 offsets[k] + counts[k], specular, left, right, gain, sup,
                                 scratch, g_at)
    return out


# ---- the searches' downhill simplex -----------------------------------------------------------
EDGE, WALL = 0, 1  # the objective of :func:`nelder_mead`


@numba.njit(cache=True)
def _objective(kind, k, x0, x1, rd, c, offsets, counts, ridx, gathered, specular, left,
               right, gain, sup, scratch, g_at):
    """Search ``k``'s objective at ``(x0, x1)`` over its readings: minus the edge gain at
    the point ``(x0, x1)`` (``kind == EDGE``; ``bayes_search.find_edges``) or minus the best
    sub-line gain of the line ``(r_h, theta_h) = (x0, x1)``, ``1e6`` where none qualifies
    (``kind == WALL``; ``bayes_search.find_walls``)."""
    first = offsets[k]
    stop = first + counts[k]
    if kind == EDGE:
        s = 0.0
        for m in range(first, stop):
            s += _edge_gain(rd, ridx[m], x0, x1, c)
        return -s
    g = _wall_line_gain(rd, c, x0, x1, ridx, gathered, first, stop, specular, left, right,
                        gain, sup, scratch, g_at)
    if not np.isfinite(g):
        g = -1e6
    return -g


@numba.njit(cache=True)
def _before(a, b):
    """``a`` sorts before ``b`` (numpy's order: NaN last)."""
    if math.isnan(a):
        return False
    return math.isnan(b) or a < b


@numba.njit(cache=True)
def nelder_mead(kind, x0, steps, ftol, max_iter, rd, c, offsets, counts, ridx, specular):
    """The downhill simplex of ``bayes_search.nelder_mead_batch`` (Press et al. 1993,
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
    mmax = 1
    for k in range(nb):
        mmax = max(mmax, counts[k])
    left = np.empty(mmax)
    right = np.empty(mmax)
    gain = np.empty(mmax)
    sup = np.zeros(mmax, np.bool_)
    scratch = np.empty((3, mmax), np.int64)
    g_at = np.empty(mmax)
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
                               gathered, specular, left, right, gain, sup, scratch, g_at)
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
                            specular, left, right, gain, sup, scratch, g_at)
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
                                gathered, specular, left, right, gain, sup, scratch, g_at)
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
                                       scratch, g_at)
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


# ---- the free-space grid ----------------------------------------------------------------------
@numba.njit(cache=True)
def beam_cells(o, u, length, cnt, step, origin, res, ny, nx):
    """Which cells of the ``(ny, nx)`` grid at ``origin`` (cell size ``res``, m) the rays
    ``o + s u`` (R, 2) sweep (9.4.1; ``bayes_search.beam_free_cells``): sample ``k`` of
    ray ``r`` at ``s = min(k step, length[r] - 1e-6)``, ``k < cnt[r]``. Returns the flat
    (ny * nx) mask."""
    mask = np.zeros(ny * nx, np.bool_)
    for r in range(o.shape[0]):
        for k in range(cnt[r]):
            dist = min(k * step, length[r] - 1e-6)
            j = math.floor((o[r, 0] + dist * u[r, 0] - origin[0]) / res)
            i = math.floor((o[r, 1] + dist * u[r, 1] - origin[1]) / res)
            if 0 <= i < ny and 0 <= j < nx:
                mask[i * nx + j] = True
    return mask
