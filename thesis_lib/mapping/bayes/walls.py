"""9.3.3, wall features: the Hough search (figure 9.7) and the best sub-line (figures 9.8, 9.9).

Per infinite line ``(r_h, theta_h)`` the readings within reach are enumerated per
``(theta_h, reading)`` as an interval of ``r_h``; each gives a gain and the interval
``[L, R]`` of the line its figure 9.3 beam meets; the best finite sub-line follows from the
step functions ``f(l)``, ``g(l)`` (figures 9.8, 9.9), its ends placed only at the beams of
readings the wall *produces* (its own ``P(X_0 = r) > p_min``, as 9.4.1 judges it): a
reading it does not produce is figure 9.2's case C and, though the Gaussian's tail leaves
it a rounding-size positive gain, supports no length of wall (9.3.3: "as short as
possible"). Every grid local maximum is refined by Nelder-Mead over the infinite line.

The hot loops run as the kernels ``wall_grid``, ``wall_line_gains``, ``wall_line_ends``
and ``nelder_mead`` of :mod:`~thesis_lib.mapping.bayes.search_kernels`; the numpy
versions here are the reference (``BayesParams(compiled=False)``).

All positions in metres, angles in radians; Hough coordinates are about the world origin:
the line ``{p : p . n = r_h}`` with ``n = (cos theta_h, sin theta_h)``, ``r_h >= 0``, and
``l`` measured along ``t = (-sin theta_h, cos theta_h)`` from the foot ``r_h n``.
``readings`` is a :class:`~thesis_lib.mapping.bayes.readings.Readings`.
"""

from __future__ import annotations

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.bayes import bounds
from thesis_lib.mapping.bayes import search_kernels as kern
from thesis_lib.mapping.bayes.search import (
    f64,
    gain_terms,
    i64,
    kernel_inputs,
    local_maxima,
    nelder_mead_batch,
    produces,
    ragged,
)
from thesis_lib.sonar.model import return_angle, rough_wall, specular_wall

_HALF_PI = np.pi / 2


#: m: a found wall reaches this far past the beam edges that end it, so that the readings
#: placing its ends, counted in its score (``f(l2)`` includes a left end at ``l2``, 9.3.3),
#: also meet it in the map score (figure 9.3's closed beam) whatever the rounding.
END_SLACK = 1e-9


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
    """Gain, beam interval ``[L, R]`` on the line and support (:func:`produces`: the
    wall produces the reading) of each (line, reading) pair."""
    p = c["p"][sel]
    mu = c["mu0"][sel] + c["mu1"][sel] * d
    sigma = c["s0"][sel] + c["s1"][sel] * d
    gain = gain_terms(readings, ridx, p, mu, sigma)
    support = produces(readings, ridx, p, mu, sigma) & (gain > 0)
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
    span = bounds.BEAM_END_SPAN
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

    ``f(l) = sum gain[left <= l]``, ``g(l) = sum gain[right < l]``; the score of
    ``[l1, l2]`` is ``f(l2) - g(l1)``. Local maxima have ``l1`` at a step up of ``g`` (the
    right end of a reading with positive gain) and ``l2`` at a step up of ``f`` (a left end),
    ``l1 < l2``: the shortest wall with that score. Only readings the wall supports can place
    an end: a reading it does not produce leaves the score unchanged (figure 9.2 C) however
    far along the line its beam lies.

    Parameters
    ----------
    left, right : array_like (K,)
        Where each reading's figure 9.3 beam meets the line (m along it; infinite where the
        beam's edge never does).
    gain : array_like (K,)
        Each reading's change of mean-field term (natural log).
    support : array_like of bool (K,), optional
        Whether the wall produces each reading (:func:`~thesis_lib.mapping.bayes.search.produces`);
        default every reading with a positive gain.

    Returns
    -------
    tuple of float
        ``(gain, l1, l2)`` (l in m), ``(-inf, nan, nan)`` when no pair qualifies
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
    """The exhaustive wall search of 9.3.3 for one surface, on the Hough grid (figure 9.7).

    Parameters
    ----------
    readings : Readings
        The readings.
    specular : bool
        The specular wall model, else the rough one.

    Returns
    -------
    gain : numpy.ndarray (T, J)
        The best sub-line gain (natural log) of each line ``(r_h[j], theta_h[t])``.
    r_h : numpy.ndarray (J,)
        Multiples of ``r_h_step`` (m).
    theta_h : numpy.ndarray (T,)
        Multiples of ``theta_h_step`` in ``[0, 2 pi)`` (rad).
    """
    params, model = readings.params, readings.model
    n = len(readings)
    thetas = np.arange(0.0, 2 * np.pi - 1e-9, params.theta_h_step)
    dr = params.r_h_step
    xy = readings.sensor[:, :2]
    rmax = float(np.hypot(*xy.T).max()) + model.max_range + params.reach_margin
    J = int(np.floor(rmax / dr)) + 1
    T = len(thetas)
    if readings.params.compiled:
        rd, c, _ = kernel_inputs(readings)
        best = kern.wall_grid(rd, c, f64(thetas), J, float(dr), bool(specular))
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
    tri, j = ragged(jlo.astype(np.int64), cnt)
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
    (:func:`produces`), for arbitrary lines ``(B,)``: ``(line, reading, gain, left,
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
        li, flat = ragged(offsets, counts)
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
    """Best sub-line gain and endpoints of arbitrary lines (kernel ``wall_line_ends``).

    Parameters
    ----------
    readings : Readings
        The readings.
    r_h, theta_h : array_like (B,)
        Hough coordinates of the lines (m, rad).
    specular : bool
        The specular wall model, else the rough one.
    ridx_of : tuple, optional
        ``(offsets, counts, readings)``: limits each line's readings (reference version
        only).

    Returns
    -------
    gain : numpy.ndarray (B,)
        The best sub-line's gain (natural log; ``-inf`` where none qualifies).
    l1, l2 : numpy.ndarray (B,)
        Its endpoints along the line (m from the foot of the origin; NaN where none).
    """
    r_h = np.asarray(r_h, float)
    theta_h = np.asarray(theta_h, float)
    if readings.params.compiled and ridx_of is None and len(readings):
        rd, c, _ = kernel_inputs(readings)
        return kern.wall_line_ends(rd, c, f64(r_h), f64(theta_h), bool(specular))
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
    if not readings.params.compiled:
        return _wall_objective_gains_reference(readings, r_h, theta_h, specular, ridx_of)
    rd, c, _ = kernel_inputs(readings)
    offsets, counts, flat_r = ridx_of
    return kern.wall_line_gains(rd, c, f64(r_h), f64(theta_h), i64(offsets), i64(counts),
                                i64(flat_r), bool(specular))


def _wall_objective_gains_reference(readings, r_h, theta_h, specular, ridx_of):
    """The numpy reference version of :func:`_wall_objective_gains`."""
    li, _, gain, left, right, sup = _line_pairs(readings, r_h, theta_h, specular, ridx_of)
    return _grouped_best(li, left, right, gain, len(r_h), sup)


def line_endpoints(r_h, theta_h, l1, l2):
    """Wall endpoints of the sub-line ``[l1, l2]`` of a Hough line (figure 9.7).

    Parameters
    ----------
    r_h, theta_h : float
        The line (m, rad).
    l1, l2 : float
        Positions along the line (m from the foot of the origin).

    Returns
    -------
    a, b : numpy.ndarray (2,)
        The endpoints (m).
    """
    n = np.array([np.cos(theta_h), np.sin(theta_h)])
    t = np.array([-np.sin(theta_h), np.cos(theta_h)])
    return r_h * n + l1 * t, r_h * n + l2 * t


def find_walls(readings, surfaces=(False, True)):
    """Plausible walls (9.3.3), for both surfaces (or those of ``surfaces``).

    Exhaustive search over the Hough grid (``r_h`` every 10 cm, ``theta_h`` every 30
    degrees) of the best finite sub-line of each infinite line; every grid local maximum
    refined by Nelder-Mead over the infinite line (the objective is the best sub-line gain;
    ``nm_ftol``, ``nm_max_iter``); endpoints of the result by the f(l), g(l) method,
    reaching ``END_SLACK`` past them.

    Parameters
    ----------
    readings : Readings
        The readings.
    surfaces : sequence of bool
        The surfaces searched, in order: ``False`` rough, ``True`` specular.

    Returns
    -------
    list of (numpy.ndarray (2,), numpy.ndarray (2,), bool, float)
        ``(a, b, specular, gain)``: each wall's endpoints (m), surface and gain.
    """
    params = readings.params
    out = []
    if len(readings) == 0:
        return out
    for specular in surfaces:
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
        if readings.params.compiled:
            rd, c, _ = kernel_inputs(readings)
            x, f, conv = kern.nelder_mead(kern.WALL, f64(x0), f64(steps),
                                          float(params.nm_ftol), int(params.nm_max_iter), rd,
                                          c, i64(offsets), i64(counts), i64(ridx),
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
