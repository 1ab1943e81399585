"""Chapter 8's figures (8.3-8.12) from a :class:`thesis_lib.sonar.fit.SensorFit`.

Each function returns ``(fig, ax)`` (``ax`` an array for multi-panel figures) and never
calls ``show()``; angles are plotted in degrees, ranges in cm, as the thesis does.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from scipy.special import expit

from thesis_lib.plotting import draw_environment
from thesis_lib.sonar import fit as F
from thesis_lib.sonar.model import bin_probabilities, log_power, reading_bins

_PARAMS = F.FitParams()


def _deg(x):
    return np.degrees(np.asarray(x, dtype=float))


def distribution_family(model, d: float = 1.0, theta_b: float = 0.0):
    """Figure 8.3: ``P(X = r)`` of one feature's echo (a specular wall at ``d``, m)."""
    from thesis_lib.sonar.model import specular_wall

    p, mu, sigma = specular_wall(d, theta_b, model)
    r = reading_bins(model)
    pr, _, _ = bin_probabilities(r, p, mu, sigma, model)
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.bar(r * 100, pr, width=1.0, color="#1f5fbf")
    ax.set_xlim((mu - 6 * sigma) * 100, (mu + 6 * sigma) * 100)
    ax.set_xlabel("range r (cm)")
    ax.set_ylabel("P(X = r)")
    ax.set_title(f"p = {float(p):.3f}, mu = {float(mu) * 100:.1f} cm, "
                 f"sigma = {float(sigma) * 100:.2f} cm; no return {1 - float(p):.3f}",
                 fontsize=8)
    return fig, ax


def rough_scatter(result, corrected: bool):
    """Figure 8.4: rough-wall ranges against incidence, with the simple beam model (A) or
    the corrected model of equation 8.1 (B) for each distance."""
    t = result.readings[result.readings["kind"] == F.ROUGH]
    t = t[np.isfinite(t["r"])]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(_deg(t["theta"]), t["r"] * 100, ".", ms=1.5, color="#a0522d", alpha=0.4)
    phi = result.model.rough.phi if corrected else 0.0
    tb = np.radians(np.linspace(-70, 70, 281))
    for d in np.unique(np.round(t["d"], 2)):
        tr, _ = F.dead_zone(tb, phi)
        ax.plot(_deg(tb), d / np.cos(tr) * 100, "k--", lw=0.8)
    ax.set_ylim(0, 260)
    ax.set_xlabel("incidence angle theta_b (deg)")
    ax.set_ylabel("range (cm)")
    ax.set_title("B: corrected model (eq. 8.1)" if corrected else "A: simple beam model",
                 fontsize=9)
    return fig, ax


def return_angle_plot(result):
    """Figure 8.6: ``theta_r = arccos(d / r)`` against ``theta_b``, with the fitted slope-1
    lines (the symmetric ``phi`` and each side's own intercept). The intercepts are given
    as the thesis gives them (-2.7 and 4.1 degrees): where each line crosses
    ``theta_r = 0``."""
    t = result.readings[result.readings["kind"] == F.ROUGH]
    t = t[np.isfinite(t["r"])]
    tr = F.return_angle_from_range(t["d"].to_numpy(), t["r"].to_numpy())
    tr = np.sign(t["theta"].to_numpy()) * tr
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(_deg(t["theta"]), _deg(tr), ".", ms=1.5, alpha=0.3, color="#a0522d")
    phi = result.model.rough.phi
    x = np.radians(np.linspace(-70, 70, 281))
    ax.plot(_deg(x), _deg(F.dead_zone(x, phi)[0]), "k-", lw=1,
            label=f"phi = {np.degrees(phi):.2f} deg (symmetric)")
    sides = result.rough.get("intercepts", {})
    for name, sel in (("negative", x < 0), ("positive", x > 0)):
        if name in sides:
            ph = sides[name].value
            sgn = -1 if name == "negative" else 1
            ax.plot(_deg(x[sel]), _deg(x[sel] - sgn * ph), "--", lw=0.8,
                    label=f"theta_b {'<' if sgn < 0 else '>'} 0: intercept "
                          f"{sgn * np.degrees(ph):+.2f} deg")
    ax.set_xlabel("beam incidence theta_b (deg)")
    ax.set_ylabel("return angle theta_r (deg)")
    ax.legend(fontsize=7)
    return fig, ax


def rough_sd(result, distances: int = 5):
    """Figure 8.7: measured s.d. per (position, angle) against the modelled s.d., one
    panel per distance from the wall."""
    t = result.readings[result.readings["kind"] == F.ROUGH]
    g = F.rough_sd_table(t, result.model.rough.phi, min_group=2)
    ds = np.unique(np.round(g["d"], 2))[:distances]
    if len(ds) == 0:
        fig, ax = plt.subplots(figsize=(4, 2.6))
        ax.text(0.5, 0.5, "fewer than 2 echoes per (position, angle):\nno s.d. to plot",
                ha="center", va="center", transform=ax.transAxes)
        return fig, np.array([ax])
    fig, axes = plt.subplots(1, len(ds), figsize=(2.4 * len(ds), 2.6), sharey=True,
                             squeeze=False)
    m = result.model.rough
    x = np.radians(np.linspace(-70, 70, 281))
    for ax, d in zip(axes[0], ds, strict=True):
        sel = np.round(g["d"], 2) == d
        ax.plot(_deg(g["theta"][sel]), g["sd"][sel] * 100, ".", ms=3, color="#a0522d")
        tr, _ = F.dead_zone(x, m.phi)
        ax.plot(_deg(x), (m.dr0 + m.dtheta_r * F.rough_sigma_regressor(d, tr)) * 100, "k-",
                lw=1)
        ax.set_title(f"d = {d * 100:.0f} cm", fontsize=8)
        ax.set_xlabel("theta_b (deg)", fontsize=8)
        ax.set_ylim(0, 8)
    axes[0, 0].set_ylabel("s.d. of range (cm)")
    return fig, axes[0]


def specular_scatter(result):
    """Figure 8.8: specular-wall ranges against incidence; direct returns near ``d``
    form horizontal bands, oblique beams give erratic long readings (multipath)."""
    t = result.readings[result.readings["kind"] == F.SPECULAR]
    t = t[np.isfinite(t["r"])]
    fig, ax = plt.subplots(figsize=(6, 4))
    direct = F.direct_returns(t["r"], t["d"], F.FitParams().direct_window)
    ax.plot(_deg(t["theta"][~direct]), t["r"][~direct] * 100, ".", ms=1.5, color="#999999",
            alpha=0.5, label="other echoes (multiple reflection)")
    ax.plot(_deg(t["theta"][direct]), t["r"][direct] * 100, ".", ms=1.5, color="#1f5fbf",
            alpha=0.5, label="direct returns (within 10 cm of d)")
    ax.set_xlabel("incidence angle theta_b (deg)")
    ax.set_ylabel("range (cm)")
    ax.set_ylim(0, 260)
    ax.legend(fontsize=7, markerscale=5)
    return fig, ax


def specular_curves(result, params: F.FitParams = _PARAMS):
    """Grand averages per angle bin of the specular wall (the data of figures 8.9, 8.10)."""
    t = result.readings[result.readings["kind"] == F.SPECULAR]
    ka = result.model.ka
    return F.empirical_curves(t, lambda th, d: log_power(th, ka, result.model.power_floor),
                              params.angle_bin, params.direct_window)


def edge_curves(result, params: F.FitParams = _PARAMS):
    """Averages per (angle bin, distance) of the edge reflectors (figure 8.11's data)."""
    t = result.readings[result.readings["kind"] == F.EDGE]
    m = result.model
    return F.empirical_curves(
        t, lambda th, d: F.log_received(th, d, m.ka, m.edge.wavelength, m.power_floor),
        params.angle_bin, params.direct_window, by_distance=True)


def specular_vs_angle(result):
    """Figure 8.9: ``p``, mean and s.d. of ``delta_mu`` against incidence, with the model."""
    g = specular_curves(result)
    m = result.model
    s = m.specular
    fig, axes = plt.subplots(3, 1, figsize=(5, 7), sharex=True)
    th = np.radians(np.linspace(0, 60, 601))
    lp = log_power(th, s.ka, m.power_floor)
    axes[0].plot(_deg(g["theta"]), g["p"], "o", ms=3, label="readings, binned by angle")
    axes[0].plot(_deg(th), expit(s.alpha + s.beta * lp), "k-", lw=0.8, label="fitted model")
    axes[0].plot(_deg(th), np.clip(lp / 16 + 1, 0, 1), ":", lw=0.8, color="#888888",
                 label="log P(theta) (scaled)")
    axes[0].set_ylabel("p (direct return)")
    axes[0].legend(fontsize=7)
    axes[1].plot(_deg(g["theta"]), g["delta_mean"] * 100, "o", ms=3)
    axes[1].plot(_deg(th), (s.eta + s.zeta * lp * lp) * 100, "k-", lw=0.8)
    axes[1].set_ylabel("mean delta_mu (cm)")
    axes[1].set_ylim(-10, 10)
    axes[2].plot(_deg(g["theta"]), g["delta_sd"] * 100, "o", ms=3)
    axes[2].axhline(s.sigma * 100, color="k", lw=0.8)
    axes[2].set_ylabel("s.d. (cm)")
    axes[2].set_xlabel("incidence angle (deg)")
    return fig, axes


def _vs_log_power(g, alpha, beta, eta, zeta, sigma, xlabel, outlier=None):
    fig, axes = plt.subplots(3, 1, figsize=(5, 7), sharex=True)
    x = np.linspace(min(-16.0, float(np.nanmin(g["x"]))), 0.5, 300)
    keep = np.ones(len(g), dtype=bool) if outlier is None else g["bin"].to_numpy() != outlier
    axes[0].scatter(g["x"][keep], g["p"][keep], s=8 + 30 * g["n"][keep] / g["n"].max())
    if outlier is not None and (~keep).any():
        axes[0].scatter(g["x"][~keep], g["p"][~keep], marker="x", color="#d62728",
                        label="outlier bin (left out)")
        axes[0].legend(fontsize=7)
    axes[0].plot(x, expit(alpha + beta * x), "k:", lw=1)
    axes[0].set_ylabel("p (direct return)")
    axes[1].plot(g["x"][keep], g["delta_mean"][keep] * 100, "o", ms=3)
    axes[1].plot(x, (eta + zeta * x * x) * 100, "k:", lw=1)
    axes[1].set_ylabel("mean overestimate (cm)")
    axes[1].set_ylim(-10, 10)
    axes[2].plot(g["x"][keep], g["delta_sd"][keep] * 100, "o", ms=3)
    axes[2].axhline(sigma * 100, color="k", ls=":", lw=1)
    axes[2].set_ylabel("s.d. (cm)")
    axes[2].set_xlabel(xlabel)
    return fig, axes


def specular_vs_log_power(result):
    """Figure 8.10: ``p`` (logistic fit), overestimate (quadratic in log P) and s.d.
    against log emitted power; the outlier bin at P's first null drawn as a cross."""
    g = specular_curves(result)
    s = result.model.specular
    outlier = F.angle_bins(F.first_null(s.ka), F.FitParams().angle_bin)
    return _vs_log_power(g, s.alpha, s.beta, s.eta, s.zeta, s.sigma,
                         "log emitted power log P(theta)", int(outlier))


def edge_vs_log_power(result):
    """Figure 8.11: the same for the edge reflectors, on log received power."""
    g = edge_curves(result)
    e = result.model.edge
    return _vs_log_power(g, e.alpha, e.beta, e.eta, e.zeta, e.sigma,
                         "log received power log[(lambda/d) P(theta)]")


def ka_profile(result):
    """The profile log-likelihood of ``ka`` behind its choice (8.3.3)."""
    s = result.specular
    fig, ax = plt.subplots(figsize=(5, 3))
    prof = np.asarray(s["ka_profile"])
    ax.plot(s["ka_grid"], prof - np.nanmax(prof), "-")
    ax.axvline(s["ka"].value, color="k", lw=0.8)
    ax.set_ylim(-200, 5)
    ax.set_xlabel("ka")
    ax.set_ylabel("log-likelihood - max")
    return fig, ax


def virtual_features(sonar, pose=None):
    """Figure 8.12: a room with the mirror images ("virtual features") of its walls and
    edges in its specular walls, as the simulator uses them."""
    fig, ax = draw_environment(sonar.env, starts=False)
    R = sonar.ref
    nw = len(R.wa)
    for k in np.flatnonzero(R.order[:nw] > 0):
        ax.plot([R.wa[k, 0], R.wb[k, 0]], [R.wa[k, 1], R.wb[k, 1]],
                color="#1f5fbf" if R.wspec[k] else "#a0522d",
                ls="--" if R.order[k] == 1 else ":", lw=1.2, alpha=0.7)
    pts = np.flatnonzero(R.order[nw:] > 0)
    if len(pts):
        ax.plot(R.pp[pts, 0], R.pp[pts, 1], "x", color="#d62728", ms=4, alpha=0.7)
    if pose is not None:
        ax.plot(pose[0], pose[1], "o", color="k", ms=5)
    ax.set_title("virtual features (dashed: one bounce, dotted: two)", fontsize=9)
    ax.autoscale()
    return fig, ax


def one_ping(ping: dict, title: str = ""):
    """One physical-world ping (issue 18): the echo envelope after the time-varying gain,
    the noise level, the fixed threshold and the first crossing (the reading), against the
    range the counter converts time into (``c t / 2``, m, ``c`` the ping's
    ``counter_speed``)."""
    c = ping["counter_speed"]  # m/s: the counter's conversion of time to range (8.4)
    t = np.asarray(ping["t"])
    n = min(len(t), len(ping["gain_ratio"]))
    x = c * t[:n] / 2
    env = np.abs(np.asarray(ping["envelope"][:n])) * np.asarray(ping["gain_ratio"][:n])
    fig, ax = plt.subplots(figsize=(7, 3.4), layout="constrained")
    ax.plot(x, env, lw=0.8, label="envelope after the gain")
    ax.plot(x, np.asarray(ping["noise_sd"][:n]) * np.asarray(ping["gain_ratio"][:n]),
            lw=0.8, color="0.5", label="noise s.d. after the gain")
    ax.axhline(ping["threshold"], color="k", ls="--", lw=0.8, label="threshold")
    ax.axvspan(0, c * ping["blanking"] / 2, color="0.9", label="blanking")
    ax.axvline(c * ping["timeout"] / 2, color="k", lw=0.6, ls=":", label="timeout")
    if np.isfinite(ping["range"]):
        ax.axvline(ping["range"], color="C3", lw=1.2,
                   label=f"reading {ping['range']:.2f} m (first crossing)")
    ax.set_xlabel("range c t / 2 (m)")
    ax.set_ylabel("amplitude (normal mirror echo = 1)")
    ax.set_yscale("log")
    ax.set_ylim(max(1e-4, ping["threshold"] / 100), None)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7, loc="upper right")
    return fig, ax


def adequacy_residuals(adequacies: list[dict]):
    """Pearson residuals of the logistic-in-log-power fits against log power, one panel per
    fit (issue 18: are chapter 8's models adequate for the physical sensor?)."""
    fig, axes = plt.subplots(1, len(adequacies), figsize=(4.2 * len(adequacies), 3.2),
                             squeeze=False, layout="constrained")
    for ax, a in zip(axes[0], adequacies, strict=True):
        g = a["groups"]
        ax.scatter(g["log_power"], g["pearson"], s=np.clip(g["n"] / 4, 4, 40), alpha=0.6)
        ax.axhline(0, color="k", lw=0.6)
        for y in (-2, 2):
            ax.axhline(y, color="0.5", lw=0.6, ls="--")
        ax.set_xlabel("log P" if a["kind"] == F.SPECULAR else "log received power")
        ax.set_ylabel("Pearson residual")
        ax.set_title(f"{a.get('label', a['kind'])}: deviance {a['deviance']:.0f} on "
                     f"{a['df']} df", fontsize=9)
    return fig, axes[0]
