"""The neural-network grid mapper of chapter 7 (section 7.3).

An egocentric 10 cm grid around the robot (7.3.1, 7.3.2) holds, per cell, one
*free-space neuron* and 16 *line neurons* with preferred orientations 0, 11.25, ...,
168.75 degrees (robot frame, counter-clockwise from the robot's forward axis). All are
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
is read from the firing pattern. After the robot moves, the whole pattern of membrane
potentials (sub-threshold ones included) is shifted and rotated with it
(:func:`shift_pattern`): bilinear resampling of every channel, and the orientation
channels re-indexed by the turn with linear interpolation between neighbours.

Our choices where the thesis is silent (see :class:`NeuralParams`):

- the egocentric grid reaches 5 m from the robot in x and y (101 x 101 cells, robot at the
  centre of the middle cell), so a room's far walls stay in the network (7.5: cells keep
  coding for features beyond sonar range);
- a no-echo reading (the sensor's maximum, NaN in a trace) gives no reflection point, so
  no line-neuron input; it does give free-space input as a return at the maximum range
  2.53 m would (the beam went out that far without echo);
- a neuron fires when its potential is at least the threshold (Theta(0) = 1);
- a cell's map output is one wall segment (one cell long) along its most active firing
  orientation.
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
        """Preferred orientations of the line neurons (rad, robot frame), 0 to pi."""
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


# ---- the egocentric grid ------------------------------------------------------------------
def cell_positions(params: NeuralParams | None = None) -> np.ndarray:
    """Centres of the egocentric cells, ``(size, size, 2)`` [x, y] (m, robot frame).

    Cell ``[i, j]`` is row i (y) and column j (x); the robot sits at the centre cell.
    """
    p = params or NeuralParams()
    c = p.size // 2
    v = (np.arange(p.size) - c) * p.resolution
    x, y = np.meshgrid(v, v)
    return np.stack([x, y], axis=-1)


def feedforward_input(angles, ranges, params: NeuralParams | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Feed-forward input of one scan to every neuron (7.3.4).

    Parameters
    ----------
    angles : array (R,)
        Beam bearings (rad, robot frame).
    ranges : array (R,)
        Ranges (m); NaN (or at least ``max_range``) for no echo.

    Returns
    -------
    z_line : array (K, size, size)
        Input to the line neurons of each orientation.
    z_fs : array (size, size)
        Input to the free-space neurons.
    """
    p = params or NeuralParams()
    n, kk, res = p.size, p.orientations, p.resolution
    c = n // 2
    a = np.asarray(angles, dtype=float).ravel()
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < p.max_range - 1e-9)
    z_line = np.zeros(kk * n * n)
    if echo.any():
        ra, rr = a[echo], r[echo]
        q = rr[:, None] * geometry.unit(ra)  # (E, 2) reflection points
        w = int(np.ceil(p.field_cutoff * p.sigma_par / res))
        off = np.arange(-w, w + 1)
        ci = np.rint(q[:, 1] / res).astype(int) + c  # (E,) cell nearest the point
        cj = np.rint(q[:, 0] / res).astype(int) + c
        ii = ci[:, None, None] + off[None, :, None]  # (E, W, 1)
        jj = cj[:, None, None] + off[None, None, :]  # (E, 1, W)
        ii, jj = np.broadcast_arrays(ii, jj)
        centre = np.stack([(jj - c) * res, (ii - c) * res], axis=-1)  # (E, W, W, 2)
        theta = p.orientation_angles
        z = line_receptive_field(q[:, None, None, None, :], centre[:, None],
                                 theta[None, :, None, None], p)  # (E, K, W, W)
        ok = (ii >= 0) & (ii < n) & (jj >= 0) & (jj < n)  # (E, W, W)
        flat = (np.arange(kk)[None, :, None, None] * n * n + (ii * n + jj)[:, None])
        okk = np.broadcast_to(ok[:, None], z.shape)
        z_line = np.bincount(flat[okk], weights=z[okk], minlength=kk * n * n)
    z_line = z_line.reshape(kk, n, n)
    # free space: every cell's bearing and distance are fixed in egocentric coordinates
    fs_r = r.copy()
    fs_ok = echo.copy()
    if p.no_echo_free_space:
        fs_r[~echo] = p.max_range
        fs_ok[:] = True
    z_fs = np.zeros((n, n))
    if fs_ok.any():
        q = fs_r[fs_ok, None] * geometry.unit(a[fs_ok])
        reach = int(np.ceil(p.max_range / res)) + 1
        lo, hi = max(c - reach, 0), min(c + reach + 1, n)
        cells = cell_positions(p)[lo:hi, lo:hi]
        z_fs[lo:hi, lo:hi] = free_space_receptive_field(
            q[:, None, None, :], cells[None], p).sum(axis=0)
    return z_line, z_fs


# ---- recurrent connections (7.3.5, figure 7.3) --------------------------------------------
def connection_box(orientation: float, params: NeuralParams | None = None) -> np.ndarray:
    """The receptive-field box of a line neuron (7.3.5) as a boolean kernel (cells).

    Cells whose centres lie within ``sigma_par`` along and ``sigma_perp`` across the
    orientation ``orientation`` (rad) from the kernel's centre cell (the neuron's own).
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
    """The boxes of :func:`connection_box` for every orientation, ``(K, h, h)`` float."""
    p = params or NeuralParams()
    return np.stack([connection_box(t, p) for t in p.orientation_angles]).astype(float)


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
    yl = np.asarray(y_line, dtype=float)
    yf = np.asarray(y_fs, dtype=float)
    boxed = np.stack([ndimage.correlate(yl[m], kernels[m], mode="constant", cval=0.0)
                      for m in range(len(kernels))])  # firing orientation-m neurons' boxes
    total = boxed.sum(axis=0)
    same = boxed - yl  # no self-connection
    line_in = p.w_same * same + p.w_other * (total - boxed)
    if yf.any():
        line_in += p.w_fs_to_line * np.stack(
            [ndimage.correlate(yf, kernels[m], mode="constant", cval=0.0)
             for m in range(len(kernels))])
    fs_in = p.w_line_to_fs * total
    return line_in, fs_in


# ---- the shift after a move (7.3.6) --------------------------------------------------------
def motion(pose_from, pose_to) -> np.ndarray:
    """The move ``[dx, dy, dtheta]`` from ``pose_from`` to ``pose_to``, in ``pose_from``'s frame."""
    a = np.asarray(pose_from, dtype=float)
    b = np.asarray(pose_to, dtype=float)
    d = geometry.to_robot(a, b[None, :2])[0]
    return np.array([d[0], d[1], float(geometry.wrap_angle(b[2] - a[2]))])


def shift_pattern(line, fs, delta, params: NeuralParams | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Shift and rotate the activation pattern with a robot move (7.3.6).

    ``delta = [dx, dy, dtheta]`` is the move in the old robot frame (m, rad). The potential
    at new-frame position ``q`` is the old one at ``R(dtheta) q + (dx, dy)`` (bilinear,
    0 beyond the grid); a line of old orientation ``theta`` has new orientation
    ``theta - dtheta``, so channels are re-indexed by ``dtheta / (pi / K)`` with linear
    interpolation between the two neighbouring channels (orientations wrap at pi).

    Parameters
    ----------
    line : array (K, n, n)
        Line-neuron potentials.
    fs : array (n, n)
        Free-space potentials.
    """
    p = params or NeuralParams()
    dx, dy, dth = (float(v) for v in delta)
    n, res = p.size, p.resolution
    c = n // 2
    cells = cell_positions(p).reshape(-1, 2)
    old = cells @ geometry.rotation(dth).T + np.array([dx, dy])
    coords = np.stack([old[:, 1] / res + c, old[:, 0] / res + c])

    def resample(a):
        return ndimage.map_coordinates(a, coords, order=1, mode="constant",
                                       cval=0.0).reshape(n, n)

    spatial = np.stack([resample(ch) for ch in np.asarray(line, dtype=float)])
    kk = len(spatial)
    f = dth / (np.pi / kk)
    k0 = int(np.floor(f))
    t = f - k0
    idx = (np.arange(kk) + k0) % kk
    new_line = (1.0 - t) * spatial[idx] + t * spatial[(idx + 1) % kk]
    return new_line, resample(np.asarray(fs, dtype=float))


# ---- the network ---------------------------------------------------------------------------
class NeuralMapper:
    """The network of 7.3, fed one scan per time step (7.3.6).

    Call :meth:`step` with each scan, :meth:`move` between scans (or :meth:`run` on a list
    of scans with poses), and read the map with :meth:`to_map`.
    """

    def __init__(self, params: NeuralParams | None = None):
        self.params = params or NeuralParams()
        p = self.params
        self.line = np.zeros((p.orientations, p.size, p.size))  # potentials x (7.3.3)
        self.fs = np.zeros((p.size, p.size))
        self.kernels = connection_kernels(p)
        self.steps = 0

    def firing(self) -> tuple[np.ndarray, np.ndarray]:
        """The binary outputs ``y = Theta(x - threshold)`` of the line and free-space neurons."""
        t = self.params.threshold
        return self.line >= t, self.fs >= t

    def step(self, angles, ranges) -> None:
        """One time step (7.3.6): integrate the scan's input, fire, recurrent connections once."""
        z_line, z_fs = feedforward_input(angles, ranges, self.params)
        self.line += z_line
        self.fs += z_fs
        y_line, y_fs = self.firing()
        dl, df = recurrent_input(y_line, y_fs, self.kernels, self.params)
        self.line += dl
        self.fs += df
        self.steps += 1

    def move(self, delta) -> None:
        """Shift the whole activation pattern with a move ``[dx, dy, dtheta]`` (robot frame)."""
        self.line, self.fs = shift_pattern(self.line, self.fs, delta, self.params)

    def run(self, scans) -> np.ndarray | None:
        """Feed a list of :class:`~thesis_lib.trace.Scan` in order; returns the last pose used."""
        last = None
        for sc in scans:
            pose = np.asarray(sc.best_pose, dtype=float)
            if last is not None:
                self.move(motion(last, pose))
            self.step(sc.angles, sc.ranges)
            last = pose
        return last

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Firing cells' centres (robot frame, m) and their most active firing orientation (rad)."""
        p = self.params
        y_line, _ = self.firing()
        cells = np.flatnonzero(y_line.any(axis=0).ravel())
        pot = np.where(y_line, self.line, -np.inf).reshape(p.orientations, -1)[:, cells]
        best = np.argmax(pot, axis=0)
        centres = cell_positions(p).reshape(-1, 2)[cells]
        return centres, p.orientation_angles[best]

    def to_map(self, pose) -> SonarMap:
        """The map in the world frame, the robot being at ``pose`` (m, rad).

        Firing line neurons become one-cell wall segments (surface unknown) and occupied
        cells; firing free-space neurons become free cells (dangerous within ``danger``
        of an occupied cell) on a world-aligned grid of the same resolution.
        """
        p = self.params
        pose = np.asarray(pose, dtype=float)
        centres, theta = self.segments()
        half = 0.5 * p.resolution * geometry.unit(theta)
        wa = geometry.to_world(pose, centres - half)
        wb = geometry.to_world(pose, centres + half)
        features = [wall(a, b, "unknown") for a, b in zip(wa, wb, strict=True)]
        occ_world = geometry.to_world(pose, centres)
        _, y_fs = self.firing()
        fs_cells = cell_positions(p).reshape(-1, 2)[y_fs.ravel()]
        fs_world = geometry.to_world(pose, fs_cells)
        known = np.vstack([occ_world, fs_world, pose[None, :2]])
        grid = Grid.covering(known.min(axis=0), known.max(axis=0), p.resolution,
                             margin=2 * p.resolution)
        occupied = np.zeros(grid.shape, dtype=bool)
        i, j, ok = grid.cell_of(occ_world)
        occupied[i[ok], j[ok]] = True
        # free: look each world cell's centre up in the egocentric firing pattern
        ego = geometry.to_robot(pose, grid.centres())
        n, c = p.size, p.size // 2
        ei = np.rint(ego[:, 1] / p.resolution).astype(int) + c
        ej = np.rint(ego[:, 0] / p.resolution).astype(int) + c
        inside = (ei >= 0) & (ei < n) & (ej >= 0) & (ej < n)
        free = np.zeros(grid.marks.size, dtype=bool)
        free[inside] = y_fs[ei[inside], ej[inside]]
        free = free.reshape(grid.shape) & ~occupied
        g = marks_grid(grid.origin, p.resolution, occupied, free, p.danger)
        y_line, _ = self.firing()
        return SonarMap("neural", self.steps, features, g,
                        {"neural": {"line_neurons_firing": int(y_line.sum()),
                                    "free_space_neurons_firing": int(y_fs.sum())}})


def build_map(scans, model=None, params: NeuralParams | None = None) -> SonarMap:
    """The neural network's map from a list of :class:`~thesis_lib.trace.Scan` (7.3).

    Each scan is placed at its ``best_pose``; the pattern is shifted by the move between
    consecutive poses, and the map is output in the world frame at the last scan's pose.
    ``model`` (a chapter 8 sensor model) is accepted for the common interface and not used.
    """
    mapper = NeuralMapper(params)
    last = mapper.run(scans)
    if last is None:
        p = mapper.params
        return SonarMap("neural", 0, [], Grid.empty([0.0, 0.0], (0, 0), p.resolution))
    return mapper.to_map(last)


__all__ = ["NeuralParams", "range_confidence_factor", "line_receptive_field",
           "free_space_receptive_field", "cell_positions", "feedforward_input",
           "connection_box", "connection_kernels", "recurrent_input", "motion",
           "shift_pattern", "NeuralMapper", "build_map"]
