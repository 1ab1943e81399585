"""The searches of 9.3.3, vectorised: edges on a grid, walls in Hough coordinates.

The mean-field score of one feature (equation 9.6) is a sum over readings; a reading the
feature cannot reach adds its feature-free term ``log(A - B)``, so only the *gain*
``sum_alpha [log(A P(X >= r) - B P(X > r)) - log(A - B)]`` over the readings within reach
is computed. Within reach means: the feature faces the beam, lies within the maximum
range, is inside the beam's angular reach (for edges: where the chapter 8 model gives an
echo probability above ``p_negligible``), and its echo mean comes below the reading's bin
within ``n_sigma`` standard deviations (otherwise ``P(X >= r) = P(X > r) = 1``).

- Edges (9.3.3): every 10 cm grid point gets the gain summed over the (reading, point)
  pairs within reach, enumerated per reading from its beam's sector; every grid local
  maximum is refined by a batched Nelder-Mead.
- Walls (9.3.3, figure 9.7): per infinite line ``(r_h, theta_h)`` the readings within
  reach are enumerated per ``(theta_h, reading)`` as an interval of ``r_h``; each gives a
  gain and the interval ``[L, R]`` of the line its figure 9.3 beam meets; the best finite
  sub-line follows from the step functions ``f(l)``, ``g(l)`` (figures 9.8, 9.9), its
  ends placed only at the beams of readings the wall *produces* (its own ``P(X_0 = r) >
  p_min``, as 9.4.1 judges it): a reading it does not produce is figure 9.2's case C
  and, though the Gaussian's tail leaves it a rounding-size positive gain, supports no
  length of wall (9.3.3: "as short as possible").

The hot loops (the edge grid, edge gains at points, the wall grid, the walls'
Nelder-Mead objective and both searches' Nelder-Mead loops with their objectives inside)
run as the compiled kernels of :mod:`~thesis_lib.mapping.bayes_kernels`; the numpy
versions here (``nelder_mead_batch`` among them) stay as the reference (``KERNELS =
False`` runs them) and the tests check the two agree.

All positions in metres, angles in radians; Hough coordinates are about the world origin:
the line ``{p : p . n = r_h}`` with ``n = (cos theta_h, sin theta_h)``, ``r_h >= 0``, and
``l`` measured along ``t = (-sin theta_h, cos theta_h)`` from the foot ``r_h n``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from thesis_lib import geometry
from thesis_lib.mapping import bayes_bounds as bounds
from thesis_lib.mapping import bayes_kernels as kern
from thesis_lib.sonar.model import (
    return_angle,
    rough_wall,
    sharp_edge,
    specular_wall,
)

_HALF_PI = np.pi / 2
_MAX_RETURN_ANGLE = np.radians(89.0)  # as sonar.model.rough_wall

#: m: a found wall reaches this far past the beam edges that end it, so that the readings
#: placing its ends, counted in its score (``f(l2)`` includes a left end at ``l2``, 9.3.3),
#: also meet it in the map score (figure 9.3's closed beam) whatever the rounding.
END_SLACK = 1e-9

#: Run the hot loops as the compiled kernels of :mod:`~thesis_lib.mapping.bayes_kernels`
#: (the default) or as the numpy reference versions here (``False``: tests, benchmarks).
KERNELS = True


def _kernel_inputs(readings):
    """``(reading table, constants, edge reach table)`` for the kernels, cached on the
    readings object."""
    cache = readings.__dict__.get("_kernel_inputs")
    if cache is None:
        _, table = bounds.edge_reach_table(readings.model, readings.params)
        cache = (kern.reading_table(readings), kern.constants(readings.model, readings.params),
                 np.ascontiguousarray(table, dtype=np.float64))
        readings.__dict__["_kernel_inputs"] = cache
    return cache


def _i64(a):
    return np.ascontiguousarray(a, dtype=np.int64)


def _f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)


# ---- shared pieces -------------------------------------------------------------------------
def _ragged(lo, counts):
    """For rows with integer ranges ``lo .. lo + counts - 1``: (row, value) of every item."""
    counts = np.maximum(counts, 0).astype(np.int64)
    rows = np.repeat(np.arange(len(counts)), counts)
    start = np.cumsum(counts) - counts
    vals = np.arange(len(rows)) - start[rows] + np.repeat(lo, counts)
    return rows, vals


def _gain_terms(readings, ridx, p, mu, sigma):
    """Each pair's change of its reading's mean-field term (equation 9.6) from the
    feature-free term: ``log max(A ge - B gt, p_min) - log max(A - B, p_min)``."""
    lo = readings.lo[ridx]
    hi = readings.hi[ridx]
    sig = np.maximum(sigma, 1e-9)
    with np.errstate(invalid="ignore"):
        q = 1.0 - p
        ge = p * ndtr((mu - lo) / sig) + q
        gt = p * ndtr((mu - hi) / sig) + q  # B = 0 for censored readings (hi = inf)
    val = readings.A[ridx] * ge - readings.B[ridx] * gt
    return np.log(np.maximum(val, readings.params.p_min)) - readings.base[ridx]


def _produces(readings, ridx, p, mu, sigma):
    """Whether the feature *produces* each pair's reading: its own probability of an echo
    in the reading's bin, ``P(X_0 = r) = P(X_0 >= r) - P(X_0 > r)``, exceeds ``p_min``
    (the criterion of 9.4.1). A reading it does not produce is figure 9.2's case C (the
    feature predicts a longer reading, or none): its gain is at most a rounding-size
    remnant of the Gaussian's tail and it does not support the feature (9.3.3)."""
    lo = readings.lo[ridx]
    hi = readings.hi[ridx]
    sig = np.maximum(sigma, 1e-9)
    with np.errstate(invalid="ignore"):
        in_bin = p * (ndtr((mu - lo) / sig) - ndtr((mu - hi) / sig))
    return (~readings.censored[ridx]) & (in_bin > readings.params.p_min)


# ---- edges ---------------------------------------------------------------------------------
def _edge_pairs_relevant(readings, ridx, px, py, slack: float = 0.0):
    """Whether each (reading, point) pair is within reach (``slack`` widens it, m)."""
    model, params = readings.model, readings.params
    s = readings.sensor[ridx]
    vx, vy = px - s[:, 0], py - s[:, 1]
    d = np.hypot(vx, vy)
    theta = np.abs(geometry.wrap_angle(s[:, 2] - np.arctan2(vy, vx)))
    step, table = bounds.edge_reach_table(model, params)
    reach = model.max_range + params.reach_margin
    dtop = (readings.top[ridx] - bounds.edge_mu_offset(model, params)
            + params.n_sigma * model.edge.sigma)
    dd = np.maximum(d - slack, 0.0)
    k = np.minimum((dd / step).astype(np.int64), len(table) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        widen = np.where(slack > 0, np.arcsin(np.minimum(1.0, slack / np.maximum(d, 1e-9))), 0.0)
    ang_ok = (dd < params.near_range) | (theta <= table[k] + widen)
    return (dd <= np.minimum(dtop, reach)) & ang_ok & (theta < _HALF_PI + widen)


def _edge_gain_pairs(readings, ridx, px, py):
    """Gain of each (reading, edge point) pair (within reach by construction or not)."""
    model = readings.model
    s = readings.sensor[ridx]
    vx, vy = px - s[:, 0], py - s[:, 1]
    d = np.hypot(vx, vy)
    theta = geometry.wrap_angle(s[:, 2] - np.arctan2(vy, vx))
    p, mu, sigma = sharp_edge(d, theta, model)
    p = p * (np.abs(theta) < _HALF_PI) * (d <= model.max_range + readings.params.reach_margin)
    return _gain_terms(readings, ridx, p, mu, sigma)


def edge_gains(readings, points, chunk: int = 400_000) -> np.ndarray:
    """Mean-field gain (9.6 minus its feature-free value) of an edge at each point (M, 2):
    the sum over the readings within reach (kernel ``edge_point_gains``)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    n = len(readings)
    if n == 0 or len(pts) == 0:
        return np.zeros(len(pts))
    if not KERNELS:
        return _edge_gains_reference(readings, pts, chunk)
    rd, c, table = _kernel_inputs(readings)
    m = len(pts)
    return kern.edge_point_gains(rd, c, table, _f64(pts[:, 0]), _f64(pts[:, 1]),
                                 np.zeros(m, np.int64), np.full(m, n, np.int64),
                                 np.arange(n, dtype=np.int64), True)


def _edge_gains_reference(readings, pts, chunk: int = 400_000) -> np.ndarray:
    """The numpy reference version of :func:`edge_gains`."""
    n = len(readings)
    out = np.zeros(len(pts))
    per = max(1, chunk // n)
    for s0 in range(0, len(pts), per):
        sl = slice(s0, min(len(pts), s0 + per))
        m = sl.stop - sl.start
        ridx = np.tile(np.arange(n), m)
        pidx = np.repeat(np.arange(m), n)
        px, py = pts[sl, 0][pidx], pts[sl, 1][pidx]
        ok = _edge_pairs_relevant(readings, ridx, px, py)
        g = _edge_gain_pairs(readings, ridx[ok], px[ok], py[ok])
        out[sl] = np.bincount(pidx[ok], weights=g, minlength=m)
    return out


def _sector_boxes(readings, radius, half):
    """Bounding boxes (lo (N, 2), hi (N, 2)) of each reading's sector of ``radius`` (N,)
    and half-angle ``half`` about its heading."""
    s = readings.sensor
    h = s[:, 2]
    xs = [s[:, 0], s[:, 0] + radius * np.cos(h - half), s[:, 0] + radius * np.cos(h + half)]
    ys = [s[:, 1], s[:, 1] + radius * np.sin(h - half), s[:, 1] + radius * np.sin(h + half)]
    for k in range(4):
        c = k * _HALF_PI
        inside = np.abs(geometry.wrap_angle(c - h)) <= half
        xs.append(np.where(inside, s[:, 0] + radius * np.cos(c), s[:, 0]))
        ys.append(np.where(inside, s[:, 1] + radius * np.sin(c), s[:, 1]))
    x, y = np.vstack(xs), np.vstack(ys)
    return np.column_stack([x.min(0), y.min(0)]), np.column_stack([x.max(0), y.max(0)])


def edge_grid_gains(readings):
    """The exhaustive edge search of 9.3.3: gains on the grid of multiples of
    ``edge_grid``. Returns ``(gain (ny, nx), origin (2,))``, grid point (i, j) at
    ``origin + (j, i) * edge_grid``."""
    model, params = readings.model, readings.params
    g = params.edge_grid
    step, table = bounds.edge_reach_table(model, params)
    reach = model.max_range + params.reach_margin
    dtop = readings.top - bounds.edge_mu_offset(model, params) + params.n_sigma * model.edge.sigma
    radius = np.minimum(dtop, reach)
    radius = np.maximum(radius, 0.0)
    lo, hi = _sector_boxes(readings, radius, float(table[0]))
    ilo = np.ceil(lo / g - 1e-9).astype(np.int64)
    ihi = np.floor(hi / g + 1e-9).astype(np.int64)
    gmin = ilo.min(axis=0)
    gmax = ihi.max(axis=0)
    nx, ny = (gmax - gmin + 1)
    if KERNELS:
        rd, c, tab = _kernel_inputs(readings)
        grid = kern.edge_grid(rd, c, tab, _i64(ilo), _i64(ihi), _i64(gmin), int(nx), int(ny),
                              _f64(radius), float(g))
        return grid.reshape(ny, nx), gmin * g
    cx = ihi[:, 0] - ilo[:, 0] + 1
    cy = ihi[:, 1] - ilo[:, 1] + 1
    rows, flat = _ragged(np.zeros(len(readings), np.int64), cx * cy)
    ix = ilo[rows, 0] + flat % cx[rows]
    iy = ilo[rows, 1] + flat // cx[rows]
    px, py = ix * g, iy * g
    # cheap necessary conditions first (within the radius, in front of the sensor), then
    # the exact test on the pairs left
    vx, vy = px - readings.sensor[rows, 0], py - readings.sensor[rows, 1]
    rad = radius[rows] + 1e-9
    near = ((vx * vx + vy * vy <= rad * rad)
            & (vx * readings.cos_heading[rows] + vy * readings.sin_heading[rows] > -1e-9))
    rows, ix, iy, px, py = rows[near], ix[near], iy[near], px[near], py[near]
    ok = _edge_pairs_relevant(readings, rows, px, py)
    rows, ix, iy, px, py = rows[ok], ix[ok], iy[ok], px[ok], py[ok]
    gain = _edge_gain_pairs(readings, rows, px, py)
    cell = (iy - gmin[1]) * nx + (ix - gmin[0])
    grid = np.bincount(cell, weights=gain, minlength=nx * ny).reshape(ny, nx)
    return grid, gmin * g


def local_maxima(values, min_value: float, wrap_rows: bool = False):
    """Indices (K, 2) of the cells of a 2-D array at least as high as their 8 neighbours
    and above ``min_value``; ``wrap_rows`` joins the first and last rows (angles)."""
    v = np.asarray(values, float)
    pad = np.pad(v, 1, constant_values=-np.inf)
    if wrap_rows:
        pad[0, 1:-1] = v[-1]
        pad[-1, 1:-1] = v[0]
    ok = v > min_value
    ny, nx = v.shape
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            ok &= v >= pad[1 + di:1 + di + ny, 1 + dj:1 + dj + nx]
    return np.argwhere(ok)


def find_edges(readings):
    """Plausible edges (9.3.3): ``[(position (2,), gain), ...]`` -- every grid local
    maximum refined by Nelder-Mead (fractional tolerance 0.05, at most 50 iterations;
    searches that do not converge are abandoned)."""
    params = readings.params
    if len(readings) == 0:
        return []
    grid, origin = edge_grid_gains(readings)
    idx = local_maxima(grid, params.grid_min_gain)
    if len(idx) == 0:
        return []
    starts = origin + idx[:, ::-1] * params.edge_grid
    n = len(readings)
    rho = params.nm_max_move + params.nm_edge_step
    # the readings each search may need: those within reach of its neighbourhood
    sidx = np.repeat(np.arange(len(starts)), n)
    ridx = np.tile(np.arange(n), len(starts))
    ok = _edge_pairs_relevant(readings, ridx, starts[sidx, 0], starts[sidx, 1], slack=rho)
    sidx, ridx = sidx[ok], ridx[ok]
    counts = np.bincount(sidx, minlength=len(starts))
    offsets = np.cumsum(counts) - counts

    def objective(x, which):  # the reference (kernel: bayes_kernels._objective)
        rows, flat = _ragged(offsets[which], counts[which])
        r = ridx[flat]
        g = _edge_gain_pairs(readings, r, x[rows, 0], x[rows, 1])
        return -np.bincount(rows, weights=g, minlength=len(which))

    steps = np.array([params.nm_edge_step] * 2)
    if KERNELS:
        rd, c, _ = _kernel_inputs(readings)
        x, f, conv = kern.nelder_mead(kern.EDGE, _f64(starts), _f64(steps),
                                      float(params.nm_ftol), int(params.nm_max_iter), rd, c,
                                      _i64(offsets), _i64(counts), _i64(ridx), False)
    else:
        x, f, conv = nelder_mead_batch(objective, starts, steps, params.nm_ftol,
                                       params.nm_max_iter)
    moved = np.hypot(*(x - starts).T)
    keep = conv & (moved <= params.nm_max_move)
    if not keep.any():
        return []
    exact = edge_gains(readings, x[keep])
    return [(x[keep][k], float(exact[k])) for k in range(int(keep.sum()))
            if exact[k] > params.min_gain]


# ---- the batched simplex ------------------------------------------------------------------
def nelder_mead_batch(fun, x0, steps, ftol: float = 0.05, max_iter: int = 50):
    """Minimise many functions at once by the downhill simplex (Press et al. 1993, 10.4).

    ``fun(x (K, D), which (K,)) -> (K,)`` evaluates search ``which[k]`` at ``x[k]``. Each
    search starts from ``x0[b]`` with a simplex of the given ``steps`` along each axis and
    stops when ``2 |f_hi - f_lo| / (|f_hi| + |f_lo|) < ftol`` (Press's fractional
    tolerance, as 9.3.3). Returns ``(x_best (B, D), f_best (B,), converged (B,))``;
    ``converged`` is False for searches that took more than ``max_iter`` iterations.
    """
    x0 = np.asarray(x0, float)
    b, dim = x0.shape
    simplex = np.repeat(x0[:, None, :], dim + 1, axis=1)
    for k in range(dim):
        simplex[:, k + 1, k] += steps[k]
    allb = np.arange(b)
    fv = fun(simplex.reshape(-1, dim), np.repeat(allb, dim + 1)).reshape(b, dim + 1)
    active = np.ones(b, dtype=bool)
    converged = np.zeros(b, dtype=bool)
    tiny = 1e-10
    for _ in range(max_iter + 1):
        order = np.argsort(fv, axis=1, kind="stable")
        simplex = np.take_along_axis(simplex, order[:, :, None], axis=1)
        fv = np.take_along_axis(fv, order, axis=1)
        lo, hi = fv[:, 0], fv[:, -1]
        done = 2.0 * np.abs(hi - lo) <= ftol * (np.abs(hi) + np.abs(lo)) + tiny
        converged |= active & done
        active &= ~done
        if _ == max_iter or not active.any():
            break
        a = np.flatnonzero(active)
        cen = simplex[a, :-1].mean(axis=1)
        worst = simplex[a, -1]
        xr = 2.0 * cen - worst
        fr = fun(xr, a)
        fbest, fsecond, fworst = fv[a, 0], fv[a, -2], fv[a, -1]
        expand = fr < fbest
        accept_r = (fr >= fbest) & (fr < fsecond)
        contract = fr >= fsecond
        outside = contract & (fr < fworst)
        x2 = np.where(expand[:, None], 3.0 * cen - 2.0 * worst,
                      np.where(outside[:, None], 0.5 * (cen + xr), 0.5 * (cen + worst)))
        need = expand | contract
        f2 = np.full(len(a), np.inf)
        if need.any():
            f2[need] = fun(x2[need], a[need])
        new_x = worst.copy()
        new_f = fv[a, -1].copy()
        e_ok = expand & (f2 < fr)
        take_r = (expand & ~e_ok) | accept_r
        new_x[e_ok], new_f[e_ok] = x2[e_ok], f2[e_ok]
        new_x[take_r], new_f[take_r] = xr[take_r], fr[take_r]
        c_ok = contract & np.where(outside, f2 <= fr, f2 < fworst)
        new_x[c_ok], new_f[c_ok] = x2[c_ok], f2[c_ok]
        simplex[a, -1] = new_x
        fv[a, -1] = new_f
        shrink = contract & ~c_ok
        if shrink.any():
            sa = a[shrink]
            best = simplex[sa, :1]
            simplex[sa, 1:] = best + 0.5 * (simplex[sa, 1:] - best)
            pts = simplex[sa, 1:].reshape(-1, dim)
            fv[sa, 1:] = fun(pts, np.repeat(sa, dim)).reshape(len(sa), dim)
    order = np.argmin(fv, axis=1)
    return simplex[allb, order], fv[allb, order], converged


# ---- walls ---------------------------------------------------------------------------------
def _wall_constants(readings, theta_h, ridx, side, specular: bool):
    """Per (line direction, reading, side): what the wall model needs beyond ``d``.

    ``side`` is +1 when the line lies along ``+n`` from the sensor. Returns a dict with
    ``ok`` (faces the beam and can echo), ``dcap`` (largest ``d`` within reach, m), the
    model's ``(p, mu0, mu1, s0, s1)`` with ``mu = mu0 + mu1 d`` and ``sigma = s0 + s1 d``,
    and ``tan_lo, tan_hi``: the tangents of the figure 9.3 beam's edge rays from the normal
    (``-inf``/``+inf`` where an edge ray never meets the line).
    """
    model, params = readings.model, readings.params
    s = readings.sensor[ridx]
    normal = np.where(side > 0, theta_h, theta_h + np.pi)
    tb = geometry.wrap_angle(s[:, 2] - normal)
    ok = np.abs(tb) < _HALF_PI
    top = readings.top[ridx]
    k = params.n_sigma
    if specular:
        p, mu0, sig = specular_wall(0.0, tb, model)
        mu1 = np.ones_like(p)
        s0, s1 = sig, np.zeros_like(p)
        centre = np.zeros_like(p)
        ok &= p > params.p_negligible
        dmax = top - mu0 + k * sig
    else:
        p1, mu1, sig1 = rough_wall(1.0, tb, model)
        p = p1
        mu0 = np.zeros_like(p)
        s0 = np.full_like(p, model.rough.dr0)
        s1 = sig1 - model.rough.dr0
        centre = return_angle(tb, model.rough.phi)
        coef = mu1 - k * s1
        with np.errstate(divide="ignore"):
            dmax = np.where(coef > 0, (top + k * s0) / np.where(coef > 0, coef, 1.0), np.inf)
    dcap = np.minimum(dmax, model.max_range + params.reach_margin)
    w = model.endpoint_half_width
    a_lo, a_hi = centre - w, centre + w
    with np.errstate(over="ignore"):
        tan_lo = np.where(a_lo <= -_HALF_PI, -np.inf, np.tan(np.maximum(a_lo, -_HALF_PI + 1e-12)))
        tan_hi = np.where(a_hi >= _HALF_PI, np.inf, np.tan(np.minimum(a_hi, _HALF_PI - 1e-12)))
    ok &= dcap > 0
    return {"ok": ok, "dcap": dcap, "p": p, "mu0": mu0, "mu1": mu1, "s0": s0, "s1": s1,
            "tan_lo": tan_lo, "tan_hi": tan_hi}


def _wall_pair_terms(readings, ridx, d, side, st, c, sel):
    """Gain, beam interval ``[L, R]`` on the line and support (:func:`_produces`: the
    wall produces the reading) of each (line, reading) pair."""
    p = c["p"][sel]
    mu = c["mu0"][sel] + c["mu1"][sel] * d
    sigma = c["s0"][sel] + c["s1"][sel] * d
    gain = _gain_terms(readings, ridx, p, mu, sigma)
    support = _produces(readings, ridx, p, mu, sigma) & (gain > 0)
    with np.errstate(invalid="ignore"):
        e_lo = d * c["tan_lo"][sel]
        e_hi = d * c["tan_hi"][sel]
    left = np.where(side > 0, st + e_lo, st - e_hi)
    right = np.where(side > 0, st + e_hi, st - e_lo)
    return gain, left, right, support


def _run_starts(keys):
    """For a sorted array: the index of the first element equal to each element."""
    n = len(keys)
    new = np.ones(n, dtype=bool)
    new[1:] = keys[1:] != keys[:-1]
    return np.maximum.accumulate(np.where(new, np.arange(n), 0))


def _run_ends(keys):
    """For a sorted array: one past the index of the last element equal to each element."""
    n = len(keys)
    last = np.ones(n, dtype=bool)
    last[:-1] = keys[1:] != keys[:-1]
    idx = np.where(last, np.arange(1, n + 1), n)
    return np.minimum.accumulate(idx[::-1])[::-1]


def _grouped_best(group, left, right, gain, n_groups: int, support=None):
    """Best sub-line gain of each group (line) by the f(l), g(l) step functions (9.3.3):
    ``max f(l2) - g(l1)`` over ``l1 < l2``, ``l1`` a right beam end and ``l2`` a left beam
    end of readings that support the wall (``support`` (K,) bool, and a positive gain;
    default: every reading with a positive gain); ``-inf`` where no such pair exists.

    Two sorts per call: ``f`` and ``g`` from cumulative sums over the readings sorted by
    (line, end), tie runs and line starts found in one pass, and each ``l2`` paired with
    the running minimum of ``g`` over the ``l1`` strictly before it on its line."""
    out = np.full(n_groups, -np.inf)
    if len(gain) == 0:
        return out
    support = gain > 0 if support is None else np.asarray(support, bool) & (gain > 0)
    span = 450.0
    L = np.clip(left, -span, span)
    R = np.clip(right, -span, span)
    big = 2.0 * span + 10.0
    # f at every left end: sum of gains over left ends <= it (ties included)
    kL = group * big + L
    oL = np.argsort(kL, kind="stable")
    kLs, gL = kL[oL], group[oL]
    csL = np.concatenate([[0.0], np.cumsum(gain[oL])])
    f_at = csL[_run_ends(kLs)] - csL[_run_starts(gL)]
    # g at every right end: sum over right ends < it (ties excluded)
    kR = group * big + R
    oR = np.argsort(kR, kind="stable")
    kRs, gR = kR[oR], group[oR]
    csR = np.concatenate([[0.0], np.cumsum(gain[oR])])
    g_at = csR[_run_starts(kRs)] - csR[_run_starts(gR)]
    posL = support[oL] & (np.abs(L[oL]) < span)
    posR = support[oR] & (np.abs(R[oR]) < span)
    if not posL.any() or not posR.any():
        return out
    # candidate l1s in (line, position) order, with the running minimum of g on each line
    # (exact: per line in the rows of a padded matrix; an offset per line would round)
    k1, g1, v1 = kRs[posR], gR[posR], g_at[posR]
    first = _run_starts(g1)
    col = np.arange(len(g1)) - first
    row = np.cumsum(first == np.arange(len(g1))) - 1
    mat = np.full((row[-1] + 1, int(col.max()) + 1), np.inf)
    mat[row, col] = v1
    runmin = np.minimum.accumulate(mat, axis=1)[row, col]
    # each candidate l2: the l1s strictly before it (an l2 comes first at equal positions)
    k2, g2, v2 = kLs[posL], gL[posL], f_at[posL]
    before = np.searchsorted(k1, k2, side="left") - 1
    has = before >= 0
    has[has] = g1[before[has]] == g2[has]
    m = np.where(has, runmin[np.maximum(before, 0)], np.inf)
    valid = has & (m < np.inf)
    np.maximum.at(out, g2[valid], v2[valid] - m[valid])
    return out


def best_subline(left, right, gain, support=None):
    """The best sub-line of one infinite line by the f(l), g(l) method (figures 9.8, 9.9).

    ``left, right`` (K,) are where each reading's figure 9.3 beam meets the line (m along
    it; infinite where the beam's edge never does), ``gain`` (K,) each reading's change of
    mean-field term. ``f(l) = sum gain[left <= l]``, ``g(l) = sum gain[right < l]``; the
    score of ``[l1, l2]`` is ``f(l2) - g(l1)``. Local maxima have ``l1`` at a step up of
    ``g`` (the right end of a reading with positive gain) and ``l2`` at a step up of ``f``
    (a left end), ``l1 < l2``: the shortest wall with that score. Only readings the wall
    supports can place an end (``support`` (K,) bool: the wall produces the reading,
    :func:`_produces`; default every reading with a positive gain): a reading it does not
    produce leaves the score unchanged (figure 9.2 C) however far along the line its beam
    lies. Returns ``(gain, l1, l2)``, ``(-inf, nan, nan)`` when no pair qualifies
    (figure 9.9 B).
    """
    left = np.asarray(left, float)
    right = np.asarray(right, float)
    gain = np.asarray(gain, float)
    pos = gain > 0
    if support is not None:
        pos &= np.asarray(support, bool)
    l1c = np.unique(right[pos & np.isfinite(right)])
    l2c = np.unique(left[pos & np.isfinite(left)])
    if len(l1c) == 0 or len(l2c) == 0:
        return -np.inf, np.nan, np.nan
    f = (gain[None, :] * (left[None, :] <= l2c[:, None])).sum(axis=1)
    g = (gain[None, :] * (right[None, :] < l1c[:, None])).sum(axis=1)
    score = f[None, :] - g[:, None]
    score = np.where(l1c[:, None] < l2c[None, :], score, -np.inf)
    if not np.isfinite(score).any():
        return -np.inf, np.nan, np.nan
    best = score.max()
    i, j = np.nonzero(score >= best - 1e-12)
    # ties: the shortest wall
    k = int(np.argmin(l2c[j] - l1c[i]))
    return float(best), float(l1c[i[k]]), float(l2c[j[k]])


def wall_grid_gains(readings, specular: bool):
    """The exhaustive wall search of 9.3.3 for one surface: the best sub-line gain of every
    Hough line ``(r_h, theta_h)`` on the grid. Returns ``(gain (T, J), r_h (J,),
    theta_h (T,))``."""
    params, model = readings.params, readings.model
    n = len(readings)
    thetas = np.arange(0.0, 2 * np.pi - 1e-9, params.theta_h_step)
    dr = params.r_h_step
    xy = readings.sensor[:, :2]
    rmax = float(np.hypot(*xy.T).max()) + model.max_range + params.reach_margin
    J = int(np.floor(rmax / dr)) + 1
    T = len(thetas)
    if KERNELS:
        rd, c, _ = _kernel_inputs(readings)
        best = kern.wall_grid(rd, c, _f64(thetas), J, float(dr), bool(specular))
        return best.reshape(T, J), np.arange(J) * dr, thetas
    ti = np.repeat(np.arange(T), 2 * n)
    ridx = np.tile(np.repeat(np.arange(n), 2), T)
    side = np.tile(np.array([1, -1]), T * n)
    th = thetas[ti]
    cth, sth = np.cos(th), np.sin(th)
    sn = xy[ridx, 0] * cth + xy[ridx, 1] * sth
    st = -xy[ridx, 0] * sth + xy[ridx, 1] * cth
    c = _wall_constants(readings, th, ridx, side, specular)
    dcap = np.where(c["ok"], c["dcap"], -1.0)
    # r_h in (sn, sn + dcap] for side +1, [sn - dcap, sn) for side -1, and r_h >= 0
    with np.errstate(invalid="ignore"):
        jlo = np.where(side > 0, np.floor(sn / dr + 1e-12) + 1, np.ceil((sn - dcap) / dr - 1e-12))
        jhi = np.where(side > 0, np.floor((sn + dcap) / dr + 1e-12), np.ceil(sn / dr - 1e-12) - 1)
    jlo = np.maximum(jlo, 0)
    jhi = np.minimum(jhi, J - 1)
    cnt = np.where(c["ok"], jhi - jlo + 1, 0).astype(np.int64)
    tri, j = _ragged(jlo.astype(np.int64), cnt)
    d = np.abs(j * dr - sn[tri])
    good = d > 1e-9
    tri, j, d = tri[good], j[good], d[good]
    gain, left, right, sup = _wall_pair_terms(readings, ridx[tri], d, side[tri], st[tri], c,
                                              tri)
    keep = np.abs(gain) > 1e-12
    group = ti[tri[keep]] * J + j[keep]
    best = _grouped_best(group, left[keep], right[keep], gain[keep], T * J, sup[keep])
    return best.reshape(T, J), np.arange(J) * dr, thetas


def _line_pairs(readings, r_h, theta_h, specular: bool, ridx_of=None):
    """(line, reading) pairs within reach, with gains, beam intervals and support
    (:func:`_produces`), for arbitrary lines ``(B,)``: ``(line, reading, gain, left,
    right, support)``; ``ridx_of = (offsets, counts, readings)`` limits each line's
    readings.

    The wall model is evaluated only on the pairs that pass :func:`_wall_prefilter`, a
    cheap necessary condition of being within reach, so the result is that of evaluating
    every pair."""
    b = len(r_h)
    n = len(readings)
    if ridx_of is None:
        li = np.repeat(np.arange(b), n)
        ridx = np.tile(np.arange(n), b)
    else:
        offsets, counts, flat_r = ridx_of
        li, flat = _ragged(offsets, counts)
        ridx = flat_r[flat]
    cl, sl = np.cos(theta_h), np.sin(theta_h)
    cth, sth = cl[li], sl[li]
    x, y = readings.sensor[ridx, 0], readings.sensor[ridx, 1]
    sn = x * cth + y * sth
    diff = r_h[li] - sn
    side = np.where(diff > 0, 1, -1)
    d = np.abs(diff)
    pre = np.flatnonzero(_wall_prefilter(readings, ridx, side, d, cth, sth, specular))
    li, ridx, side, d, x, y = li[pre], ridx[pre], side[pre], d[pre], x[pre], y[pre]
    st = -x * sth[pre] + y * cth[pre]
    c = _wall_constants(readings, theta_h[li], ridx, side, specular)
    sel = np.flatnonzero(c["ok"] & (d <= c["dcap"]) & (d > 1e-9))
    gain, left, right, sup = _wall_pair_terms(readings, ridx[sel], d[sel], side[sel], st[sel],
                                              c, sel)
    return li[sel], ridx[sel], gain, left, right, sup


def _wall_prefilter(readings, ridx, side, d, cth, sth, specular: bool):
    """A necessary condition of a (line, reading) pair being within reach (as judged by
    :func:`_wall_constants`): the line is within the maximum range, faces the beam and,
    unless met at grazing incidence, is near enough for its echo mean to reach the
    reading's bin. Loose by a small slack; exactness comes from the full test after it."""
    model, params = readings.model, readings.params
    reach = model.max_range + params.reach_margin
    cos_tb = side * (readings.cos_heading[ridx] * cth + readings.sin_heading[ridx] * sth)
    ok = (d > 1e-9) & (d <= reach + 1e-9) & (cos_tb > -1e-9)
    top = readings.top[ridx]
    k = params.n_sigma
    if specular:
        e = model.specular
        lp_min = float(np.log(model.power_floor))
        mu0_min = e.eta + min(0.0, e.zeta) * lp_min * lp_min
        ok &= d <= top - mu0_min + k * e.sigma + 1e-6
    else:
        cos_limit, f_lo = bounds.rough_range_bound(model, params)
        if f_lo > 0:
            ok &= (cos_tb < cos_limit + 1e-9) | (d <= (top + k * model.rough.dr0) / f_lo + 1e-6)
    return ok


def wall_line_gains(readings, r_h, theta_h, specular: bool, ridx_of=None):
    """Best sub-line gain and endpoints ``(gain, l1, l2)`` (B,) of arbitrary lines (kernel
    ``wall_line_ends``; ``ridx_of`` limits each line's readings, reference version only)."""
    r_h = np.asarray(r_h, float)
    theta_h = np.asarray(theta_h, float)
    if KERNELS and ridx_of is None and len(readings):
        rd, c, _ = _kernel_inputs(readings)
        return kern.wall_line_ends(rd, c, _f64(r_h), _f64(theta_h), bool(specular))
    b = len(r_h)
    li, _, gain, left, right, sup = _line_pairs(readings, r_h, theta_h, specular, ridx_of)
    out = np.full(b, -np.inf)
    l1 = np.full(b, np.nan)
    l2 = np.full(b, np.nan)
    order = np.argsort(li, kind="stable")
    li, gain, left, right, sup = li[order], gain[order], left[order], right[order], sup[order]
    bounds = np.searchsorted(li, np.arange(b + 1))
    for k in range(b):
        s = slice(bounds[k], bounds[k + 1])
        out[k], l1[k], l2[k] = best_subline(left[s], right[s], gain[s], sup[s])
    return out, l1, l2


def _wall_objective_gains(readings, r_h, theta_h, specular, ridx_of):
    """Best sub-line gain (B,) of lines ``(r_h, theta_h)`` over their readings
    ``ridx_of = (offsets, counts, readings)``: the Nelder-Mead objective of the wall
    search (kernel ``wall_line_gains``)."""
    if not KERNELS:
        return _wall_objective_gains_reference(readings, r_h, theta_h, specular, ridx_of)
    rd, c, _ = _kernel_inputs(readings)
    offsets, counts, flat_r = ridx_of
    return kern.wall_line_gains(rd, c, _f64(r_h), _f64(theta_h), _i64(offsets), _i64(counts),
                                _i64(flat_r), bool(specular))


def _wall_objective_gains_reference(readings, r_h, theta_h, specular, ridx_of):
    """The numpy reference version of :func:`_wall_objective_gains`."""
    li, _, gain, left, right, sup = _line_pairs(readings, r_h, theta_h, specular, ridx_of)
    return _grouped_best(li, left, right, gain, len(r_h), sup)


def line_endpoints(r_h, theta_h, l1, l2):
    """Wall endpoints ``a, b`` (2,) of the sub-line ``[l1, l2]`` of Hough line (r_h, theta_h)."""
    n = np.array([np.cos(theta_h), np.sin(theta_h)])
    t = np.array([-np.sin(theta_h), np.cos(theta_h)])
    return r_h * n + l1 * t, r_h * n + l2 * t


def find_walls(readings):
    """Plausible walls (9.3.3): ``[(a, b, specular, gain), ...]`` for both surfaces.

    Exhaustive search over the Hough grid (``r_h`` every 10 cm, ``theta_h`` every 30
    degrees) of the best finite sub-line of each infinite line; every grid local maximum
    refined by Nelder-Mead over the infinite line (the objective is the best sub-line
    gain); endpoints of the result by the f(l), g(l) method, reaching ``END_SLACK`` past them.
    """
    params = readings.params
    out = []
    if len(readings) == 0:
        return out
    for specular in (False, True):
        grid, rr, tt = wall_grid_gains(readings, specular)
        idx = local_maxima(grid, params.grid_min_gain, wrap_rows=True)
        if len(idx) == 0:
            continue
        x0 = np.column_stack([rr[idx[:, 1]], tt[idx[:, 0]]])
        # the readings each search may need: within reach of lines near its start
        rho = params.nm_max_move + params.nm_r_step
        dth = params.theta_h_step
        xy = readings.sensor[:, :2]
        sn = xy[None, :, 0] * np.cos(x0[:, 1:2]) + xy[None, :, 1] * np.sin(x0[:, 1:2])
        st = -xy[None, :, 0] * np.sin(x0[:, 1:2]) + xy[None, :, 1] * np.cos(x0[:, 1:2])
        near = (np.abs(x0[:, :1] - sn) <= readings.model.max_range + params.reach_margin + rho
                + np.abs(st) * np.sin(dth))
        sidx, ridx = np.nonzero(near)
        counts = np.bincount(sidx, minlength=len(x0))
        offsets = np.cumsum(counts) - counts

        def objective(x, which, specular=specular, offsets=offsets, counts=counts,
                      ridx=ridx):
            g = _wall_objective_gains(readings, x[:, 0], x[:, 1], specular,
                                      (offsets[which], counts[which], ridx))
            return -np.where(np.isfinite(g), g, -1e6)

        steps = np.array([params.nm_r_step, params.nm_theta_step])
        if KERNELS:
            rd, c, _ = _kernel_inputs(readings)
            x, f, conv = kern.nelder_mead(kern.WALL, _f64(x0), _f64(steps),
                                          float(params.nm_ftol), int(params.nm_max_iter), rd,
                                          c, _i64(offsets), _i64(counts), _i64(ridx),
                                          bool(specular))
        else:
            x, f, conv = nelder_mead_batch(objective, x0, steps, params.nm_ftol,
                                           params.nm_max_iter)
        keep = conv & (np.abs(x[:, 0] - x0[:, 0]) <= params.nm_max_move)
        if not keep.any():
            continue
        xr = x[keep]
        # r_h < 0 is the same line as (-r_h, theta_h + pi)
        flip = xr[:, 0] < 0
        xr[flip, 0] *= -1
        xr[flip, 1] += np.pi
        xr[:, 1] = np.mod(xr[:, 1], 2 * np.pi)
        gain, l1, l2 = wall_line_gains(readings, xr[:, 0], xr[:, 1], specular)
        for k in range(len(xr)):
            if gain[k] > params.min_gain and np.isfinite(l1[k]):
                a, b = line_endpoints(xr[k, 0], xr[k, 1], l1[k] - END_SLACK,
                                      l2[k] + END_SLACK)
                out.append((a, b, specular, float(gain[k])))
    return out


# ---- 9.4.1 helpers ---------------------------------------------------------------------------
def _beam_rays(readings, n_rays: int):
    half = readings.params.beam_half_width
    off = np.linspace(-half, half, n_rays)
    ang = readings.sensor[:, 2:3] + off[None, :]
    return ang  # (N, n_rays)


def beam_wall_distances(readings, a, b, n_rays: int = 13) -> np.ndarray:
    """Distance (m) along each ray of each reading's swept beam (9.4.1) to each wall
    ``a, b`` (M, 2): ``(N * n_rays, M)``, ``inf`` where a ray misses."""
    o = np.repeat(readings.sensor[:, :2], n_rays, axis=0)
    u = geometry.unit(_beam_rays(readings, n_rays).reshape(-1))
    return geometry.ray_segment_distance(o, u, a, b)


def free_reach(readings, features, ge, gt, n_rays: int = 13, *, ray_t=None) -> np.ndarray:
    """How far (m) each reading's beam is swept free (9.4.1): the distance to the nearest
    feature in the beam that produces the reading with probability above ``p_min``; the
    maximum range for a no-echo reading that no feature in the beam explains; 0 for an
    echo that none explains. ``ray_t`` may pass :func:`beam_wall_distances` of the
    features' walls."""
    params, model = readings.params, readings.model
    n = len(readings)
    out = np.where(readings.censored, model.max_range, 0.0)
    if n == 0 or len(features) == 0:
        return out
    prob = np.where(readings.censored[:, None], ge, ge - gt)
    explains = prob > params.p_min
    dist = np.full((n, len(features)), np.inf)
    s = readings.sensor
    iw = [i for i, f in enumerate(features) if f["kind"] == "wall"]
    ie = [i for i, f in enumerate(features) if f["kind"] == "edge"]
    if iw:
        a = np.array([features[i]["a"] for i in iw], float)
        b = np.array([features[i]["b"] for i in iw], float)
        t = beam_wall_distances(readings, a, b, n_rays) if ray_t is None else ray_t
        dist[:, iw] = t.reshape(n, n_rays, len(iw)).min(axis=1)
    if ie:
        pts = np.array([features[i]["position"] for i in ie], float)
        v = pts[None] - s[:, None, :2]
        dd = np.hypot(v[..., 0], v[..., 1])
        inside = np.abs(geometry.wrap_angle(np.arctan2(v[..., 1], v[..., 0])
                                            - s[:, 2:3])) <= params.beam_half_width
        dist[:, ie] = np.where(inside, dd, np.inf)
    cand = np.where(explains, dist, np.inf).min(axis=1)
    found = np.isfinite(cand)
    return np.where(found, np.minimum(cand, model.max_range), out)


def beam_free_cells(readings, reach, a, b, origin, res: float, shape, half_width: float,
                    n_rays: int = 13, *, ray_t=None) -> np.ndarray:
    """Flat indices of the grid cells swept by each reading's beam up to ``reach`` (N,),
    each ray stopping at the first wall of ``a, b`` it meets (``ray_t``: their
    :func:`beam_wall_distances`, if already computed with this ``half_width``)."""
    n = len(readings)
    if n == 0:
        return np.zeros(0, np.int64)
    s = readings.sensor
    off = np.linspace(-half_width, half_width, n_rays)
    ang = (s[:, 2:3] + off[None, :]).reshape(-1)
    o = np.repeat(s[:, :2], n_rays, axis=0)
    length = np.repeat(np.asarray(reach, float), n_rays)
    u = geometry.unit(ang)
    if len(a):
        t = geometry.ray_segment_distance(o, u, a, b) if ray_t is None else ray_t
        length = np.minimum(length, t.min(axis=1))
    step = res / 2
    cnt = np.floor(np.maximum(length, 0.0) / step).astype(np.int64) + (length > 0)
    if KERNELS:
        mask = kern.beam_cells(_f64(o), _f64(u), _f64(length), _i64(cnt), float(step),
                               _f64(origin), float(res), int(shape[0]), int(shape[1]))
        return np.flatnonzero(mask)
    rows, k = _ragged(np.zeros(len(o), np.int64), cnt)
    dist = np.minimum(k * step, length[rows] - 1e-6)
    p = o[rows] + dist[:, None] * u[rows]
    j = np.floor((p[:, 0] - origin[0]) / res).astype(np.int64)
    i = np.floor((p[:, 1] - origin[1]) / res).astype(np.int64)
    ok = (i >= 0) & (i < shape[0]) & (j >= 0) & (j < shape[1])
    return np.unique(i[ok] * shape[1] + j[ok])
