"""A physical Polaroid world: each ping's echo computed from acoustics (issue 18).

Unlike :mod:`thesis_lib.sonar.simulate`, which draws every echo from chapter 8's fitted
models, this module knows nothing of those models. A ping is computed:

1. **Transducer.** A circular piston of radius ``a`` in a baffle at frequency ``f``
   (Polaroid 600-series electrostatic transducer, 6500 ranging module: 16 cycles at
   49.4 kHz). Its pressure directivity is ``D(theta) = 2 J1(ka sin theta) / (ka sin theta)``;
   transmit and receive through the same face give ``D^2`` in amplitude, which is the
   thesis's ``P(theta)`` (8.3.3) -- so ``ka`` is an output of the physics here.
2. **Propagation.** Spherical spreading, air absorption by ISO 9613-1 (temperature,
   humidity, pressure, frequency), speed of sound from temperature.
3. **Surfaces** (2-D plan, every reflector a vertical prism):

   - specular walls: image sources (the echo from the perpendicular foot, amplitude
     ``P(theta_b) / 2d``), valid while the foot lies on the wall;
   - rough walls: a fixed random surface per wall (Gaussian heights of rms ``h`` and
     correlation length ``l``), cut into facets of width ``l``; each facet returns a
     Kirchhoff strip echo by *its own* normal (``sinc(k w sin psi_f) cos psi_f``), at its
     own displaced position (so its phase carries the height), so fringe returns and the
     speckle of a rough wall come out of the sum, nothing is programmed in;
   - edges (listed knife edges, free wall ends, convex corners): Keller's geometrical
     theory of diffraction for a wedge, monostatic, amplitude ``|D_GTD| sqrt(2 / r)``
     relative to a wall at the same range -- weaker, and falling as ``r^(-1/2)`` more;
   - cylinders: curved mirrors, the echo from the point facing the sensor with the
     geometric-optics spreading ``sqrt(R / (R + d))``;
   - concave corners between two specular walls: the double-bounce image (a corner
     reflector, as strong as a wall at normal incidence);
   - multipath: every reflector mirrored in every specular wall, to second order
     (the reflector set of :class:`thesis_lib.sonar.simulate.Sonar`, reused), each image
     valid only where its unfolded path crosses the mirror segments, each leg of the
     folded path tested for occlusion.
4. **Receiver.** The complex echo envelope is the sum of every arrival's amplitude times
   the transducer's ring-up/ring-down envelope of the 16-cycle burst, on a 10 us grid; the
   6500's time-varying gain (16 equal dB steps between ``tvg_start``, 2.38 ms, the module's
   own blanking time, and the timeout,
   compensating spreading and absorption at the design conditions) multiplies it; receiver
   noise (complex Gaussian, its level scaled by the same gain) is added; the first sample
   above a fixed threshold, refined by bisection on the exact envelope, is the echo time;
   the receiver is blanked for 0.9 ms (ARNE's blank-inhibit; the module alone blanks
   2.38 ms, ~0.41 m); the range is that time times ``c / 2`` on the
   counter, floored to 1 cm; no crossing before 2.53 m is no echo (NaN). A weak echo
   climbs to the threshold later on its ring-up, so the range bias of chapter 8 (``eta``,
   ``zeta``) has a physical cause here.

Every constant is in :class:`PhysicsParams`, with its source. Randomness: the surface
realisations come from ``params.surface_seed`` (they are the room, fixed for every
ping); the per-ping noise (pivot pointing jitter, receiver noise, noise-only false
alarms) comes from the ``numpy.random.Generator`` passed to :meth:`PhysicalSonar.ping`
(the compiled kernel's Gaussian noise runs a splitmix64 stream seeded, ping by ping,
from that Generator). Units: metres, seconds, radians, Hz.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numba
import numpy as np
from scipy.special import j1

from thesis_lib.errors import InputError
from thesis_lib.world import Environment

# kinds of arrival (what gave a reading)
SPECULAR, ROUGH, EDGE, CORNER, CYLINDER, NOISE = 0, 1, 2, 3, 4, 5
KIND_NAMES = ("specular", "rough", "edge", "corner", "cylinder", "noise")


def speed_of_sound(temperature: float) -> float:
    """Speed of sound in air (m/s) at ``temperature`` (deg C): ``331.3 sqrt(1 + T/273.15)``.

    Parameters
    ----------
    temperature : float
        Air temperature (deg C).

    Returns
    -------
    float
        Speed of sound (m/s).

    Examples
    --------
    >>> round(speed_of_sound(20.0), 1)
    343.2
    """
    return 331.3 * math.sqrt(1.0 + temperature / 273.15)


def air_absorption(frequency: float, temperature: float, humidity: float,
                   pressure: float) -> float:
    """Atmospheric absorption (dB per metre of path) by ISO 9613-1:1993, equations 3-5.

    At 49.4 kHz, 20 deg C: about 0.9 dB/m at 20% and 1.64 dB/m at 50% relative humidity.

    Parameters
    ----------
    frequency : float
        Sound frequency (Hz).
    temperature : float
        Air temperature (deg C).
    humidity : float
        Relative humidity (%).
    pressure : float
        Ambient pressure (kPa).

    Returns
    -------
    float
        Absorption (dB/m).

    Raises
    ------
    ValueError
        If ``frequency`` or ``pressure`` is not positive, or ``humidity`` is outside
        [0, 100].

    Examples
    --------
    >>> round(air_absorption(49.4e3, 20.0, 50.0, 101.325), 2)
    1.64
    """
    if frequency <= 0 or not 0 <= humidity <= 100 or pressure <= 0:
        raise ValueError("frequency and pressure must be positive, humidity in [0, 100]")
    t = temperature + 273.15
    t0, t01, pr = 293.15, 273.16, 101.325
    pa = pressure / pr
    c = -6.8346 * (t01 / t) ** 1.261 + 4.6151  # saturation vapour pressure (ISO 9613-1 B.1)
    h = humidity * 10.0 ** c / pa  # molar concentration of water vapour, %
    fro = pa * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h))
    frn = pa * (t / t0) ** -0.5 * (9.0 + 280.0 * h * math.exp(-4.170 * ((t / t0) ** (-1 / 3)
                                                                       - 1.0)))
    f2 = frequency * frequency
    return 8.686 * f2 * (1.84e-11 / pa * (t / t0) ** 0.5 + (t / t0) ** -2.5 * (
        0.01275 * math.exp(-2239.1 / t) / (fro + f2 / fro)
        + 0.1068 * math.exp(-3352.0 / t) / (frn + f2 / frn)))


# the gain law's design condition: 49.4 kHz, 20 deg C, 50 %, 101.325 kPa (an assumption;
# PhysicsParams.tvg_absorption, defined below, defaults to it)
_TVG_DESIGN_ABSORPTION = air_absorption(49.4e3, 20.0, 50.0, 101.325)


@dataclass(frozen=True)
class PhysicsParams:
    """Every constant of the physical world, with its source. Metres, seconds, Hz, deg C.

    ``--sonar KEY=VALUE,...`` overrides any of them by name (``radius``, ``frequency``,
    ``temperature``, ...); :func:`parse_sonar`.
    """

    # ---- transducer: Polaroid 600-series electrostatic, driven by the 6500 module
    radius: float = 0.0192  # m: face 1.513 in (38.4 mm) across (a 50 kHz Polaroid-type
    #   transducer, comp.robotics, C. Kerlin, 21 Mar 1994); Polaroid's data sheet gives the
    #   600-series face as about 1.5 in. Effective piston radius = physical radius here.
    frequency: float = 49.4e3  # Hz (Polaroid 6500 data sheet; comp.robotics, J. Bottoms 1993)
    cycles: int = 16  # transmitted burst (6500 data sheet; Bottoms 1993)
    ring_time: float = 50e-6  # s: time constant of the transducer + tuned receiver's
    #   envelope ring-up and ring-down (Q = pi f tau ~ 8). Not from a data sheet: a choice
    #   within the 0.05-0.1 ms rise of Polaroid echo envelopes (Kuc and Siegel 1987).
    # ---- air
    temperature: float = 20.0  # deg C (a room; speed of sound 343.2 m/s, thesis 8.4)
    humidity: float = 50.0  # % relative humidity (ISO 9613-1 absorption, 1.64 dB/m)
    pressure: float = 101.325  # kPa
    # ---- receiver: the 6500 module
    blanking: float = 0.9e-3  # s after the transmit before an echo can be detected: ARNE's
    #   module with its blank-inhibit input (BINH) raised 0.9 ms after the transmit, about
    #   6 in (0.15 m), Polaroid's minimum range for blank-inhibit operation. The 6500's own
    #   blanking, 2.38 ms (~0.41 m), would hide the 40 cm positions of the thesis's
    #   calibration (8.2, figure 8.1) and a wall ARNE follows at 0.4 m (docs/decisions.md)
    tvg_start: float = 2.38e-3  # s: the gain law's first step ends here (the 6500's
    #   internal blanking period; the gain before it is that step's)
    max_range: float = 2.53  # m: no crossing before this is no echo (thesis 8.2, 253 cm)
    resolution: float = 0.01  # m: the counter's 1 cm step (thesis 8.2); readings floored
    counter_speed: float = 343.2  # m/s: the speed the counter converts time with (8.4)
    tvg_steps: int = 16  # gain steps (the 6500's 4-bit gain control), equal in dB between
    #   tvg_start and the timeout (the spacing is an assumption)
    tvg_absorption: float = _TVG_DESIGN_ABSORPTION  # dB/m the gain law compensates: ISO
    #   9613-1 at 20 deg C, 50% (the design condition; an assumption)
    threshold: float = 0.0067  # of a normal-incidence mirror echo after the gain: the
    #   one constant set from chapter 8 -- exp(-5), about the midpoint -alpha_s/beta_s =
    #   -5.08 of the thesis's specular logistic (8.5.1); the 6500's absolute threshold is
    #   not published in a form that transfers to this normalisation
    snr_at_max_range: float = 5.0  # threshold / noise s.d. at the timeout, where the gain
    #   is highest (noise-only false alarms ~1e-3 per ping); an assumption
    pointing_jitter: float = float(np.radians(0.3))  # rad s.d.: the motorised pivot's
    #   repeatability (1.8 degree steps, 8.2); an assumption
    # ---- surfaces
    rough_height: float = 0.002  # m rms height of a rough (brick) wall; an assumption
    rough_correlation: float = 0.006  # m correlation length of its heights; an assumption
    reflectance: float = 1.0  # pressure reflection coefficient of walls (rigid)
    surface_seed: int = 18  # the rough walls' fixed random shape
    listed_wedge: float = 1.5  # listed edges are wedges of exterior angle n pi: a 90-degree
    #   corner (the filing cabinet, 8.2.2), seen along its bisector
    gtd_cap: float = 2.0  # |Keller factor| is capped at its shadow/reflection boundaries
    # ---- numerics
    dt: float = 10e-6  # s: envelope grid (1.7 mm of range)
    beam_cut: float = float(np.radians(30.0))  # rad: off-axis angle beyond which facets
    #   are skipped (their P is below 4e-3 for ka >= 13)
    max_order: int = 2  # specular bounces followed (image sources)

    @property
    def c(self) -> float:
        """Speed of sound at ``temperature`` (m/s).
        """
        return speed_of_sound(self.temperature)

    @property
    def k(self) -> float:
        """Wavenumber ``2 pi f / c`` (rad/m).
        """
        return 2.0 * math.pi * self.frequency / self.c

    @property
    def ka(self) -> float:
        """The transducer's true ``ka`` (the thesis fitted 15.5, 8.3.3)."""
        return self.k * self.radius

    @property
    def absorption(self) -> float:
        """Air absorption at ``frequency`` in this air, dB per metre of path (ISO 9613-1).
        """
        return air_absorption(self.frequency, self.temperature, self.humidity, self.pressure)

    def header(self) -> dict:
        """The parameters as written to a trace header's ``sonar`` (docs/formats.md).

        Returns
        -------
        dict
            Field name to value: integers as ``int``, others as ``float`` at 10 significant
            digits.
        """
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = int(v) if isinstance(v, int) else float(f"{float(v):.10g}")
        return out


PHYSICAL = PhysicsParams()


def parse_sonar(spec: str | None, base: PhysicsParams = PHYSICAL) -> PhysicsParams:
    """``radius=0.015,frequency=49400`` (any subset of :class:`PhysicsParams`' fields).

    Parameters
    ----------
    spec : str or None
        Comma-separated ``KEY=VALUE`` items; empty or None gives ``base``.
    base : PhysicsParams
        The values not named.

    Returns
    -------
    PhysicsParams

    Raises
    ------
    InputError
        On an unknown key, a value that is not a finite number, or a set of values the
        physical world cannot run with (a non-positive length or time, humidity outside
        [0, 100] %, ``max_order`` not 0, 1 or 2, a timeout before the blanking).
    """
    if not spec:
        return base
    names = {f.name: f for f in fields(PhysicsParams)}
    vals: dict = {}
    for item in spec.split(","):
        name, eq, value = item.strip().partition("=")
        name = name.strip()
        if not eq or name not in names:
            raise InputError(f"expected KEY=VALUE with KEY one of {', '.join(names)}; got "
                             f"{item!r}", field="--sonar")
        try:
            v = int(value) if names[name].type in (int, "int") else float(value)
        except ValueError:
            raise InputError(f"{name}: not a number: {value!r}", field="--sonar") from None
        if not math.isfinite(v):
            raise InputError(f"{name}: must be finite", field="--sonar")
        vals[name] = v
    p = replace(base, **vals)
    _check(p)
    return p


def _check(p: PhysicsParams) -> None:
    positive = ("radius", "frequency", "cycles", "ring_time", "max_range", "resolution",
                "counter_speed", "tvg_steps", "threshold", "snr_at_max_range",
                "rough_correlation", "dt", "beam_cut", "pressure", "tvg_start")
    for name in positive:
        if not getattr(p, name) > 0:
            raise InputError(f"{name} must be positive, got {getattr(p, name)}",
                             field="--sonar")
    for name in ("blanking", "pointing_jitter", "rough_height", "reflectance"):
        if getattr(p, name) < 0:
            raise InputError(f"{name} must not be negative", field="--sonar")
    if not 0 <= p.humidity <= 100:
        raise InputError("humidity must be in [0, 100] %", field="--sonar")
    if p.max_order not in (0, 1, 2):
        raise InputError("max_order must be 0, 1 or 2", field="--sonar")
    if 2 * p.max_range / p.counter_speed <= p.blanking:
        raise InputError("the timeout must come after the blanking", field="--sonar")
    if 2 * p.max_range / p.counter_speed <= p.tvg_start:
        raise InputError("the timeout must come after tvg_start (the gain law's first step)",
                         field="--sonar")


def piston_power(theta, ka: float) -> np.ndarray:
    """``P(theta) = [2 J1(ka sin theta) / (ka sin theta)]^2`` (8.3.3): the piston's two-way
    amplitude directivity (one-way power); zero behind the face (``|theta| >= 90 deg``).

    Parameters
    ----------
    theta : float or array_like
        Off-axis angle (rad).
    ka : float
        Wavenumber times piston radius.

    Returns
    -------
    ndarray
        ``P(theta)`` in [0, 1], shape of ``theta``.

    Examples
    --------
    >>> round(float(piston_power(0.0, 15.5)), 6), float(piston_power(np.pi, 15.5))
    (1.0, 0.0)
    """
    th = np.asarray(theta, dtype=float)
    x = ka * np.abs(np.sin(th))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.where(x < 1e-8, 1.0, 2.0 * j1(x) / np.where(x < 1e-8, 1.0, x))
    return np.where(np.cos(th) > 0, d * d, 0.0)


def keller_factor(phi: float, n: float) -> float:
    """Monostatic Keller wedge factor ``|F|`` (``|D_GTD| = |F| / sqrt(2 pi k)``), rigid faces.

    ``n pi`` is the wedge's exterior angle (2 for a knife edge, 1.5 for a 90-degree
    corner) and ``phi`` the direction to the sensor from one face (``0 < phi < n pi``).
    Keller (1962); for ``phi = phi'``: ``sin(pi/n)/n [1/(cos(pi/n) - 1) + 1/(cos(pi/n) -
    cos(2 phi / n))]``.

    Parameters
    ----------
    phi : float
        Direction to the sensor measured from one face (rad).
    n : float
        Exterior angle of the wedge over pi.

    Returns
    -------
    float
        ``|F|`` (dimensionless); infinite on a shadow or reflection boundary.

    Examples
    --------
    >>> round(keller_factor(0.75 * np.pi, 1.5), 3)
    0.77
    """
    s, cp = math.sin(math.pi / n), math.cos(math.pi / n)
    with np.errstate(divide="ignore"):
        a = 1.0 / (cp - 1.0)
        den = cp - math.cos(2.0 * phi / n)
        b = 1.0 / den if abs(den) > 1e-12 else math.inf
    return abs(s / n * (a + b))


# ---- the compiled ping -----------------------------------------------------------------------
_njit = numba.njit(cache=True, error_model="numpy", fastmath=False)


@_njit
def _splitmix(state):
    state = (state + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = state
    z = ((z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(
        0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(
        0xFFFFFFFFFFFFFFFF)
    z = z ^ (z >> np.uint64(31))
    return state, (float(z >> np.uint64(11)) + 0.5) / 9007199254740992.0


@_njit
def _gauss2(state):
    state, u1 = _splitmix(state)
    state, u2 = _splitmix(state)
    r = math.sqrt(-2.0 * math.log(u1))
    return state, r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)


@_njit
def _cross(px, py, qx, qy, ax, ay, bx, by):
    """Segments p-q and a-b: (crossing?, parameter along p-q)."""
    rx, ry = qx - px, qy - py
    sx, sy = bx - ax, by - ay
    den = rx * sy - ry * sx
    if abs(den) < 1e-15:
        return False, 0.0
    wx, wy = ax - px, ay - py
    t = (wx * sy - wy * sx) / den
    u = (wx * ry - wy * rx) / den
    return (t >= 0.0) and (t <= 1.0) and (u >= 0.0) and (u <= 1.0), t


@_njit
def _reflect(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / ee
    fx, fy = ax + t * ex, ay + t * ey
    return 2.0 * fx - px, 2.0 * fy - py


@_njit
def _leg_blocked(px, py, qx, qy, occ_a, occ_b, cyl_c, cyl_r, ex0, ex1, ex2, ex3, own_cyl):
    dx, dy = qx - px, qy - py
    ln = math.sqrt(dx * dx + dy * dy)
    if ln < 3e-3:
        return False
    ux, uy = dx / ln, dy / ln
    px, py = px + 1e-3 * ux, py + 1e-3 * uy
    qx, qy = qx - 1e-3 * ux, qy - 1e-3 * uy
    for w in range(occ_a.shape[0]):
        if w == ex0 or w == ex1 or w == ex2 or w == ex3:
            continue
        hit, _ = _cross(px, py, qx, qy, occ_a[w, 0], occ_a[w, 1], occ_b[w, 0], occ_b[w, 1])
        if hit:
            return True
    for c in range(cyl_c.shape[0]):
        if c == own_cyl:
            continue
        # distance from the centre to the leg
        wx, wy = cyl_c[c, 0] - px, cyl_c[c, 1] - py
        t = wx * ux + wy * uy
        lim = ln - 2e-3
        t = min(max(t, 0.0), lim)
        cx, cy = px + t * ux - cyl_c[c, 0], py + t * uy - cyl_c[c, 1]
        if cx * cx + cy * cy < cyl_r[c] * cyl_r[c]:
            return True
    return False


@_njit
def _path_ok(sx, sy, qx, qy, e, order, mseg, mreal, own, own_cyl, occ_a, occ_b, cyl_c,
             cyl_r):
    """Whether the unfolded path sensor -> q of entry ``e`` is valid and unobstructed."""
    o = order[e]
    m1, m2 = mreal[e, 0], mreal[e, 1]
    o0, o1 = own[e, 0], own[e, 1]
    oc = own_cyl[e]
    if o == 0:
        return not _leg_blocked(sx, sy, qx, qy, occ_a, occ_b, cyl_c, cyl_r, o0, o1, -1, -1,
                                oc)
    hit1, u1 = _cross(sx, sy, qx, qy, mseg[e, 0], mseg[e, 1], mseg[e, 2], mseg[e, 3])
    if not hit1:
        return False
    x1x, x1y = sx + u1 * (qx - sx), sy + u1 * (qy - sy)
    a1x, a1y, b1x, b1y = occ_a[m1, 0], occ_a[m1, 1], occ_b[m1, 0], occ_b[m1, 1]
    if _leg_blocked(sx, sy, x1x, x1y, occ_a, occ_b, cyl_c, cyl_r, o0, o1, m1, m2, oc):
        return False
    if o == 1:
        rx, ry = _reflect(qx, qy, a1x, a1y, b1x, b1y)
        return not _leg_blocked(x1x, x1y, rx, ry, occ_a, occ_b, cyl_c, cyl_r, o0, o1, m1,
                                m2, oc)
    hit2, u2 = _cross(sx, sy, qx, qy, mseg[e, 4], mseg[e, 5], mseg[e, 6], mseg[e, 7])
    if not hit2 or u2 <= u1:
        return False
    x2x, x2y = sx + u2 * (qx - sx), sy + u2 * (qy - sy)
    r2x, r2y = _reflect(x2x, x2y, a1x, a1y, b1x, b1y)
    if _leg_blocked(x1x, x1y, r2x, r2y, occ_a, occ_b, cyl_c, cyl_r, o0, o1, m1, m2, oc):
        return False
    rqx, rqy = _reflect(qx, qy, a1x, a1y, b1x, b1y)
    rqx, rqy = _reflect(rqx, rqy, occ_a[m2, 0], occ_a[m2, 1], occ_b[m2, 0], occ_b[m2, 1])
    return not _leg_blocked(r2x, r2y, rqx, rqy, occ_a, occ_b, cyl_c, cyl_r, o0, o1, m1, m2,
                            oc)


@_njit
def _dirx(table, step, x):
    """Table look-up of ``P`` at ``x = ka |sin theta|``."""
    f = x / step
    i = int(f)
    if i >= table.shape[0] - 1:
        return 0.0
    w = f - i
    return table[i] * (1.0 - w) + table[i + 1] * w


@_njit
def _pulse(table, step, t):
    if t < 0.0:
        return 0.0
    i = int(t / step)
    if i >= table.shape[0]:
        return 0.0
    return table[i]


@_njit
def _ping_kernel(S, seeds, tfa,
                 sw_a, sw_b, sw_e,
                 rw_a, rw_b, rw_e, rw_f0, rw_n, fac_p, fac_n,
                 pt_p, pt_kind, pt_rad, pt_sec, pt_wedge, pt_e,
                 order, mseg, mreal, own, own_cyl,
                 occ_a, occ_b, cyl_c, cyl_r,
                 dir_table, dir_step, pulse_table, pulse_step, pulse_len,
                 ratio, sigma,
                 k, ka, c, resid_alpha, refl, fac_w, corr, lam, gtd_cap, listed_n,
                 dt, j_blank, j_max, thresh, counter_c, res, max_range, beam_cut,
                 trace_env):
    n = S.shape[0]
    out_r = np.full(n, np.nan)
    out_kind = np.full(n, -1, np.int64)
    out_order = np.full(n, -1, np.int64)
    nsamp = j_max + pulse_len + 2
    env_re = np.zeros(nsamp)
    env_im = np.zeros(nsamp)
    kmax = 8192
    c_tau = np.empty(kmax)
    c_re = np.empty(kmax)
    c_im = np.empty(kmax)
    c_kind = np.empty(kmax, np.int64)
    c_ord = np.empty(kmax, np.int64)
    t_max = j_max * dt
    r_reach = c * t_max / 2.0 + 0.05
    floor_amp = thresh * 1e-3
    floor_facet = thresh * 1e-2  # a hundred such facets in random phase: 0.1 threshold
    stride = max(int(0.02 / fac_w), 1)
    cos_cut = math.cos(beam_cut)
    for p in range(n):
        sx, sy, h = S[p, 0], S[p, 1], S[p, 2]
        hx, hy = math.cos(h), math.sin(h)
        nc = 0
        # ---- specular walls (image sources)
        for i in range(sw_a.shape[0]):
            e = sw_e[i]
            ax, ay, bx, by = sw_a[i, 0], sw_a[i, 1], sw_b[i, 0], sw_b[i, 1]
            ex, ey = bx - ax, by - ay
            ee = ex * ex + ey * ey
            t = ((sx - ax) * ex + (sy - ay) * ey) / ee
            if t < 0.0 or t > 1.0:
                continue
            fx, fy = ax + t * ex, ay + t * ey
            vx, vy = fx - sx, fy - sy
            d = math.sqrt(vx * vx + vy * vy)
            if d < 1e-6 or d > r_reach:
                continue
            cth = (vx * hx + vy * hy) / d
            if cth <= 0.0:
                continue
            sth = abs(vx * hy - vy * hx) / d
            amp = _dirx(dir_table, dir_step, ka * sth) * refl * math.exp(-resid_alpha * 2 * d)
            if order[e] > 0:
                amp *= refl ** order[e]
            if amp < floor_amp:
                continue
            if not _path_ok(sx, sy, fx, fy, e, order, mseg, mreal, own, own_cyl, occ_a,
                            occ_b, cyl_c, cyl_r):
                continue
            if nc < kmax:
                ph = 2.0 * k * d
                c_tau[nc] = 2.0 * d / c
                c_re[nc] = amp * math.cos(ph)
                c_im[nc] = -amp * math.sin(ph)
                c_kind[nc] = 0
                c_ord[nc] = order[e]
                nc += 1
        # ---- rough walls: facets
        for i in range(rw_a.shape[0]):
            e = rw_e[i]
            ax, ay, bx, by = rw_a[i, 0], rw_a[i, 1], rw_b[i, 0], rw_b[i, 1]
            ex, ey = bx - ax, by - ay
            L = math.sqrt(ex * ex + ey * ey)
            tx, ty = ex / L, ey / L
            u0 = (sx - ax) * tx + (sy - ay) * ty
            fx, fy = ax + u0 * tx, ay + u0 * ty
            vx, vy = fx - sx, fy - sy
            d = math.sqrt(vx * vx + vy * vy)
            if d < 1e-6 or d > r_reach:
                continue
            nx, ny = vx / d, vy / d
            sgn = nx * ty - ny * tx
            beta = math.atan2(nx * hy - ny * hx, nx * hx + ny * hy)  # heading from normal
            # angles alpha(u) = sgn * atan((u - u0) / d) inside [beta - cut, beta + cut]
            lo = max(beta - beam_cut, -1.55)
            hi = min(beta + beam_cut, 1.55)
            # an image is seen only through its mirror(s): narrow to their window
            for mm in range(order[e]):
                pax, pay = mseg[e, 4 * mm] - sx, mseg[e, 4 * mm + 1] - sy
                pbx, pby = mseg[e, 4 * mm + 2] - sx, mseg[e, 4 * mm + 3] - sy
                if nx * pax + ny * pay <= 0.0 or nx * pbx + ny * pby <= 0.0:
                    continue
                aa = math.atan2(nx * pay - ny * pax, nx * pax + ny * pay)
                ab = math.atan2(nx * pby - ny * pbx, nx * pbx + ny * pby)
                lo = max(lo, min(aa, ab) - 0.01)
                hi = min(hi, max(aa, ab) + 0.01)
            if lo >= hi:
                continue
            span = math.sqrt(max(r_reach * r_reach - d * d, 0.0))
            ua = u0 + sgn * d * math.tan(lo)
            ub = u0 + sgn * d * math.tan(hi)
            if ua > ub:
                ua, ub = ub, ua
            ua = max(ua, u0 - span, 0.0)
            ub = min(ub, u0 + span, L)
            if ua >= ub:
                continue
            nf = rw_n[i]
            f0 = rw_f0[i]
            ia = max(int(ua / fac_w) - 1, 0)
            ib = min(int(ub / fac_w) + 1, nf)
            refl_o = refl ** (order[e] + 0.0)
            last_f, last_ok = -(1 << 30), False
            for f in range(f0 + ia, f0 + ib):
                qx, qy = fac_p[f, 0], fac_p[f, 1]
                wx, wy = qx - sx, qy - sy
                R = math.sqrt(wx * wx + wy * wy)
                if R > r_reach or R < 1e-6:
                    continue
                cth = (wx * hx + wy * hy) / R
                if cth < cos_cut:
                    continue
                sth = abs(wx * hy - wy * hx) / R
                pdir = _dirx(dir_table, dir_step, ka * sth)
                # facet normal, facing the sensor
                mx, my = fac_n[f, 0], fac_n[f, 1]
                cpsi = -(mx * wx + my * wy) / R
                if cpsi < 0.0:
                    cpsi = -cpsi
                spsi = math.sqrt(max(1.0 - cpsi * cpsi, 0.0))
                arg = k * fac_w * spsi
                sinc = 1.0 if arg < 1e-8 else math.sin(arg) / arg
                # Kirchhoff strip (width w) relative to a plane's 1/(2R); a 2-D rough surface
                # keeps sqrt(l / z_v) of the vertical Fresnel zone z_v = sqrt(lambda R / 2)
                vert = math.sqrt(min(corr / math.sqrt(lam * R / 2.0), 1.0))
                amp = (pdir * fac_w * math.sqrt(k / (math.pi * R)) * sinc * cpsi * vert
                       * refl_o * math.exp(-resid_alpha * 2 * R))
                if abs(amp) < floor_facet:
                    continue
                # validity and occlusion on every stride-th facet (2 cm): a shadow's edge
                # is placed to 2 cm, at a fifth of the cost
                if f - last_f >= stride or f < last_f:
                    last_ok = _path_ok(sx, sy, qx, qy, e, order, mseg, mreal, own, own_cyl,
                                       occ_a, occ_b, cyl_c, cyl_r)
                    last_f = f
                if not last_ok:
                    continue
                if nc < kmax:
                    ph = 2.0 * k * R + 0.25 * math.pi
                    c_tau[nc] = 2.0 * R / c
                    c_re[nc] = amp * math.cos(ph)
                    c_im[nc] = -amp * math.sin(ph)
                    c_kind[nc] = 1
                    c_ord[nc] = order[e]
                    nc += 1
        # ---- points: edges, corners, cylinders
        for i in range(pt_p.shape[0]):
            e = pt_e[i]
            px, py = pt_p[i, 0], pt_p[i, 1]
            vx, vy = px - sx, py - sy
            dist = math.sqrt(vx * vx + vy * vy)
            rad = pt_rad[i]
            if dist <= rad + 1e-6 or dist - rad > r_reach:
                continue
            cth = (vx * hx + vy * hy) / dist
            if cth <= 0.0:
                continue
            # visible only from its open sector
            back = math.atan2(-vy, -vx)
            rel = back - pt_sec[i, 0]
            while rel < 0.0:
                rel += 2.0 * math.pi
            while rel >= 2.0 * math.pi:
                rel -= 2.0 * math.pi
            if rel > pt_sec[i, 1]:
                continue
            sth = abs(vx * hy - vy * hx) / dist
            pdir = _dirx(dir_table, dir_step, ka * sth)
            kind = pt_kind[i]
            rng_ = dist - rad
            if kind == 2:  # edge: Keller GTD
                nw = pt_wedge[i]
                if nw <= 0.0:  # listed edge: a wedge seen along its bisector
                    nw = listed_n
                    phi = 0.5 * nw * math.pi
                else:
                    phi = min(max(rel, 1e-6), nw * math.pi - 1e-6)
                sp, cp = math.sin(math.pi / nw), math.cos(math.pi / nw)
                den = cp - math.cos(2.0 * phi / nw)
                fb = 1.0 / den if abs(den) > 1e-9 else 1e9
                F = abs(sp / nw * (1.0 / (cp - 1.0) + fb))
                F = min(F, gtd_cap)
                amp = pdir * F / math.sqrt(math.pi * k * rng_)
                ph = 2.0 * k * rng_ - 0.25 * math.pi
            elif kind == 1:  # concave corner: double-bounce image
                amp = pdir * refl * refl
                ph = 2.0 * k * rng_
            else:  # cylinder: convex mirror
                amp = pdir * refl * math.sqrt(rad / (rad + rng_))
                ph = 2.0 * k * rng_
            amp *= math.exp(-resid_alpha * 2 * rng_) * refl ** (order[e] + 0.0)
            if amp < floor_amp:
                continue
            qx, qy = px - rad * vx / dist, py - rad * vy / dist
            if not _path_ok(sx, sy, qx, qy, e, order, mseg, mreal, own, own_cyl, occ_a,
                            occ_b, cyl_c, cyl_r):
                continue
            if nc < kmax:
                c_tau[nc] = 2.0 * rng_ / c
                c_re[nc] = amp * math.cos(ph)
                c_im[nc] = -amp * math.sin(ph)
                c_kind[nc] = 2 if kind == 2 else (3 if kind == 1 else 4)
                c_ord[nc] = order[e]
                nc += 1
        # ---- the envelope on the grid, built in order of arrival only as far as the
        # first crossing (arrivals after it cannot change the reading)
        full = p == 0 and trace_env.shape[0] > 0
        srt = np.argsort(c_tau[:nc])
        nxt = 0
        jlo, jhi = nsamp, 0
        st = seeds[p]
        t_sig = math.inf
        prev_nr, prev_ni = 0.0, 0.0
        j = j_blank - 1
        while True:
            # add every arrival that has begun by sample j + 1
            while nxt < nc and (full or c_tau[srt[nxt]] <= (j + 1) * dt):
                m = srt[nxt]
                nxt += 1
                ja = int(math.ceil(c_tau[m] / dt))
                if ja > j_max:
                    continue
                jb = min(ja + pulse_len, nsamp - 1)
                for jj in range(ja, jb):
                    s = _pulse(pulse_table, pulse_step, jj * dt - c_tau[m])
                    env_re[jj] += c_re[m] * s
                    env_im[jj] += c_im[m] * s
                jlo = min(jlo, ja)
                jhi = max(jhi, jb)
            j += 1
            if j >= j_max:
                break
            if j >= jhi:
                if nxt >= nc:
                    break
                # nothing until the next arrival: jump to it
                j = max(j, int(math.ceil(c_tau[srt[nxt]] / dt)) - 1)
                continue
            g = ratio[j]
            mr, mi = env_re[j] * g, env_im[j] * g
            mag = math.sqrt(mr * mr + mi * mi)
            nr, ni = 0.0, 0.0
            if mag > 0.25 * thresh:
                st, z1, z2 = _gauss2(st)
                nr, ni = sigma[j] * z1, sigma[j] * z2
                mag = math.sqrt((mr + nr) ** 2 + (mi + ni) ** 2)
            if mag >= thresh:
                if j == j_blank:
                    t_sig = j * dt
                else:
                    # bisection on the exact envelope between samples j-1 and j
                    t0, t1 = (j - 1) * dt, j * dt
                    for _ in range(12):
                        tm = 0.5 * (t0 + t1)
                        w = (tm - t0) / dt
                        er, ei = 0.0, 0.0
                        for m in range(nc):
                            s = _pulse(pulse_table, pulse_step, tm - c_tau[m])
                            er += c_re[m] * s
                            ei += c_im[m] * s
                        gg = ratio[j - 1] if w < 0.5 else ratio[j]
                        er = er * gg + prev_nr * (1.0 - w) + nr * w
                        ei = ei * gg + prev_ni * (1.0 - w) + ni * w
                        if math.sqrt(er * er + ei * ei) >= thresh:
                            t1 = tm
                        else:
                            t0 = tm
                    t_sig = t1
                break
            prev_nr, prev_ni = nr, ni
        # who made it: the largest arrival at the crossing
        if math.isfinite(t_sig) and t_sig <= tfa[p]:
            best, bm = -1.0, -1
            for m in range(nc):
                s = _pulse(pulse_table, pulse_step, t_sig - c_tau[m])
                a2 = (c_re[m] * c_re[m] + c_im[m] * c_im[m]) * s * s
                if a2 > best:
                    best, bm = a2, m
            tc = t_sig
            if bm >= 0:
                out_kind[p] = c_kind[bm]
                out_order[p] = c_ord[bm]
        elif tfa[p] < t_max:
            tc = tfa[p]
            out_kind[p] = 5
        else:
            tc = math.inf
        if math.isfinite(tc):
            r = math.floor(tc * counter_c / 2.0 / res + 1e-9) * res
            if r < max_range - 1e-9:
                out_r[p] = round(r, 6)
            else:
                out_kind[p] = -1
                out_order[p] = -1
        if p == 0 and trace_env.shape[0] > 0:
            for j in range(min(trace_env.shape[0], nsamp)):
                trace_env[j] = math.sqrt(env_re[j] ** 2 + env_im[j] ** 2)
        for j in range(jlo, min(jhi + 1, nsamp)):
            env_re[j] = 0.0
            env_im[j] = 0.0
    return out_r, out_kind, out_order


# ---- the world ------------------------------------------------------------------------------
class PhysicalSonar:
    """The Polaroid sonar in a room, computed from acoustics (module docstring).

    Parameters
    ----------
    env : Environment
        The room (m, room frame).
    params : PhysicsParams
        The transducer, air and receiver (default: ``PHYSICAL``).

    Raises
    ------
    InputError
        If ``params`` cannot run (see :func:`parse_sonar`).

    Examples
    --------
    >>> from thesis_lib.world import load_environment
    >>> sonar = PhysicalSonar(load_environment("empty"))
    >>> r = sonar.ping(np.array([[2.0, 1.0, -np.pi / 2]]), np.random.default_rng(0))
    >>> bool(0.95 < r[0] < 1.05)   # the south wall, 1 m away
    True
    """

    def __init__(self, env: Environment, params: PhysicsParams = PHYSICAL):
        from thesis_lib.sonar.simulate import CORNER as S_CORNER
        from thesis_lib.sonar.simulate import CYLINDER as S_CYL
        from thesis_lib.sonar.simulate import EDGE as S_EDGE
        from thesis_lib.sonar.simulate import SimulatorParams, Sonar

        _check(params)
        self.env = env
        self.params = params
        p = params
        # the reflector set (real and mirrored, with mirror chains) of the model simulator
        ref = Sonar(env, params=SimulatorParams(max_bounces=p.max_order)).ref
        self.ref = ref
        nwl = len(ref.wa)
        nent = nwl + len(ref.pp)
        self.order = ref.order.astype(np.int64)
        mseg = np.column_stack([ref.m1a, ref.m1b, ref.m2a, ref.m2b]).astype(float)
        self.mseg = np.nan_to_num(mseg, nan=0.0)
        self.mreal = np.column_stack([ref.m1, ref.m2]).astype(np.int64)
        own = np.full((nent, 2), -1, np.int64)
        own[:nwl, 0] = ref.wsrc
        for i, ws in enumerate(ref.powners):
            for j, w in enumerate(list(ws)[:2]):
                own[nwl + i, j] = w
        self.own = own
        own_cyl = np.full(nent, -1, np.int64)
        own_cyl[nwl:] = ref.pcyl
        self.own_cyl = own_cyl
        self.occ_a = env.wall_a.astype(float)
        self.occ_b = env.wall_b.astype(float)
        self.cyl_c = env.cylinder_centers.astype(float).reshape(-1, 2)
        self.cyl_r = env.cylinder_radii.astype(float)
        spec = ref.wspec
        idx = np.arange(nwl)
        self.sw_a, self.sw_b = ref.wa[spec].copy(), ref.wb[spec].copy()
        self.sw_e = idx[spec].astype(np.int64)
        rough = ~spec
        self.rw_a, self.rw_b = ref.wa[rough].copy(), ref.wb[rough].copy()
        self.rw_e = idx[rough].astype(np.int64)
        self._facets(ref)
        # points
        kinds = {S_EDGE: 2, S_CORNER: 1, S_CYL: 0}
        self.pt_p = ref.pp.copy()
        self.pt_kind = np.array([kinds[k] for k in ref.pkind], np.int64)
        self.pt_rad = ref.pradius.astype(float)
        self.pt_sec = ref.psector.astype(float).reshape(-1, 2)
        # an edge's wedge (exterior angle n pi) is its open sector, unchanged by mirroring;
        # a listed edge (sector everywhere) gets n = 0: the kernel uses listed_wedge
        wedges = []
        for i in range(len(ref.pp)):
            if self.pt_kind[i] != 2:
                wedges.append(0.0)
                continue
            w = float(self.pt_sec[i, 1])
            wedges.append(0.0 if w >= 2 * math.pi - 1e-9 else w / math.pi)
        self.pt_wedge = np.array(wedges, float)
        self.pt_e = (nwl + np.arange(len(ref.pp))).astype(np.int64)
        # tables
        x = np.arange(0.0, 80.0, 0.002)
        with np.errstate(invalid="ignore", divide="ignore"):
            dd = np.where(x < 1e-9, 1.0, 2.0 * j1(x) / np.where(x < 1e-9, 1.0, x))
        self.dir_table, self.dir_step = dd * dd, 0.002
        tp = p.cycles / p.frequency
        self.pulse_step = 0.25e-6
        t = np.arange(0.0, tp + 6 * p.ring_time, self.pulse_step)
        up = 1.0 - np.exp(-np.minimum(t, tp) / p.ring_time)
        self.pulse_table = np.where(t <= tp, up, up * np.exp(-(t - tp) / p.ring_time))
        self.pulse_len = int(np.ceil((tp + 6 * p.ring_time) / p.dt)) + 1
        # the gain: 16 equal dB steps between tvg_start and the timeout, each holding the
        # ideal law (spreading x design absorption) at its start; before tvg_start, the
        # first step's gain
        t_max = 2 * p.max_range / p.counter_speed
        self.j_max = int(np.ceil(t_max / p.dt))
        self.j_blank = int(np.ceil(p.blanking / p.dt))
        tj = np.arange(self.j_max + self.pulse_len + 3) * p.dt
        c = p.c
        a_np = p.tvg_absorption * math.log(10) / 20.0  # nepers per metre of path

        def ideal(tt):
            return c * tt * np.exp(a_np * c * tt)

        edges = p.tvg_start * (t_max / p.tvg_start) ** (np.arange(p.tvg_steps + 1)
                                                         / p.tvg_steps)
        step = np.clip(np.searchsorted(edges, tj, side="right") - 1, 0, p.tvg_steps - 1)
        g_step = ideal(edges[step])
        with np.errstate(divide="ignore", invalid="ignore"):
            self.ratio = np.where(tj > 0, g_step / ideal(np.maximum(tj, 1e-12)), 0.0)
        g_top = ideal(edges[p.tvg_steps - 1])
        sig_top = p.threshold / p.snr_at_max_range
        self.sigma = sig_top * g_step / g_top
        # noise-only false alarms: Rayleigh tail per sample, as a cumulative hazard
        haz = np.exp(-p.threshold ** 2 / (2 * self.sigma ** 2))
        haz[: self.j_blank] = 0.0
        haz[self.j_max:] = 0.0
        self.hazard = np.cumsum(haz)
        self.resid_alpha = (p.absorption - p.tvg_absorption) * math.log(10) / 20.0
        self.trace = np.zeros(0)

    def _facets(self, ref) -> None:
        """Each real rough wall's random surface, cut into facets; mirrored for images."""
        p = self.params
        w = p.rough_correlation  # one facet per correlation length
        self.fac_w = w
        real = {}
        for j, wall in enumerate(self.env.walls):
            if wall.surface != "rough":
                continue
            a, b = np.asarray(wall.a, float), np.asarray(wall.b, float)
            L = float(np.hypot(*(b - a)))
            n = max(int(np.ceil(L / w)), 1)
            rng = np.random.default_rng(np.random.SeedSequence([p.surface_seed, j]))
            # Gaussian-correlated heights: white noise smoothed by exp(-2 x^2 / l^2), so
            # that the correlation is exp(-x^2 / l^2)
            pad = 8
            white = rng.standard_normal(n + 2 * pad)
            xk = np.arange(-pad, pad + 1) * w
            kern = np.exp(-2.0 * xk ** 2 / p.rough_correlation ** 2)
            z = np.convolve(white, kern, mode="same")[pad:pad + n]
            z = z / max(np.std(z), 1e-12) * p.rough_height if p.rough_height > 0 else z * 0
            slope = np.gradient(z, w) if n > 1 else np.zeros(1)
            u = (np.arange(n) + 0.5) * (L / n)
            tvec = (b - a) / L
            nvec = np.array([-tvec[1], tvec[0]])
            pos = a + u[:, None] * tvec + z[:, None] * nvec
            nrm = nvec[None, :] - slope[:, None] * tvec[None, :]
            nrm /= np.hypot(nrm[:, 0], nrm[:, 1])[:, None]
            real[j] = (pos, nrm)
        rough = ~ref.wspec
        P, N, f0, nf = [], [], [], []
        count = 0
        A, B = self.occ_a, self.occ_b
        for e in np.flatnonzero(rough):
            j = int(ref.wsrc[e])
            pos, nrm = real[j]
            pos, nrm = pos.copy(), nrm.copy()
            # mirror into unfolded space: first through wall m2 (if any), then m1
            for m in (int(ref.m2[e]), int(ref.m1[e])):
                if m < 0:
                    continue
                pos = _reflect_np(pos, A[m], B[m])
                nrm = _reflect_np(nrm, np.zeros(2), B[m] - A[m])  # a direction
            # orient along the entry's own a -> b
            a_e = ref.wa[e]
            tt = ref.wb[e] - a_e
            along = (pos - a_e) @ tt / (tt @ tt)
            order = np.argsort(along)
            P.append(pos[order])
            N.append(nrm[order])
            f0.append(count)
            nf.append(len(pos))
            count += len(pos)
        self.fac_p = np.vstack(P) if P else np.zeros((0, 2))
        self.fac_n = np.vstack(N) if N else np.zeros((0, 2))
        self.rw_f0 = np.array(f0, np.int64)
        self.rw_n = np.array(nf, np.int64)

    @property
    def ka(self) -> float:
        """The transducer's ``ka`` (:attr:`PhysicsParams.ka`).
        """
        return self.params.ka

    def ping(self, sensor, rng: np.random.Generator, *, return_source: bool = False,
             trace: bool = False):
        """Readings for sensor poses ``(N, 3)`` ``[x, y, beam heading]`` (m, rad).

        Parameters
        ----------
        sensor : array_like, shape (N, 3)
            Sensor poses (m, rad, room frame).
        rng : numpy.random.Generator
            Draws the pointing jitter, the noise seeds and the false-alarm times.
        return_source : bool
            Also return the kind and bounces of each reading.
        trace : bool
            Keep the first ping's envelope in ``self.trace`` (for :meth:`one_ping`).

        Returns
        -------
        r : ndarray, shape (N,)
            Ranges (m; multiples of the resolution, NaN for no echo).
        kind : ndarray of int, shape (N,)
            With ``return_source``: the kind of the strongest arrival at the crossing
            (:data:`KIND_NAMES`; -1 none).
        bounces : ndarray of int, shape (N,)
            With ``return_source``: its specular bounces (0 direct, -1 none).
        """
        s = np.array(sensor, dtype=float).reshape(-1, 3)
        n = len(s)
        p = self.params
        if p.pointing_jitter > 0:
            s[:, 2] += p.pointing_jitter * rng.standard_normal(n)
        seeds = rng.integers(0, np.iinfo(np.int64).max, n, dtype=np.int64).astype(np.uint64)
        e = rng.standard_exponential(n)
        j = np.searchsorted(self.hazard, e, side="left")
        tfa = np.where(j < self.j_max, j * p.dt, np.inf)
        trace_env = np.zeros(self.j_max + self.pulse_len + 2) if trace else np.zeros(0)
        r, kind, order = _ping_kernel(
            s, seeds, tfa,
            self.sw_a, self.sw_b, self.sw_e,
            self.rw_a, self.rw_b, self.rw_e, self.rw_f0, self.rw_n, self.fac_p, self.fac_n,
            self.pt_p, self.pt_kind, self.pt_rad, self.pt_sec, self.pt_wedge, self.pt_e,
            self.order, self.mseg, self.mreal, self.own, self.own_cyl,
            self.occ_a, self.occ_b, self.cyl_c, self.cyl_r,
            self.dir_table, self.dir_step, self.pulse_table, self.pulse_step,
            self.pulse_len, self.ratio, self.sigma,
            p.k, p.ka, p.c, self.resid_alpha, p.reflectance, self.fac_w,
            p.rough_correlation, p.c / p.frequency, p.gtd_cap, p.listed_wedge,
            p.dt, self.j_blank, self.j_max, p.threshold, p.counter_speed, p.resolution,
            p.max_range, p.beam_cut, trace_env)
        if trace:
            self.trace = trace_env
        if return_source:
            return r, kind, order
        return r

    def one_ping(self, pose, rng: np.random.Generator) -> dict:
        """One ping, with everything a figure of it needs: time (s), the envelope before
        the gain, the gain ratio and noise level, the threshold, and the reading.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Sensor pose ``[x, y, beam heading]`` (m, rad, room frame).
        rng : numpy.random.Generator

        Returns
        -------
        dict
            ``t`` (s), ``envelope``, ``gain_ratio`` and ``noise_sd`` (arrays over ``t``),
            ``threshold``, ``blanking`` and ``timeout`` (s), ``range`` (m, NaN for no echo),
            ``kind`` and ``bounces`` (:meth:`ping`).
        """
        r, kind, order = self.ping(np.asarray(pose, float).reshape(1, 3), rng,
                                   return_source=True, trace=True)
        p = self.params
        nt = len(self.trace)
        t = np.arange(nt) * p.dt
        return {"t": t, "envelope": self.trace.copy(), "gain_ratio": self.ratio[:nt],
                "noise_sd": self.sigma[:nt], "threshold": p.threshold,
                "blanking": p.blanking, "timeout": self.j_max * p.dt,
                "range": float(r[0]), "kind": int(kind[0]), "bounces": int(order[0])}


def _reflect_np(points, a, b):
    points = np.atleast_2d(points)
    e = b - a
    t = ((points - a) @ e) / (e @ e)
    foot = a + t[:, None] * e
    return 2 * foot - points


def header_fields(params: PhysicsParams) -> dict:
    """The trace header's keys for the physical world (docs/formats.md).

    Parameters
    ----------
    params : PhysicsParams

    Returns
    -------
    dict
        ``world`` and ``sonar`` (:meth:`PhysicsParams.header`).
    """
    return {"world": "physical", "sonar": params.header()}


def simulate_calibration(out_dir, rng: np.random.Generator, *, seed: int,
                         params: PhysicsParams = PHYSICAL, design=None, progress=None):
    """The 8.2 calibration (:func:`thesis_lib.sonar.calibration.simulate_calibration`'s
    layout and seeding), measured in the physical world. Returns the files written.

    Parameters
    ----------
    out_dir : str or Path
        Folder to write.
    rng : numpy.random.Generator
    seed : int
        Recorded in the trace headers.
    params : PhysicsParams
        The physical world.
    design : CalibrationDesign, optional
        Default: ``CalibrationDesign()``.
    progress : callable, optional
        Called with 1 after each trace.

    Returns
    -------
    list of Path
    """
    from thesis_lib.sonar.calibration import CalibrationDesign
    from thesis_lib.sonar.calibration import simulate_calibration as simulate

    return simulate(out_dir, rng, seed=seed, design=design or CalibrationDesign(),
                    progress=progress, sonar_for=lambda env: PhysicalSonar(env, params),
                    notes="calibration experiment of section 8.2 (figure 8.1), simulated in "
                          f"the physical world (ka = {params.ka:.4g})",
                    header_extra=header_fields(params))


__all__ = ["PhysicsParams", "PHYSICAL", "PhysicalSonar", "parse_sonar", "speed_of_sound",
           "air_absorption", "piston_power", "keller_factor", "header_fields",
           "simulate_calibration", "KIND_NAMES", "asdict"]
