"""Beyond the thesis (9.7.1): the chapter 9 mapper with localisation inside its search.

Section 9.7.1 proposes treating the robot's poses as random variables and combining the
search for the features with a search over trajectories. This module does so by
*alternating* maximisation of one objective over the map and the poses (a coordinate
ascent, like the "E-M" search of Thrun et al. 1998 that 9.7.1 cites, with hard
assignments):

    J(poses, map) = SC_map(map; readings at poses)                         (eq. 9.4)
                    - 1/2 sum_k r_k^T Sigma_k^-1 r_k                      (odometry prior)

where ``r_k`` is the difference between the motion from pose ``k-1`` to pose ``k`` and the
odometry increment between the two scans, and ``Sigma_k`` that increment's covariance under
the robot's own encoder model (:class:`~thesis_lib.robot.arne.ArneParams`: each increment
is read as turn - drive - turn, the drive's length and heading wander and the turns' scale
errors propagated to first order; the systematic biases are counted as noise of the same
size, since a localiser does not know them).

- **Map step**: the chapter 9 mapper (:func:`thesis_lib.mapping.bayes.build`), unchanged,
  on the scans placed at the current poses: the features maximising the map score.
- **Pose step**: with the features fixed, a scan's pose maximises the sum of its readings'
  scores (equation 9.5: the sonar likelihood of the scan under the map) minus its odometry
  factors: a deterministic coarse-to-fine grid search over ``(dx, dy, dtheta)`` about the
  prediction (3 x 3 x 3 points, six levels, each half as wide: 3 cm and 2 degrees first).

The schedule: the first scan's pose is held (the map's frame, as the EKF's); a forward
pass places scan ``k`` against the map of scans ``0..k-1`` at their estimates (rebuilt
after every :attr:`LocaliseParams.rebuild_every` scans, default every scan) with the factor
to scan ``k-1``, starting from the trace's ``pose`` where there is one, else from odometry
composed onto the estimate of ``k-1``; then :attr:`LocaliseParams.sweeps` smoothing passes
(default none: they did not help, ``docs/decisions.md``) rebuild the map from every scan and
re-place each scan with both its factors; a last map step from every scan gives the map.

Several hypotheses: the forward pass is greedy, and a scan placed wrongly against a map of
few scans drags every later scan with it (the map adapts to the error), although ``J`` at
the true poses is far higher than at such an estimate. So the forward pass is run once per
:attr:`LocaliseParams.sonar_weights` (default 1 and 0.5: the scan's sonar log likelihood
in the pose step weighted by it, tempering a likelihood that treats the readings as
independent and the map as known). The first pass is kept unless a later one's ``J``
(unweighted, with its final map) is higher by more than
:attr:`LocaliseParams.switch_margin` per scan: the objective chooses, not the truth, but
only on strong evidence, because the tempered pass scores systematically higher even where
its poses are worse.

Assumptions (``docs/decisions.md``, chapter 9): a static room; the sonar at the robot's
centre; readings independent given the map and pose (9.2.1, now also across poses); the
encoder model's errors independent from step to step. Deterministic: no random numbers,
ties broken by grid order (the centre first), poses rounded to 1e-6 (m, rad) after every
step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from thesis_lib import geometry
from thesis_lib.errors import InputError
from thesis_lib.mapping import bayes
from thesis_lib.mapping.mapfile import SonarMap
from thesis_lib.robot.arne import ArneParams
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel

POSE_DIGITS = 6  # decimals (m, rad) a pose estimate is rounded to after every step


@dataclass(frozen=True)
class LocaliseParams:
    """Settings of the joint estimation (ours; the thesis has none, 9.7.1)."""

    rebuild_every: int = 1  # forward pass: the map is rebuilt after this many new scans
    sweeps: int = 0  # smoothing passes over every scan, each after a map step
    grid: int = 3  # points per axis of each level of the pose search (odd)
    xy_step: float = 0.03  # m, first-level spacing of the position search
    theta_step: float = 0.035  # rad (2 degrees), first-level spacing in heading
    levels: int = 6  # levels of the search, each a grid half as wide about the best
    sweep_scale: float = 0.5  # smoothing passes' searches start this much finer
    min_sd: float = 1e-3  # m and rad: floor on a factor's s.d. (a motion of zero)
    map_nm_max_iter: int = 50  # the maps the poses are placed against (not the final
    map_grid_min_gain: float = 3.0  # one): simplex limit, gain a grid maximum needs
    # one forward pass per weight on the scan's sonar log likelihood in the pose step
    # (tempering: the readings are not independent and the map is itself an estimate);
    # the first pass is kept unless a later one's objective J (unweighted) beats the kept
    # one's by more than switch_margin per scan (the tempered pass scores tens to ~200
    # higher at 60 scans even where its poses are worse: docs/decisions.md)
    sonar_weights: tuple[float, ...] = (1.0, 0.5)
    switch_margin: float = 5.0  # objective units (nats) per scan
    arne: ArneParams = field(default_factory=ArneParams)

    def __post_init__(self):
        if self.rebuild_every < 1:
            raise InputError("must be at least 1", field="rebuild_every")
        if self.sweeps < 0:
            raise InputError("must not be negative", field="sweeps")
        if self.grid < 3 or self.grid % 2 == 0:
            raise InputError("must be an odd number of at least 3", field="grid")
        if self.levels < 1:
            raise InputError("must be at least 1", field="levels")
        if not self.sonar_weights or min(self.sonar_weights) <= 0:
            raise InputError("must be positive numbers, at least one", field="sonar_weights")
        if self.switch_margin < 0:
            raise InputError("must not be negative", field="switch_margin")


DEFAULT_LOCALISE = LocaliseParams()


# ---- the motion prior: ARNE's encoder model -----------------------------------------------
def odometry_increment(a, b) -> np.ndarray:
    """The motion in the frame of pose ``a`` that reaches pose ``b``.

    Parameters
    ----------
    a, b : array_like (3,)
        Poses ``[x, y, theta]`` (m, m, rad).

    Returns
    -------
    numpy.ndarray (3,)
        ``[dx, dy, dtheta]`` (m, m, rad; ``dtheta`` wrapped to ``[-pi, pi)``).
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    dxy = geometry.to_robot(a, b[None, :2])[0]
    return np.array([dxy[0], dxy[1], float(geometry.wrap_angle(b[2] - a[2]))])


def _turn_drive_turn(delta) -> tuple[float, float, float]:
    """``delta`` read as turn ``t1``, drive ``d`` (negative: backwards), turn ``t2``; of
    the two readings (forwards or backwards) the one that turns less."""
    dx, dy, dth = (float(v) for v in delta)
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return 0.0, 0.0, float(geometry.wrap_angle(dth))
    t1 = math.atan2(dy, dx)
    if abs(t1) > math.pi / 2:  # a back-off: drive backwards
        t1 = float(geometry.wrap_angle(t1 + math.pi))
        d = -d
    return t1, d, float(geometry.wrap_angle(dth - t1))


def _simulate_increment(t1: float, d: float, t2: float, e: np.ndarray) -> np.ndarray:
    """The increment the robot really makes for measured ``t1, d, t2`` with errors
    ``e = [scale t1, scale d, heading wander, scale t2]`` (``SimulatedArne``'s kinematics:
    the drive's heading is the start's plus half the wander)."""
    th1 = t1 * (1.0 + e[0])
    dist = d * (1.0 + e[1])
    heading = th1 + e[2] / 2.0
    return np.array([dist * math.cos(heading), dist * math.sin(heading),
                     th1 + e[2] + t2 * (1.0 + e[3])])


def increment_covariance(delta, params: LocaliseParams = DEFAULT_LOCALISE) -> np.ndarray:
    """Covariance of an odometry increment under :class:`~thesis_lib.robot.arne.ArneParams`.

    The increment is read as turn - drive - turn (:func:`_turn_drive_turn`). Against what
    the encoders measured, a turn ``t`` is off by ``t (turn_bias + turn_sd z)``, a drive
    ``d`` by ``d (distance_bias + distance_sd z)`` and the heading wanders by
    ``drift_bias |d| + drift_sd sqrt|d| z`` during it (the controller's overshoot is
    measured, so it adds nothing); each bias is counted as a zero-mean error of its size.
    The errors go through the kinematics to first order (central differences); then
    ``min_sd**2`` is added to each variance (so no s.d. is below ``min_sd``).

    Parameters
    ----------
    delta : array_like (3,)
        The increment ``[dx, dy, dtheta]`` (m, m, rad), frame of the earlier pose.
    params : LocaliseParams
        Gives the encoder model (``arne``) and ``min_sd``.

    Returns
    -------
    numpy.ndarray (3, 3)
        The covariance (m^2, m rad, rad^2), frame of the earlier pose.
    """
    a = params.arne
    t1, d, t2 = _turn_drive_turn(delta)
    ad = abs(d)
    var = np.array([a.turn_sd ** 2 + a.turn_bias ** 2,
                    a.distance_sd ** 2 + a.distance_bias ** 2,
                    a.drift_sd ** 2 * ad + (a.drift_bias * ad) ** 2,
                    a.turn_sd ** 2 + a.turn_bias ** 2])
    h = 1e-6
    jac = np.zeros((3, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        jac[:, i] = (_simulate_increment(t1, d, t2, e) - _simulate_increment(t1, d, t2, -e)) / (
            2 * h)
    cov = jac @ np.diag(var) @ jac.T
    return cov + np.eye(3) * params.min_sd ** 2


@dataclass
class Factor:
    """One odometry factor between scans ``k - 1`` and ``k``."""

    delta: np.ndarray  # (3,) odometry increment, frame of scan k-1
    cov: np.ndarray  # (3, 3) its covariance (increment_covariance)
    info: np.ndarray  # (3, 3) the inverse


def motion_factors(scans, params: LocaliseParams = DEFAULT_LOCALISE) -> list[Factor]:
    """The odometry factor of each consecutive pair of scans, from their ``odometry``.

    Parameters
    ----------
    scans : sequence of Scan
        The scans in order (odometry poses in m, rad).
    params : LocaliseParams
        Gives the encoder model.

    Returns
    -------
    list of Factor
        ``len(scans) - 1`` factors; factor ``k - 1`` links scans ``k - 1`` and ``k``.
    """
    out = []
    for prev, nxt in zip(scans[:-1], scans[1:], strict=True):
        delta = odometry_increment(prev.odometry, nxt.odometry)
        cov = increment_covariance(delta, params)
        out.append(Factor(delta, cov, np.linalg.inv(cov)))
    return out


def factor_cost(factor: Factor, a, poses_b) -> np.ndarray:
    """``1/2 r^T Sigma^-1 r`` of the factor for pose ``a`` and each of ``poses_b``.

    ``r`` is the motion from ``a`` to ``b`` minus the odometry increment.

    Parameters
    ----------
    factor : Factor
        The odometry factor.
    a : array_like (3,)
        The earlier pose (m, m, rad).
    poses_b : array_like (P, 3)
        Candidate later poses (m, m, rad).

    Returns
    -------
    numpy.ndarray (P,)
        The costs (nats).
    """
    a = np.asarray(a, float)
    b = np.asarray(poses_b, float).reshape(-1, 3)
    rel = geometry.to_robot(a, b[:, :2])
    r = np.column_stack([rel[:, 0] - factor.delta[0], rel[:, 1] - factor.delta[1],
                         geometry.wrap_angle(b[:, 2] - a[2] - factor.delta[2])])
    return 0.5 * np.einsum("pi,ij,pj->p", r, factor.info, r)


def factor_cost_from(factor: Factor, poses_a, b) -> np.ndarray:
    """:func:`factor_cost` for each of ``poses_a`` and a fixed later pose ``b``.

    Parameters
    ----------
    factor : Factor
        The odometry factor.
    poses_a : array_like (P, 3)
        Candidate earlier poses (m, m, rad).
    b : array_like (3,)
        The later pose (m, m, rad).

    Returns
    -------
    numpy.ndarray (P,)
        The costs (nats).
    """
    pa = np.asarray(poses_a, float).reshape(-1, 3)
    b = np.asarray(b, float)
    c, s = np.cos(pa[:, 2]), np.sin(pa[:, 2])
    dx, dy = b[0] - pa[:, 0], b[1] - pa[:, 1]
    r = np.column_stack([c * dx + s * dy - factor.delta[0], -s * dx + c * dy - factor.delta[1],
                         geometry.wrap_angle(b[2] - pa[:, 2] - factor.delta[2])])
    return 0.5 * np.einsum("pi,ij,pj->p", r, factor.info, r)


# ---- the sonar likelihood of one scan under a map -------------------------------------------
def scan_scores(scan, poses, features, model: SensorModel = THESIS_MODEL,
                params: bayes.BayesParams = bayes.DEFAULT_PARAMS) -> np.ndarray:
    """A scan's log likelihood under a map at each candidate pose: its reading scores summed.

    The sum of the reading scores (equations 9.3, 9.5) of ``scan``'s readings under
    ``features``, up to a constant. Only features within reach (maximum range + margin) of
    some pose take part.

    Parameters
    ----------
    scan : Scan
        The scan (bearings in rad, ranges in m).
    poses : array_like (P, 3)
        Candidate robot poses (m, m, rad).
    features : list of dict
        The map (positions in m).
    model : SensorModel
        The chapter 8 sensor model.
    params : BayesParams
        The mapper's constants (``p_min``, ``reach_margin``).

    Returns
    -------
    numpy.ndarray (P,)
        The log likelihood at each pose (natural log).
    """
    poses = np.asarray(poses, float).reshape(-1, 3)
    ang = np.asarray(scan.angles, float)
    n = len(ang)
    if n == 0 or not features:
        return np.zeros(len(poses))
    near = _features_near(features, poses[:, :2],
                          model.max_range + params.reach_margin)
    sensor = np.empty((len(poses) * n, 3))
    sensor[:, 0] = np.repeat(poses[:, 0], n)
    sensor[:, 1] = np.repeat(poses[:, 1], n)
    sensor[:, 2] = geometry.wrap_angle(np.repeat(poses[:, 2], n) + np.tile(ang, len(poses)))
    rd = bayes.Readings(sensor, np.tile(np.asarray(scan.ranges, float), len(poses)),
                        np.zeros(len(sensor), np.int64), model, params)
    if not near:
        sc = bayes.reading_score(np.ones(len(rd)), np.ones(len(rd)), rd.censored, params.p_min)
    else:
        ge, gt = bayes.feature_bin_probabilities(rd, near)
        sc = bayes.reading_score(ge.prod(axis=1), gt.prod(axis=1), rd.censored, params.p_min)
    return sc.reshape(len(poses), n).sum(axis=1)


def _features_near(features, xy, reach: float) -> list[dict]:
    """The features whose nearest point lies within ``reach`` of any of ``xy`` (P, 2)."""
    lo, hi = xy.min(axis=0) - reach, xy.max(axis=0) + reach
    out = []
    for f in features:
        if f["kind"] == "edge":
            p = np.asarray(f["position"], float)
            pmin = pmax = p
        else:
            a, b = np.asarray(f["a"], float), np.asarray(f["b"], float)
            pmin, pmax = np.minimum(a, b), np.maximum(a, b)
        if np.all(pmax >= lo) and np.all(pmin <= hi):
            out.append(f)
    return out


def _offsets(grid: int) -> np.ndarray:
    """The (grid^3, 3) unit offsets of one level, in a fixed order (the centre first, so a
    tie keeps the current pose)."""
    h = (grid - 1) // 2
    ax = np.arange(-h, h + 1, dtype=float)
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3)
    centre = np.all(g == 0, axis=1)
    return np.vstack([g[centre], g[~centre]])


def place_scan(scan, start, features, before=None, after=None, *, prior=None,
               scale=1.0, weight: float = 1.0, model: SensorModel = THESIS_MODEL,
               bayes_params: bayes.BayesParams = bayes.DEFAULT_PARAMS,
               params: LocaliseParams = DEFAULT_LOCALISE) -> tuple[np.ndarray, float]:
    """The pose step for one scan, by a coarse-to-fine grid about ``start``.

    Maximises the scan's sonar log likelihood under ``features`` (:func:`scan_scores`,
    times ``weight``) minus the odometry factors and a Gaussian prior.

    Parameters
    ----------
    scan : Scan
        The scan.
    start : array_like (3,)
        The starting pose (m, m, rad).
    features : list of dict
        The map (positions in m).
    before, after : tuple, optional
        ``(factor, pose of the scan before)`` and ``(factor, pose of the scan after)``.
    prior : tuple, optional
        ``(mean (3,), information (3, 3))`` of a Gaussian prior on the pose.
    scale : float or array_like (3,)
        A factor (or one per axis) on ``(xy_step, xy_step, theta_step)``: the first
        level's spacing is their product (m, m, rad).
    weight : float
        Multiplies the sonar log likelihood (1: the untempered objective).
    model : SensorModel
        The chapter 8 sensor model.
    bayes_params : BayesParams
        The mapper's constants.
    params : LocaliseParams
        The search's constants.

    Returns
    -------
    pose : numpy.ndarray (3,)
        The best pose (m, m, rad), rounded to :data:`POSE_DIGITS`.
    objective : float
        Its objective (nats).
    """
    offs = _offsets(params.grid)
    best = np.asarray(start, float).copy()
    best_val = -math.inf
    step = np.array([params.xy_step, params.xy_step, params.theta_step]) * scale
    for _ in range(params.levels):
        cand = best[None, :] + offs * step[None, :]
        cand[:, 2] = geometry.wrap_angle(cand[:, 2])
        val = objective_at(scan, cand, features, before, after, prior, model, bayes_params,
                           weight)
        k = int(np.argmax(val))
        if val[k] > best_val or not math.isfinite(best_val):
            best, best_val = cand[k].copy(), float(val[k])
        step = step / 2.0
    return _round_pose(best), best_val


def objective_at(scan, cand, features, before=None, after=None, prior=None,
                 model: SensorModel = THESIS_MODEL,
                 bayes_params: bayes.BayesParams = bayes.DEFAULT_PARAMS,
                 weight: float = 1.0) -> np.ndarray:
    """The pose step's objective at each candidate pose.

    ``weight`` times :func:`scan_scores` minus the factors' costs and the Gaussian prior's.

    Parameters
    ----------
    scan : Scan
        The scan.
    cand : array_like (P, 3)
        Candidate poses (m, m, rad).
    features : list of dict
        The map (positions in m).
    before, after, prior : tuple, optional
        As :func:`place_scan`.
    model : SensorModel
        The chapter 8 sensor model.
    bayes_params : BayesParams
        The mapper's constants.
    weight : float
        Multiplies the sonar log likelihood.

    Returns
    -------
    numpy.ndarray (P,)
        The objective (nats).
    """
    val = scan_scores(scan, cand, features, model, bayes_params)
    if weight != 1.0:
        val = weight * val
    if before is not None:
        val = val - factor_cost(before[0], before[1], cand)
    if after is not None:
        val = val - factor_cost_from(after[0], cand, after[1])
    if prior is not None:
        r = cand - prior[0][None, :]
        r[:, 2] = geometry.wrap_angle(r[:, 2])
        val = val - 0.5 * np.einsum("pi,ij,pj->p", r, prior[1], r)
    return val


def _round_pose(p) -> np.ndarray:
    p = np.asarray(p, float).copy()
    p[2] = float(geometry.wrap_angle(p[2]))
    return np.round(p, POSE_DIGITS) + 0.0


# ---- the joint estimate -----------------------------------------------------------------------
@dataclass
class _Placed:
    """A scan at an estimated pose: what :func:`bayes.build` reads (``best_pose``)."""

    best_pose: np.ndarray
    angles: np.ndarray
    ranges: np.ndarray


@dataclass
class LocaliseResult:
    """The joint estimate: poses (N, 3), the final map and its workings, and timings."""

    poses: np.ndarray
    result: bayes.BayesResult
    objective: float
    maps_built: int
    timings: dict = field(default_factory=dict)

    @property
    def sonar_map(self) -> SonarMap:
        return self.result.sonar_map


def _placed(scans, poses) -> list[_Placed]:
    return [_Placed(np.asarray(p, float), s.angles, s.ranges) for s, p in zip(
        scans, poses, strict=True)]


def map_features(placed, model: SensorModel, params: bayes.BayesParams) -> list[dict]:
    """The features :func:`~thesis_lib.mapping.bayes.build` finds from ``placed``.

    The same steps (viewpoint filter, plausible features, combination) without its
    free-space grid, which the pose step does not read (impl.: about a twentieth of a
    build).

    Parameters
    ----------
    placed : sequence
        Scans with a ``best_pose`` (m, m, rad), ``angles`` (rad) and ``ranges`` (m).
    model : SensorModel
        The chapter 8 sensor model.
    params : BayesParams
        The mapper's constants.

    Returns
    -------
    list of dict
        The chosen features (positions in m).
    """
    positions = np.array([np.asarray(s.best_pose, float)[:2] for s in placed]).reshape(-1, 2)
    kept = bayes.filter_viewpoints(positions, params.filter_radius)
    readings = bayes.readings_from_scans([placed[k] for k in kept], model, params)
    if not len(readings):
        return []
    clean = [{k: v for k, v in f.items() if k != "score"}
             for f in bayes.plausible_features(readings)]
    return [clean[k] for k in bayes.combine_features(readings, clean).chosen]


def _forward_pass(scans, factors, weight: float, model: SensorModel, params: LocaliseParams,
                  bp: bayes.BayesParams, work: bayes.BayesParams) -> tuple[np.ndarray, int]:
    """One forward pass and its smoothing sweeps (module docstring) with the scans' sonar
    log likelihood weighted by ``weight`` in the pose step; returns ``(poses, maps)``."""
    n = len(scans)
    poses = np.zeros((n, 3))
    poses[0] = _round_pose(scans[0].best_pose)
    builds = 0
    features: list[dict] = []
    built_at = 0
    for k in range(1, n):
        if k - built_at >= params.rebuild_every or built_at == 0:
            features = map_features(_placed(scans[:k], poses[:k]), model, work)
            builds += 1
            built_at = k
        given = scans[k].pose
        start = (np.asarray(given, float) if given is not None
                 else geometry.compose(poses[k - 1], factors[k - 1].delta))
        poses[k], _ = place_scan(scans[k], start, features, (factors[k - 1], poses[k - 1]),
                                 None, weight=weight, model=model, bayes_params=bp,
                                 params=params)
    for _ in range(params.sweeps):
        features = map_features(_placed(scans, poses), model, work)
        builds += 1
        for k in range(1, n):
            after = (factors[k], poses[k + 1]) if k + 1 < n else None
            poses[k], _ = place_scan(scans[k], poses[k], features,
                                     (factors[k - 1], poses[k - 1]), after,
                                     scale=params.sweep_scale, weight=weight, model=model,
                                     bayes_params=bp, params=params)
    return poses, builds


def localise(scans, *, model: SensorModel | None = None,
             params: LocaliseParams | None = None,
             bayes_params: bayes.BayesParams | None = None) -> LocaliseResult:
    """Estimate every scan's pose together with the chapter 9 map (module docstring).

    Their ``odometry`` gives the motion prior, their ``pose`` (where not null) the starting
    estimate, else odometry composed from the previous estimate; ``true_pose`` is never
    read. One forward pass per :attr:`LocaliseParams.sonar_weights`; the first is returned
    unless a later one's objective ``J`` (its poses, its final map) is higher than the kept
    one's by more than :attr:`LocaliseParams.switch_margin` times the number of scans.

    Parameters
    ----------
    scans : sequence of Scan
        :class:`~thesis_lib.trace.Scan` objects in order (poses in m, rad).
    model : SensorModel, optional
        The chapter 8 sensor model (default the thesis's).
    params : LocaliseParams, optional
        The localisation's constants (default :data:`DEFAULT_LOCALISE`).
    bayes_params : BayesParams, optional
        The mapper's constants (default the thesis's).

    Returns
    -------
    LocaliseResult
        The poses (m, m, rad), the map and how they were found.
    """
    model = model or THESIS_MODEL
    params = params or DEFAULT_LOCALISE
    bp = bayes_params or bayes.DEFAULT_PARAMS
    t0 = time.perf_counter()
    n = len(scans)
    work = replace(bp, nm_max_iter=params.map_nm_max_iter,
                   grid_min_gain=params.map_grid_min_gain)
    if n == 0:
        res = bayes.build([], model=model, params=bp)
        return LocaliseResult(np.zeros((0, 3)), res, 0.0, 1, {"total": 0.0})
    factors = motion_factors(scans, params)
    builds = 0
    best = None
    passes = []
    t_fwd = t_final = 0.0
    for weight in params.sonar_weights:
        ta = time.perf_counter()
        poses, b = _forward_pass(scans, factors, weight, model, params, bp, work)
        tb = time.perf_counter()
        result = bayes.build(_placed(scans, poses), model=model, params=bp)
        obj = objective(scans, poses, result.sonar_map.features, factors, model, bp,
                        readings=result.readings)
        builds += b + 1
        t_fwd += tb - ta
        t_final += time.perf_counter() - tb
        passes.append({"sonar_weight": weight, "objective": round(obj, 6)})
        if best is None or obj > best[0] + params.switch_margin * n:
            best = (obj, poses, result, weight)
    obj, poses, result, weight = best
    result.sonar_map.extra["bayes"]["localised"] = {
        "objective": round(obj, 6), "maps_built": builds, "sweeps": params.sweeps,
        "rebuild_every": params.rebuild_every, "sonar_weight": weight, "passes": passes}
    return LocaliseResult(poses, result, obj, builds,
                          {"forward": t_fwd, "final": t_final,
                           "total": time.perf_counter() - t0})


def objective(scans, poses, features, factors, model: SensorModel = THESIS_MODEL,
              bayes_params: bayes.BayesParams = bayes.DEFAULT_PARAMS, readings=None) -> float:
    """``J``: the map score (equation 9.4) of the filtered readings at ``poses`` minus the
    odometry factors' costs (the quantity the alternation raises).

    Parameters
    ----------
    scans : sequence of Scan
        The scans.
    poses : array_like (K, 3)
        Their poses (m, m, rad).
    features : list of dict
        The map (positions in m).
    factors : list of Factor
        :func:`motion_factors` of the scans.
    model : SensorModel
        The chapter 8 sensor model.
    bayes_params : BayesParams
        The mapper's constants.
    readings : Readings, optional
        The filtered readings at ``poses``, if already built.

    Returns
    -------
    float
        ``J`` (nats).
    """
    if readings is None:
        placed = _placed(scans, poses)
        kept = bayes.filter_viewpoints(np.asarray(poses)[:, :2], bayes_params.filter_radius)
        readings = bayes.readings_from_scans([placed[k] for k in kept], model, bayes_params)
    total = bayes.map_score(readings, features)
    for k, f in enumerate(factors, start=1):
        total -= float(factor_cost(f, poses[k - 1], poses[k][None, :])[0])
    return float(total)


def build_map(scans, *, model: SensorModel | None = None,
              params: LocaliseParams | None = None,
              bayes_params: bayes.BayesParams | None = None) -> SonarMap:
    """The chapter 9 map with joint localisation (``thesis map bayes --localise``).

    Parameters
    ----------
    scans : sequence of Scan
        The scans in order (poses in m, rad).
    model : SensorModel, optional
        The chapter 8 sensor model.
    params : LocaliseParams, optional
        The localisation's constants.
    bayes_params : BayesParams, optional
        The mapper's constants.

    Returns
    -------
    SonarMap
        :func:`localise`'s map.
    """
    return localise(scans, model=model, params=params, bayes_params=bayes_params).sonar_map
