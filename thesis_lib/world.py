"""The environment file (``docs/formats.md``): the ground truth of a room.

Load, validate and save environments; derive the edge reflectors that walls make (free
wall ends and convex corners, section 8.2.2 and 9.3.1); build the ideal free-space map of
section 4.5.4 that map quality is judged on; draw a room.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from thesis_lib import geometry, paths
from thesis_lib.errors import InputError
from thesis_lib.jsonio import load_json, number_list, require, write_json
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, Grid

FORMAT, VERSION = "thesis-environment", 1
SURFACES = ("specular", "rough", "unknown")
ROBOT_DIAMETER = 0.25  # m, ARNE's base (4.5.1); "dangerous" is within one width (4.5.4)
GRID_RESOLUTION = 0.1  # m, the free-space map's cells (4.5.4)
_JOIN_TOL = 1e-3  # m: wall endpoints closer than this are joined


@dataclass(frozen=True)
class Wall:
    """A planar wall from ``a`` to ``b`` (m); ``surface`` is specular, rough or unknown."""

    id: str
    a: tuple[float, float]
    b: tuple[float, float]
    surface: str

    @property
    def length(self) -> float:
        """Length of the wall (m).
        """
        return float(np.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]))


@dataclass(frozen=True)
class Cylinder:
    """A column of radius ``radius`` (m) centred at ``center``: a convex reflector."""

    id: str
    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Edge:
    """A knife edge at ``position`` (m): listed in the file, or derived from walls."""

    id: str
    position: tuple[float, float]
    source: str = "listed"  # "listed", "free-end" or "convex-corner"
    walls: tuple[int, ...] = ()  # indices of the walls that make a derived edge
    sector: tuple[float, float] | None = None  # (start, width) rad it is visible from


@dataclass
class Environment:
    """A room: walls, cylinders, listed edges, start poses and the water-maze goal.

    All coordinates are in the room frame (m); headings in rad.

    Parameters
    ----------
    name, description : str
    walls : list of Wall
    cylinders : list of Cylinder
    edges : list of Edge
        The edges listed in the file (not those walls make: :meth:`edge_reflectors`).
    starts : list of (float, float, float)
        Start poses ``(x, y, heading)`` (m, rad).
    goal : (float, float), optional
        The water-maze goal (m).
    goal_radius : float, optional
        Its radius (m).
    path : Path, optional
        The file it was read from.
    """

    name: str
    description: str
    walls: list[Wall]
    cylinders: list[Cylinder] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)
    starts: list[tuple[float, float, float]] = field(default_factory=list)
    goal: tuple[float, float] | None = None
    goal_radius: float | None = None
    path: Path | None = None

    # ---- array views -------------------------------------------------------------------
    @property
    def wall_a(self) -> np.ndarray:
        """Start points of the walls, shape (W, 2) (m, room frame).
        """
        return np.array([w.a for w in self.walls], dtype=float).reshape(-1, 2)

    @property
    def wall_b(self) -> np.ndarray:
        """End points of the walls, shape (W, 2) (m, room frame).
        """
        return np.array([w.b for w in self.walls], dtype=float).reshape(-1, 2)

    @property
    def wall_specular(self) -> np.ndarray:
        """Whether each wall is specular, shape (W,) bool.
        """
        return np.array([w.surface == "specular" for w in self.walls], dtype=bool)

    @property
    def cylinder_centers(self) -> np.ndarray:
        """Centres of the cylinders, shape (C, 2) (m, room frame).
        """
        return np.array([c.center for c in self.cylinders], dtype=float).reshape(-1, 2)

    @property
    def cylinder_radii(self) -> np.ndarray:
        """Radii of the cylinders, shape (C,) (m).
        """
        return np.array([c.radius for c in self.cylinders], dtype=float)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower-left and upper-right corners of the box around every feature (m).

        Returns
        -------
        lo, hi : ndarray, shape (2,)
            ``(x, y)`` of the corners (m, room frame).
        """
        pts = [self.wall_a, self.wall_b]
        if self.cylinders:
            r = self.cylinder_radii[:, None]
            pts += [self.cylinder_centers - r, self.cylinder_centers + r]
        if self.edges:
            pts.append(np.array([e.position for e in self.edges], float))
        allp = np.vstack(pts)
        return allp.min(axis=0), allp.max(axis=0)

    # ---- derived features --------------------------------------------------------------
    def edge_reflectors(self) -> list[Edge]:
        """Every edge reflector: listed edges, free wall ends and convex corners.

        A wall end is *free* when no other wall touches it. Where walls meet, the corner
        is convex from inside any angular gap between them wider than pi; it acts as an
        edge for a sensor in that gap, if that side of the corner is open space.

        Returns
        -------
        list of Edge
            The listed edges first, then the derived ones (``source`` ``free-end`` or
            ``convex-corner``, with the ``walls`` that make them and the ``sector``
            ``(start, width)`` (rad, room frame) they are seen from).
        """
        out = list(self.edges)
        a, b = self.wall_a, self.wall_b
        if len(self.walls) == 0:
            return out
        ends = np.vstack([a, b])
        n = len(self.walls)
        reach = self._reachable_fine()
        done = np.zeros(2 * n, dtype=bool)
        for k in range(2 * n):
            if done[k]:
                continue
            p = ends[k]
            same = np.flatnonzero(np.hypot(*(ends - p).T) < _JOIN_TOL)
            done[same] = True
            wall_ids = sorted({int(s % n) for s in same})
            # a T-junction: this end touches the interior of another wall
            others = [w for w in range(n) if w not in wall_ids]
            if others:
                dist = geometry.point_segment_distance(p[None], a[others], b[others])[0]
                if np.any(dist < _JOIN_TOL):
                    continue
            # directions from the corner along each wall that meets here
            dirs = []
            for s in same:
                w = int(s % n)
                far = b[w] if s < n else a[w]
                dirs.append(np.arctan2(far[1] - p[1], far[0] - p[0]))
            dirs = np.sort(geometry.wrap_angle(np.array(dirs)))
            gaps = np.diff(np.concatenate([dirs, dirs[:1] + geometry.TWO_PI]))
            for g_start, g in zip(dirs, gaps, strict=True):
                if g <= np.pi + 1e-6:
                    continue
                mid = g_start + g / 2
                probe = p + 0.05 * geometry.unit(mid)
                if reach is not None and not reach(probe):
                    continue
                kind = "free-end" if len(same) == 1 else "convex-corner"
                ident = "+".join(self.walls[w].id for w in wall_ids)
                out.append(Edge(f"{ident}:{'a' if k < n else 'b'}" if kind == "free-end"
                                else f"{ident}:corner", (float(p[0]), float(p[1])), kind,
                                tuple(wall_ids), (float(g_start), float(g))))
        return out

    def _reachable_fine(self, resolution: float = 0.02):
        """A test ``f(point) -> bool``: is the point in the open space of the room?

        Open space is the connected region, on a fine grid, that holds the start poses
        (or the centre of the room's box when it lists none).
        """
        lo, hi = self.bounds()
        g = Grid.covering(lo, hi, resolution, margin=0.2)
        centres = g.centres()
        blocked = np.zeros(len(centres), dtype=bool)
        if self.walls:
            d = geometry.point_segment_distance(centres, self.wall_a, self.wall_b)
            blocked |= (d < 0.75 * resolution).any(axis=1)
        if self.cylinders:
            d = np.hypot(*(centres[:, None, :] - self.cylinder_centers[None]).transpose(2, 0, 1))
            blocked |= (d < self.cylinder_radii[None] + 0.75 * resolution).any(axis=1)
        blocked = blocked.reshape(g.shape)
        from scipy import ndimage  # impl.: loaded on use, not by every command

        labels, _ = ndimage.label(~blocked)
        seeds = [s[:2] for s in self.starts] or [(lo + hi) / 2]
        i, j, ok = g.cell_of(np.array(seeds, float))
        keep = {int(labels[ii, jj]) for ii, jj, o in zip(i, j, ok, strict=True) if o}
        keep.discard(0)
        if not keep:
            return None
        region = np.isin(labels, sorted(keep))

        def inside(point) -> bool:
            ii, jj, o = g.cell_of(np.asarray(point, float)[None])
            return bool(o[0] and region[ii[0], jj[0]])

        return inside

    # ---- the ideal free-space map ------------------------------------------------------
    def ideal_grid(self, resolution: float = GRID_RESOLUTION,
                   danger: float = ROBOT_DIAMETER) -> Grid:
        """The ideal free-space map (4.5.4, 4.5.6) the operator would enter.

        Cells containing a feature are occupied; cells of the room's open space within
        ``danger`` (one ARNE width) of a feature are dangerous; the rest of the open space
        is free; everything outside the room stays unknown.

        Parameters
        ----------
        resolution : float
            Cell size (m).
        danger : float
            Distance from a feature within which open space is dangerous (m).

        Returns
        -------
        Grid
            Covering the room's box (room frame), marks ``FREE``, ``DANGEROUS``, ``OCCUPIED``
            or unknown.
        """
        lo, hi = self.bounds()
        g = Grid.covering(lo, hi, resolution)
        occupied = np.zeros(g.shape, dtype=bool)
        for pts in self._feature_samples(resolution / 4):
            i, j, ok = g.cell_of(pts)
            occupied[i[ok], j[ok]] = True
        centres = g.centres()
        dist = self.distance_to_features(centres).reshape(g.shape)
        # open space: connected to a start through cells not occupied
        from scipy import ndimage

        labels, _ = ndimage.label(~occupied)
        seeds = np.array([s[:2] for s in self.starts] or [(lo + hi) / 2], float)
        i, j, ok = g.cell_of(seeds)
        keep = sorted({int(labels[a, b]) for a, b, o in zip(i, j, ok, strict=True) if o} - {0})
        open_space = np.isin(labels, keep)
        g.marks[open_space] = FREE
        g.marks[open_space & (dist < danger)] = DANGEROUS
        g.marks[occupied] = OCCUPIED
        return g

    def _feature_samples(self, step: float) -> list[np.ndarray]:
        out = []
        for w in self.walls:
            n = max(2, int(np.ceil(w.length / step)) + 1)
            s = np.linspace(0.0, 1.0, n)[:, None]
            out.append(np.asarray(w.a) + s * (np.asarray(w.b) - np.asarray(w.a)))
        for c in self.cylinders:
            n = max(8, int(np.ceil(2 * np.pi * c.radius / step)))
            out.append(np.asarray(c.center) + c.radius * geometry.unit(
                np.linspace(0, geometry.TWO_PI, n, endpoint=False)))
            out.append(np.asarray(c.center)[None])
        for e in self.edges:
            out.append(np.asarray(e.position, float)[None])
        return out

    def distance_to_features(self, points) -> np.ndarray:
        """Distance (m) from each point ``(N, 2)`` to the nearest wall, cylinder or edge.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Points (m, room frame).

        Returns
        -------
        ndarray, shape (N,)
            Distance (m); to a cylinder's surface, not its centre; ``inf`` with no features.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        best = np.full(len(p), np.inf)
        if self.walls:
            best = np.minimum(best, geometry.point_segment_distance(
                p, self.wall_a, self.wall_b).min(axis=1))
        if self.cylinders:
            d = np.hypot(*(p[:, None, :] - self.cylinder_centers[None]).transpose(2, 0, 1))
            best = np.minimum(best, np.abs(d - self.cylinder_radii[None]).min(axis=1))
        if self.edges:
            e = np.array([x.position for x in self.edges], float)
            best = np.minimum(best, np.hypot(*(p[:, None, :] - e[None]).transpose(2, 0, 1))
                              .min(axis=1))
        return best

    # ---- serialisation -----------------------------------------------------------------
    def to_json(self) -> dict:
        """The environment file's JSON object (``docs/formats.md``).

        Returns
        -------
        dict
        """
        feats: list[dict] = []
        for w in self.walls:
            feats.append({"id": w.id, "kind": "wall", "surface": w.surface,
                          "a": list(w.a), "b": list(w.b)})
        for c in self.cylinders:
            feats.append({"id": c.id, "kind": "cylinder", "center": list(c.center),
                          "radius": c.radius})
        for e in self.edges:
            feats.append({"id": e.id, "kind": "edge", "position": list(e.position)})
        obj = {"format": FORMAT, "version": VERSION, "name": self.name,
               "description": self.description, "features": feats}
        if self.starts:
            obj["starts"] = [list(s) for s in self.starts]
        if self.goal is not None:
            obj["goal"] = list(self.goal)
            if self.goal_radius is not None:
                obj["goal_radius"] = self.goal_radius
        return obj

    def save(self, path: str | Path) -> None:
        """Write the environment file (``docs/formats.md``).

        Parameters
        ----------
        path : str or Path
        """
        write_json(path, self.to_json())

    def summary(self) -> dict:
        """Counts and sizes of the room, for ``thesis env`` and reports.

        Returns
        -------
        dict
            ``name``; counts of ``walls``, ``specular_walls``, ``rough_walls``, ``cylinders``,
            ``edges_listed``, ``edge_reflectors``, ``starts``; ``wall_length_m``,
            ``width_m``, ``height_m`` (m) and ``free_area_m2`` (m^2, free cells of
            :meth:`ideal_grid`), rounded to 3 decimals; ``has_goal``.
        """
        lo, hi = self.bounds()
        grid = self.ideal_grid()
        refl = self.edge_reflectors()
        return {
            "name": self.name,
            "walls": len(self.walls),
            "specular_walls": int(self.wall_specular.sum()),
            "rough_walls": sum(w.surface == "rough" for w in self.walls),
            "wall_length_m": round(sum(w.length for w in self.walls), 3),
            "cylinders": len(self.cylinders),
            "edges_listed": len(self.edges),
            "edge_reflectors": len(refl),
            "starts": len(self.starts),
            "width_m": round(float(hi[0] - lo[0]), 3),
            "height_m": round(float(hi[1] - lo[1]), 3),
            "free_area_m2": round(float((grid.marks == FREE).sum()) * grid.resolution ** 2, 3),
            "has_goal": self.goal is not None,
        }


def resolve(env: str | Path) -> Path:
    """The file of ``ENV``: a bundled environment's name, or a path to a file.

    Parameters
    ----------
    env : str or Path
        A bundled name (``walls``) or a path (anything ending ``.json``, holding a ``/``,
        or an existing file).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``env`` is a name with no bundled environment.
    """
    p = Path(env)
    # a file, not a folder: `walls` means the bundled room even beside a folder `walls/`
    if p.suffix == ".json" or p.is_file() or "/" in str(env):
        return p
    bundled = paths.environment_path(str(env))
    if not bundled.exists():
        names = ", ".join(bundled_names()) or "none"
        raise InputError(f"no bundled environment '{env}' (bundled: {names})",
                         path=paths.relative(bundled))
    return bundled


def bundled_names() -> list[str]:
    """Names of the bundled environments, sorted.

    Returns
    -------
    list of str
    """
    return sorted(p.stem for p in paths.ENVIRONMENTS.glob("*.json"))


def load_environment(env: str | Path) -> Environment:
    """Load and validate an environment by bundled name or path (formats.md).

    Parameters
    ----------
    env : str or Path
        A bundled name or a path (:func:`resolve`).

    Returns
    -------
    Environment

    Raises
    ------
    InputError
        If the file is missing or invalid (:func:`parse_environment`).
    """
    path = resolve(env)
    return parse_environment(load_json(path), path=path)


def parse_environment(obj, *, path=None) -> Environment:
    """Validate a parsed environment object; every problem names ``path`` and the field.

    Parameters
    ----------
    obj : object
        A parsed JSON value.
    path : str or Path, optional
        The file it came from, named in errors and kept as ``Environment.path``.

    Returns
    -------
    Environment

    Raises
    ------
    InputError
        If the object is not an environment of this format and version, or a feature,
        start, goal or goal radius is malformed (duplicate id, unknown kind or surface,
        zero-length wall, non-positive radius, no features at all).
    """
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object at the top level", path=path)
    fmt = require(obj, "format", str, path=path, field="")
    if fmt != FORMAT:
        raise InputError(f"expected {FORMAT!r}, got {fmt!r}", path=path, field="format")
    ver = require(obj, "version", int, path=path, field="")
    if ver != VERSION:
        raise InputError(f"unsupported version {ver} (this reader knows {VERSION})",
                         path=path, field="version")
    name = require(obj, "name", str, path=path, field="")
    if not name:
        raise InputError("must not be empty", path=path, field="name")
    description = obj.get("description", "")
    if not isinstance(description, str):
        raise InputError("expected a string", path=path, field="description")
    feats = require(obj, "features", list, path=path, field="")
    walls, cyls, edges = [], [], []
    seen: set[str] = set()
    for k, f in enumerate(feats):
        fld = f"features[{k}]"
        if not isinstance(f, dict):
            raise InputError("expected an object", path=path, field=fld)
        kind = require(f, "kind", str, path=path, field=fld)
        ident = f.get("id", f"{kind}{k}")
        if not isinstance(ident, str):
            raise InputError("expected a string", path=path, field=f"{fld}.id")
        if ident in seen:
            raise InputError(f"duplicate id {ident!r}", path=path, field=f"{fld}.id")
        seen.add(ident)
        if kind == "wall":
            a = number_list(require(f, "a", list, path=path, field=fld), 2, path=path,
                            field=f"{fld}.a")
            b = number_list(require(f, "b", list, path=path, field=fld), 2, path=path,
                            field=f"{fld}.b")
            surface = require(f, "surface", str, path=path, field=fld)
            if surface not in SURFACES:
                raise InputError(f"expected one of {', '.join(SURFACES)}, got {surface!r}",
                                 path=path, field=f"{fld}.surface")
            if np.hypot(b[0] - a[0], b[1] - a[1]) < _JOIN_TOL:
                raise InputError("wall has zero length (a and b coincide)", path=path,
                                 field=f"{fld}.b")
            walls.append(Wall(ident, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])),
                              surface))
        elif kind == "cylinder":
            c = number_list(require(f, "center", list, path=path, field=fld), 2, path=path,
                            field=f"{fld}.center")
            r = require(f, "radius", float, path=path, field=fld)
            if not r > 0:
                raise InputError(f"radius must be positive, got {r}", path=path,
                                 field=f"{fld}.radius")
            cyls.append(Cylinder(ident, (float(c[0]), float(c[1])), float(r)))
        elif kind == "edge":
            p = number_list(require(f, "position", list, path=path, field=fld), 2,
                            path=path, field=f"{fld}.position")
            edges.append(Edge(ident, (float(p[0]), float(p[1]))))
        else:
            raise InputError(f"unknown kind {kind!r} (wall, cylinder or edge)", path=path,
                             field=f"{fld}.kind")
    if not (walls or cyls or edges):
        raise InputError("an environment needs at least one feature", path=path,
                         field="features")
    starts = []
    if "starts" in obj:
        if not isinstance(obj["starts"], list):
            raise InputError("expected a list of poses", path=path, field="starts")
        for k, s in enumerate(obj["starts"]):
            number_list(s, 3, path=path, field=f"starts[{k}]")
            starts.append((float(s[0]), float(s[1]), float(s[2])))
    goal = goal_radius = None
    if "goal" in obj:
        g = number_list(obj["goal"], 2, path=path, field="goal")
        goal = (float(g[0]), float(g[1]))
    if "goal_radius" in obj:
        goal_radius = require(obj, "goal_radius", float, path=path, field="")
        if not goal_radius > 0:
            raise InputError("must be positive", path=path, field="goal_radius")
        goal_radius = float(goal_radius)
    return Environment(name, description, walls, cyls, edges, starts, goal, goal_radius,
                       None if path is None else Path(path))
