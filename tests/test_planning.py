"""The distance-transform planner of Jarvis and Byrne (4.5.4)."""

import numpy as np
import pytest

from thesis_lib.mapping.grid import FREE, OCCUPIED, Grid
from thesis_lib.mapping.planning import (
    SQRT2,
    CellGraph,
    any_on_path,
    distance_transform,
    path_nodes,
    plan_path,
)


def recursive_distance_transform(passable, source):
    """Jarvis and Byrne's recursive relaxation, swept until nothing changes (reference)."""
    rows, cols = passable.shape
    d = np.full(passable.shape, np.inf)
    d[source] = 0.0
    changed = True
    while changed:
        changed = False
        for i in range(rows):
            for j in range(cols):
                if not passable[i, j]:
                    continue
                for di in (-1, 0, 1):
                    for dj in (-1, 0, 1):
                        ni, nj = i + di, j + dj
                        if (di, dj) == (0, 0) or not (0 <= ni < rows and 0 <= nj < cols):
                            continue
                        if not passable[ni, nj]:
                            continue
                        if di and dj and not (passable[i + di, j] and passable[i, j + dj]):
                            continue
                        w = SQRT2 if di and dj else 1.0
                        if d[ni, nj] + w < d[i, j] - 1e-12:
                            d[i, j] = d[ni, nj] + w
                            changed = True
    return d


def test_distance_transform_matches_the_recursive_relaxation():
    rng = np.random.default_rng(4)
    passable = rng.random((12, 15)) > 0.3
    passable[0, 0] = True
    g = CellGraph(passable)
    dist, _ = distance_transform(g, g.node([0], [0]))
    ref = recursive_distance_transform(passable, (0, 0))
    full = np.full(passable.size, np.inf)
    full[g.nodes] = dist[0]
    np.testing.assert_allclose(full.reshape(passable.shape), ref)


def test_open_grid_distances_are_octile():
    g = CellGraph(np.ones((5, 7), bool))
    dist, parent = distance_transform(g, g.node([0], [0]))
    assert dist[0, g.node(4, 6)] == pytest.approx(2 + 4 * SQRT2)
    path = path_nodes(parent[0], g.node(4, 6))
    assert len(path) == 7 and path[0] == g.node(0, 0)


def test_no_corner_cutting_between_diagonal_blocks():
    passable = np.array([[1, 0], [0, 1]], bool)
    g = CellGraph(passable)
    dist, _ = distance_transform(g, g.node([0], [0]))
    assert np.isinf(dist[0, g.node(1, 1)])


def test_path_goes_round_a_wall():
    grid = Grid.empty([0.0, 0.0], (5, 5))
    grid.marks[:] = FREE
    grid.marks[0:4, 2] = OCCUPIED
    path = plan_path(grid, [0.05, 0.05], [0.45, 0.05])
    assert path is not None
    assert path[:, 1].max() == pytest.approx(0.45)  # over the top of the wall
    i, j, _ = grid.cell_of(path)
    assert (grid.marks[i, j] == FREE).all()
    grid.marks[4, 2] = OCCUPIED
    assert plan_path(grid, [0.05, 0.05], [0.45, 0.05]) is None


def test_any_on_path_flags_whole_path():
    g = CellGraph(np.ones((1, 6), bool))
    _, parent = distance_transform(g, [0])
    flag = np.zeros(6, bool)
    flag[3] = True
    hit = any_on_path(parent, flag)
    assert hit[0].tolist() == [False, False, False, True, True, True]
