"""Chapter 7's figures (7.1-7.5) and the plots of the comparison over runs.

Figures 7.2 and 7.3 are computed from :mod:`thesis_lib.mapping.neural` itself; 7.5 and the
plots against steps read what :func:`thesis_lib.experiments.ch7.compare` wrote. Each
function returns ``(fig, ax)`` (``ax`` an array for several panels) and never calls
``show()``. Positions are plotted in metres, angles in degrees.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, FancyArrowPatch, FancyBboxPatch, Polygon, Rectangle

from thesis_lib.experiments.ch7 import FIGURE_7_5, METHODS, NAMES
from thesis_lib.mapping import neural
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED
from thesis_lib.plotting import SURFACE_COLOURS, draw_environment

COLOURS = {"neural": "#d62728", "limcho": "#1f77b4", "elfes": "#7f7f7f",
           "leerecce": "#2ca02c", "bayes": "#9467bd"}
SHORT = {"neural": "neural", "limcho": "Lim & Cho", "elfes": "Elfes", "leerecce": "Lee & Recce",
         "bayes": "Bayes (ch. 9)"}
ROBOT_DIAMETER = 0.25  # m, ARNE (formats.md header)


# ---- figure 7.1: the architecture ------------------------------------------------------------
def _sheet(ax, x0, y0, w, h, skew, colour, layers=1, dz=0.0, label=""):
    for k in reversed(range(layers)):
        dx, dy = k * dz, k * dz
        pts = [(x0 + dx, y0 + dy), (x0 + w + dx, y0 + dy), (x0 + w + skew + dx, y0 + h + dy),
               (x0 + skew + dx, y0 + h + dy)]
        ax.add_patch(Polygon(pts, closed=True, fc=colour, ec="k", lw=0.8, alpha=0.9))
    for t in np.linspace(0, 1, 6)[1:-1]:  # the 10 cm mesh, schematically
        ax.plot([x0 + t * w, x0 + t * w + skew], [y0, y0 + h], color="k", lw=0.3)
        ax.plot([x0 + t * skew, x0 + w + t * skew], [y0 + t * h, y0 + t * h], color="k", lw=0.3)
    ax.text(x0 + 0.5 * (w + skew), y0 - 0.35, label, ha="center", va="top", fontsize=8)


def _arrow(ax, p, q, excitatory: bool, label="", rad=0.0, label_at=0.5, offset=(0, 0)):
    style = "-|>,head_length=6,head_width=4"
    ax.add_patch(FancyArrowPatch(p, q, arrowstyle=style, connectionstyle=f"arc3,rad={rad}",
                                 mutation_scale=1.5, lw=1.1, ec="k",
                                 fc="white" if excitatory else "k", shrinkA=2, shrinkB=2))
    if label:
        m = np.asarray(p) + label_at * (np.asarray(q) - np.asarray(p)) + np.asarray(offset)
        ax.text(*m, label, fontsize=7, ha="center", va="center",
                bbox={"fc": "white", "ec": "none", "pad": 0.5})


def architecture():
    """Figure 7.1: the network, schematically (7.3.2-7.3.5).

    Open arrowheads are excitatory connections, filled ones inhibitory, as in the thesis.
    """
    p = neural.NeuralParams()
    fig, ax = plt.subplots(figsize=(8, 5.6))
    _sheet(ax, 0.3, 3.4, 2.6, 1.2, 0.8, "#d9ead3")
    ax.text(1.6, 4.95, "free-space neurons\n(one per 10 cm cell)", ha="center", fontsize=8)
    _sheet(ax, 5.0, 3.4, 2.6, 1.2, 0.8, "#f4cccc", layers=4, dz=0.12)
    ax.text(6.8, 5.15, f"line neurons\n({p.orientations} orientations per cell, 0-180 deg)",
            ha="center", fontsize=8)
    ax.add_patch(FancyBboxPatch((3.1, 0.3), 2.2, 0.7, boxstyle="round,pad=0.1", fc="#fff2cc",
                                ec="k"))
    ax.text(4.2, 0.65, "sonar scan\n(reflection points)", ha="center", va="center", fontsize=8)
    ax.add_patch(FancyBboxPatch((3.3, 6.2), 1.8, 0.5, boxstyle="round,pad=0.1", fc="white",
                                ec="k"))
    ax.text(4.2, 6.45, "map (firing pattern)", ha="center", va="center", fontsize=8)
    _arrow(ax, (3.3, 1.1), (1.5, 3.35), True)
    ax.text(1.0, 2.1, f"z_fs = C_fs F_pos F_RCF\nC_fs = {p.c_fs}", fontsize=7, ha="center")
    _arrow(ax, (5.1, 1.1), (6.4, 3.35), True)
    ax.text(7.6, 2.1, f"z_line = C_line F_pos F_ang F_RCF\nC_line = {p.c_line}", fontsize=7,
            ha="center")
    _arrow(ax, (5.05, 4.15), (3.75, 4.15), False, f"{p.w_line_to_fs}", offset=(0, 0.2))
    _arrow(ax, (3.75, 3.75), (5.05, 3.75), False, f"{p.w_fs_to_line}", offset=(0, -0.2))
    _arrow(ax, (8.45, 4.75), (8.75, 4.0), True, rad=-0.8)
    ax.text(9.55, 4.5, f"+{p.w_same}\nsame\norientation", fontsize=7, ha="center")
    _arrow(ax, (8.4, 3.8), (8.05, 3.35), False, rad=-0.8)
    ax.text(9.45, 3.2, f"{p.w_other}\nother\norientations", fontsize=7, ha="center")
    _arrow(ax, (2.9, 4.75), (3.7, 6.1), True)
    _arrow(ax, (5.9, 4.95), (4.7, 6.1), True)
    ax.text(4.2, -0.35, "x(t+1) = x(t) + z(t) + sum_j w_ij y_j(t),   y = [x >= 1];   no decay; "
            "the pattern is shifted with each move (7.3.6)", ha="center", va="center",
            fontsize=7, style="italic")
    ax.set_xlim(-0.2, 10.0)
    ax.set_ylim(-0.7, 7.0)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("Figure 7.1: network architecture (open arrows excitatory, filled "
                 "inhibitory)", fontsize=9)
    return fig, ax


# ---- figure 7.2: receptive fields -------------------------------------------------------------
def receptive_field_panels(params: neural.NeuralParams | None = None, step: float = 0.01):
    """The four receptive fields of figure 7.2 on a grid of reflection points.

    Returns a list of ``(title, X, Y, Z)``, with ``Z`` the input to the neuron from one
    return at each ``(X, Y)`` (m, robot frame, robot at the origin facing +x = east).
    """
    p = params or neural.NeuralParams()
    x = np.arange(-0.3, 2.5 + 1e-9, step)
    y = np.arange(-1.2, 1.2 + 1e-9, step)
    X, Y = np.meshgrid(x, y)
    q = np.stack([X, Y], axis=-1)
    ns, nwse = np.pi / 2, 3 * np.pi / 4  # north-south; northwest-southeast
    return [
        ("A: line neuron 1 m east, N-S", X, Y,
         neural.line_receptive_field(q, [1.0, 0.0], ns, p)),
        ("B: line neuron 1.5 m east, N-S", X, Y,
         neural.line_receptive_field(q, [1.5, 0.0], ns, p)),
        ("C: line neuron 1 m east, NW-SE", X, Y,
         neural.line_receptive_field(q, [1.0, 0.0], nwse, p)),
        ("D: free-space neuron 1 m east", X, Y,
         neural.free_space_receptive_field(q, [1.0, 0.0], p)),
    ]


def receptive_fields(params: neural.NeuralParams | None = None):
    """Figure 7.2: input to four neurons from one return, against its reflection point."""
    panels = receptive_field_panels(params)
    vmax = max(float(z.max()) for *_, z in panels)
    fig, axes = plt.subplots(2, 2, figsize=(8, 6.6), constrained_layout=True)
    for ax, (title, X, Y, Z) in zip(axes.ravel(), panels, strict=True):
        im = ax.pcolormesh(X, Y, Z, cmap="magma_r", vmin=0, vmax=vmax, shading="auto",
                           rasterized=True)
        for v in np.arange(-0.3, 2.51, 0.1):
            ax.axvline(v, color="#cccccc", lw=0.25)
        for v in np.arange(-1.2, 1.21, 0.1):
            ax.axhline(v, color="#cccccc", lw=0.25)
        ax.text(0.0, 0.0, "R", ha="center", va="center", fontsize=9, weight="bold",
                color="#1f5fbf")
        ax.set_title(f"{title} (peak {Z.max():.3f})", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
    fig.colorbar(im, ax=axes, shrink=0.7, label="input per return (threshold 1)")
    return fig, axes


# ---- figure 7.3: recurrent connections ------------------------------------------------------
def connections(params: neural.NeuralParams | None = None, orientation_index: int = 3):
    """Figure 7.3: a line neuron's connection box (7.3.5), from :func:`neural.connection_box`.

    A) the line neurons it reaches (the box ``2 sigma_par x 2 sigma_perp`` along its
    orientation) and the weight each receives by orientation; B) the free-space neurons
    in the same box, which it inhibits and which inhibit it.
    """
    p = params or neural.NeuralParams()
    theta = float(p.orientation_angles[orientation_index])
    box = neural.connection_box(theta, p)
    h = box.shape[0] // 2
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), constrained_layout=True,
                             gridspec_kw={"width_ratios": [1, 0.8, 1]})
    res = p.resolution
    for ax, colour, title in ((axes[0], "#f4cccc", "A: line neurons in the box"),
                              (axes[2], "#d9ead3", "B: free-space neurons in the box")):
        for i in range(box.shape[0]):
            for j in range(box.shape[1]):
                x, y = (j - h) * res, (i - h) * res
                ax.add_patch(Rectangle((x - res / 2, y - res / 2), res, res,
                                       fc=colour if box[i, j] else "white", ec="#bbbbbb",
                                       lw=0.4))
                if box[i, j] and ax is axes[0]:
                    d = 0.4 * res * np.array([np.cos(theta), np.sin(theta)])
                    ax.plot([x - d[0], x + d[0]], [y - d[1], y + d[1]], color="k", lw=0.8)
        c, s = np.cos(theta), np.sin(theta)
        corners = np.array([[-p.sigma_par, -p.sigma_perp], [p.sigma_par, -p.sigma_perp],
                            [p.sigma_par, p.sigma_perp], [-p.sigma_par, p.sigma_perp]])
        rot = corners @ np.array([[c, s], [-s, c]])
        ax.add_patch(Polygon(rot, closed=True, fill=False, ec="k", ls="--", lw=1))
        ax.add_patch(Rectangle((-res / 2, -res / 2), res, res, fc="#d62728", ec="k"))
        ax.set_xlim(-(h + 0.5) * res, (h + 0.5) * res)
        ax.set_ylim(-(h + 0.5) * res, (h + 0.5) * res)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(title, fontsize=9)
    axes[2].text(0, -(h + 0.2) * res, f"line -> free space {p.w_line_to_fs}, "
                 f"free space -> line {p.w_fs_to_line}", ha="center", fontsize=7)
    k = np.arange(p.orientations)
    dk = np.minimum(k, p.orientations - k) * 180.0 / p.orientations
    w = np.where(k == 0, p.w_same, p.w_other)
    order = np.argsort(dk, kind="stable")
    axes[1].bar(np.arange(len(k)), w[order], color=np.where(w[order] > 0, "#2ca02c",
                                                             "#d62728"))
    axes[1].set_xticks(np.arange(len(k))[::2])
    axes[1].set_xticklabels([f"{v:.0f}" for v in dk[order][::2]], fontsize=7)
    axes[1].axhline(0, color="k", lw=0.6)
    axes[1].set_xlabel("orientation difference (deg)")
    axes[1].set_ylabel("weight to a line neuron in the box")
    axes[1].set_title(f"A: weights (box of the {np.degrees(theta):.2f} deg neuron, "
                      f"{int(box.sum()) - 1} cells)", fontsize=8)
    return fig, axes


# ---- figure 7.4: the room ---------------------------------------------------------------------
def environment(env):
    """Figure 7.4: the room, walls coloured by surface (blue specular, brown rough)."""
    fig, ax = draw_environment(env, starts=True, reflectors=False)
    for s in ("specular", "rough"):
        ax.plot([], [], color=SURFACE_COLOURS[s], lw=3, label=f"{s} wall")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    fig.subplots_adjust(bottom=0.2)
    ax.set_title(f"Figure 7.4: the '{env.name}' room and its start poses", fontsize=9)
    return fig, ax


# ---- figure 7.5: maps -------------------------------------------------------------------------
def draw_map(sonar_map, ax, env=None, robot_pose=None):
    """One map in figure 7.5's style: free cells as open circles, walls as line segments,
    dangerous cells as small dots, occupied cells shaded, the robot a filled circle; the
    true walls (``env``) faintly underneath, blue specular and brown rough."""
    if env is not None:
        for w in env.walls:
            ax.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], color=SURFACE_COLOURS[w.surface],
                    alpha=0.3, lw=5, zorder=0, solid_capstyle="butt")
    g = sonar_map.grid
    if g is not None and g.marks.size:
        c = g.centres()
        m = g.marks.ravel()
        ax.scatter(*c[m == FREE].T, s=6, facecolors="none", edgecolors="#2ca02c", lw=0.5)
        ax.scatter(*c[m == DANGEROUS].T, s=2, color="#ff9f40")
        occ = c[m == OCCUPIED]
        r = g.resolution
        for x, y in occ:
            ax.add_patch(Rectangle((x - r / 2, y - r / 2), r, r, fc="#555555", ec="none",
                                   alpha=0.35))
    wa, wb = sonar_map.wall_arrays()
    for a, b in zip(wa, wb, strict=True):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="k", lw=1.4)
    e = sonar_map.edge_array()
    if len(e):
        ax.plot(e[:, 0], e[:, 1], "k+", ms=5)
    pose = robot_pose
    if pose is None:
        pose = sonar_map.extra.get("ch7", {}).get("robot_pose")
    if pose is not None:
        ax.add_patch(Circle(pose[:2], ROBOT_DIAMETER / 2, color="k", zorder=5))
        ax.plot([pose[0], pose[0] + 0.25 * np.cos(pose[2])],
                [pose[1], pose[1] + 0.25 * np.sin(pose[2])], color="w", lw=1, zorder=6)
    ax.set_aspect("equal")
    return ax.figure, ax


def map_legend_handles():
    """Proxy artists for every mark :func:`draw_map` draws, in figure 7.5's words."""
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], ls="none", marker="o", ms=5, mfc="none", mec="#2ca02c",
               label="free cell"),
        Line2D([], [], ls="none", marker="o", ms=3, color="#ff9f40",
               label="dangerous cell (near a wall)"),
        Rectangle((0, 0), 1, 1, fc="#555555", ec="none", alpha=0.35, label="occupied cell"),
        Line2D([], [], color="k", lw=1.4, label="mapped wall (line segment)"),
        Line2D([], [], ls="none", marker="+", ms=6, color="k", label="point feature"),
        Line2D([], [], ls="none", marker="o", ms=7, color="k", label="robot"),
        Line2D([], [], color=SURFACE_COLOURS["specular"], alpha=0.3, lw=5,
               label="true wall, specular"),
        Line2D([], [], color=SURFACE_COLOURS["rough"], alpha=0.3, lw=5,
               label="true wall, rough"),
    ]


def maps(snapshot_maps: dict, env, methods=FIGURE_7_5, steps=None):
    """Figure 7.5: the maps of each method (columns) after each snapshot step (rows).

    ``snapshot_maps`` maps ``(method, steps)`` to a :class:`SonarMap` (as
    :func:`thesis_lib.experiments.ch7.load_results` gives). Axes in metres (the map
    frame); one legend below the panels explains every mark.
    """
    steps = sorted({k for (_, k) in snapshot_maps}) if steps is None else list(steps)
    methods = [m for m in methods if any((m, k) in snapshot_maps for k in steps)]
    fig, axes = plt.subplots(len(steps), len(methods), squeeze=False,
                             figsize=(3.2 * len(methods), 2.9 * len(steps) + 0.8),
                             constrained_layout=True)
    lo, hi = env.bounds()
    for i, k in enumerate(steps):
        for j, m in enumerate(methods):
            ax = axes[i, j]
            smap = snapshot_maps.get((m, k))
            if smap is not None:
                draw_map(smap, ax, env)
                ax.set_title(f"{NAMES[m]}, {k} steps ({len(smap.features)} features)",
                             fontsize=8)
            ax.set_xlim(lo[0] - 0.3, hi[0] + 0.3)
            ax.set_ylim(lo[1] - 0.3, hi[1] + 0.3)
            ax.tick_params(labelsize=6)
            ax.set_xlabel("x (m)", fontsize=7)
            ax.set_ylabel("y (m)", fontsize=7)
    fig.legend(handles=map_legend_handles(), loc="outside lower center", ncol=4, fontsize=7,
               frameon=False)
    return fig, axes


# ---- the measures over runs -----------------------------------------------------------------
def measure_vs_steps(quality, column: str, ylabel: str, methods=METHODS, ax=None,
                     scale: float = 1.0):
    """Mean of ``column`` over runs against steps, one line per method, error bars the
    standard error of the mean (as figure 9.13). ``scale`` multiplies the values."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
    else:
        fig = ax.figure
    for m in methods:
        sel = quality[quality["method"] == m]
        if sel.empty or sel[column].isna().all():
            continue
        g = sel.groupby("steps")[column]
        mean, sem = g.mean() * scale, g.sem() * scale
        ax.errorbar(mean.index, mean.values, yerr=sem.fillna(0).values, label=NAMES[m],
                    color=COLOURS[m], lw=1.2, elinewidth=0.6, capsize=1.5,
                    marker="o" if m == "bayes" else None, ms=2.5)
    ax.set_xlabel("time steps (scans)")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig, ax


def coverage_bars(quality, steps: int, methods=METHODS):
    """Fraction of the specular and of the rough true walls each method marks occupied
    after ``steps`` (mean and standard error over runs)."""
    sel = quality[quality["steps"] == steps]
    methods = [m for m in methods if m in set(sel["method"])]
    fig, ax = plt.subplots(figsize=(6, 3.4), constrained_layout=True)
    x = np.arange(len(methods))
    for off, col, surface in ((-0.2, "specular_wall_coverage", "specular"),
                              (0.2, "rough_wall_coverage", "rough")):
        g = sel.groupby("method")[col]
        mean = g.mean().reindex(methods)
        sem = g.sem().reindex(methods).fillna(0)
        ax.bar(x + off, mean.values, 0.4, yerr=sem.values, color=SURFACE_COLOURS[surface],
               label=f"{surface} walls", capsize=2)
    ax.set_xticks(x)
    ax.set_xticklabels([SHORT[m] for m in methods], fontsize=8)
    ax.set_ylabel("fraction of wall length marked occupied")
    ax.set_ylim(0, 1)
    ax.set_title(f"Wall coverage after {steps} steps", fontsize=9)
    ax.legend(fontsize=7)
    return fig, ax


__all__ = ["COLOURS", "architecture", "receptive_field_panels", "receptive_fields",
           "connections", "environment", "draw_map", "map_legend_handles", "maps",
           "measure_vs_steps", "coverage_bars"]
