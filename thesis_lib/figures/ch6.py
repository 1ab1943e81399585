"""Chapter 6's figures: the overlap function (6.1), ARNE's control system (5.2, 6.2), pattern
completion (6.3), the behavioural modes (6.4), the water maze (6.5), map quality with and
without the hippocampus (6.6) and place-unit firing-rate maps (6.7).

Every function returns ``(fig, axes)`` and never calls ``show()``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from thesis_lib.hippocampus.place import overlap_matrix
from thesis_lib.mapping.grid import Grid
from thesis_lib.plotting import GRID_COLOURS, draw_environment, label_simulated


def overlap_curves():
    """Figure 6.1 as curves: overlap of a 1 m line with a shifted, turned copy."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    m = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    off = np.linspace(0, 0.4, 81)
    for along in (0.0, 0.25, 0.5):
        ls = np.array([[[along, d], [1 + along, d]] for d in off])
        axes[0].plot(off * 100, overlap_matrix(ls, m)[:, 0], label=f"shifted {along:.2f} m along")
    axes[0].set_xlabel("perpendicular offset (cm)")
    axes[0].set_ylabel("overlap(l, m)")
    axes[0].axhline(0.3, color="grey", ls=":", lw=0.8)
    axes[0].legend(fontsize=7)
    ang = np.radians(np.linspace(0, 40, 81))
    c = np.array([0.5, 0.0])
    ls = np.array([[c - 0.5 * np.array([np.cos(a), np.sin(a)]),
                    c + 0.5 * np.array([np.cos(a), np.sin(a)])] for a in ang])
    axes[1].plot(np.degrees(ang), overlap_matrix(ls, m)[:, 0])
    axes[1].set_xlabel("angle between the lines (degrees)")
    axes[1].axhline(0.3, color="grey", ls=":", lw=0.8)
    fig.suptitle("overlap(l, m), C = 10 deg, D = 200 mm (figure 6.1); 0.3 merges lines")
    fig.tight_layout()
    return fig, axes


def _box(ax, xy, text, w=0.26, h=0.14, colour="#e8eef8"):
    ax.add_patch(plt.Rectangle((xy[0] - w / 2, xy[1] - h / 2), w, h, fc=colour, ec="#333333"))
    ax.text(xy[0], xy[1], text, ha="center", va="center", fontsize=8)


def _arrow(ax, a, b, text=""):
    ax.annotate("", b, a, arrowprops={"arrowstyle": "->", "color": "#333333"})
    if text:
        ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + 0.03, text, fontsize=7, ha="center")


def control_diagram():
    """Figures 5.2 and 6.2: sonar and odometry -> map-maker (neocortex) <-> hippocampus."""
    fig, ax = plt.subplots(figsize=(7, 3))
    _box(ax, (0.12, 0.5), "sonar +\nodometry")
    _box(ax, (0.45, 0.5), "map-maker\n(neocortex, 6.1)")
    _box(ax, (0.82, 0.75), "simulated\nhippocampus\n(place units)", colour="#f8ece8")
    _box(ax, (0.82, 0.22), "behaviour\n(modes, 6.3)", colour="#ecf8e8")
    _arrow(ax, (0.25, 0.5), (0.32, 0.5))
    _arrow(ax, (0.58, 0.58), (0.69, 0.72), "confirmed map, robot-\ncentred, rotated by phi")
    _arrow(ax, (0.69, 0.80), (0.58, 0.62), "recalled map\n(provisional)")
    _arrow(ax, (0.58, 0.42), (0.69, 0.26), "map, goal")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.set_title("ARNE's control system (figures 5.2, 6.2)")
    return fig, ax


def mode_diagram():
    """Figure 6.4: the behavioural modes and their transition conditions (errata)."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    _box(ax, (0.15, 0.5), "orientation", w=0.22)
    _box(ax, (0.8, 0.8), "exploration", w=0.22)
    _box(ax, (0.8, 0.2), "recall", w=0.22)
    _arrow(ax, (0.26, 0.56), (0.69, 0.78), "map q >= 0.4, lines >= 2,\nrecall q <= 1.0")
    _arrow(ax, (0.26, 0.44), (0.69, 0.22), "map q >= 0.2, lines >= 2,\nrecall q >= 1.0")
    _arrow(ax, (0.8, 0.72), (0.8, 0.28), "")
    ax.text(0.82, 0.5, "recall q > 3.0", fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.set_title("behavioural modes (figure 6.4); running averages a = 0.7 a + 0.3 x")
    return fig, ax


def _cells(ax, cells: dict, res: float, alpha: float = 1.0, hatch: bool = False):
    c = np.asarray(cells["centres"], float).reshape(-1, 2)
    m = np.asarray(cells["marks"], int)
    for mark in (1, 2, 3):
        sel = c[m == mark]
        colour = GRID_COLOURS[mark][:3]
        for x, y in sel:
            ax.add_patch(plt.Rectangle((x - res / 2, y - res / 2), res, res, fc=colour,
                                       ec="none", alpha=alpha))


def pattern_completion(snapshot: dict, env):
    """Figure 6.3: A the fragmentary map; B the map merged with the hippocampus's recall."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2), sharex=True, sharey=True)
    res = snapshot["resolution"]
    for k, ax in enumerate(axes):
        draw_environment(env, ax, starts=False, reflectors=False)
        _cells(ax, snapshot["confirmed_cells"], res)
        for ln in np.asarray(snapshot["confirmed_lines"], float).reshape(-1, 2, 2):
            ax.plot(ln[:, 0], ln[:, 1], "k-", lw=2)
        if k == 1:
            _cells(ax, snapshot["provisional_cells"], res, alpha=0.45)
            for ln in np.asarray(snapshot["provisional_lines"], float).reshape(-1, 2, 2):
                ax.plot(ln[:, 0], ln[:, 1], "-", color="#cc3311", lw=1.5)
            if snapshot["goal"] is not None:
                ax.text(*snapshot["goal"], "G", color="#cc3311", fontsize=14, ha="center",
                        va="center", weight="bold")
        ax.plot(*snapshot["robot"], "o", color="#1f5fbf", ms=9)
        label_simulated(ax)
    axes[0].set_title(f"A: fragmentary map after {snapshot['step'] + 1} steps")
    axes[1].set_title("B: with the recalled map (provisional in red / pale)")
    fig.tight_layout()
    return fig, axes


def water_maze_trajectories(summary: dict, env):
    """Figure 6.5: A the training trajectory; B the test trajectories."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2), sharex=True, sharey=True)
    draw_environment(env, axes[0], starts=False, reflectors=False)
    tp = np.asarray(summary["training_path"], float)
    axes[0].plot(tp[:, 0], tp[:, 1], "-", color="#555555", lw=0.8)
    axes[0].set_title(f"A: training ({summary['train_steps']} steps)")
    draw_environment(env, axes[1], starts=False, reflectors=False)
    for t in summary["trial_details"]:
        p = np.asarray(t["path"], float)
        line, = axes[1].plot(p[:, 0], p[:, 1], "-", lw=1.0)
        axes[1].add_patch(plt.Circle(p[0], 0.125, fill=False, color=line.get_color()))
        axes[1].text(p[0, 0], p[0, 1], str(t["start"]), fontsize=7, ha="center", va="center")
    axes[1].set_title(f"B: tests, {summary['reached']} of {len(summary['trials'])} reached")
    for ax in axes:
        label_simulated(ax)
    fig.tight_layout()
    return fig, axes


def quality_with_without(summary: dict):
    """Figure 6.6: A the last run's quality with and without; B mean +- sd difference."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    lr = summary["last_run"]
    t = np.arange(len(lr["with"]))
    axes[0].plot(t, lr["with"], label="with hippocampus")
    axes[0].plot(t, lr["without"], label="map-maker alone")
    axes[0].set_xlabel("time step")
    axes[0].set_ylabel("map quality")
    axes[0].set_title(f"A: run {summary['runs']} of {summary['runs']}")
    axes[0].legend(fontsize=8)
    ps = summary["per_step"]
    mean = np.array([np.nan if s["mean_difference"] is None else s["mean_difference"]
                     for s in ps])
    sd = np.array([np.nan if s["sd_difference"] is None else s["sd_difference"] for s in ps])
    x = np.arange(len(ps))
    axes[1].plot(x, mean, color="#1f5fbf")
    axes[1].fill_between(x, mean - sd, mean + sd, color="#1f5fbf", alpha=0.25, lw=0)
    sig = [s["step"] for s in ps if s["significant"]]
    if sig:
        axes[1].plot(sig, np.full(len(sig), np.nanmax(mean + sd) * 1.05), "k*", ms=4,
                     label="p < 0.05 (paired t)")
        axes[1].legend(fontsize=8)
    axes[1].axhline(0, color="grey", lw=0.8)
    axes[1].set_xlabel("time step")
    axes[1].set_ylabel("quality difference (with - without)")
    axes[1].set_title(f"B: mean +- s.d. over {summary['runs']} runs")
    for ax in axes:
        label_simulated(ax)
    fig.tight_layout()
    return fig, axes


def rate_maps(maps: dict, envs: dict):
    """Figure 6.7: firing-rate maps of example place units, one row per unit, one column
    per visit; unvisited bins are blank."""
    units = list(maps["units"])
    visits = maps["visits"]
    fig, axes = plt.subplots(max(1, len(units)), len(visits),
                             figsize=(2.6 * len(visits), 2.5 * max(1, len(units))),
                             squeeze=False)
    b = maps["bin_size"]
    image = None
    for r, u in enumerate(units):
        for c, v in enumerate(visits):
            ax = axes[r, c]
            box = maps["boxes"][v["room"]]
            rate = np.ma.masked_invalid(np.asarray(maps["units"][u][c], float))
            lo = box["lo"]
            rows, cols = box["shape"]
            cmap = plt.get_cmap("viridis").copy()
            cmap.set_bad("white")
            image = ax.imshow(rate, origin="lower", cmap=cmap, vmin=0, vmax=1,
                              extent=(lo[0], lo[0] + cols * b, lo[1], lo[1] + rows * b))
            env = envs[v["room"]]
            for w in env.walls:
                ax.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], "k-", lw=1)
            p = np.asarray(maps["paths"][c], float)
            ax.plot(p[:, 0], p[:, 1], "-", color="#999999", lw=0.4)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_aspect("equal")
            if r == 0:
                ax.set_title(f"{v['room']} visit ({v['steps']} steps)", fontsize=8)
            if c == 0:
                ax.set_ylabel(f"unit {u}", fontsize=8)
    label_simulated(axes[-1, -1])
    fig.suptitle("firing rate = firings / steps spent per bin (figure 6.7)", fontsize=9)
    fig.tight_layout()
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8, pad=0.02)
        bar.set_label("firing rate (firings per step)", fontsize=8)
    return fig, axes


def grid_from_cells(cells: dict, res: float) -> Grid:
    """A Grid holding snapshot cells (for drawing with :func:`thesis_lib.plotting.draw_grid`)."""
    c = np.asarray(cells["centres"], float).reshape(-1, 2)
    if len(c) == 0:
        return Grid.empty([0.0, 0.0], (0, 0), res)
    lo = np.floor(c.min(axis=0) / res) * res
    g = Grid.covering(lo, c.max(axis=0), res, margin=res)
    i, j, ok = g.cell_of(c)
    g.marks[i[ok], j[ok]] = np.asarray(cells["marks"], np.uint8)[ok]
    return g
