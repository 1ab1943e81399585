"""9.4.1: the free-space map drawn from a feature map, for Lee and Recce's quality.

Cells a feature lies in are occupied; each filtered reading's beam is swept free up to the
nearest feature that produces the reading with probability above ``p_min``; free cells
within one robot width of a feature are dangerous; the robot's path is free.

The beams and the dangerous band run as the kernels ``swept_free``, ``beam_cells`` and
``mark_dangerous`` of :mod:`~thesis_lib.mapping.bayes.map_kernels`; the numpy versions here
(:func:`beam_wall_distances`, :func:`free_reach`, :func:`beam_free_cells`) are the reference
(``BayesParams(compiled=False)``). Metres, radians.
"""

from __future__ import annotations

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.bayes import map_kernels as mk
from thesis_lib.mapping.bayes.echoes import (
    feature_arrays,
    feature_bin_probabilities,
    kernel_features,
    kernel_readings,
)
from thesis_lib.mapping.bayes.readings import Readings
from thesis_lib.mapping.bayes.search import f64, i64, ragged
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, UNKNOWN, Grid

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
    dangerous, and the cells of the robot's path are free. The beams and the dangerous band
    run as the kernels ``map_kernels.swept_free`` and ``mark_dangerous`` unless
    ``readings.params.compiled`` is False.

    Parameters
    ----------
    readings : Readings
        The filtered readings.
    features : list of dict
        The map (positions in m).
    path : array_like (K, 2)
        The sequence of robot positions (m).
    ge, gt : numpy.ndarray (N, len(features)), optional
        The cached bin probabilities of ``features`` (computed if not given).
    bounds : tuple of array_like (2,), optional
        ``(lo, hi)``: the box the grid covers (m).

    Returns
    -------
    Grid
        The free-space grid (cells of ``free_grid`` m): unknown, free, dangerous, occupied.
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
        if readings.params.compiled:
            _sweep_free_kernel(readings, features, ge, gt, grid)
        else:
            ray_t = (beam_wall_distances(readings, a, b, FREE_RAYS) if len(a)
                     else None)
            reach = free_reach(readings, features, ge, gt, FREE_RAYS, ray_t=ray_t)
            cells = beam_free_cells(readings, reach, a, b, grid.origin, res,
                                           grid.shape, params.beam_half_width, FREE_RAYS,
                                           ray_t=ray_t)
            free = np.zeros(grid.shape, dtype=bool)
            free.ravel()[cells] = True
            marks[free] = FREE
    # dangerous: within one robot width of a feature
    if readings.params.compiled:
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
    ``map_kernels.swept_free``: what ``freespace.beam_wall_distances``,
    ``free_reach`` and ``beam_free_cells`` do, in one pass over the readings."""
    params = readings.params
    rd, c = kernel_readings(readings)
    off = np.linspace(-params.beam_half_width, params.beam_half_width, FREE_RAYS)
    u = geometry.unit((readings.sensor[:, 2:3] + off[None, :]).reshape(-1))
    prob = np.where(readings.censored[:, None], ge, ge - gt)
    kind, index, a, b, _, pts, vp, angles = kernel_features(readings, features)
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


def _beam_rays(readings, n_rays: int):
    half = readings.params.beam_half_width
    off = np.linspace(-half, half, n_rays)
    ang = readings.sensor[:, 2:3] + off[None, :]
    return ang  # (N, n_rays)


def beam_wall_distances(readings, a, b, n_rays: int = FREE_RAYS) -> np.ndarray:
    """Distance along each ray of each reading's swept beam (9.4.1) to each wall.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad).
    a, b : array_like (M, 2)
        The walls' endpoints (m).
    n_rays : int
        Rays per beam, across ``+-beam_half_width`` (rad).

    Returns
    -------
    numpy.ndarray (N * n_rays, M)
        Distances (m), ``inf`` where a ray misses.
    """
    o = np.repeat(readings.sensor[:, :2], n_rays, axis=0)
    u = geometry.unit(_beam_rays(readings, n_rays).reshape(-1))
    return geometry.ray_segment_distance(o, u, a, b)


def free_reach(readings, features, ge, gt, n_rays: int = FREE_RAYS, *, ray_t=None) -> np.ndarray:
    """How far each reading's beam is swept free (9.4.1).

    The distance to the nearest feature in the beam that produces the reading with
    probability above ``p_min``; the maximum range for a no-echo reading that no feature in
    the beam explains; 0 for an echo that none explains.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad).
    features : list of dict
        The map (positions in m).
    ge, gt : numpy.ndarray (N, K)
        The features' bin probabilities for the readings.
    n_rays : int
        Rays per beam.
    ray_t : numpy.ndarray, optional
        :func:`beam_wall_distances` of the features' walls, if already computed.

    Returns
    -------
    numpy.ndarray (N,)
        The reach of each beam (m).
    """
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
                    n_rays: int = FREE_RAYS, *, ray_t=None) -> np.ndarray:
    """Flat indices of the grid cells swept by each reading's beam up to its reach (9.4.1).

    Each ray stops at the first wall of ``a, b`` it meets.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad).
    reach : array_like (N,)
        How far each beam is swept (m; :func:`free_reach`).
    a, b : array_like (M, 2)
        The walls' endpoints (m).
    origin : array_like (2,)
        The grid's lower-left corner (m).
    res : float
        The cell size (m).
    shape : tuple of int
        The grid's ``(ny, nx)``.
    half_width : float
        The beam's half-width (rad).
    n_rays : int
        Rays per beam.
    ray_t : numpy.ndarray, optional
        Their :func:`beam_wall_distances`, if already computed with this ``half_width``.

    Returns
    -------
    numpy.ndarray of int64
        Flat (``ny * nx``) indices of the swept cells, sorted and unique.
    """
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
    if readings.params.compiled:
        mask = mk.beam_cells(f64(o), f64(u), f64(length), i64(cnt), float(step),
                               f64(origin), float(res), int(shape[0]), int(shape[1]))
        return np.flatnonzero(mask)
    rows, k = ragged(np.zeros(len(o), np.int64), cnt)
    dist = np.minimum(k * step, length[rows] - 1e-6)
    p = o[rows] + dist[:, None] * u[rows]
    j = np.floor((p[:, 0] - origin[0]) / res).astype(np.int64)
    i = np.floor((p[:, 1] - origin[1]) / res).astype(np.int64)
    ok = (i >= 0) & (i < shape[0]) & (j >= 0) & (j < shape[1])
    return np.unique(i[ok] * shape[1] + j[ok])
