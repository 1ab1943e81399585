"""The map file (``docs/formats.md``): what every mapping method outputs.

A :class:`SonarMap` holds line and point features (walls with a surface, edges) and the
free-space grid. Every mapper's ``build_map(scans, ...)`` returns one; ``thesis map``
writes it, ``thesis quality`` reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from thesis_lib.errors import InputError
from thesis_lib.jsonio import load_json, number_list, require, write_json
from thesis_lib.mapping.grid import Grid

FORMAT, VERSION = "sonar-map", 1
MAX_EXTENT = 1.0e4  # m: physical bound on every coordinate (as in traces)
RESOLUTION_BOUNDS = (1.0e-3, 10.0)  # m: a grid cell from 1 mm to 10 m
SURFACES = ("specular", "rough", "unknown")


@dataclass
class SonarMap:
    """A map: ``features`` as format dicts, and the free-space ``grid`` (or None).

    Parameters
    ----------
    method : str
        The mapping method that made it.
    scans : int
        Scans it was built from.
    features : list of dict
        ``wall`` (``a``, ``b`` in m, ``surface``) and ``edge`` (``position`` in m) dicts,
        room or map frame as the scans' poses.
    grid : Grid, optional
    extra : dict
    """

    method: str
    scans: int
    features: list[dict] = field(default_factory=list)
    grid: Grid | None = None
    extra: dict = field(default_factory=dict)  # optional keys a method adds

    @property
    def walls(self) -> list[dict]:
        """The wall feature dicts.
        """
        return [f for f in self.features if f["kind"] == "wall"]

    @property
    def edges(self) -> list[dict]:
        """The edge feature dicts.
        """
        return [f for f in self.features if f["kind"] == "edge"]

    def wall_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Endpoints ``a, b`` of the mapped walls as ``(K, 2)`` arrays (m).

        Returns
        -------
        a, b : ndarray, shape (K, 2)
        """
        w = self.walls
        a = np.array([f["a"] for f in w], float).reshape(-1, 2)
        b = np.array([f["b"] for f in w], float).reshape(-1, 2)
        return a, b

    def edge_array(self) -> np.ndarray:
        """Positions of the mapped edges, shape (K, 2) (m).

        Returns
        -------
        ndarray, shape (K, 2)
        """
        return np.array([f["position"] for f in self.edges], float).reshape(-1, 2)

    def to_json(self) -> dict:
        """The map file's JSON object (``docs/formats.md``), coordinates rounded to 5 decimals.

        Returns
        -------
        dict
        """
        obj = {"format": FORMAT, "version": VERSION, "method": self.method,
               "scans": int(self.scans), "features": [_round_feature(f) for f in self.features]}
        if self.grid is not None:
            obj["grid"] = self.grid.to_json()
        obj.update(self.extra)
        return obj

    def save(self, path: str | Path) -> None:
        """Write the map file (compact JSON).

        Parameters
        ----------
        path : str or Path
        """
        write_json(path, self.to_json(), indent=None)


def wall(a, b, surface: str = "unknown") -> dict:
    """A wall feature dict.

    Parameters
    ----------
    a, b : array_like, shape (2,)
        Endpoints (m).
    surface : str
        ``specular``, ``rough`` or ``unknown``.

    Returns
    -------
    dict
    """
    return {"kind": "wall", "surface": surface, "a": [float(a[0]), float(a[1])],
            "b": [float(b[0]), float(b[1])]}


def edge(position) -> dict:
    """An edge (point) feature dict.

    Parameters
    ----------
    position : array_like, shape (2,)
        Position (m).

    Returns
    -------
    dict
    """
    return {"kind": "edge", "position": [float(position[0]), float(position[1])]}


def _round_feature(f: dict) -> dict:
    out = dict(f)
    for key in ("a", "b", "position"):
        if key in out:
            out[key] = [round(float(v), 5) + 0.0 for v in out[key]]
    return out


def load_map(path: str | Path) -> SonarMap:
    """Read and validate a map file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    SonarMap

    Raises
    ------
    InputError
        If the file is not a map of this format and version, a feature is malformed or
        of unknown kind or surface, a coordinate lies beyond :data:`MAX_EXTENT`, or the
        grid is invalid or its resolution outside :data:`RESOLUTION_BOUNDS`.
    """
    path = Path(path)
    obj = load_json(path)
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object", path=path)
    fmt = require(obj, "format", str, path=path, field="")
    if fmt != FORMAT:
        raise InputError(f"expected {FORMAT!r}, got {fmt!r}", path=path, field="format")
    ver = require(obj, "version", int, path=path, field="")
    if ver != VERSION:
        raise InputError(f"unsupported version {ver}", path=path, field="version")
    method = require(obj, "method", str, path=path, field="")
    scans = obj.get("scans", 0)
    if not isinstance(scans, int) or isinstance(scans, bool) or scans < 0:
        raise InputError("expected a non-negative integer", path=path, field="scans")
    feats = []
    for k, f in enumerate(require(obj, "features", list, path=path, field="")):
        fld = f"features[{k}]"
        kind = require(f, "kind", str, path=path, field=fld)
        if kind == "wall":
            a = number_list(require(f, "a", list, path=path, field=fld), 2, path=path,
                            field=f"{fld}.a")
            b = number_list(require(f, "b", list, path=path, field=fld), 2, path=path,
                            field=f"{fld}.b")
            surface = f.get("surface", "unknown")
            if surface not in SURFACES:
                raise InputError(f"expected one of {', '.join(SURFACES)}", path=path,
                                 field=f"{fld}.surface")
            _within(a, path, f"{fld}.a")
            _within(b, path, f"{fld}.b")
            feats.append(wall(a, b, surface))
        elif kind == "edge":
            p = number_list(require(f, "position", list, path=path, field=fld), 2,
                            path=path, field=f"{fld}.position")
            _within(p, path, f"{fld}.position")
            feats.append(edge(p))
        else:
            raise InputError(f"unknown kind {kind!r} (wall or edge)", path=path,
                             field=f"{fld}.kind")
    grid = None
    if obj.get("grid") is not None:
        grid = Grid.from_json(obj["grid"], path=path)
        _within(list(grid.origin), path, "grid.origin")
        lo, hi = RESOLUTION_BOUNDS
        if not lo <= grid.resolution <= hi:
            raise InputError(f"{grid.resolution!r} m is outside {lo:g}..{hi:g} m", path=path,
                             field="grid.resolution")
    extra = {k: v for k, v in obj.items()
             if k not in ("format", "version", "method", "scans", "features", "grid")}
    return SonarMap(method, scans, feats, grid, extra)


def _within(values, path, field: str) -> None:
    """Physical bounds: a coordinate within :data:`MAX_EXTENT` of the origin."""
    for i, v in enumerate(values):
        if abs(v) > MAX_EXTENT:
            raise InputError(f"{v!r} m is more than {MAX_EXTENT:g} m from the origin",
                             path=path, field=f"{field}[{i}]")
