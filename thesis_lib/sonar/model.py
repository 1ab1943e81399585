"""Chapter 8's probabilistic models of Polaroid sonar returns (section 8.5.1).

Every feature produces, for each reading, a direct echo with probability ``p``; if it does,
the measured range is normal with mean ``mu`` and s.d. ``sigma`` (figure 8.3). The three
reflector types give ``p, mu, sigma`` as closed-form functions of distance and incidence:

- rough walls (equation 8.1 and 8.5.1): ``p = 1``, ``mu = d / cos(theta_r)``,
  ``sigma = dr0 + dtheta_r * d * |sin theta_r| / cos^2 theta_r``;
- specular walls (equation 8.2): ``p = logistic(alpha_s + beta_s log P(theta_b))``,
  ``mu = d + eta_s + zeta_s (log P(theta_b))^2``, ``sigma = sigma_s``;
- sharp edges (equation 8.3): the same on received power ``P(theta, d) = (lambda/d) P(theta)``,
  used for ``mu`` too (``docs/decisions.md``, errata).

``P(theta)`` is the circular piston's emitted power (8.3.3). Readings are discrete (1 cm
bins, 9.3.1): :func:`bin_probabilities` gives ``P(X = r)``, ``P(X >= r)`` and ``P(X > r)``
with the no-return probability ``1 - p`` counted as ``X = infinity``. All functions take
arrays and broadcast, so a whole set of readings x features is evaluated at once.
Units: metres, radians, natural logs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from thesis_lib import geometry
from thesis_lib.errors import InputError
from thesis_lib.jsonio import load_json, write_json
from thesis_lib.precision import FIT_DIGITS, significant

FORMAT, VERSION = "sonar-model", 1


@dataclass(frozen=True)
class RoughParams:
    """Rough-wall model (8.3.2, 8.5.1)."""

    phi: float = float(np.radians(3.4))  # dead zone of theta_r, 3.4 deg (eq. 8.1)
    dr0: float = 0.005  # m, s.d. at normal incidence, 0.5 cm (8.3.2)
    dtheta_r: float = 0.02  # rad, variability of the return angle (8.3.2)


@dataclass(frozen=True)
class SpecularParams:
    """Specular-wall model (8.3.3, equation 8.2). ``ka`` belongs to the transducer."""

    ka: float = 15.5  # piston wavenumber x radius (8.3.3)
    alpha: float = 14.38  # logistic intercept (8.5.1)
    beta: float = 2.83  # logistic slope on log P (8.5.1)
    eta: float = -0.0422  # m, range offset, -4.22 cm (8.5.1; errata)
    zeta: float = 0.0010  # m, coefficient of (log P)^2, 0.10 cm (8.5.1)
    sigma: float = 0.0126  # m, residual s.d., 1.26 cm (8.5.1)


@dataclass(frozen=True)
class EdgeParams:
    """Sharp-edge model (8.4, equation 8.3), on received power (lambda/d) P(theta)."""

    wavelength: float = 0.00695  # m, 49.4 kHz at 343.2 m/s (8.4)
    alpha: float = 21.24  # (8.5.1)
    beta: float = 3.33  # (8.5.1)
    eta: float = 0.00023  # m, 0.023 cm (8.5.1; errata)
    zeta: float = 0.00056  # m, 0.056 cm (8.5.1)
    sigma: float = 0.0073  # m, 0.73 cm (8.5.1; errata)


@dataclass(frozen=True)
class SensorModel:
    """The fitted chapter 8 models plus the sensor's fixed properties.

    ``ci95`` maps ``"group.key"`` to a 95% interval; ``fit`` says where the values came from.
    """

    rough: RoughParams = field(default_factory=RoughParams)
    specular: SpecularParams = field(default_factory=SpecularParams)
    edge: EdgeParams = field(default_factory=EdgeParams)
    ci95: dict = field(default_factory=dict, compare=False)
    fit: dict = field(default_factory=dict, compare=False)
    max_range: float = 2.53  # m, the 8-bit counter's maximum: no echo (8.2)
    resolution: float = 0.01  # m, 1 cm bins (8.2, 9.3.1)
    endpoint_half_width: float = 0.25  # rad, the wall-endpoint beam of figure 9.3
    power_floor: float = 1e-7  # P(theta) is floored before its log (errata: nulls)

    @property
    def ka(self) -> float:
        """The transducer's ``ka`` (:attr:`SpecularParams.ka`, 8.3.3), dimensionless.
        """
        return self.specular.ka

    def to_json(self) -> dict:
        """The sensor model file (``docs/formats.md``). The optional ``sensor`` object holds
        the fixed properties (:data:`SENSOR_KEYS`) that differ from the Polaroid's defaults
        (a wide-beam sensor's endpoint beam, another sensor's no-echo range); a model with
        the defaults writes none, so its file is what it always was.

        Returns
        -------
        dict
            The JSON object of the model file: ``format``, ``version``, the ``rough``,
            ``specular`` and ``edge`` groups, ``ci95``, ``fit`` and, when any differs from its
            default, ``sensor``.
        """
        obj = {"format": FORMAT, "version": VERSION, "rough": asdict(self.rough),
               "specular": asdict(self.specular), "edge": asdict(self.edge),
               "ci95": {k: [float(v[0]), float(v[1])] for k, v in sorted(self.ci95.items())},
               "fit": dict(self.fit)}
        sensor = {k: float(getattr(self, k)) for k in SENSOR_KEYS
                  if getattr(self, k) != SensorModel.__dataclass_fields__[k].default}
        if sensor:
            obj["sensor"] = sensor
        return obj

    def save(self, path: str | Path) -> None:
        """Write the model, rounded by :meth:`rounded`, as a sensor model file.

        Parameters
        ----------
        path : str or Path
            The JSON file to write.
        """
        write_json(path, self.rounded().to_json())

    def rounded(self, digits: int = FIT_DIGITS) -> SensorModel:
        """A copy with every model value and 95% limit at ``digits`` significant digits
        (:mod:`thesis_lib.precision`): what is written, and what every reader uses.

        Parameters
        ----------
        digits : int
            Significant digits kept.

        Returns
        -------
        SensorModel
            The rounded copy.
        """
        groups = {g: {k: significant(v, digits) for k, v in asdict(getattr(self, g)).items()}
                  for g in ("rough", "specular", "edge")}
        ci = {k: (significant(a, digits), significant(b, digits))
              for k, (a, b) in self.ci95.items()}
        return replace(self.with_values(**groups), ci95=ci)

    def with_values(self, **groups) -> SensorModel:
        """A copy with some values changed: ``with_values(specular={"ka": 17.2})``.

        Parameters
        ----------
        **groups : dict
            ``group=values``: for each of ``rough``, ``specular``, ``edge``, a dict of the
            fields to replace.

        Returns
        -------
        SensorModel
            The changed copy.
        """
        kw = {g: replace(getattr(self, g), **vals) for g, vals in groups.items()}
        return replace(self, **kw)


THESIS_MODEL = SensorModel(fit={"source": "thesis section 8.5.1"})

#: the sensor's fixed properties a model file may carry under ``sensor`` (optional; absent
#: keys keep the defaults of :class:`SensorModel`): m, m, rad, and the power floor
SENSOR_KEYS = ("max_range", "resolution", "endpoint_half_width", "power_floor")


def model_from_json(obj, *, path=None) -> SensorModel:
    """Validate a parsed sensor model file; unknown keys are ignored.

    Parameters
    ----------
    obj : object
        A parsed JSON value (``docs/formats.md``).
    path : str or Path, optional
        The file it came from, named in errors.

    Returns
    -------
    SensorModel
        The model, rounded by :meth:`SensorModel.rounded`.

    Raises
    ------
    InputError
        If ``obj`` is not a sensor model object, has the wrong format or version, misses a
        field, or a value is not a (finite; for ``sensor``, positive) number.
    """
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object", path=path)
    if obj.get("format") != FORMAT:
        raise InputError(f"expected {FORMAT!r}, got {obj.get('format')!r}", path=path,
                         field="format")
    if obj.get("version") != VERSION:
        raise InputError(f"unsupported version {obj.get('version')!r}", path=path,
                         field="version")
    groups = {}
    for name, cls in (("rough", RoughParams), ("specular", SpecularParams),
                      ("edge", EdgeParams)):
        g = obj.get(name)
        if not isinstance(g, dict):
            raise InputError("missing or not an object", path=path, field=name)
        vals = {}
        for key in cls.__dataclass_fields__:
            if key not in g:
                raise InputError("missing", path=path, field=f"{name}.{key}")
            v = g[key]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
                raise InputError("expected a number", path=path, field=f"{name}.{key}")
            vals[key] = float(v)
        groups[name] = cls(**vals)
    ci = obj.get("ci95", {})
    if not isinstance(ci, dict):
        raise InputError("expected an object", path=path, field="ci95")
    for k, v in ci.items():
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(x, (int, float)) for x in v)):
            raise InputError("expected [low, high]", path=path, field=f"ci95.{k}")
    fit = obj.get("fit", {})
    sensor = obj.get("sensor", {})
    if not isinstance(sensor, dict):
        raise InputError("expected an object", path=path, field="sensor")
    fixed = {}
    for key in SENSOR_KEYS:
        if key not in sensor:
            continue
        v = sensor[key]
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v)
                or v <= 0):
            raise InputError("expected a positive number", path=path, field=f"sensor.{key}")
        fixed[key] = float(v)
    return SensorModel(groups["rough"], groups["specular"], groups["edge"],
                       {k: (float(v[0]), float(v[1])) for k, v in ci.items()},
                       fit if isinstance(fit, dict) else {}, **fixed).rounded()


def load_model(path: str | Path) -> SensorModel:
    """Read a sensor model file.

    Parameters
    ----------
    path : str or Path
        The sensor model JSON file.

    Returns
    -------
    SensorModel

    Raises
    ------
    InputError
        If the file is not a valid sensor model (:func:`model_from_json`).
    """
    return model_from_json(load_json(path), path=path)


def load_default_model(path: str | Path | None = None) -> SensorModel:
    """``MODEL`` as cli.md defines it: the given file, else the fitted
    ``data/derived/sensor_model.json`` when it exists, else the thesis's values.

    Parameters
    ----------
    path : str or Path, optional
        A sensor model file to read instead of the defaults.

    Returns
    -------
    SensorModel
    """
    from thesis_lib import paths

    if path is not None:
        return load_model(path)
    if paths.SENSOR_MODEL.exists():
        return load_model(paths.SENSOR_MODEL)
    return THESIS_MODEL


# ---- the transducer ---------------------------------------------------------------------
def piston_power(theta, ka: float):
    """Emitted power of a circular piston in an infinite baffle (8.3.3), ``P(0) = 1``.

    ``P(theta) = [2 J1(ka sin theta) / (ka sin theta)]^2``. For ``ka = 15.5`` the first
    null is at 14.3 degrees.

    Parameters
    ----------
    theta : float or array_like
        Off-axis angle (rad).
    ka : float
        Wavenumber times piston radius (dimensionless).

    Returns
    -------
    ndarray
        ``P(theta)``, shape of ``theta``, in [0, 1].

    Examples
    --------
    >>> round(float(piston_power(0.0, THESIS_MODEL.ka)), 6)
    1.0
    """
    from scipy.special import j1  # here, not at import: 0.2 s
    x = ka * np.sin(np.asarray(theta, dtype=float))
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(np.abs(x) < 1e-8, 1.0, 2.0 * j1(x) / np.where(x == 0, 1.0, x))
    return g * g


def log_power(theta, ka: float, floor: float):
    """``log P(theta)`` with ``P`` floored at ``floor`` (its nulls have ``P = 0``).

    Parameters
    ----------
    theta : float or array_like
        Off-axis angle (rad).
    ka : float
        Wavenumber times piston radius (dimensionless).
    floor : float
        Least ``P`` before the log (:attr:`SensorModel.power_floor`).

    Returns
    -------
    ndarray
        ``log max(P(theta), floor)`` (natural log), shape of ``theta``.
    """
    return np.log(np.maximum(piston_power(theta, ka), floor))


def log_received_power(theta, d, model: SensorModel = THESIS_MODEL):
    """``log P(theta, d) = log(lambda / d) + log P(theta)`` for edges (8.4, equation 8.3).

    Parameters
    ----------
    theta : float or array_like
        Off-axis angle from the beam centre to the edge (rad).
    d : float or array_like
        Distance to the edge (m); floored at 1 micrometre.
    model : SensorModel
        Gives ``ka``, the wavelength and the power floor.

    Returns
    -------
    ndarray
        ``log P(theta, d)`` (natural log), ``theta`` and ``d`` broadcast.
    """
    d = np.maximum(np.asarray(d, dtype=float), 1e-6)
    return np.log(model.edge.wavelength / d) + log_power(theta, model.ka, model.power_floor)


# ---- the three reflector types (8.5.1) -----------------------------------------------------
def return_angle(theta_b, phi: float):
    """``theta_r`` of equation 8.1: the beam portion causing a rough wall's return (rad).

    Parameters
    ----------
    theta_b : float or array_like
        Incidence: beam centre minus the wall normal (rad).
    phi : float
        The dead zone half-width (rad; :attr:`RoughParams.phi`).

    Returns
    -------
    ndarray
        ``theta_r`` (rad), shape of ``theta_b``: 0 within ``+-phi``, else ``theta_b`` moved
        ``phi`` towards 0.
    """
    tb = np.asarray(theta_b, dtype=float)
    return np.where(tb <= -phi, tb + phi, np.where(tb >= phi, tb - phi, 0.0))


MAX_RETURN_ANGLE = np.radians(89.0)  # keeps d / cos(theta_r) finite at grazing incidence


def rough_wall(d, theta_b, model: SensorModel = THESIS_MODEL):
    """``(p, mu, sigma)`` for a rough wall at perpendicular distance ``d`` (m), incidence
    ``theta_b`` (rad, beam centre from the wall normal; 8.3.2, 8.5.1).

    The return angle is eq. 8.1's, clipped to ``MAX_RETURN_ANGLE``; a rough wall always
    echoes (p = 1), at mu = d / cos(theta_r) with s.d. dr0 + dtheta_r d |sin theta_r| /
    cos^2 theta_r.

    Parameters
    ----------
    d : float or array_like
        Perpendicular distance from the sensor to the wall (m).
    theta_b : float or array_like
        Incidence: beam centre minus the wall normal (rad).
    model : SensorModel
        Gives the rough-wall parameters (phi, dr0, dtheta_r).

    Returns
    -------
    p, mu, sigma : ndarray
        Echo probability (ones), mean range (m) and range s.d. (m), ``d`` and ``theta_b``
        broadcast.
    """
    m = model.rough
    tr = np.clip(return_angle(theta_b, m.phi), -MAX_RETURN_ANGLE, MAX_RETURN_ANGLE)
    d = np.asarray(d, dtype=float)
    c = np.cos(tr)
    mu = d / c
    # |sin|: theta_r is negative on one side (errata)
    sigma = m.dr0 + m.dtheta_r * d * np.abs(np.sin(tr)) / (c * c)
    return np.ones_like(mu), mu, sigma


def specular_wall(d, theta_b, model: SensorModel = THESIS_MODEL):
    """``(p, mu, sigma)`` for a specular wall (equation 8.2).

    Parameters
    ----------
    d : float or array_like
        Perpendicular distance from the sensor to the wall (m).
    theta_b : float or array_like
        Incidence: beam centre minus the wall normal (rad).
    model : SensorModel
        Gives the specular parameters and the power floor.

    Returns
    -------
    p, mu, sigma : ndarray
        Echo probability, mean range (m) and range s.d. (m), ``d`` and ``theta_b``
        broadcast.
    """
    from scipy.special import expit  # here, not at import: 0.2 s
    s = model.specular
    lp = log_power(theta_b, s.ka, model.power_floor)
    d = np.asarray(d, dtype=float)
    p = expit(s.alpha + s.beta * lp)
    mu = d + s.eta + s.zeta * lp * lp
    return p, mu, np.full_like(mu, s.sigma)


def sharp_edge(d, theta, model: SensorModel = THESIS_MODEL):
    """``(p, mu, sigma)`` for a sharp edge at distance ``d`` (m), off-axis angle ``theta``
    (rad), on received power ``P(theta, d)`` for both ``p`` and ``mu`` (equation 8.3; errata).

    Parameters
    ----------
    d : float or array_like
        Distance from the sensor to the edge (m).
    theta : float or array_like
        Off-axis angle of the edge from the beam centre (rad).
    model : SensorModel
        Gives the edge parameters.

    Returns
    -------
    p, mu, sigma : ndarray
        Echo probability, mean range (m) and range s.d. (m), ``d`` and ``theta`` broadcast.
    """
    from scipy.special import expit  # here, not at import: 0.2 s
    e = model.edge
    lp = log_received_power(theta, d, model)
    d = np.asarray(d, dtype=float)
    p = expit(e.alpha + e.beta * lp)
    mu = d + e.eta + e.zeta * lp * lp
    return p, mu, np.full_like(mu, e.sigma)


# ---- geometry of a reading against features -----------------------------------------------
def wall_incidence(sensor, a, b):
    """Perpendicular distance and incidence of beams on the infinite lines of walls.

    Parameters
    ----------
    sensor : (N, 3) sensor poses ``[x, y, beam heading]`` (m, rad).
    a, b : (M, 2) wall endpoints (m).

    Returns
    -------
    d : (N, M) perpendicular distance (m).
    theta_b : (N, M) beam heading minus the direction of the perpendicular from the sensor
        to the line, wrapped to [-pi, pi) (rad): the signed incidence angle.
    normal : (N, M) direction of that perpendicular (rad, world frame).
    """
    s = np.asarray(sensor, dtype=float).reshape(-1, 3)
    foot, _ = geometry.perpendicular_foot(s[:, :2], a, b)
    v = foot - s[:, None, :2]
    d = np.hypot(v[..., 0], v[..., 1])
    normal = np.arctan2(v[..., 1], v[..., 0])
    theta_b = geometry.wrap_angle(s[:, 2:3] - normal)
    return d, theta_b, normal


#: rad, added to the endpoint beam's half-width when a map is scored (impl.): the wall search
#: puts a found wall's end exactly on the beam edge of the reading that bounds it, so without
#: a margin whether that reading "sees" the wall hung on the last bit of two different
#: computations of one angle (and on the CPU's trigonometry loops, or the 1 micrometre rounding
#: of found features). 1e-4 rad is 0.006 degrees of a 14 degree half-width.
ENDPOINT_TOLERANCE = 1e-4


def beam_meets_wall(sensor, direction, a, b, half_width: float):
    """Whether any part of each wall lies inside a beam of ``half_width`` (rad) around
    ``direction`` (N, M) from each sensor position: the endpoint model of figure 9.3.

    Parameters
    ----------
    sensor : array_like, shape (N, 3)
        Sensor poses ``[x, y, heading]`` (m, rad, room frame); only ``x, y`` are used.
    direction : array_like, shape (N, M)
        Beam centre for each sensor and wall (rad, room frame).
    a, b : array_like, shape (M, 2)
        Wall endpoints (m, room frame).
    half_width : float
        Half-width of the beam (rad).

    Returns
    -------
    ndarray of bool, shape (N, M)
        True where some part of the wall is inside the beam.
    """
    s = np.asarray(sensor, dtype=float).reshape(-1, 3)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ua = geometry.wrap_angle(np.arctan2(a[None, :, 1] - s[:, 1:2], a[None, :, 0] - s[:, 0:1])
                             - direction)
    ub = geometry.wrap_angle(np.arctan2(b[None, :, 1] - s[:, 1:2], b[None, :, 0] - s[:, 0:1])
                             - direction)
    lo, hi = np.minimum(ua, ub), np.maximum(ua, ub)
    wraps = hi - lo > np.pi  # the wall's arc passes behind, through +-pi
    direct = (lo <= half_width) & (hi >= -half_width)
    behind = (hi <= half_width) | (lo >= -half_width)
    return np.where(wraps, behind, direct)


def wall_echo(sensor, a, b, specular, model: SensorModel = THESIS_MODEL):
    """``(p, mu, sigma)`` (N, M) of each wall's direct echo for each reading (9.3.1).

    A wall echoes only if it lies within the endpoint beam of figure 9.3 (half-width 0.25 rad,
    plus :data:`ENDPOINT_TOLERANCE`, around ``theta_r`` for rough walls, around the
    perpendicular for specular ones) and the beam faces the wall; otherwise ``p = 0``.
    ``specular`` is an (M,) boolean array.

    Parameters
    ----------
    sensor : array_like, shape (N, 3)
        Sensor poses ``[x, y, beam heading]`` (m, rad, room frame).
    a, b : array_like, shape (M, 2)
        Wall endpoints (m, room frame).
    specular : array_like of bool, shape (M,)
        True for specular walls, False for rough ones.
    model : SensorModel

    Returns
    -------
    p, mu, sigma : ndarray, shape (N, M)
        Echo probability, mean range (m) and range s.d. (m).
    """
    d, theta_b, normal = wall_incidence(sensor, a, b)
    spec = np.broadcast_to(np.asarray(specular, dtype=bool), d.shape)
    pr, mur, sr = rough_wall(d, theta_b, model)
    ps, mus, ss = specular_wall(d, theta_b, model)
    tr = return_angle(theta_b, model.rough.phi)
    centre = np.where(spec, normal, normal + tr)
    seen = beam_meets_wall(sensor, centre, a, b, model.endpoint_half_width + ENDPOINT_TOLERANCE)
    facing = np.abs(theta_b) < np.pi / 2
    p = np.where(spec, ps, pr) * (seen & facing)
    return p, np.where(spec, mus, mur), np.where(spec, ss, sr)


def edge_echo(sensor, points, model: SensorModel = THESIS_MODEL):
    """``(p, mu, sigma)`` (N, M) of each edge reflector's echo for each reading (8.5.1).

    An edge behind the sensor (off-axis angle of 90 degrees or more) gives ``p = 0``.

    Parameters
    ----------
    sensor : array_like, shape (N, 3)
        Sensor poses ``[x, y, beam heading]`` (m, rad, room frame).
    points : array_like, shape (M, 2)
        Edge positions (m, room frame).
    model : SensorModel

    Returns
    -------
    p, mu, sigma : ndarray, shape (N, M)
        Echo probability, mean range (m) and range s.d. (m) (:func:`sharp_edge`).
    """
    s = np.asarray(sensor, dtype=float).reshape(-1, 3)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    v = pts[None, :, :] - s[:, None, :2]
    d = np.hypot(v[..., 0], v[..., 1])
    theta = geometry.wrap_angle(s[:, 2:3] - np.arctan2(v[..., 1], v[..., 0]))
    p, mu, sigma = sharp_edge(d, theta, model)
    return p * (np.abs(theta) < np.pi / 2), mu, sigma


# ---- discrete readings (9.3.1) -------------------------------------------------------------
def bin_probabilities(r, p, mu, sigma, model: SensorModel = THESIS_MODEL):
    """``P(X = r)``, ``P(X >= r)``, ``P(X > r)`` for 1 cm range bins (9.3.1, 9.2.1).

    ``X`` is one feature's echo: with probability ``p`` normal (``mu``, ``sigma``) and read
    into the bin of width ``resolution`` around ``r``; with probability ``1 - p`` no echo
    (``X = infinity``). The first bin (``r <= 0``) reaches down to minus infinity. A reading
    with no echo (``r`` NaN, or at or beyond ``max_range``) is censored (errata): its bin is
    everything from ``max_range - resolution/2`` up, so ``P(X = r) = P(X >= r)`` and
    ``P(X > r) = 0``. Arguments broadcast. These are the per-feature terms of equation
    9.3, ``P(R = r) = prod_i P(X_i >= r) - prod_i P(X_i > r)``.

    Parameters
    ----------
    r : float or array_like
        Readings (m); NaN for no echo.
    p : float or array_like
        Probability of a direct echo.
    mu, sigma : float or array_like
        Mean and s.d. of the echo's range (m); ``sigma`` floored at 1e-9.
    model : SensorModel
        Gives ``resolution`` and ``max_range`` (m).

    Returns
    -------
    eq, ge, gt : ndarray
        ``P(X = r)``, ``P(X >= r)`` and ``P(X > r)``, all arguments broadcast.
    """
    from scipy.special import ndtr  # here, not at import: 0.2 s
    r = np.asarray(r, dtype=float)
    h = model.resolution / 2
    none = ~np.isfinite(r) | (r >= model.max_range - h)
    rr = np.where(none, model.max_range, r)
    lo = np.where(rr <= h, -np.inf, rr - h)
    sigma = np.maximum(sigma, 1e-9)
    above_lo = 1.0 - ndtr((lo - mu) / sigma)
    above_hi = np.where(none, 0.0, 1.0 - ndtr((rr + h - mu) / sigma))
    q = 1.0 - p
    ge = p * above_lo + q
    gt = np.where(none, 0.0, p * above_hi + q)
    return ge - gt, ge, gt


def reading_bins(model: SensorModel = THESIS_MODEL) -> np.ndarray:
    """Every possible echo reading (m): 0, 0.01, ..., up to below ``max_range``.

    Parameters
    ----------
    model : SensorModel
        Gives ``resolution`` and ``max_range`` (m).

    Returns
    -------
    ndarray, shape (round(max_range / resolution),)
        The bin centres (m).
    """
    n = int(round(model.max_range / model.resolution))
    return np.arange(n) * model.resolution
