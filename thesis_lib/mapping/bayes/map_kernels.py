"""Compiled (numba) kernels for the chapter 9 mapper's steps after the searches (issue 7).

:mod:`~thesis_lib.mapping.bayes.search_kernels` compiles the searches of 9.3.3; this module
compiles the mapper's steps after them, each kernel one pass over the (reading, feature)
pairs with no (N, K) temporaries beyond its outputs, each beside the numpy reference it
must equal:

- :func:`feature_echoes`, :func:`bin_probabilities` -- each reading's ``(p, mu, sigma)``
  of every feature's direct echo (the chapter 8 models of ``sonar.model``: rough and
  specular walls with the figure 9.3 endpoint beam, sharp edges, the power floor, plus
  the reach cut of ``echoes.feature_echoes``), and from them ``P(X >= r)``, ``P(X > r)``
  for the reading's 1 cm bin (9.3.1; ``echoes.feature_echoes``,
  ``echoes.feature_bin_probabilities``; censored readings, the first bin down to -inf);
- :func:`hill_climb` -- the hill-climbing of 9.3.4 on the map score, equation 9.4
  (``combine.combine_features``);
- :func:`swept_free` -- the beams swept free in the free-space map of 9.4.1 (the
  distance to the nearest feature that produces the reading, each ray stopped at the
  first mapped wall; ``freespace.free_reach``, ``freespace.beam_free_cells``),
  :func:`beam_cells`, the cells each ray sweeps (``freespace.beam_free_cells``) and
  :func:`mark_dangerous`, the cells within one robot width of a feature
  (``freespace.free_space_grid``).

The numpy versions (with ``sonar.model`` and ``geometry``) stay the reference
(``BayesParams(compiled=False)`` runs them); the tests check each
kernel equals them: the same decisions (which pairs can echo, which cells are free or
dangerous, which candidates are added) and the probabilities to ~1e-15 (``exp``, ``log``
here are libm's, not numpy's SIMD loops, and ``J1``, ``ndtr`` the Cephes ports of
``search_kernels``). The directions of walls and edges from each viewpoint are the one
thing taken from numpy (:func:`viewpoint_angles`): the search puts wall ends on readings'
beam edges, where figure 9.3's test is decided by the last bit of ``arctan2``.

Where a feature cannot change a reading (out of reach, behind the sensor, outside the
endpoint beam, its echo mean far beyond the reading's bin) :func:`bin_probabilities`
skips the model: both bin probabilities are then exactly 1 (:func:`_beyond`).

Inputs are float64 / int64 / bool C arrays: readings as one ``(N, 5)`` table
(:func:`reading_table`), the model constants as one vector (:func:`constants`), features
as wall endpoints, wall surfaces and edge positions with ``kind, index`` (K,) saying which
column is which, and the viewpoints' directions. ``cache=True`` (machine code kept in
``__pycache__``), no ``fastmath``, no ``parallel``: deterministic. ``error_model="numpy"``:
a division by zero gives inf/NaN as numpy does instead of raising. Entry points and the
kernels they call are declared as in ``search_kernels`` (``compiled.export`` and
``compiled.jit``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.bayes import compiled
from thesis_lib.mapping.bayes.search_kernels import bessel_j1, normal_cdf, wrap_angle
from thesis_lib.mapping.grid import DANGEROUS, FREE
from thesis_lib.sonar.model import ENDPOINT_TOLERANCE, MAX_RETURN_ANGLE

# reading table columns
X, Y, HEAD, LO, HI = range(5)
# constants vector entries
(KA, FLOOR, REACH, MAX_RANGE, PHI, DR0, DTHETA_R, S_ALPHA, S_BETA, S_ETA, S_ZETA, S_SIGMA,
 E_WAVE, E_ALPHA, E_BETA, E_ETA, E_ZETA, E_SIGMA, END_HALF_WIDTH, N_CONST) = range(20)
# feature kinds
WALL, EDGE = 0, 1

_HALF_PI = math.pi / 2
_FREE, _DANGEROUS = FREE, DANGEROUS  # globals: numba compiles them in as constants



def reading_table(readings) -> np.ndarray:
    """The ``(N, 5)`` table of a :class:`~thesis_lib.mapping.bayes.Readings`: sensor
    ``x, y, heading`` (m, rad) and the bin edges ``lo, hi`` (m; ``hi = inf`` exactly for
    the censored, no-echo readings)."""
    s = readings.sensor
    return np.ascontiguousarray(np.column_stack([s[:, 0], s[:, 1], s[:, 2], readings.lo,
                                                 readings.hi]), dtype=np.float64)


@lru_cache(maxsize=16)
def _constants(model) -> tuple:
    e, s, r = model.edge, model.specular, model.rough
    c = [0.0] * N_CONST
    c[KA], c[FLOOR], c[MAX_RANGE] = model.ka, model.power_floor, model.max_range
    c[PHI], c[DR0], c[DTHETA_R] = r.phi, r.dr0, r.dtheta_r
    c[S_ALPHA], c[S_BETA], c[S_ETA], c[S_ZETA], c[S_SIGMA] = (s.alpha, s.beta, s.eta, s.zeta,
                                                              s.sigma)
    c[E_WAVE], c[E_ALPHA], c[E_BETA], c[E_ETA], c[E_ZETA], c[E_SIGMA] = (
        e.wavelength, e.alpha, e.beta, e.eta, e.zeta, e.sigma)
    c[END_HALF_WIDTH] = model.endpoint_half_width + ENDPOINT_TOLERANCE  # sonar.model.wall_echo
    return tuple(float(v) for v in c)


def constants(model, reach: float) -> np.ndarray:
    """The chapter 8 model constants and the reach limit ``reach`` (m: the maximum range
    plus ``BayesParams.reach_margin``) as one vector."""
    c = np.array(_constants(model), dtype=np.float64)
    c[REACH] = reach
    return c


def viewpoint_angles(xy, a, b, pts) -> tuple[np.ndarray, np.ndarray]:
    """The directions the kernels take from numpy: ``(vp (N,), angles (4, P, max(W, E)))``.

    Consecutive readings at the same position ``xy`` (N, 2) (m; all the readings of a
    scan) share viewpoint ``vp``; for each of the ``P`` viewpoints, ``angles`` holds (rad)
    ``[0]`` the direction of the perpendicular to each wall's line ``a-b`` (W, 2)
    (``sonar.model.wall_incidence``), ``[1]``, ``[2]`` those of its ends ``a``, ``b``
    (``sonar.model.beam_meets_wall``) and ``[3]`` that of each edge ``pts`` (E, 2).

    Why from numpy: its ``arctan2`` is a SIMD routine whose last bit differs from libm's
    in some 7% of cases, and the search places every wall end on the figure 9.3 beam edge
    of a reading, so the endpoint test compares two values equal to rounding; taking the
    reference's angles makes it decide as the reference does. ``P x (W + E)`` values."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = len(xy)
    new = np.ones(n, dtype=bool)
    new[1:] = np.any(xy[1:] != xy[:-1], axis=1)
    vp = np.cumsum(new) - 1
    pos = xy[new]
    w, e = len(a), len(pts)
    angles = np.zeros((4, len(pos), max(w, e, 1)))
    if w:
        with np.errstate(divide="ignore", invalid="ignore"):  # a wall of no length
            foot, _ = geometry.perpendicular_foot(pos, a, b)
        v = foot - pos[:, None, :]
        angles[0, :, :w] = np.arctan2(v[..., 1], v[..., 0])
        angles[1, :, :w] = np.arctan2(a[None, :, 1] - pos[:, 1:2], a[None, :, 0] - pos[:, 0:1])
        angles[2, :, :w] = np.arctan2(b[None, :, 1] - pos[:, 1:2], b[None, :, 0] - pos[:, 0:1])
    if e:
        v = pts[None, :, :] - pos[:, None, :]
        angles[3, :, :e] = np.arctan2(v[..., 1], v[..., 0])
    return np.ascontiguousarray(vp, dtype=np.int64), angles


# ---- the chapter 8 models, one (reading, feature) pair at a time ------------------------------
@compiled.jit(error_model="numpy")
def _log_power(theta, c):
    """``log P(theta)`` of the piston (8.3.3), ``P`` floored (``sonar.model.log_power``)."""
    x = c[KA] * math.sin(theta)
    g = 1.0 if abs(x) < 1e-8 else 2.0 * bessel_j1(x) / x
    return math.log(max(g * g, c[FLOOR]))


@compiled.jit(error_model="numpy")
def _expit(x):
    return 1.0 / (1.0 + math.exp(-x))


@compiled.jit(error_model="numpy")
def _wall_reach(sx, sy, ax, ay, bx, by, reach):
    """``(near, d)`` of a wall ``a-b`` from a sensor at ``(sx, sy)``: whether its nearest
    point is within ``reach`` (m; the cut of ``echoes.feature_echoes``, distance as
    ``geometry.point_segment_distance``) and the perpendicular distance (m) to its line
    (``sonar.model.wall_incidence``)."""
    ex = bx - ax
    ey = by - ay
    ee = ex * ex + ey * ey
    along = (sx - ax) * ex + (sy - ay) * ey
    s = along / ee if ee > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    near = math.hypot(sx - (ax + s * ex), sy - (ay + s * ey)) <= reach
    f = along / ee
    return near, math.hypot(ax + f * ex - sx, ay + f * ey - sy)


@compiled.jit(error_model="numpy")
def _wall_echo(head, d, near, normal, ang_a, ang_b, specular, top, c, quick):
    """``(p, mu, sigma)`` of a wall for a reading of heading ``head`` (rad) from a sensor
    at perpendicular distance ``d`` (m) of its line, with ``near`` of :func:`_wall_reach`
    (``p = 0`` if not): ``sonar.model.wall_echo`` (``rough_wall`` or ``specular_wall``,
    ``beam_meets_wall`` around ``theta_r`` or the normal, facing). ``normal``, ``ang_a``,
    ``ang_b``: the directions (rad) of the perpendicular to the line and of the wall's ends
    from the sensor. With ``quick``, a wall that cannot echo, or (specular) whose echo mean
    lies beyond the reading's bin top ``top`` (m; :func:`_beyond`), returns ``(0, 0, 1)``
    as soon as that is known: either way both its bin probabilities are 1 (:func:`_bins`)."""
    if quick and not near:
        return 0.0, 0.0, 1.0
    tb = wrap_angle(head - normal)
    facing = abs(tb) < _HALF_PI
    if quick and not facing:
        return 0.0, 0.0, 1.0
    phi = c[PHI]
    tr = tb + phi if tb <= -phi else (tb - phi if tb >= phi else 0.0)  # equation 8.1
    # figure 9.3: some part of the wall inside the endpoint beam around theta_r (rough)
    # or the normal (specular)
    centre = normal if specular else normal + tr
    hw = c[END_HALF_WIDTH]
    ua = wrap_angle(ang_a - centre)
    ub = wrap_angle(ang_b - centre)
    lo = min(ua, ub)
    hi = max(ua, ub)
    if hi - lo > math.pi:  # the wall's arc passes behind, through +-pi
        seen = hi <= hw or lo >= -hw
    else:
        seen = lo <= hw and hi >= -hw
    if quick and not seen:
        return 0.0, 0.0, 1.0
    if specular:  # equation 8.2
        if quick and _beyond(d, c[S_ETA], c[S_ZETA], c[S_SIGMA], top):
            return 0.0, 0.0, 1.0
        lp = _log_power(tb, c)
        p = _expit(c[S_ALPHA] + c[S_BETA] * lp)
        mu = d + c[S_ETA] + c[S_ZETA] * lp * lp
        sigma = c[S_SIGMA]
    else:  # 8.3.2, 8.5.1
        trc = min(max(tr, -MAX_RETURN_ANGLE), MAX_RETURN_ANGLE)
        cr = math.cos(trc)
        mu = d / cr
        sigma = c[DR0] + c[DTHETA_R] * d * abs(math.sin(trc)) / (cr * cr)
        p = 1.0
    if not (seen and facing):
        p = p * 0.0
    if not near:
        p = p * 0.0
    return p, mu, sigma


@compiled.jit(error_model="numpy")
def _edge_echo(head, d, ang, top, c, quick):
    """``(p, mu, sigma)`` of a sharp edge at distance ``d`` (m) and direction ``ang`` (rad)
    from the sensor, for a reading of heading ``head`` (``sonar.model.edge_echo``: equation
    8.3 on received power), ``p = 0`` behind the sensor or beyond ``c[REACH]``; with
    ``quick``, ``(0, 0, 1)`` there and where the echo mean lies beyond the bin top ``top``
    (:func:`_beyond`)."""
    near = d <= c[REACH]
    if quick and not (near and not _beyond(d, c[E_ETA], c[E_ZETA], c[E_SIGMA], top)):
        return 0.0, 0.0, 1.0
    theta = wrap_angle(head - ang)
    facing = abs(theta) < _HALF_PI
    if quick and not facing:
        return 0.0, 0.0, 1.0
    lp = math.log(c[E_WAVE] / max(d, 1e-6)) + _log_power(theta, c)
    p = _expit(c[E_ALPHA] + c[E_BETA] * lp)
    mu = d + c[E_ETA] + c[E_ZETA] * lp * lp
    if not facing:
        p = p * 0.0
    if not near:
        p = p * 0.0
    return p, mu, c[E_SIGMA]


@compiled.jit(error_model="numpy")
def _beyond(d, eta, zeta, sigma, top):
    """Whether an echo of mean ``mu = d + eta + zeta (log P)^2`` (equations 8.2, 8.3) and
    s.d. ``sigma`` surely lies more than 9 s.d. beyond ``top`` (m), whatever ``log P``:
    then ``1 - ndtr`` rounds to exactly 1 at both bin edges and, as ``p + (1 - p)`` is
    exactly 1 in floating point, ``P(X >= r) = P(X > r) = 1`` whatever ``p``. Only for
    ``zeta >= 0`` (``mu >= d + eta``); the 1e-9 m covers rounding."""
    return zeta >= 0.0 and (d + eta) - top > 9.0 * max(sigma, 1e-9) + 1e-9


@compiled.jit(error_model="numpy")
def _above(z):
    """``1 - ndtr(z)``, exactly: beyond |z| = 9 it rounds to 1 or 0 (ndtr(-9) = 1e-19)."""
    if z < -9.0:
        return 1.0
    if z > 9.0:
        return 0.0
    return 1.0 - normal_cdf(z)


@compiled.jit(error_model="numpy")
def _bins(lo, hi, p, mu, sigma):
    """``P(X >= r)``, ``P(X > r)`` of the bin ``[lo, hi)`` (``sonar.model.bin_probabilities``;
    ``hi = inf``: censored, ``P(X > r) = 0``)."""
    if p == 0.0 and math.isfinite(mu):  # no echo: both are 1 (the second 0 if censored)
        return 1.0, (0.0 if hi == np.inf else 1.0)
    sig = max(sigma, 1e-9)
    q = 1.0 - p
    ge = p * _above((lo - mu) / sig) + q
    if hi == np.inf:
        return ge, 0.0
    return ge, p * _above((hi - mu) / sig) + q


@compiled.jit(error_model="numpy")
def _echoes(rd, c, kind, index, a, b, specular, pts, vp, angles, full):
    """The loop of :func:`feature_echoes` (``full``: ``(p, mu, sigma)``) and
    :func:`bin_probabilities` (else: ``(ge, gt, unused)``), feature by feature so that
    its constants stay in registers, the geometry once per viewpoint."""
    n = rd.shape[0]
    k = len(kind)
    out0 = np.empty((n, k))
    out1 = np.empty((n, k))
    out2 = np.empty((n, k) if full else (0, 0))
    reach = c[REACH]
    for j in range(k):
        w = index[j]
        wall = kind[j] == WALL
        if wall:
            ax, ay, bx, by = a[w, 0], a[w, 1], b[w, 0], b[w, 1]
            spec = specular[w]
            # a wall of no length is NaN throughout, as in numpy: no shortcuts
            quick = not full and (bx - ax) * (bx - ax) + (by - ay) * (by - ay) > 0
        else:
            ax, ay, bx, by = pts[w, 0], pts[w, 1], 0.0, 0.0
            spec = False
            quick = not full
        last = -1
        near = False
        d = 0.0
        for i in range(n):
            v = vp[i]
            if v != last:  # a new viewpoint
                last = v
                if wall:
                    near, d = _wall_reach(rd[i, X], rd[i, Y], ax, ay, bx, by, reach)
                else:
                    d = math.hypot(ax - rd[i, X], ay - rd[i, Y])
            lo = rd[i, LO]
            hi = rd[i, HI]
            top = lo if hi == np.inf else hi
            if wall:
                p, mu, sigma = _wall_echo(rd[i, HEAD], d, near, angles[0, v, w],
                                          angles[1, v, w], angles[2, v, w], spec, top, c,
                                          quick)
            else:
                p, mu, sigma = _edge_echo(rd[i, HEAD], d, angles[3, v, w], top, c, quick)
            if full:
                out0[i, j], out1[i, j], out2[i, j] = p, mu, sigma
            else:
                out0[i, j], out1[i, j] = _bins(lo, hi, p, mu, sigma)
    return out0, out1, out2


@compiled.export(error_model="numpy")
def feature_echoes(rd, c, kind, index, a, b, specular, pts, vp, angles):
    """``(p, mu, sigma)`` (N, K) of each feature's echo for each reading
    (``echoes.feature_echoes``): column k is the wall ``a[index[k]]-b[index[k]]`` (surface
    ``specular[index[k]]``) where ``kind[k] == WALL``, else the edge ``pts[index[k]]``.
    Reading i is seen from viewpoint ``vp[i]``; ``angles`` (4, P, max(W, E)) holds
    :func:`viewpoint_angles`."""
    return _echoes(rd, c, kind, index, a, b, specular, pts, vp, angles, True)


@compiled.export(error_model="numpy")
def bin_probabilities(rd, c, kind, index, a, b, specular, pts, vp, angles):
    """``P(X_k >= r_i)``, ``P(X_k > r_i)`` (N, K) of each reading and feature
    (``echoes.feature_bin_probabilities``; features as :func:`feature_echoes`): the
    chapter 8 model of each pair into ``sonar.model.bin_probabilities``, skipping the
    model where the feature cannot change the reading (both exactly 1)."""
    ge, gt, _ = _echoes(rd, c, kind, index, a, b, specular, pts, vp, angles, False)
    return ge, gt


# ---- 9.3.4: the hill-climbing ------------------------------------------------------------------
@compiled.export(error_model="numpy")
def hill_climb(ge, gt, keep_b, cur, p_min, log_prior, first_score):
    """The hill-climbing of 9.3.4 (``combine.combine_features``) from the empty map.

    ``ge, gt`` (N, K): each candidate's ``P(X >= r)``, ``P(X > r)``; ``keep_b`` (N,): the
    readings with an echo (a censored one has no second product); ``cur`` (N,): the
    empty map's reading scores (equation 9.5); ``log_prior`` (K + 1,): ``log P(N_f = n)``
    (equation 9.2); ``first_score``: the empty map's score. Returns ``(chosen, scores)``.

    Only the pairs with ``P(X >= r) != 1`` or (an echo and) ``P(X > r) != 1`` change a
    reading's term. Each candidate's gain is its pairs' changes summed in reading order,
    as the numpy version does; the pairs' new terms are cached and recomputed only for
    the readings the last feature added changed, so every gain has the reference's value.
    """
    n, k = ge.shape
    # the pairs, by reading (row-major, as np.nonzero) and each candidate's in reading order
    row_start = np.zeros(n + 1, np.int64)
    col_count = np.zeros(k, np.int64)
    for i in range(n):
        m = 0
        for j in range(k):
            if ge[i, j] != 1.0 or (keep_b[i] and gt[i, j] != 1.0):
                m += 1
                col_count[j] += 1
        row_start[i + 1] = row_start[i] + m
    npairs = row_start[n]
    pcol = np.empty(npairs, np.int64)
    prow = np.empty(npairs, np.int64)
    pge = np.empty(npairs)
    pgtb = np.empty(npairs)
    col_start = np.zeros(k + 1, np.int64)
    for j in range(k):
        col_start[j + 1] = col_start[j] + col_count[j]
    col_pairs = np.empty(npairs, np.int64)
    fill = col_start[:k].copy()
    q = 0
    for i in range(n):
        for j in range(k):
            if ge[i, j] != 1.0 or (keep_b[i] and gt[i, j] != 1.0):
                pcol[q] = j
                prow[q] = i
                pge[q] = ge[i, j]
                pgtb[q] = gt[i, j] if keep_b[i] else 0.0
                col_pairs[fill[j]] = q
                fill[j] += 1
                q += 1
    kb = np.empty(n)
    for i in range(n):
        kb[i] = 1.0 if keep_b[i] else 0.0
    G = np.ones(n)
    H = np.ones(n)
    new = np.empty(npairs)
    for q in range(npairs):
        i = prow[q]
        new[q] = math.log(max(G[i] * pge[q] - (H[i] * kb[i]) * pgtb[q], p_min))
    gain = np.zeros(k)
    for j in range(k):
        s = 0.0
        for m in range(col_start[j], col_start[j + 1]):
            q = col_pairs[m]
            s += new[q] - cur[prow[q]]
        gain[j] = s
    free = np.ones(k, np.bool_)
    dirty = np.zeros(k, np.bool_)
    chosen = np.empty(k, np.int64)
    scores = np.empty(k + 1)
    scores[0] = first_score
    nc = 0
    while nc < k:
        best = -1  # np.argmax over the free candidates: the first maximum (or NaN)
        for j in range(k):
            if free[j]:
                if math.isnan(gain[j]):
                    best = j
                    break
                if best < 0 or gain[j] > gain[best]:
                    best = j
        best_gain = gain[best]
        delta = best_gain + log_prior[nc + 1] - log_prior[nc]
        if not delta > 0:
            break
        chosen[nc] = best
        free[best] = False
        nc += 1
        scores[nc] = scores[nc - 1] + delta
        for m in range(col_start[best], col_start[best + 1]):
            q = col_pairs[m]
            cur[prow[q]] = new[q]
        for i in range(n):
            G[i] = G[i] * ge[i, best]
            H[i] = H[i] * gt[i, best]
        for m in range(col_start[best], col_start[best + 1]):
            i = prow[col_pairs[m]]
            for q in range(row_start[i], row_start[i + 1]):
                new[q] = math.log(max(G[i] * pge[q] - (H[i] * kb[i]) * pgtb[q], p_min))
                dirty[pcol[q]] = True
        for j in range(k):
            if dirty[j]:
                dirty[j] = False
                if free[j]:
                    s = 0.0
                    for m in range(col_start[j], col_start[j + 1]):
                        q = col_pairs[m]
                        s += new[q] - cur[prow[q]]
                    gain[j] = s
    return chosen[:nc].copy(), scores[:nc + 1].copy()


# ---- 9.4.1: the free-space map -----------------------------------------------------------------
@compiled.jit(error_model="numpy")
def _ray_segment(ox, oy, ux, uy, ax, ay, bx, by):
    """Distance along the ray ``o + t u`` to the segment ``a-b``, ``inf`` on a miss
    (``geometry.ray_segment_distance``, the same arithmetic)."""
    ex = bx - ax
    ey = by - ay
    denom = ux * ey - uy * ex
    aox = ax - ox
    aoy = ay - oy
    t = (aox * ey - aoy * ex) / denom
    s = (aox * uy - aoy * ux) / denom
    if abs(denom) > 1e-12 and t >= 0.0 and s >= 0.0 and s <= 1.0:
        return t
    return np.inf


@compiled.jit(error_model="numpy")
def _in_beam(ua, ub, half):
    """Whether a segment whose ends lie at directions ``ua``, ``ub`` (rad, from the beam
    axis) may cross a ray within ``half`` of the axis: its arc (under pi wide; the
    wrap-around one when the ends are more than pi apart) overlaps ``[-half, half]``.
    An arc within 1e-6 of pi (the sensor on the segment's line) always may."""
    ua = wrap_angle(ua)
    ub = wrap_angle(ub)
    lo = min(ua, ub)
    hi = max(ua, ub)
    if abs(hi - lo - math.pi) < 1e-6:
        return True
    if hi - lo > math.pi:
        return hi <= half or lo >= -half
    return lo <= half and hi >= -half


@compiled.export(error_model="numpy")
def swept_free(rd, c, u, n_rays, explains, kind, index, a, b, pts, vp, angles, half_width,
               origin, res, ny, nx):
    """The cells of the ``(ny, nx)`` grid at ``origin`` (cell size ``res``, m) that the
    readings' beams sweep free (9.4.1): ``(mask (ny * nx,) bool, reach (N,) m)``.

    Reading ``i``'s beam is ``n_rays`` rays of directions ``u[i * n_rays + r]`` (unit
    vectors). Its reach (``freespace.free_reach``) is the distance to the nearest
    feature whose ``explains[i, k]`` (it produces the reading with probability above
    ``p_min``) and which lies in the beam (a wall: the nearest crossing of any ray; an
    edge: within ``half_width`` rad of the heading, its direction from viewpoint ``vp[i]``
    in ``angles``, :func:`viewpoint_angles`), at most the maximum range; with no
    such feature the maximum range for a no-echo reading, else 0. Each ray is swept to the
    reach or the first wall it meets and marched in half-cell steps
    (``freespace.beam_free_cells``). The rays of ``u`` must lie within ``half_width``
    of the heading (to rounding): a wall outside that beam (:func:`_in_beam`, 1e-6 rad of
    slack) is not intersected ray by ray."""
    n = rd.shape[0]
    nw = a.shape[0]
    k = len(kind)
    mask = np.zeros(ny * nx, np.bool_)
    reach = np.empty(n)
    ray_len = np.empty(n_rays)
    wall_t = np.empty(nw)
    step = res / 2
    max_range = c[MAX_RANGE]
    for i in range(n):
        sx = rd[i, X]
        sy = rd[i, Y]
        for r in range(n_rays):
            ray_len[r] = np.inf
        for w in range(nw):
            wall_t[w] = np.inf
            if not _in_beam(angles[1, vp[i], w] - rd[i, HEAD],
                            angles[2, vp[i], w] - rd[i, HEAD], half_width + 1e-6):
                continue  # no ray meets it: every distance would be inf
            for r in range(n_rays):
                t = _ray_segment(sx, sy, u[i * n_rays + r, 0], u[i * n_rays + r, 1], a[w, 0],
                                 a[w, 1], b[w, 0], b[w, 1])
                ray_len[r] = min(ray_len[r], t)
                wall_t[w] = min(wall_t[w], t)
        cand = np.inf
        for j in range(k):
            if not explains[i, j]:
                continue
            if kind[j] == WALL:
                dist = wall_t[index[j]]
            else:
                vx = pts[index[j], 0] - sx
                vy = pts[index[j], 1] - sy
                inside = abs(wrap_angle(angles[3, vp[i], index[j]] - rd[i, HEAD])) <= half_width
                dist = math.hypot(vx, vy) if inside else np.inf
            cand = min(cand, dist)
        if cand < np.inf:
            reach[i] = min(cand, max_range)
        else:
            reach[i] = max_range if rd[i, HI] == np.inf else 0.0
        for r in range(n_rays):
            length = min(reach[i], ray_len[r])
            cnt = math.floor(max(length, 0.0) / step) + (1 if length > 0 else 0)
            ux = u[i * n_rays + r, 0]
            uy = u[i * n_rays + r, 1]
            for m in range(cnt):
                dist = min(m * step, length - 1e-6)
                jj = math.floor((sx + dist * ux - origin[0]) / res)
                ii = math.floor((sy + dist * uy - origin[1]) / res)
                if 0 <= ii < ny and 0 <= jj < nx:
                    mask[ii * nx + jj] = True
    return mask, reach


@compiled.jit(error_model="numpy")
def _segment_distance(px, py, ax, ay, bx, by):
    """Distance (m) from ``(px, py)`` to the segment ``a-b`` (the arithmetic of
    ``geometry.point_segment_distance``)."""
    ex = bx - ax
    ey = by - ay
    ee = ex * ex + ey * ey
    s = ((px - ax) * ex + (py - ay) * ey) / ee if ee > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    return math.hypot(px - (ax + s * ex), py - (ay + s * ey))


@compiled.export(error_model="numpy")
def mark_dangerous(marks, origin, res, a, b, pts, robot_width):
    """Mark dangerous the free cells of ``marks`` (ny, nx; uint8, changed in place) whose
    centre lies within ``robot_width`` (m) of a wall ``a-b`` or an edge ``pts`` (9.4.1;
    distances as ``geometry.point_segment_distance``). Each feature tests only the cells
    of its bounding box widened by ``robot_width`` and one cell (no cell outside it is that
    near). Returns how many cells were marked."""
    ny, nx = marks.shape
    nw = a.shape[0]
    count = 0
    for f in range(nw + pts.shape[0]):
        if f < nw:
            ax, ay, bx, by = a[f, 0], a[f, 1], b[f, 0], b[f, 1]
        else:
            ax, ay = pts[f - nw, 0], pts[f - nw, 1]
            bx, by = ax, ay
        lo_x = (min(ax, bx) - robot_width - origin[0]) / res - 0.5
        hi_x = (max(ax, bx) + robot_width - origin[0]) / res - 0.5
        lo_y = (min(ay, by) - robot_width - origin[1]) / res - 0.5
        hi_y = (max(ay, by) + robot_width - origin[1]) / res - 0.5
        if not (np.isfinite(lo_x) and np.isfinite(hi_x) and np.isfinite(lo_y)
                and np.isfinite(hi_y)):
            continue
        j0 = max(0, math.floor(max(lo_x, -1.0)) - 1)
        j1 = min(nx - 1, math.ceil(min(hi_x, float(nx))) + 1)
        i0 = max(0, math.floor(max(lo_y, -1.0)) - 1)
        i1 = min(ny - 1, math.ceil(min(hi_y, float(ny))) + 1)
        for i in range(i0, i1 + 1):
            cy = origin[1] + (i + 0.5) * res
            for j in range(j0, j1 + 1):
                if marks[i, j] != _FREE:
                    continue
                cx = origin[0] + (j + 0.5) * res
                if f < nw:
                    dist = _segment_distance(cx, cy, ax, ay, bx, by)
                else:
                    dist = math.hypot(cx - ax, cy - ay)
                if dist < robot_width:
                    marks[i, j] = _DANGEROUS
                    count += 1
    return count


@compiled.export()
def beam_cells(o, u, length, cnt, step, origin, res, ny, nx):
    """Which cells of the ``(ny, nx)`` grid at ``origin`` (cell size ``res``, m) the rays
    ``o + s u`` (R, 2) sweep (9.4.1; ``freespace.beam_free_cells``): sample ``k`` of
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
