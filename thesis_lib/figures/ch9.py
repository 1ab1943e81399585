"""Chapter 9's figures (9.2, 9.4-9.6, 9.10, 9.12-9.15) from :mod:`thesis_lib.experiments.ch9`.

Each function returns ``(fig, ax)`` (``ax`` an array for multi-panel figures) and never
calls ``show()``. Distances in metres, angles in degrees only in labels.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from thesis_lib.experiments.ch9 import METHODS, NAMES, curve_stats
from thesis_lib.plotting import SURFACE_COLOURS, draw_environment

COLOURS = {"bayes": "#1f5fbf", "leerecce": "#d62728"}


def _draw_features(ax, features, colour="k", lw=2.0, ls="-", ms=4, label=None):
    for k, f in enumerate(features):
        lab = label if k == 0 else None
        if f["kind"] == "wall":
            ax.plot([f["a"][0], f["b"][0]], [f["a"][1], f["b"][1]], color=colour, lw=lw, ls=ls,
                    label=lab)
        else:
            ax.plot(*f["position"], "o", color=colour, ms=ms, label=lab)


def _light_environment(env, ax):
    for w in env.walls:
        ax.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], color="#bbbbbb", lw=3, zorder=0)
    for c in env.cylinders:
        ax.add_patch(plt.Circle(c.center, c.radius, color="#cccccc", zorder=0))
    ax.set_aspect("equal")


def _legend_below(fig, ax, ncol: int = 3) -> None:
    """The legend under the panels, outside every axes, so it hides neither the curves
    nor the "simulated data" tag the notebook writes in each panel's lower right corner."""
    handles, labels = ax.get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(ncol, len(labels)),
               frameon=False)


def four_cases(cases: list[dict]):
    """Figure 9.2: the four ways a hypothesised feature changes a reading's score."""
    fig, ax = plt.subplots(1, 4, figsize=(10, 3.4), sharey=True)
    words = {-1: "decreased", 0: "unaffected", 1: "increased"}
    for a, c in zip(ax, cases, strict=True):
        s, r = c["sensor"], c["r"]
        a.annotate("", xy=(s[0], s[1] + r), xytext=(s[0], s[1]),
                   arrowprops={"arrowstyle": "->", "lw": 1.5})
        f = c["feature"]
        a.plot([f["a"][0], f["b"][0]], [f["a"][1], f["b"][1]],
               color=SURFACE_COLOURS[f["surface"]], lw=4)
        a.plot(s[0], s[1], "ko", ms=6)
        sign = int(np.sign(round(c["delta"], 6)))
        a.set_title(f"{c['case']}: P(X>=r) = {c['P_ge']:.2f}, P(X>r) = {c['P_gt']:.2f}\n"
                    f"score change {c['delta']:+.3g} ({words[sign]})", fontsize=8)
        a.set_xlim(-0.7, 0.7)
        a.set_ylim(-0.2, r + 0.6)
        a.set_aspect("equal")
        a.set_xlabel("x (m)")
    ax[0].set_ylabel("y (m)")
    fig.suptitle(f"Figure 9.2: reading r = {cases[0]['r']:.2f} m (arrow) and a hypothesised wall",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    return fig, ax


def score_surface(X, Y, Z, title: str, floor: float | None = None, marks=None, env=None):
    """Figures 9.4-9.6, 9.15: the mean-field edge score as a surface (left) and a map with
    the true features (right); ``floor`` clips the low values for display; ``marks``
    (K, 2) are true feature positions to draw."""
    Zp = np.maximum(Z, floor) if floor is not None else Z
    fig = plt.figure(figsize=(10, 4.2))
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    a3.plot_surface(X, Y, Zp, cmap="viridis", linewidth=0, antialiased=False,
                    rstride=1, cstride=1)
    a3.set_xlabel("x (m)")
    a3.set_ylabel("y (m)")
    a3.set_zlabel("mean-field score")
    a3.view_init(elev=35, azim=-60)
    a2 = fig.add_subplot(1, 2, 2)
    step = X[0, 1] - X[0, 0] if X.shape[1] > 1 else 0.01
    im = a2.imshow(Zp, origin="lower", cmap="viridis", interpolation="nearest",
                   extent=(X.min() - step / 2, X.max() + step / 2, Y.min() - step / 2,
                           Y.max() + step / 2))
    fig.colorbar(im, ax=a2, shrink=0.8, label="log likelihood (eq. 9.6)")
    if env is not None:
        for w in env.walls:
            a2.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], color="w", lw=1)
        for c in env.cylinders:
            a2.add_patch(plt.Circle(c.center, c.radius, fill=False, color="w", lw=1))
    if marks is not None:
        m = np.asarray(marks, float).reshape(-1, 2)
        a2.plot(m[:, 0], m[:, 1], "r+", ms=10, mew=1.5)
    k = np.unravel_index(int(np.argmax(Z)), Z.shape)
    a2.plot(X[k], Y[k], "wx", ms=8, mew=1.5)
    a2.set_xlim(X.min() - step / 2, X.max() + step / 2)
    a2.set_ylim(Y.min() - step / 2, Y.max() + step / 2)
    a2.set_xlabel("x (m)")
    a2.set_ylabel("y (m)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return fig, np.array([a3, a2])


def long_wall(example: dict):
    """Figure 9.10: the plausible features (dotted) of six readings and the map the
    hill-climbing keeps (solid)."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    rd = example["readings"]
    for (x, y, th), r in zip(rd.sensor, rd.r, strict=True):
        ax.annotate("", xy=(x + r * np.cos(th), y + r * np.sin(th)), xytext=(x, y),
                    arrowprops={"arrowstyle": "->", "lw": 1.0, "color": "#444444"})
        ax.plot(x, y, "ko", ms=4)
    _draw_features(ax, example["candidates_list"], colour="#888888", lw=1.2, ls=":",
                   label="local maxima of the mean-field score")
    _draw_features(ax, example["chosen_list"], colour="#1f5fbf", lw=3, ms=6,
                   label="map after hill-climbing")
    _draw_features(ax, [example["long_wall"]], colour="#d62728", lw=1.2, ls="--",
                   label="the long wall")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"Figure 9.10: {example['candidates']} plausible features, "
                 f"{example['chosen']} kept (score {example['score_chosen']:.1f});\n"
                 f"long wall alone {example['score_long']:.1f}, all together "
                 f"{example['score_all']:.1f}", fontsize=8)
    return fig, ax


def example_maps(maps: dict, env, counts=(1, 5, 40)):
    """Figure 9.12: maps after ``counts`` scans, new method above, Lee and Recce below,
    with the robot and the map quality. ``maps[(method, n)]`` is a map JSON object."""
    fig, ax = plt.subplots(2, len(counts), figsize=(3.6 * len(counts), 6.4), squeeze=False)
    for i, method in enumerate(METHODS):
        for j, n in enumerate(counts):
            a = ax[i, j]
            _light_environment(env, a)
            m = maps.get((method, n))
            if m is None:
                a.set_title(f"{NAMES[method]}, {n} scans: not computed", fontsize=8)
                continue
            _draw_features(a, m["features"], colour="k", lw=2, ms=4)
            extra = m.get("ch9", {})
            if "pose" in extra:
                a.add_patch(plt.Circle(extra["pose"][:2], 0.125, color="#333333"))
            q = extra.get("quality")
            if q is not None:
                a.text(0.98, 0.97, f"quality {q:.2f}", transform=a.transAxes, ha="right",
                       va="top", fontsize=9, weight="bold",
                       bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            a.set_title(f"{NAMES[method]}, {n} scan{'s' if n > 1 else ''}", fontsize=8)
            lo, hi = env.bounds()
            a.set_xlim(lo[0] - 0.3, hi[0] + 0.3)
            a.set_ylim(lo[1] - 0.3, hi[1] + 0.3)
    fig.tight_layout()
    return fig, ax


def quality_curves(quality, rooms=("empty", "walls", "columns")):
    """Figure 9.13: mean map quality +- s.e.m. over runs against scans, per room."""
    st = curve_stats(quality)
    rooms = [r for r in rooms if r in set(st["room"])]
    fig, ax = plt.subplots(1, len(rooms), figsize=(4.2 * len(rooms), 3.4), squeeze=False,
                           sharey=True)
    for a, room in zip(ax[0], rooms, strict=True):
        for method in METHODS:
            s = st[(st["room"] == room) & (st["method"] == method)]
            a.errorbar(s["scans"], s["mean"], yerr=s["sem"], color=COLOURS[method], lw=1.2,
                       ms=3, marker="o" if method == "bayes" else None, capsize=2,
                       label=NAMES[method], elinewidth=0.7)
        n = int(quality[quality["room"] == room]["run"].nunique())
        a.set_title(f"{room} ({n} runs)", fontsize=9)
        a.set_xlabel("scans")
        a.set_ylim(0, 1.02)
    ax[0, 0].set_ylabel("map quality (Lee and Recce)")
    _legend_below(fig, ax[0, 0])
    return fig, ax[0]


def decimation_curves(decimation):
    """Figure 9.14: quality against viewpoint number with 1 scan in n kept."""
    st = curve_stats(decimation, x="viewpoints", by=("method", "every"))
    fig, ax = plt.subplots(figsize=(6, 3.8))
    styles = {1: "-", 2: "--", 8: ":"}
    for (method, every), s in st.groupby(["method", "every"]):
        ax.errorbar(s["viewpoints"], s["mean"], yerr=s["sem"], color=COLOURS[method],
                    ls=styles.get(int(every), "-."), lw=1.3, capsize=2, elinewidth=0.7,
                    label=f"{NAMES[method]}, n = {int(every)}")
    ax.set_xlabel("viewpoint number (scans kept)")
    ax.set_ylabel("map quality (Lee and Recce)")
    ax.set_ylim(0, 1.02)
    room = ", ".join(sorted(set(decimation["room"])))
    ax.set_title(f"Figure 9.14: 1 scan in n kept ({room} room)", fontsize=9)
    _legend_below(fig, ax)
    return fig, ax


def spurious_map(smap: dict, env, explored, classes: list[dict], title: str = ""):
    """Where spurious features lie: explored space shaded by depth (m), the edge zone
    outlined, true features light, mapped ones dark, spurious ones red."""
    fig, ax = plt.subplots(figsize=(6, 5))
    g = explored.grid
    region = explored.region()
    depth = np.where(region, explored.depth(), np.nan)
    rows, cols = g.shape
    x0, y0 = g.origin
    im = ax.imshow(depth, origin="lower", cmap="Greens", interpolation="nearest",
                   extent=(x0, x0 + cols * g.resolution, y0, y0 + rows * g.resolution),
                   alpha=0.7)
    fig.colorbar(im, ax=ax, shrink=0.8, label="depth inside explored space (m)")
    ax.contour(g.centres()[:, 0].reshape(g.shape), g.centres()[:, 1].reshape(g.shape),
               explored.depth(),
               levels=[explored.params.edge_margin], colors="#555555", linewidths=0.8)
    _light_environment(env, ax)
    for f, c in zip(smap["features"], classes, strict=True):
        col = ("#d62728" if c["at_edge"] else "#ff00ff") if c["spurious"] else "k"
        _draw_features(ax, [f], colour=col, lw=2, ms=4)
    lo, hi = env.bounds()
    ax.set_xlim(lo[0] - 1.0, hi[0] + 1.0)
    ax.set_ylim(lo[1] - 1.0, hi[1] + 1.0)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ns = sum(c["spurious"] for c in classes)
    ne = sum(c["spurious"] and c["at_edge"] for c in classes)
    ax.set_title(title or f"{ns} spurious features (red: at the edge, {ne}; magenta: inside)",
                 fontsize=8)
    return fig, ax


def spurious_positions(spurious, envs: dict, method: str = "bayes"):
    """Where the distinct spurious features lie (one panel per room): each where it first
    appeared, walls as segments and edges as dots; inside the room at the edge of explored
    space (orange) or deeper (magenta), outside the room (grey); multipath phantoms
    ringed. ``spurious``: the table of ``spurious.csv``."""
    sp = spurious[spurious["method"] == method]
    rooms = [r for r in envs if r in set(sp["room"])] or list(envs)
    fig, ax = plt.subplots(1, len(rooms), figsize=(4.4 * len(rooms), 3.9), squeeze=False)
    for a, room in zip(ax[0], rooms, strict=True):
        env = envs[room]
        _light_environment(env, a)
        d = sp[sp["room"] == room]
        inside = d["inside"].astype(bool)
        edge_first = d["at_edge_first"].astype(bool)
        groups = (("outside the room", ~inside, "#999999"),
                  ("inside, at the edge", inside & edge_first, "#ff7f0e"),
                  ("inside, deeper", inside & ~edge_first, "#c000c0"))
        for label, mask, colour in groups:
            g = d[mask]
            walls = g[g["kind"] == "wall"]
            for k, (_, w) in enumerate(walls.iterrows()):
                a.plot([w["ax"], w["bx"]], [w["ay"], w["by"]], color=colour, lw=1.0,
                       alpha=0.7, label=label if k == 0 else None)
            e = g[g["kind"] == "edge"]
            a.plot(e["x"], e["y"], "o", color=colour, ms=2.5, alpha=0.7,
                   label=label if len(walls) == 0 and len(e) else None)
        ph = d[d["phantom"].astype(bool)]
        a.plot(ph["x"], ph["y"], "o", mfc="none", mec="k", ms=5, mew=0.6,
               label="multipath phantom" if len(ph) else None)
        lo, hi = env.bounds()
        a.set_xlim(lo[0] - 1.0, hi[0] + 1.0)
        a.set_ylim(lo[1] - 1.0, hi[1] + 1.0)
        a.set_title(f"{room}: {len(d)} distinct\n{int((~inside).sum())} outside, "
                    f"{int(inside.sum())} inside, {int(len(ph))} phantoms", fontsize=8,
                    loc="left")  # left: the "simulated data" tag sits at the right
        a.set_xlabel("x (m)")
    ax[0, 0].set_ylabel("y (m)")
    handles, labels = {}, []
    for a in ax[0]:
        for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.subplots_adjust(top=0.86)  # room for the two-line titles
    fig.legend([handles[k] for k in labels], labels, fontsize=7, loc="lower center",
               ncol=len(labels), frameon=False)
    return fig, ax[0]


__all__ = ["four_cases", "score_surface", "long_wall", "example_maps", "quality_curves",
           "decimation_curves", "spurious_map", "spurious_positions", "draw_environment",
           "localise_comparison", "strategy_curves"]


POSE_NAMES = {"odometry": "odometry", "ekf": "EKF (Lee and Recce)", "joint": "joint (9.7.1)",
              "true": "true poses"}


def localise_comparison(df, scans: int = 60):
    """Beyond the thesis (9.7.1, ``thesis ch9 localise``): at ``scans`` scans, for each pose
    source (odometry, the EKF, joint estimation, true), the mean +- s.e.m. over runs of the
    pose error, the fraction of true wall length within 5 cm of a mapped wall, of mapped
    wall length within 5 cm of a true wall, and the map quality, both methods."""
    from thesis_lib.experiments.ch9_localise import POSES

    d = df[df["scans"] == scans]
    fig, ax = plt.subplots(1, 4, figsize=(14, 3.4))
    x = np.arange(len(POSES))
    panels = [("pose_error_mean", "mean position error (m)", ("bayes",)),
              ("true_within", "true wall length within 5 cm", METHODS),
              ("mapped_within", "mapped wall length within 5 cm", METHODS),
              ("quality", "map quality (Lee and Recce)", METHODS)]
    for a, (col, label, methods) in zip(ax, panels, strict=True):
        w = 0.8 / len(methods)
        for i, method in enumerate(methods):
            g = d[d["method"] == method].groupby("poses")[col]
            mean = g.mean().reindex(POSES)
            sem = (g.std() / np.sqrt(g.count())).reindex(POSES).fillna(0.0)
            off = (i - (len(methods) - 1) / 2) * w
            name = "all methods" if col == "pose_error_mean" else NAMES[method]
            a.bar(x + off, mean, w, yerr=sem, capsize=2, label=name,
                  color=COLOURS[method] if col != "pose_error_mean" else "#555555")
        a.set_xticks(x, [POSE_NAMES[p] for p in POSES], rotation=20, fontsize=8)
        a.set_title(label, fontsize=9, loc="left")
        if col != "pose_error_mean":
            a.set_ylim(0, 1.02)
    n = int(d[["room", "run"]].drop_duplicates().shape[0])
    fig.suptitle(f"Poses given to the mappers, {scans} scans, {n} runs", fontsize=10)
    _legend_below(fig, ax[1], ncol=2)
    return fig, ax


def strategy_curves(df, reference: float | None = None):
    """Beyond the thesis (9.6.6, ``thesis strategies``): map quality against the distance
    the robot drove, mean +- s.e.m. over rooms and runs, one panel per mapper (rows) and
    strategy (columns), one line per step length, drawn as far as every run drove (so the
    mean never changes its runs); ``reference`` (m) is marked: the distance at which the
    claims compare the configurations."""
    from thesis_lib.experiments.strategies import MAPPER_NAMES, distance_curves
    from thesis_lib.robot.strategies import STRATEGIES

    curves = distance_curves(df)
    mappers = [m for m in ("bayes", "leerecce") if m in set(df["mapper"])]
    strategies = [s for s in STRATEGIES if s in set(df["strategy"])]
    steps = sorted(set(df["step"]))
    shades = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(steps), 1)))
    fig, ax = plt.subplots(len(mappers), len(strategies), figsize=(3.3 * len(strategies),
                           2.9 * len(mappers)), sharex=True, sharey=True, squeeze=False)
    for i, m in enumerate(mappers):
        for j, s in enumerate(strategies):
            a = ax[i, j]
            for k, st in enumerate(steps):
                c = curves[(curves["mapper"] == m) & (curves["strategy"] == s)
                           & np.isclose(curves["step"], st)]
                c = c[c["runs"] == c["runs"].max()]  # only where every run got to
                a.plot(c["distance"], c["mean"], color=shades[k], lw=1.6,
                       label=f"{st * 100:.0f} cm steps")
                a.fill_between(c["distance"], c["mean"] - c["sem"], c["mean"] + c["sem"],
                               color=shades[k], alpha=0.2, lw=0)
            if reference is not None:
                a.axvline(reference, color="#888888", ls="--", lw=0.8)
            a.set_ylim(0, 1)
            a.set_title(f"{s}: {MAPPER_NAMES[m]}", fontsize=9, loc="left")
            if i == len(mappers) - 1:
                a.set_xlabel("distance travelled (m)")
            if j == 0:
                a.set_ylabel("map quality")
    n = int(df[["room", "run"]].drop_duplicates().shape[0])
    fig.suptitle(f"Exploration strategies (9.6.6): map quality against distance travelled, "
                 f"{n} runs over {df['room'].nunique()} rooms", fontsize=10)
    _legend_below(fig, ax[0, 0], ncol=len(steps))
    return fig, ax
