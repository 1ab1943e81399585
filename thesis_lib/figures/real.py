"""The real-data figures (issue 20): the placed scans, the learned sensor model against
the Polaroid one on held-out scans, every method's map of the arena and the Bayes mapper's
sensitivity to the thesis's choices, from the tables of :func:`thesis_lib.experiments.real.run`.

Each function returns ``(fig, axes)`` and never calls ``show()``; metres, angles plotted in
degrees. Every title says "real data".
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from thesis_lib.experiments.real import TARGET_MAPPED, TARGET_TRUE, percent, polaroid_for
from thesis_lib.plotting import GRID_COLOURS, SURFACE_COLOURS, draw_environment, draw_grid
from thesis_lib.sonar.model import SensorModel, rough_wall
from thesis_lib.trace import Scan
from thesis_lib.world import Environment


def scans_figure(placed: list[Scan], env: Environment):
    """Each scan's echoes at its position and map-implied heading, one panel per scan.

    Parameters
    ----------
    placed : list of Scan
        The scans as :func:`~thesis_lib.experiments.real.placed_scans` placed them (m, rad,
        room frame).
    env : Environment
        The arena.

    Returns
    -------
    fig, axes
    """
    fig, axes = plt.subplots(1, len(placed), figsize=(3.2 * len(placed), 3.6), sharey=True,
                             layout="constrained")
    for ax, s in zip(axes, placed, strict=True):
        draw_environment(env, ax, reflectors=False, starts=False)
        ok = np.isfinite(s.ranges)
        pts = s.pose[:2] + s.ranges[ok, None] * np.c_[np.cos(s.pose[2] + s.angles[ok]),
                                                      np.sin(s.pose[2] + s.angles[ok])]
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="tab:blue", label="echo (real data)")
        ax.plot(*s.pose[:2], "k^", ms=6, label="scan position")
        ax.set_title(f"scan {s.step}: heading {np.degrees(s.pose[2]):.1f} deg", fontsize=9)
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("The five NXT scans placed at their map-implied headings (real data)",
                 fontsize=10)
    return fig, axes


def model_figure(readings: pd.DataFrame, loo: pd.DataFrame, learned: SensorModel):
    """Left: the corresponded readings' range overestimate against incidence, with the
    rough-wall mean (eq. 8.1's return angle) of the Polaroid and the learned model at
    d = 0.5 m. Right: the held-out log-likelihoods of leave-one-scan-out.

    Parameters
    ----------
    readings : DataFrame
        ``readings.csv``: ``theta`` (rad), ``r`` and ``d`` (m) per corresponded reading.
    loo : DataFrame
        ``loo.csv``: ``held_out``, ``ll_polaroid``, ``ll_learned``, ``map_ll_polaroid``,
        ``map_ll_learned`` (nats per reading).
    learned : SensorModel
        The model learned from every scan.

    Returns
    -------
    fig, (ax, bx)
    """
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    df = readings
    ax.plot(np.degrees(df.theta), df.r - df.d, ".", ms=3, color="0.5",
            label="reading - perpendicular distance (real data)")
    grid_t = np.radians(np.linspace(-60, 60, 241))
    for m, name, style in ((polaroid_for(), "Polaroid (thesis 8.5.1)", "--"),
                           (learned, "learned (NXT, 9.7.2)", "-")):
        _, mu, sd = rough_wall(0.5, grid_t, m)
        ax.plot(np.degrees(grid_t), mu - 0.5, style, label=f"{name}: mean at d = 0.5 m")
    ax.set_xlabel("incidence angle (deg)")
    ax.set_ylabel("range overestimate (m)")
    ax.set_ylim(-0.2, 0.6)
    ax.legend(fontsize=7)
    ax.set_title("rough-wall model", fontsize=9)
    x = np.arange(len(loo))
    bx.bar(x - 0.3, loo.ll_polaroid, 0.2, label="Polaroid, corresponded readings")
    bx.bar(x - 0.1, loo.ll_learned, 0.2, label="learned, corresponded readings")
    bx.bar(x + 0.1, loo.map_ll_polaroid, 0.2, label="Polaroid, whole scan given the room")
    bx.bar(x + 0.3, loo.map_ll_learned, 0.2, label="learned, whole scan given the room")
    bx.set_xticks(x, [f"scan {k}" for k in loo.held_out])
    bx.set_xlabel("held-out scan")
    bx.set_ylabel("mean log-likelihood per reading (nats)")
    bx.legend(fontsize=7)
    bx.set_title("held-out scans (leave one scan out)", fontsize=9)
    return fig, (ax, bx)


METHOD_LABELS = {"bayes": "Bayes (ch. 9)", "leerecce": "Lee and Recce", "neural":
                 "neural grid (ch. 7)", "limcho": "Lim and Cho grid", "elfes": "Elfes grid"}
VARIANT_LABELS = {"full-polaroid": "5 scans x 360, Polaroid model",
                  "arne18-polaroid": "5 scans x 20 (ARNE), Polaroid model",
                  "bayes-only-full-learned": "5 scans x 360, learned model",
                  "bayes-only-arne18-learned": "5 scans x 20 (ARNE), learned model"}


def maps_figure(maps: dict, env: Environment, table: pd.DataFrame | None = None):
    """The maps of :func:`compare_maps`, one panel per (method, variant): free-space grid,
    the arena, mapped walls in red. Titles on two short lines (method; variant and
    quality), axis labels on the outer panels only, one legend below: nothing overlaps.
    Returns ``(fig, axes)``."""
    keys = sorted(maps)
    cols = max(1, (len(keys) + 1) // 2)
    rows = 2 if len(keys) > 1 else 1
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.4 * rows + 0.6),
                             squeeze=False, sharex=True, sharey=True, layout="constrained")
    for ax, key in zip(axes.flat, keys, strict=False):
        m = maps[key]
        if m.grid is not None:
            draw_grid(m.grid, ax)
        draw_environment(env, ax, reflectors=False, starts=False)
        for f in m.walls:
            ax.plot([f["a"][0], f["b"][0]], [f["a"][1], f["b"][1]], "r-", lw=1.5)
        q = ""
        if table is not None and "quality" in table:
            row = table[(table.method == key[0]) & (table.variant == key[1])]
            if len(row) and pd.notna(row.iloc[0]["quality"]):
                r = row.iloc[0]
                q = f"\nquality {r['quality']:.2f}"
                if "true_within_5cm" in r and pd.notna(r["true_within_5cm"]):
                    q += (f"; walls within 5 cm: {percent(r['true_within_5cm'])} of true, "
                          f"{percent(r['mapped_within_5cm'])} of mapped")
        ax.set_title(f"{METHOD_LABELS.get(key[0], key[0])}: "
                     f"{VARIANT_LABELS.get(key[1], key[1])}{q}", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in axes.flat[len(keys):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("x (m)", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)", fontsize=8)
    handles = [Line2D([], [], color="r", lw=1.5, label="mapped wall"),
               *[Line2D([], [], color=SURFACE_COLOURS[k], lw=3, label=f"arena wall ({k})")
                 for k in sorted({w.surface for w in env.walls})],
               Patch(color=GRID_COLOURS[1], label="free"),
               Patch(color=GRID_COLOURS[2], label="dangerous"),
               Patch(color=GRID_COLOURS[3], label="occupied")]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle("Maps of the real NXT arena (real data)", fontsize=10)
    return fig, axes


def sensitivity_figure(sens: pd.DataFrame):
    """The Bayes mapper's wall accuracy at 5 cm with one thesis choice changed at a time,
    one panel per sensor model, issue 20's targets dotted.

    Parameters
    ----------
    sens : DataFrame
        ``sensitivity.csv``: ``model``, ``choice``, ``value``, ``true_within_5cm``,
        ``mapped_within_5cm``.

    Returns
    -------
    fig, axes
    """
    groups = list(sens.groupby("model", sort=False))
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4.6), sharey=True,
                             layout="constrained", squeeze=False)
    axes = axes[0]
    for ax, (mname, t) in zip(axes, groups, strict=True):
        labels = [c if not isinstance(v, str) and pd.isna(v) else f"{c} = {v}"
                  for c, v in zip(t.choice, t.value, strict=True)]
        y = np.arange(len(t))
        ax.barh(y + 0.2, t.true_within_5cm, 0.4, label="true wall length within 5 cm")
        ax.barh(y - 0.2, t.mapped_within_5cm.fillna(0), 0.4,
                label="mapped wall length within 5 cm")
        ax.set_yticks(y, labels, fontsize=7)
        ax.invert_yaxis()
        ax.axvline(TARGET_TRUE, color="tab:blue", ls=":", lw=1)
        ax.axvline(TARGET_MAPPED, color="tab:orange", ls=":", lw=1)
        ax.set_xlim(0, 1)
        ax.set_xlabel("fraction (dotted: issue 20's targets)")
        ax.set_title(f"Bayes, {mname} model (real data)", fontsize=9)
    axes[0].legend(fontsize=7, loc="lower right")
    return fig, axes
