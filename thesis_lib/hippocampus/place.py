"""Place units, the simulated hippocampus (section 6.2.1), and the head-direction search (6.3).

A place unit is naive (its stored map empty) or trained; training copies the input map --
free-space map and line features, no point features -- into it, and it is never altered
again. Its score for an input map ``I`` against its stored map ``L`` is the mean of

- the *free-space score*: the fraction of ``I``'s marked lattice cells for which ``L``
  carries the same mark (free, dangerous or occupied), at most 1, equal to 1 when ``I``
  is a subset of ``L``;
- the *line score*: ``sum over l in L, m in I of overlap(l, m)``, divided by the number of
  lines in ``I`` (figure 6.1's overlap: the fraction of input line ``m`` overlapped by
  stored line ``l``, damped by angle and offset).

A trained unit fires when its score exceeds 0.6. Units do not inhibit each other.

Scoring over a neighbourhood of poses (issue 17, a departure; ``HippocampusParams``
``angle_subdivisions`` and ``shift_cells``; docs/decisions.md, chapter 6): a unit's score is
the best of that score over the input map presented at 3 angles 3.75 degrees apart round the
given one (one search step, 1/32 revolution, split in 3) and rigidly shifted by -0.1, 0 or
+0.1 m in x and y. On a revisit the robot is never exactly where a unit was trained, and its
heading estimate has drifted by a few degrees; at the exact pose a wall 1.5 m away moved by
4 degrees already costs most of its overlap (figure 6.1's D = 200 mm on d1 + d2). A recalled
map returns from the pose at which it matched (:meth:`Hippocampus.matched_pose`).

Every unit's free-space map lives in one dense ``(units, 2W, 2W)`` lattice stack, so the
scores of all units for an input map are one vectorised lookup, and the 32 rotations of
the head-direction search are 32 such lookups.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib.hippocampus.frames import LocalMap, egocentric_cells, to_egocentric
from thesis_lib.mapping.features import OverlapParams

_OVERLAP = OverlapParams()  # figure 6.1: C = 10 degrees, D = 200 mm

NAIVE, TRAINED = "naive", "trained"


@dataclass(frozen=True)
class HippocampusParams:
    """Constants of the simulated hippocampus (6.2.1, 6.3, figure 6.1).

    Raises
    ------
    ValueError
        If ``angle_subdivisions`` is not an odd number >= 1 or ``shift_cells`` is negative.
    """

    fire_threshold: float = 0.6  # a trained unit fires above this score (6.2.1)
    head_directions: int = 32  # angles searched in orientation mode: 1/32 revolution (6.3)
    overlap: OverlapParams = field(default_factory=OverlapParams)  # C = 10 deg, D = 200 mm
    resolution: float = 0.1  # m, the free-space map's cells (4.5.4)
    window: float = 6.0  # m, half-width of the robot-centred square stored: our choice
    capacity: int = 2000  # naive units available: our choice (the thesis sets no limit)
    # Scoring over a neighbourhood of poses (issue 17, departure; docs/decisions.md,
    # chapter 6): a unit's score is the best of the thesis's score over the input map
    # presented at ``angle_subdivisions`` angles spread evenly over one search step (1/32
    # revolution) round each angle, and rigidly shifted by up to ``shift_cells`` lattice
    # cells (0.1 m each) in x and y. The comparison itself is the thesis's. 1 and 0: the
    # thesis's score at exactly the angle and position given.
    angle_subdivisions: int = 3  # 3: -3.75, 0, +3.75 degrees round each angle
    shift_cells: int = 1  # 1: shifts of -0.1, 0, +0.1 m in x and in y (9 positions)

    def __post_init__(self):
        if self.angle_subdivisions < 1 or self.angle_subdivisions % 2 == 0:
            raise ValueError("angle_subdivisions must be an odd number >= 1")
        if self.shift_cells < 0:
            raise ValueError("shift_cells must be >= 0")

    @property
    def faithful(self) -> bool:
        """Whether scores are the thesis's at exactly the angle and position given."""
        return self.angle_subdivisions == 1 and self.shift_cells == 0


# ---- the overlap function of figure 6.1, vectorised ---------------------------------------
def overlap_matrix(l, m, params: OverlapParams = _OVERLAP) -> np.ndarray:
    """``overlap(l_a, m_b)`` for every pair of segments: ``(A, B)`` (figure 6.1).

    ``l`` ``(A, 2, 2)`` and ``m`` ``(B, 2, 2)`` are segments (m). ``overlap(l, m) = omega *
    exp(-theta^2 / C^2 - (d1 + d2)^2 / D^2)`` with ``omega`` the fraction of ``m`` covered
    by the projection of ``l``, ``d1, d2`` the distances (m) of ``l``'s endpoints from the
    line through ``m`` and ``theta`` the angle between the lines (the same function as
    :func:`thesis_lib.mapping.features.overlap`, over arrays).

    Parameters
    ----------
    l : array_like, shape (A, 2, 2)
        Segments ``[[x0, y0], [x1, y1]]`` (m), any one frame.
    m : array_like, shape (B, 2, 2)
        Segments (m), same frame.
    params : OverlapParams
        ``C`` (rad) and ``D`` (m).

    Returns
    -------
    ndarray, shape (A, B)
        Overlaps in [0, 1]; pairs whose angle factor is below 1e-12 are 0.
    """
    l = np.asarray(l, dtype=float).reshape(-1, 2, 2)
    m = np.asarray(m, dtype=float).reshape(-1, 2, 2)
    if len(l) == 0 or len(m) == 0:
        return np.zeros((len(l), len(m)))
    ex, ey = m[:, 1, 0] - m[:, 0, 0], m[:, 1, 1] - m[:, 0, 1]  # (B,)
    diff = (np.arctan2(l[:, 1, 1] - l[:, 0, 1], l[:, 1, 0] - l[:, 0, 0])[:, None]
            - np.arctan2(ey, ex)[None, :])
    theta = np.abs((diff + np.pi) % (2 * np.pi) - np.pi)
    theta = np.minimum(theta, np.pi - theta)
    # pairs whose angle factor alone is below 1e-12 are left at 0 (a 30x saving)
    near = theta < params.C * np.sqrt(-np.log(1e-12))
    near &= (ex * ex + ey * ey)[None, :] > 0
    ia, ib = np.nonzero(near)
    out = np.zeros(theta.shape)
    out[ia, ib] = _overlap_pairs(l[ia], m[ib], theta[ia, ib], params)
    return out


def _overlap_pairs(l, m, theta, params: OverlapParams) -> np.ndarray:
    """overlap(l_k, m_k) for paired segments ``(K, 2, 2)`` with their angles ``theta``."""
    ex, ey = m[:, 1, 0] - m[:, 0, 0], m[:, 1, 1] - m[:, 0, 1]
    len2 = ex * ex + ey * ey
    inv = 1.0 / np.where(len2 > 0, len2, 1.0)
    relx = l[:, :, 0] - m[:, 0, 0, None]  # (K, 2 ends)
    rely = l[:, :, 1] - m[:, 0, 1, None]
    s = (relx * ex[:, None] + rely * ey[:, None]) * inv[:, None]
    omega = np.clip(np.minimum(1.0, s.max(axis=1)) - np.maximum(0.0, s.min(axis=1)), 0, None)
    norm = np.sqrt(inv)
    d = np.abs(relx * (-ey * norm)[:, None] + rely * (ex * norm)[:, None]).sum(axis=1)
    return omega * np.exp(-theta ** 2 / params.C ** 2 - d ** 2 / params.D ** 2)


def _shifted_overlaps(l, m, disp, params: OverlapParams = _OVERLAP) -> np.ndarray:
    """``overlap(l_a, m_b + disp_t)`` ``(A, B, T)``: :func:`overlap_matrix` of ``l`` against
    every segment of ``m`` moved by each displacement ``disp`` ``(T, 2)`` (m). A move leaves
    the angle between two lines unchanged, so the pairs kept are found once."""
    l = np.asarray(l, dtype=float).reshape(-1, 2, 2)
    m = np.asarray(m, dtype=float).reshape(-1, 2, 2)
    disp = np.asarray(disp, float).reshape(-1, 2)
    out = np.zeros((len(l), len(m), len(disp)))
    if len(l) == 0 or len(m) == 0:
        return out
    ex, ey = m[:, 1, 0] - m[:, 0, 0], m[:, 1, 1] - m[:, 0, 1]
    diff = (np.arctan2(l[:, 1, 1] - l[:, 0, 1], l[:, 1, 0] - l[:, 0, 0])[:, None]
            - np.arctan2(ey, ex)[None, :])
    theta = np.abs((diff + np.pi) % (2 * np.pi) - np.pi)
    theta = np.minimum(theta, np.pi - theta)
    near = theta < params.C * np.sqrt(-np.log(1e-12))  # as overlap_matrix
    near &= (ex * ex + ey * ey)[None, :] > 0
    ia, ib = np.nonzero(near)
    # pairs whose offset factor is below 1e-12 at every displacement are left at 0 too:
    # d1 + d2 >= 2 |offset of l's midpoint from m's line|, which a move changes by |disp|
    ln = np.sqrt(ex * ex + ey * ey)[ib]
    mid = l[ia].mean(axis=1) - m[ib, 0]
    off = np.abs(mid[:, 0] * ey[ib] - mid[:, 1] * ex[ib]) / ln
    reach = float(np.hypot(disp[:, 0], disp[:, 1]).max()) if len(disp) else 0.0
    keep = 2.0 * (off - reach) < params.D * np.sqrt(-np.log(1e-12))
    ia, ib = ia[keep], ib[keep]
    t = len(disp)
    mm = m[ib][:, None] + disp[None, :, None, :]  # (K, T, 2, 2)
    vals = _overlap_pairs(np.repeat(l[ia], t, axis=0), mm.reshape(-1, 2, 2),
                          np.repeat(theta[ia, ib], t), params)
    out[ia, ib] = vals.reshape(-1, t)
    return out


def free_space_score(stored_marks: np.ndarray, input_marks: np.ndarray) -> np.ndarray:
    """The free-space score (6.2.1): the fraction of the input's marked cells that the
    stored map marks the same. ``stored_marks`` ``(U, K)`` are the stored marks looked up at
    the input's ``K`` cells, ``input_marks`` ``(K,)``; 0 for an input with no marked cells.

    Parameters
    ----------
    stored_marks : ndarray, shape (U, K)
    input_marks : ndarray, shape (K,)

    Returns
    -------
    ndarray, shape (U,)
        Scores in [0, 1].
    """
    if input_marks.size == 0:
        return np.zeros(stored_marks.shape[0])
    return (stored_marks == input_marks[None, :]).mean(axis=1)


def line_score(overlaps: np.ndarray, owner: np.ndarray, units: int,
               n_input: int) -> np.ndarray:
    """The line score (6.2.1): ``sum_{l in L, m in I} overlap(l, m) / |I|`` per unit.

    ``overlaps`` ``(N, M)`` holds overlap(stored line, input line) for the N stored lines of
    all units, ``owner`` ``(N,)`` the unit of each stored line; 0 when the input has no line.

    Parameters
    ----------
    overlaps : ndarray, shape (N, M)
    owner : ndarray of int, shape (N,)
    units : int
        Number of units ``U``.
    n_input : int
        Number of input lines ``|I|``.

    Returns
    -------
    ndarray, shape (U,)
    """
    if n_input == 0 or overlaps.size == 0:
        return np.zeros(units)
    return np.bincount(owner, weights=overlaps.sum(axis=1), minlength=units) / n_input


@dataclass
class PlaceUnit:
    """One place unit (6.2.1): ``state`` naive or trained, and its stored map."""

    index: int
    state: str = NAIVE
    stored: LocalMap | None = None
    trained_at: dict = field(default_factory=dict)  # where and when it was trained


class Hippocampus:
    """The simulated hippocampus: a pool of place units (6.2.1).

    :meth:`scores` and :meth:`firing` evaluate every trained unit for an input
    :class:`LocalMap`; :meth:`train` copies an input map into the next naive unit;
    :meth:`search` is orientation mode's head-direction search (6.3).

    Parameters
    ----------
    params : HippocampusParams, optional
        Default: ``HippocampusParams()``.
    """

    def __init__(self, params: HippocampusParams | None = None):
        self.params = params or HippocampusParams()
        self.units: list[PlaceUnit] = []
        self._half = int(np.ceil(self.params.window / self.params.resolution))
        n = 2 * self._half
        self._stack = np.zeros((0, n, n), np.uint8)
        self._lines = np.zeros((0, 2, 2))
        self._owner = np.zeros(0, np.int64)

    # -- the pool ------------------------------------------------------------------------
    @property
    def trained(self) -> int:
        """Number of trained units.
        """
        return len(self.units)

    @property
    def naive(self) -> int:
        """Number of naive units left (``capacity`` minus :attr:`trained`).
        """
        return self.params.capacity - self.trained

    def train(self, local: LocalMap, **where) -> PlaceUnit | None:
        """Copy ``local`` into a naive unit and mark it trained (6.2.1); None if none is left.

        Only line features and the free-space map are stored (point features "did not
        improve performance"); the goal is stored with them (figure 6.3B).

        Parameters
        ----------
        local : LocalMap
            The input map (robot-centred).
        **where
            Kept as the unit's ``trained_at`` (e.g. pose and step).

        Returns
        -------
        PlaceUnit or None
        """
        if self.naive <= 0:
            return None
        k = self.trained
        stored = LocalMap(local.lines.copy(), local.cells.copy(), local.marks.copy(),
                          None if local.goal is None else np.array(local.goal, float))
        unit = PlaceUnit(k, TRAINED, stored, dict(where))
        self.units.append(unit)
        n = 2 * self._half
        if k >= len(self._stack):  # grow the lattice stack in chunks
            grow = max(16, len(self._stack))
            self._stack = np.concatenate([self._stack, np.zeros((grow, n, n), np.uint8)])
        ii, jj, ok = self._lattice(local.cells)
        self._stack[k, ii[ok], jj[ok]] = local.marks[ok]
        self._lines = np.concatenate([self._lines, stored.lines.reshape(-1, 2, 2)])
        self._owner = np.concatenate([self._owner, np.full(len(stored.lines), k, np.int64)])
        return unit

    def _lattice(self, cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = np.asarray(cells, np.int64).reshape(-1, 2) + self._half
        ok = (c >= 0).all(axis=1) & (c < 2 * self._half).all(axis=1)
        return c[:, 0], c[:, 1], ok

    @property
    def goals(self) -> np.ndarray:
        """Stored goals ``(U, 2)`` (m, NaN where a unit stored none).

        Returns
        -------
        ndarray, shape (U, 2)
            Robot-centred, as stored.
        """
        out = np.full((self.trained, 2), np.nan)
        for u in self.units:
            if u.stored.goal is not None:
                out[u.index] = u.stored.goal
        return out

    # -- scoring -------------------------------------------------------------------------
    def scores(self, local: LocalMap) -> np.ndarray:
        """The score of every trained unit for input ``local``: ``(U,)`` in [0, ~1] (6.2.1).

        Each score is the mean of the free-space score and the line score.

        Parameters
        ----------
        local : LocalMap
            The input map (robot-centred).

        Returns
        -------
        ndarray, shape (U,)
        """
        u = self.trained
        if u == 0:
            return np.zeros(0)
        ii, jj, ok = self._lattice(local.cells)
        stored = np.zeros((u, len(ii)), np.uint8)
        stored[:, ok] = self._stack[:u, ii[ok], jj[ok]]
        free = free_space_score(stored, local.marks)
        ov = overlap_matrix(self._lines, local.lines, self.params.overlap)
        lines = line_score(ov, self._owner, u, local.n_lines)
        return 0.5 * (free + lines)

    def firing(self, local: LocalMap) -> np.ndarray:
        """Which trained units fire for ``local``: score above the threshold, ``(U,)`` bool.

        Parameters
        ----------
        local : LocalMap

        Returns
        -------
        ndarray of bool, shape (U,)
        """
        return self.scores(local) > self.params.fire_threshold

    def search(self, lines, grid, goal, xy, *, candidates=None
               ) -> tuple[float, np.ndarray, np.ndarray]:
        """Orientation mode's head-direction search (6.3).

        Every rotational angle ``phi = 2 pi k / 32`` is tried; the angle at which most
        units fire wins (ties: the larger summed score, then the smaller k -- our choice).
        Returns ``(phi, scores at phi (U,), number firing at each angle (32,))``. All
        angles are scored at once (one lattice lookup, one overlap matrix).

        Parameters
        ----------
        lines : array_like, shape (L, 2, 2)
            Line features in the map-maker's frame (m).
        grid : Grid or None
            The free-space map in the map-maker's frame.
        xy : array_like, shape (2,)
            The robot's position in the map-maker's frame (m).
        goal : array_like or None
            Not used by the search.
        candidates : array_like, optional
            Rotational angles to try instead (rad).

        Returns
        -------
        phi : float
            The winning rotational angle (rad).
        scores : ndarray, shape (U,)
            Every unit's score at ``phi``.
        firing : ndarray of int, shape (n_angles,)
            Units firing at each angle tried.
        """
        n = self.params.head_directions
        phis = 2.0 * np.pi * np.arange(n) / n if candidates is None else np.asarray(candidates)
        u = self.trained
        if u == 0:
            return float(phis[0]), np.zeros(0), np.zeros(len(phis), np.int64)
        scores = self.scores_at(lines, grid, xy, phis)
        fire = (scores > self.params.fire_threshold).sum(axis=1)
        order = np.lexsort((np.arange(len(phis)), -scores.sum(axis=1), -fire))
        best = int(order[0])
        return float(phis[best]), scores[best], fire

    def score_map(self, lines, grid, xy, phi: float) -> np.ndarray:
        """Scores ``(U,)`` of every unit for the map-maker's map seen from ``xy`` (map frame)
        at rotational angle ``phi``: the thesis's score of the converted map (6.1.3,
        6.2.1), or with a neighbourhood (``angle_subdivisions``, ``shift_cells``) the best
        over it.

        Parameters
        ----------
        lines : array_like, shape (L, 2, 2)
            Line features in the map-maker's frame (m).
        grid : Grid or None
            The free-space map in the map-maker's frame.
        xy : array_like, shape (2,)
            The robot's position in the map-maker's frame (m).
        phi : float
            The rotational angle (rad).

        Returns
        -------
        ndarray, shape (U,)
        """
        hp = self.params
        if hp.faithful:
            from thesis_lib.hippocampus.frames import egocentric_map

            return self.scores(egocentric_map(lines, grid, None, xy, phi, hp.resolution,
                                              hp.window))
        return self.scores_at(lines, grid, xy, [phi])[0]

    def neighbourhood(self) -> tuple[np.ndarray, np.ndarray]:
        """The poses a unit is scored over round a given angle and position: angle offsets
        ``(S,)`` (rad) and lattice shifts ``(T, 2)`` (cells ``(di, dj)``).

        Returns
        -------
        offsets : ndarray, shape (S,)
            Angle offsets (rad), ``S = angle_subdivisions``, centred on 0.
        shifts : ndarray of int, shape (T, 2)
            Lattice shifts ``(di, dj)``, ``T = (2 shift_cells + 1)^2``.
        """
        hp = self.params
        s = hp.angle_subdivisions
        step = 2.0 * np.pi / hp.head_directions / s
        offs = (np.arange(s) - (s - 1) / 2.0) * step
        k = np.arange(-hp.shift_cells, hp.shift_cells + 1)
        di, dj = np.meshgrid(k, k, indexing="ij")
        return offs, np.column_stack([di.ravel(), dj.ravel()]).astype(np.int64)

    def scores_at(self, lines, grid, xy, phis, *, poses: bool = False):
        """Scores ``(P, U)`` of every unit for the map rotated by each angle of ``phis``.

        With a neighbourhood (``angle_subdivisions`` > 1 or ``shift_cells`` > 0) each
        unit's score at an angle is its best over the angles and shifts round it; the
        input map is rigidly rotated and shifted (cells by whole lattice cells, lines by
        the same displacement), so each pose is scored exactly as 6.2.1 describes.
        With ``poses``, also returns where each unit's best was found: the angle offset
        ``(P, U)`` (rad) and the displacement of the input map ``(P, U, 2)`` (m, robot
        frame) -- what :meth:`matched_pose` turns into the pose a recalled map returns at.

        Parameters
        ----------
        lines : array_like, shape (L, 2, 2)
            Line features in the map-maker's frame (m).
        grid : Grid or None
            The free-space map in the map-maker's frame.
        xy : array_like, shape (2,)
            The robot's position in the map-maker's frame (m).
        phis : array_like, shape (P,)
            Rotational angles (rad).
        poses : bool
            Also return where each best was found.

        Returns
        -------
        scores : ndarray, shape (P, U)
        angle_offset : ndarray, shape (P, U)
            With ``poses`` only (rad).
        displacement : ndarray, shape (P, U, 2)
            With ``poses`` only (m, robot frame).
        """
        hp = self.params
        u = self.trained
        phis = np.asarray(phis, float).ravel()
        offs, shifts = self.neighbourhood()
        angles = (phis[:, None] + offs[None, :]).ravel()  # (P*S,)
        n_pose = len(angles) * len(shifts)
        sets = egocentric_cells(grid, xy, angles, hp.resolution, hp.window)
        free = np.zeros((len(angles), len(shifts), u))
        lim = 2 * self._half
        flat = self._stack[:u].reshape(u, lim * lim)
        for k, (cells, marks) in enumerate(sets):
            if len(marks) == 0:
                continue
            c = np.asarray(cells, np.int64).reshape(-1, 2) + self._half
            ii = c[:, 0, None] + shifts[None, :, 0]  # (K, T)
            jj = c[:, 1, None] + shifts[None, :, 1]
            ok = (ii >= 0) & (ii < lim) & (jj >= 0) & (jj < lim)
            lin = np.where(ok, ii * lim + jj, 0).T.ravel()  # (T*K,)
            got = flat.take(lin, axis=1).reshape(u, len(shifts), len(marks))  # (U, T, K)
            same = (got == marks[None, None, :]) & ok.T[None]
            free[k] = np.add.reduce(same.view(np.uint8), axis=2, dtype=np.int32).T \
                / len(marks)
        lines = np.asarray(lines, float).reshape(-1, 2, 2)
        line = np.zeros((len(angles), len(shifts), u))
        if len(lines) and len(self._lines):
            rot = np.stack([to_egocentric(lines.reshape(-1, 2), xy, float(p)).reshape(-1, 2, 2)
                            for p in angles])  # (A, L, 2, 2)
            disp = shifts[:, ::-1].astype(float) * hp.resolution  # (T, 2): (dx, dy)
            ov = _shifted_overlaps(self._lines, rot.reshape(-1, 2, 2), disp, hp.overlap)
            ov = ov.reshape(len(self._lines), len(angles), len(lines), len(shifts)) \
                .transpose(0, 1, 3, 2).reshape(len(self._lines), -1)  # (N, A*T*L)
            per_unit = np.zeros((u, ov.shape[1]))
            have = np.flatnonzero(np.bincount(self._owner, minlength=u))
            first = np.searchsorted(self._owner, have)  # units own contiguous rows
            per_unit[have] = np.add.reduceat(ov, first, axis=0)
            line = per_unit.reshape(u, len(angles), len(shifts), len(lines)).sum(axis=3) \
                .transpose(1, 2, 0) / len(lines)
        total = 0.5 * (free + line)  # (A, T, U)
        if n_pose == len(phis) and not poses:
            return total.reshape(len(phis), u)
        per = total.reshape(len(phis), len(offs) * len(shifts), u)
        best = per.max(axis=1)
        if not poses:
            return best
        k = per.argmax(axis=1)  # (P, U), first maximum: the centre pose wins ties ...
        centre = (len(offs) // 2) * len(shifts) + len(shifts) // 2
        k = np.where(per[:, centre] >= best, centre, k)  # ... and so does the given pose
        disp = shifts[k % len(shifts)][..., ::-1].astype(float) * hp.resolution
        return best, offs[k // len(shifts)], disp

    @staticmethod
    def matched_pose(xy, phi: float, angle_offset: float, disp) -> tuple[np.ndarray, float]:
        """The robot position and rotational angle at which a unit's stored map matched
        the input (:meth:`scores_at` with ``poses``): the stored map returns to the room
        frame as from a robot there (``from_egocentric(stored, xy', phi')``).

        Parameters
        ----------
        xy : array_like, shape (2,)
            The robot's position in the map-maker's frame (m).
        phi : float
            The rotational angle given (rad).
        angle_offset : float
            The best angle offset (rad; :meth:`scores_at`).
        disp : array_like, shape (2,)
            The best displacement of the input map (m, robot frame).

        Returns
        -------
        xy : ndarray, shape (2,)
            The matched position (m, map-maker's frame).
        phi : float
            The matched rotational angle (rad).
        """
        from thesis_lib.hippocampus.frames import from_egocentric

        phi2 = float(phi) + float(angle_offset)
        xy2 = from_egocentric(-np.asarray(disp, float).reshape(1, 2), xy, phi2)[0]
        return xy2, phi2
