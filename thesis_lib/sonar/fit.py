"""Fitting chapter 8's sensor models to a calibration directory (sections 8.2-8.4).

The fit sees only the directory (``docs/cli.md``): environment files and traces
whose scans carry the hand-measured ``true_pose``. It knows nothing of how the data was
made and never uses the thesis's numbers; a real calibration session fits the same way.

Steps, each one function:

1. :func:`beam_test` -- which readings belong to one rough wall, one specular wall or one
   edge reflector (figure 8.2): for walls the rays 18 degrees either side of the beam
   centre must meet the same wall as the centre ray and nothing else may lie in the beam
   before it; for edges no wall or obstacle may meet those rays nearer than the edge plus
   10 cm.
2. :func:`fit_rough` -- rough walls (8.3.2): the slope-1 lines ``theta_r = theta_b -+ phi``
   (one symmetric dead zone, errata), then ``dr0`` and ``dtheta_r`` of the s.d. model.
3. :func:`fit_specular` -- specular walls (8.3.3): direct returns (within 10 cm of the
   perpendicular distance), ``ka`` by profile likelihood, a grouped-binomial logistic
   GLM of ``p`` on ``log P`` without the angle bin at ``P``'s first null, OLS of the range
   overestimate on ``(log P)^2``, ``sigma`` from the residuals.
4. :func:`fit_edge` -- sharp edges (8.4): the same on received power ``(lambda/d) P``.

Every fitted value gets a 95% interval. Too little data, no direct returns or perfect
separation raise :class:`~thesis_lib.errors.InputError` naming the directory.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import optimize, stats
from scipy.special import ndtr
from statsmodels.tools.numdiff import approx_hess
from statsmodels.tools.sm_exceptions import (
    ConvergenceWarning,
    PerfectSeparationError,
    PerfectSeparationWarning,
)

from thesis_lib import geometry, paths
from thesis_lib.errors import InputError
from thesis_lib.precision import significant
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel, log_power
from thesis_lib.trace import read_trace
from thesis_lib.world import Environment, load_environment

ROUGH, SPECULAR, EDGE = "rough", "specular", "edge"
FIRST_NULL_X = 3.831705970207512  # first zero of J1: the piston's first null (8.3.3)


@dataclass(frozen=True)
class FitParams:
    """Settings of the calibration analysis (section numbers of the thesis)."""

    beam_half_angle: float = float(np.radians(18.0))  # the beam test's rays (8.2.1, fig 8.2)
    edge_margin: float = 0.10  # m, side walls must be beyond the edge plus 10 cm (8.2.2)
    direct_window: float = 0.10  # m, a direct return lies within 10 cm (8.3.3)
    angle_bin: float = float(np.radians(1.8))  # rad, the scan's spacing groups angles (8.2)
    ka_range: tuple[float, float] = (12.0, 20.0)  # searched ka (8.3.3; 8.5.2 cites 17.2)
    ka_step: float = 0.05  # grid step before refining
    min_readings: int = 200  # fewer readings of a reflector type than this: an error
    min_direct: int = 30  # fewer direct returns than this: an error
    min_bins: int = 5  # fewer angle groups than this: an error
    min_group: int = 3  # echoes needed for a (position, angle) s.d. (figure 8.7)


@dataclass
class Interval:
    """A fitted value with its 95% interval."""

    value: float
    low: float
    high: float

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies in the interval, ends included.

        Parameters
        ----------
        x : float

        Returns
        -------
        bool
        """
        return bool(self.low <= x <= self.high)


@dataclass
class SensorFit:
    """Everything the fit found: the model, the readings it used, the curves behind it."""

    model: SensorModel
    readings: pd.DataFrame  # one row per (reading, reflector it was assigned to)
    rough: dict = field(default_factory=dict)
    specular: dict = field(default_factory=dict)
    edge: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def intervals(self) -> dict[str, Interval]:
        """``"group.key"`` -> :class:`Interval` for every fitted value.

        Returns
        -------
        dict of str to Interval
            One entry per key of ``model.ci95``, valued at the model's value.
        """
        out = {}
        for key, (lo, hi) in self.model.ci95.items():
            group, name = key.split(".")
            out[key] = Interval(float(getattr(getattr(self.model, group), name)), lo, hi)
        return out


# ---- reading the directory ------------------------------------------------------------------
def load_calibration(directory: str | Path, every: int = 1):
    """The environments and traces of a calibration directory (cli.md).

    Returns ``[(environment, trace), ...]`` sorted by trace file name, keeping every
    ``every``-th scan of each trace (subsampling for quick runs). Every trace's
    header ``environment`` must name an environment file of the folder and every scan
    must carry ``true_pose``; otherwise an :class:`InputError` names the file.

    Parameters
    ----------
    directory : str or Path
        The calibration folder: environment files (``*.json``) and traces (``*.jsonl``).
    every : int
        Keep every ``every``-th scan of each trace.

    Returns
    -------
    list of (Environment, Trace)

    Raises
    ------
    InputError
        If the folder is missing or has no traces or environments, two environments share
        a name, a trace names an environment not in the folder, or a scan lacks
        ``true_pose``.
    """
    directory = Path(directory)
    rel = paths.relative(directory)
    if not directory.is_dir():
        raise InputError("not a calibration directory (no such folder)", path=rel)
    envs: dict[str, Environment] = {}
    for f in sorted(directory.glob("*.json")):
        env = load_environment(f)
        if env.name in envs:
            raise InputError(f"a second environment named {env.name!r}", path=f,
                             field="name")
        envs[env.name] = env
    files = sorted(directory.glob("*.jsonl"))
    if not files:
        raise InputError("no traces (*.jsonl) in the calibration directory", path=rel)
    if not envs:
        raise InputError("no environment files (*.json) in the calibration directory",
                         path=rel)
    runs = []
    for f in files:
        tr = read_trace(f)
        name = tr.header.get("environment")
        if name not in envs:
            raise InputError(f"environment {name!r} is not in the folder (have: "
                             f"{', '.join(sorted(envs))})", path=f, line=1,
                             field="environment")
        for s in tr.scans:
            if s.true_pose is None:
                raise InputError("a calibration scan needs the hand-measured true_pose",
                                 path=f, line=s.line, field="true_pose")
        tr.scans = tr.scans[::every]
        runs.append((envs[name], tr))
    return runs


# ---- the beam tests of figure 8.2 ----------------------------------------------------------
def _first_hits(env: Environment, origins, headings):
    """Distance to, and index of, the first wall each ray meets; distance to the first
    cylinder. Shapes ``(N,)``; ``inf`` / -1 for none."""
    u = geometry.unit(headings)
    tw = np.full((len(origins), max(len(env.walls), 1)), np.inf)
    if env.walls:
        tw = geometry.ray_segment_distance(origins, u, env.wall_a, env.wall_b)
    wall = np.where(np.isfinite(tw).any(axis=1), np.argmin(tw, axis=1), -1)
    dwall = tw.min(axis=1)
    dcyl = np.full(len(origins), np.inf)
    if env.cylinders:
        dcyl = geometry.ray_circle_distance(origins, u, env.cylinder_centers,
                                            env.cylinder_radii).min(axis=1)
    return dwall, wall, dcyl


def _points_in_beam(sensor, points, half: float, reach) -> np.ndarray:
    """Whether any of ``points`` (M, 2) lies inside each beam (half-angle ``half``) nearer
    than ``reach`` (N,) (m). ``(N,)`` booleans."""
    if len(points) == 0:
        return np.zeros(len(sensor), dtype=bool)
    v = points[None, :, :] - sensor[:, None, :2]
    rho = np.hypot(v[..., 0], v[..., 1])
    off = geometry.wrap_angle(np.arctan2(v[..., 1], v[..., 0]) - sensor[:, 2:3])
    return ((np.abs(off) <= half) & (rho < np.asarray(reach)[:, None] - 1e-6)).any(axis=1)


def _cylinders_in_beam(env: Environment, sensor, half: float, reach) -> np.ndarray:
    if not env.cylinders:
        return np.zeros(len(sensor), dtype=bool)
    c, rad = env.cylinder_centers, env.cylinder_radii
    v = c[None] - sensor[:, None, :2]
    rho = np.hypot(v[..., 0], v[..., 1])
    off = geometry.wrap_angle(np.arctan2(v[..., 1], v[..., 0]) - sensor[:, 2:3])
    widen = np.arcsin(np.clip(rad[None] / np.maximum(rho, 1e-9), 0, 1))
    return ((np.abs(off) <= half + widen)
            & (rho - rad[None] < np.asarray(reach)[:, None])).any(axis=1)


def beam_test(env: Environment, sensor, params: FitParams = FitParams(), reflectors=None):
    """Assign readings to the one reflector that made them, by the tests of figure 8.2.

    Parameters
    ----------
    env : Environment
        The room (m, room frame).
    sensor : array_like, shape (N, 3)
        Sensor poses ``[x, y, beam heading]`` (m, rad, room frame).
    params : FitParams
        Gives ``beam_half_angle`` (rad) and ``edge_margin`` (m).
    reflectors : list of Edge, optional
        ``env.edge_reflectors()``, if already computed.

    Returns
    -------
    walls : dict of ndarray, each shape (N,)
        ``wall`` (index, -1 where the reading fails the test),
        ``d`` (perpendicular distance, m) and ``theta`` (incidence ``theta_b``, rad).
        A reading passes when the rays at +-``beam_half_angle`` meet the same wall as the
        centre ray, first, and no cylinder or edge reflector (listed, free wall end or
        convex corner) lies inside the beam before that wall (8.2.1). Walls of surface
        ``unknown`` are never assigned.
    edges : dict of ndarray, each shape (N,)
        ``edge`` (index into the listed edges, -1 for none),
        ``d`` (distance, m) and ``theta`` (off-axis angle, rad). A reading belongs to a
        listed edge ahead of the beam (``|theta| < 90 deg``) when none of the three rays
        meets a wall or cylinder nearer than the edge plus ``edge_margin`` and no other
        edge reflector lies in the beam that near (8.2.2). Edges that walls make are not
        used: their walls always stand beside them.
    """
    s = np.asarray(sensor, dtype=float).reshape(-1, 3)
    n = len(s)
    h = params.beam_half_angle
    hits = [_first_hits(env, s[:, :2], s[:, 2] + k * h) for k in (-1, 0, 1)]
    dw = np.stack([x[0] for x in hits])
    ww = np.stack([x[1] for x in hits])
    dc = np.stack([x[2] for x in hits])
    if reflectors is None:
        reflectors = env.edge_reflectors()
    points = np.array([e.position for e in reflectors], float).reshape(-1, 2)
    # ---- walls
    same = (ww[0] >= 0) & (ww[0] == ww[1]) & (ww[1] == ww[2]) & (dc > dw).all(axis=0)
    wall = np.where(same, ww[1], -1)
    if env.walls:
        surf = np.array([w.surface for w in env.walls])
        wall = np.where((wall >= 0) & (surf[np.maximum(wall, 0)] != "unknown"), wall, -1)
        reach = dw.max(axis=0)
        crowded = (_points_in_beam(s, points, h, reach)
                   | _cylinders_in_beam(env, s, h, reach))
        wall = np.where(crowded, -1, wall)
    d = np.full(n, np.nan)
    th = np.full(n, np.nan)
    ok = wall >= 0
    if ok.any():
        from thesis_lib.sonar.model import wall_incidence

        dd, tb, _ = wall_incidence(s[ok], env.wall_a, env.wall_b)
        k = wall[ok]
        d[ok] = dd[np.arange(len(k)), k]
        th[ok] = tb[np.arange(len(k)), k]
    walls = {"wall": wall, "d": d, "theta": th}
    # ---- edges
    listed = [i for i, e in enumerate(reflectors) if e.source == "listed"]
    edge = np.full(n, -1)
    ed = np.full(n, np.nan)
    et = np.full(n, np.nan)
    taken = np.zeros(n, dtype=bool)
    for j, i in enumerate(listed):
        v = points[i] - s[:, :2]
        rho = np.hypot(v[:, 0], v[:, 1])
        theta = geometry.wrap_angle(s[:, 2] - np.arctan2(v[:, 1], v[:, 0]))
        reach = rho + params.edge_margin
        clear = (dw > reach).all(axis=0) & (dc > reach).all(axis=0)
        others = np.delete(points, i, axis=0)
        clear &= ~_points_in_beam(s, others, h, np.broadcast_to(reach, (n,)))
        mine = clear & (np.abs(theta) < np.pi / 2)
        twice = mine & taken  # two listed edges pass: the reading is ambiguous
        edge = np.where(twice, -1, np.where(mine & ~taken, j, edge))
        ed = np.where(mine & ~taken, rho, ed)
        et = np.where(mine & ~taken, theta, et)
        taken |= mine
    edges = {"edge": edge, "d": np.where(edge >= 0, ed, np.nan),
             "theta": np.where(edge >= 0, et, np.nan)}
    return walls, edges


def readings_table(runs, params: FitParams = FitParams()) -> pd.DataFrame:
    """One row per reading that passes a beam test, for the reflector it belongs to.

    Columns: ``trace`` (file stem), ``environment``, ``scan`` (index in the trace),
    ``bearing`` (index in the scan), ``position`` (trace and pose, for grouping),
    ``kind`` (rough, specular, edge), ``feature`` (its id), ``d`` (m), ``theta`` (rad),
    ``r`` (m, NaN = no echo).

    Parameters
    ----------
    runs : list of (Environment, Trace)
        From :func:`load_calibration`; each scan's ``true_pose`` places the sensor.
    params : FitParams
        The beam tests' settings (:func:`beam_test`).

    Returns
    -------
    pandas.DataFrame
        The columns above, one row per (reading, reflector); empty with those columns when
        no reading passes.
    """
    frames = []
    reflectors: dict[int, list] = {}  # edge_reflectors() once per room
    for env, tr in runs:
        if not tr.scans:
            continue
        rows = []
        for k, sc in enumerate(tr.scans):
            pose = sc.true_pose
            m = len(sc.angles)
            rows.append(np.column_stack([np.full(m, k), np.arange(m),
                                         np.tile(pose, (m, 1)), pose[2] + sc.angles,
                                         sc.ranges]))
        a = np.vstack(rows)
        sensor = a[:, [2, 3, 5]]
        # the beam tests depend only on the sensor pose: test each distinct one once
        uniq, inv = np.unique(np.round(sensor, 9), axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        if id(env) not in reflectors:
            reflectors[id(env)] = env.edge_reflectors()
        walls, edges = beam_test(env, uniq, params, reflectors[id(env)])
        pos = [f"{tr.path.stem}:{x:.3f},{y:.3f}" for x, y in np.round(a[:, 2:4], 3)]
        base = pd.DataFrame({"trace": tr.path.stem, "environment": env.name,
                             "scan": a[:, 0].astype(int), "bearing": a[:, 1].astype(int),
                             "position": pos, "r": a[:, 6]})
        w = walls["wall"][inv]
        ok = w >= 0
        if ok.any():
            surf = np.array([x.surface for x in env.walls])
            ids = np.array([x.id for x in env.walls])
            f = base[ok].copy()
            f["kind"] = surf[w[ok]]
            f["feature"] = ids[w[ok]]
            f["d"] = walls["d"][inv][ok]
            f["theta"] = walls["theta"][inv][ok]
            frames.append(f)
        e = edges["edge"][inv]
        ok = e >= 0
        if ok.any():
            ids = np.array([x.id for x in env.edges])
            f = base[ok].copy()
            f["kind"] = EDGE
            f["feature"] = ids[e[ok]]
            f["d"] = edges["d"][inv][ok]
            f["theta"] = edges["theta"][inv][ok]
            frames.append(f)
    cols = ["trace", "environment", "scan", "bearing", "position", "kind", "feature", "d",
            "theta", "r"]
    if not frames:
        return pd.DataFrame({c: [] for c in cols})
    return pd.concat(frames, ignore_index=True)[cols]


def direct_returns(r, d, window: float) -> np.ndarray:
    """A *direct return* is an echo within ``window`` (m) of the distance ``d`` (8.3.3).

    Parameters
    ----------
    r : array_like
        Readings (m); NaN for no echo.
    d : array_like
        Distance to the reflector (m), broadcast with ``r``.
    window : float
        Half-width of the band (m; :attr:`FitParams.direct_window`).

    Returns
    -------
    ndarray of bool
        True for a direct return.
    """
    r = np.asarray(r, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (np.abs(r - np.asarray(d)) <= window + 1e-9)


def angle_bins(theta, step: float) -> np.ndarray:
    """Index of the ``step``-wide bin of ``|theta|`` (bin k is centred on ``k * step``).

    Parameters
    ----------
    theta : array_like
        Angles (rad).
    step : float
        Bin width (rad).

    Returns
    -------
    ndarray of int, shape of ``theta``
    """
    return np.rint(np.abs(np.asarray(theta, dtype=float)) / step).astype(int)


# ---- rough walls (8.3.2) -----------------------------------------------------------------
def return_angle_from_range(d, r) -> np.ndarray:
    """``theta_r = arccos(d / r)`` (figure 8.5), NaN where there is no echo, 0 if ``r < d``.

    Parameters
    ----------
    d : array_like
        Perpendicular distance to the wall (m).
    r : array_like
        Readings (m), broadcast with ``d``.

    Returns
    -------
    ndarray
        ``theta_r`` (rad, in [0, pi/2]).
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.arccos(np.clip(np.asarray(d) / np.asarray(r), -1.0, 1.0))


def dead_zone(theta_b, phi):
    """``theta_r`` of equation 8.1 and its derivative with respect to ``phi``.

    Parameters
    ----------
    theta_b : array_like
        Incidence: beam centre minus the wall normal (rad).
    phi : float
        Dead zone half-width (rad).

    Returns
    -------
    theta_r : ndarray
        Return angle (rad), shape of ``theta_b``.
    dtheta_r : ndarray
        ``d theta_r / d phi``: ``-sign(theta_b)`` outside the dead zone, 0 inside.
    """
    tb = np.asarray(theta_b, dtype=float)
    out = np.abs(tb) > phi
    tr = np.where(out, tb - np.sign(tb) * phi, 0.0)
    return tr, np.where(out, -np.sign(tb), 0.0)


def fit_phi(d, theta_b, r, weights=None, phi_max: float = 0.5) -> Interval:
    """``phi`` of equation 8.1: the slope-1 lines ``theta_r = theta_b -+ phi`` (figure 8.6)
    fitted jointly on both sides, by (weighted) least squares on the ranges they predict,
    ``r = d / cos(theta_r)``.

    The residuals are taken on ``r``, where the noise is, not on ``arccos(d / r)``: near
    normal incidence that transform is so steep that one 1 cm bin moves ``theta_r`` by
    ~10 degrees at d = 40 cm, and its noise is lopsided, which would bias the intercepts.
    The interval comes from the weighted regression of the residuals on the derivative
    of the prediction (Gauss-Newton linearisation, statsmodels WLS).

    Parameters
    ----------
    d : array_like, shape (N,)
        Perpendicular distance to the wall (m).
    theta_b : array_like, shape (N,)
        Incidence (rad).
    r : array_like, shape (N,)
        Readings (m), all echoes.
    weights : array_like, shape (N,), optional
        Least-squares weights (:func:`fit_rough` gives inverse variances, m^-2); equal
        when omitted.
    phi_max : float
        Upper end of the grid searched for ``phi`` (rad).

    Returns
    -------
    Interval
        ``phi`` (rad) with its 95% interval.
    """
    d, tb, r = (np.asarray(x, dtype=float) for x in (d, theta_b, r))
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)

    def sse(phi):
        tr, _ = dead_zone(tb, phi)
        return float(np.sum(w * (r - d / np.cos(tr)) ** 2))

    grid = np.linspace(0.0, phi_max, 101)
    k = int(np.argmin([sse(g) for g in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    phi = float(optimize.minimize_scalar(sse, bounds=(lo, hi), method="bounded",
                                         options={"xatol": 1e-7}).x)
    tr, dtr = dead_zone(tb, phi)
    jac = d * np.sin(tr) / np.cos(tr) ** 2 * dtr
    res = r - d / np.cos(tr)
    fit = sm.WLS(res, jac[:, None], weights=w).fit()
    half = float(fit.bse[0] * stats.t.ppf(0.975, max(fit.df_resid, 1)))
    return Interval(phi + float(fit.params[0]), phi - half, phi + half)


def rough_sigma_regressor(d, theta_r) -> np.ndarray:
    """``d |sin theta_r| / cos^2 theta_r`` (m): the s.d. model's slope term (8.3.2).

    Parameters
    ----------
    d : array_like
        Perpendicular distance (m).
    theta_r : array_like
        Return angle (rad).

    Returns
    -------
    ndarray
        The regressor (m), ``d`` and ``theta_r`` broadcast.
    """
    c = np.cos(theta_r)
    return np.asarray(d) * np.abs(np.sin(theta_r)) / (c * c)


def fit_rough_ml(d, theta_b, r, lo, hi, start, resolution: float):
    """``phi``, ``dr0`` and ``dtheta_r`` of the rough-wall model (equation 8.1, 8.3.2) by
    maximum likelihood on the binned readings.

    Each reading ``r`` (m) is a 1 cm bin of a normal with mean ``d / cos theta_r`` and
    s.d. ``dr0 + dtheta_r d |sin theta_r| / cos^2 theta_r``, truncated to the readings the
    analysis keeps: the bins between the edges ``lo`` and ``hi`` (m), the band around the
    mean cut at the sensor's maximum range. Fitting the bins, not per-group s.d.'s
    (figure 8.7), matters: at ``sigma = 0.5 cm`` the 1 cm binning alone adds ~15% to a
    sample s.d. (Sheppard), an s.d. of a few readings is biased low, and at oblique
    incidence the band and the maximum range cut the spread; regressing raw s.d.'s would
    miss the truth by more than its own interval. ``start`` is ``(phi, dr0, dtheta_r)``.
    Intervals from the observed information (numerical Hessian). Returns three
    :class:`Interval`.

    Parameters
    ----------
    d, theta_b, r : array_like, shape (N,)
        Perpendicular distance (m), incidence (rad) and reading (m) of each echo.
    lo, hi : array_like, shape (N,)
        Edges of each reading's kept range (m).
    start : tuple of float
        Starting ``(phi, dr0, dtheta_r)`` (rad, m, rad).
    resolution : float
        Width of a range bin (m).

    Returns
    -------
    phi, dr0, dtheta_r : Interval
        Each with its 95% interval (rad, m, rad); NaN limits if the Hessian is singular.
    """
    d, tb, r, lo, hi = (np.asarray(v, dtype=float) for v in (d, theta_b, r, lo, hi))
    h = resolution / 2

    def nll(theta):
        phi, dr0, dth = theta
        tr, _ = dead_zone(tb, phi)
        c = np.cos(tr)
        mu = d / c
        sigma = dr0 + dth * d * np.abs(np.sin(tr)) / (c * c)
        if phi < 0 or np.any(sigma <= 1e-6):
            return 1e12
        pr = ndtr((r + h - mu) / sigma) - ndtr((r - h - mu) / sigma)
        acc = ndtr((hi - mu) / sigma) - ndtr((lo - mu) / sigma)
        return -float(np.sum(np.log(np.maximum(pr, 1e-300))
                             - np.log(np.maximum(acc, 1e-300))))

    x0 = np.asarray(start, dtype=float)
    simplex = np.vstack([x0, x0 * [1.05, 1, 1], x0 * [1, 1.1, 1], x0 * [1, 1, 1.1]])
    best = optimize.minimize(nll, x0, method="Nelder-Mead",
                             options={"xatol": 1e-9, "fatol": 1e-7, "maxiter": 6000,
                                      "initial_simplex": simplex})
    theta = best.x
    with np.errstate(all="ignore"):
        hess = approx_hess(theta, nll)
    try:
        se = np.sqrt(np.diag(np.linalg.inv(hess)))
    except np.linalg.LinAlgError:
        se = np.full(3, np.nan)
    z = stats.norm.ppf(0.975)
    return tuple(Interval(float(t), float(t - z * e), float(t + z * e))
                 for t, e in zip(theta, se, strict=True))


def fit_rough(df: pd.DataFrame, resolution: float, params: FitParams = FitParams(),
              where: str = "", *, max_range: float) -> dict:
    """The rough-wall model (8.3.2, 8.5.1) from the rough-wall rows of :func:`readings_table`.

    ``p = 1`` is checked, not fitted: of the readings whose fitted mean range is within
    reach (below ``max_range - direct_window``), the fraction that fall in the band within
    ``direct_window`` of that mean is reported as ``p_band`` (figure 8.4A's "all readings
    fit into one of these bands").

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`readings_table` for one reflector type (``d`` in m, ``theta`` in rad,
        ``r`` in m, NaN for no echo).
    resolution : float
        Width of a range bin (m).
    params : FitParams
        ``direct_window`` (m) and ``min_readings``.
    where : str
        The data's source, named in errors.
    max_range : float
        The sensor's maximum range (m): no echo.

    Returns
    -------
    dict
        ``phi``, ``dr0``, ``dtheta_r`` (:class:`Interval`; rad, m, rad), counts
        ``readings``, ``echoes``, ``in_reach``, the fraction ``p_band`` and
        ``intercepts``: ``phi`` fitted on each side of the normal alone
        (``negative``, ``positive``).

    Raises
    ------
    InputError
        With fewer echoes than ``min_readings``, fewer than 10 readings beyond 10 degrees
        on either side of normal incidence, or a likelihood with no finite intervals.
    """
    n = len(df)
    echo = df[np.isfinite(df["r"])]
    if len(echo) < params.min_readings:
        raise InputError(f"too few rough-wall readings pass the beam test ({len(echo)} echoes;"
                         f" need {params.min_readings})", path=where)
    d, tb, r = echo["d"].to_numpy(), echo["theta"].to_numpy(), echo["r"].to_numpy()
    oblique = np.abs(tb) > np.radians(10)
    if (tb[oblique] > 0).sum() < 10 or (tb[oblique] < 0).sum() < 10:
        raise InputError("cannot fit phi: rough-wall readings beyond 10 degrees of normal "
                         "incidence are needed on both sides", path=where)
    phi0 = fit_phi(d, tb, r).value
    mu0 = d / np.cos(dead_zone(tb, phi0)[0])
    band = np.abs(r - mu0) <= params.direct_window + 1e-9
    d, tb, r, mu0 = d[band], tb[band], r[band], mu0[band]
    # the kept readings' bins: within the band around mu0 and below the maximum range
    lo = np.ceil((mu0 - params.direct_window) / resolution - 1e-6) * resolution
    hi = np.floor((mu0 + params.direct_window) / resolution + 1e-6) * resolution
    top = (np.round(max_range / resolution) - 1) * resolution
    lo, hi = lo - resolution / 2, np.minimum(hi, top) + resolution / 2
    start = (max(phi0, 1e-3), max(1.4826 * np.median(np.abs(r - mu0)), resolution / 4),
             0.01)
    phi, dr0, dth = fit_rough_ml(d, tb, r, lo, hi, start, resolution)
    if not all(np.isfinite([v.low, v.high]).all() for v in (phi, dr0, dth)):
        raise InputError("the rough-wall likelihood has no finite intervals (too little "
                         "spread in distance and angle?)", path=where)
    tr, _ = dead_zone(tb, phi.value)
    x = rough_sigma_regressor(d, tr)
    tr_all, _ = dead_zone(df["theta"].to_numpy(), phi.value)
    mu_all = df["d"].to_numpy() / np.cos(tr_all)
    reach = mu_all <= max_range - params.direct_window
    in_band = direct_returns(df["r"].to_numpy(), mu_all, params.direct_window) & reach
    p_band = float(in_band.sum() / max(reach.sum(), 1))
    sides = {}
    for name, sel in (("negative", tb < 0), ("positive", tb > 0)):
        sides[name] = fit_phi(d[sel], tb[sel], r[sel],
                              weights=1.0 / np.maximum(dr0.value + dth.value * x[sel],
                                                       1e-4) ** 2)
    return {"phi": phi, "dr0": dr0, "dtheta_r": dth, "readings": n, "echoes": len(echo),
            "in_reach": int(reach.sum()), "p_band": p_band,
            "intercepts": sides}


def rough_sd_table(df: pd.DataFrame, phi: float, min_group: int) -> pd.DataFrame:
    """Per-(position, angle) mean and s.d. of rough-wall ranges, as figure 8.7 plots them.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`readings_table` for one reflector type (``d`` in m, ``theta`` in rad,
        ``r`` in m, NaN for no echo).
    phi : float
        Dead zone half-width (rad).
    min_group : int
        Fewest echoes a group needs (``FitParams.min_group`` holds figure 8.7's 3).

    Returns
    -------
    pandas.DataFrame
        One row per group: ``position``, ``bearing``, ``d`` (m), ``theta`` (rad), ``n``,
        ``mean`` and ``sd`` of the range (m), ``theta_r`` (rad) and the regressor ``x``
        (m; :func:`rough_sigma_regressor`).
    """
    echo = df[np.isfinite(df["r"])]
    g = echo.groupby(["position", "bearing"], sort=True).agg(
        d=("d", "mean"), theta=("theta", "mean"), n=("r", "size"), mean=("r", "mean"),
        sd=("r", "std"))
    g = g[g["n"] >= min_group].reset_index()
    g["theta_r"] = dead_zone(g["theta"].to_numpy(), phi)[0]
    g["x"] = rough_sigma_regressor(g["d"].to_numpy(), g["theta_r"].to_numpy())
    return g


# ---- specular walls and edges (8.3.3, 8.4) ---------------------------------------------
def first_null(ka: float) -> float:
    """Angle (rad) of the piston's first null, ``arcsin(3.8317 / ka)`` (8.3.3).

    Parameters
    ----------
    ka : float
        Wavenumber times piston radius.

    Returns
    -------
    float
        The null's off-axis angle (rad); pi/2 when ``ka`` is too small to have one.

    Examples
    --------
    >>> round(float(np.degrees(first_null(15.5))), 1)
    14.3
    """
    return float(np.arcsin(min(FIRST_NULL_X / ka, 1.0)))


def _glm(x, succ, fail, where: str):
    """Grouped-binomial logistic regression of ``p`` on ``x`` (statsmodels GLM)."""
    X = sm.add_constant(np.asarray(x, dtype=float), has_constant="add")
    endog = np.column_stack([succ, fail]).astype(float)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PerfectSeparationWarning)
        warnings.simplefilter("error", ConvergenceWarning)
        warnings.simplefilter("error", RuntimeWarning)
        try:
            res = sm.GLM(endog, X, family=sm.families.Binomial()).fit()
        except (PerfectSeparationError, PerfectSeparationWarning) as exc:
            raise InputError(f"perfect separation in the logistic fit of p on log power "
                             f"({exc}); the data cannot pin alpha and beta", path=where) from None
        except (ConvergenceWarning, RuntimeWarning, np.linalg.LinAlgError) as exc:
            raise InputError(f"the logistic fit of p on log power did not converge ({exc})",
                             path=where) from None
    if not np.all(np.isfinite(res.bse)):
        raise InputError("the logistic fit of p on log power has no finite intervals",
                         path=where)
    return res


def _binomial_saturated(succ, n) -> float:
    """Log-likelihood of a binomial group at its own best ``p`` (kernel only)."""
    succ, n = np.asarray(succ, float), np.asarray(n, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = succ / n
        t1 = np.where(succ > 0, succ * np.log(p), 0.0)
        t2 = np.where(n - succ > 0, (n - succ) * np.log(1 - p), 0.0)
    return float(np.sum(t1 + t2))


def _binomial_kernel(succ, n, eta) -> float:
    succ, n = np.asarray(succ, float), np.asarray(n, float)
    return float(np.sum(succ * (-np.logaddexp(0, -eta)) + (n - succ) * (-np.logaddexp(0, eta))))


def _logistic_profile(ka, theta, succ, n, step, floor, exclude_null: bool):
    """Log-likelihood of the best logistic fit on ``log P_ka``; the excluded null bin (if
    any) keeps its own free ``p`` so every ``ka`` scores the same data."""
    lp = log_power(theta, ka, floor)
    keep = np.ones(len(theta), dtype=bool)
    ll_out = 0.0
    if exclude_null:
        keep = angle_bins(theta, step) != angle_bins(first_null(ka), step)
        ll_out = _binomial_saturated(succ[~keep], n[~keep])
    X = sm.add_constant(lp[keep], has_constant="add")
    endog = np.column_stack([succ[keep], n[keep] - succ[keep]]).astype(float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = sm.GLM(endog, X, family=sm.families.Binomial()).fit()
        except (PerfectSeparationError, np.linalg.LinAlgError, ValueError):
            return -np.inf
    eta = res.params[0] + res.params[1] * lp[keep]
    return _binomial_kernel(succ[keep], n[keep], eta) + ll_out


def choose_ka(theta, succ, n, params: FitParams = FitParams(), *, floor: float):
    """``ka`` (8.3.3) by profile likelihood, with its 95% interval.

    The thesis chose ``ka`` so the peaks and troughs of the measured return probability
    line up with those of ``P(theta)``. Here that is made a likelihood: for each ``ka`` on
    a grid (``ka_range``, ``ka_step``, then refined) the grouped-binomial logistic GLM of
    ``p`` on ``log P_ka(theta)`` is fitted and its binomial log-likelihood kept; the best
    ``ka`` maximises it. The likelihood, not a correlation of empirical ``p`` with
    ``log P``, because it weighs each angle by its number of readings and is the very
    criterion the GLM itself uses, so ``ka`` and ``(alpha, beta)`` are one maximum-
    likelihood fit. The angle bin nearest each ``ka``'s first null (the thesis's outlier,
    14.4 degrees for 15.5) is given its own free probability, so all ``ka`` are scored on
    the same readings. The interval is where twice the log-likelihood drop stays below
    the chi-squared(1) 95% point (3.84).

    Parameters
    ----------
    theta : array_like, shape (G,)
        Mean incidence angle of each angle group (rad).
    succ, n : array_like, shape (G,)
        Direct returns and readings per group.
    params : FitParams
        ``ka_range``, ``ka_step`` and ``angle_bin`` (rad).
    floor : float
        Floor of ``P`` before its log (:attr:`SensorModel.power_floor`).

    Returns
    -------
    ka : Interval or None
        The best ``ka`` and its interval; None if no ``ka`` on the grid gives a fit.
    grid : ndarray
        The ``ka`` grid.
    profile : ndarray, shape of ``grid``
        The log-likelihood at each grid value (``-inf`` where the GLM fails).
    """
    theta, succ, n = (np.asarray(v, dtype=float) for v in (theta, succ, n))
    lo, hi = params.ka_range
    grid = np.arange(lo, hi + params.ka_step / 2, params.ka_step)

    def ll(k):
        return _logistic_profile(k, theta, succ, n, params.angle_bin, floor, True)

    prof = np.array([ll(k) for k in grid])
    if not np.isfinite(prof).any():
        return None, grid, prof
    i = int(np.nanargmax(np.where(np.isfinite(prof), prof, -np.inf)))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    ref = optimize.minimize_scalar(lambda k: -ll(k), bounds=(a, b), method="bounded",
                                   options={"xatol": 1e-4})
    best, llmax = (float(ref.x), -float(ref.fun)) if -ref.fun >= prof[i] else (grid[i], prof[i])
    cut = llmax - stats.chi2.ppf(0.95, 1) / 2
    # the connected run of grid points around the maximum
    j0 = j1 = int(np.argmin(np.abs(grid - best)))
    while j0 - 1 >= 0 and prof[j0 - 1] >= cut:
        j0 -= 1
    while j1 + 1 < len(grid) and prof[j1 + 1] >= cut:
        j1 += 1

    def edge(inside_k, outside_k):
        f = lambda k: ll(k) - cut  # noqa: E731
        try:
            return float(optimize.brentq(f, outside_k, inside_k, xtol=1e-4))
        except ValueError:
            return float(inside_k)

    low = edge(min(grid[j0], best), grid[j0 - 1]) if j0 > 0 else float(grid[0])
    high = edge(max(grid[j1], best), grid[j1 + 1]) if j1 + 1 < len(grid) else float(grid[-1])
    return Interval(best, min(low, best), max(high, best)), grid, prof


def fit_overestimate(x, delta, resolution: float, where: str = "", what: str = ""):
    """``delta_mu = eta + zeta x^2`` by OLS (8.3.3; 8.4 with received power), and ``sigma``
    as the residual s.d. (figures 8.10C, 8.11C).

    ``x`` is log power per direct return, ``delta`` its range minus the distance (m).
    The residual variance is corrected for the 1 cm bins (Sheppard: minus
    ``resolution^2 / 12``), which otherwise inflate a ~1 cm s.d. by several percent; its
    interval is the chi-squared one. Returns ``(eta, zeta, sigma)`` as :class:`Interval`.

    Parameters
    ----------
    x : array_like, shape (N,)
        Log power of each direct return (natural log).
    delta : array_like, shape (N,)
        Range minus distance (m).
    resolution : float
        Width of a range bin (m).
    where, what : str
        Source and reflector type, named in errors.

    Returns
    -------
    eta, zeta, sigma : Interval
        Offset (m), coefficient of ``x^2`` (m) and residual s.d. (m), each with its 95%
        interval.

    Raises
    ------
    InputError
        If the regression's intervals are not finite.
    """
    x = np.asarray(x, dtype=float)
    X = sm.add_constant(x * x, has_constant="add")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = sm.OLS(np.asarray(delta, dtype=float), X).fit()
    ci = res.conf_int(0.05)
    if not np.all(np.isfinite(ci)):
        raise InputError(f"the {what} range regression is degenerate (all direct returns at "
                         "one power?)", path=where)
    eta = Interval(float(res.params[0]), float(ci[0, 0]), float(ci[0, 1]))
    zeta = Interval(float(res.params[1]), float(ci[1, 0]), float(ci[1, 1]))
    dof = res.df_resid
    s2 = res.ssr / dof
    q = resolution ** 2 / 12.0

    def corrected(v):
        return float(np.sqrt(max(v - q, 1e-12)))

    lo = corrected(res.ssr / stats.chi2.ppf(0.975, dof))
    hi = corrected(res.ssr / stats.chi2.ppf(0.025, dof))
    return eta, zeta, Interval(corrected(s2), lo, hi)


def empirical_curves(df: pd.DataFrame, x_of, step: float, window: float,
                     by_distance: bool = False) -> pd.DataFrame:
    """Grand averages per angle bin (figures 8.9, 8.10, 8.11): readings, direct returns,
    ``p``, mean and s.d. of ``delta_mu`` (m), and the log power ``x`` of the bin.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`readings_table` for one reflector type (``d`` in m, ``theta`` in rad,
        ``r`` in m, NaN for no echo).
    x_of : callable
        ``x_of(theta, d)``: log power from mean angle (rad) and distance (m) arrays.
    step : float
        Width of the angle bins (rad).
    window : float
        Half-width of the direct-return band (m).
    by_distance : bool
        Also group by distance (to the cm), as edges need.

    Returns
    -------
    pandas.DataFrame
        One row per group: ``bin`` (and ``d_key``), mean ``|theta|`` (rad), ``d`` (m),
        ``n``, ``direct``, ``delta_mean`` and ``delta_sd`` (m), ``p`` and ``x``.
    """
    t = df.copy()
    t["bin"] = angle_bins(t["theta"], step)
    t["direct"] = direct_returns(t["r"], t["d"], window)
    t["delta"] = np.where(t["direct"], t["r"] - t["d"], np.nan)
    keys = ["bin", "d_key"] if by_distance else ["bin"]
    if by_distance:
        t["d_key"] = np.round(t["d"], 2)
    g = t.groupby(keys, sort=True).agg(
        theta=("theta", lambda v: float(np.mean(np.abs(v)))), d=("d", "mean"),
        n=("r", "size"), direct=("direct", "sum"), delta_mean=("delta", "mean"),
        delta_sd=("delta", "std")).reset_index()
    g["p"] = g["direct"] / g["n"]
    g["x"] = x_of(g["theta"].to_numpy(), g["d"].to_numpy())
    return g


def fit_specular(df: pd.DataFrame, resolution: float, params: FitParams = FitParams(), *,
                 floor: float, where: str = "") -> dict:
    """The specular-wall model (8.3.3, equation 8.2) from the specular rows.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`readings_table` for one reflector type (``d`` in m, ``theta`` in rad,
        ``r`` in m, NaN for no echo).
    resolution : float
        Width of a range bin (m).
    params : FitParams
    floor : float
        Floor of ``P`` before its log.
    where : str
        The data's source, named in errors.

    Returns
    -------
    dict
        ``ka``, ``alpha``, ``beta``, ``eta``, ``zeta``, ``sigma`` (:class:`Interval`;
        ``eta``, ``zeta``, ``sigma`` in m), counts ``readings`` and ``direct``, the left-out
        angle ``outlier_bin_deg`` (degrees), and ``ka_grid``, ``ka_profile``
        (:func:`choose_ka`).

    Raises
    ------
    InputError
        With too few readings, direct returns or angle bins (``params``), when no ``ka``
        gives a fit, or when a regression fails (:func:`fit_overestimate`).
    """
    if len(df) < params.min_readings:
        raise InputError(f"too few specular-wall readings pass the beam test ({len(df)}; "
                         f"need {params.min_readings})", path=where)
    direct = direct_returns(df["r"], df["d"], params.direct_window)
    if direct.sum() < params.min_direct:
        raise InputError(f"{'no' if direct.sum() == 0 else 'too few'} direct returns from "
                         f"specular walls ({int(direct.sum())}; need {params.min_direct})",
                         path=where)
    th = np.abs(df["theta"].to_numpy())
    b = angle_bins(th, params.angle_bin)
    bins = np.unique(b)
    if len(bins) < params.min_bins:
        raise InputError(f"specular readings cover only {len(bins)} angle bins (need "
                         f"{params.min_bins})", path=where)
    gth = np.array([th[b == k].mean() for k in bins])
    gn = np.array([(b == k).sum() for k in bins], float)
    gs = np.array([direct[b == k].sum() for k in bins], float)
    ka, grid, prof = choose_ka(gth, gs, gn, params, floor=floor)
    if ka is None:
        raise InputError("no ka in the searched range gives a logistic fit", path=where)
    null_bin = angle_bins(first_null(ka.value), params.angle_bin)
    r_minus_d = df["r"].to_numpy() - df["d"].to_numpy()

    def given_ka(k):
        keep = bins != null_bin
        res = _glm(log_power(gth, k, floor)[keep], gs[keep], gn[keep] - gs[keep], where)
        ci = res.conf_int(0.05)
        alpha = Interval(float(res.params[0]), float(ci[0, 0]), float(ci[0, 1]))
        beta = Interval(float(res.params[1]), float(ci[1, 0]), float(ci[1, 1]))
        rows = direct & (b != null_bin)
        eta, zeta, sigma = fit_overestimate(log_power(th[rows], k, floor), r_minus_d[rows],
                                            resolution, where, "specular")
        return {"alpha": alpha, "beta": beta, "eta": eta, "zeta": zeta, "sigma": sigma}

    out = with_ka_uncertainty(given_ka, ka)
    return {"ka": ka, **out, "readings": len(df), "direct": int(direct.sum()),
            "outlier_bin_deg": float(np.degrees(null_bin * params.angle_bin)),
            "ka_grid": grid, "ka_profile": prof}


def with_ka_uncertainty(given_ka, ka: Interval) -> dict:
    """Values fitted at ``ka.value`` with intervals widened for ``ka``'s own uncertainty.

    ``given_ka(k)`` returns ``{name: Interval}`` fitted at ``k``; each interval's half-
    widths get, in quadrature, the change of the value over ``ka``'s interval (delta
    method with a central difference), since the conditional intervals treat ``ka`` as
    known.

    Parameters
    ----------
    given_ka : callable
        ``given_ka(k) -> {name: Interval}``.
    ka : Interval
        The fitted ``ka``.

    Returns
    -------
    dict of str to Interval
        The values at ``ka.value`` with the widened intervals.
    """
    at = given_ka(ka.value)
    h = max((ka.high - ka.low) / 2, 1e-4)
    up, down = given_ka(ka.value + h / 2), given_ka(ka.value - h / 2)
    out = {}
    for name, iv in at.items():
        spread = abs(up[name].value - down[name].value)  # change over half the interval x2
        lo = iv.value - np.hypot(iv.value - iv.low, spread)
        hi = iv.value + np.hypot(iv.high - iv.value, spread)
        out[name] = Interval(iv.value, float(lo), float(hi))
    return out


def log_received(theta, d, ka: float, wavelength: float, floor: float):
    """``log[(lambda / d) P(theta)]`` (8.4), the edge regressions' variable.

    Parameters
    ----------
    theta : array_like
        Off-axis angle (rad).
    d : array_like
        Distance to the edge (m).
    ka : float
        Wavenumber times piston radius.
    wavelength : float
        Wavelength (m).
    floor : float
        Floor of ``P`` before its log.

    Returns
    -------
    ndarray
        Log received power (natural log), ``theta`` and ``d`` broadcast.
    """
    return np.log(wavelength / np.asarray(d, dtype=float)) + log_power(theta, ka, floor)


def fit_edge(df: pd.DataFrame, ka, wavelength: float, resolution: float,
             params: FitParams = FitParams(), *, floor: float, where: str = "") -> dict:
    """The sharp-edge model (8.4, equation 8.3) from the edge rows, at the transducer's
    ``ka`` (fitted on the specular wall; an :class:`Interval` widens the intervals for its
    uncertainty) and the physical ``wavelength`` (m). No angle is left out: the thesis
    left one out only for the specular wall.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`readings_table` for one reflector type (``d`` in m, ``theta`` in rad,
        ``r`` in m, NaN for no echo).
    ka : float or Interval
        The transducer's ``ka``.
    wavelength : float
        Wavelength (m).
    resolution : float
        Width of a range bin (m).
    params : FitParams
    floor : float
        Floor of ``P`` before its log.
    where : str
        The data's source, named in errors.

    Returns
    -------
    dict
        ``alpha``, ``beta``, ``eta``, ``zeta``, ``sigma`` (:class:`Interval`; the last three
        in m) and counts ``readings``, ``direct``.

    Raises
    ------
    InputError
        With too few readings, direct returns or (angle, distance) groups, or when a
        regression fails.
    """
    if len(df) < params.min_readings:
        raise InputError(f"too few edge-reflector readings pass the beam test ({len(df)}; "
                         f"need {params.min_readings})", path=where)
    direct = direct_returns(df["r"], df["d"], params.direct_window)
    if direct.sum() < params.min_direct:
        raise InputError(f"{'no' if direct.sum() == 0 else 'too few'} direct returns from "
                         f"edge reflectors ({int(direct.sum())}; need {params.min_direct})",
                         path=where)
    th = np.abs(df["theta"].to_numpy())
    d = df["d"].to_numpy()
    key = pd.MultiIndex.from_arrays([angle_bins(th, params.angle_bin), np.round(d, 3)])
    codes, uniq = pd.factorize(key)
    if len(uniq) < params.min_bins:
        raise InputError(f"edge readings cover only {len(uniq)} (angle, distance) groups",
                         path=where)
    cnt = np.bincount(codes).astype(float)
    succ = np.bincount(codes, weights=direct.astype(float))
    gth = np.bincount(codes, weights=th) / cnt
    gd = np.bincount(codes, weights=d) / cnt
    delta_all = df["r"].to_numpy() - d

    def given_ka(k):
        res = _glm(log_received(gth, gd, k, wavelength, floor), succ, cnt - succ, where)
        ci = res.conf_int(0.05)
        alpha = Interval(float(res.params[0]), float(ci[0, 0]), float(ci[0, 1]))
        beta = Interval(float(res.params[1]), float(ci[1, 0]), float(ci[1, 1]))
        xr = log_received(th[direct], d[direct], k, wavelength, floor)
        eta, zeta, sigma = fit_overestimate(xr, delta_all[direct], resolution, where, "edge")
        return {"alpha": alpha, "beta": beta, "eta": eta, "zeta": zeta, "sigma": sigma}

    if isinstance(ka, Interval):
        out = with_ka_uncertainty(given_ka, ka)
    else:
        out = given_ka(float(ka))
    return {**out, "readings": len(df), "direct": int(direct.sum())}


# ---- the whole fit -------------------------------------------------------------------------
def fit_sensor(directory: str | Path, params: FitParams = FitParams(), *,
               base: SensorModel = THESIS_MODEL, partial: bool = False,
               every: int = 1, runs=None) -> SensorFit:
    """Fit chapter 8's three models to a calibration directory.

    ``base`` supplies what is not fitted: the sensor's fixed properties (maximum range,
    resolution, floors) and the physical wavelength (8.4); its model values are never used.
    With ``partial``, a reflector type with no usable data keeps ``base``'s values and the
    file says so under ``fit.not_fitted``; otherwise that is an error. ``every`` keeps
    every n-th scan of each trace; ``runs`` (from :func:`load_calibration`) skips reading.

    Parameters
    ----------
    directory : str or Path
        The calibration folder (:func:`load_calibration`).
    params : FitParams
    base : SensorModel
    partial : bool
    every : int
    runs : list of (Environment, Trace), optional

    Returns
    -------
    SensorFit
        The rounded model and the readings and curves behind it.

    Raises
    ------
    InputError
        If the folder cannot be read, or (without ``partial``) a reflector type cannot be
        fitted.
    """
    directory = Path(directory)
    where = paths.relative(directory)
    runs = load_calibration(directory, every) if runs is None else runs
    table = readings_table(runs, params)
    res = {tr.header.get("sensor", {}).get("resolution") for _, tr in runs}
    res.discard(None)
    resolution = float(res.pop()) if len(res) == 1 else base.resolution
    floor = base.power_floor
    notes, not_fitted = [], {}
    groups = {}
    ci = {}

    def attempt(name, fn):
        try:
            return fn()
        except InputError as exc:
            if not partial:
                raise
            not_fitted[name] = exc.message
            notes.append(f"{name}: not fitted ({exc.message}); kept the base values")
            return None

    rough = attempt(ROUGH, lambda: fit_rough(table[table["kind"] == ROUGH], resolution,
                                             params, where, max_range=base.max_range))
    spec = attempt(SPECULAR, lambda: fit_specular(table[table["kind"] == SPECULAR],
                                                  resolution, params, floor=floor,
                                                  where=where))
    ka = spec["ka"] if spec else base.ka
    edge = attempt(EDGE, lambda: fit_edge(table[table["kind"] == EDGE], ka,
                                          base.edge.wavelength, resolution, params,
                                          floor=floor, where=where))
    if rough:
        groups["rough"] = {k: rough[k].value for k in ("phi", "dr0", "dtheta_r")}
        ci |= {f"rough.{k}": (rough[k].low, rough[k].high) for k in ("phi", "dr0", "dtheta_r")}
        if rough["p_band"] < 0.95:
            notes.append(f"rough walls returned in the modelled band for only "
                         f"{rough['p_band']:.1%} of readings: the model's p = 1 is doubtful")
    keys = ("alpha", "beta", "eta", "zeta", "sigma")
    if spec:
        groups["specular"] = {k: spec[k].value for k in ("ka", *keys)}
        ci |= {f"specular.{k}": (spec[k].low, spec[k].high) for k in ("ka", *keys)}
    if edge:
        groups["edge"] = {k: edge[k].value for k in keys}
        ci |= {f"edge.{k}": (edge[k].low, edge[k].high) for k in keys}
    for name, g in (("rough", rough), ("specular", spec), ("edge", edge)):
        if g is None:
            continue
        for k, v in g.items():
            if isinstance(v, Interval) and not (v.low <= v.value <= v.high):
                notes.append(f"{name}.{k}: the value lies outside its own interval")
    info = {"readings": int(len(table)), "source": where,
            "method": "thesis_lib.sonar.fit (sections 8.2-8.4; see docs/decisions.md)",
            "traces": len(runs),
            "rough_readings": rough["readings"] if rough else 0,
            "specular_readings": spec["readings"] if spec else 0,
            "edge_readings": edge["readings"] if edge else 0,
            "specular_direct": spec["direct"] if spec else 0,
            "edge_direct": edge["direct"] if edge else 0,
            "rough_p_band": round(rough["p_band"], 6) if rough else None,
            "specular_outlier_angle_deg": (round(spec["outlier_bin_deg"], 3) if spec
                                           else None),
            "not_fitted": {"edge.wavelength": "physics, not fitted: 49.4 kHz at 343.2 m/s "
                                              "(8.4)", **not_fitted},
            "warnings": notes}
    model = base.with_values(**groups)
    from dataclasses import replace

    model = replace(model, ci95={k: (float(a), float(b)) for k, (a, b) in sorted(ci.items())},
                    fit=info).rounded()
    rough, spec, edge = (_rounded(g) for g in (rough, spec, edge))
    return SensorFit(model, table, rough or {}, spec or {}, edge or {}, notes)


def _rounded(group: dict | None) -> dict | None:
    """A fit's results with every :class:`Interval` at the model file's precision
    (:mod:`thesis_lib.precision`), so what a report quotes is what the mappers use."""
    if group is None:
        return None
    return {k: Interval(significant(v.value), significant(v.low), significant(v.high))
            if isinstance(v, Interval) else v for k, v in group.items()}
