"""Figure helpers: deterministic saving and the drawing of rooms, traces and maps.

Plotting functions return ``(fig, ax)`` and never call ``show()``. :func:`save_figure`
writes the PNG and, inside a Jupyter kernel, also shows that figure inline, whatever the
kernel's matplotlib backend (papermill runs under ``MPLBACKEND=Agg``, where matplotlib's
inline display never fires, and the figure is closed once saved).
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:  # scripts and stages: no GUI; a kernel keeps its backend
    matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from thesis_lib import paths  # noqa: E402

# Inline copies are smaller than the saved files (the notebooks and their HTML embed them);
# PNG metadata is fixed, so the embedded bytes repeat from run to run.
INLINE_DPI = 72
PNG_METADATA = {"Software": None}

SURFACE_COLOURS = {"specular": "#1f5fbf", "rough": "#a0522d", "unknown": "#555555"}
SIMULATED_LABEL = "simulated data"


def in_kernel() -> bool:
    """Whether this code runs inside a Jupyter kernel (a notebook, papermill, JupyterLab)."""
    if "IPython" not in sys.modules:
        return False
    from IPython import get_ipython

    shell = get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def figure_png(fig, dpi: int = INLINE_DPI) -> bytes:
    """The figure as PNG bytes with fixed metadata."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, metadata=PNG_METADATA, format="png")
    return buf.getvalue()


def show_inline(fig, dpi: int = INLINE_DPI) -> bool:
    """Display ``fig`` as a PNG output of the running kernel; False outside a kernel."""
    if not in_kernel():
        return False
    from IPython.display import Image, display

    display(Image(data=figure_png(fig, dpi), format="png"))
    return True


def save_figure(fig, path: str | Path, dpi: int = 110, *, inline: bool = True) -> Path:
    """Save a PNG with fixed metadata (no software version or date), so bytes repeat.

    Inside a kernel (and with ``inline``) the figure is also shown as the cell's output,
    at :data:`INLINE_DPI`. The figure is closed afterwards either way.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata=PNG_METADATA, format="png")
    if inline:
        show_inline(fig)
    plt.close(fig)
    return path


def label_simulated(ax, text: str = SIMULATED_LABEL):
    """Mark a panel as showing simulated data (the project's rule).

    The mark sits just above the panel's top-right corner, outside the data area, so it
    never covers a data point (inside the axes it hid the points of figures 8.9 and 7.5).
    """
    return ax.text(1.0, 1.005, text, transform=ax.transAxes, ha="right", va="bottom",
                   fontsize=6.5, color="#888888", style="italic", clip_on=False)


def save_plot(fig_ax, path: str | Path, *, simulated: bool) -> Path:
    """Save a plotting function's ``(fig, ax)`` as a PNG (:func:`save_figure`), each flat
    panel marked :func:`label_simulated` when the data are simulated (a 3-D panel is not:
    its mark would float in the scene). Returns the path."""
    fig, ax = fig_ax
    if simulated:
        for a in np.atleast_1d(ax).ravel():
            if a.name != "3d":
                label_simulated(a)
    return save_figure(fig, path)


class FigureSaver:
    """A notebook's figures: ``save(fig_ax, name)`` writes ``folder/NAME.png`` with
    :func:`save_plot` and returns it relative to the repository (for the notebook's output).

    ``simulated``: whether the notebook's data are simulated; ``data=False`` for a figure
    not drawn from those data (a diagram, the room, a worked example), never marked.
    """

    def __init__(self, folder: str | Path, simulated: bool):
        self.folder = Path(folder)
        self.simulated = bool(simulated)
        self.saved: list[Path] = []

    def __call__(self, fig_ax, name: str, *, data: bool = True) -> str:
        path = save_plot(fig_ax, self.folder / f"{name}.png",
                         simulated=self.simulated and data)
        self.saved.append(path)
        return paths.relative(path)


def draw_environment(env, ax=None, *, starts: bool = True, reflectors: bool = True,
                     ideal: bool = False):
    """Draw a room: walls coloured by surface, cylinders, edge reflectors, starts, goal."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 5))
    else:
        fig = ax.figure
    if ideal:
        draw_grid(env.ideal_grid(), ax, alpha=0.35)
    for w in env.walls:
        ax.plot([w.a[0], w.b[0]], [w.a[1], w.b[1]], color=SURFACE_COLOURS[w.surface],
                lw=2.5 if w.surface == "specular" else 3.5, solid_capstyle="butt")
    for c in env.cylinders:
        ax.add_patch(plt.Circle(c.center, c.radius, color="#2e8b57"))
    if reflectors:
        refl = env.edge_reflectors()
        if refl:
            p = np.array([e.position for e in refl])
            ax.plot(p[:, 0], p[:, 1], "x", color="#d62728", ms=5, mew=1.2)
    if starts and env.starts:
        s = np.array(env.starts)
        ax.quiver(s[:, 0], s[:, 1], np.cos(s[:, 2]), np.sin(s[:, 2]), color="#444444",
                  scale=25, width=0.004)
        for k, st in enumerate(env.starts):
            ax.annotate(str(k), st[:2], fontsize=6, xytext=(3, 3), textcoords="offset points")
    if env.goal is not None:
        ax.add_patch(plt.Circle(env.goal, env.goal_radius or 0.15, fill=False, ls="--",
                                color="#9467bd"))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig, ax


GRID_COLOURS = {0: (1, 1, 1, 0), 1: (0.85, 0.95, 0.85, 1), 2: (1.0, 0.8, 0.4, 1),
                3: (0.2, 0.2, 0.2, 1)}


def draw_grid(grid, ax=None, alpha: float = 1.0):
    """Draw a free-space map: free green, dangerous orange, occupied black, unknown blank."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 5))
    else:
        fig = ax.figure
    rgba = np.array([GRID_COLOURS[int(c)] for c in range(4)])[grid.marks]
    rgba[..., 3] *= alpha
    rows, cols = grid.shape
    x0, y0 = grid.origin
    ax.imshow(rgba, origin="lower", interpolation="nearest",
              extent=(x0, x0 + cols * grid.resolution, y0, y0 + rows * grid.resolution))
    ax.set_aspect("equal")
    return fig, ax
