"""The map quality metric of Lee and Recce (section 4.5.6), and the measures used today.

Lee and Recce's quality is the fraction of a set of *test journeys* a robot would
complete if it planned its trajectories on its own map:

- a 300 mm square grid is overlaid on the room: the room's bounding box is tiled in
  300 mm squares from its lower-left corner, and the journey points are the squares'
  centres whose 10 cm cell is free on the ideal map (:meth:`Environment.ideal_grid`);
- every unordered pair of journey points joined by a path through the ideal map's free
  cells is a test journey;
- a journey succeeds when a path planned on the robot's map (through its free cells, by
  the distance transform of :mod:`~thesis_lib.mapping.planning`) exists and never enters
  a cell that the ideal map marks occupied, dangerous or unknown.

One distance transform per source point serves all its journeys. The robot's grid is
resampled onto the ideal map's cells (looked up at the ideal cells' centres; cells off the
robot's grid are unknown), so a mapper needs no knowledge of the room.

The modern measures (:func:`assess`) are Chamfer distances between the true features and
the mapped ones, occupied-cell precision and recall, and spurious obstacle cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.grid import FREE, OCCUPIED, UNKNOWN, Grid
from thesis_lib.mapping.planning import CellGraph, any_on_path, distance_transform
from thesis_lib.world import Environment


@dataclass(frozen=True)
class QualityParams:
    """Constants of the metric."""

    journey_spacing: float = 0.3  # m, the 300 mm journey grid (4.5.6)
    connectivity: int = 8  # planner neighbourhood (our choice; 4.5.4 does not say)
    chamfer_step: float = 0.01  # m, spacing of the points sampled along features


@dataclass
class JourneySet:
    """The test journeys of one room, computed once from its ideal map."""

    ideal: Grid
    points: np.ndarray  # (P, 2) journey points (m)
    cells: np.ndarray  # (P,) flat ideal-grid cell index of each point
    pairs: np.ndarray  # (J, 2) indices into points, i < j: the test journeys
    bad: np.ndarray  # ideal grid shape, bool: occupied, dangerous or unknown


def journey_points(env: Environment, ideal: Grid, spacing: float) -> np.ndarray:
    """Centres of the 300 mm squares tiling the room's box whose cell is free (m).

    Parameters
    ----------
    env : Environment
    ideal : Grid
        The room's ideal map (:meth:`Environment.ideal_grid`).
    spacing : float
        Side of the squares (m).

    Returns
    -------
    ndarray, shape (P, 2)
        Points (m, room frame).
    """
    lo, hi = env.bounds()
    nx, ny = np.floor((hi - lo) / spacing + 1e-9).astype(int)
    xs = lo[0] + spacing * (np.arange(max(nx, 1)) + 0.5)
    ys = lo[1] + spacing * (np.arange(max(ny, 1)) + 0.5)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    i, j, ok = ideal.cell_of(pts)
    keep = ok.copy()
    keep[ok] = ideal.marks[i[ok], j[ok]] == FREE
    return pts[keep]


def make_journeys(env: Environment, params: QualityParams = QualityParams()) -> JourneySet:
    """The ideal map, journey points and test journeys of a room (4.5.6).

    Parameters
    ----------
    env : Environment
    params : QualityParams
        ``journey_spacing`` (m) and ``connectivity``.

    Returns
    -------
    JourneySet
    """
    ideal = env.ideal_grid()
    pts = journey_points(env, ideal, params.journey_spacing)
    i, j, _ = ideal.cell_of(pts)
    cells = i * ideal.shape[1] + j
    free = ideal.marks == FREE
    graph = CellGraph(free, params.connectivity)
    nodes = graph.node_of[cells]
    dist, _ = distance_transform(graph, nodes)
    reach = np.isfinite(dist[:, nodes]) if len(nodes) else np.zeros((0, 0), bool)
    a, b = np.nonzero(np.triu(reach, k=1))
    return JourneySet(ideal, pts, cells, np.column_stack([a, b]).astype(np.int64),
                      ideal.marks != FREE)


def resample(grid: Grid | None, onto: Grid) -> np.ndarray:
    """The marks of ``grid`` at the cell centres of ``onto`` (unknown off ``grid``).

    Parameters
    ----------
    grid : Grid or None
        The robot's map (room frame).
    onto : Grid
        The grid to sample on.

    Returns
    -------
    ndarray of uint8, shape ``onto.shape``
    """
    out = np.full(onto.shape, UNKNOWN, dtype=np.uint8)
    if grid is None or grid.marks.size == 0:
        return out
    i, j, ok = grid.cell_of(onto.centres())
    flat = out.ravel()
    flat[ok] = grid.marks[i[ok], j[ok]]
    return flat.reshape(onto.shape)


def map_quality(grid: Grid | None, journeys: JourneySet,
                params: QualityParams = QualityParams()) -> tuple[float, int, int]:
    """Lee and Recce's map quality of a robot's free-space map (section 4.5.6).

    Returns ``(quality, journeys, succeeded)``; the quality of a room with no test
    journeys is 0. The planned path of a journey from point i to point j (i < j) follows
    the distance transform from i back down from j.

    Parameters
    ----------
    grid : Grid or None
        The robot's free-space map (room frame).
    journeys : JourneySet
        From :func:`make_journeys`.
    params : QualityParams
        ``connectivity`` of the planner.

    Returns
    -------
    quality : float
        Fraction of journeys that succeed, in [0, 1].
    journeys : int
    succeeded : int
    """
    n = len(journeys.pairs)
    if n == 0:
        return 0.0, 0, 0
    marks = resample(grid, journeys.ideal)
    graph = CellGraph(marks == FREE, params.connectivity)
    node = graph.node_of[journeys.cells]
    ok = np.zeros(n, dtype=bool)
    usable = node[journeys.pairs[:, 0]] >= 0
    usable &= node[journeys.pairs[:, 1]] >= 0
    if usable.any():
        pairs = journeys.pairs[usable]
        srcs, inv = np.unique(pairs[:, 0], return_inverse=True)
        dist, parent = distance_transform(graph, node[srcs])
        bad_node = journeys.bad.ravel()[graph.nodes]
        enters_bad = any_on_path(parent, bad_node)
        tgt = node[pairs[:, 1]]
        ok[usable] = np.isfinite(dist[inv, tgt]) & ~enters_bad[inv, tgt]
    k = int(ok.sum())
    return k / n, n, k


# ---- the modern measures ------------------------------------------------------------------
def sample_true_features(env: Environment, step: float = 0.01) -> np.ndarray:
    """Points (m) every ``step`` along the true walls, cylinder surfaces and listed edges.

    Parameters
    ----------
    env : Environment
    step : float
        Spacing (m).

    Returns
    -------
    ndarray, shape (N, 2)
        Points (m, room frame); cylinder centres included.
    """
    return np.vstack([np.zeros((0, 2))] + env._feature_samples(step))


def sample_map_features(walls_a: np.ndarray, walls_b: np.ndarray, edges: np.ndarray,
                        step: float = 0.01) -> np.ndarray:
    """Points (m) every ``step`` along mapped walls, and the mapped edge points.

    Parameters
    ----------
    walls_a, walls_b : array_like, shape (K, 2)
        Endpoints of the mapped walls (m, room frame).
    edges : array_like, shape (E, 2)
        Mapped edge points (m).
    step : float
        Spacing (m).

    Returns
    -------
    ndarray, shape (N, 2)
    """
    out = [np.zeros((0, 2)), np.asarray(edges, float).reshape(-1, 2)]
    for a, b in zip(walls_a, walls_b, strict=True):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        out.append(a + s * (b - a))
    return np.vstack(out)


def distance_to_map_features(points, walls_a, walls_b, edges) -> np.ndarray:
    """Distance (m) from each point to the nearest mapped wall segment or edge point.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Points (m, room frame).
    walls_a, walls_b : array_like, shape (K, 2)
        Endpoints of the mapped walls (m, room frame).
    edges : ndarray, shape (E, 2)
        Mapped edge points (m).

    Returns
    -------
    ndarray, shape (N,)
        ``inf`` for a map with no features.
    """
    p = np.asarray(points, float).reshape(-1, 2)
    best = np.full(len(p), np.inf)
    if len(walls_a):
        best = np.minimum(best, geometry.point_segment_distance(p, walls_a, walls_b)
                          .min(axis=1))
    if len(edges):
        d = np.hypot(p[:, None, 0] - edges[None, :, 0], p[:, None, 1] - edges[None, :, 1])
        best = np.minimum(best, d.min(axis=1))
    return best


def chamfer(env: Environment, walls_a, walls_b, edges,
            step: float = 0.01) -> tuple[float | None, float | None]:
    """Mean distances (m) true -> map and map -> true, ``None`` for a map with no features.

    true -> map: the mean, over points sampled every ``step`` along the true walls and
    cylinder surfaces (and the listed edges), of the distance to the nearest mapped wall
    segment or edge point. map -> true: the mean, over points sampled every ``step``
    along the mapped walls (and the mapped edge points), of the distance to the nearest
    true wall, cylinder surface or listed edge. Long features weigh in proportion to
    their length.

    Parameters
    ----------
    env : Environment
    walls_a, walls_b : array_like, shape (K, 2)
        Endpoints of the mapped walls (m, room frame).
    edges : array_like, shape (E, 2)
        Mapped edge points (m, room frame).
    step : float
        Sampling spacing (m).

    Returns
    -------
    true_to_map, map_to_true : float or None
    """
    walls_a = np.asarray(walls_a, float).reshape(-1, 2)
    walls_b = np.asarray(walls_b, float).reshape(-1, 2)
    edges = np.asarray(edges, float).reshape(-1, 2)
    if len(walls_a) == 0 and len(edges) == 0:
        return None, None
    true_pts = sample_true_features(env, step)
    t2m = float(distance_to_map_features(true_pts, walls_a, walls_b, edges).mean())
    map_pts = sample_map_features(walls_a, walls_b, edges, step)
    m2t = float(env.distance_to_features(map_pts).mean())
    return t2m, m2t


def wall_accuracy(env: Environment, walls_a, walls_b, tolerance: float = 0.05,
                  step: float = 0.01) -> tuple[float, float | None]:
    """How much of the true walls is mapped, and how much of the mapped walls is true.

    Returns ``(true_within, mapped_within)``: the fraction of the true walls' length (points
    every ``step`` m along each wall of ``env``) that lies within ``tolerance`` m of a mapped
    wall segment, and the fraction of the mapped walls' length that lies within
    ``tolerance`` m of a true wall (``None`` for a map with no walls). Cylinders, edges and
    mapped edge points take no part: this measures walls only, independently of the
    journeys (our measure; 5 cm by default).

    Parameters
    ----------
    env : Environment
    walls_a, walls_b : array_like, shape (K, 2)
        Endpoints of the mapped walls (m, room frame).
    tolerance : float
        Distance counted as on a wall (m).
    step : float
        Sampling spacing (m).

    Returns
    -------
    true_within : float
    mapped_within : float or None

    Raises
    ------
    ValueError
        If ``env`` has no walls.
    """
    walls_a = np.asarray(walls_a, float).reshape(-1, 2)
    walls_b = np.asarray(walls_b, float).reshape(-1, 2)
    true_pts = sample_map_features(env.wall_a, env.wall_b, np.zeros((0, 2)), step)
    if len(true_pts) == 0:
        raise ValueError("wall_accuracy: the environment has no walls")
    if len(walls_a) == 0:
        return 0.0, None
    no_edges = np.zeros((0, 2))
    d_true = distance_to_map_features(true_pts, walls_a, walls_b, no_edges)
    map_pts = sample_map_features(walls_a, walls_b, no_edges, step)
    d_map = distance_to_map_features(map_pts, env.wall_a, env.wall_b, no_edges)
    return float(np.mean(d_true <= tolerance)), float(np.mean(d_map <= tolerance))


def occupancy_scores(marks: np.ndarray, ideal: Grid) -> tuple[float | None, float, int]:
    """Occupied-cell precision, recall, and spurious obstacle cells against the ideal map.

    ``marks`` is the robot's map resampled onto ``ideal``. Precision is the fraction of
    the robot's occupied cells that are occupied on the ideal map (``None`` when the robot
    marks none); recall the fraction of the ideal map's occupied cells the robot marks
    occupied; spurious obstacle cells are robot-occupied cells that the ideal map marks
    free (true open space away from every feature).

    Parameters
    ----------
    marks : ndarray of uint8, shape ``ideal.shape``
        The robot's marks (:func:`resample`).
    ideal : Grid
        The ideal map.

    Returns
    -------
    precision : float or None
    recall : float
    spurious : int
    """
    mine = marks == OCCUPIED
    true = ideal.marks == OCCUPIED
    both = int((mine & true).sum())
    precision = both / int(mine.sum()) if mine.any() else None
    recall = both / int(true.sum()) if true.any() else 0.0
    spurious = int((mine & (ideal.marks == FREE)).sum())
    return precision, recall, spurious


def assess(sonar_map, env: Environment, journeys: JourneySet | None = None,
           params: QualityParams = QualityParams()) -> dict:
    """Every measure of a :class:`~thesis_lib.mapping.mapfile.SonarMap` against ``env``.

    Returns the dict ``thesis quality --json`` prints (cli.md): quality, journeys,
    succeeded, chamfer_true_to_map, chamfer_map_to_true (m, ``None`` with no features),
    occupied_precision (``None`` with no occupied cells), occupied_recall,
    spurious_obstacle_cells.

    Parameters
    ----------
    sonar_map : SonarMap
        The map (room frame).
    env : Environment
    journeys : JourneySet, optional
        Computed from ``env`` when not given.
    params : QualityParams

    Returns
    -------
    dict
    """
    if journeys is None:
        journeys = make_journeys(env, params)
    q, n, k = map_quality(sonar_map.grid, journeys, params)
    wa, wb = sonar_map.wall_arrays()
    t2m, m2t = chamfer(env, wa, wb, sonar_map.edge_array(), params.chamfer_step)
    marks = resample(sonar_map.grid, journeys.ideal)
    precision, recall, spurious = occupancy_scores(marks, journeys.ideal)
    return {"quality": q, "journeys": n, "succeeded": k, "chamfer_true_to_map": t2m,
            "chamfer_map_to_true": m2t, "occupied_precision": precision,
            "occupied_recall": recall, "spurious_obstacle_cells": spurious}


__all__ = ["QualityParams", "JourneySet", "journey_points", "make_journeys", "resample",
           "map_quality", "chamfer", "wall_accuracy", "occupancy_scores", "assess"]
