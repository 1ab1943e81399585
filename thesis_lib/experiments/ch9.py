"""Chapter 9's evaluation: the figure 9.13 and 9.14 experiments, and the small examples.

The thesis compares its Bayesian mapper (9.2-9.4) with Lee and Recce's map-maker on 10
wall-following runs in each of three rooms (9.4.3), feeding both identical localised
trace data (9.4.2), and plots Lee and Recce's map quality (4.5.6) against the number of
scans (figure 9.13); then it *decimates* the empty room's runs, keeping 1 scan in n
(n = 1, 2, 8; Lee and Recce at n = 2), and plots quality against viewpoint number
(figure 9.14, 9.5.3). :func:`run_grid` does both over a folder of localised runs and
writes tidy tables:

- ``quality.csv``: one row per room, run, method and scan count ``n`` (the map built from
  the first ``n`` scans): the quality, the modern measures of
  :func:`thesis_lib.mapping.quality.assess`, feature counts, and the spurious features
  (:func:`classify_features`) and where they lie relative to explored space
  (:class:`ExploredSpace`);
- ``decimation.csv``: the same for the decimated runs, by ``every`` (n) and
  ``viewpoints`` (scans kept), with ``every = 1`` copied from the undecimated runs;
- ``spurious.csv``: one row per *distinct* spurious feature of each undecimated run and
  method (:class:`SpuriousTracker`: a feature followed from map to map counts once),
  where it first appeared, whether it lies inside the room, at the edge of explored space
  (when it appeared; in every map), and whether it is a multipath phantom (near a mirror
  image in a wall of a true feature or of a viewpoint);
- ``cans.csv``: where each method's final map puts each can of the columns room
  (:func:`can_placement`, 9.6.3);
- ``maps/``: the maps of figure 9.12 (walls run 00 after 1, 5 and 40 scans, both methods);
- ``--timing FILE``: mapping seconds (they differ between identical runs, so not in the folder);
- ``summary.json``: what was run.

Lee and Recce's map-maker is incremental: one pass per run gives its map after every
scan. The Bayesian mapper is not (9.2.1): each map is rebuilt from the first ``n`` scans,
at the scan counts of :attr:`Ch9Params.bayes_counts` (a subset, for speed; every count
from 1 to 10, then coarser, always ending at the run's last scan).

*Spurious* and *edge of explored space* are ours (the thesis uses the words without
defining them, 9.5.1, 9.6.4): a mapped feature is spurious when its mean distance to the
true features is more than ``spurious_distance`` (0.2 m); explored space is the union of
10 cm cells whose centres lie inside a beam sector (the beam's half-width, out to the
reading's range, or the maximum range for a no-echo reading, and never past the first
true wall or column) of any scan used so far, small enclosed pockets (a column's own
cells) filled in; a
feature lies *at the edge* of explored space when no part of it is deeper inside
explored space than ``edge_margin`` (0.3 m) from its boundary (so features outside it
count as at the edge too).

:func:`claims` turns the tables (and the small worked examples of
:mod:`thesis_lib.experiments.ch9_examples`, computed live in notebook 03) into the chapter's
claims, each with the statistic behind its verdict. The runs are shared among worker
processes by :func:`thesis_lib.experiments.runs.run_tasks`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage, stats

from thesis_lib import geometry, trace
from thesis_lib.claims import Claim
from thesis_lib.errors import InputError
from thesis_lib.experiments.runs import run_tasks
from thesis_lib.experiments.stats import combined, paired_test
from thesis_lib.experiments.tables import write_csv
from thesis_lib.jsonio import write_json
from thesis_lib.mapping import bayes
from thesis_lib.mapping.grid import UNKNOWN, Grid
from thesis_lib.mapping.leerecce import LeeRecceMapper
from thesis_lib.mapping.mapfile import SonarMap
from thesis_lib.mapping.quality import JourneySet, assess, make_journeys
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel
from thesis_lib.world import Environment, load_environment

METHODS = ("bayes", "leerecce")
NAMES = {"bayes": "Bayesian (ch. 9)", "leerecce": "Lee and Recce"}

# every count 1-10 (the "early" window), then coarser; 40 for figure 9.12; ends at 100
DEFAULT_COUNTS = (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90,
                  100)

MEASURES = ("quality", "journeys", "succeeded", "chamfer_true_to_map", "chamfer_map_to_true",
            "occupied_precision", "occupied_recall", "spurious_obstacle_cells", "features",
            "walls", "edges", "spurious", "spurious_edge", "spurious_outside",
            "explored_cells", "edge_cells", "scans_kept")
QUALITY_COLUMNS = ("room", "run", "method", "scans") + MEASURES
DECIMATION_COLUMNS = ("room", "run", "method", "every", "viewpoints", "scans") + MEASURES
TIMING_COLUMNS = ("room", "run", "method", "every", "viewpoints", "seconds")


@dataclass(frozen=True)
class Ch9Params:
    """Settings of the chapter 9 evaluation."""

    rooms: tuple[str, ...] = ("empty", "walls", "columns")  # 9.4.3, figure 9.11
    runs_per_room: int = 10  # 10 runs per room (9.4.3)
    bayes_counts: tuple[int, ...] = DEFAULT_COUNTS  # scan counts the Bayes maps are built
    #                                                at: our subset (speed); ends at the run's end
    decimation_room: str = "empty"  # figure 9.14
    bayes_every: tuple[int, ...] = (1, 2, 8)  # n of figure 9.14, new method
    leerecce_every: tuple[int, ...] = (1, 2)  # n of figure 9.14, Lee and Recce (bottom trace)
    example_room: str = "walls"  # figure 9.12
    example_run: str = "run-00"  # figure 9.12: our choice of run
    example_counts: tuple[int, ...] = (1, 5, 40)  # figure 9.12
    spurious_distance: float = 0.2  # m, a feature this far (mean) from every true one is
    #                                 spurious (issue 7; the thesis does not define it)
    edge_margin: float = 0.3  # m, "at the edge" of explored space: our definition
    explored_resolution: float = 0.1  # m, cells of explored space (the 10 cm grid, 9.4.1)
    beam_half_width: float = 0.2618  # rad, beam swept by a reading (15 deg, 4.5.1)
    fill_area: float = 0.04  # m^2, enclosed unswept pockets this small are explored: our choice
    max_range: float = 2.53  # m, a no-echo reading sweeps this far (4.5.1)
    sample_step: float = 0.01  # m, points along a mapped wall for its distances
    jobs: int = 2  # worker processes

    def __post_init__(self):
        if self.runs_per_room < 1:
            raise InputError("must be at least 1", field="--runs-per-room")
        if not self.bayes_counts or min(self.bayes_counts) < 1:
            raise InputError("scan counts must be positive integers", field="--counts")
        if not self.rooms:
            raise InputError("no rooms given", field="--rooms")


# ---- explored space ------------------------------------------------------------------------
class ExploredSpace:
    """The union of cells swept by the beams of the scans added so far (our definition).

    A cell is swept when its centre lies within ``beam_half_width`` of a reading's beam
    direction and no farther from the sensor than the reading's range (the maximum range
    for a no-echo reading), nor than the first *true* wall or column on the line to it:
    sound does not sweep the space behind a wall, whatever a multipath reading says. This
    is the space visible to the robot so far (9.5.1: "the area that has been visible").
    """

    def __init__(self, lo, hi, params: Ch9Params = Ch9Params(), *, walls=None,
                 cylinders=None):
        self.params = params
        res = params.explored_resolution
        self.grid = Grid.covering(lo, hi, res, margin=params.max_range + 2 * res)
        self.swept = np.zeros(self.grid.shape, dtype=bool)
        self._centres = self.grid.centres()
        self._depth: np.ndarray | None = None
        self._walls = walls if walls is not None and len(walls[0]) else None
        self._cyls = cylinders if cylinders is not None and len(cylinders[0]) else None

    @classmethod
    def for_environment(cls, env: Environment, params: Ch9Params = Ch9Params()):
        """Explored space in ``env``, its walls and columns stopping the beams."""
        lo, hi = env.bounds()
        return cls(lo, hi, params, walls=(env.wall_a, env.wall_b),
                   cylinders=(env.cylinder_centers, env.cylinder_radii))

    def add_scan(self, pose, angles, ranges) -> None:
        """Sweep the beams of one scan taken at ``pose`` (m, rad)."""
        p = self.params
        pose = np.asarray(pose, float)
        ang = np.asarray(angles, float)
        rng = np.asarray(ranges, float)
        rng = np.where(np.isfinite(rng), np.minimum(rng, p.max_range), p.max_range)
        c = self._centres
        dx, dy = c[:, 0] - pose[0], c[:, 1] - pose[1]
        near = np.flatnonzero(np.hypot(dx, dy) <= rng.max(initial=0.0) + 1e-9)
        if len(near) == 0 or len(ang) == 0:
            return
        d = np.hypot(dx[near], dy[near])
        bearing = np.arctan2(dy[near], dx[near])
        off = np.abs(geometry.wrap_angle(bearing[:, None] - (pose[2] + ang)[None, :]))
        # impl.: 1e-9 (rad, m) margins, so a cell centre lying exactly on a beam's edge or
        # at its range (a lattice of centres and poses on round values makes ties) is in on
        # every CPU, whatever the last bit of arctan2 and hypot
        inside = ((off <= p.beam_half_width + 1e-9)
                  & (d[:, None] <= rng[None, :] + 1e-9)).any(axis=1)
        cand = np.flatnonzero(inside)
        if len(cand):
            origin = np.repeat(pose[None, :2], len(cand), axis=0)
            u = np.column_stack([np.cos(bearing[cand]), np.sin(bearing[cand])])
            block = np.full(len(cand), np.inf)
            if self._walls is not None:
                block = np.minimum(block, geometry.ray_segment_distance(
                    origin, u, *self._walls).min(axis=1))
            if self._cyls is not None:
                block = np.minimum(block, geometry.ray_circle_distance(
                    origin, u, *self._cyls).min(axis=1))
            inside[cand] = d[cand] <= block + 1e-9
        inside |= d < 0.5 * p.explored_resolution  # the robot's own cell
        self.swept.ravel()[near[inside]] = True
        self._depth = None

    def region(self) -> np.ndarray:
        """Explored space: the swept cells, with enclosed unswept pockets no larger than
        ``fill_area`` (a column's own cell, a thin wall's) counted in."""
        res = self.params.explored_resolution
        labels, n = ndimage.label(~self.swept)
        if n == 0:
            return self.swept.copy()
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        small = sizes * res * res <= self.params.fill_area + 1e-12
        small[0] = False
        small[border] = False
        return self.swept | small[labels]

    def depth(self) -> np.ndarray:
        """Distance (m) of each explored cell's centre from the boundary of :meth:`region`:
        the distance to the nearest unexplored cell centre less half a cell; 0 outside."""
        if self._depth is None:
            res = self.params.explored_resolution
            region = self.region()
            edt = ndimage.distance_transform_edt(region) * res
            self._depth = np.where(region, np.maximum(edt - res / 2, 0.0), 0.0)
        return self._depth

    def depth_at(self, points) -> np.ndarray:
        """:meth:`depth` at points ``(N, 2)`` (m): that of the cell each lies in, 0 off the grid."""
        i, j, ok = self.grid.cell_of(np.asarray(points, float).reshape(-1, 2))
        out = np.zeros(len(i))
        out[ok] = self.depth()[i[ok], j[ok]]
        return out

    @property
    def cells(self) -> int:
        """Cells of explored space (:meth:`region`)."""
        return int(self.region().sum())

    def edge_cells(self) -> int:
        """Explored cells no deeper than ``edge_margin``: the edge zone."""
        return int((self.region() & (self.depth() <= self.params.edge_margin)).sum())


# ---- spurious features ---------------------------------------------------------------------
def feature_points(feature: dict, step: float = 0.01) -> np.ndarray:
    """Points (m) along a map feature: every ``step`` along a wall, or the edge's position."""
    if feature["kind"] == "edge":
        return np.asarray(feature["position"], float).reshape(1, 2)
    a, b = np.asarray(feature["a"], float), np.asarray(feature["b"], float)
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def classify_features(features: list[dict], env: Environment, explored: ExploredSpace,
                      ideal: Grid | None = None,
                      params: Ch9Params = Ch9Params()) -> list[dict]:
    """Each mapped feature's ``distance`` (m, mean over its points to the nearest true
    feature), whether it is ``spurious`` (distance > ``spurious_distance``), its ``depth``
    (m, the deepest of its points inside explored space), whether it lies ``at_edge`` of
    explored space (depth <= ``edge_margin``) and, with the room's ideal map, whether it
    lies ``outside`` the room (every point in a cell the ideal map leaves unknown)."""
    out = []
    for f in features:
        pts = feature_points(f, params.sample_step)
        dist = float(env.distance_to_features(pts).mean())
        depth = float(explored.depth_at(pts).max())
        outside = False
        if ideal is not None:
            i, j, ok = ideal.cell_of(pts)
            m = ideal.marks[i[ok], j[ok]]
            outside = bool(np.all(m == UNKNOWN))  # off the grid counts as unknown
        out.append({"kind": f["kind"], "distance": dist,
                    "spurious": dist > params.spurious_distance, "depth": depth,
                    "at_edge": depth <= params.edge_margin, "outside": outside})
    return out


def feature_counts(classes: list[dict]) -> dict:
    """The counts of :func:`classify_features`' results written to the tables."""
    spur = [c for c in classes if c["spurious"]]
    return {"features": len(classes), "walls": sum(c["kind"] == "wall" for c in classes),
            "edges": sum(c["kind"] == "edge" for c in classes), "spurious": len(spur),
            "spurious_edge": sum(c["at_edge"] for c in spur),
            "spurious_outside": sum(c["outside"] for c in spur)}


# ---- one run ------------------------------------------------------------------------------
def decimate(scans: list, every: int) -> list:
    """Keep 1 scan in ``every``: scans 0, n, 2n, ... (9.5.3, "deleting all but 1 out of n")."""
    if every < 1:
        raise InputError("must be at least 1", field="every")
    return list(scans)[::every]


def scan_counts(counts, length: int) -> list[int]:
    """The counts not beyond a run's ``length``, always ending with ``length`` itself."""
    out = sorted({int(c) for c in counts if 1 <= c <= length} | ({length} if length else set()))
    return out


def score_map(smap: SonarMap, env: Environment, journeys: JourneySet,
              explored: ExploredSpace, params: Ch9Params, classes_out: list | None = None
              ) -> dict:
    """Every measure of one map: :func:`assess` plus the feature counts (the features'
    :func:`classify_features` appended to ``classes_out`` when given)."""
    row = assess(smap, env, journeys)
    classes = classify_features(smap.features, env, explored, journeys.ideal, params)
    row.update(feature_counts(classes))
    row["explored_cells"] = explored.cells
    row["edge_cells"] = explored.edge_cells()
    if classes_out is not None:
        classes_out.extend(classes)
    return row


# ---- distinct spurious features (issue 19) ------------------------------------------------------
SPURIOUS_COLUMNS = ("room", "run", "method", "track", "kind", "first", "last", "maps",
                    "inside", "at_edge_first", "at_edge_always", "phantom", "depth_first",
                    "max_depth", "edge_share_first", "distance", "mirror_distance", "x", "y",
                    "ax", "ay", "bx", "by")


TRACK_DISTANCE = 0.1  # m, a spurious feature this near one of the previous map is the same one
MIRROR_DISTANCE = 0.2  # m, a new spurious feature this near a mirror image is a phantom


def mirror_points(env: Environment, src) -> np.ndarray:
    """``src`` (N, 2) (m) reflected in the line of each true wall, keeping the points whose
    foot on that line lies on the wall: the single-bounce images, ``(M, 2)``."""
    src = np.asarray(src, float).reshape(-1, 2)
    out = [np.zeros((0, 2))]
    for w in env.walls:
        a, b = np.asarray(w.a, float), np.asarray(w.b, float)
        length = float(np.hypot(*(b - a)))
        if length <= 0:
            continue
        u = (b - a) / length
        nrm = np.array([-u[1], u[0]])
        rel = src - a
        t = rel @ u
        h = rel @ nrm
        ok = (t >= 0) & (t <= length) & (np.abs(h) > 0.01)  # off the wall's own line
        out.append(src[ok] - 2 * h[ok, None] * nrm[None, :])
    return np.vstack(out)


def mirror_images(env: Environment, step: float = 0.02) -> np.ndarray:
    """Points (m) of the single-bounce mirror images (:func:`mirror_points`) of the room's
    true features: every wall (sampled every ``step``), cylinder surface and edge
    reflector reflected in each true wall (an echo via the wall seems to come from
    behind it: a multipath phantom; 9.5.1). ``(M, 2)``."""
    pts = [np.asarray([e.position for e in env.edge_reflectors()], float).reshape(-1, 2)]
    for w in env.walls:
        pts.append(feature_points({"kind": "wall", "a": w.a, "b": w.b}, step))
    for c in env.cylinders:
        n = max(8, int(np.ceil(2 * np.pi * c.radius / step)))
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        pts.append(np.asarray(c.center, float) + c.radius * np.column_stack([np.cos(t),
                                                                              np.sin(t)]))
    return mirror_points(env, np.vstack(pts))


def _feature_distance(f: dict, g: dict, step: float) -> float:
    """Symmetric mean distance (m) between two features of one kind: the larger of the mean
    distances from each one's points to the other feature."""
    if f["kind"] == "edge":
        return float(np.hypot(*np.subtract(f["position"], g["position"])))

    def one_way(x, y):
        pts = feature_points(x, step)
        return float(geometry.point_segment_distance(
            pts, np.asarray([y["a"]], float), np.asarray([y["b"]], float))[:, 0].mean())

    return max(one_way(f, g), one_way(g, f))


class SpuriousTracker:
    """Follows one method's spurious features across the maps of a run: a spurious feature
    of the same kind within ``track_distance`` (m, symmetric mean distance) of one in the
    previous map is the same feature, so each distinct feature is counted once, however
    many maps (scan counts) it persists in.

    A new one is a *multipath phantom* when its mean distance to the mirror images in the
    walls (:func:`mirror_points`) of the true features or of the viewpoints so far (a
    sensor's own image: the echo that went to the wall and back twice) is at most
    ``mirror_distance`` (m)."""

    def __init__(self, env: Environment, params: Ch9Params = Ch9Params(),
                 track_distance: float = TRACK_DISTANCE,
                 mirror_distance: float = MIRROR_DISTANCE):
        self.params = params
        self.env = env
        self.track_distance = track_distance
        self.mirror_distance = mirror_distance
        self._mirror = [mirror_images(env)]
        self.tracks: list[dict] = []
        self._prev: int | None = None

    def add_viewpoint(self, pose) -> None:
        """A viewpoint used from now on (m): its mirror images become phantom sites."""
        self._mirror.append(mirror_points(self.env, np.asarray(pose, float)[:2]))

    def _mirror_dist(self, f: dict) -> float:
        m = np.vstack(self._mirror)
        if len(m) == 0:
            return math.inf
        pts = feature_points(f, self.params.sample_step)
        d = np.hypot(*(pts[:, None, :] - m[None]).transpose(2, 0, 1)).min(axis=1)
        return float(d.mean())

    def add_map(self, k: int, features: list[dict], classes: list[dict],
                edge_share: float) -> None:
        """The map after viewpoint ``k``: its features, their :func:`classify_features`
        and the edge zone's share of explored space."""
        step = self.params.sample_step
        live = [t for t in self.tracks if t["last"] == self._prev]
        spur = [(f, c) for f, c in zip(features, classes, strict=True) if c["spurious"]]
        pairs = []
        for i, (f, _) in enumerate(spur):
            for j, t in enumerate(live):
                if t["kind"] == f["kind"]:
                    d = _feature_distance(f, t["feature"], step)
                    if d <= self.track_distance:
                        pairs.append((d, i, j))
        pairs.sort()
        took_f, took_t = set(), set()
        for _d, i, j in pairs:
            if i in took_f or j in took_t:
                continue
            took_f.add(i)
            took_t.add(j)
            t, (f, c) = live[j], spur[i]
            t.update(feature=f, last=k, maps=t["maps"] + 1,
                     at_edge_always=t["at_edge_always"] and c["at_edge"],
                     max_depth=max(t["max_depth"], c["depth"]))
        for i, (f, c) in enumerate(spur):
            if i in took_f:
                continue
            md = self._mirror_dist(f)
            first = f
            self.tracks.append({
                "track": len(self.tracks), "kind": f["kind"], "feature": f, "first": k,
                "last": k, "maps": 1, "inside": not c["outside"], "at_edge_first": c["at_edge"],
                "at_edge_always": c["at_edge"], "phantom": md <= self.mirror_distance,
                "depth_first": c["depth"], "max_depth": c["depth"],
                "edge_share_first": edge_share, "distance": c["distance"],
                "mirror_distance": md, "first_feature": first})
        self._prev = k

    def rows(self, **key) -> list[dict]:
        """One row per distinct spurious feature (``key``: room, run, method)."""
        out = []
        for t in self.tracks:
            f = t["first_feature"]
            if f["kind"] == "edge":
                x, y = f["position"]
                ends = dict(ax=None, ay=None, bx=None, by=None)
            else:
                x, y = (np.asarray(f["a"], float) + np.asarray(f["b"], float)) / 2
                ends = dict(ax=f["a"][0], ay=f["a"][1], bx=f["b"][0], by=f["b"][1])
            out.append({**key, **{c: t[c] for c in SPURIOUS_COLUMNS if c in t},
                        "x": float(x), "y": float(y), **ends})
        return out


@dataclass
class RunResult:
    """Rows, timings and the figure 9.12 maps of one (room, run, every) task."""

    key: tuple
    rows: list[dict] = field(default_factory=list)
    timing: list[dict] = field(default_factory=list)
    maps: dict = field(default_factory=dict)  # file name -> map JSON
    spurious: list[dict] = field(default_factory=list)  # distinct spurious features
    cans: list[dict] = field(default_factory=list)  # can placement of the final maps


def evaluate_run(room: str, run: str, scans: list, env: Environment, journeys: JourneySet,
                 every: int = 1, methods=METHODS, params: Ch9Params = Ch9Params(),
                 model: SensorModel = THESIS_MODEL, bayes_params=None,
                 keep_maps=(), leerecce_params=None) -> RunResult:
    """Both methods on identical data: the first ``n`` scans of ``decimate(scans, every)``.

    Lee and Recce's map-maker takes the scans one at a time and is scored after every
    one; the Bayesian mapper is rebuilt at :func:`scan_counts` of ``bayes_counts``. Maps
    at the scan counts ``keep_maps`` are kept (with the robot's last pose).
    """
    used = decimate(scans, every)
    res = RunResult((room, run, every))
    explored = ExploredSpace.for_environment(env, params)
    n_used = len(used)
    bayes_at = set(scan_counts(params.bayes_counts, n_used)) | {
        c for c in keep_maps if c <= n_used}
    lr = LeeRecceMapper(leerecce_params) if "leerecce" in methods else None
    trackers = {m: SpuriousTracker(env, params) for m in methods} if every == 1 else {}
    for k, sc in enumerate(used, start=1):
        explored.add_scan(sc.best_pose, sc.angles, sc.ranges)
        for tr in trackers.values():
            tr.add_viewpoint(sc.best_pose)
        base = {"room": room, "run": run, "every": every, "viewpoints": k,
                "scans": (k - 1) * every + 1}
        for method in METHODS:
            if method not in methods:
                continue
            t0 = time.perf_counter()
            if method == "leerecce":
                lr.add_scan(sc.best_pose, sc.angles, sc.ranges)
                smap, kept = lr.to_map(), k
            else:
                if k not in bayes_at:
                    continue
                out = bayes.build(used[:k], model=model, params=bayes_params)
                smap, kept = out.sonar_map, len(out.kept_scans)
            seconds = time.perf_counter() - t0
            classes: list[dict] = []
            row = dict(base, method=method, **score_map(smap, env, journeys, explored, params,
                                                        classes))
            if method in trackers:
                trackers[method].add_map(k, smap.features, classes,
                                         row["edge_cells"] / max(row["explored_cells"], 1))
            row["scans_kept"] = kept
            res.rows.append(row)
            res.timing.append(dict(base, method=method, seconds=seconds))
            if k == n_used and every == 1 and env.cylinders:
                res.cans += [dict(room=room, run=run, method=method, scans=row["scans"], **c)
                             for c in can_placement(smap.features, env, params)]
            if k in keep_maps:
                smap.extra["ch9"] = {"room": room, "run": run, "every": every,
                                     "pose": [round(float(v), 6) for v in sc.best_pose],
                                     "quality": row["quality"]}
                res.maps[f"{room}-{run}-{method}-{k:03d}.json"] = smap.to_json()
    for method, tr in trackers.items():
        res.spurious += tr.rows(room=room, run=run, method=method)
    return res


CAN_COLUMNS = ("room", "run", "method", "scans", "can", "radius", "nearest_edge",
               "nearest_feature", "missed")


def can_placement(features: list[dict], env: Environment,
                  params: Ch9Params = Ch9Params()) -> list[dict]:
    """Where a map puts each can (9.6.3's direct test): the distance (m) from the can's
    centre to the nearest mapped edge and to the nearest mapped feature of any kind, and
    whether the can is ``missed`` (no edge within ``spurious_distance`` of its surface)."""
    edges = np.array([f["position"] for f in features if f["kind"] == "edge"],
                     float).reshape(-1, 2)
    walls = [f for f in features if f["kind"] == "wall"]
    out = []
    for c in env.cylinders:
        ctr = np.asarray(c.center, float)
        de = float(np.hypot(*(edges - ctr).T).min()) if len(edges) else math.inf
        dw = math.inf
        if walls:
            dw = float(geometry.point_segment_distance(
                ctr[None], np.array([w["a"] for w in walls], float),
                np.array([w["b"] for w in walls], float)).min())
        out.append({"can": c.id, "radius": float(c.radius), "nearest_edge": de,
                    "nearest_feature": min(de, dw),
                    "missed": bool(de > c.radius + params.spurious_distance)})
    return out


# ---- the grid over runs -------------------------------------------------------------------
def find_runs(runs_dir: str | Path, rooms, runs_per_room: int) -> list[tuple[str, Path]]:
    """``(room, path)`` of the first ``runs_per_room`` traces ``ROOM/*.jsonl`` of each room."""
    d = Path(runs_dir)
    if not d.is_dir():
        raise InputError("no such folder", path=d, field="--runs")
    out = []
    for room in rooms:
        found = sorted((d / room).glob("*.jsonl"))
        if len(found) < runs_per_room:
            raise InputError(f"{len(found)} traces for room {room!r}, {runs_per_room} asked "
                             "for", path=d / room, field="--runs-per-room")
        out += [(room, p) for p in found[:runs_per_room]]
    return out


def tasks_for(runs: list[tuple[str, Path]], params: Ch9Params) -> list[tuple]:
    """Work items ``(room, path, every, methods)``: every run undecimated, and the
    decimation room's runs at each ``every > 1`` of figure 9.14."""
    tasks = [(room, str(p), 1, METHODS) for room, p in runs]
    everies = sorted((set(params.bayes_every) | set(params.leerecce_every)) - {1})
    for every in everies:
        methods = tuple(m for m in METHODS if every in
                        (params.bayes_every if m == "bayes" else params.leerecce_every))
        tasks += [(room, str(p), every, methods) for room, p in runs
                  if room == params.decimation_room]
    return tasks


_WORKER: dict = {}


def _init_worker(rooms, params: Ch9Params, model_path: str | None) -> None:
    from thesis_lib.sonar.model import load_default_model

    envs = {r: load_environment(r) for r in rooms}
    _WORKER.update(envs=envs, journeys={r: make_journeys(e) for r, e in envs.items()},
                   params=params, model=load_default_model(model_path))


def _run_task(task) -> RunResult:
    room, path, every, methods = task
    w = _WORKER
    p: Ch9Params = w["params"]
    run = Path(path).stem
    keep = p.example_counts if (room, run, every) == (p.example_room, p.example_run, 1) else ()
    tr = trace.read_trace(path)
    return evaluate_run(room, run, tr.scans, w["envs"][room], w["journeys"][room], every,
                        methods, p, w["model"], keep_maps=keep)


def run_grid(runs_dir: str | Path, out_dir: str | Path, params: Ch9Params = Ch9Params(), *,
             model_path: str | None = None, progress: bool = False,
             timing_path: str | Path | None = None) -> dict:
    """The figure 9.13 and 9.14 experiments over ``runs_dir/ROOM/*.jsonl``; writes
    ``out_dir`` (see the module docstring) and returns the summary (with ``seconds``).

    Mapping times differ from run to run, so they go to ``timing_path`` only when one is
    given (keep it outside ``out_dir``, whose bytes must repeat)."""
    runs = find_runs(runs_dir, params.rooms, params.runs_per_room)
    rooms = tuple(dict.fromkeys(params.rooms))
    for room in rooms:
        load_environment(room)  # fail early on a bad room
    for _, p in runs:
        trace.read_trace(p)  # ... and on a bad trace, before any worker starts
    tasks = tasks_for(runs, params)
    t0 = time.perf_counter()
    # heaviest first (undecimated Bayes runs), so two workers finish together
    results = run_tasks(_run_task, tasks, jobs=params.jobs, init=_init_worker,
                        initargs=(rooms, params, model_path),
                        order=sorted(range(len(tasks)), key=lambda i: (tasks[i][2], i)),
                        desc="ch9 grid", unit="run", progress=progress)
    elapsed = time.perf_counter() - t0
    summary = write_results(Path(out_dir), results, params, model_path, timing_path)
    return summary | {"seconds": round(elapsed, 3)}


def write_results(out: Path, results: list[RunResult], params: Ch9Params,
                  model_path: str | None, timing_path: str | Path | None = None) -> dict:
    """Write the tables, the figure 9.12 maps and ``summary.json``; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    room_order = {r: k for k, r in enumerate(params.rooms)}
    method_order = {m: k for k, m in enumerate(METHODS)}

    def key(r):
        return (room_order[r["room"]], r["run"], method_order[r["method"]], r["every"],
                r["viewpoints"])

    rows = sorted((r for res in results for r in res.rows), key=key)
    quality = [r for r in rows if r["every"] == 1]
    deci = [r for r in rows if r["room"] == params.decimation_room
            and r["every"] in (params.bayes_every if r["method"] == "bayes"
                               else params.leerecce_every)]
    write_csv(out / "quality.csv", quality, QUALITY_COLUMNS)
    write_csv(out / "decimation.csv", deci, DECIMATION_COLUMNS)
    spur = sorted((r for res in results for r in res.spurious),
                  key=lambda r: (room_order[r["room"]], r["run"], method_order[r["method"]],
                                 r["track"]))
    write_csv(out / "spurious.csv", spur, SPURIOUS_COLUMNS)
    cans = sorted((r for res in results for r in res.cans),
                  key=lambda r: (room_order[r["room"]], r["run"], method_order[r["method"]],
                                 r["can"]))
    write_csv(out / "cans.csv", cans, CAN_COLUMNS)
    if timing_path is not None:
        timing = sorted((r for res in results for r in res.timing), key=key)
        write_csv(Path(timing_path), timing, TIMING_COLUMNS)
    maps = {}
    for res in results:
        for name, obj in sorted(res.maps.items()):
            write_json(out / "maps" / name, obj, indent=None)
            maps[name] = f"maps/{name}"
    settings = {k: v for k, v in asdict(params).items() if k != "jobs"}  # jobs: no effect
    summary = {"experiment": "ch9 grid (figures 9.12-9.14)", "params": _jsonable(settings),
               "model": model_path or "default", "rows": {"quality": len(quality),
                                                           "decimation": len(deci),
                                                           "spurious": len(spur),
                                                           "cans": len(cans)},
               "runs": sorted({(r["room"], r["run"]) for r in quality},
                              key=lambda x: (room_order[x[0]], x[1])),
               "maps": maps}
    summary["runs"] = [f"{a}/{b}" for a, b in summary["runs"]]
    write_json(out / "summary.json", summary)
    return summary


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


# ---- reading the tables --------------------------------------------------------------------
def load_tables(data_dir: str | Path):
    """``(quality, decimation)`` DataFrames of a :func:`run_grid` folder."""
    import pandas as pd

    d = Path(data_dir)
    for name in ("quality.csv", "decimation.csv"):
        if not (d / name).exists():
            raise InputError(f"missing {name} (run `thesis ch9 grid` first)", path=d / name)
    q = pd.read_csv(d / "quality.csv", keep_default_na=True)
    dec = pd.read_csv(d / "decimation.csv", keep_default_na=True)
    return q, dec


def load_cans(data_dir: str | Path):
    """The can placement table (``cans.csv``) of a :func:`run_grid` folder, or ``None``."""
    import pandas as pd

    path = Path(data_dir) / "cans.csv"
    return pd.read_csv(path, keep_default_na=True) if path.exists() else None


def load_spurious(data_dir: str | Path):
    """The distinct spurious features (``spurious.csv``) of a :func:`run_grid` folder, or
    ``None`` for a folder written before the table existed."""
    import pandas as pd

    path = Path(data_dir) / "spurious.csv"
    if not path.exists():
        return None
    return pd.read_csv(path, keep_default_na=True)


def curve_stats(df, x: str = "scans", by=("room", "method")):
    """Mean quality and its standard error over runs at each ``x``, per group (fig. 9.13)."""
    g = df.groupby(list(by) + [x])["quality"]
    out = g.agg(["mean", "count", "std"]).reset_index()
    out["sem"] = out["std"].fillna(0.0) / np.sqrt(out["count"])
    return out


def window_means(df, lo: int, hi: int, x: str = "scans", counts=None):
    """Per run and method: the mean quality over ``lo <= x <= hi`` at the counts where
    every method has a map (``counts``: those, restricting further). Index: run."""
    d = df[(df[x] >= lo) & (df[x] <= hi)]
    common = None
    for _, g in d.groupby("method"):
        s = set(g[x])
        common = s if common is None else common & s
    if counts is not None:
        common = (common or set()) & set(counts)
    d = d[d[x].isin(sorted(common or ()))]
    return d.pivot_table(index="run", columns="method", values="quality", aggfunc="mean")


def _fmt_test(t: dict, a: str = "bayes", b: str = "L&R") -> str:
    return (f"{a} {t['mean_a']:.3f} vs {b} {t['mean_b']:.3f} (diff {t['diff']:+.3f} +- "
            f"{t['sem']:.3f} s.e.m., {t['wins']}/{t['n']} runs higher, Wilcoxon p = "
            f"{t['p']:.3g})")


ROOM_AREA = 4.6 * 3.4  # m^2, the chapter 9 rooms' floor (figure 9.11)
PROPER_LOG_PRIOR = -math.log(ROOM_AREA)  # log P_f of a flat prior normalised over the room
ALPHA = 0.05  # significance level of every claim's test


# ---- the chapter's claims ------------------------------------------------------------------
def claims(quality, decimation, *, early=(1, 10), late=(80, 100), mid=(1, 40),
           params: Ch9Params = Ch9Params(), examples: dict | None = None,
           simulated: bool = True, spurious=None, cans=None, can_models: dict | None = None
           ) -> tuple[list[Claim], dict]:
    """The chapter 9 claims from the two tables (and, in ``examples``, the small live
    examples of the notebook: ``four_cases``, ``long_wall``, ``crater``; ``spurious``: the
    distinct spurious features of :func:`load_spurious`; ``cans``: the can placement of
    :func:`load_cans`; ``can_models``: ``{name: (quality, cans)}`` of the columns room
    simulated with other can models, e.g. ``"knife-edge"``). Returns the claims and the
    headline numbers (for ``write_claims(extra=...)``)."""
    out: list[Claim] = []
    metrics: dict = {}
    rooms = [r for r in params.rooms if r in set(quality["room"])]

    def per_room(lo, hi):
        res = {}
        for room in rooms:
            w = window_means(quality[quality["room"] == room], lo, hi)
            if {"bayes", "leerecce"} <= set(w.columns) and len(w):
                res[room] = paired_test(w["bayes"], w["leerecce"])
        return res

    # 9.5.2, 9.6.1: higher quality early in every room
    e = per_room(*early)
    for room, t in e.items():
        metrics[f"early_{room}"] = {"bayes": round(t["mean_a"], 4),
                                    "leerecce": round(t["mean_b"], 4),
                                    "p": round(t["p"], 6)}
    ok = [t["diff"] > 0 and t["p_greater"] < ALPHA for t in e.values()]
    out.append(Claim(
        "ch9.early-quality", "In every room the new method gives a (significantly) higher "
        "map quality than Lee and Recce's in the early stages of exploration",
        "9.5.2, 9.6.1, figure 9.13", "higher in all 3 rooms",
        "; ".join(f"{r}: {_fmt_test(t)}" for r, t in e.items()) or "no data",
        f"mean quality over scans {early[0]}-{early[1]} per run, paired Wilcoxon signed-rank "
        f"over runs (one-sided, alpha {ALPHA})",
        combined(ok, len(rooms)), simulated=simulated, headline=True))

    # 9.5.2, 9.6.2, 9.6.3: asymptotic quality
    a = per_room(*late)
    for room, t in a.items():
        metrics[f"late_{room}"] = {"bayes": round(t["mean_a"], 4),
                                   "leerecce": round(t["mean_b"], 4),
                                   "p": round(t["p"], 6)}
    stat = (f"mean quality over scans {late[0]}-{late[1]} per run, paired Wilcoxon "
            f"signed-rank over runs (one-sided, alpha {ALPHA})")
    hi_rooms = [r for r in ("empty", "walls") if r in a]
    ok = [a[r]["diff"] > 0 and a[r]["p_greater"] < ALPHA for r in hi_rooms]
    out.append(Claim(
        "ch9.asymptotic-empty-walls", "In the empty and walls rooms the new method reaches a "
        "(significantly) higher asymptotic map quality", "9.5.2, 9.6.2, figure 9.13",
        "higher in empty and walls", "; ".join(f"{r}: {_fmt_test(a[r])}" for r in hi_rooms)
        or "no data", stat, combined(ok, 2), simulated=simulated, headline=True))
    if "columns" in a:
        t = a["columns"]
        v = "holds" if t["diff"] < 0 and t["p_less"] < ALPHA else (
            "partly" if t["diff"] < 0 else "fails")
    else:
        t, v = None, "not tested"
    extra, notes, same = "", "", []
    for name, (mq, _mc) in (can_models or {}).items():
        w = window_means(mq[mq["room"] == "columns"], *late)
        if {"bayes", "leerecce"} <= set(w.columns) and len(w):
            tm = paired_test(w["bayes"], w["leerecce"])
            vm = "lower" if tm["diff"] < 0 and tm["p_less"] < ALPHA else (
                "higher" if tm["diff"] > 0 and tm["p_greater"] < ALPHA else "no different")
            extra += f"; with {name} cans (model world): {_fmt_test(tm)}, i.e. {vm}"
            vm_claim = "holds" if vm == "lower" else ("partly" if tm["diff"] < 0 else "fails")
            same.append((name, vm_claim))
            metrics[f"late_columns_{name}"] = {"bayes": round(tm["mean_a"], 4),
                                               "leerecce": round(tm["mean_b"], 4),
                                               "p": round(tm["p"], 6)}
    if same:
        how = "; ".join(f"with {n} cans it would be '{vc}'" + (" too" if vc == v else "")
                        for n, vc in same)
        notes = ("the verdict is for the default world's cans (in the physical world curved "
                 "specular reflectors; in the model world the surface point facing the "
                 "sensor, with a cylinder's spreading); the other can models are simulated "
                 f"in the model world, whose cans the chapter 8 model can change: {how}")
    out.append(Claim(
        "ch9.asymptotic-columns", "In the columns room the new method's asymptotic quality is "
        "lower (the cans are not knife edges)", "9.5.2, 9.6.3, figure 9.13", "lower",
        (_fmt_test(t) if t else "no data") + (" (the default world's cans)" if extra
                                              else "") + extra,
        stat + "; partly = lower but not significant", v, simulated=simulated, notes=notes))
    if cans is not None and (cans["room"] == "columns").any():
        out.append(_cans_claim(cans, can_models, params, simulated, metrics))

    # 9.6.1: slower rise in walls; 9.6.2: lowest asymptote in walls
    out.append(_walls_claim(quality, mid, "ch9.walls-slower", "For both methods map quality "
                            "rises more slowly in the walls room than in the other two",
                            "9.6.1, figure 9.13", simulated))
    out.append(_walls_claim(quality, late, "ch9.walls-lowest", "For both methods the "
                            "asymptotic quality in the walls room is much lower than in the "
                            "empty and columns rooms", "9.6.2, figure 9.13", simulated))

    # 9.6.1: Lee and Recce needs three viewpoints; the new method maps from one scan
    first = quality[quality["scans"] == 1]
    if len(first):
        lr = first[first["method"] == "leerecce"]
        by = first[first["method"] == "bayes"]
        true_b = by["features"] - by["spurious"]
        ok = bool((lr["features"] == 0).all() and (true_b > 0).all())
        val = (f"after 1 scan: Lee and Recce {int((lr['features'] > 0).sum())}/{len(lr)} runs "
               f"with any feature; new method {int((true_b > 0).sum())}/{len(by)} runs with a "
               f"non-spurious feature (mean {true_b.mean():.1f})")
        out.append(Claim(
            "ch9.first-scan", "After one scan the new method has already mapped a true "
            "feature; Lee and Recce's has none (it needs three viewpoints)",
            "9.5.1, 9.6.1, figure 9.12", "north wall vs nothing", val,
            "count over every run of every room at scan 1", "holds" if ok else "fails",
            simulated=simulated))

    # 9.5.3: decimation
    out += _decimation_claims(decimation, params, simulated, metrics)

    # 9.5.1, 9.6.4: spurious features at the edge of explored space
    if spurious is not None:
        out.append(_spurious_claim(spurious, params, simulated, metrics))
    else:
        out.append(_pooled_spurious_claim(quality, params, simulated, metrics))

    # the live examples of the notebook
    ex = examples or {}
    if "four_cases" in ex:
        cases = ex["four_cases"]
        signs = [np.sign(round(c["delta"], 6)) for c in cases]
        ok = signs == [-1, 1, 0, 0]
        out.append(Claim(
            "ch9.four-cases", "A feature predicting a shorter reading lowers the reading score, "
            "one predicting it raises it, a longer or no prediction leaves it unchanged",
            "9.2.1, figure 9.2", "decreased, increased, unaffected, unaffected",
            ", ".join(f"{c['case']}: {c['delta']:+.3g}" for c in cases),
            "change of the mean-field term log[A P(X >= r) - B P(X > r)] (eq. 9.6)",
            "holds" if ok else "fails", simulated=False))
    if "long_wall" in ex:
        lw = ex["long_wall"]
        sens = {round(r["log_prior"], 6): r for r in lw.get("sensitivity", [])}
        proper = sens.get(round(PROPER_LOG_PRIOR, 6))
        if proper is None:
            v, head = "not tested", "no run with the room-normalised prior"
        else:
            beats = proper["score_long"] > proper["score_all"]
            only = proper["long_alone_best"] and proper["chosen"] == 1 and \
                proper["long_wall_chosen"]
            v = "holds" if beats and only else ("partly" if beats else "fails")
            head = (f"flat prior over the room (log P_f = {PROPER_LOG_PRIOR:.2f} per feature): "
                    f"long wall alone {proper['score_long']:.2f} vs all "
                    f"{proper['score_all']:.2f}; best of every subset {proper['best']} "
                    f"({proper['score_best']:.2f}); hill-climbing kept {proper['chosen']}")
        rows = "; ".join(f"log P_f {r['log_prior']:.2f}: alone {r['score_long']:.2f} vs all "
                         f"{r['score_all']:.2f}, kept {r['chosen']}, alone best "
                         f"{'yes' if r['long_alone_best'] else 'no'}"
                         for r in lw.get("sensitivity", []))
        out.append(Claim(
            "ch9.long-wall", "Of the many local maxima of the mean-field score, the long wall "
            "alone explains the readings: the map score is higher with it alone than with all",
            "9.3.4, figure 9.10", "only the long wall",
            f"{head}. {lw['candidates']} plausible features ({lw['walls']} walls); the long "
            f"wall leaves {lw['unexplained_by_long']} of 6 readings unexplained (reading "
            f"scores: alone {lw['loglik_long']:.2f} vs all {lw['loglik_all']:.2f}); "
            f"sensitivity: {rows}",
            "map score (eq. 9.4: Poisson prior lambda = 10 and prod_i P_f(f_i)) of the long "
            "wall alone vs every candidate together and vs every subset (exhaustive), with "
            "P_f the thesis's flat reference prior normalised over the 4.6 x 3.4 m room; "
            "holds when the long wall alone beats all and is the best subset, and the "
            "hill-climbing keeps only it; partly = beats all only", v, simulated=False,
            notes="with log P_f = 0 (the mapper's default: a density of 1 per unit of feature "
                  "space) the Poisson prior raises the score by log(10 / (N + 1)) for each "
                  "feature added while N < 9, so features that explain nothing new but "
                  "contradict nothing are kept; the thesis's flat prior is an improper limit "
                  "(9.2.1), so its per-feature value is a modelling choice, reported here as "
                  "a sensitivity"))
    if "crater" in ex:
        cr = ex["crater"]
        ok = cr["argmax_distance"] >= 0.5 * cr["radius"] and cr["centre_below_max"] > 0
        out.append(Claim(
            "ch9.crater", "Around a column the edge score has no peak at the column but a "
            "circular rim (a volcano crater), mislocating the feature", "9.6.3, figure 9.15",
            "crater, no central maximum",
            f"maximum {cr['argmax_distance'] * 100:.1f} cm from the centre of a "
            f"{cr['radius'] * 100:.0f} cm-radius can; the centre is {cr['centre_below_max']:.1f} "
            "below it", "1 cm landscape of the mean-field edge score (eq. 9.6); holds when "
            "the maximum lies at least half a radius from the centre", "holds" if ok else "fails",
            simulated=simulated))
    return out, metrics


def _can_stats(cans) -> dict:
    out = {}
    for method in METHODS:
        c = cans[cans["method"] == method]
        found = c[~c["missed"].astype(bool)]
        out[method] = {"cans": len(c), "missed": int(c["missed"].astype(bool).sum()),
                       "median_error": float(found["nearest_edge"].median()) if len(found)
                       else math.nan}
    return out


def _cans_claim(cans, can_models, params: Ch9Params, simulated: bool, metrics: dict
                ) -> Claim:
    """9.6.3's direct test: the new method mislocates the cans (or misses them) more than
    Lee and Recce's, in the final maps of the columns room."""
    cans = cans[cans["room"] == "columns"]  # the walls room's two cans are not 9.6.3's
    st = _can_stats(cans)
    b, lr = st["bayes"], st["leerecce"]
    # paired over (run, can) found by both: the distance from the can's centre
    piv = cans.pivot_table(index=["run", "can"], columns="method", values="nearest_edge")
    both = piv.dropna() if {"bayes", "leerecce"} <= set(piv.columns) else piv.iloc[0:0]
    t = paired_test(both["bayes"], both["leerecce"]) if len(both) else None
    worse = (b["missed"] > lr["missed"]) or (t is not None and t["diff"] > 0
                                             and t["p_greater"] < ALPHA)
    partly = b["missed"] >= lr["missed"] and (t is None or t["diff"] > 0)
    v = "holds" if worse else ("partly" if partly else "fails")

    def txt(s):
        return (f"new method {s['bayes']['missed']}/{s['bayes']['cans']} cans missed, nearest "
                f"edge a median {s['bayes']['median_error'] * 100:.1f} cm from the centre of "
                f"the cans found; "
                f"Lee and Recce {s['leerecce']['missed']}/{s['leerecce']['cans']} missed, "
                f"{s['leerecce']['median_error'] * 100:.1f} cm")

    val = txt(st) + (f" (paired over cans both found: Wilcoxon p = {t['p']:.3g})" if t else "")
    for name, (_mq, mc) in (can_models or {}).items():
        if mc is not None and len(mc):
            val += f"; with {name} cans: " + txt(_can_stats(mc[mc["room"] == "columns"]))
    metrics["cans"] = {m: {k: (round(x, 4) if isinstance(x, float) else x)
                           for k, x in d.items()} for m, d in st.items()}
    return Claim(
        "ch9.columns-mislocated", "The new mapping system sometimes gets the location of the "
        "columns wrong (the cause of its lower asymptote in the columns room)", "9.6.3",
        "columns mislocated", val,
        "final map of each columns run: distance from each can's centre to the nearest mapped "
        f"edge; missed = no edge within {params.spurious_distance:g} m of its surface; holds "
        "when the new method misses "
        "more cans or places them significantly farther (paired Wilcoxon over cans found by "
        "both, one-sided)", v, simulated=simulated)


def _spurious_claim(sp, params: Ch9Params, simulated: bool, metrics: dict) -> Claim:
    """9.5.1, 9.6.4 on the distinct spurious features: those inside the room, at the edge of
    explored space when they first appear, against chance (the edge zone's share of explored
    space at that map); the outside ones and the multipath phantoms reported apart."""
    b = sp[sp["method"] == "bayes"]
    inside = b[b["inside"].astype(bool)]
    outside = b[~b["inside"].astype(bool)]
    n, k = len(inside), int(inside["at_edge_first"].astype(bool).sum())
    lr = sp[sp["method"] == "leerecce"]
    lr_in = lr[lr["inside"].astype(bool)]
    if n:
        frac = k / n
        chance = float(inside["edge_share_first"].mean())
        p = float(stats.binomtest(k, n, min(max(chance, 1e-9), 1.0),
                                  alternative="greater").pvalue)
        always = int(inside["at_edge_always"].astype(bool).sum())
        v = "holds" if frac >= 0.95 else ("partly" if p < ALPHA else "fails")
        ph_out = int(outside["phantom"].astype(bool).sum())
        ph_in = int(inside["phantom"].astype(bool).sum())
        val = (f"{len(b)} distinct spurious features of the new method over "
               f"{b.groupby(['room', 'run']).ngroups} runs (each counted once however many "
               f"maps it persists in; median {float(b['maps'].median()):.0f} maps): "
               f"{len(outside)} outside the room ({ph_out} within "
               f"{MIRROR_DISTANCE:g} m of a multipath mirror image), {n} inside. Inside: "
               f"{k}/{n} = {frac:.3f} appear at the edge of explored space (chance, the edge "
               f"zone's share when they appear, {chance:.3f}; binomial p = {p:.3g}); "
               f"{always}/{n} stay at the edge in every map they are in; {ph_in} are "
               f"multipath phantoms")
        if len(lr):
            val += (f"; Lee and Recce: {len(lr)} distinct, {len(lr_in)} inside, "
                    f"{int(lr_in['at_edge_first'].astype(bool).sum())} of them at the edge")
        metrics["spurious_inside_at_edge_fraction"] = round(frac, 4)
        metrics["spurious_inside_chance"] = round(chance, 4)
        metrics["spurious_distinct"] = {"inside": n, "outside": len(outside),
                                        "phantoms_outside": ph_out}
    else:
        v, val = "not tested", "no spurious feature inside the room"
    return Claim(
        "ch9.spurious-edge", "Spurious features appear only at the edge of explored space, "
        "never in the centre of a well-explored area", "9.5.1, 9.6.4, figure 9.12",
        "always at the edges", val,
        f"distinct spurious features (mean distance > {params.spurious_distance} m from the "
        f"true features; followed from map to map within {TRACK_DISTANCE:g} m) inside the "
        "room; at the edge "
        f"= no point deeper than {params.edge_margin} m inside the beam-swept cells when the "
        "feature first appears; holds at >= 95%, partly if above chance (one-sided binomial "
        f"test); outside-room features and multipath phantoms (mean distance <= "
        f"{MIRROR_DISTANCE:g} m from a "
        "mirror image of a true feature in a wall) reported apart", v, simulated=simulated)


def _pooled_spurious_claim(quality, params: Ch9Params, simulated: bool,
                           metrics: dict) -> Claim:
    """The spurious-edge claim on the tallies of ``quality.csv`` (every map pooled: one
    persistent feature counts once per map), for folders without ``spurious.csv``."""
    out = []
    b = quality[quality["method"] == "bayes"]
    ns, ne = int(b["spurious"].sum()), int(b["spurious_edge"].sum())
    if ns:
        frac = ne / ns
        w = b["spurious"] / ns
        chance = float((w * b["edge_cells"] / b["explored_cells"].clip(lower=1)).sum())
        p = float(stats.binomtest(ne, ns, min(max(chance, 1e-9), 1.0),
                                  alternative="greater").pvalue)
        lr = quality[quality["method"] == "leerecce"]
        lrs = int(lr["spurious"].sum())
        lr_txt = (f"; Lee and Recce: {int(lr['spurious_edge'].sum())}/{lrs} at the edge"
                  if lrs else "")
        v = "holds" if frac >= 0.95 else ("partly" if p < ALPHA else "fails")
        val = (f"{ne}/{ns} = {frac:.3f} of the new method's spurious features are at the edge "
               f"of (or outside) explored space, {ns - ne} deeper inside it; "
               f"{int(b['spurious_outside'].sum())} lie outside the room; chance (edge-zone "
               f"share of explored area) {chance:.3f}, binomial p = {p:.3g}{lr_txt}")
        metrics["spurious_at_edge_fraction"] = round(frac, 4)
    else:
        v, val = "not tested", "no spurious features"
    out.append(Claim(
        "ch9.spurious-edge", "Spurious features appear only at the edge of explored space, "
        "never in the centre of a well-explored area", "9.5.1, 9.6.4, figure 9.12",
        "always at the edges", val,
        f"pooled over every map of every run; spurious = mean distance > "
        f"{params.spurious_distance} m from the true features; edge = no point deeper than "
        f"{params.edge_margin} m inside the beam-swept cells; holds at >= 95%, partly if "
        f"above chance (one-sided binomial test)", v, simulated=simulated))
    return out[0]


def _walls_claim(quality, window, cid, statement, section, simulated) -> Claim:
    lo, hi = window
    res, ok = [], []
    for method in METHODS:
        q = quality[(quality["method"] == method)]
        means = {}
        for room in ("empty", "walls", "columns"):
            w = window_means(q[q["room"] == room], lo, hi)
            if method in w.columns and len(w):
                means[room] = w[method].to_numpy()
        if "walls" not in means:
            continue
        for other in ("empty", "columns"):
            if other not in means:
                continue
            p = float(stats.mannwhitneyu(means["walls"], means[other],
                                         alternative="less").pvalue)
            ok.append(p < ALPHA)
            res.append(f"{NAMES[method]}: walls {means['walls'].mean():.3f} vs {other} "
                       f"{means[other].mean():.3f} (p = {p:.3g})")
    return Claim(cid, statement, section, "lower in walls", "; ".join(res) or "no data",
                 f"mean quality over scans {lo}-{hi} per run, one-sided Mann-Whitney U "
                 f"(walls < other room), alpha {ALPHA}", combined(ok, 4),
                 simulated=simulated)


def _decimation_claims(dec, params: Ch9Params, simulated: bool, metrics: dict) -> list[Claim]:
    out = []
    if dec is None or len(dec) == 0:
        return out
    b = dec[dec["method"] == "bayes"]
    lr = dec[dec["method"] == "leerecce"]
    # common viewpoint range of every n: that of the most decimated run
    everies = sorted(set(b["every"]))
    if len(everies) > 1 and 1 in everies:
        vmax = int(b.groupby("every")["viewpoints"].max().min())
        counts = set.intersection(*(set(b[b["every"] == n]["viewpoints"]) for n in everies))
        base = _mean_over(b[b["every"] == 1], vmax, counts)
        parts, ok, rises = [], [], []
        for n in everies[1:]:
            m = _mean_over(b[b["every"] == n], vmax, counts)
            t = paired_test(m.reindex(base.index), base)
            ok.append(not (t["diff"] < 0 and t["p_less"] < ALPHA))
            rises.append(t["diff"] > 0 and t["p_greater"] < ALPHA)
            parts.append(f"n = {n}: {t['mean_a']:.3f} vs n = 1: {t['mean_b']:.3f} "
                         f"(diff {t['diff']:+.3f}, {t['wins']}/{t['n']} runs higher, "
                         f"Wilcoxon p = {t['p']:.3g}; one-sided p higher {t['p_greater']:.3g}, "
                         f"lower {t['p_less']:.3g})")
            metrics[f"decimation_bayes_n{n}"] = round(t["mean_a"], 4)
        metrics["decimation_bayes_n1"] = round(float(base.mean()), 4)
        drops = [n for n, o in zip(everies[1:], ok, strict=True) if not o]
        risen = [n for n, r in zip(everies[1:], rises, strict=True) if r]
        detail = "; ".join(parts)
        test = (f"mean quality over viewpoints 1-{vmax} (at the counts every n has) per run, "
                f"paired Wilcoxon signed-rank (one-sided, alpha {ALPHA})")
        # "even rises": only a significant rise counts, at every n for "holds"
        v = "holds" if len(risen) == len(rises) else ("partly" if risen else "fails")
        out.append(Claim(
            "ch9.decimation-bayes", "When only 1 scan in n is kept (n = 2, 8) the new method's "
            "quality at a given viewpoint number even rises",
            "9.5.3, figure 9.14", "improves with step size",
            detail + f"; rises significantly for n in {risen}",
            test + "; holds when significantly higher at every n, partly at some", v,
            simulated=simulated, headline=True))
        # "does not drop" is the weaker claim, tested on its own
        v = "holds" if not drops else ("partly" if len(drops) < len(ok) else "fails")
        out.append(Claim(
            "ch9.decimation-bayes-no-drop", "When only 1 scan in n is kept (n = 2, 8) the new "
            "method's quality at a given viewpoint number does not drop",
            "9.5.3, figure 9.14", "no lower with larger steps",
            detail + f"; significantly lower for n in {drops}",
            test + "; fails where significantly lower", v, simulated=simulated))
    if {1, 2} <= set(lr["every"]):
        vmax = int(lr[lr["every"] == 2]["viewpoints"].max())
        counts = set(lr[lr["every"] == 2]["viewpoints"])
        m1 = _mean_over(lr[lr["every"] == 1], vmax, counts)
        m2 = _mean_over(lr[lr["every"] == 2], vmax, counts)
        t = paired_test(m2.reindex(m1.index), m1)
        last = lr[(lr["every"] == 2) & (lr["viewpoints"] == vmax)]
        b2 = _mean_over(b[b["every"] == 2], vmax, counts) if 2 in set(b["every"]) else None
        collapse = t["diff"] < 0 and t["p_less"] < ALPHA and t["mean_a"] <= 0.5 * t["mean_b"]
        v = "holds" if collapse else ("partly" if t["diff"] < 0 and t["p_less"] < ALPHA
                                      else "fails")
        metrics["decimation_leerecce_n2"] = round(t["mean_a"], 4)
        metrics["decimation_leerecce_n1"] = round(t["mean_b"], 4)
        val = (f"Lee and Recce n = 2: {t['mean_a']:.3f} vs n = 1: {t['mean_b']:.3f} (Wilcoxon "
               f"p = {t['p']:.3g}); {last['features'].mean():.1f} features on average at "
               f"viewpoint {vmax}" + (f"; new method at n = 2: {b2.mean():.3f}"
                                      if b2 is not None else ""))
        out.append(Claim(
            "ch9.decimation-leerecce", "Lee and Recce's system at n = 2 (60 cm steps) finds no "
            "feature and its map quality collapses", "9.5.3, figure 9.14",
            "no feature, very low quality", val,
            f"mean quality over viewpoints 1-{vmax} per run, paired Wilcoxon signed-rank; "
            "holds when significantly lower and at most half", v, simulated=simulated,
            notes="the circle test needs three closely-spaced viewpoints: first and last at "
                  "most 0.7 m apart (LeeRecceParams.max_baseline, docs/decisions.md); 60 cm "
                  "steps put them a median 1.13 m apart, 30 cm steps 0.59 m"))
    return out


def _mean_over(df, vmax: int, counts):
    d = df[(df["viewpoints"] <= vmax) & df["viewpoints"].isin(counts)]
    return d.groupby("run")["quality"].mean()


__all__ = ["Ch9Params", "ExploredSpace", "classify_features", "feature_counts", "decimate",
           "mirror_points", "mirror_images", "SpuriousTracker", "can_placement",
           "load_spurious", "load_cans", "PROPER_LOG_PRIOR",
           "scan_counts", "evaluate_run", "run_grid", "load_tables", "curve_stats",
           "window_means", "claims"]
