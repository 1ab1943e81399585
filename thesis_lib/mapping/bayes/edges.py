"""9.3.3, edge features: the exhaustive search on a 10 cm grid and its refinement.

Every grid point gets the mean-field gain (equation 9.6 less its feature-free value,
:func:`~thesis_lib.mapping.bayes.search.gain_terms`) summed over the (reading, point) pairs
within reach, enumerated per reading from its beam's sector; every grid local maximum is
refined by a batched Nelder-Mead (figures 9.4-9.6).

The hot loops run as the kernels ``edge_grid``, ``edge_search_pairs``, ``edge_point_gains``
and ``nelder_mead`` of :mod:`~thesis_lib.mapping.bayes.search_kernels`; the numpy versions
here are the reference (``BayesParams(compiled=False)``).

Positions in metres, angles in radians; ``readings`` a
:class:`~thesis_lib.mapping.bayes.readings.Readings`.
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
    ragged,
)
from thesis_lib.sonar.model import sharp_edge

_HALF_PI = np.pi / 2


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
    return gain_terms(readings, ridx, p, mu, sigma)


def edge_gains(readings, points, chunk: int = 400_000) -> np.ndarray:
    """Mean-field gain of an edge at each point: equation 9.6 less its feature-free value.

    The sum over the readings within reach (kernel ``search_kernels.edge_point_gains``).

    Parameters
    ----------
    readings : Readings
        The readings.
    points : array_like (M, 2)
        Edge positions (m).
    chunk : int
        Pairs evaluated at a time by the numpy reference (memory, not results).

    Returns
    -------
    numpy.ndarray (M,)
        The gains (natural log).
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    n = len(readings)
    if n == 0 or len(pts) == 0:
        return np.zeros(len(pts))
    if not readings.params.compiled:
        return _edge_gains_reference(readings, pts, chunk)
    rd, c, table = kernel_inputs(readings)
    m = len(pts)
    return kern.edge_point_gains(rd, c, table, f64(pts[:, 0]), f64(pts[:, 1]),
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
    """The exhaustive edge search of 9.3.3: gains on the grid of multiples of ``edge_grid``.

    Parameters
    ----------
    readings : Readings
        The readings.

    Returns
    -------
    gain : numpy.ndarray (ny, nx)
        The gain (natural log) of an edge at each grid point; point (i, j) is at
        ``origin + (j, i) * edge_grid``.
    origin : numpy.ndarray (2,)
        The position of point (0, 0) (m).
    """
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
    if readings.params.compiled:
        rd, c, tab = kernel_inputs(readings)
        grid = kern.edge_grid(rd, c, tab, i64(ilo), i64(ihi), i64(gmin), int(nx), int(ny),
                              f64(radius), float(g))
        return grid.reshape(ny, nx), gmin * g
    cx = ihi[:, 0] - ilo[:, 0] + 1
    cy = ihi[:, 1] - ilo[:, 1] + 1
    rows, flat = ragged(np.zeros(len(readings), np.int64), cx * cy)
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


def find_edges(readings):
    """Plausible edges (9.3.3): every grid local maximum refined by Nelder-Mead.

    The simplex uses ``nm_ftol`` and ``nm_max_iter`` (fractional tolerance 0.05, at most 50
    iterations); searches that do not converge, or wander farther than ``nm_max_move``, are
    abandoned; a refined edge is kept if its gain exceeds ``min_gain``.

    Parameters
    ----------
    readings : Readings
        The readings.

    Returns
    -------
    list of (numpy.ndarray (2,), float)
        ``(position (m), gain)`` of each plausible edge.
    """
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
    if params.compiled:
        rd, c, table = kernel_inputs(readings)
        counts, ridx = kern.edge_search_pairs(rd, c, table, f64(starts[:, 0]),
                                              f64(starts[:, 1]), float(rho))
    else:
        sidx = np.repeat(np.arange(len(starts)), n)
        ridx = np.tile(np.arange(n), len(starts))
        ok = _edge_pairs_relevant(readings, ridx, starts[sidx, 0], starts[sidx, 1], slack=rho)
        sidx, ridx = sidx[ok], ridx[ok]
        counts = np.bincount(sidx, minlength=len(starts))
    offsets = np.cumsum(counts) - counts

    def objective(x, which):  # the reference (kernel: search_kernels._objective)
        rows, flat = ragged(offsets[which], counts[which])
        r = ridx[flat]
        g = _edge_gain_pairs(readings, r, x[rows, 0], x[rows, 1])
        return -np.bincount(rows, weights=g, minlength=len(which))

    steps = np.array([params.nm_edge_step] * 2)
    if readings.params.compiled:
        rd, c, _ = kernel_inputs(readings)
        x, f, conv = kern.nelder_mead(kern.EDGE, f64(starts), f64(steps),
                                      float(params.nm_ftol), int(params.nm_max_iter), rd, c,
                                      i64(offsets), i64(counts), i64(ridx), False)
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
