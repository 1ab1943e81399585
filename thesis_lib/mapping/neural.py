"""The neural-network grid mapper of chapter 7 (section 7.3).

A 10 cm grid round the robot (7.3.1, 7.3.2) holds, per cell, one *free-space neuron* and
16 *line neurons* with preferred orientations 0, 11.25, ..., 168.75 degrees. All are
integrate-and-fire units without decay or bias, firing at potential 1.0 (7.3.3)::

    x_i(t+1) = x_i(t) + z_i(t) + sum_j w_ij y_j(t),    y_i = Theta(x_i - 1.0)

The feed-forward input ``z`` of every neuron is the sum over the scan's returns of its
*receptive field* evaluated at the return's *sonar reflection point* (7.3.4, figure 7.2):
:func:`line_receptive_field` and :func:`free_space_receptive_field`. The fixed recurrent
weights (7.3.5, figure 7.3) link neurons lying in each other's rectangular receptive-field
box ``2 sigma_par x 2 sigma_perp``; they are applied as one correlation per orientation
with precomputed oriented box kernels (:func:`connection_kernels`, :func:`recurrent_input`).

Execution cycle (7.3.6, :meth:`NeuralMapper.step`): a scan's feed-forward input is
integrated, neurons over threshold fire, the recurrent connections act once, and the map
is read from the firing pattern. After the robot moves, the pattern must follow it.

**The shift loses nothing** (:meth:`NeuralMapper.go_to`). The thesis says only that the
whole pattern, sub-threshold potentials included, "is shifted through the distance the
robot has moved". Resampling the array at every move (bilinear in space, interpolating
between orientation channels) blurs a wall's ridge, one cell wide, below threshold within
a few moves, so the map forgets what it has seen. We keep the grid's axes and the line
neurons' orientation channels tied to fixed bearings (those of the pose frame) and shift
the arrays only by whole cells, so that the robot stays within half a cell of the centre
cell; the sub-cell remainder of the robot's position and its heading are carried as the
robot's place in the grid (:attr:`NeuralMapper.offset`, ``pose[2]``), and the feed-forward
input is computed from them (:func:`feedforward_input`). The egocentric pattern of the
thesis is this one seen from the robot: a rotation by the heading and a translation by
the offset, applied exactly at readout (:meth:`NeuralMapper.segments`,
:meth:`NeuralMapper.firing_line_neurons`). Every neuron's potential is carried unchanged
while its cell stays within ``half_extent`` of the robot; cells leaving the grid are
dropped, as the thesis's egocentric grid would drop them.

Our choices where the thesis is silent (see :class:`NeuralParams`):

- the grid reaches 5 m from the robot in x and y (101 x 101 cells), so a room's far walls
  stay in the network (7.5: cells keep coding for features beyond sonar range); its cells
  lie on the map's 10 cm lattice (centres at ``(k + 1/2) resolution``);
- a no-echo reading (the sensor's maximum, NaN in a trace) gives no reflection point, so
  no line-neuron input; it does give free-space input as a return at the maximum range
  2.53 m would (the beam went out that far without echo);
- a neuron fires when its potential is at least the threshold (Theta(0) = 1);
- a cell's map output is one wall segment (one cell long) along its most active firing
  orientation.

Speed (issue 21): a step touches only the blocks of cells its input can reach (the
returns' line windows, the sonar's reach, a kernel's reach round the firing neurons),
the free-space field is evaluated only within each beam, and the recurrent box sums are
counted in integers (exact). Every potential is bit for bit what the whole-grid formulas
give (``tests/test_scaling.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from thesis_lib import geometry
from thesis_lib.mapping.certainty import marks_grid, range_confidence_factor
from thesis_lib.mapping.grid import Grid
from thesis_lib.mapping.mapfile import SonarMap, wall


@dataclass(frozen=True)
class NeuralParams:
    """Every constant of the network (chapter 7)."""

    resolution: float = 0.1  # m, grid spacing (7.3.2)
    half_extent: float = 5.0  # m, the egocentric grid reaches this far from the robot: our choice
    orientations: int = 16  # line neurons per cell, 0 to 180 degrees (7.3.2)
    threshold: float = 1.0  # firing threshold, no decay, no bias (7.3.3)
    c_line: float = 0.5  # C_line (7.3.4)
    c_fs: float = 0.2  # C_fs (7.3.4)
    sigma_par: float = 0.300  # m, along the orientation (7.3.4; "r_par", errata)
    sigma_perp: float = 0.040  # m, across the orientation (7.3.4; "r_perp", errata)
    beam_half_width: float = float(np.radians(15.0))  # omega, rad (7.3.4)
    max_range: float = 2.53  # m, max_detect_range (7.3.4)
    range_weight: float = 1.1  # range_weight of the RCF (7.3.4, Lim and Cho 1992)
    rcf_exponent: float = 0.8  # k of the RCF (7.3.4, Lim and Cho 1992)
    w_same: float = 0.01  # line -> line, same orientation, in the box (7.3.5)
    w_other: float = -0.02  # line -> line, other orientation, in the box (7.3.5)
    w_line_to_fs: float = -0.3  # line -> free space in its box (7.3.5)
    w_fs_to_line: float = -0.2  # free space -> line whose box holds it (7.3.5)
    field_cutoff: float = 4.0  # line input evaluated within this many sigma_par: our choice
    no_echo_free_space: bool = True  # a no-echo reading feeds free space to max_range: our choice
    danger: float = 0.25  # m, free cells this near an occupied one are dangerous (4.5.4)

    @property
    def size(self) -> int:
        """Cells along each side of the egocentric grid (odd: the robot is a cell centre)."""
        return 2 * int(round(self.half_extent / self.resolution)) + 1

    @property
    def orientation_angles(self) -> np.ndarray:
        """Preferred orientations of the line neurons (rad, grid axes), 0 to pi."""
        return np.arange(self.orientations) * (np.pi / self.orientations)


# ---- the receptive fields (7.3.4, figure 7.2) ----------------------------------------------
def _rcf(r, p: NeuralParams):
    return range_confidence_factor(r, p.max_range, p.range_weight, p.rcf_exponent)


def _orientation_difference(a, b):
    """Difference of two line orientations (rad), wrapped to [-pi/2, pi/2)."""
    return (np.asarray(a, dtype=float) - b + np.pi / 2) % np.pi - np.pi / 2


def line_receptive_field(reflection, neuron, orientation, params: NeuralParams | None = None):
    """Input z_line to a line neuron from one return (7.3.4, figure 7.2 A-C).

    ``z_line = C_line * F_pos * F_ang * F_RCF`` with
    ``F_pos = exp(-(d_par^2 / 2 sigma_par^2 + d_perp^2 / 2 sigma_perp^2))``,
    ``F_ang = exp(-dtheta^2 / 2 omega^2)``, ``dtheta`` the angle between the beam and the
    neuron's normal. The robot (sonar) is at the origin.

    Parameters
    ----------
    reflection : array (..., 2)
        Sonar reflection points, robot frame (m): range along the beam's centre direction.
    neuron : array (2,) or broadcastable (..., 2)
        The neuron's position (m, robot frame).
    orientation : float or array
        The neuron's preferred orientation (rad, robot frame; 0 = along the robot's x axis).

    Returns
    -------
    array (...)
        The input (dimensionless; the firing threshold is 1).
    """
    p = params or NeuralParams()
    q = np.asarray(reflection, dtype=float)
    d = q - np.asarray(neuron, dtype=float)
    theta = np.asarray(orientation, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    d_par = d[..., 0] * c + d[..., 1] * s
    d_perp = -d[..., 0] * s + d[..., 1] * c
    f_pos = np.exp(-(d_par ** 2 / (2 * p.sigma_par ** 2) + d_perp ** 2 / (2 * p.sigma_perp ** 2)))
    beam = np.arctan2(q[..., 1], q[..., 0])
    dtheta = _orientation_difference(beam, theta + np.pi / 2)
    f_ang = np.exp(-dtheta ** 2 / (2 * p.beam_half_width ** 2))
    rng = np.hypot(q[..., 0], q[..., 1])
    return p.c_line * f_pos * f_ang * _rcf(rng, p)


def free_space_receptive_field(reflection, neuron, params: NeuralParams | None = None):
    """Input z_fs to a free-space neuron from one return (7.3.4, figure 7.2 D).

    ``z_fs = C_fs * (1 - dphi^2 / omega^2) * F_RCF`` where ``dphi`` is the angle between the
    beam and the bearing to the neuron, for returns farther from the robot than the neuron
    and within the beam's half-width ``omega`` of its bearing; 0 elsewhere. Arguments and
    units as :func:`line_receptive_field`.

    Parameters
    ----------
    reflection : array_like, shape (..., 2)
        Sonar reflection points (m, robot frame).
    neuron : array_like, shape (2,) or broadcastable (..., 2)
        The neuron's position (m, robot frame).
    params : NeuralParams, optional
        Default: ``NeuralParams()``.

    Returns
    -------
    ndarray, shape (...)
        The input (dimensionless; the firing threshold is 1).
    """
    p = params or NeuralParams()
    q = np.asarray(reflection, dtype=float)
    n = np.asarray(neuron, dtype=float)
    rng = np.hypot(q[..., 0], q[..., 1])
    dist = np.hypot(n[..., 0], n[..., 1])
    dphi = geometry.wrap_angle(np.arctan2(q[..., 1], q[..., 0]) - np.arctan2(n[..., 1], n[..., 0]))
    inside = (np.abs(dphi) < p.beam_half_width) & (rng > dist) & (dist > 0)
    value = p.c_fs * (1.0 - dphi ** 2 / p.beam_half_width ** 2) * _rcf(rng, p)
    return np.where(inside, value, 0.0)


def _free_space_sum(q, cells, p: NeuralParams) -> np.ndarray:
    """``free_space_receptive_field(q[:, None, None, :], cells[None], p).sum(axis=0)``.

    Only the (return, cell) pairs within the beam's half-width of a return's bearing and
    nearer than the return are evaluated; every other pair gives exactly 0, so leaving it
    out of the sum over the returns (which still runs in order, ``np.bincount``) changes
    no bit. Bearings, distances and ``F_RCF`` are computed on the same arrays as there.
    """
    qv = q[:, None, None, :]
    nv = cells[None]
    rng = np.hypot(qv[..., 0], qv[..., 1])  # (F, 1, 1)
    dist = np.hypot(nv[..., 0], nv[..., 1]).ravel()  # (L * L,)
    bq = np.arctan2(qv[..., 1], qv[..., 0]).ravel()
    bn = np.arctan2(nv[..., 1], nv[..., 0]).ravel()
    rcf = _rcf(rng, p).ravel()
    rng = rng.ravel()
    order = np.argsort(bn, kind="stable")
    sb = bn[order]
    half = p.beam_half_width + 1e-6
    parts = []
    for f in range(len(q)):
        idx = geometry.within_bearing(order, sb, bq[f], half)
        parts.append(idx[(dist[idx] < rng[f]) & (dist[idx] > 0)])
    cell = np.concatenate(parts)
    f = np.repeat(np.arange(len(q)), [len(x) for x in parts])
    dphi = geometry.wrap_angle(bq[f] - bn[cell])
    inside = np.abs(dphi) < p.beam_half_width
    value = p.c_fs * (1.0 - dphi ** 2 / p.beam_half_width ** 2) * rcf[f]
    out = np.bincount(cell[inside], weights=value[inside], minlength=len(dist))
    return out.reshape(cells.shape[:2])


# ---- the grid -----------------------------------------------------------------------------
def cell_positions(params: NeuralParams | None = None) -> np.ndarray:
    """Cell centres relative to the centre cell, ``(size, size, 2)`` [x, y] (m, grid axes).

    Cell ``[i, j]`` is row i (y) and column j (x); the robot is within half a cell of the
    centre cell ``[size // 2, size // 2]``.

    Parameters
    ----------
    params : NeuralParams, optional
        Default: ``NeuralParams()``.

    Returns
    -------
    ndarray, shape (size, size, 2)
    """
    p = params or NeuralParams()
    c = p.size // 2
    v = (np.arange(p.size) - c) * p.resolution
    x, y = np.meshgrid(v, v)
    return np.stack([x, y], axis=-1)


_GROUP = 2  # returns whose line fields are evaluated together (measured: 1-2 best)


def _add_line_fields(z_line, corner, n: int, q, ci, cj, off, o, p: NeuralParams) -> None:
    """Add each return's line-neuron input over its ``W x W`` window of cells to ``z_line``,
    the block of the ``n x n`` grid whose first cell is ``corner = (i, j)``.

    The same arithmetic, element by element, as :func:`line_receptive_field` evaluated on
    every (return, orientation, cell) at once and summed per neuron over the returns in
    order; it is done one return at a time (a window fits in cache) and added block by
    block, so each neuron's sum runs over the returns in the same order, bit for bit.
    The per-return factors (beam direction, ``F_ang``, ``F_RCF``) are computed for all
    returns together, exactly as :func:`line_receptive_field` computes them.
    """
    c = n // 2
    res = p.resolution
    qv = q[:, None, None, None, :]
    theta = p.orientation_angles[None, :, None, None]
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    beam = np.arctan2(qv[..., 1], qv[..., 0])
    dtheta = _orientation_difference(beam, theta + np.pi / 2)
    f_ang = np.exp(-dtheta ** 2 / (2 * p.beam_half_width ** 2))  # (E, K, 1, 1)
    rcf = _rcf(np.hypot(qv[..., 0], qv[..., 1]), p)  # (E, 1, 1, 1)
    two_par, two_perp = 2 * p.sigma_par ** 2, 2 * p.sigma_perp ** 2
    ii = ci[:, None] + off  # (E, W) rows of each return's window
    jj = cj[:, None] + off  # (E, W) its columns
    xs = (jj - c) * res - o[0]  # cell centres from the robot, as feedforward_input
    ys = (ii - c) * res - o[1]
    dx_all = (q[:, 0:1] - xs)[:, None, None, :]  # (E, 1, 1, W): d = q - centre
    dy_all = (q[:, 1:2] - ys)[:, None, :, None]  # (E, 1, W, 1)
    for g in range(0, len(q), _GROUP):  # a few returns at a time: the arrays fit in cache
        dx, dy = dx_all[g:g + _GROUP], dy_all[g:g + _GROUP]
        d_par = dx * cos_t + dy * sin_t  # (G, K, W, W)
        d_perp = -dx * sin_t + dy * cos_t
        arg = d_par ** 2 / two_par + d_perp ** 2 / two_perp
        np.negative(arg, out=arg)
        z = p.c_line * np.exp(arg) * f_ang[g:g + _GROUP] * rcf[g:g + _GROUP]
        for e in range(g, min(g + _GROUP, len(q))):
            i0, i1 = max(ii[e, 0], 0), min(ii[e, -1] + 1, n)
            j0, j1 = max(jj[e, 0], 0), min(jj[e, -1] + 1, n)
            if i0 < i1 and j0 < j1:
                z_line[:, i0 - corner[0]:i1 - corner[0], j0 - corner[1]:j1 - corner[1]] += \
                    z[e - g, :, i0 - ii[e, 0]:i1 - ii[e, 0], j0 - jj[e, 0]:j1 - jj[e, 0]]


def feedforward_input(angles, ranges, params: NeuralParams | None = None, robot=(0.0, 0.0),
                      heading: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Feed-forward input of one scan to every neuron (7.3.4).

    The receptive fields depend only on where each reflection point and each neuron lie
    relative to the robot and its beams, so the input is computed in the grid's own axes,
    the robot being at ``robot`` (m, from the centre cell's centre) with heading
    ``heading`` (rad, from the grid's x axis). The defaults are the thesis's egocentric
    grid: robot at the centre, facing along x.

    Parameters
    ----------
    angles : array (R,)
        Beam bearings (rad, robot frame).
    ranges : array (R,)
        Ranges (m); NaN (or at least ``max_range``) for no echo.
    robot : array (2,)
        The robot's position relative to the centre cell (m, grid axes).
    heading : float
        The robot's heading relative to the grid's x axis (rad).

    Returns
    -------
    z_line : array (K, size, size)
        Input to the line neurons of each orientation (orientations in grid axes).
    z_fs : array (size, size)
        Input to the free-space neurons.
    """
    p = params or NeuralParams()
    n = p.size
    z_line = np.zeros((p.orientations, n, n))
    z_fs = np.zeros((n, n))
    (lr, lc, zl), (fr, fc, zf) = _feedforward_blocks(angles, ranges, p, robot, heading)
    if zl is not None:
        z_line[:, lr, lc] = zl
    if zf is not None:
        z_fs[fr, fc] = zf
    return z_line, z_fs


def _feedforward_blocks(angles, ranges, p: NeuralParams, robot, heading):
    """:func:`feedforward_input` on the blocks of cells it can reach (0 elsewhere):
    ``((rows, cols, z_line), (rows, cols, z_fs))``, a block None when it is empty."""
    n, kk, res = p.size, p.orientations, p.resolution
    c = n // 2
    o = np.asarray(robot, dtype=float).reshape(2)
    a = np.asarray(angles, dtype=float).ravel() + float(heading)  # beam bearings, grid axes
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < p.max_range - 1e-9)
    line = (slice(0, 0), slice(0, 0), None)
    if echo.any():
        ra, rr = a[echo], r[echo]
        q = rr[:, None] * geometry.unit(ra)  # (E, 2) reflection points, from the robot
        w = int(np.ceil(p.field_cutoff * p.sigma_par / res))
        off = np.arange(-w, w + 1)
        qg = q + o  # from the centre cell
        ci = np.rint(qg[:, 1] / res).astype(int) + c  # (E,) cell nearest the point
        cj = np.rint(qg[:, 0] / res).astype(int) + c
        i0, i1 = max(int(ci.min()) - w, 0), min(int(ci.max()) + w + 1, n)
        j0, j1 = max(int(cj.min()) - w, 0), min(int(cj.max()) + w + 1, n)
        if i0 < i1 and j0 < j1:
            zl = np.zeros((kk, i1 - i0, j1 - j0))
            _add_line_fields(zl, (i0, j0), n, q, ci, cj, off, o, p)
            line = (slice(i0, i1), slice(j0, j1), zl)
    fs_r = r.copy()
    fs_ok = echo.copy()
    if p.no_echo_free_space:
        fs_r[~echo] = p.max_range
        fs_ok[:] = True
    fs = (slice(0, 0), slice(0, 0), None)
    if fs_ok.any():
        q = fs_r[fs_ok, None] * geometry.unit(a[fs_ok])
        reach = int(np.ceil(p.max_range / res)) + 2
        lo, hi = max(c - reach, 0), min(c + reach + 1, n)
        cells = cell_positions(p)[lo:hi, lo:hi] - o  # from the robot
        fs = (slice(lo, hi), slice(lo, hi), _free_space_sum(q, cells, p))
    return line, fs


# ---- recurrent connections (7.3.5, figure 7.3) --------------------------------------------
def connection_box(orientation: float, params: NeuralParams | None = None) -> np.ndarray:
    """The receptive-field box of a line neuron (7.3.5) as a boolean kernel (cells).

    Cells whose centres lie within ``sigma_par`` along and ``sigma_perp`` across the
    orientation ``orientation`` (rad) from the kernel's centre cell (the neuron's own).

    Parameters
    ----------
    orientation : float
        The neuron's preferred orientation (rad, grid axes).
    params : NeuralParams, optional
        Default: ``NeuralParams()``.

    Returns
    -------
    ndarray of bool, shape (h, h)
        ``h = 2 ceil(sigma_par / resolution) + 1``, centred on the neuron's cell.
    """
    p = params or NeuralParams()
    w = int(np.ceil(p.sigma_par / p.resolution))
    v = np.arange(-w, w + 1) * p.resolution
    x, y = np.meshgrid(v, v)
    c, s = np.cos(orientation), np.sin(orientation)
    d_par = x * c + y * s
    d_perp = -x * s + y * c
    tol = 1e-9
    return (np.abs(d_par) <= p.sigma_par + tol) & (np.abs(d_perp) <= p.sigma_perp + tol)


def connection_kernels(params: NeuralParams | None = None) -> np.ndarray:
    """The boxes of :func:`connection_box` for every orientation, ``(K, h, h)`` float.

    Parameters
    ----------
    params : NeuralParams, optional
        Default: ``NeuralParams()``.

    Returns
    -------
    ndarray, shape (K, h, h)
        One 0/1 kernel per orientation of :attr:`NeuralParams.orientation_angles`.
    """
    p = params or NeuralParams()
    return np.stack([connection_box(t, p) for t in p.orientation_angles]).astype(float)


def _is_binary(a) -> bool:
    return bool(np.all((a == 0) | (a == 1)))


def _correlate_each(y, kernels) -> np.ndarray:
    """``ndimage.correlate(y[m], kernels[m])`` (zero outside the grid) for every m."""
    return np.stack([ndimage.correlate(np.asarray(y[m], dtype=float), kernels[m],
                                       mode="constant", cval=0.0)
                     for m in range(len(kernels))])


def _box_counts(y, kernels) -> np.ndarray:
    """:func:`_correlate_each` for 0/1 firing patterns ``y`` (from boolean arrays) and 0/1
    ``kernels``.

    Each output is a count of firing neurons (a small integer), which floating point
    holds exactly whatever the order of the sum: so the counts are made in integers, one
    shifted slice per kernel cell, and equal the correlation bit for bit.
    """
    kk, n_i, n_j = y.shape
    h = kernels.shape[-1] // 2
    pad = np.zeros((kk, n_i + 2 * h, n_j + 2 * h), dtype=np.int16)
    pad[:, h:h + n_i, h:h + n_j] = y
    out = np.zeros((kk, n_i, n_j), dtype=np.int16)
    for m in range(kk):
        for u, v in np.argwhere(kernels[m] != 0):
            out[m] += pad[m, u:u + n_i, v:v + n_j]
    return out.astype(float)


def recurrent_input(y_line, y_fs, kernels, params: NeuralParams | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Recurrent input ``sum_j w_ij y_j`` to every neuron from the firing pattern (7.3.5).

    A firing line neuron of orientation m sends ``w_same`` to the other line neurons of
    orientation m in its box, ``w_other`` to line neurons of other orientations in its
    box, and ``w_line_to_fs`` to the free-space neurons in its box; a line neuron receives
    ``w_fs_to_line`` from each firing free-space neuron in its own box. Boxes are
    symmetric about their centre, so each sum is one correlation per orientation.

    Parameters
    ----------
    y_line : bool array (K, n, n)
    y_fs : bool array (n, n)
    kernels : array (K, h, h)
        From :func:`connection_kernels`.

    Returns
    -------
    (array (K, n, n), array (n, n))
        Input to the line and the free-space neurons.
    """
    p = params or NeuralParams()
    kernels = np.asarray(kernels)
    if (np.asarray(y_line).dtype == bool and np.asarray(y_fs).dtype == bool
            and _is_binary(kernels)):
        line_in = np.zeros(np.shape(y_line))
        fs_in = np.zeros(np.shape(y_fs))
        block = _recurrent_block(y_line, y_fs, kernels, p)
        if block is not None:
            rows, cols, dl, df = block
            line_in[:, rows, cols] = dl
            fs_in[rows, cols] = df
        return line_in, fs_in
    yl = np.asarray(y_line, dtype=float)
    yf = np.asarray(y_fs, dtype=float)
    boxed = _correlate_each(yl, kernels)  # firing orientation-m neurons' boxes
    total = boxed.sum(axis=0)
    same = boxed - yl  # no self-connection
    line_in = p.w_same * same + p.w_other * (total - boxed)
    if yf.any():
        line_in += p.w_fs_to_line * _correlate_each(np.broadcast_to(yf, yl.shape), kernels)
    fs_in = p.w_line_to_fs * total
    return line_in, fs_in


def _recurrent_block(y_line, y_fs, kernels, p: NeuralParams):
    """:func:`recurrent_input` for boolean firing patterns and 0/1 kernels, on the block of
    cells within a kernel's reach of a firing neuron (elsewhere the input is exactly 0).

    Returns ``(rows, cols, line_in, fs_in)`` (slices, and the input on that block), or
    None when no neuron fires. Bit for bit the same numbers as the whole-grid formula.
    """
    fire = y_line.any(axis=0) | y_fs
    i_any = np.flatnonzero(fire.any(axis=1))
    if len(i_any) == 0:
        return None
    j_any = np.flatnonzero(fire.any(axis=0))
    h = kernels.shape[-1] // 2
    n_i, n_j = fire.shape
    rows = slice(max(int(i_any[0]) - h, 0), min(int(i_any[-1]) + h + 1, n_i))
    cols = slice(max(int(j_any[0]) - h, 0), min(int(j_any[-1]) + h + 1, n_j))
    yl_b = y_line[:, rows, cols]
    yf_b = y_fs[rows, cols]
    boxed = _box_counts(yl_b, kernels)
    total = boxed.sum(axis=0)
    same = boxed - yl_b  # no self-connection
    line_in = p.w_same * same + p.w_other * (total - boxed)
    if yf_b.any():
        line_in += p.w_fs_to_line * _box_counts(np.broadcast_to(yf_b, yl_b.shape), kernels)
    fs_in = p.w_line_to_fs * total
    return rows, cols, line_in, fs_in


# ---- following the robot (7.3.6) -----------------------------------------------------------
def motion(pose_from, pose_to) -> np.ndarray:
    """The move ``[dx, dy, dtheta]`` from ``pose_from`` to ``pose_to``, in ``pose_from``'s frame.

    Parameters
    ----------
    pose_from, pose_to : array_like, shape (3,)
        Poses ``[x, y, heading]`` (m, rad), one frame.

    Returns
    -------
    ndarray, shape (3,)
        ``[dx, dy, dtheta]`` (m, rad; robot-centred at ``pose_from``, ``dtheta`` wrapped).
    """
    a = np.asarray(pose_from, dtype=float)
    b = np.asarray(pose_to, dtype=float)
    d = geometry.to_robot(a, b[None, :2])[0]
    return np.array([d[0], d[1], float(geometry.wrap_angle(b[2] - a[2]))])


def shift_cells(a, di: int, dj: int) -> np.ndarray:
    """Shift the last two axes of ``a`` by whole cells: ``out[..., i, j] = a[..., i + di, j + dj]``.

    Cells shifted in from beyond the grid are 0. Nothing else changes: a potential is
    carried exactly, or dropped when its cell leaves the grid.

    Parameters
    ----------
    a : array_like, shape (..., n_i, n_j)
    di, dj : int
        Shift in rows and columns (cells).

    Returns
    -------
    ndarray, shape of ``a``
    """
    a = np.asarray(a, dtype=float)
    out = np.zeros_like(a)
    n_i, n_j = a.shape[-2:]
    si = slice(max(0, -di), min(n_i, n_i - di))
    sj = slice(max(0, -dj), min(n_j, n_j - dj))
    ti = slice(max(0, di), min(n_i, n_i + di))
    tj = slice(max(0, dj), min(n_j, n_j + dj))
    if si.start < si.stop and sj.start < sj.stop:
        out[..., si, sj] = a[..., ti, tj]
    return out


# ---- the network ---------------------------------------------------------------------------
class NeuralMapper:
    """The network of 7.3, fed one scan per time step (7.3.6).

    Call :meth:`go_to` (or :meth:`move`) to place the robot, :meth:`step` with each scan,
    or :meth:`run` on a list of scans with poses, and read the map with :meth:`to_map`.

    The potentials live on a grid whose axes and orientation channels keep fixed bearings
    (the pose frame's) and whose centre cell follows the robot by whole cells; see the
    module's docstring. The robot starts at pose ``[0, 0, 0]``.

    Parameters
    ----------
    params : NeuralParams, optional
        Default: ``NeuralParams()``.
    """

    def __init__(self, params: NeuralParams | None = None):
        self.params = params or NeuralParams()
        p = self.params
        self.line = np.zeros((p.orientations, p.size, p.size))  # potentials x (7.3.3)
        self.fs = np.zeros((p.size, p.size))
        self.kernels = connection_kernels(p)
        self.steps = 0
        self.pose = np.zeros(3)  # m, m, rad: the robot in the pose frame
        self.centre = np.zeros(2, dtype=np.int64)  # lattice index (i, j) of the centre cell
        self._recentre()

    # -- where the grid lies ----------------------------------------------------------------
    def centre_position(self) -> np.ndarray:
        """The centre cell's centre in the pose frame (m): on the map's lattice.

        Returns
        -------
        ndarray, shape (2,)
        """
        res = self.params.resolution
        return (self.centre[::-1] + 0.5) * res

    @property
    def offset(self) -> np.ndarray:
        """The robot's position relative to the centre cell (m, at most half a cell each way)."""
        return self.pose[:2] - self.centre_position()

    def _recentre(self) -> None:
        res = self.params.resolution
        want = np.floor(self.pose[1::-1] / res).astype(np.int64)  # the cell holding the robot
        di, dj = (int(v) for v in want - self.centre)
        if di or dj:
            self.line = shift_cells(self.line, di, dj)
            self.fs = shift_cells(self.fs, di, dj)
            self.centre = want

    def go_to(self, pose) -> None:
        """Follow the robot to ``pose`` (m, m, rad, pose frame) (7.3.6).

        The grid is shifted by the whole cells the robot has crossed; the sub-cell
        remainder and the turn only change where the robot is within the grid.

        Parameters
        ----------
        pose : array_like, shape (3,)
            ``[x, y, heading]`` (m, rad, pose frame).
        """
        self.pose = np.array([float(v) for v in np.asarray(pose, dtype=float)[:3]])
        self._recentre()

    def move(self, delta) -> None:
        """Follow a move ``[dx, dy, dtheta]`` (robot frame, m and rad) (7.3.6).

        Parameters
        ----------
        delta : array_like, shape (3,)
            ``[dx, dy, dtheta]`` (m, rad, robot frame).
        """
        self.go_to(geometry.compose(self.pose, delta))

    # -- the execution cycle ----------------------------------------------------------------
    def firing(self) -> tuple[np.ndarray, np.ndarray]:
        """The binary outputs ``y = Theta(x - threshold)`` of the line and free-space neurons.

        Returns
        -------
        y_line : ndarray of bool, shape (K, size, size)
        y_fs : ndarray of bool, shape (size, size)
        """
        t = self.params.threshold
        return self.line >= t, self.fs >= t

    def step(self, angles, ranges) -> None:
        """One time step (7.3.6): integrate the scan's input, fire, recurrent connections once.

        Parameters
        ----------
        angles : array_like, shape (R,)
            Beam bearings (rad, robot frame).
        ranges : array_like, shape (R,)
            Ranges (m); NaN (or at least ``max_range``) for no echo.
        """
        (lr, lc, zl), (fr, fc, zf) = _feedforward_blocks(
            angles, ranges, self.params, self.offset, float(self.pose[2]))
        if zl is not None:  # feedforward_input, on the only cells it reaches
            self.line[:, lr, lc] += zl
        if zf is not None:
            self.fs[fr, fc] += zf
        y_line, y_fs = self.firing()
        block = _recurrent_block(y_line, y_fs, self.kernels, self.params)
        if block is not None:  # recurrent_input, on the only cells it can change
            rows, cols, dl, df = block
            self.line[:, rows, cols] += dl
            self.fs[rows, cols] += df
        self.steps += 1

    def add_scan(self, pose, angles, ranges) -> None:
        """Move to ``pose`` and take one scan there: the interface every mapper fed scan by
        scan shares (:func:`thesis_lib.mapping.registry.incremental`).

        Parameters
        ----------
        pose : array_like, shape (3,)
            ``[x, y, heading]`` (m, rad, pose frame).
        angles : array_like, shape (R,)
            Beam bearings (rad, robot frame).
        ranges : array_like, shape (R,)
            Ranges (m); NaN (or at least ``max_range``) for no echo.
        """
        self.go_to(pose)
        self.step(angles, ranges)

    def run(self, scans) -> np.ndarray | None:
        """Feed a list of :class:`~thesis_lib.trace.Scan` in order; returns the last pose used.

        Parameters
        ----------
        scans : iterable of Scan
            Each taken at its ``best_pose``.

        Returns
        -------
        ndarray, shape (3,), or None
            None for no scans.
        """
        last = None
        for sc in scans:
            last = np.asarray(sc.best_pose, dtype=float)
            self.go_to(last)
            self.step(sc.angles, sc.ranges)
        return last

    # -- readout --------------------------------------------------------------------------
    def _cells_world(self, flat_index) -> np.ndarray:
        """Pose-frame centres (m) of the grid cells with flat indices ``flat_index``."""
        cells = cell_positions(self.params).reshape(-1, 2)[flat_index]
        return cells + self.centre_position()

    def firing_line_neurons(self) -> tuple[np.ndarray, np.ndarray]:
        """Every firing line neuron as the robot sees it: cell centres (m, robot frame) and
        preferred orientations (rad, robot frame, in ``[0, pi)``), one row per neuron.

        Returns
        -------
        centres : ndarray, shape (F, 2)
        orientations : ndarray, shape (F,)
        """
        p = self.params
        y_line, _ = self.firing()
        k, flat = np.divmod(np.flatnonzero(y_line.ravel()), p.size * p.size)
        ego = geometry.to_robot(self.pose, self._cells_world(flat)).reshape(-1, 2)
        return ego, (p.orientation_angles[k] - self.pose[2]) % np.pi

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Firing cells' centres (m, robot frame) and their most active firing orientation
        (rad, robot frame, in ``[0, pi)``): the egocentric map of 7.3.2.

        Returns
        -------
        centres : ndarray, shape (C, 2)
        orientations : ndarray, shape (C,)
        """
        p = self.params
        y_line, _ = self.firing()
        cells = np.flatnonzero(y_line.any(axis=0).ravel())
        pot = np.where(y_line, self.line, -np.inf).reshape(p.orientations, -1)[:, cells]
        best = np.argmax(pot, axis=0)
        ego = geometry.to_robot(self.pose, self._cells_world(cells)).reshape(-1, 2)
        return ego, (p.orientation_angles[best] - self.pose[2]) % np.pi

    def to_map(self, pose=None) -> SonarMap:
        """The map in the pose frame (or, given ``pose``, placed with the robot at ``pose``).

        Firing line neurons become one-cell wall segments (surface unknown) and occupied
        cells; firing free-space neurons become free cells (dangerous within ``danger``
        of an occupied cell), on the map's lattice of the same resolution.

        Parameters
        ----------
        pose : array_like, shape (3,), optional
            Where to place the robot (m, rad); the map moves rigidly with it.

        Returns
        -------
        SonarMap
            ``extra`` holds the counts of firing line and free-space neurons.
        """
        p = self.params
        y_line, y_fs = self.firing()
        cells = np.flatnonzero(y_line.any(axis=0).ravel())
        pot = np.where(y_line, self.line, -np.inf).reshape(p.orientations, -1)[:, cells]
        theta = p.orientation_angles[np.argmax(pot, axis=0)]
        occ = self._cells_world(cells).reshape(-1, 2)
        fs = self._cells_world(np.flatnonzero(y_fs.ravel())).reshape(-1, 2)
        robot = self.pose.copy()
        place = None
        if pose is not None and not np.array_equal(np.asarray(pose, float)[:3], self.pose):
            place = np.asarray(pose, dtype=float)[:3]
        half = 0.5 * p.resolution * geometry.unit(theta).reshape(-1, 2)
        wa, wb = occ - half, occ + half
        if place is not None:  # the map moved rigidly so that the robot is at ``pose``
            wa, wb, occ, fs = (geometry.to_world(place, geometry.to_robot(robot, v))
                               .reshape(-1, 2) for v in (wa, wb, occ, fs))
            robot = place
        features = [wall(a, b, "unknown") for a, b in zip(wa, wb, strict=True)]
        known = np.vstack([occ, fs, robot[None, :2]])
        grid = Grid.covering(known.min(axis=0), known.max(axis=0), p.resolution,
                             margin=2 * p.resolution)
        occupied = np.zeros(grid.shape, dtype=bool)
        free = np.zeros(grid.shape, dtype=bool)
        for pts, mark in ((occ, occupied), (fs, free)):
            i, j, ok = grid.cell_of(pts)
            mark[i[ok], j[ok]] = True
        free &= ~occupied
        g = marks_grid(grid.origin, p.resolution, occupied, free, p.danger)
        return SonarMap("neural", self.steps, features, g,
                        {"neural": {"line_neurons_firing": int(y_line.sum()),
                                    "free_space_neurons_firing": int(y_fs.sum())}})


def build_map(scans, model=None, params: NeuralParams | None = None) -> SonarMap:
    """The neural network's map from a list of :class:`~thesis_lib.trace.Scan` (7.3).

    Each scan is taken at its ``best_pose``; the map is output in the pose frame.
    ``model`` (a chapter 8 sensor model) is accepted for the common interface and not used.

    Parameters
    ----------
    scans : list of Scan
    model : SensorModel, optional
        Not used.
    params : NeuralParams, optional
        Default: ``NeuralParams()``.

    Returns
    -------
    SonarMap
    """
    mapper = NeuralMapper(params)
    last = mapper.run(scans)
    if last is None:
        p = mapper.params
        return SonarMap("neural", 0, [], Grid.empty([0.0, 0.0], (0, 0), p.resolution))
    return mapper.to_map()


__all__ = ["NeuralParams", "range_confidence_factor", "line_receptive_field",
           "free_space_receptive_field", "cell_positions", "feedforward_input",
           "connection_box", "connection_kernels", "recurrent_input", "motion",
           "shift_cells", "NeuralMapper", "build_map"]
