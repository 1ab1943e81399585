"""The coordinate conversion of section 6.1.3 and the goal camera of 6.1.2.

The map-maker (Lee and Recce's software, 4.5) works in its own allocentric frame: the
odometry frame of the run, which begins at the robot's start pose, so it differs from run
to run. Before a map reaches the simulated hippocampus it is "translated to robot-centred
coordinates, rotated by an angle corresponding to the robot's heading direction relative
to a fixed allocentric bearing" (6.2). A point ``p`` of the map, seen from a robot at
``(x, y, theta)``, is ``R(-theta) (p - xy)`` in robot coordinates; rotating that by the
head-direction angle ``h = theta + phi`` gives ``q = R(phi) (p - xy)``. ``phi`` -- the
*rotational angle* of 6.3 -- is constant within a run once found, so every map stored in
one room has the same orientation whatever the robot's start heading.

The free-space map goes over as cells of a robot-centred 10 cm lattice: cell ``(i, j)``
covers ``j * res <= qx < (j + 1) * res`` and ``i * res <= qy < (i + 1) * res``. Each
lattice cell takes the mark of the map-maker cell under its centre (nearest-neighbour
resampling, so a rotated map has no holes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.grid import UNKNOWN, Grid


@dataclass
class LocalMap:
    """A map in robot-centred, head-direction-oriented coordinates (6.1.3, 6.2.1).

    ``lines`` ``(L, 2, 2)`` line features (m); ``cells`` ``(K, 2)`` int lattice indices
    ``(i, j)`` of the marked free-space cells and ``marks`` ``(K,)`` their marks (free,
    dangerous, occupied); ``goal`` ``(2,)`` (m) or None.
    """

    lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    marks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    goal: np.ndarray | None = None

    @property
    def n_lines(self) -> int:
        """Number of line features.
        """
        return len(self.lines)


def to_egocentric(points, xy, phi: float) -> np.ndarray:
    """Map-frame points ``(N, 2)`` to robot-centred coordinates rotated by ``phi`` (6.1.3).

    ``q = R(phi) (p - xy)``; ``xy`` is the robot's position (m), ``phi`` the rotational
    angle (rad) between the map-maker's frame and the room's stored orientation.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Points in the map-maker's frame (m).
    xy : array_like, shape (2,)
        The robot's position in that frame (m).
    phi : float
        The rotational angle (rad).

    Returns
    -------
    ndarray, shape (N, 2)
        Robot-centred, head-direction-oriented coordinates (m).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return (p - np.asarray(xy, float)) @ geometry.rotation(phi).T


def from_egocentric(points, xy, phi: float) -> np.ndarray:
    """The inverse of :func:`to_egocentric`: ``p = xy + R(-phi) q`` (m).

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Robot-centred, head-direction-oriented points (m).
    xy : array_like, shape (2,)
        The robot's position in the map-maker's frame (m).
    phi : float
        The rotational angle (rad).

    Returns
    -------
    ndarray, shape (N, 2)
        Points in the map-maker's frame (m).
    """
    q = np.asarray(points, dtype=float).reshape(-1, 2)
    return q @ geometry.rotation(-phi).T + np.asarray(xy, float)


def lattice_centres(cells, resolution: float) -> np.ndarray:
    """Centres (m) of robot-centred lattice cells ``(K, 2)`` given as ``(i, j)``.

    Parameters
    ----------
    cells : array_like of int, shape (K, 2)
        Lattice indices ``(i, j)``: ``i`` along y, ``j`` along x.
    resolution : float
        Lattice cell size (m).

    Returns
    -------
    ndarray, shape (K, 2)
        ``(x, y)`` robot-centred (m).
    """
    c = np.asarray(cells, dtype=float).reshape(-1, 2)
    return np.column_stack([(c[:, 1] + 0.5) * resolution, (c[:, 0] + 0.5) * resolution])


def egocentric_map(lines, grid: Grid | None, goal, xy, phi: float,
                   resolution: float, window: float) -> LocalMap:
    """The map-maker's map as the hippocampus receives it (section 6.1.3).

    Parameters
    ----------
    lines : (L, 2, 2) array
        Line features in the map-maker's frame (m).
    grid : Grid or None
        The free-space map in the map-maker's frame.
    goal : (2,) array or None
        The goal position in the map-maker's frame (m).
    xy : (2,)
        The robot's position in the map-maker's frame (m).
    phi : float
        The rotational angle (rad).
    resolution, window : float
        Lattice cell size and half-width of the square kept around the robot (m;
        ``HippocampusParams.resolution`` and ``window``).

    Returns
    -------
    LocalMap
        The lines, marked lattice cells and goal in robot-centred coordinates rotated by
        ``phi``.
    """
    lines = np.asarray(lines, dtype=float).reshape(-1, 2, 2)
    ego_lines = to_egocentric(lines.reshape(-1, 2), xy, phi).reshape(-1, 2, 2)
    cells, marks = egocentric_cells(grid, xy, [phi], resolution, window)[0]
    g = None if goal is None else to_egocentric(goal, xy, phi)[0]
    return LocalMap(ego_lines, cells, marks, g)


def egocentric_cells(grid: Grid | None, xy, phis, resolution: float,
                     window: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The free-space map on the robot-centred lattice for each rotational angle in
    ``phis`` (6.1.3): a list of ``(cells (K, 2) int, marks (K,))``, one per angle.

    Each lattice cell within ``window`` (m) takes the mark of the map cell under its
    centre; only marked cells are kept.

    Parameters
    ----------
    grid : Grid or None
        The free-space map in the map-maker's frame; None or all unknown gives empty sets.
    xy : array_like, shape (2,)
        The robot's position in the map-maker's frame (m).
    phis : sequence of float
        Rotational angles (rad).
    resolution : float
        Lattice cell size (m).
    window : float
        Half-width of the square of lattice cells considered (m).

    Returns
    -------
    list of (ndarray, ndarray)
        Per angle, ``cells`` (K, 2) int lattice indices ``(i, j)`` and ``marks`` (K,)
        uint8.
    """
    empty = (np.zeros((0, 2), np.int64), np.zeros(0, np.uint8))
    if grid is None or grid.marks.size == 0 or not (grid.marks != UNKNOWN).any():
        return [empty for _ in phis]
    v = grid.centres()[grid.marks.ravel() != UNKNOWN] - np.asarray(xy, float)
    lim = int(np.ceil(window / resolution))
    reach = float(np.hypot(v[:, 0], v[:, 1]).max()) + 2.0 * resolution
    n = min(lim, int(np.ceil(reach / resolution)))
    k = np.arange(-n, n)
    jj, ii = np.meshgrid(k, k)
    cand = np.column_stack([ii.ravel(), jj.ravel()]).astype(np.int64)
    c = lattice_centres(cand, resolution)
    out = []
    for phi in phis:
        gi, gj, ok = grid.cell_of(from_egocentric(c, xy, float(phi)))
        m = np.zeros(len(cand), np.uint8)
        m[ok] = grid.marks[gi[ok], gj[ok]]
        keep = m != UNKNOWN
        out.append((cand[keep], m[keep]))
    return out


def room_map(local: LocalMap, xy, phi: float, resolution: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """A stored map turned back to the map-maker's (room) frame (section 6.2.1).

    Returns ``(lines (L, 2, 2), cell centres (K, 2), marks (K,), goal (2,) or None)``,
    all in metres in the map-maker's frame of a robot at ``xy`` with rotational angle
    ``phi``.

    Parameters
    ----------
    local : LocalMap
        A map in robot-centred coordinates.
    xy : array_like, shape (2,)
        The robot's position in the map-maker's frame (m).
    phi : float
        The rotational angle (rad).
    resolution : float
        The lattice cell size ``local`` was made with (m).

    Returns
    -------
    lines : ndarray, shape (L, 2, 2)
    centres : ndarray, shape (K, 2)
        Centres of the marked lattice cells (m).
    marks : ndarray, shape (K,)
    goal : ndarray, shape (2,), or None
    """
    lines = from_egocentric(local.lines.reshape(-1, 2), xy, phi).reshape(-1, 2, 2)
    centres = from_egocentric(lattice_centres(local.cells, resolution), xy, phi)
    goal = None if local.goal is None else from_egocentric(local.goal, xy, phi)[0]
    return lines, centres, local.marks.copy(), goal


# ---- the overhead camera (6.1.2) ----------------------------------------------------------
@dataclass(frozen=True)
class CameraParams:
    """The goal camera (6.1.2): it sees the robot's light when the robot is under it."""

    brightness: int = 255  # the maximum brightness reported when the robot is seen
    threshold: int = 128  # the "simple thresholding of the maximum brightness" (6, intro)
    # m, the camera's field: it sees the bulb on ARNE's axis (figure 4.2) when the axis is
    # within this radius of the spot under it. The thesis gives no figure; an overhead
    # camera's view of a bulb 0.25 m wide or more is plausible (our choice). None: the
    # room's ``goal_radius``
    radius: float | None = 0.25


def camera_sees(p, q, goal, radius: float) -> bool:
    """Whether the robot's centre, moving straight from ``p`` to ``q`` (m), passes within
    ``radius`` (m) of the camera's spot ``goal``: the overhead camera watches all the time.

    Parameters
    ----------
    p, q : array_like
        Start and end poses or positions of the move (m, room frame; only ``x, y`` used).
    goal : array_like, shape (2,), or None
        The spot under the camera (m, room frame); None: no camera.
    radius : float
        The camera's field (m).

    Returns
    -------
    bool
    """
    if goal is None:
        return False
    d = geometry.point_segment_distance(np.asarray(goal, float)[None],
                                        np.asarray(p, float)[None, :2],
                                        np.asarray(q, float)[None, :2])
    return bool(d[0, 0] <= radius)
