"""Chapter 8's claims: the thesis's sensor models fitted to a calibration session (8.2-8.5),
and the same model families tested against a physical sonar (issue 18).

Two calibration sessions enter:

- the *model world*'s (``data/raw/calibration``), simulated with the thesis's published model
  as the true sensor. Its claims (:func:`fitted_claims`) show that the fit of
  :mod:`thesis_lib.sonar.fit` recovers its simulator's inputs: a check of the fitting code,
  not of a sensor, and each claim says so;
- the *physical world*'s (``data/raw/calibration-physical``, and the same session with a
  smaller transducer), whose echoes are computed from acoustics by
  :mod:`thesis_lib.sonar.physics`, which knows nothing of chapter 8's models. Its claims
  (:func:`physics_claims`) ask the thesis's questions of that sensor: does the ``ka`` fitted
  from the peaks and troughs of the return probability match the transducer's true ``ka``;
  does a rough-wall fringe angle ``phi`` emerge; are the logistic-in-log-power models
  adequate (deviance goodness of fit); does the range bias ``eta + zeta (log P)^2`` emerge.

The notebook (``01_ch8_sensor_model.ipynb``) only calls these and draws.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import optimize, stats
from scipy.special import j1

from thesis_lib.claims import Claim, verdict
from thesis_lib.errors import InputError
from thesis_lib.sonar import fit as F
from thesis_lib.sonar.model import THESIS_MODEL, log_power
from thesis_lib.sonar.physics import PhysicsParams

#: what every model-world claim says of itself (issue 18)
MODEL_WORLD_NOTE = ("model world: the calibration is simulated with the thesis's published "
                    "model as the true sensor, so this shows that the fit recovers its "
                    "simulator's inputs, not a property of a sensor (the ch8.physics-* claims "
                    "test the model against a physical sonar)")


@dataclass(frozen=True)
class PhysicsCheckParams:
    """Tolerances of the physical-world claims (ours: the thesis tests none of these)."""

    ka_tolerance: float = 0.05  # relative: fitted ka against the transducer's true ka
    ratio_tolerance: float = 0.10  # relative: ka ratio of two radii against the radius ratio
    gof_alpha: float = 0.05  # deviance goodness-of-fit test level
    band: float = 0.98  # rough walls: share of readings in the modelled band for p = 1
    longer: float = 0.95  # oblique specular walls: share of non-direct echoes longer than d


PHYSICS_CHECKS = PhysicsCheckParams()


@dataclass
class Session:
    """One calibration directory: its traces, the fit, and the physics that made it."""

    directory: Path
    runs: list
    result: F.SensorFit
    world: str  # "model" or "physical" (the traces' header)
    physics: PhysicsParams | None  # the physical world's parameters, from the header
    simulated: bool


def load_session(directory: str | Path, every: int = 1) -> Session:
    """Read and fit one calibration directory (``thesis fit-sensor``'s fit)."""
    directory = Path(directory)
    runs = F.load_calibration(directory, every=every)
    result = F.fit_sensor(directory, runs=runs)
    headers = [tr.header for _, tr in runs]
    worlds = {h.get("world", "model") for h in headers}
    if len(worlds) != 1:
        raise InputError(f"the traces mix worlds {sorted(worlds)}", path=str(directory),
                         field="world")
    world = worlds.pop()
    physics = None
    if world == "physical":
        sonar = headers[0].get("sonar")
        if not isinstance(sonar, dict):
            raise InputError("a physical-world trace has no 'sonar' parameters",
                             path=str(directory), field="sonar")
        try:
            physics = PhysicsParams(**sonar)
        except TypeError as exc:
            raise InputError(f"the 'sonar' parameters do not match the physics ({exc})",
                             path=str(directory), field="sonar") from None
    simulated = any(h.get("source") == "simulated" for h in headers)
    return Session(directory, runs, result, world, physics, simulated)


# ---- measures shared by both worlds --------------------------------------------------------
def first_null_deg(ka: float) -> float:
    """The piston's first null (deg), the first zero of ``2 J1(ka sin t) / (ka sin t)``,
    found numerically (8.3.3)."""
    x = F.FIRST_NULL_X
    return float(np.degrees(optimize.brentq(lambda t: j1(ka * np.sin(t)), 0.5 * np.arcsin(
        min(x / ka, 1.0)), min(1.5 * np.arcsin(min(x / ka, 1.0)), np.pi / 2))))


def multipath_longer(result: F.SensorFit, oblique: float = float(np.radians(20.0))):
    """The share of the specular wall's non-direct echoes beyond ``oblique`` that read longer
    than the perpendicular distance (8.3.3, figure 8.8), and how many there are."""
    spec = result.readings[result.readings["kind"] == F.SPECULAR]
    obl = spec[(np.abs(spec["theta"]) > oblique) & np.isfinite(spec["r"])]
    indirect = obl[~F.direct_returns(obl["r"], obl["d"], F.FitParams().direct_window)]
    longer = float((indirect["r"] > indirect["d"]).mean()) if len(indirect) else float("nan")
    return longer, len(indirect)


def glm_adequacy(result: F.SensorFit, kind: str, params: F.FitParams | None = None) -> dict:
    """Goodness of fit of the logistic-in-log-power model of ``p`` for ``kind`` (specular or
    edge), refitted at the fitted ``ka`` on the groups :func:`~thesis_lib.sonar.fit.fit_sensor`
    uses: angle bins for the specular wall (its first-null bin left out, 8.3.3), (angle,
    distance) groups for edges (8.4, on log received power).

    Returns the residual deviance, its degrees of freedom, the chi-squared p-value of the
    deviance test, and per group ``x`` (log power), the observed and fitted ``p``, the group
    size and the Pearson residual.
    """
    params = F.FitParams() if params is None else params
    model = result.model
    ka = model.ka
    floor = model.power_floor
    df = result.readings[result.readings["kind"] == kind]
    if not len(df):
        raise InputError(f"no {kind} readings in the fit", field=kind)
    direct = F.direct_returns(df["r"], df["d"], params.direct_window)
    th = np.abs(df["theta"].to_numpy())
    b = F.angle_bins(th, params.angle_bin)
    if kind == F.SPECULAR:
        codes, uniq = pd.factorize(b, sort=True)
        keep = uniq != F.angle_bins(F.first_null(ka), params.angle_bin)
    elif kind == F.EDGE:
        key = pd.MultiIndex.from_arrays([b, np.round(df["d"].to_numpy(), 3)])
        codes, uniq = pd.factorize(key, sort=True)
        keep = np.ones(len(uniq), bool)
    else:
        raise InputError(f"no logistic model for {kind!r} readings", field=kind)
    n = np.bincount(codes).astype(float)
    s = np.bincount(codes, weights=direct.astype(float))
    gth = np.bincount(codes, weights=th) / n
    if kind == F.SPECULAR:
        x = log_power(gth, ka, floor)
    else:
        gd = np.bincount(codes, weights=df["d"].to_numpy()) / n
        x = F.log_received(gth, gd, ka, model.edge.wavelength, floor)
    x, s, n = x[keep], s[keep], n[keep]
    X = sm.add_constant(x, has_constant="add")
    res = sm.GLM(np.column_stack([s, n - s]), X, family=sm.families.Binomial()).fit()
    fitted = res.predict(X)
    pearson = (s / n - fitted) / np.sqrt(np.maximum(fitted * (1 - fitted) / n, 1e-12))
    dev = float(res.deviance)
    dof = int(res.df_resid)
    return {"kind": kind, "deviance": dev, "df": dof,
            "p_value": float(stats.chi2.sf(dev, dof)) if dof > 0 else float("nan"),
            "groups": pd.DataFrame({"log_power": x, "observed": s / n, "fitted": fitted,
                                    "n": n, "pearson": pearson})}


def parameter_table(result: F.SensorFit, physics: PhysicsParams | None = None) -> pd.DataFrame:
    """Every fitted parameter (SI units) with its 95% interval beside the thesis's value, and,
    for a physical session, the transducer's true ``ka``."""
    iv = result.intervals()
    rows = []
    for key in sorted(iv):
        g, k = key.split(".")
        t = getattr(getattr(THESIS_MODEL, g), k)
        v = iv[key]
        truth = physics.ka if (physics is not None and key == "specular.ka") else np.nan
        rows.append((key, t, v.value, v.low, v.high, v.contains(t), truth))
    rows.append(("edge.wavelength", THESIS_MODEL.edge.wavelength, result.model.edge.wavelength,
                 np.nan, np.nan, "not fitted (physics)",
                 physics.c / physics.frequency if physics is not None else np.nan))
    return pd.DataFrame(rows, columns=["parameter", "thesis", "ours", "ci95 low", "ci95 high",
                                       "thesis in ci95", "physics"])


def example_ping(session: Session, rng: np.random.Generator, distance: float = 1.2,
                 incidence: float = 0.0) -> dict:
    """One ping of a physical session's sonar, from the calibration position nearest
    ``distance`` (m) from the specular wall, aimed at the wall at ``incidence`` (rad) from its
    normal: the envelope, gain, threshold and crossing of
    :meth:`~thesis_lib.sonar.physics.PhysicalSonar.one_ping`, plus the wall's perpendicular
    distance ``d`` (m), the counter's ``counter_speed`` (m/s) and a ``title``."""
    from thesis_lib import geometry
    from thesis_lib.sonar.physics import PhysicalSonar

    if session.physics is None:
        raise InputError("not a physical-world calibration", path=str(session.directory),
                         field="world")
    best = None
    for env, tr in session.runs:
        if not env.wall_specular.any():
            continue
        i = int(np.flatnonzero(env.wall_specular)[0])
        a, b = env.wall_a[i][None], env.wall_b[i][None]
        xy = np.asarray(tr.scans[0].true_pose[:2], float)
        foot = geometry.perpendicular_foot(xy[None], a, b)[0][0, 0]
        d = float(np.hypot(*(foot - xy)))
        if best is None or abs(d - distance) < abs(best[0] - distance):
            best = (d, env, xy, foot)
    if best is None:
        raise InputError("no calibration room has a specular wall", path=str(session.directory))
    d, env, xy, foot = best
    heading = float(np.arctan2(*(foot - xy)[::-1])) + incidence
    ping = PhysicalSonar(env, session.physics).one_ping([xy[0], xy[1], heading], rng)
    ping["d"] = d
    ping["counter_speed"] = session.physics.counter_speed
    ping["title"] = (f"one ping: specular wall at {d:.2f} m, {np.degrees(incidence):.0f} deg "
                     "incidence (physical world)")
    return ping

# ---- the model world: the fit against its own simulator ------------------------------------
def fitted_claims(session: Session) -> list[Claim]:
    """The thesis's chapter 8 claims against a calibration fit (figures 8.4-8.11).

    On the model world's calibration each claim's note says that it recovers the
    simulator's inputs (:data:`MODEL_WORLD_NOTE`)."""
    result, simulated = session.result, session.simulated
    model = result.model
    iv = result.intervals()
    note = MODEL_WORLD_NOTE if session.world == "model" and simulated else ""

    def within(key):
        g, k = key.split(".")
        return iv[key].contains(getattr(getattr(THESIS_MODEL, g), k))

    def fmt(key, scale=1.0, unit=""):
        v = iv[key]
        return f"{v.value * scale:.4g} [{v.low * scale:.4g}, {v.high * scale:.4g}]{unit}"

    null_155 = first_null_deg(15.5)
    longer, n_indirect = multipath_longer(result)
    return [
        Claim("ch8.first-null", "The circular piston's P(theta) has its first null at 14.3 deg "
              "for ka = 15.5", "8.3.3", "14.3 deg", f"{null_155:.2f} deg",
              "first zero of 2 J1(ka sin t) / (ka sin t)", verdict(round(null_155, 1) == 14.3),
              simulated=False),
        Claim("ch8.ka", "ka = 15.5 lines up the peaks and troughs of P with the return "
              "probability", "8.3.3, figure 8.9A", "15.5", fmt("specular.ka"),
              "profile likelihood of the logistic GLM, 95% interval",
              verdict(within("specular.ka")), simulated=simulated, notes=note),
        Claim("ch8.outlier-angle", "The bin at P's first null is an outlier, left out of the "
              "fits", "8.3.3, figure 8.10", "14.4 deg",
              f"{model.fit['specular_outlier_angle_deg']:.1f} deg", "bin nearest the fitted "
              "ka's first null",
              verdict(abs(model.fit["specular_outlier_angle_deg"] - 14.4) < 0.01),
              simulated=simulated, notes=note),
        Claim("ch8.rough-p", "Every rough-wall reading falls in one of the bands: p = 1",
              "8.3.2, figure 8.4A", "p = 1", f"{model.fit['rough_p_band']:.4f}",
              "fraction of in-reach readings within 10 cm of the model mean",
              verdict(model.fit["rough_p_band"] >= PHYSICS_CHECKS.band), simulated=simulated,
              notes=note),
        Claim("ch8.rough-phi", "Rough-wall returns come from the beam's fringe: theta_r = "
              "theta_b -+ phi, phi = 3.4 deg", "8.3.2, equation 8.1, figure 8.6", "3.4 deg",
              fmt("rough.phi", 180 / np.pi, " deg"), "binned-Gaussian ML, 95% interval",
              verdict(within("rough.phi")), simulated=simulated, notes=note),
        Claim("ch8.rough-sd", "sigma = dr0 + dtheta_r d |sin theta_r| / cos^2 theta_r with dr0 "
              "= 0.5 cm, dtheta_r = 0.02", "8.3.2, figure 8.7", "0.5 cm, 0.02 rad",
              f"{fmt('rough.dr0', 100, ' cm')}; {fmt('rough.dtheta_r')}",
              "binned-Gaussian ML, 95% intervals",
              verdict(within("rough.dr0") and within("rough.dtheta_r")), simulated=simulated,
              notes=note),
        Claim("ch8.specular-p", "p is logistic in log P with alpha_s = 14.38, beta_s = 2.83",
              "8.3.3, 8.5.1, figure 8.10A", "14.38, 2.83",
              f"{fmt('specular.alpha')}; {fmt('specular.beta')}",
              "grouped-binomial GLM (statsmodels), 95% intervals",
              verdict(within("specular.alpha") and within("specular.beta")),
              simulated=simulated, notes=note),
        Claim("ch8.specular-mu", "delta_mu = eta_s + zeta_s (log P)^2, sigma_s constant: -4.22 "
              "cm, 0.10 cm, 1.26 cm", "8.5.1 (errata), figure 8.10B-C", "-4.22, 0.10, 1.26 cm",
              f"{fmt('specular.eta', 100)}; {fmt('specular.zeta', 100)}; "
              f"{fmt('specular.sigma', 100)} cm", "OLS, residual s.d., 95% intervals",
              verdict(all(within(f"specular.{k}") for k in ("eta", "zeta", "sigma"))),
              simulated=simulated, notes=note),
        Claim("ch8.edge", "Edges follow the same models on received power: alpha_e = 21.24, "
              "beta_e = 3.33, eta_e = 0.023 cm, zeta_e = 0.056 cm, sigma_e = 0.73 cm",
              "8.4, 8.5.1 (errata), figure 8.11", "21.24, 3.33, 0.023, 0.056, 0.73",
              "; ".join(fmt(f"edge.{k}", 100 if k in ("eta", "zeta", "sigma") else 1)
                        for k in ("alpha", "beta", "eta", "zeta", "sigma")),
              "GLM, OLS, 95% intervals",
              verdict(all(within(f"edge.{k}") for k in ("alpha", "beta", "eta", "zeta",
                                                          "sigma"))),
              simulated=simulated, notes=note),
        Claim("ch8.multipath", "At oblique incidence the specular wall's range is always "
              "greater than the perpendicular distance and erratic (multiple specular "
              "reflection)", "8.3.3, figure 8.8", "always greater",
              f"{longer:.3f} of {n_indirect} non-direct echoes beyond 20 deg are longer",
              "fraction of non-direct echoes longer than d",
              verdict(longer >= PHYSICS_CHECKS.longer), simulated=simulated, notes=note),
    ]


# ---- the physical world: the thesis's models against acoustics -----------------------------
def _three(holds: bool, partly: bool) -> str:
    return "holds" if holds else ("partly" if partly else "fails")


def physics_claims(large: Session, small: Session | None = None,
                   checks: PhysicsCheckParams = PHYSICS_CHECKS) -> list[Claim]:
    """Chapter 8's models fitted to physical-world calibrations (issue 18).

    ``large`` is the session with the thesis's transducer (19.2 mm), ``small`` the same
    session with a smaller one: the ``ka`` the fit finds must scale with the radius."""
    for s in (large, small):
        if s is not None and s.physics is None:
            raise InputError("not a physical-world calibration", path=str(s.directory),
                             field="world")
    res, phys = large.result, large.physics
    iv = res.intervals()
    ka = iv["specular.ka"]
    rel = abs(ka.value - phys.ka) / phys.ka
    sim = large.simulated
    world = (f"physical world: echoes computed from acoustics (thesis_lib.sonar.physics), "
             f"transducer radius {phys.radius * 1000:.1f} mm at {phys.frequency / 1000:.1f} kHz")
    out = [Claim(
        "ch8.physics-ka", "The ka that lines up the peaks and troughs of P with the return "
        "probability is the transducer's own ka (8.3.3: 'a value of ka = 15.5 was found to "
        "fit')", "8.3.3, figure 8.9A", "15.5 (radius not given)",
        f"fitted {ka.value:.4g} [{ka.low:.4g}, {ka.high:.4g}] against the transducer's "
        f"{phys.ka:.4g} (off by {rel:.1%})",
        f"|fitted - true| / true at most {checks.ka_tolerance:.0%} (our tolerance)",
        verdict(rel <= checks.ka_tolerance), simulated=sim, notes=world, headline=True)]
    if small is not None:
        ka_s = small.result.model.ka
        ratio = ka_s / ka.value
        want = small.physics.radius / phys.radius
        dev = abs(ratio - want) / want
        out.append(Claim(
            "ch8.physics-ka-radius", "ka is the transducer's: a smaller piston gives a "
            "proportionally smaller fitted ka", "8.3.3", "(not tested in the thesis)",
            f"fitted ka {ka_s:.4g} at {small.physics.radius * 1000:.1f} mm and {ka.value:.4g} "
            f"at {phys.radius * 1000:.1f} mm: ratio {ratio:.3f} against radii {want:.3f}",
            f"ratio within {checks.ratio_tolerance:.0%} of the radius ratio (issue 18)",
            verdict(dev <= checks.ratio_tolerance), simulated=sim, notes=world))
    phi = iv["rough.phi"]
    thesis_phi = THESIS_MODEL.rough.phi
    out.append(Claim(
        "ch8.physics-phi", "Rough-wall returns come from the beam's fringe: theta_r = theta_b "
        "-+ phi, phi = 3.4 deg", "8.3.2, equation 8.1, figure 8.6", "3.4 deg",
        f"{np.degrees(phi.value):.3g} [{np.degrees(phi.low):.3g}, {np.degrees(phi.high):.3g}] "
        "deg", "binned-Gaussian ML, 95% interval: holds if it contains 3.4 deg, partly if "
        "it excludes 0 (a fringe emerges, of another size)",
        _three(phi.contains(thesis_phi), phi.low > 0), simulated=sim,
        notes=world + "; the rough walls are a random surface (rms height "
        f"{phys.rough_height * 1000:.0f} mm, correlation {phys.rough_correlation * 1000:.0f} mm, "
        "assumed): the fringe angle is an output of the facets' scattering, not an input"))
    band = res.model.fit["rough_p_band"]
    out.append(Claim(
        "ch8.physics-rough-p", "Every rough-wall reading falls in one of the bands: p = 1",
        "8.3.2, figure 8.4A", "p = 1", f"{band:.4f}",
        "fraction of in-reach readings within 10 cm of the model mean",
        verdict(band >= checks.band), simulated=sim, notes=world))
    for kind, cid, section, stat in (
            (F.SPECULAR, "ch8.physics-specular-p", "8.3.3, 8.5.1, figure 8.10A",
             "log P(theta)"),
            (F.EDGE, "ch8.physics-edge-p", "8.4, figure 8.11",
             "the log received power log(lambda / d) + log P(theta)")):
        a = glm_adequacy(res, kind)
        out.append(Claim(
            cid, f"The return probability p is logistic in {stat} (the logistic regression "
            "fits the data)", section,
            "fitted, adequacy not reported",
            f"residual deviance {a['deviance']:.1f} on {a['df']} df (p = {a['p_value']:.2g})",
            f"deviance goodness-of-fit test of the grouped-binomial GLM, holds if p >= "
            f"{checks.gof_alpha}", verdict(a["p_value"] >= checks.gof_alpha), simulated=sim,
            notes=world, headline=kind == F.SPECULAR))
    zeta = iv["specular.zeta"]
    eta = iv["specular.eta"]
    out.append(Claim(
        "ch8.physics-range-bias", "A weaker echo reads longer: delta_mu = eta_s + zeta_s "
        "(log P)^2 with zeta_s > 0", "8.5.1 (errata), figure 8.10B", "eta -4.22 cm, zeta "
        "0.10 cm", f"eta {eta.value * 100:.3g} [{eta.low * 100:.3g}, {eta.high * 100:.3g}] cm, "
        f"zeta {zeta.value * 100:.3g} [{zeta.low * 100:.3g}, {zeta.high * 100:.3g}] cm",
        "OLS 95% interval of zeta_s excludes 0 and is positive (the receiver's threshold "
        "crossing comes later on a weaker echo)", verdict(zeta.low > 0), simulated=sim,
        notes=world))
    longer, n_indirect = multipath_longer(res)
    out.append(Claim(
        "ch8.physics-multipath", "At oblique incidence the specular wall's range is always "
        "greater than the perpendicular distance (multiple specular reflection)",
        "8.3.3, figure 8.8", "always greater",
        f"{longer:.3f} of {n_indirect} non-direct echoes beyond 20 deg are longer",
        "fraction of non-direct echoes longer than d", verdict(longer >= checks.longer),
        simulated=sim, notes=world))
    return out


def claims(model_world: Session, large: Session | None = None,
           small: Session | None = None) -> list[Claim]:
    """Every chapter 8 claim: the fit's (model world) then the physical world's."""
    out = fitted_claims(model_world)
    if large is not None:
        out += physics_claims(large, small)
    return out


__all__ = ["MODEL_WORLD_NOTE", "PhysicsCheckParams", "PHYSICS_CHECKS", "Session",
           "load_session", "example_ping", "first_null_deg", "multipath_longer", "glm_adequacy",
           "parameter_table", "fitted_claims", "physics_claims", "claims"]
