"""Shortest paths through free cells: the distance-transform planner of Jarvis and Byrne.

Section 4.5.4: "the shortest path through cells marked as free is calculated by a
recursive search method first described by Jarvis and Byrne" (the "recursive search
method mentioned in chapter 6" of 4.5.6). The distance transform gives every free cell
its path length to the source, the fixpoint of the recursive relaxation

    D(c) = min over neighbours n of D(n) + w(c, n),   D(source) = 0,

and a path is read off by following the transform downhill from the target back to the
source. We compute the fixpoint with Dijkstra's wavefront (``scipy.sparse.csgraph``),
which reaches the same fixpoint as the recursive sweeps in one pass, and we keep the
wavefront's predecessor of each cell: the downhill neighbour, ``D(c) = D(p) + w(c, p)``.

Cells are 8-connected (steps of one cell cost 1, diagonal steps sqrt 2, in cell units);
a diagonal step is allowed only when both cells it cuts past are passable too, so a path
never squeezes between two blocked cells that touch at a corner.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from thesis_lib.mapping.grid import FREE, Grid

# (di, dj) steps: 4 orthogonal then 4 diagonal
_STEPS = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))
SQRT2 = float(np.sqrt(2.0))


class CellGraph:
    """The 8-connected graph of the passable cells of a ``(rows, cols)`` boolean array.

    ``nodes`` are the flat (row-major) indices of the passable cells; ``node_of`` maps a
    flat cell index to its node number (-1 where the cell is blocked); ``matrix`` is the
    symmetric sparse adjacency with step lengths in cells.

    Parameters
    ----------
    passable : array_like of bool, shape (rows, cols)
    connectivity : int
        4 or 8.

    Raises
    ------
    ValueError
        If ``connectivity`` is not 4 or 8.
    """

    def __init__(self, passable: np.ndarray, connectivity: int = 8):
        if connectivity not in (4, 8):
            raise ValueError("connectivity must be 4 or 8")
        passable = np.asarray(passable, dtype=bool)
        self.shape = passable.shape
        rows, cols = self.shape
        self.passable = passable
        self.nodes = np.flatnonzero(passable.ravel())
        self.node_of = np.full(rows * cols, -1, dtype=np.int64)
        self.node_of[self.nodes] = np.arange(len(self.nodes))
        pad = np.zeros((rows + 2, cols + 2), dtype=bool)
        pad[1:-1, 1:-1] = passable
        ii, jj = np.divmod(self.nodes, cols)
        src, dst, w = [], [], []
        for di, dj in _STEPS[: 4 if connectivity == 4 else 8]:
            ok = pad[ii + 1 + di, jj + 1 + dj]
            if di and dj:  # no corner cutting
                ok &= pad[ii + 1 + di, jj + 1] & pad[ii + 1, jj + 1 + dj]
            a = self.node_of[self.nodes[ok]]
            b = self.node_of[(ii[ok] + di) * cols + jj[ok] + dj]
            src.append(a)
            dst.append(b)
            w.append(np.full(len(a), SQRT2 if di and dj else 1.0))
        n = len(self.nodes)
        self.matrix = csr_matrix((np.concatenate(w), (np.concatenate(src),
                                                      np.concatenate(dst))), shape=(n, n))

    def node(self, i, j) -> np.ndarray:
        """Node numbers of cells ``(i, j)`` (arrays), -1 where a cell is not passable.

        Parameters
        ----------
        i, j : array_like of int
            Row and column of cells on the grid.

        Returns
        -------
        ndarray of int
        """
        return self.node_of[np.asarray(i) * self.shape[1] + np.asarray(j)]


def distance_transform(graph: CellGraph, sources) -> tuple[np.ndarray, np.ndarray]:
    """The Jarvis-Byrne distance transform from each source node (section 4.5.4).

    Parameters
    ----------
    graph : CellGraph
    sources : (S,) int array of node numbers

    Returns
    -------
    distance : (S, n) float array
        Path length in cells from each source to each node, ``inf`` where unreachable.
    parent : (S, n) int array
        The downhill neighbour of each node towards the source (-9999 at the source and
        at unreachable nodes): following it from a target traces the planned path.
    """
    sources = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    if len(graph.nodes) == 0 or len(sources) == 0:
        return (np.full((len(sources), len(graph.nodes)), np.inf),
                np.full((len(sources), len(graph.nodes)), -9999, dtype=np.int64))
    dist, parent = dijkstra(graph.matrix, directed=False, indices=sources,
                            return_predecessors=True)
    return np.atleast_2d(dist), np.atleast_2d(parent).astype(np.int64)


def any_on_path(parent: np.ndarray, flag: np.ndarray) -> np.ndarray:
    """For each source row and target node: does the planned path touch a flagged node?

    ``parent`` is the ``(S, n)`` predecessor array of :func:`distance_transform` and
    ``flag`` an ``(n,)`` boolean array; the path runs from the target back to the source,
    both ends included. Pointer jumping: ``log2(longest path)`` vectorised passes.

    Parameters
    ----------
    parent : ndarray of int, shape (S, n)
    flag : array_like of bool, shape (n,)

    Returns
    -------
    ndarray of bool, shape (S, n)
    """
    s, n = parent.shape
    hit = np.broadcast_to(np.asarray(flag, dtype=bool), (s, n)).copy()
    rows = np.arange(s)[:, None]
    # a node's own index stands for "no parent" so that jumps stop at the source
    ptr = np.where(parent >= 0, parent, np.arange(n)[None, :])
    while True:
        nxt = ptr[rows, ptr]
        new_hit = hit | hit[rows, ptr]
        if np.array_equal(nxt, ptr) and np.array_equal(new_hit, hit):
            return new_hit
        hit, ptr = new_hit, nxt


def path_nodes(parent_row: np.ndarray, target: int) -> list[int]:
    """The node numbers of the planned path from the source to ``target`` (inclusive).

    Parameters
    ----------
    parent_row : ndarray of int, shape (n,)
        One row of :func:`distance_transform`'s ``parent``.
    target : int
        A node reachable from that row's source.

    Returns
    -------
    list of int
    """
    path = [int(target)]
    while parent_row[path[-1]] >= 0:
        path.append(int(parent_row[path[-1]]))
    return path[::-1]


def plan_path(grid: Grid, start, goal, *, passable_marks=(FREE,),
              connectivity: int = 8) -> np.ndarray | None:
    """A shortest path through ``grid``'s free cells from ``start`` to ``goal`` (m).

    Returns the ``(K, 2)`` cell centres (m) from the start's cell to the goal's cell, or
    ``None`` when either point is off the grid or not free, or no path exists.

    Parameters
    ----------
    grid : Grid
        The free-space map (m, its frame).
    start, goal : array_like, shape (2,)
        Points (m, the grid's frame).
    passable_marks : tuple of int
        The marks a path may cross.
    connectivity : int
        4 or 8.

    Returns
    -------
    ndarray, shape (K, 2), or None

    Examples
    --------
    >>> g = Grid.empty([0, 0], (3, 4)); g.marks[:] = FREE; g.marks[0:2, 1] = 0
    >>> plan_path(g, [0.05, 0.05], [0.35, 0.05]).round(2).tolist()[1]
    [0.05, 0.15]
    """
    passable = np.isin(grid.marks, passable_marks)
    graph = CellGraph(passable, connectivity)
    i, j, ok = grid.cell_of(np.array([start, goal], dtype=float))
    if not ok.all():
        return None
    s, t = graph.node(i, j)
    if s < 0 or t < 0:
        return None
    dist, parent = distance_transform(graph, [s])
    if not np.isfinite(dist[0, t]):
        return None
    cells = graph.nodes[path_nodes(parent[0], t)]
    ii, jj = np.divmod(cells, grid.shape[1])
    return np.column_stack([grid.origin[0] + (jj + 0.5) * grid.resolution,
                            grid.origin[1] + (ii + 0.5) * grid.resolution])
