"""Lee and Recce's incremental localisation (section 4.5.5): an extended Kalman filter.

After every movement a *plant model* predicts the robot's pose and its uncertainty from
odometry; a *measurement model* predicts, from the features of the robot's own map, the
range of every reading (RCD) ascribed to a feature; the difference corrects the pose
(Leonard and Durrant-Whyte 1992). The map is the one the map-maker
(:mod:`~thesis_lib.mapping.leerecce`) is building at the same time, from the corrected
poses, so localisation and mapping run together, as in 9.4.2.

The thesis defers the models' details to Lee (1996), which we do not have. Ours:

- plant: the odometry increment between successive scans, composed onto the estimate;
  noise along the motion grows with distance, heading noise with distance (wander) and
  angle turned, lateral noise with distance times heading wander (:class:`EkfParams`);
- measurement: an RCD's range is the perpendicular distance to a line feature, or the
  distance to a point feature, from the sensor at the robot's centre (figure 4.2), with
  additive Gaussian noise ``range_sd``;
- association: the four criteria of 4.5.3 with a wide range window, then a gate on the
  innovation (Mahalanobis distance, chi-squared with one degree of freedom); a reading
  is used only when exactly one feature passes, and only a reading whose beam holds a line's
  normal corrects the pose with that line (an oblique rough-wall reading, chapter 6's
  option, is not a perpendicular range). Chapter 6 also leaves point features out
  (``use_points=False``): with its neocortex the walls are lines, and the remaining points
  are mostly chance intersections of oblique returns, centimetres off the wall (issue 17);
- the start pose is the first odometry with zero uncertainty: the map's frame is the
  odometry frame at the start.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.leerecce import (
    LeeRecceMapper,
    LeeRecceParams,
    extract_rcds,
    match,
)


@dataclass(frozen=True)
class EkfParams:
    """Constants of the plant and measurement models (ours: 4.5.5 defers to Lee 1996)."""

    distance_sd: float = 0.02  # fraction of the distance driven, along-track s.d.
    distance_floor: float = 0.002  # m, along-track s.d. of any move
    turn_sd: float = 1.0 / 90.0  # fraction of the angle turned, heading s.d.
    turn_floor: float = float(np.radians(0.2))  # rad, heading s.d. of any turn
    wander_sd: float = float(np.radians(1.0))  # rad per sqrt(m), heading wander driving
    wander_bias: float = float(np.radians(0.5))  # rad per m, curve of unequal wheels (as noise)
    range_sd: float = 0.1  # m, s.d. of a range about a mapped line's distance, map error too
    point_range_sd: float = 0.1  # m, the same for a point feature
    use_points: bool = True  # point features also correct the pose (chapter 6: off)
    gate: float = 6.63  # innovation gate: chi-squared, 1 d.o.f., 99 %
    search_window: float = 0.3  # m, range window of criterion 3 when associating
    min_points: int = 1  # a feature corrects the pose once it holds this many readings
    min_length: float = 0.0  # m, and a line once it is this long
    mapper: LeeRecceParams = field(default_factory=LeeRecceParams)


def odometry_increment(odo_prev, odo_next) -> np.ndarray:
    """The motion ``[dx, dy, dtheta]`` in the frame of ``odo_prev`` that reaches ``odo_next``.

    Parameters
    ----------
    odo_prev, odo_next : array_like, shape (3,)
        Odometry poses ``[x, y, heading]`` (m, rad, odometry frame).

    Returns
    -------
    ndarray, shape (3,)
        ``[dx, dy, dtheta]`` (m, m, rad), ``dx, dy`` robot-centred at ``odo_prev`` and
        ``dtheta`` wrapped to [-pi, pi).
    """
    a = np.asarray(odo_prev, float)
    b = np.asarray(odo_next, float)
    dxy = geometry.to_robot(a, b[None, :2])[0]
    return np.array([dxy[0], dxy[1], float(geometry.wrap_angle(b[2] - a[2]))])


def plant_noise(delta, params: EkfParams = EkfParams()) -> np.ndarray:
    """Covariance (3x3, robot frame of the previous pose) of one odometry increment.

    Along-track s.d. ``distance_sd * d + distance_floor``; heading variance
    ``(turn_sd |dtheta| + turn_floor)^2 + wander_sd^2 d + (wander_bias d)^2``; lateral
    s.d. ``d`` times half the driving part of the heading s.d. (the heading error acts,
    on average, half-way along the move).

    Parameters
    ----------
    delta : array_like, shape (3,)
        The increment ``[dx, dy, dtheta]`` (m, rad; :func:`odometry_increment`).
    params : EkfParams

    Returns
    -------
    ndarray, shape (3, 3)
        Covariance of ``[dx, dy, dtheta]`` (m^2, m rad, rad^2).
    """
    dx, dy, dth = (float(v) for v in delta)
    d = float(np.hypot(dx, dy))
    turned = abs(dth) > 1e-9
    var_wander = params.wander_sd ** 2 * d + (params.wander_bias * d) ** 2
    var_th = (params.turn_sd * abs(dth) + (params.turn_floor if turned else 0.0)) ** 2
    var_th += var_wander
    s_along = params.distance_sd * d + (params.distance_floor if d > 1e-9 else 0.0)
    s_lat = d * 0.5 * np.sqrt(var_wander)
    phi = np.arctan2(dy, dx) if d > 1e-9 else 0.0
    r = geometry.rotation(phi)
    q = np.zeros((3, 3))
    q[:2, :2] = r @ np.diag([s_along ** 2, s_lat ** 2]) @ r.T
    q[2, 2] = var_th
    return q


def predict(x, p, delta, params: EkfParams = EkfParams()) -> tuple[np.ndarray, np.ndarray]:
    """The plant model: compose ``delta`` onto pose ``x`` (covariance ``p``).

    Parameters
    ----------
    x : array_like, shape (3,)
        Pose estimate ``[x, y, heading]`` (m, rad, map frame: the odometry frame at the
        start).
    p : ndarray, shape (3, 3)
        Its covariance (m^2, m rad, rad^2).
    delta : array_like, shape (3,)
        The odometry increment (m, rad, robot-centred at ``x``).
    params : EkfParams

    Returns
    -------
    x : ndarray, shape (3,)
        The predicted pose.
    p : ndarray, shape (3, 3)
        Its covariance (symmetrised).
    """
    x = np.asarray(x, float)
    c, s = np.cos(x[2]), np.sin(x[2])
    dx, dy, _ = delta
    f = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
    g = np.eye(3)
    g[:2, :2] = [[c, -s], [s, c]]
    x_new = geometry.compose(x, delta)
    p_new = f @ p @ f.T + g @ plant_noise(delta, params) @ g.T
    return x_new, 0.5 * (p_new + p_new.T)


@dataclass
class Correction:
    """What one measurement update did."""

    readings: int = 0  # RCDs in the scan
    used: int = 0  # readings that updated the pose
    rejected: int = 0  # readings with candidates but none (or several) inside the gate


def update(x, p, rcds, features, params: EkfParams = EkfParams()
           ) -> tuple[np.ndarray, np.ndarray, Correction]:
    """The measurement model and Kalman update for one scan's RCDs (section 4.5.5).

    Readings are associated to features by the 4.5.3 criteria with the range window
    ``search_window``, then gated on the innovation; only readings with exactly one feature
    inside the gate correct the pose.

    Parameters
    ----------
    x : array_like, shape (3,)
        Pose estimate ``[x, y, heading]`` (m, rad, map frame: the odometry frame at the
        start).
    p : ndarray, shape (3, 3)
        Its covariance (m^2, m rad, rad^2).
    rcds : Rcds
        The scan's RCDs (ranges in m, bearings in rad, robot frame).
    features : list of Feature
        The map-maker's features (m, map frame).
    params : EkfParams

    Returns
    -------
    x : ndarray, shape (3,)
        The corrected pose (heading wrapped).
    p : ndarray, shape (3, 3)
        Its covariance (Joseph form, symmetrised).
    correction : Correction
    """
    x = np.asarray(x, float)
    report = Correction(readings=len(rcds))
    if len(rcds) == 0 or not features:
        return x, p, report
    wide = dataclasses.replace(params.mapper, range_gate=params.search_window)
    m = match(features, x, rcds, wide)
    feasible = m.feasible & ~m.rough  # normal (perpendicular) returns only
    mature = np.array([len(f.points) >= params.min_points and
                       (f.kind != "line" or f.length >= params.min_length) for f in features])
    feasible = feasible & mature[None, :]
    # H = d(range)/d(pose): moving towards a feature shortens its range; no heading term
    h_rows = np.zeros((len(features), 3))
    h_rows[:, :2] = -m.direction
    is_line = np.array([f.kind == "line" for f in features])
    r_var = np.where(is_line, params.range_sd ** 2, params.point_range_sd ** 2)
    s_var = np.einsum("fi,ij,fj->f", h_rows, p, h_rows) + r_var
    nu = rcds.range[:, None] - m.predicted[None, :]
    inside = feasible & (nu ** 2 / s_var[None, :] <= params.gate)
    if not params.use_points:
        inside &= is_line[None, :]
    n_in = inside.sum(axis=1)
    use = np.flatnonzero(n_in == 1)
    report.rejected = int(((feasible.sum(axis=1) > 0) & (n_in != 1)).sum())
    if len(use) == 0:
        return x, p, report
    f_idx = np.argmax(inside[use], axis=1)
    h = h_rows[f_idx]
    innov = nu[use, f_idx]
    r = np.diag(r_var[f_idx])
    s = h @ p @ h.T + r
    k = np.linalg.solve(s, h @ p).T  # P H^T S^-1 (S symmetric)
    x_new = x + k @ innov
    x_new[2] = float(geometry.wrap_angle(x_new[2]))
    i_kh = np.eye(3) - k @ h
    p_new = i_kh @ p @ i_kh.T + k @ r @ k.T  # Joseph form: stays symmetric positive
    report.used = len(use)
    return x_new, 0.5 * (p_new + p_new.T), report


@dataclass
class LocalisationResult:
    """Corrected poses ``(N, 3)``, their covariances ``(N, 3, 3)``, and the final map."""

    poses: np.ndarray
    covariances: np.ndarray
    corrections: list
    mapper: LeeRecceMapper


class Localiser:
    """Lee and Recce's localisation and map-maker together, one scan at a time (4.5.5).

    :meth:`step` corrects one scan's pose against the map of the scans before it and then
    adds the scan to the map (:attr:`mapper`). It keeps only the current estimate
    (:attr:`x`, :attr:`p`) and the last odometry, so a caller that streams a trace holds
    only what it keeps of each step. :func:`localise` is this over a whole run.

    Parameters
    ----------
    params : EkfParams, optional
        Default: ``EkfParams()``.
    """

    def __init__(self, params: EkfParams | None = None):
        self.params = params or EkfParams()
        self.mapper = LeeRecceMapper(self.params.mapper)
        self.x: np.ndarray | None = None  # the current pose estimate (m, rad; map frame)
        self.p: np.ndarray | None = None  # its covariance
        self.prev_odo: np.ndarray | None = None

    def step(self, odometry, angles, ranges):
        """Fold in the next scan: its ``odometry`` pose ``(3,)`` (m, rad), sensor
        ``angles`` (rad, robot frame) and ``ranges`` (m, NaN for no echo); never its true
        pose. Returns its corrected pose ``(3,)`` (map frame: the first scan's odometry),
        that pose's covariance ``(3, 3)`` and the correction's report, each the caller's
        to keep."""
        params = self.params
        odo = np.asarray(odometry, float)
        if self.x is None:
            self.x, self.p = odo.copy(), np.zeros((3, 3))
        else:
            self.x, self.p = predict(self.x, self.p, odometry_increment(self.prev_odo, odo),
                                     params)
        self.prev_odo = odo
        rcds = extract_rcds(angles, ranges, params.mapper.rcd_tolerance,
                            params.mapper.max_range)
        self.x, self.p, note = update(self.x, self.p, rcds, self.mapper.features, params)
        self.mapper.add_scan(self.x, angles, ranges)
        return self.x.copy(), self.p.copy(), note


def localise(scans, params: EkfParams | None = None) -> LocalisationResult:
    """Run Lee and Recce's localisation and map-maker together over a run's scans
    (:class:`Localiser` over every scan, keeping every step).

    ``scans`` are :class:`~thesis_lib.trace.Scan` in order; only their ``odometry``,
    ``angles`` and ``ranges`` are used (never ``true_pose``).

    Parameters
    ----------
    scans : iterable of Scan
    params : EkfParams, optional
        Default: ``EkfParams()``.

    Returns
    -------
    LocalisationResult
        Poses in the map frame (the first scan's odometry).
    """
    loc = Localiser(params)
    poses, covs, notes = [], [], []
    for sc in scans:
        x, p, note = loc.step(sc.odometry, sc.angles, sc.ranges)
        poses.append(x)
        covs.append(p)
        notes.append(note)
    return LocalisationResult(np.array(poses).reshape(-1, 3), np.array(covs).reshape(-1, 3, 3),
                              notes, loc.mapper)


def pose_errors(poses, truth) -> tuple[np.ndarray, np.ndarray]:
    """Position error (m) and absolute heading error (rad) of each pose against truth.

    Parameters
    ----------
    poses, truth : array_like, shape (N, 3)
        Poses ``[x, y, heading]`` (m, rad), same frame.

    Returns
    -------
    position : ndarray, shape (N,)
        Distance (m).
    heading : ndarray, shape (N,)
        ``|wrapped heading difference|`` (rad).
    """
    poses = np.asarray(poses, float).reshape(-1, 3)
    truth = np.asarray(truth, float).reshape(-1, 3)
    pos = np.hypot(*(poses[:, :2] - truth[:, :2]).T)
    head = np.abs(geometry.wrap_angle(poses[:, 2] - truth[:, 2]))
    return pos, head
