"""The free-space map of section 4.5.4: a 10 cm grid of unknown / free / dangerous / occupied.

Each cell also carries a *confirmed* flag (section 6.2): marks made from the robot's own
sonar are confirmed; marks recalled from the hippocampus are provisional until sonar
confirms them. The map file's ``grid`` (``docs/formats.md``) stores the marks only.

Cell (i, j) is row i, column j: its lower-left corner is
``origin + (j * resolution, i * resolution)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib.errors import InputError
from thesis_lib.jsonio import is_kind

UNKNOWN, FREE, DANGEROUS, OCCUPIED = 0, 1, 2, 3
MARKS = "?.d#"
_CODE = {c: i for i, c in enumerate(MARKS)}


@dataclass
class Grid:
    """A free-space map. ``marks`` is an ``(rows, cols)`` uint8 array of the codes above.

    Parameters
    ----------
    origin : array_like, shape (2,)
        Lower-left corner of cell (0, 0) (m, the map's frame).
    resolution : float
        Cell size (m).
    marks : array_like, shape (rows, cols)
        Mark codes (``UNKNOWN``, ``FREE``, ``DANGEROUS``, ``OCCUPIED``).
    confirmed : ndarray of bool, shape (rows, cols), optional
        Default: all True.
    """

    origin: np.ndarray
    resolution: float
    marks: np.ndarray
    confirmed: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        self.origin = np.asarray(self.origin, dtype=float)
        self.marks = np.asarray(self.marks, dtype=np.uint8)
        if self.confirmed is None:
            self.confirmed = np.ones(self.marks.shape, dtype=bool)

    @classmethod
    def empty(cls, origin, shape, resolution: float = 0.1) -> Grid:
        """An all-unknown grid of ``shape = (rows, cols)`` cells.

        Parameters
        ----------
        origin : array_like, shape (2,)
            Lower-left corner (m).
        shape : (int, int)
        resolution : float
            Cell size (m).

        Returns
        -------
        Grid
        """
        return cls(np.asarray(origin, float), resolution, np.zeros(shape, dtype=np.uint8))

    @classmethod
    def covering(cls, lo, hi, resolution: float = 0.1, margin: float = 0.5) -> Grid:
        """An all-unknown grid covering the box ``lo``-``hi`` (m) plus ``margin``.

        The origin is snapped to a multiple of ``resolution``, so grids of the same room
        line up cell for cell.

        Parameters
        ----------
        lo, hi : array_like, shape (2,)
            Corners of the box (m).
        resolution : float
            Cell size (m).
        margin : float
            Added on every side (m).

        Returns
        -------
        Grid
        """
        lo = np.floor((np.asarray(lo, float) - margin) / resolution + 1e-9) * resolution
        hi = np.asarray(hi, float) + margin
        shape = np.ceil((hi - lo) / resolution - 1e-9).astype(int)
        return cls.empty(np.round(lo, 10), (int(shape[1]), int(shape[0])), resolution)

    def like(self) -> Grid:
        """An all-unknown grid with the same geometry.

        Returns
        -------
        Grid
        """
        return Grid.empty(self.origin.copy(), self.marks.shape, self.resolution)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``.
        """
        return self.marks.shape  # type: ignore[return-value]

    def centres(self) -> np.ndarray:
        """Cell centres, ``(rows * cols, 2)`` in row-major order (m).

        Returns
        -------
        ndarray, shape (rows * cols, 2)
        """
        rows, cols = self.shape
        jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
        x = self.origin[0] + (jj.ravel() + 0.5) * self.resolution
        y = self.origin[1] + (ii.ravel() + 0.5) * self.resolution
        return np.column_stack([x, y])

    def cell_of(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row and column indices of points ``(N, 2)``, and whether each lies on the grid.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Points (m, the grid's frame).

        Returns
        -------
        i, j : ndarray of int, shape (N,)
            Row (from y) and column (from x); may lie off the grid.
        inside : ndarray of bool, shape (N,)
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        j = np.floor((p[:, 0] - self.origin[0]) / self.resolution).astype(int)
        i = np.floor((p[:, 1] - self.origin[1]) / self.resolution).astype(int)
        inside = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
        return i, j, inside

    def mark_points(self, points, mark: int, *, only_unknown: bool = False) -> None:
        """Give the cells containing ``points`` the mark ``mark``.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Points (m, the grid's frame); those off the grid are skipped.
        mark : int
            Mark code.
        only_unknown : bool
            Mark only cells still unknown.
        """
        i, j, ok = self.cell_of(points)
        i, j = i[ok], j[ok]
        if only_unknown:
            keep = self.marks[i, j] == UNKNOWN
            i, j = i[keep], j[keep]
        self.marks[i, j] = mark

    def to_json(self) -> dict:
        """The ``grid`` object of the map file format.

        Returns
        -------
        dict
            ``origin`` (m), ``resolution`` (m) and ``rows``: one string per row, one character
            of ``MARKS`` per cell.
        """
        rows = ["".join(MARKS[c] for c in row) for row in self.marks]
        return {"origin": [float(self.origin[0]), float(self.origin[1])],
                "resolution": float(self.resolution), "rows": rows}

    @classmethod
    def from_json(cls, obj, *, path=None, field: str = "grid") -> Grid:
        """Read the ``grid`` object of a map file, validating it.

        Parameters
        ----------
        obj : object
            The parsed ``grid`` object.
        path : str or Path, optional
            The file, named in errors.
        field : str
            The object's name in the file, named in errors.

        Returns
        -------
        Grid
            All cells confirmed.

        Raises
        ------
        InputError
            If a key is missing, the origin is not two numbers, the resolution not positive,
            or the rows are not strings of one length made of ``MARKS``.
        """
        if not isinstance(obj, dict):
            raise InputError("expected an object", path=path, field=field)
        for key in ("origin", "resolution", "rows"):
            if key not in obj:
                raise InputError("missing", path=path, field=f"{field}.{key}")
        origin = obj["origin"]
        if (not isinstance(origin, list) or len(origin) != 2
                or not all(is_kind(v, float) for v in origin)):
            raise InputError("expected two numbers", path=path, field=f"{field}.origin")
        res = obj["resolution"]
        if not is_kind(res, float) or res <= 0:
            raise InputError("expected a positive number", path=path,
                             field=f"{field}.resolution")
        rows = obj["rows"]
        if not isinstance(rows, list) or not all(isinstance(r, str) for r in rows):
            raise InputError("expected a list of strings", path=path, field=f"{field}.rows")
        width = len(rows[0]) if rows else 0
        marks = np.zeros((len(rows), width), dtype=np.uint8)
        for i, row in enumerate(rows):
            if len(row) != width:
                raise InputError(f"row has {len(row)} cells, row 0 has {width}", path=path,
                                 field=f"{field}.rows[{i}]")
            bad = set(row) - set(MARKS)
            if bad:
                raise InputError(f"unknown mark {sorted(bad)[0]!r} (marks are {MARKS!r})",
                                 path=path, field=f"{field}.rows[{i}]")
            marks[i] = [_CODE[c] for c in row]
        return cls(np.array(origin, float), float(res), marks)
