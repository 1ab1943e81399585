"""Recalled maps merged into the map-maker's map as provisional elements (section 6.2.1).

"The robot should trust map elements observed directly by sonar more than elements
recalled from the simulated hippocampus": every element of the map carries a mark,
*confirmed* (observed) or *provisional* (recalled). The map-maker's own map is the
confirmed part; :class:`Overlay` holds the provisional part beside it:

- a returned grid mark is ignored where the cell already carries a confirmed mark; a
  returned line is ignored where a confirmed line satisfies the line-merging criterion
  (overlap above 0.3, 6.1.1);
- a provisional cell is deleted when the map-maker gives the cell a mark of its own; a
  provisional line is deleted when a sonar reading cuts through it, and dropped when the
  map-maker builds a confirmed line that merges with it;
- a recalled goal is provisional until the robot passes under the camera.

Only the confirmed part is passed to the hippocampus; planning and the map-quality
measure use the merged map (:meth:`Overlay.merged_grid`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry
from thesis_lib.hippocampus.place import overlap_matrix
from thesis_lib.mapping.features import OverlapParams
from thesis_lib.mapping.grid import UNKNOWN, Grid

_OVERLAP = OverlapParams()  # figure 6.1: C = 10 degrees, D = 200 mm


@dataclass(frozen=True)
class RecallParams:
    """Constants of merging and contradiction (6.2.1); the thesis gives none but 0.3."""

    overlap: OverlapParams = field(default_factory=OverlapParams)  # merge above 0.3 (6.1.1)
    resolution: float = 0.1  # m, the free-space map's cells (4.5.4)
    beam_margin: float = 0.1  # m: a reading cuts a line lying this far short of its range (ours)
    goal_reached: float = 0.15  # m: at a provisional goal with no camera signal (ours)
    goal_exclusion: float = 0.3  # m: recalled goals this near a disproved one are ignored ...
    exclusion_steps: int = 3  # ... for this many time steps only; then it may be recalled
    # again (ours: the thesis deletes a contradicted element, it never forbids its recall)
    # the provisional goal is the median of the goals recalled over the last this many time
    # steps (ours, issue 17; 1: this step's firing units only). A map along one wall matches
    # units trained elsewhere along it, and this step's one or three units gave goals 2 m
    # apart on alternate steps: the robot stepped to and fro for 50 steps (seed 3, start 1)
    goal_memory: int = 5


def mutual_overlap_matrix(a, b, params: OverlapParams = _OVERLAP) -> np.ndarray:
    """``max(overlap(a_i, b_j), overlap(b_j, a_i))``: the merging criterion (6.1.1), ``(A, B)``.

    Parameters
    ----------
    a : array_like, shape (A, 2, 2)
        Segments (m).
    b : array_like, shape (B, 2, 2)
        Segments (m), same frame.
    params : OverlapParams
        ``C`` (rad) and ``D`` (m).

    Returns
    -------
    ndarray, shape (A, B)
    """
    return np.maximum(overlap_matrix(a, b, params), overlap_matrix(b, a, params).T)


def world_cells(points, resolution: float) -> np.ndarray:
    """Map-frame cell indices ``(i, j)`` (row from y, column from x) of points ``(N, 2)``.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Points in the map-maker's frame (m).
    resolution : float
        Cell size (m).

    Returns
    -------
    ndarray of int, shape (N, 2)
        Cell ``(i, j)`` holds ``j res <= x < (j + 1) res`` and ``i res <= y < (i + 1) res``.
    """
    p = np.asarray(points, float).reshape(-1, 2)
    return np.column_stack([np.floor(p[:, 1] / resolution + 1e-9),
                            np.floor(p[:, 0] / resolution + 1e-9)]).astype(np.int64)


def confirmed_marks_at(grid: Grid | None, cells: np.ndarray) -> np.ndarray:
    """The confirmed grid's marks at map-frame cells ``(K, 2)`` (unknown off the grid).

    Parameters
    ----------
    grid : Grid or None
        The map-maker's free-space map (its origin on the same lattice as ``cells``).
    cells : ndarray of int, shape (K, 2)
        Cells ``(i, j)`` (:func:`world_cells`).

    Returns
    -------
    ndarray of uint8, shape (K,)
    """
    out = np.zeros(len(cells), np.uint8)
    if grid is None or grid.marks.size == 0 or len(cells) == 0:
        return out
    off = np.round(grid.origin[::-1] / grid.resolution).astype(np.int64)
    ij = cells - off
    ok = (ij >= 0).all(axis=1) & (ij[:, 0] < grid.shape[0]) & (ij[:, 1] < grid.shape[1])
    out[ok] = grid.marks[ij[ok, 0], ij[ok, 1]]
    return out


@dataclass
class OverlayCounts:
    """What happened to recalled elements (for the report and the tests)."""

    lines_added: int = 0
    lines_ignored: int = 0  # a confirmed counterpart existed
    lines_cut: int = 0  # deleted: a sonar reading cut through
    lines_dropped: int = 0  # deleted: the map-maker confirmed a counterpart
    cells_added: int = 0
    cells_ignored: int = 0
    cells_overwritten: int = 0  # deleted: the map-maker marked the cell
    goals_disproved: int = 0


class Overlay:
    """The provisional elements of the map-maker's map (6.2.1), in the map-maker's frame.

    Parameters
    ----------
    params : RecallParams, optional
        Default: ``RecallParams()``.
    """

    def __init__(self, params: RecallParams | None = None):
        self.params = params or RecallParams()
        self.lines = np.zeros((0, 2, 2))
        self.cells = np.zeros((0, 2), np.int64)
        self.marks = np.zeros(0, np.uint8)
        self.goal: np.ndarray | None = None
        self.disproved: list[np.ndarray] = []
        self.disproved_at: list[int] = []  # the time step of each deletion
        self.goal_votes: list[tuple[int, np.ndarray]] = []  # (step, recalled goal)
        self.now = 0  # the current time step (set by the control system)
        self.counts = OverlayCounts()

    # -- recall --------------------------------------------------------------------------
    def merge(self, lines, centres, marks, goals, confirmed_lines, confirmed_grid) -> None:
        """Merge returned elements (map-maker frame) into the provisional map.

        ``lines`` ``(L, 2, 2)``, cell ``centres`` ``(K, 2)`` with ``marks`` ``(K,)`` and
        ``goals`` ``(G, 2)`` come from every firing unit; ``confirmed_lines`` and
        ``confirmed_grid`` are the map-maker's own. Several units returning one cell:
        the most cautious mark wins (occupied over dangerous over free; our choice).

        Parameters
        ----------
        lines : array_like, shape (L, 2, 2)
            Returned line features (m).
        centres : array_like, shape (K, 2)
            Centres of the returned cells (m).
        marks : array_like, shape (K,)
            Their marks.
        goals : array_like, shape (G, 2)
            Returned goals (m); non-finite rows are skipped.
        confirmed_lines : array_like, shape (C, 2, 2)
            The map-maker's lines (m).
        confirmed_grid : Grid or None
            The map-maker's free-space map.
        """
        p = self.params
        lines = np.asarray(lines, float).reshape(-1, 2, 2)
        conf = np.asarray(confirmed_lines, float).reshape(-1, 2, 2)
        for ln in lines:
            if len(conf) and mutual_overlap_matrix(ln[None], conf, p.overlap).max() > \
                    p.overlap.merge_threshold:
                self.counts.lines_ignored += 1
                continue
            if len(self.lines) and mutual_overlap_matrix(ln[None], self.lines,
                                                         p.overlap).max() > \
                    p.overlap.merge_threshold:
                continue  # already recalled
            self.lines = np.concatenate([self.lines, ln[None]])
            self.counts.lines_added += 1
        cells = world_cells(centres, p.resolution)
        marks = np.asarray(marks, np.uint8).reshape(-1)
        if len(cells):
            taken = confirmed_marks_at(confirmed_grid, cells) != UNKNOWN
            self.counts.cells_ignored += int(taken.sum())
            cells, marks = cells[~taken], marks[~taken]
            before = len(self.cells)
            allc = np.concatenate([self.cells, cells])
            allm = np.concatenate([self.marks, marks])
            uniq, inv = np.unique(allc, axis=0, return_inverse=True)
            best = np.zeros(len(uniq), np.uint8)
            np.maximum.at(best, inv.reshape(-1), allm)
            self.cells, self.marks = uniq.astype(np.int64), best
            self.counts.cells_added += max(0, len(self.cells) - before)
        goals = np.asarray(goals, float).reshape(-1, 2)
        goals = goals[np.isfinite(goals).all(axis=1)]
        for bad, when in zip(self.disproved, self.disproved_at, strict=True):
            if self.now - when < p.exclusion_steps:
                goals = goals[np.hypot(*(goals - bad).T) > p.goal_exclusion]
        if len(goals):
            self.goal_votes = [(t, g) for t, g in self.goal_votes
                               if self.now - t < p.goal_memory]
            self.goal_votes += [(self.now, g) for g in goals]
            self.goal = np.median(np.array([g for _, g in self.goal_votes]), axis=0)

    # -- contradiction -------------------------------------------------------------------
    def contradict(self, confirmed_grid, confirmed_lines, sensor_xy=None, heading=0.0,
                   rcds=None) -> None:
        """Delete the provisional elements this scan contradicts (6.2.1).

        Cells the map-maker has now marked lose their provisional mark; a provisional line
        crossed by a reading's central ray short of the reading's range (by
        ``beam_margin``) is deleted; one that a confirmed line merges with is dropped.

        Parameters
        ----------
        confirmed_grid : Grid or None
            The map-maker's free-space map.
        confirmed_lines : array_like, shape (C, 2, 2)
            The map-maker's lines (m).
        sensor_xy : array_like, shape (2,), optional
            The sensor's position (m, map-maker's frame); without it no line is cut.
        heading : float
            The robot's heading the bearings are added to (rad, map-maker's frame).
        rcds : Rcds, optional
            The scan's readings (ranges in m, bearings in rad, robot frame).
        """
        p = self.params
        if len(self.cells):
            taken = confirmed_marks_at(confirmed_grid, self.cells) != UNKNOWN
            self.counts.cells_overwritten += int(taken.sum())
            self.cells, self.marks = self.cells[~taken], self.marks[~taken]
        if len(self.lines) == 0:
            return
        keep = np.ones(len(self.lines), bool)
        conf = np.asarray(confirmed_lines, float).reshape(-1, 2, 2)
        if len(conf):
            dup = (mutual_overlap_matrix(self.lines, conf, p.overlap)
                   > p.overlap.merge_threshold).any(axis=1)
            self.counts.lines_dropped += int(dup.sum())
            keep &= ~dup
        if rcds is not None and len(rcds) and sensor_xy is not None:
            reach = rcds.range - p.beam_margin
            ok = reach > 0
            if ok.any():
                s = np.asarray(sensor_xy, float)
                ends = s + reach[ok, None] * geometry.unit(heading + rcds.bearing[ok])
                starts = np.repeat(s[None], int(ok.sum()), axis=0)
                cut = geometry.segments_intersect(starts, ends, self.lines[:, 0],
                                                  self.lines[:, 1]).any(axis=0)
                self.counts.lines_cut += int((cut & keep).sum())
                keep &= ~cut
        self.lines = self.lines[keep]

    def drop_recalled(self) -> None:
        """Delete every provisional line, cell and goal (recalled at a rejected angle)."""
        self.lines = np.zeros((0, 2, 2))
        self.cells = np.zeros((0, 2), np.int64)
        self.marks = np.zeros(0, np.uint8)
        self.goal = None
        self.goal_votes = []

    def disprove_goal(self) -> None:
        """The robot is at the provisional goal and the camera saw nothing: delete it."""
        if self.goal is not None:
            self.disproved.append(self.goal.copy())
            self.disproved_at.append(self.now)
            self.goal = None
            self.goal_votes = []
            self.counts.goals_disproved += 1

    # -- the merged map ------------------------------------------------------------------
    def merged_grid(self, confirmed: Grid | None) -> Grid:
        """Confirmed marks, and provisional marks where the map-maker has none.

        The result's ``confirmed`` flags are False on the provisional cells (grid.py).

        Parameters
        ----------
        confirmed : Grid or None
            The map-maker's free-space map.

        Returns
        -------
        Grid
            Covering both parts (map-maker's frame); empty (shape (0, 0)) if both are.
        """
        res = self.params.resolution
        have = confirmed is not None and confirmed.marks.size > 0
        if have:
            off = np.round(confirmed.origin[::-1] / res).astype(np.int64)
            lo = off.copy()
            hi = off + np.array(confirmed.shape) - 1
        if len(self.cells):
            clo, chi = self.cells.min(axis=0), self.cells.max(axis=0)
            lo = np.minimum(lo, clo) if have else clo
            hi = np.maximum(hi, chi) if have else chi
        if not have and not len(self.cells):
            return Grid.empty([0.0, 0.0], (0, 0), res)
        g = Grid.empty(np.round(lo[::-1] * res, 10), tuple(int(v) for v in hi - lo + 1), res)
        if have:
            a = off - lo
            g.marks[a[0]:a[0] + confirmed.shape[0], a[1]:a[1] + confirmed.shape[1]] = \
                confirmed.marks
        if len(self.cells):
            ij = self.cells - lo
            free = g.marks[ij[:, 0], ij[:, 1]] == UNKNOWN
            g.marks[ij[free, 0], ij[free, 1]] = self.marks[free]
            g.confirmed[ij[free, 0], ij[free, 1]] = False
        return g
