"""Chapter 7's comparison experiment (section 7.4, figure 7.5), measured over many runs.

The thesis compares its neural grid (7.3) with Lim and Cho's certainty grid and Lee and
Recce's feature-based map-maker on one run in the figure 7.4 room, in pictures only
(figure 7.5, after 10 and 30 time steps), and says Elfes and Moravec's grids "performed
poorly" on specular walls. Here every method of :data:`METHODS` (chapter 9's Bayesian
mapper too) is run over the same traces and each map, after every time step, is scored:

- Lee and Recce's map quality and the modern measures (:func:`thesis_lib.mapping.quality.assess`);
- the *coherence and collinearity* of the mapped wall segments (7.4: "greater coherence
  and collinearity of line segments that correspond to walls"), which the thesis never
  defines; our measures are :func:`coherence`, :func:`collinearity` and
  :func:`wall_alignment` (against the true walls);
- how much of the true specular and rough walls the map marks occupied
  (:func:`wall_coverage`), for the claim that the Elfes grid fails on specular walls and
  for "faster" (wall coverage over steps 1-30);
- which true walls a mapped line finds (:func:`sides_found`), for "has not detected the
  lines corresponding to the cardboard box".

Every method maps at the same poses (:func:`place_scans`): Lee and Recce's EKF localisation
(4.5.5) run over each trace, as chapter 9's stages use it; figure 7.5's three methods are
run again on the simulator's true poses beside it (``CompareParams.sensitivity``). The
first run's neural pattern is also replayed through the run's own moves with no input
(:func:`shift_replay`), to check that the shift after a move (7.3.6) loses nothing.

Each run is one pass: the neural network, the two certainty grids and Lee and Recce's
map-maker are incremental, so the map after step n is read from the same mapper that
then takes scan n + 1. Chapter 9's mapper has no incremental form and is rebuilt from the
first n scans at a subset of step counts (``rebuild_every``).

:func:`compare` runs a folder of traces (a process pool over runs) and writes tidy CSV
tables, the figure 7.5 maps of the first run, and a summary; :func:`claims` turns the
tables into the chapter's claims, each with a paired test over runs.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from thesis_lib import geometry, trace
from thesis_lib.errors import InputError
from thesis_lib.experiments.runs import run_tasks
from thesis_lib.experiments.stats import combined, paired_greater
from thesis_lib.experiments.tables import write_csv
from thesis_lib.jsonio import load_json, write_json
from thesis_lib.mapping import neural, registry
from thesis_lib.mapping.grid import OCCUPIED, Grid
from thesis_lib.mapping.mapfile import SonarMap, load_map
from thesis_lib.mapping.quality import assess, make_journeys
from thesis_lib.world import Environment, load_environment

METHODS = ("neural", "limcho", "elfes", "leerecce", "bayes")
FIGURE_7_5 = ("neural", "limcho", "leerecce")  # the three methods of figure 7.5
POSES = ("ekf", "best", "true")  # where the mappers place the scans (CompareParams.poses)
SHORT_NAMES = {"neural": "neural", "limcho": "Lim and Cho", "elfes": "Elfes",
               "leerecce": "Lee and Recce", "bayes": "ch. 9"}
NAMES = {"neural": "neural network (7.3)", "limcho": "Lim and Cho", "elfes": "Elfes / Moravec",
         "leerecce": "Lee and Recce", "bayes": "Bayesian features (ch. 9)"}
QUALITY_COLUMNS = ("run", "method", "steps", "quality", "chamfer_true_to_map",
                   "chamfer_map_to_true", "spurious_obstacle_cells", "occupied_precision",
                   "occupied_recall", "wall_coverage", "specular_wall_coverage",
                   "rough_wall_coverage",
                   "features", "wall_pieces", "coherence", "collinearity",
                   "orientation_error", "aligned_fraction")


@dataclass(frozen=True)
class CompareParams:
    """Settings of the comparison and of our wall measures (the thesis defines none)."""

    steps_every: int = 1  # score the incremental mappers after every k-th step: our choice
    rebuild_every: int = 5  # chapter 9's mapper is rebuilt every k steps (no incremental form)
    snapshots: tuple[int, ...] = (10, 30)  # maps kept for figure 7.5 (7.4)
    poses: str = "ekf"  # every mapper's poses: "ekf", Lee and Recce's localisation (4.5.5)
    #                     over the run, as chapter 9's stages; "best", the trace's pose, else
    #                     odometry (as `thesis map`); "true", the simulator's ground truth
    sensitivity: str | None = "true"  # the same comparison again on these poses, kept beside
    sensitivity_methods: tuple[str, ...] = ("neural", "limcho", "leerecce")  # figure 7.5's
    piece: float = 0.1  # m, mapped walls are cut into pieces this long: one grid cell (7.3.2)
    neighbourhood: float = 0.3  # m, pieces this close are neighbours: sigma_par, the
    #                             half-length of a line neuron's connection box (7.3.5)
    parallel: float = float(np.radians(10.0))  # rad, "parallel" within this: our choice
    collinear_offset: float = 0.05  # m, a neighbour this near a piece's line is on it: half a cell
    aligned_distance: float = 0.10  # m, a piece this near a true wall ... : our choice
    coverage_tolerance: float = 0.10  # m, a true wall point is covered by an occupied cell
    #                                    centre this near (the cell it is in, or a side neighbour)
    sample_step: float = 0.01  # m, spacing of the points sampled along the true walls
    side_angle: float = float(np.radians(15.0))  # rad, a mapped line finds a box side when
    #                                              parallel to it within this (7.4: "lines
    #                                              corresponding to the cardboard box") ...
    side_distance: float = 0.10  # m, ... and overlaps it, this near it: one cell
    replay_step: int = 40  # the step whose firing pattern the shift replay moves (issue 16)
    replay_chain: int = 10  # chained moves (then their inverses) of the replay
    methods: tuple[str, ...] = METHODS

    def __post_init__(self):
        if self.steps_every < 1 or self.rebuild_every < 1:
            raise InputError("must be at least 1", field="--steps-every/--rebuild-every")
        for name, value in (("--poses", self.poses), ("--sensitivity", self.sensitivity)):
            if value is not None and value not in POSES:
                raise InputError(f"expected one of {', '.join(POSES)}", field=name)
        bad = [m for m in (*self.methods, *self.sensitivity_methods) if m not in METHODS]
        if bad:
            raise InputError(f"unknown method {bad[0]!r} (one of {', '.join(METHODS)})",
                             field="--methods")


# ---- wall measures -------------------------------------------------------------------------
def wall_pieces(a, b, piece: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Cut walls ``a-b`` (``(K, 2)`` each, m) into equal pieces no longer than ``piece``.

    A grid method's one-cell segments stay whole; a feature method's long line becomes a
    row of collinear pieces, so every method is measured on the same scale.
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    n = np.maximum(1, np.ceil(np.hypot(*(b - a).T) / piece - 1e-9).astype(int))
    k = np.repeat(np.arange(len(a)), n)
    i = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    t0 = (i / n[k])[:, None]
    t1 = ((i + 1) / n[k])[:, None]
    d = b[k] - a[k]
    return a[k] + t0 * d, a[k] + t1 * d


def segment_orientation(a, b) -> np.ndarray:
    """Orientation of segments ``a-b`` (rad), in ``[0, pi)``."""
    d = np.asarray(b, float).reshape(-1, 2) - np.asarray(a, float).reshape(-1, 2)
    return np.arctan2(d[:, 1], d[:, 0]) % np.pi


def orientation_difference(t1, t2) -> np.ndarray:
    """Unsigned angle between line orientations (rad), in ``[0, pi/2]``."""
    d = np.abs(np.asarray(t1, float) - np.asarray(t2, float)) % np.pi
    return np.minimum(d, np.pi - d)


def _neighbour_pairs(mid: np.ndarray, radius: float) -> np.ndarray:
    """Unordered pairs ``(i, j)``, ``i < j``, of midpoints no farther apart than ``radius``."""
    if len(mid) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(mid).query_pairs(radius + 1e-9, output_type="ndarray")
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


def coherence(a, b, radius: float = 0.3) -> float:
    """Orientation coherence of wall segments: mean ``cos(2 dtheta)`` over neighbour pairs.

    ``dtheta`` is the angle between two segments whose midpoints lie within ``radius``
    (m) of each other: 1 when neighbours are parallel, 0 on average for random
    orientations, -1 when they cross at right angles. NaN with no neighbour pairs. Our
    measure of 7.4's "coherence" (the thesis gives none).
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    pairs = _neighbour_pairs(0.5 * (a + b), radius)
    if len(pairs) == 0:
        return float("nan")
    th = segment_orientation(a, b)
    return float(np.mean(np.cos(2.0 * (th[pairs[:, 0]] - th[pairs[:, 1]]))))


def collinearity(a, b, radius: float = 0.3, parallel: float = float(np.radians(10.0)),
                 offset: float = 0.05) -> float:
    """Fraction of neighbour pairs of wall segments that lie on one line.

    A pair (midpoints within ``radius``, m) is collinear when the two are parallel within
    ``parallel`` (rad) and each midpoint lies within ``offset`` (m) of the other's line.
    1 for pieces of one straight wall; NaN with no neighbour pairs. Our measure of 7.4's
    "collinearity".
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    mid = 0.5 * (a + b)
    pairs = _neighbour_pairs(mid, radius)
    if len(pairs) == 0:
        return float("nan")
    th = segment_orientation(a, b)
    i, j = pairs[:, 0], pairs[:, 1]
    d = mid[j] - mid[i]
    off_i = np.abs(-d[:, 0] * np.sin(th[i]) + d[:, 1] * np.cos(th[i]))
    off_j = np.abs(-d[:, 0] * np.sin(th[j]) + d[:, 1] * np.cos(th[j]))
    ok = ((orientation_difference(th[i], th[j]) <= parallel + 1e-9)
          & (np.maximum(off_i, off_j) <= offset + 1e-9))
    return float(ok.mean())


def wall_alignment(a, b, env: Environment, distance: float = 0.10,
                   parallel: float = float(np.radians(10.0))) -> tuple[float, float]:
    """How well wall segments follow the true walls: ``(orientation_error, aligned_fraction)``.

    Each segment is compared with the true wall nearest its midpoint: the
    length-weighted mean of the angle between them (rad), and the length-weighted
    fraction of segments within ``distance`` (m) of that wall and parallel to it within
    ``parallel`` (rad). NaN for no segments or a room without walls.
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or not env.walls:
        return float("nan"), float("nan")
    mid = 0.5 * (a + b)
    d = geometry.point_segment_distance(mid, env.wall_a, env.wall_b)
    k = np.argmin(d, axis=1)
    near = d[np.arange(len(mid)), k]
    err = orientation_difference(segment_orientation(a, b),
                                 segment_orientation(env.wall_a, env.wall_b)[k])
    w = np.hypot(*(b - a).T)
    if w.sum() <= 0:
        w = np.ones(len(a))
    ok = (near <= distance + 1e-9) & (err <= parallel + 1e-9)
    return float(np.average(err, weights=w)), float(np.average(ok, weights=w))


def true_wall_samples(env: Environment, step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` (m) along the true walls, and the index of each one's wall."""
    pts, idx = [np.zeros((0, 2))], [np.zeros(0, dtype=np.int64)]
    for k, w in enumerate(env.walls):
        n = max(2, int(np.ceil(w.length / step)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        pts.append(np.asarray(w.a) + s * (np.asarray(w.b) - np.asarray(w.a)))
        idx.append(np.full(n, k, dtype=np.int64))
    return np.vstack(pts), np.concatenate(idx)


def covered_points(grid: Grid | None, points, tolerance: float = 0.10) -> np.ndarray:
    """Which points (m) have an occupied cell of ``grid`` whose centre is within ``tolerance``."""
    p = np.asarray(points, float).reshape(-1, 2)
    if grid is None or not (grid.marks == OCCUPIED).any() or len(p) == 0:
        return np.zeros(len(p), dtype=bool)
    occ = grid.centres()[(grid.marks == OCCUPIED).ravel()]
    d, _ = cKDTree(occ).query(p, k=1, distance_upper_bound=tolerance + 1e-9)
    return np.isfinite(d)


def wall_coverage(grid: Grid | None, env: Environment, tolerance: float = 0.10,
                  step: float = 0.01) -> dict[str, float]:
    """Fraction of each true wall's length the map marks occupied, by wall id and surface.

    Returns ``{"walls": {id: fraction}, "all": f, "specular": f, "rough": f}`` (NaN for a
    surface the room lacks). A point of a true wall is covered when an occupied cell's
    centre lies within ``tolerance`` (m) of it.
    """
    pts, idx = true_wall_samples(env, step)
    hit = covered_points(grid, pts, tolerance)
    walls = {w.id: float(hit[idx == k].mean()) for k, w in enumerate(env.walls)}
    out: dict = {"walls": walls, "all": float(hit.mean()) if len(hit) else float("nan")}
    for surface in ("specular", "rough"):
        sel = np.isin(idx, [k for k, w in enumerate(env.walls) if w.surface == surface])
        out[surface] = float(hit[sel].mean()) if sel.any() else float("nan")
    return out


def sides_found(a, b, env: Environment, angle: float = float(np.radians(15.0)),
                distance: float = 0.10) -> dict[str, bool]:
    """Which true walls a mapped line finds, by wall id (7.4: "has not detected the lines").

    A true wall is found when some mapped wall segment ``a-b`` (``(K, 2)`` each, m) is
    parallel to it within ``angle`` (rad) and overlaps it: the segment's projection onto
    the wall's line shares a stretch of positive length with the wall, and the middle of
    that stretch of the segment lies within ``distance`` (m) of the wall's line. Point
    features and occupied cells never count.
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    out = {}
    for w in env.walls:
        wa, wb = np.asarray(w.a, float), np.asarray(w.b, float)
        length = float(np.hypot(*(wb - wa)))
        if len(a) == 0 or length <= 0:
            out[w.id] = False
            continue
        u = (wb - wa) / length
        nrm = np.array([-u[1], u[0]])
        ta, tb = (a - wa) @ u, (b - wa) @ u
        lo = np.maximum(np.minimum(ta, tb), 0.0)
        hi = np.minimum(np.maximum(ta, tb), length)
        span = tb - ta
        t_mid = 0.5 * (lo + hi)
        frac = np.divide(t_mid - ta, span, out=np.zeros_like(span), where=np.abs(span) > 1e-12)
        mid = a + frac[:, None] * (b - a)
        near = np.abs((mid - wa) @ nrm) <= distance + 1e-9
        par = orientation_difference(segment_orientation(a, b),
                                     segment_orientation(wa[None], wb[None])[0]) <= angle + 1e-9
        out[w.id] = bool(np.any(par & near & (hi - lo > 1e-9)))
    return out


def measure(sonar_map: SonarMap, env: Environment, journeys,
            params: CompareParams = CompareParams()) -> dict:
    """Every measure of one map: :func:`~thesis_lib.mapping.quality.assess`'s and ours.

    Returns a dict with the :data:`QUALITY_COLUMNS` measures (distances in m, angles in
    rad; ``None`` / NaN where a measure is undefined), ``walls``, the per-wall coverage,
    and ``found``, which walls a mapped line finds (:func:`sides_found`).
    """
    a = assess(sonar_map, env, journeys)
    wa, wb = sonar_map.wall_arrays()
    pa, pb = wall_pieces(wa, wb, params.piece)
    cov = wall_coverage(sonar_map.grid, env, params.coverage_tolerance, params.sample_step)
    err, aligned = wall_alignment(pa, pb, env, params.aligned_distance, params.parallel)
    found = sides_found(wa, wb, env, params.side_angle, params.side_distance)
    return {
        "quality": a["quality"], "chamfer_true_to_map": a["chamfer_true_to_map"],
        "chamfer_map_to_true": a["chamfer_map_to_true"],
        "spurious_obstacle_cells": a["spurious_obstacle_cells"],
        "occupied_precision": a["occupied_precision"], "occupied_recall": a["occupied_recall"],
        "wall_coverage": cov["all"], "specular_wall_coverage": cov["specular"],
        "rough_wall_coverage": cov["rough"],
        "features": len(sonar_map.features), "wall_pieces": len(pa),
        "coherence": coherence(pa, pb, params.neighbourhood),
        "collinearity": collinearity(pa, pb, params.neighbourhood, params.parallel,
                                     params.collinear_offset),
        "orientation_error": err, "aligned_fraction": aligned, "walls": cov["walls"],
        "found": found,
    }


# ---- the mappers, one pass per run ----------------------------------------------------------
def scored_steps(n: int, params: CompareParams = CompareParams(),
                 incremental: bool = True) -> list[int]:
    """The step counts (1..n) after which a method's map is scored.

    Every ``steps_every``-th step, the first and the last, and the snapshot steps; a
    method without an incremental form (chapter 9's) only where the step count is also a
    multiple of ``rebuild_every`` (or is the first, the last or a snapshot).
    """
    keep = {1, n} | {s for s in params.snapshots if 1 <= s <= n}
    every = {k for k in range(1, n + 1) if k % params.steps_every == 0}
    if incremental:
        return sorted(keep | every)
    return sorted(keep | {k for k in every if k % params.rebuild_every == 0})


def map_sequence(method: str, scans: list, steps: list[int], model=None):
    """Yield ``(n, SonarMap, seconds)`` for each n in ``steps`` (ascending): the method's
    map after the first n scans, and the mapping time spent so far (s).

    Incremental methods take each scan once and are read after the steps listed:
    ``seconds`` is the time of the first n updates plus this one map output (earlier
    outputs, made only for scoring, are not counted); chapter 9's mapper is rebuilt from
    the first n scans, ``seconds`` being that build's time.
    """
    want = set(steps)
    poses = np.array([np.asarray(sc.best_pose, float) for sc in scans]).reshape(-1, 3)
    mapper = registry.incremental(method, poses)
    if mapper is None:  # chapter 9's method: rebuilt from the first n scans
        for n in sorted(want):
            t0 = time.perf_counter()
            smap = registry.build_map(method, scans[:n], model)
            yield n, smap, time.perf_counter() - t0
        return
    spent = 0.0
    for k, sc in enumerate(scans, start=1):
        t0 = time.perf_counter()
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
        t1 = time.perf_counter()
        spent += t1 - t0
        if k in want:
            smap = mapper.to_map()
            yield k, smap, spent + time.perf_counter() - t1


def place_scans(scans: list, poses: str = "ekf") -> list:
    """The scans as the mappers see them, each with its ``pose`` set.

    ``"ekf"``: Lee and Recce's EKF localisation (4.5.5, :func:`thesis_lib.mapping.ekf.localise`)
    run over the scans' odometry and sonar, the poses chapter 9's stages use (``thesis
    localise``); ``"best"``: as stored (the trace's pose, else odometry); ``"true"``: the
    simulator's ground truth.
    """
    if poses == "best":
        return list(scans)
    if poses == "ekf":
        if not scans:
            return []
        from thesis_lib.mapping import ekf

        est = ekf.localise(scans).poses
        return [replace(sc, pose=np.asarray(x, float)) for sc, x in zip(scans, est, strict=True)]
    if poses != "true":
        raise ValueError(f"unknown poses {poses!r} (one of {', '.join(POSES)})")
    out = []
    for sc in scans:
        if sc.true_pose is None:
            raise InputError("--poses true needs true_pose in every scan", line=sc.line,
                             field="true_pose")
        out.append(replace(sc, pose=np.asarray(sc.true_pose, float)))
    return out


@dataclass
class RunResult:
    """Everything one run gives: table rows, and the snapshot maps (as map-file dicts)."""

    run: str
    source: str = "simulated"  # the trace header's source
    rows: list[dict] = field(default_factory=list)
    walls: list[dict] = field(default_factory=list)
    timing: list[dict] = field(default_factory=list)
    snapshots: dict[str, dict] = field(default_factory=dict)  # "method-NN" -> map JSON
    sensitivity: RunResult | None = None  # the same run on the sensitivity poses
    replay: dict | None = None  # the shift replay (:func:`shift_replay`), first run only


def retained_fraction(before, after, delta, params: neural.NeuralParams | None = None
                      ) -> float:
    """Fraction of the line neurons firing ``before`` a move that fire ``after`` it within
    one cell and one orientation channel of where the move ``delta`` takes them.

    ``before`` and ``after`` are ``(centres, orientations)`` in the robot frame (m, rad),
    as :meth:`~thesis_lib.mapping.neural.NeuralMapper.firing_line_neurons` gives;
    ``delta = [dx, dy, dtheta]`` is the move in the old robot frame. NaN if nothing fired.
    """
    p = params or neural.NeuralParams()
    (p0, t0), (p1, t1) = before, after
    if len(p0) == 0:
        return float("nan")
    if len(p1) == 0:
        return 0.0
    dx, dy, dth = (float(v) for v in delta)
    want = (np.asarray(p0, float) - [dx, dy]) @ geometry.rotation(dth)  # R(-dth) (p - d)
    want_t = (np.asarray(t0, float) - dth) % np.pi
    tree = cKDTree(np.asarray(p1, float))
    hits = tree.query_ball_point(want, p.resolution + 1e-9)
    channel = np.pi / p.orientations + 1e-9
    t1 = np.asarray(t1, float)
    ok = [bool(len(h)) and bool(np.any(orientation_difference(t1[h], t) <= channel))
          for h, t in zip(hits, want_t, strict=True)]
    return float(np.mean(ok))


def shift_replay(scans: list, params: CompareParams = CompareParams()) -> dict:
    """How well the neural network's pattern survives the run's own moves (7.3.6, issue 16).

    The network is run over the first ``replay_step`` scans; its firing pattern is then
    moved, with no new input, by each of the run's recorded moves in turn (each from the
    same pattern: ``single``), and by the ``replay_chain`` moves that follow that step
    chained (``chained``) and then their inverses, last first (``round_trip``): the moves
    the robot made next, so the pattern stays round the room the run was made in (cells
    leaving the grid's ``half_extent`` are dropped). Each value is the fraction of the
    firing line neurons that still fire within one cell and one channel of where the moves
    take them (:func:`retained_fraction`).
    """
    import copy

    n = len(scans)
    k0 = min(params.replay_step, n)
    poses = [np.asarray(sc.best_pose, float) for sc in scans]
    mapper = neural.NeuralMapper()
    mapper.run(scans[:k0])
    before = mapper.firing_line_neurons()
    moves = [neural.motion(a, b) for a, b in zip(poses, poses[1:], strict=False)]
    single = []
    for d in moves:
        m = copy.deepcopy(mapper)
        m.move(d)
        single.append(retained_fraction(before, m.firing_line_neurons(), d, mapper.params))
    chain = (moves[k0 - 1:] + moves[:k0 - 1])[:params.replay_chain]  # the moves that follow
    m = copy.deepcopy(mapper)
    start = m.pose.copy()
    for d in chain:
        m.move(d)
    chained = retained_fraction(before, m.firing_line_neurons(), neural.motion(start, m.pose),
                                mapper.params)
    path = [start]
    for d in chain:
        path.append(geometry.compose(path[-1], d))
    for a, b in zip(path[:0:-1], path[-2::-1], strict=True):
        m.move(neural.motion(a, b))
    round_trip = retained_fraction(before, m.firing_line_neurons(),
                                   neural.motion(start, m.pose), mapper.params)
    single_a = np.asarray(single, float)
    return {"pattern_step": k0, "firing": int(len(before[0])), "moves": len(moves),
            "single_mean": float(np.mean(single_a)) if len(single) else float("nan"),
            "single_min": float(np.min(single_a)) if len(single) else float("nan"),
            "chain": len(chain), "chained": chained, "round_trip": round_trip,
            "single": [round(float(v), 6) for v in single]}


def compare_run(run: str, scans: list, env: Environment, journeys=None,
                params: CompareParams = CompareParams(), model=None,
                keep_snapshots: bool = False, placed: bool = False) -> RunResult:
    """Score every method's maps over one run (pure: scans in, rows out).

    The scans are first placed at ``params.poses`` (:func:`place_scans`), unless ``placed``.
    """
    if journeys is None:
        journeys = make_journeys(env)
    if not placed:
        scans = place_scans(scans, params.poses)
    n = len(scans)
    out = RunResult(run)
    if n == 0:
        return out
    snaps = {s for s in params.snapshots if 1 <= s <= n}
    for method in params.methods:
        steps = scored_steps(n, params, incremental=method != "bayes")
        for k, smap, seconds in map_sequence(method, scans, steps, model):
            m = measure(smap, env, journeys, params)
            walls = m.pop("walls")
            found = m.pop("found")
            out.rows.append({"run": run, "method": method, "steps": k, **m})
            out.timing.append({"run": run, "method": method, "steps": k, "seconds": seconds})
            if k in snaps or k == n:
                for wid, f in walls.items():
                    surface = next(w.surface for w in env.walls if w.id == wid)
                    out.walls.append({"run": run, "method": method, "steps": k, "wall": wid,
                                      "surface": surface, "coverage": f,
                                      "line_found": int(found[wid])})
            if keep_snapshots and k in snaps:
                smap.extra = dict(smap.extra)
                smap.extra["ch7"] = {"run": run, "steps": k,
                                     "robot_pose": [round(float(v), 6)
                                                    for v in scans[k - 1].best_pose]}
                out.snapshots[f"{method}-{k:02d}"] = smap.to_json()
    return out


# ---- a folder of runs --------------------------------------------------------------------
def find_runs(runs_dir: str | Path) -> list[Path]:
    """The traces ``*.jsonl`` of a folder, in name order (an InputError if there are none)."""
    d = Path(runs_dir)
    if not d.is_dir():
        raise InputError("no such folder", path=d, field="--runs")
    found = sorted(d.glob("*.jsonl"))
    if not found:
        raise InputError("no traces (*.jsonl) in the folder", path=d, field="--runs")
    return found


_WORKER: dict = {}


def _init_worker(env_ref: str, params: CompareParams, model_path: str | None,
                 first: str) -> None:
    from thesis_lib.sonar.model import load_default_model

    env = load_environment(env_ref)
    _WORKER.update(env=env, journeys=make_journeys(env), params=params,
                   model=load_default_model(model_path) if "bayes" in params.methods else None,
                   first=first)


def _run_one(path: str) -> RunResult:
    w = _WORKER
    params: CompareParams = w["params"]
    tr = trace.read_trace(path)
    name = Path(path).stem
    first = path == w["first"]
    scans = place_scans(tr.scans, params.poses)
    res = compare_run(name, scans, w["env"], w["journeys"], params, w["model"],
                      keep_snapshots=first, placed=True)
    res.source = str(tr.header.get("source", "unknown"))
    alt_methods = tuple(m for m in params.sensitivity_methods if m in params.methods)
    if params.sensitivity is not None and alt_methods:
        alt = replace(params, poses=params.sensitivity, methods=alt_methods)
        res.sensitivity = compare_run(name, tr.scans, w["env"], w["journeys"], alt, w["model"])
    if first and "neural" in params.methods:
        res.replay = {"run": name, **shift_replay(scans, params)}
    return res


def compare(runs_dir: str | Path, env_ref: str, out_dir: str | Path,
            params: CompareParams = CompareParams(), *, model_path: str | None = None,
            jobs: int = 2, progress: bool = False, timing: bool = False) -> dict:
    """Run the comparison over every trace in ``runs_dir`` and write ``out_dir``.

    Writes ``quality.csv`` (one row per run, method and scored step), ``walls.csv``
    (coverage of each true wall at the snapshot and last steps), ``maps/`` (the first
    run's maps at the snapshot steps, for figure 7.5) and ``summary.json``; with
    ``timing``, also ``timing.csv`` (mapping seconds per run, method and step: the one
    file that differs between identical runs, so it is not written by default). Runs are
    shared among ``jobs`` processes; results are written in run order, so the same
    inputs give the same bytes. Returns the summary, with the wall-clock ``seconds``.
    """
    paths_ = [str(p) for p in find_runs(runs_dir)]
    env = load_environment(env_ref)  # fail early on a bad room
    for p in paths_:
        trace.read_trace(p)  # and on a bad trace, before any worker starts
    out = Path(out_dir)
    first = paths_[0]
    t0 = time.perf_counter()
    results = run_tasks(_run_one, paths_, jobs=jobs, init=_init_worker,
                        initargs=(env_ref, params, model_path, first),
                        desc=f"ch7 compare ({env.name})", unit="run", progress=progress)
    elapsed = time.perf_counter() - t0
    return write_results(out, results, env, params, elapsed, model_path, timing)


def write_results(out: Path, results: list[RunResult], env: Environment,
                  params: CompareParams, elapsed: float, model_path: str | None,
                  timing: bool = False) -> dict:
    """Write the tables, the snapshot maps and ``summary.json``; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [r for res in results for r in res.rows]
    write_csv(out / "quality.csv", rows, QUALITY_COLUMNS)
    wall_cols = ("run", "method", "steps", "wall", "surface", "coverage", "line_found")
    write_csv(out / "walls.csv", [r for res in results for r in res.walls], wall_cols)
    sens = [r.sensitivity for r in results if r.sensitivity is not None]
    if params.sensitivity is not None and sens:
        write_csv(out / "sensitivity" / "quality.csv", [r for s in sens for r in s.rows],
                  QUALITY_COLUMNS)
        write_csv(out / "sensitivity" / "walls.csv", [r for s in sens for r in s.walls],
                  wall_cols)
    replay = next((r.replay for r in results if r.replay is not None), None)
    if timing:
        write_csv(out / "timing.csv", [r for res in results for r in res.timing],
                  ("run", "method", "steps", "seconds"))
    maps = {}
    for res in results:
        for key, obj in sorted(res.snapshots.items()):
            rel = f"maps/{res.run}/{key}.json"
            write_json(out / rel, obj, indent=None)
            maps[key] = rel
    steps = {m: max((r["steps"] for r in rows if r["method"] == m), default=0)
             for m in params.methods}
    summary = {"experiment": "ch7-compare", "environment": env.name,
               "runs": [res.run for res in results], "methods": list(params.methods),
               "simulated": bool(results) and all(r.source == "simulated" for r in results),
               "steps": steps, "snapshot_run": results[0].run if results else None,
               "snapshots": maps, "params": _params_json(params),
               "poses": params.poses,
               "sensitivity": ({"poses": params.sensitivity,
                                "methods": list(params.sensitivity_methods),
                                "quality": "sensitivity/quality.csv",
                                "walls": "sensitivity/walls.csv"} if sens else None),
               "replay": replay, "model": model_path}
    write_json(out / "summary.json", summary)
    return {**summary, "seconds": round(elapsed, 3), "rows": len(rows)}


def _params_json(params: CompareParams) -> dict:
    d = asdict(params)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


# ---- reading the results back, and the claims -----------------------------------------------
@dataclass
class Results:
    """The comparison's output folder, loaded: tables as DataFrames, maps as SonarMaps."""

    summary: dict
    quality: object  # pandas.DataFrame
    walls: object
    timing: object  # None unless the comparison ran with timing
    maps: dict[tuple[str, int], SonarMap]
    sensitivity_quality: object = None  # the same tables on the sensitivity poses, or None
    sensitivity_walls: object = None

    @property
    def params(self) -> dict:
        """The comparison's :class:`CompareParams` as written in ``summary.json`` (the
        defaults for what a summary lacks)."""
        return {**_params_json(CompareParams()), **self.summary.get("params", {})}

    @property
    def snapshot_steps(self) -> list[int]:
        return sorted({k for (_, k) in self.maps})

    @property
    def environment(self) -> Environment:
        return load_environment(self.summary["environment"])


def load_results(data_dir: str | Path) -> Results:
    """Read what :func:`compare` wrote in ``data_dir``."""
    import pandas as pd

    d = Path(data_dir)
    summary = load_json(d / "summary.json")
    maps = {}
    for key, rel in summary.get("snapshots", {}).items():
        method, steps = key.rsplit("-", 1)
        maps[(method, int(steps))] = load_map(d / rel)
    timing = pd.read_csv(d / "timing.csv") if (d / "timing.csv").exists() else None
    sens = summary.get("sensitivity") or {}
    sq = pd.read_csv(d / sens["quality"]) if sens else None
    sw = pd.read_csv(d / sens["walls"]) if sens else None
    return Results(summary, pd.read_csv(d / "quality.csv"), pd.read_csv(d / "walls.csv"),
                   timing, maps, sq, sw)


def at_step(df, steps: int, column: str):
    """``column`` at ``steps`` as a runs x methods table (pandas)."""
    sel = df[df["steps"] == steps]
    return sel.pivot(index="run", columns="method", values=column)


def early_mean(df, column: str, upto: int):
    """Mean of ``column`` over the steps 1..``upto`` each method was scored at, per run."""
    sel = df[df["steps"] <= upto]
    return sel.groupby(["run", "method"])[column].mean().unstack("method")


def claims(res: Results, alpha: float = 0.05, complete: float = 0.5) -> list:
    """The chapter's claims (7.4, 7.5) checked against the tables, one paired test each.

    Compared after the early and late snapshot steps (figure 7.5: 10 and 30) and over
    runs; every verdict comes from the numbers: a test at level ``alpha``, and
    ``complete``, the wall coverage we take for a "fairly complete" map.
    """
    from thesis_lib.claims import Claim

    q = res.quality
    early, late = res.snapshot_steps[0], res.snapshot_steps[-1]
    sim = bool(res.summary.get("simulated", True))
    p = res.params

    def cm(metres):
        return f"{100 * metres:.0f} cm"

    def deg(rad):
        return f"{np.degrees(rad):.0f} deg"

    def col(step, name):
        return at_step(q, step, name)

    last = int(q["steps"].max())

    coh, colin = col(late, "coherence"), col(late, "collinearity")
    t_coh = paired_greater(coh["neural"], coh["limcho"], alpha)
    t_col = paired_greater(colin["neural"], colin["limcho"], alpha)
    pieces = col(late, "wall_pieces")
    out = [Claim(
        "ch7.coherence",
        "The neural map's wall segments are more coherent and collinear than Lim and Cho's",
        "7.4, 7.5, figure 7.5", "shown in pictures (figure 7.5, 30 steps)",
        f"coherence {t_coh.text()}; collinearity {t_col.text()}; wall pieces "
        f"{pieces['neural'].mean():.1f} vs {pieces['limcho'].mean():.1f}",
        f"paired one-sided Wilcoxon over runs at {late} steps, neural > Lim and Cho, "
        f"alpha {alpha}; runs with fewer than 2 neighbouring pieces dropped",
        combined([t_coh.holds, t_col.holds]), simulated=sim, headline=True,
        notes=f"coherence: mean cos(2 dtheta) of {cm(p['piece'])} wall pieces within "
              f"{p['neighbourhood']:g} m of each other; collinearity: the fraction of those "
              f"pairs parallel within {deg(p['parallel'])} and within "
              f"{cm(p['collinear_offset'])} of each other's line (our measures). Measured on "
              "the walls each map has: see ch7.complete-maps for how much of the room that is")]
    cov = {k: col(k, "wall_coverage") for k in (early, late)}
    grow = [paired_greater(cov[late][m], cov[early][m], alpha) for m in FIGURE_7_5]
    full = [float(cov[late][m].mean()) >= complete for m in FIGURE_7_5]
    out.append(Claim(
        "ch7.complete-maps",
        f"By {early} time steps all three systems have a partial map, by {late} a fairly "
        "complete one", "7.4, figure 7.5", "partial at 10, fairly complete at 30 (pictures)",
        "; ".join(f"{NAMES[m]} {cov[early][m].mean():.2f} -> {cov[late][m].mean():.2f}"
                  for m in FIGURE_7_5) + " of the true walls' length marked occupied",
        f"wall coverage at {late} steps at least {complete} ('fairly complete': our "
        f"threshold) and greater than at {early} (paired one-sided Wilcoxon), per method",
        combined([g.holds and f for g, f in zip(grow, full, strict=True)]), simulated=sim,
        headline=True,
        notes="; ".join(f"{m}: p = {g.p:.3g}" for m, g in zip(FIGURE_7_5, grow, strict=True))
        + f"; after {last} steps: " + ", ".join(
            f"{m} {at_step(q, last, 'wall_coverage')[m].mean():.2f}" for m in FIGURE_7_5)))
    spur = col(late, "spurious_obstacle_cells")
    t_sp = paired_greater(spur["limcho"], spur["neural"], alpha)
    out.append(Claim(
        "ch7.fictitious-obstacles",
        "Lim and Cho's map has line segments in the middle of free space that the neural "
        "map does not", "7.4, figure 7.5", "shown in pictures (figure 7.5)",
        f"spurious obstacle cells: Lim and Cho {t_sp.mean_x:.1f}, neural {t_sp.mean_y:.1f} "
        f"(p = {t_sp.p:.3g}, {t_sp.n} runs)",
        f"occupied cells the ideal map marks free, at {late} steps; paired one-sided "
        "Wilcoxon, Lim and Cho > neural", combined([t_sp.holds]), simulated=sim))
    upto = late
    ec = early_mean(q, "wall_coverage", upto)
    eq = early_mean(q, "quality", upto)
    t_n = paired_greater(ec["neural"], ec["leerecce"], alpha)
    t_l = paired_greater(ec["limcho"], ec["leerecce"], alpha)
    q_n = paired_greater(eq["neural"], eq["leerecce"], alpha)
    q_l = paired_greater(eq["limcho"], eq["leerecce"], alpha)
    out.append(Claim(
        "ch7.grids-faster",
        "Both grid methods (neural, Lim and Cho) build a map faster than the feature-based "
        "method of Lee and Recce", "7.4, 7.5, figure 7.5",
        "feature method 'slightly slower' (pictures)",
        f"mean wall coverage over steps 1-{upto}: neural {t_n.mean_x:.3f}, Lim and Cho "
        f"{t_l.mean_x:.3f}, Lee and Recce {t_n.mean_y:.3f} (p = {t_n.p:.3g}, {t_l.p:.3g}); "
        f"beside it, mean map quality: neural {q_n.mean_x:.3f}, Lim and Cho "
        f"{q_l.mean_x:.3f}, Lee and Recce {q_n.mean_y:.3f} (p = {q_n.p:.3g}, {q_l.p:.3g})",
        f"paired one-sided Wilcoxon over runs of each grid's wall coverage (occupied "
        f"recall of the true walls) > Lee and Recce's, mean over steps 1-{upto}, alpha "
        f"{alpha}", combined([t_n.holds, t_l.holds]), simulated=sim,
        notes="'faster' read as accumulating a map in fewer time steps (7.4: 'slightly "
              "slower ... at accumulating a map'), not as computing time; scored on the walls "
              "marked, as figure 7.5 shows them. Journey quality (4.5.6) needs free cells, "
              "which free-space neurons mark only after several beam passes while Lee and "
              "Recce marks a whole beam sector at once; it is reported beside, not tested"))
    err = col(late, "chamfer_map_to_true")
    t_en = paired_greater(err["neural"], err["leerecce"], alpha)
    t_el = paired_greater(err["limcho"], err["leerecce"], alpha)
    sens_note = ""
    sq = res.sensitivity_quality
    if sq is not None and len(sq):
        se = at_step(sq, late, "chamfer_map_to_true")
        poses = res.summary.get("sensitivity", {}).get("poses", "true")
        sens_note = ("; on the " + poses + " poses (sensitivity run): " + ", ".join(
            f"{SHORT_NAMES[m]} {se[m].mean() * 100:.1f} cm" for m in FIGURE_7_5
            if m in se.columns))
    shared = res.summary.get("poses", "best")
    out.append(Claim(
        "ch7.feature-accurate",
        "The feature-based method is the most accurate at placing the walls",
        "7.4", "most accurate (pictures)",
        f"wall-position error (mean distance of mapped walls to the true walls) at {late} "
        f"steps on the shared {shared} poses: Lee and Recce {t_en.mean_y * 100:.1f} cm, "
        f"neural {t_en.mean_x * 100:.1f} cm ({t_en.n} runs), Lim and Cho "
        f"{t_el.mean_x * 100:.1f} cm (p = {t_en.p:.3g}, {t_el.p:.3g})",
        "paired one-sided Wilcoxon over runs of each grid's error > Lee and Recce's "
        "(chamfer map to true), every mapper on the same poses",
        combined([t_en.holds, t_el.holds]), simulated=sim,
        notes="runs where a map has no walls are dropped from its comparison" + sens_note))
    w = res.walls
    box = [wid for wid in w["wall"].unique() if str(wid).startswith("box")]
    if box and "line_found" in w.columns:
        sel = w[(w["steps"] == late) & w["wall"].isin(box) & (w["method"] == "leerecce")]
        found = sel.groupby("run")["line_found"].sum()
        none = int((found == 0).sum())
        cov = sel.groupby("run")["coverage"].mean()
        out.append(Claim(
            "ch7.feature-misses-box",
            "Even by 30 steps the feature-based method has not detected the cardboard box",
            "7.4, figure 7.5", "not detected at 30 steps (one run)",
            f"box sides found by a Lee and Recce line at {late} steps: mean "
            f"{found.mean():.2f} of {len(box)}; no side found in {none} of {len(found)} runs "
            f"(box outline within {cm(p['coverage_tolerance'])} of an occupied cell: mean "
            f"{cov.mean():.2f}, point features included)",
            f"a box side is found by a line feature parallel to it within "
            f"{deg(p['side_angle'])} that overlaps it (within {cm(p['side_distance'])} of it); "
            "holds if most runs find no side",
            combined([none > len(found) / 2]), simulated=sim))
    spec, rough = col(last, "specular_wall_coverage"), col(last, "rough_wall_coverage")
    t_e = paired_greater(spec["limcho"], spec["elfes"], alpha)
    t_r = paired_greater(rough["elfes"], spec["elfes"], alpha)
    out.append(Claim(
        "ch7.elfes-specular",
        "Elfes and Moravec's certainty grid performs poorly on specular walls",
        "7.4", "performed poorly (no numbers)",
        f"specular wall coverage after {last} steps: Elfes {t_e.mean_y:.2f}, Lim and Cho "
        f"{t_e.mean_x:.2f} (p = {t_e.p:.3g}); Elfes rough walls {t_r.mean_x:.2f} "
        f"(p = {t_r.p:.3g})",
        "paired one-sided Wilcoxon over runs: Lim and Cho > Elfes on specular walls, and "
        "Elfes's rough > its specular coverage", combined([t_e.holds, t_r.holds]),
        simulated=sim))
    return out


def summary_table(res: Results, steps: int | None = None):
    """Mean and standard error over runs of every measure per method at ``steps``
    (default the last), as a DataFrame indexed by method."""
    import pandas as pd

    q = res.quality
    steps = int(q["steps"].max()) if steps is None else steps
    sel = q[q["steps"] == steps]
    cols = [c for c in QUALITY_COLUMNS if c not in ("run", "method", "steps")]
    g = sel.groupby("method")[cols]
    mean, sem = g.mean(), g.sem()
    order = [m for m in METHODS if m in mean.index]
    out = pd.concat({"mean": mean.loc[order], "sem": sem.loc[order]}, axis=1)
    return out.swaplevel(axis=1).sort_index(axis=1, level=0, sort_remaining=False)


SENSITIVITY_COLUMNS = ("wall_coverage", "chamfer_map_to_true", "coherence", "collinearity",
                       "spurious_obstacle_cells", "quality")


def sensitivity_table(res: Results, steps: int | None = None, columns=SENSITIVITY_COLUMNS):
    """Mean over runs of the main measures at ``steps`` (default the last snapshot) on the
    shared poses and on the sensitivity run's, indexed by (method, poses). None without a
    sensitivity run."""
    import pandas as pd

    if res.sensitivity_quality is None:
        return None
    steps = res.snapshot_steps[-1] if steps is None else steps
    main_poses = res.summary.get("poses", "best")
    alt_poses = (res.summary.get("sensitivity") or {}).get("poses", "true")
    parts = {}
    for poses, q in ((main_poses, res.quality), (alt_poses, res.sensitivity_quality)):
        sel = q[(q["steps"] == steps) & q["method"].isin(res.sensitivity_quality["method"])]
        parts[poses] = sel.groupby("method")[list(columns)].mean()
    out = pd.concat(parts, names=["poses", "method"]).swaplevel().sort_index()
    order = [m for m in METHODS if m in out.index.get_level_values(0)]
    return out.loc[order]


def replay_table(res: Results):
    """The shift replay of the first run (:func:`shift_replay`) as a one-row DataFrame, or
    None if the comparison did not run the neural network."""
    import pandas as pd

    r = res.summary.get("replay")
    if not r:
        return None
    keep = ("run", "pattern_step", "firing", "moves", "single_mean", "single_min", "chain",
            "chained", "round_trip")
    return pd.DataFrame([{k: r[k] for k in keep}])


__all__ = ["METHODS", "FIGURE_7_5", "POSES", "NAMES", "SHORT_NAMES", "QUALITY_COLUMNS",
           "CompareParams", "wall_pieces", "segment_orientation", "orientation_difference",
           "coherence", "collinearity", "wall_alignment", "true_wall_samples",
           "covered_points", "wall_coverage", "sides_found", "measure",
           "scored_steps", "map_sequence", "place_scans", "RunResult", "retained_fraction",
           "shift_replay", "compare_run", "find_runs", "compare", "write_csv",
           "write_results", "Results", "load_results", "at_step", "early_mean",
           "claims", "summary_table", "SENSITIVITY_COLUMNS",
           "sensitivity_table", "replay_table"]
