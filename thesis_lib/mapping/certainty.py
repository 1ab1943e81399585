"""The certainty-grid baselines of section 7.4: Lim and Cho (1992), and Elfes / Moravec.

Both are world-aligned 10 cm grids of occupancy probabilities, updated reading by reading
under the independence assumption the thesis criticises (7.2, 4.4.1), and thresholded
for output as in 7.4: below 0.3 free, above 0.7 occupied, else unknown (free cells within
one ARNE width of an occupied cell are dangerous, 4.5.4, so map quality is comparable).

**Elfes / Moravec** (:func:`elfes_update`). The classic sonar certainty grid: the sensor
profiles of Moravec and Elfes (1985) and Elfes (1987) fused with Bayes' rule in log-odds
form (Moravec 1988). For a reading of range r along beam axis beta, a cell at distance d
and angle dphi off the axis, inside the beam (``|dphi| < omega``, omega = 15 degrees):

- empty region ``d < r - eps``: ``E = (1 - (d / (r - eps))^2) * (1 - (dphi / omega)^2)``,
  ``P(occupied | reading) = 0.5 - (0.5 - p_empty) * E``;
- occupied arc ``|d - r| <= eps``: ``O = (1 - ((d - r) / eps)^2) * (1 - (dphi / omega)^2)``,
  ``P(occupied | reading) = 0.5 + (p_occupied - 0.5) * O``;

and each cell's log-odds gains ``logit P``. A no-echo reading clears its beam out to the
sensor's maximum range 2.53 m. We leave out the 1985 paper's normalisation of the arc
over its cells and its separate empty/occupied arrays (Elfes 1987's -1..1 numbers): the
Bayesian form is the one the thesis's 4.4.1 credits to Moravec (1988).

**Lim and Cho (1992)** (:func:`limcho_update`). Each cell also holds orientation
probabilities ``q_k`` (K = 16 orientations over 180 degrees) for a wall passing through it,
and the sensor model is specular: a cell returns a direct echo to the sensor only if its
wall is normal to the ray from the sensor to the cell, i.e. has orientation bin
``n = bin(bearing + 90 degrees)``. Each reading's evidence is weighted by its range
confidence factor ``rho = F_RCF(r)`` (7.3.4, errata), long readings being more likely
specular multipath. Lim and Cho's paper is not available to us; from the thesis's
description (7.1, 7.4) we reconstruct the update as:

- orientation (Bayes), on the occupied arc: ``q_k <- q_k * l_k / sum_j q_j l_j`` with
  ``l_k = C + rho * O * [k = n]``: C (= 0.001, 7.4) is the chance of a direct echo from a
  wall not normal to the ray;
- occupancy, with the Elfes profiles above, weighted by ``rho`` and by ``h = min(1, K q_n)``,
  the chance that an occupied cell would have echoed back along this ray, relative to a
  cell of unknown orientation: ``logit(0.5 + (p_occupied - 0.5) rho O h)`` on the arc and
  ``logit(0.5 - (0.5 - p_empty) rho E h)`` in the empty region. So a beam that passes
  obliquely through a cell holding a wall of known orientation does not clear it: the
  specular wall survives the oblique beams that erase it from the Elfes grid.

Occupied Lim and Cho cells are output as one-cell wall segments along their most
probable orientation (7.4). All readings of one scan share the sensor's position, so a
scan's updates are applied together (log-odds add; orientation likelihoods multiply).

Speed (issue 21): each reading is evaluated only on the cells of its beam (found by
bearing in the scan's window, :func:`_beam_pairs`), since every other cell gets exactly
``logit(0.5) = 0`` and a likelihood factor of exactly 1; the sums over the readings keep
their order, so the grids are bit for bit those of evaluating every (reading, cell) pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.special import expit, logit

from thesis_lib import geometry
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, Grid
from thesis_lib.mapping.mapfile import SonarMap, wall


@dataclass(frozen=True)
class ElfesParams:
    """Constants of the Elfes / Moravec certainty grid."""

    resolution: float = 0.1  # m, the grid (as the other mappers, 4.5.4)
    beam_half_width: float = float(np.radians(15.0))  # omega, rad (7.3.4)
    max_range: float = 2.53  # m, no echo (4.5.1)
    arc_half_width: float = 0.1  # m, eps, half-depth of the occupied arc: our choice
    p_empty: float = 0.3  # strongest evidence of an empty cell: our choice
    p_occupied: float = 0.7  # strongest evidence of an occupied cell: our choice
    no_echo_free: bool = True  # a no-echo reading clears its beam to max_range: our choice
    free_below: float = 0.3  # occupancy below this is free (7.4)
    occupied_above: float = 0.7  # occupancy above this is occupied (7.4)
    danger: float = 0.25  # m, one ARNE width (4.5.4)


@dataclass(frozen=True)
class LimChoParams(ElfesParams):
    """Constants of Lim and Cho's grid: the Elfes ones, and the specular model's."""

    orientations: int = 16  # orientation bins over 180 degrees: our choice (as 7.3.2)
    c: float = 0.001  # C, unspecified by Lim and Cho; the thesis's value (7.4)
    range_weight: float = 1.1  # of the RCF (7.3.4, Lim and Cho 1992)
    rcf_exponent: float = 0.8  # k of the RCF (7.3.4, Lim and Cho 1992)
    q_floor: float = 1e-12  # orientation probabilities kept above this (no underflow to 0)


def range_confidence_factor(r, max_range: float, range_weight: float, k: float):
    """F_RCF = (1 - r / (max_range * range_weight)) ** k (7.3.4; Lim and Cho 1992).

    ``r`` is the returned range (m). Ranges beyond ``max_range * range_weight`` give 0.

    Parameters
    ----------
    r : float or array_like
        Ranges (m).
    max_range : float
        The sensor's maximum range (m).
    range_weight : float
        Lim and Cho's weight on it.
    k : float
        The exponent.

    Returns
    -------
    ndarray
        In [0, 1], shape of ``r``.

    Examples
    --------
    >>> round(float(range_confidence_factor(1.0, 2.53, 1.1, 0.8)), 4)
    0.7003
    """
    base = 1.0 - np.asarray(r, dtype=float) / (max_range * range_weight)
    return np.maximum(base, 0.0) ** k


def beam_profiles(d, dphi, r, echo, params: ElfesParams):
    """The Elfes / Moravec empty and occupied profiles E and O (Moravec and Elfes 1985).

    Parameters
    ----------
    d, dphi : ndarray, shape (R, M)
        Distance (m) and angle off the beam axis (rad) of M cells for R readings.
    r : ndarray, shape (R, 1)
        Ranges (m); where ``echo`` is False the beam is cleared to ``max_range``.
    echo : ndarray of bool, shape (R, 1)
    params : ElfesParams
        ``beam_half_width`` (rad), ``arc_half_width`` (m), ``max_range`` (m),
        ``no_echo_free``.

    Returns
    -------
    E, O : ndarray, shape (R, M)
        In [0, 1].
    """
    p = params
    eps = p.arc_half_width
    ang = np.clip(1.0 - (dphi / p.beam_half_width) ** 2, 0.0, None)
    reach = np.where(echo, r - eps, p.max_range if p.no_echo_free else 0.0)
    reach = np.maximum(reach, 1e-9)
    e = np.where(d < reach, 1.0 - (d / reach) ** 2, 0.0) * ang
    o = np.where(echo & (np.abs(d - r) <= eps), 1.0 - ((d - r) / eps) ** 2, 0.0) * ang
    return e, o


def normal_bin(bearing, orientations: int):
    """Orientation bin of a wall normal to rays of ``bearing`` (rad): nearest ``k pi / K``.

    Parameters
    ----------
    bearing : array_like
        Ray directions (rad, map frame).
    orientations : int
        Number of bins ``K`` over pi.

    Returns
    -------
    ndarray of int, shape of ``bearing``
        In [0, K).
    """
    o = (np.asarray(bearing, dtype=float) + np.pi / 2) % np.pi
    return np.rint(o / (np.pi / orientations)).astype(int) % orientations


class _Window:
    """The grid cells a scan can reach: flat indices, distances and bearings from the sensor."""

    def __init__(self, grid: Grid, position, reach: float):
        res = grid.resolution
        rows, cols = grid.shape
        lo = np.floor((np.asarray(position) - reach - grid.origin) / res).astype(int)
        hi = np.ceil((np.asarray(position) + reach - grid.origin) / res).astype(int)
        j = np.arange(max(lo[0], 0), min(hi[0] + 1, cols))
        i = np.arange(max(lo[1], 0), min(hi[1] + 1, rows))
        jj, ii = np.meshgrid(j, i)
        self.flat = (ii * cols + jj).ravel()
        x = grid.origin[0] + (jj.ravel() + 0.5) * res - position[0]
        y = grid.origin[1] + (ii.ravel() + 0.5) * res - position[1]
        self.dist = np.hypot(x, y)
        self.bearing = np.arctan2(y, x)


_MARGIN = 1e-6  # rad and m: candidate cells are chosen this much wider than the beam


def _beam_pairs(win: _Window, heading: float, angles, ranges, p: ElfesParams):
    """The (reading, window cell) pairs a scan can give evidence to, reading by reading.

    Every other pair has ``E = O = 0`` exactly (outside the beam's half-width, or beyond
    both the empty region and the occupied arc), so it adds exactly ``logit(0.5) = 0`` to
    the log-odds and a factor 1 to the orientation likelihoods: leaving it out changes no
    bit of the sums, which still run over the readings in order (``np.bincount``).

    Returns ``(k, cell, d, dphi, r, echo, ranges)``: reading index, window cell index, and
    the quantities :func:`beam_profiles` takes, one entry per pair (readings in order);
    and each reading's range (m, ``max_range`` for no echo).
    """
    a = np.asarray(angles, dtype=float).ravel()
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < p.max_range - 1e-9)
    rr = np.where(echo, r, p.max_range)
    beam = heading + a  # as _scan_geometry: bearing - (heading + a)
    eps = p.arc_half_width
    reach = np.maximum(np.where(echo, rr - eps, p.max_range if p.no_echo_free else 0.0), 1e-9)
    limit = np.maximum(reach, np.where(echo, rr + eps, 0.0)) + _MARGIN
    order = np.argsort(win.bearing, kind="stable")
    sb = win.bearing[order]
    half = p.beam_half_width + _MARGIN
    parts = []
    for k in range(len(a)):
        idx = geometry.within_bearing(order, sb, beam[k], half)
        idx = idx[win.dist[idx] <= limit[k]]
        parts.append(idx)
    counts = np.array([len(x) for x in parts])
    cell = np.concatenate(parts) if parts else np.zeros(0, dtype=int)
    k = np.repeat(np.arange(len(a)), counts)
    dphi = geometry.wrap_angle(win.bearing[cell] - beam[k])
    return k, cell, win.dist[cell], dphi, rr[k], echo[k], rr


def elfes_update(logodds, grid: Grid, pose, angles, ranges,
                 params: ElfesParams | None = None) -> None:
    """Fold one scan at ``pose`` into the Elfes / Moravec log-odds grid (in place).

    ``logodds`` is a flat array over ``grid``'s cells (row-major); see the module notes.
    Only the (reading, cell) pairs inside a beam are evaluated (:func:`_beam_pairs`); the
    result is bit for bit that of evaluating every pair of the window.

    Parameters
    ----------
    logodds : ndarray, shape (rows * cols,)
        Changed in place.
    grid : Grid
        The geometry of the cells (map frame).
    pose : array_like, shape (3,)
        The robot's pose ``[x, y, heading]`` (m, rad, map frame).
    angles : array_like, shape (B,)
        Sensor bearings (rad, robot frame).
    ranges : array_like, shape (B,)
        Readings (m; NaN or at least ``max_range``: no echo).
    params : ElfesParams, optional
    """
    p = params or ElfesParams()
    pose = np.asarray(pose, dtype=float)
    win = _Window(grid, pose[:2], p.max_range + p.arc_half_width + grid.resolution)
    _, cell, d, dphi, r, echo, _ = _beam_pairs(win, float(pose[2]), angles, ranges, p)
    e, o = beam_profiles(d, dphi, r, echo, p)
    v = logit(0.5 - (0.5 - p.p_empty) * e) + logit(0.5 + (p.p_occupied - 0.5) * o)
    logodds[win.flat] += np.bincount(cell, weights=v, minlength=len(win.flat))


def limcho_update(logodds, orient, grid: Grid, pose, angles, ranges,
                  params: LimChoParams | None = None) -> None:
    """Fold one scan at ``pose`` into Lim and Cho's grid (in place; module notes).

    ``logodds`` is flat over ``grid``'s cells; ``orient`` is ``(K, cells)``, each column a
    cell's orientation probabilities. As :func:`elfes_update`, only pairs inside a beam
    are evaluated, bit for bit as if every pair were.

    Parameters
    ----------
    logodds : ndarray, shape (rows * cols,)
        Changed in place.
    orient : ndarray, shape (K, rows * cols)
        Changed in place.
    grid : Grid
        The geometry of the cells (map frame).
    pose : array_like, shape (3,)
        The robot's pose ``[x, y, heading]`` (m, rad, map frame).
    angles : array_like, shape (B,)
        Sensor bearings (rad, robot frame).
    ranges : array_like, shape (B,)
        Readings (m; NaN or at least ``max_range``: no echo).
    params : LimChoParams, optional
    """
    p = params or LimChoParams()
    pose = np.asarray(pose, dtype=float)
    win = _Window(grid, pose[:2], p.max_range + p.arc_half_width + grid.resolution)
    k, cell, d, dphi, r, echo, rr = _beam_pairs(win, float(pose[2]), angles, ranges, p)
    e, o = beam_profiles(d, dphi, r, echo, p)
    rho_k = range_confidence_factor(rr, p.max_range, p.range_weight, p.rcf_exponent)[k]
    n = normal_bin(win.bearing, p.orientations)  # one bin per cell: one sensor position
    cols = np.arange(len(n))
    # orientation: bin n's likelihood C + rho O against C for every other bin; the
    # product over readings runs in reading order (np.multiply.at), factors of 1 left out
    arc = o > 0
    gain = np.ones(len(n))
    np.multiply.at(gain, cell[arc], 1.0 + rho_k[arc] * o[arc] / p.c)
    q = orient[:, win.flat]
    q[n, cols] *= gain
    q /= q.sum(axis=0, keepdims=True)
    np.maximum(q, p.q_floor, out=q)
    q /= q.sum(axis=0, keepdims=True)
    orient[:, win.flat] = q
    h = np.minimum(1.0, p.orientations * q[n, cols])[cell]
    v = (logit(0.5 - (0.5 - p.p_empty) * rho_k * e * h)
         + logit(0.5 + (p.p_occupied - 0.5) * rho_k * o * h))
    logodds[win.flat] += np.bincount(cell, weights=v, minlength=len(win.flat))


# ---- output -------------------------------------------------------------------------------
def marks_grid(origin, resolution: float, occupied, free, danger: float,
               crop: bool = True) -> Grid:
    """A free-space map from boolean occupied and free cell arrays (4.5.4).

    Free cells whose centre is within ``danger`` (m) of an occupied cell's centre are
    dangerous; with ``crop`` the grid is cut to the known cells plus one cell (the origin
    stays on the ``resolution`` lattice).

    Parameters
    ----------
    origin : array_like, shape (2,)
        Lower-left corner of the arrays' cell (0, 0) (m).
    resolution : float
        Cell size (m).
    occupied, free : array_like of bool, shape (rows, cols)
    danger : float
        Distance from an occupied cell within which free cells are dangerous (m).
    crop : bool

    Returns
    -------
    Grid
        Empty (shape (0, 0)) when ``crop`` finds no known cell.
    """
    occupied = np.asarray(occupied, dtype=bool)
    free = np.asarray(free, dtype=bool) & ~occupied
    marks = np.zeros(occupied.shape, dtype=np.uint8)
    marks[free] = FREE
    if occupied.any() and free.any():
        dist = ndimage.distance_transform_edt(~occupied, sampling=resolution)
        marks[free & (dist < danger)] = DANGEROUS
    marks[occupied] = OCCUPIED
    origin = np.asarray(origin, dtype=float)
    if crop:
        known = np.argwhere(marks > 0)
        if len(known) == 0:
            return Grid.empty(origin, (0, 0), resolution)
        lo = np.maximum(known.min(axis=0) - 1, 0)
        hi = np.minimum(known.max(axis=0) + 2, marks.shape)
        marks = marks[lo[0]:hi[0], lo[1]:hi[1]]
        origin = np.round(origin + lo[::-1] * resolution, 10)
    return Grid(origin, resolution, marks)


def _grid_for(poses, params: ElfesParams) -> Grid:
    """The grid round every position of ``poses`` ``(N, 3)``, as far as a beam reaches."""
    pos = np.asarray(poses, dtype=float)[:, :2].reshape(-1, 2)
    reach = params.max_range + params.arc_half_width
    return Grid.covering(pos.min(axis=0) - reach, pos.max(axis=0) + reach,
                         params.resolution, margin=params.resolution)


def occupancy(logodds) -> np.ndarray:
    """Occupancy probabilities from log-odds.

    Parameters
    ----------
    logodds : array_like

    Returns
    -------
    ndarray
        ``expit(logodds)``, in [0, 1].
    """
    return expit(np.asarray(logodds, dtype=float))


def _params_for(method: str, params: ElfesParams | None) -> ElfesParams:
    if method not in ("limcho", "elfes"):
        raise ValueError(f"unknown certainty-grid method {method!r} (limcho or elfes)")
    if params is None:
        params = LimChoParams() if method == "limcho" else ElfesParams()
    if method == "limcho" and not isinstance(params, LimChoParams):
        raise ValueError("limcho needs LimChoParams")
    return params


class CertaintyMapper:
    """Lim and Cho's or the Elfes / Moravec grid fed scan by scan (7.4).

    The grid covers every pose of ``poses`` ``(N, 3)`` (a run's, given from the start) on
    the 10 cm lattice :func:`build_map` uses, and reaches as far round each pose, so
    :meth:`to_map` after the first n scans of a run is the map ``build_map(scans[:n])``
    makes (the cells beyond the first n poses' reach hold log-odds 0 and are unknown).

    Parameters
    ----------
    method : str
        ``limcho`` or ``elfes``.
    poses : array_like, shape (N, 3)
        Every pose of the run (m, rad, map frame).
    params : ElfesParams or LimChoParams, optional
        Default: the method's.

    Raises
    ------
    ValueError
        If ``method`` is unknown, or ``limcho`` is given params that are not
        :class:`LimChoParams`.
    """

    def __init__(self, method: str, poses, params: ElfesParams | None = None):
        self.method = method
        self.params = _params_for(method, params)
        p = self.params
        self.grid = _grid_for(poses, p)
        self.logodds = np.zeros(self.grid.marks.size)
        self.orient = (np.full((p.orientations, self.grid.marks.size), 1.0 / p.orientations)
                       if method == "limcho" else None)
        self.scans = 0

    def add_scan(self, pose, angles, ranges) -> None:
        """Fold one scan, taken at ``pose`` (m, rad), into the grid (7.4).

        Parameters
        ----------
        pose : array_like, shape (3,)
            The robot's pose ``[x, y, heading]`` (m, rad, map frame).
        angles : array_like, shape (B,)
            Sensor bearings (rad, robot frame).
        ranges : array_like, shape (B,)
            Readings (m; NaN or at least ``max_range``: no echo).
        """
        if self.orient is not None:
            limcho_update(self.logodds, self.orient, self.grid, pose, angles, ranges,
                          self.params)
        else:
            elfes_update(self.logodds, self.grid, pose, angles, ranges, self.params)
        self.scans += 1

    def to_map(self) -> SonarMap:
        """The thresholded map of 7.4: occupied above ``occupied_above``, free below
        ``free_below``; Lim and Cho's occupied cells as one-cell wall segments along their
        most probable orientation.

        Returns
        -------
        SonarMap
        """
        p = self.params
        prob = occupancy(self.logodds).reshape(self.grid.shape)
        occupied = prob > p.occupied_above
        free = prob < p.free_below
        features = []
        if self.orient is not None:
            cells = np.flatnonzero(occupied.ravel())
            theta = np.argmax(self.orient[:, cells], axis=0) * (np.pi / p.orientations)
            centres = self.grid.centres()[cells]
            half = 0.5 * p.resolution * geometry.unit(theta)
            features = [wall(a, b, "unknown")
                        for a, b in zip(centres - half, centres + half, strict=True)]
        g = marks_grid(self.grid.origin, p.resolution, occupied, free, p.danger)
        return SonarMap(self.method, self.scans, features, g)


def build_map(scans, model=None, method: str = "limcho",
              params: ElfesParams | None = None) -> SonarMap:
    """A certainty-grid map from a list of :class:`~thesis_lib.trace.Scan` (7.4).

    ``method`` is ``"limcho"`` (Lim and Cho 1992) or ``"elfes"`` (Elfes 1987, Moravec
    1988). Each scan is placed at its ``best_pose``. ``model`` (a chapter 8 sensor model)
    is accepted for the common interface and not used.

    Parameters
    ----------
    scans : list of Scan
    model : SensorModel, optional
        Not used.
    method : str
        ``limcho`` or ``elfes``.
    params : ElfesParams or LimChoParams, optional

    Returns
    -------
    SonarMap

    Raises
    ------
    ValueError
        If ``method`` is unknown or ``params`` does not fit it.
    """
    params = _params_for(method, params)
    if not scans:
        return SonarMap(method, 0, [], Grid.empty([0.0, 0.0], (0, 0), params.resolution))
    mapper = CertaintyMapper(method, [sc.best_pose for sc in scans], params)
    for sc in scans:
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
    return mapper.to_map()


__all__ = ["ElfesParams", "LimChoParams", "range_confidence_factor", "beam_profiles",
           "normal_bin", "elfes_update", "limcho_update", "marks_grid", "occupancy",
           "CertaintyMapper", "build_map"]
