"""The map explorer: step through a run scan by scan and compare the mappers (issue 22).

:class:`MapCache` builds every method's map after each scan of a run once (chapter 7's
incremental mappers read after every scan, chapter 9's rebuilt every ``bayes_every``
scans, as :func:`thesis_lib.experiments.ch7.map_sequence` does) and scores Lee and
Recce's map quality (4.5.6) every ``quality_every`` scans. :class:`Explorer` draws one
step from that cache: the true room, each method's mapped features, one method's free-space
grid, the readings so far (the current scan highlighted), the robot's path, and the
quality so far; moving the slider only updates the artists' data, so a redraw costs one
canvas draw (``benchmarks/bench_explore.py``). The reading nearest the cursor is drawn as a
beam, with its likelihood under the chapter 9 sensor model given the true room
(:func:`reading_likelihood`: ``P(first echo in r's bin)``, 9.3.1).

:class:`TrialPlayer` replays chapter 6's water-maze trials: trajectory, mode, firing units.

Used by ``notebooks/06_explore.ipynb``; the widgets are ipywidgets, the figure an ipympl
canvas when the kernel runs ``%matplotlib widget`` (else a PNG redrawn in an Output).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from thesis_lib import paths, trace
from thesis_lib.experiments.ch7 import METHODS, NAMES, map_sequence
from thesis_lib.mapping.quality import make_journeys, map_quality
from thesis_lib.plotting import GRID_COLOURS, SURFACE_COLOURS
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel, bin_probabilities
from thesis_lib.world import Environment, load_environment

COLOURS = {"neural": "#d62728", "limcho": "#1f77b4", "elfes": "#7f7f7f",
           "leerecce": "#2ca02c", "bayes": "#9467bd"}


# ---- the data: a run and its maps ------------------------------------------------------------
@dataclass
class Run:
    """A trace and its room: ``scans`` as the mappers place them (``best_pose``)."""

    name: str
    env: Environment
    scans: list
    path: Path | None = None

    @property
    def poses(self) -> np.ndarray:
        return np.array([np.asarray(s.best_pose, float) for s in self.scans]).reshape(-1, 3)


def available_runs(root: str | Path | None = None) -> dict[str, list[str]]:
    """``{room: [run, ...]}`` of the localised runs (``data/derived/localised/ROOM/RUN.jsonl``)."""
    root = Path(root or paths.LOCALISED)
    out = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        runs = sorted(p.stem for p in d.glob("*.jsonl"))
        if runs:
            out[d.name] = runs
    return out


def load_run(room: str | None = None, run: str | None = None, *,
             trace_path: str | Path | None = None, env: Environment | str | None = None,
             scans: int | None = None, root: str | Path | None = None) -> Run:
    """A localised run (``room``, ``run``) or any trace file; ``scans`` keeps the first n.

    The room is ``env`` if given, else the trace header's ``environment``, else ``room``.
    """
    if trace_path is None:
        if room is None or run is None:
            raise ValueError("give room and run, or trace_path")
        trace_path = Path(root or paths.LOCALISED) / room / f"{run}.jsonl"
    trace_path = Path(trace_path)
    tr = trace.read_trace(trace_path)
    if not isinstance(env, Environment):
        env = load_environment(env or tr.header.get("environment") or room)
    kept = list(tr.scans[:scans] if scans else tr.scans)
    if not kept:
        raise ValueError(f"{trace_path}: no scans")
    return Run(f"{room}/{run}" if room and run else trace_path.stem, env, kept, trace_path)


@dataclass
class CachedMap:
    """What the explorer draws of one map: grid RGBA and extent, wall segments, edges."""

    scans: int
    rgba: np.ndarray | None
    extent: tuple | None
    walls: np.ndarray  # (K, 2, 2)
    edges: np.ndarray  # (E, 2)


def _cached(smap) -> CachedMap:
    rgba = extent = None
    if smap.grid is not None:
        g = smap.grid
        rgba = np.array([GRID_COLOURS[c] for c in range(4)], float)[g.marks]
        rows, cols = g.shape
        x0, y0 = g.origin
        extent = (x0, x0 + cols * g.resolution, y0, y0 + rows * g.resolution)
    a, b = smap.wall_arrays()
    return CachedMap(int(smap.scans), rgba, extent, np.stack([a, b], axis=1),
                     smap.edge_array())


@dataclass
class MapCache:
    """Every method's map after scans 1..N (``bayes`` every ``bayes_every`` scans, and the
    last), and its map quality every ``quality_every`` scans (and the last)."""

    run: Run
    methods: tuple = METHODS
    bayes_every: int = 10
    quality_every: int = 5
    model: SensorModel | None = None
    maps: dict = field(default_factory=dict)  # method -> {scans: CachedMap}
    quality: dict = field(default_factory=dict)  # method -> {scans: quality}

    def __post_init__(self):
        unknown = set(self.methods) - set(METHODS)
        if unknown:
            raise ValueError(f"unknown methods {sorted(unknown)} (known: {', '.join(METHODS)})")

    @property
    def n(self) -> int:
        return len(self.run.scans)

    def steps(self, method: str) -> list[int]:
        every = self.bayes_every if method == "bayes" else 1
        return sorted({k for k in range(1, self.n + 1) if k % every == 0} | {1, self.n})

    def build(self, progress=None) -> MapCache:
        """Compute every map and quality; ``progress(method, done, total)`` if given."""
        journeys = make_journeys(self.run.env)
        q_at = {k for k in range(1, self.n + 1) if k % self.quality_every == 0} | {1, self.n}
        for method in self.methods:
            steps = self.steps(method)
            self.maps[method], self.quality[method] = {}, {}
            for done, (k, smap, _) in enumerate(map_sequence(method, self.run.scans, steps,
                                                             model=self.model), start=1):
                self.maps[method][k] = _cached(smap)
                if k in q_at or method == "bayes":
                    self.quality[method][k] = float(map_quality(smap.grid, journeys)[0])
                if progress is not None:
                    progress(method, done, len(steps))
        return self

    def key(self) -> str:
        """What the maps depend on: the trace's bytes, the scans kept, the settings."""
        import hashlib

        h = hashlib.sha256()
        if self.run.path is not None:
            h.update(Path(self.run.path).read_bytes())
        h.update(repr((self.run.name, self.n, self.methods, self.bayes_every,
                       self.quality_every, self.model)).encode())
        return h.hexdigest()[:16]

    def save(self, folder: str | Path) -> Path:
        """Pickle the built maps into ``folder/KEY.pkl`` (a scratch folder: never committed)."""
        import pickle

        out = Path(folder) / f"{self.key()}.pkl"
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps((self.maps, self.quality)))
        tmp.replace(out)
        return out

    def load(self, folder: str | Path) -> bool:
        """Read maps saved by :meth:`save` for the same key; False if there are none."""
        import pickle

        f = Path(folder) / f"{self.key()}.pkl"
        if not f.exists():
            return False
        self.maps, self.quality = pickle.loads(f.read_bytes())
        return True

    def map_at(self, method: str, n: int) -> CachedMap | None:
        """The latest cached map of ``method`` after at most ``n`` scans."""
        ks = [k for k in self.maps.get(method, {}) if k <= n]
        return self.maps[method][max(ks)] if ks else None

    def quality_so_far(self, method: str, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(scans, quality) of ``method`` up to ``n`` scans."""
        items = sorted((k, v) for k, v in self.quality.get(method, {}).items() if k <= n)
        return (np.array([k for k, _ in items], float), np.array([v for _, v in items], float))


# ---- the sensor model under the cursor ------------------------------------------------------
def reading_points(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every echo's world position ``(M, 2)``, its scan index and reading index (M,)."""
    pts, scan_i, read_i = [], [], []
    for k, s in enumerate(run.scans):
        x, y, th = np.asarray(s.best_pose, float)
        ok = np.flatnonzero(np.isfinite(s.ranges))
        a = th + s.angles[ok]
        pts.append(np.c_[x + s.ranges[ok] * np.cos(a), y + s.ranges[ok] * np.sin(a)])
        scan_i.append(np.full(ok.size, k))
        read_i.append(ok)
    return (np.concatenate(pts).reshape(-1, 2), np.concatenate(scan_i).astype(int),
            np.concatenate(read_i).astype(int))


def reading_likelihood(sonar, pose, bearing: float, r: float,
                       model: SensorModel = THESIS_MODEL) -> float:
    """``P(reading in r's 1 cm bin)`` for a sonar at ``pose`` pointing ``bearing`` (rad,
    robot frame) in the true room: the first of independent echoes (9.3.1), each from
    ``sonar.echo_distributions``; ``P = prod P(X_j >= r) - prod P(X_j > r)``. ``r`` NaN is
    no echo."""
    x, y, th = np.asarray(pose, float)
    _, _, p, mu, sigma, _ = sonar.echo_distributions(np.array([[x, y, th + bearing]]))
    _, ge, gt = bin_probabilities(np.full(p.shape, r), p, mu, sigma, model)
    return float(np.prod(ge) - np.prod(gt))


# ---- the explorer ----------------------------------------------------------------------------
class Explorer:
    """Widgets and figure over a :class:`MapCache`. ``step(n)`` draws scan ``n`` (1-based)."""

    def __init__(self, cache: MapCache, model: SensorModel | None = None,
                 figsize=(9.5, 5.0), shown_methods=None):
        import ipywidgets as W

        from thesis_lib.sonar.simulate import Sonar

        self.cache = cache
        self.run = cache.run
        self.model = model or THESIS_MODEL
        self.sonar = Sonar(self.run.env, self.model)
        self.points, self.point_scan, self.point_reading = reading_points(self.run)
        self.poses = self.run.poses
        self.methods = [m for m in cache.methods if m in cache.maps]

        with plt.ioff():
            self.fig = plt.figure(figsize=figsize)
        gs = self.fig.add_gridspec(1, 2, width_ratios=(1.6, 1.0), wspace=0.3)
        self.ax = self.fig.add_subplot(gs[0])
        self.qax = self.fig.add_subplot(gs[1])
        self._init_artists()

        self.slider = W.IntSlider(value=1, min=1, max=cache.n, description="scan",
                                  continuous_update=True, layout=W.Layout(width="420px"))
        self.layer = {
            "true room": W.Checkbox(value=True, description="true room", indent=False),
            "readings": W.Checkbox(value=True, description="readings", indent=False),
            "beam": W.Checkbox(value=True, description="reading under cursor", indent=False),
        }
        shown = set(shown_methods) if shown_methods is not None else set(self.methods[-2:])
        self.method_box = {m: W.Checkbox(value=m in shown, description=NAMES.get(m, m),
                                         indent=False) for m in self.methods}
        grids = [m for m in self.methods if any(c.rgba is not None
                                                for c in cache.maps[m].values())]
        self.grid_choice = W.Dropdown(options=["none", *grids],
                                      value=grids[0] if grids else "none",
                                      description="grid of")
        self.status = W.HTML()
        self.likelihood = W.HTML("move the cursor over a reading")
        for w in (self.slider, self.grid_choice, *self.layer.values(),
                  *self.method_box.values()):
            w.observe(self._changed, names="value")
        self._canvas_widget = isinstance(self.fig.canvas, W.DOMWidget)
        self.out = None if self._canvas_widget else W.Output()
        if self._canvas_widget:
            _size_canvas(self.fig)
            self.fig.canvas.mpl_connect("motion_notify_event", self._on_move)
        self.n = 0
        self.step(1)

    # -- layout
    def widget(self):
        """The whole explorer as one ipywidgets box (display it in a cell)."""
        import ipywidgets as W

        layers = W.HBox([*self.layer.values()])
        methods = W.HBox([W.HTML("maps:"), *self.method_box.values()])
        view = self.fig.canvas if self._canvas_widget else self.out
        return W.VBox([W.HBox([self.slider, self.grid_choice]), layers, methods, view,
                       self.status, self.likelihood])

    def _init_artists(self):
        ax, env = self.ax, self.run.env
        lo, hi = env.bounds()
        self.grid_img = ax.imshow(np.zeros((1, 1, 4)), origin="lower", interpolation="nearest",
                                  extent=(lo[0], hi[0], lo[1], hi[1]), zorder=0)
        self.true_room = LineCollection([[w.a, w.b] for w in env.walls], zorder=1,
                                        colors=[SURFACE_COLOURS[w.surface] for w in env.walls],
                                        linewidths=3, alpha=0.45)
        ax.add_collection(self.true_room)
        self.cylinders = [ax.add_patch(plt.Circle(c.center, c.radius, color="#2e8b57",
                                                  alpha=0.45, zorder=1))
                          for c in env.cylinders]
        self.walls = {}
        self.edges = {}
        for m in self.cache.methods:
            # one polyline with NaN breaks per method: far cheaper to update than a
            # LineCollection of hundreds of segments
            (self.walls[m],) = ax.plot([], [], "-", color=COLOURS[m], lw=1.4, zorder=3,
                                       label=NAMES.get(m, m))
            self.edges[m] = ax.scatter([], [], s=18, marker="x", color=COLOURS[m], zorder=3)
        self.readings_old = ax.scatter([], [], s=2, color="#999999", zorder=2)
        self.readings_now = ax.scatter([], [], s=8, color="#ff7f0e", zorder=4)
        (self.path,) = ax.plot([], [], "-", color="#444444", lw=0.8, zorder=4)
        (self.robot,) = ax.plot([], [], "o", color="#000000", ms=5, zorder=5)
        (self.beam,) = ax.plot([], [], "-", color="#e377c2", lw=2, zorder=6)
        (self.beam_end,) = ax.plot([], [], "o", color="#e377c2", ms=6, zorder=6)
        self.now_text = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top",
                                fontsize=8, zorder=7)
        pad = 0.3
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=3, fontsize=7,
                  frameon=False)
        ax.set_title(self.run.name, fontsize=9)
        q = self.qax
        self.qlines = {m: q.plot([], [], "-", color=COLOURS[m], lw=1.3, marker=".",
                                 label=NAMES.get(m, m))[0] for m in self.cache.methods}
        self.qnow = q.axvline(1, color="#444444", lw=0.8, ls="--")
        q.set_xlim(0, self.cache.n + 1)
        q.set_ylim(0, 1.02)
        q.set_xlabel("scans")
        q.set_ylabel("map quality (Lee and Recce)")
        q.set_title("quality so far", fontsize=9)
        q.legend(fontsize=7, loc="lower right")
        # blitting: the axes, ticks, legends and room are drawn once into a background;
        # a step redraws only these artists over it (matplotlib's blitting recipe)
        self._dynamic = [self.grid_img, self.true_room, *self.cylinders,
                         *self.walls.values(), *self.edges.values(), self.readings_old,
                         self.readings_now, self.path, self.robot, self.beam, self.beam_end,
                         self.now_text, *self.qlines.values(), self.qnow]
        # (without ipympl a kernel shows full PNGs, which skip animated artists)
        self._blit = isinstance(self.fig.canvas, _dom_widget()) or not _in_kernel()
        for a in self._dynamic:
            a.set_animated(self._blit)
        self._bg = None
        self.fig.canvas.mpl_connect("draw_event", self._on_draw)

    # -- drawing
    def _changed(self, change=None):
        self.step(self.slider.value, force=True)

    def step(self, n: int, *, force: bool = False) -> None:
        """Draw the state after ``n`` scans (1..N) from the cache, and redraw the canvas."""
        n = int(np.clip(n, 1, self.cache.n))
        if self.slider.value != n:
            self.slider.value = n  # observe() calls back into step
            return
        if n == self.n and not force:
            return
        self.n = n
        show_room = self.layer["true room"].value
        self.true_room.set_visible(show_room)
        for c in self.cylinders:
            c.set_visible(show_room)
        for m in self.cache.methods:
            cm = self.cache.map_at(m, n) if m in self.method_box else None
            on = m in self.method_box and self.method_box[m].value and cm is not None
            if on:
                self.walls[m].set_data(*_polyline(cm.walls))
                self.edges[m].set_offsets(cm.edges if len(cm.edges) else np.empty((0, 2)))
            self.walls[m].set_visible(on)
            self.edges[m].set_visible(on)
            xs, ys = self.cache.quality_so_far(m, n)
            self.qlines[m].set_data(xs, ys)
        g = self.grid_choice.value
        cm = self.cache.map_at(g, n) if g != "none" else None
        if cm is not None and cm.rgba is not None and cm.rgba.size:
            self.grid_img.set_data(cm.rgba)
            self.grid_img.set_extent(cm.extent)
            self.grid_img.set_visible(True)
        else:
            self.grid_img.set_visible(False)
        show_r = self.layer["readings"].value
        old = self.point_scan < n - 1
        now = self.point_scan == n - 1
        self.readings_old.set_offsets(self.points[old] if old.any() else np.empty((0, 2)))
        self.readings_now.set_offsets(self.points[now] if now.any() else np.empty((0, 2)))
        self.readings_old.set_visible(show_r)
        self.readings_now.set_visible(show_r)
        self.path.set_data(self.poses[:n, 0], self.poses[:n, 1])
        self.robot.set_data(self.poses[n - 1:n, 0], self.poses[n - 1:n, 1])
        self.beam.set_data([], [])
        self.beam_end.set_data([], [])
        self.qnow.set_xdata([n, n])
        self.now_text.set_text(f"after {n} of {self.cache.n} scans")
        self.status.value = self.status_text(n)
        self.redraw()

    def status_text(self, n: int) -> str:
        parts = []
        for m in self.methods:
            xs, ys = self.cache.quality_so_far(m, n)
            parts.append(f"{NAMES.get(m, m)} {ys[-1]:.3f} (scan {int(xs[-1])})" if len(xs)
                         else f"{NAMES.get(m, m)} -")
        return f"<b>scan {n}/{self.cache.n}</b>; map quality so far: " + ", ".join(parts)

    def _on_draw(self, event=None) -> None:
        """After a full draw (first show, resize): keep the background, draw the rest."""
        c = self.fig.canvas
        self._bg = c.copy_from_bbox(self.fig.bbox)
        self._draw_dynamic()

    def _draw_dynamic(self) -> None:
        for a in self._dynamic:
            if a.get_visible():
                a.axes.draw_artist(a)

    def redraw(self) -> None:
        """Blit the changed artists over the kept background (a full draw the first time)."""
        c = self.fig.canvas
        if self._blit:
            if self._bg is None:
                c.draw()  # fires _on_draw, which draws the dynamic artists
            else:
                c.restore_region(self._bg)
                self._draw_dynamic()
            c.blit(self.fig.bbox)
        else:  # no ipympl: show a fresh PNG in the Output widget
            from IPython.display import display

            self.out.clear_output(wait=True)
            with self.out:
                display(self.fig)

    # -- the reading under the cursor
    def _on_move(self, event) -> None:
        if event.inaxes is self.ax and event.xdata is not None:
            self.pick(event.xdata, event.ydata)

    def pick(self, x: float, y: float, radius: float = 0.15) -> dict | None:
        """Draw the current scan's reading nearest ``(x, y)`` (within ``radius`` m) as a
        beam, and show its likelihood under the sensor model; returns what was shown."""
        if not self.layer["beam"].value:
            return None
        idx = np.flatnonzero(self.point_scan == self.n - 1)
        if idx.size == 0:
            return None
        d = np.hypot(self.points[idx, 0] - x, self.points[idx, 1] - y)
        j = int(np.argmin(d))
        if d[j] > radius:
            return None
        i = idx[j]
        scan = self.run.scans[self.n - 1]
        k = int(self.point_reading[i])
        pose = np.asarray(scan.true_pose if scan.true_pose is not None else scan.best_pose,
                          float)
        r, bearing = float(scan.ranges[k]), float(scan.angles[k])
        lik = reading_likelihood(self.sonar, pose, bearing, r, self.model)
        start = np.asarray(scan.best_pose, float)[:2]
        self.beam.set_data([start[0], self.points[i, 0]], [start[1], self.points[i, 1]])
        self.beam_end.set_data([self.points[i, 0]], [self.points[i, 1]])
        self.likelihood.value = (f"scan {self.n}, reading {k}: bearing "
                                 f"{np.degrees(bearing):.0f} deg, range {r:.2f} m; "
                                 f"P(reading | true room) = {lik:.3g} (1 cm bin)")
        self.redraw()
        return {"scan": self.n, "reading": k, "range": r, "bearing": bearing,
                "likelihood": lik}


def _size_canvas(fig) -> None:
    """Give an ipympl canvas its size before it is shown inside a box: a canvas drawn
    first and then displayed in a VBox otherwise stays 0 x 0 in JupyterLab."""
    fig.canvas.header_visible = False
    w, h = fig.bbox.size
    fig.canvas.manager.resize(w, h)


def _polyline(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y of (K, 2, 2) segments as one line broken by NaNs."""
    seg = np.asarray(segments, float).reshape(-1, 2, 2)
    pts = np.concatenate([seg, np.full((len(seg), 1, 2), np.nan)], axis=1).reshape(-1, 2)
    return pts[:, 0], pts[:, 1]


def _dom_widget():
    import ipywidgets as W

    return W.DOMWidget


def _in_kernel() -> bool:
    from thesis_lib.plotting import in_kernel

    return in_kernel()


def explore(room: str | None = None, run: str | None = None, *,
            trace_path: str | Path | None = None, methods=METHODS, scans: int | None = None,
            bayes_every: int = 10, quality_every: int = 5, model: SensorModel | None = None,
            progress: bool = True, cache_dir: str | Path | None = None) -> Explorer:
    """Load a run, build (or read from ``cache_dir``) its map cache and return the
    :class:`Explorer` (display ``explorer.widget()``). ``cache_dir`` defaults to the
    scratch folder's ``explore/``."""
    from thesis_lib.notebooks_run import scratch

    r = load_run(room, run, trace_path=trace_path, scans=scans)
    cache = MapCache(r, tuple(methods), bayes_every, quality_every, model)
    cache_dir = Path(cache_dir) if cache_dir else scratch("explore")
    if cache.load(cache_dir):
        return Explorer(cache, model=model)
    bar = None
    if progress and _in_kernel():
        import ipywidgets as W
        from IPython.display import display

        total = sum(len(cache.steps(m)) for m in cache.methods)
        bar = W.IntProgress(min=0, max=total, description="maps")
        display(bar)
    cache.build(progress=(lambda m, d, t: setattr(bar, "value", bar.value + 1))
                if bar is not None else None)
    if bar is not None:
        bar.close()
    cache.save(cache_dir)
    return Explorer(cache, model=model)


# ---- chapter 6: the water-maze trial player ------------------------------------------------
class TrialPlayer:
    """Step through a water-maze trial of ``thesis watermaze``'s output: the rat's path so
    far, its mode at each step, and which place units fire (6.3-6.4).

    ``watermaze`` is ``watermaze.json``; a trial is one entry of its ``trial_details``
    with ``path`` (list of [x, y]) and, when the experiment records them, per-step
    ``modes`` and ``active_units`` (place-field centres); today's output has paths only, so
    mode and units show as not recorded.
    """

    def __init__(self, watermaze: dict, env: Environment, figsize=(5.5, 5.0)):
        import ipywidgets as W

        self.wm, self.env = watermaze, env
        self.trials = [t for t in watermaze.get("trial_details", []) if t.get("path")]
        if not self.trials:
            raise ValueError("no trial with a recorded path")
        with plt.ioff():
            self.fig, self.ax = plt.subplots(figsize=figsize)
        from thesis_lib.plotting import draw_environment

        draw_environment(env, self.ax, starts=False, reflectors=False)
        (self.line,) = self.ax.plot([], [], "-", color="#1f77b4", lw=1.2)
        (self.rat,) = self.ax.plot([], [], "o", color="#d62728", ms=7)
        self.units = self.ax.scatter([], [], s=30, color="#ff7f0e", alpha=0.7, zorder=4)
        self.title = self.ax.set_title("", fontsize=9)
        self.trial = W.Dropdown(options=list(range(len(self.trials))), description="trial")
        self.slider = W.IntSlider(value=0, min=0, max=1, description="step")
        self.status = W.HTML()
        self.trial.observe(lambda c: self._new_trial(), names="value")
        self.slider.observe(lambda c: self.step(self.slider.value), names="value")
        self._canvas_widget = isinstance(self.fig.canvas, W.DOMWidget)
        self.out = None if self._canvas_widget else W.Output()
        if self._canvas_widget:
            _size_canvas(self.fig)
        self._new_trial()

    def widget(self):
        import ipywidgets as W

        view = self.fig.canvas if self._canvas_widget else self.out
        return W.VBox([W.HBox([self.trial, self.slider]), view, self.status])

    def _new_trial(self):
        t = self.trials[self.trial.value]
        self.path = np.asarray(t["path"], float).reshape(-1, 2)
        self.slider.max = len(self.path) - 1
        self.slider.value = 0
        self.step(0)

    def step(self, k: int) -> None:
        t = self.trials[self.trial.value]
        k = int(np.clip(k, 0, len(self.path) - 1))
        self.line.set_data(self.path[:k + 1, 0], self.path[:k + 1, 1])
        self.rat.set_data(self.path[k:k + 1, 0], self.path[k:k + 1, 1])
        units = t.get("active_units")
        centres = np.asarray(units[k], float).reshape(-1, 2) if units and k < len(units) \
            else np.empty((0, 2))
        self.units.set_offsets(centres)
        modes = t.get("modes")
        mode = modes[k] if modes and k < len(modes) else "not recorded"
        self.title.set_text(f"trial {self.trial.value} (start {t.get('start')}): step {k}")
        firing = f"{len(centres)} place units firing" if units else "units not recorded"
        self.status.value = (f"step {k}/{len(self.path) - 1}; reached goal: "
                             f"{t.get('reached')}; mode {mode}; {firing}")
        if self._canvas_widget:
            self.fig.canvas.draw_idle()
        elif self.out is not None and _in_kernel():
            from IPython.display import display

            self.out.clear_output(wait=True)
            with self.out:
                display(self.fig)
