"""Feature-map helpers of Lee and Recce's map-maker (4.5.3) and its line merging (6.1.1).

A feature keeps the list of sonar reflection points ascribed to it; its geometry is
recomputed from that list: a point feature sits at the barycentre of its points, a line
feature is the regression line through them with endpoints at the extremal projections
(4.5.3). Lines that could be the same wall are merged by the ``overlap`` function of
figure 6.1, recursively. Chapter 6's simulated hippocampus reuses :func:`overlap`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry


@dataclass(frozen=True)
class OverlapParams:
    """Constants of the overlap function and of line merging (figure 6.1, 6.1.1)."""

    C: float = float(np.radians(10.0))  # rad, angle scale (figure 6.1: 10 degrees)
    D: float = 0.2  # m, endpoint-offset scale (figure 6.1: 200 mm)
    merge_threshold: float = 0.3  # lines merge above this overlap (6.1.1)


def overlap(l, m, params: OverlapParams = OverlapParams()) -> float:
    """``overlap(l, m) = omega * exp(-theta^2 / C^2 - (d1 + d2)^2 / D^2)`` (figure 6.1).

    ``l`` and ``m`` are segments ``[[x0, y0], [x1, y1]]`` (m). ``omega`` is the fraction of
    line ``m`` overlapped by the projection of line ``l`` onto it; ``d1``, ``d2`` are the
    distances (m) from the endpoints of ``l`` to the infinite line through ``m``;
    ``theta`` (rad, in ``[0, pi/2]``) is the angle between the lines.

    Parameters
    ----------
    l, m : array_like, shape (2, 2)
        Segments (m), one frame.
    params : OverlapParams
        ``C`` (rad) and ``D`` (m).

    Returns
    -------
    float
        In [0, 1]; 0 if ``m`` has zero length.

    Examples
    --------
    >>> overlap([[0, 0], [1, 0]], [[0, 0], [2, 0]])
    0.5
    >>> round(overlap([[0, 0], [2, 0]], [[0, 0], [1, 0]]), 6)
    1.0
    """
    l = np.asarray(l, dtype=float)
    m = np.asarray(m, dtype=float)
    e = m[1] - m[0]
    length2 = float(e @ e)
    if length2 <= 0.0:
        return 0.0
    s = (l - m[0]) @ e / length2  # positions of l's endpoints along m, 0..1 on m
    omega = max(0.0, min(1.0, s.max()) - max(0.0, s.min()))
    normal = np.array([-e[1], e[0]]) / np.sqrt(length2)
    d1, d2 = np.abs((l - m[0]) @ normal)
    fl = l[1] - l[0]
    theta = abs(float(geometry.wrap_angle(np.arctan2(fl[1], fl[0]) - np.arctan2(e[1], e[0]))))
    theta = min(theta, np.pi - theta)
    return float(omega * np.exp(-theta ** 2 / params.C ** 2 - (d1 + d2) ** 2 / params.D ** 2))


def mutual_overlap(l, m, params: OverlapParams = OverlapParams()) -> float:
    """The larger of ``overlap(l, m)`` and ``overlap(m, l)``: the merging criterion.

    6.1.1 is cut at a page break where it says which line's fraction counts; we take the
    larger, so a short new line lying on a long old one merges with it.

    Parameters
    ----------
    l, m : array_like, shape (2, 2)
        Segments (m), one frame.
    params : OverlapParams

    Returns
    -------
    float
    """
    return max(overlap(l, m, params), overlap(m, l, params))


def fit_line(points, prior_normal: float | None = None,
             min_spread: float = 0.1) -> tuple[np.ndarray, np.ndarray, float]:
    """The line through reflection points (4.5.3): ``(a, b, normal_angle)``.

    Orthogonal (total least squares) regression, so that walls of any direction fit; the
    endpoints ``a``, ``b`` are the extremal projections of the points onto the line. When
    the points spread less than ``min_spread`` (m) along their principal direction (the
    robot saw the wall only head-on) their direction means nothing, and the line keeps
    the normal ``prior_normal`` (rad) of its previous geometry. ``normal_angle`` is the
    direction of the line's unit normal (rad); its sign is arbitrary.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Reflection points (m, map frame).
    prior_normal : float, optional
        Normal angle kept when the points spread too little (rad).
    min_spread : float
        Least spread along the line that fixes its direction (m).

    Returns
    -------
    a, b : ndarray, shape (2,)
        Endpoints (m).
    normal_angle : float
        Direction of the unit normal (rad).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    centre = p.mean(axis=0)
    q = p - centre
    vt = np.linalg.svd(q, full_matrices=False)[2] if len(p) > 1 else np.eye(2)
    spread = float(np.ptp(q @ vt[0]))
    if spread < min_spread and prior_normal is not None:
        n = geometry.unit(prior_normal)
    else:
        n = vt[1]
    direction = np.array([-n[1], n[0]])
    t = q @ direction
    a = centre + t.min() * direction
    b = centre + t.max() * direction
    return a, b, float(np.arctan2(n[1], n[0]))


@dataclass(eq=False)  # features are compared by identity
class Feature:
    """A map feature: ``kind`` is ``"line"`` or ``"point"``; geometry from ``points``.

    ``points`` are the sonar reflection (contact) points ascribed to the feature (m).
    A line has endpoints ``a``, ``b`` and unit ``normal``; a point has ``position``.
    """

    kind: str
    points: list = field(default_factory=list)
    a: np.ndarray | None = None
    b: np.ndarray | None = None
    normal_angle: float = 0.0
    position: np.ndarray | None = None
    min_spread: float = 0.1
    cuts: int = 0  # scans whose readings saw through the line (chapter 6 option cut_lines)

    def refit(self) -> None:
        """Recompute the geometry from the reflection points (4.5.3).

        Returns
        -------
        None
            Sets ``position`` (point) or ``a``, ``b``, ``normal_angle`` (line).
        """
        pts = np.asarray(self.points, dtype=float)
        if self.kind == "point":
            self.position = pts.mean(axis=0)
        else:
            self.a, self.b, self.normal_angle = fit_line(pts, self.normal_angle,
                                                         self.min_spread)

    @property
    def segment(self) -> np.ndarray:
        """The line's endpoints ``[a, b]``, shape (2, 2) (m).
        """
        return np.array([self.a, self.b])

    @property
    def length(self) -> float:
        """The line's length (m); 0 for a point.
        """
        return float(np.hypot(*(self.b - self.a))) if self.kind == "line" else 0.0


MERGE_SLACK = 0.5  # the cull's margin on the exponent of figure 6.1 (float error is ~1e-15)


def _may_merge(changed: Feature, lines: list[Feature], params: OverlapParams) -> list[Feature]:
    """The ``lines`` (in order) whose ``mutual_overlap`` with ``changed`` can exceed the
    merge threshold: a superset, chosen from a bound computed for all at once. Each
    overlap is at most ``exp(-theta^2 / C^2 - (d1 + d2)^2 / D^2)`` (``omega <= 1``), and
    ``theta`` is the same both ways round, so a line whose exponent, with the smaller of
    the two ways' ``d1 + d2``, exceeds ``-log(threshold)`` by ``MERGE_SLACK`` cannot merge.
    Degenerate lines (zero length) give NaN and are kept for the exact test."""
    if not lines or not params.merge_threshold > 0:
        return lines
    l = changed.segment
    m = np.array([f.segment for f in lines])  # (K, 2, 2)
    el = l[1] - l[0]
    em = m[:, 1] - m[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        nl = np.array([-el[1], el[0]]) / np.hypot(*el)
        nm = np.column_stack([-em[:, 1], em[:, 0]]) / np.hypot(em[:, 0], em[:, 1])[:, None]
        d_lm = (np.abs(np.einsum("ki,ki->k", l[0] - m[:, 0], nm))
                + np.abs(np.einsum("ki,ki->k", l[1] - m[:, 0], nm)))
        d_ml = np.abs((m[:, 0] - l[0]) @ nl) + np.abs((m[:, 1] - l[0]) @ nl)
        theta = np.abs(geometry.wrap_angle(np.arctan2(el[1], el[0])
                                           - np.arctan2(em[:, 1], em[:, 0])))
        theta = np.minimum(theta, np.pi - theta)
        exponent = theta ** 2 / params.C ** 2 + np.minimum(d_lm, d_ml) ** 2 / params.D ** 2
    cut = -np.log(params.merge_threshold) + MERGE_SLACK
    return [f for f, x in zip(lines, exponent, strict=True) if not x > cut]


def merge_lines(features: list[Feature], changed: Feature,
                params: OverlapParams = OverlapParams()) -> Feature:
    """Merge ``changed`` with every line that could be the same wall, recursively (6.1.1).

    When ``mutual_overlap`` of ``changed`` and another line exceeds the threshold, both are
    replaced in ``features`` (in place) by one line whose reflection list holds both
    lists; the check is then repeated for the new line. Returns the final line.

    Parameters
    ----------
    features : list of Feature
        The map's features, changed in place.
    changed : Feature
        A line of ``features`` that was just added or refitted.
    params : OverlapParams
        ``C``, ``D`` and ``merge_threshold``.

    Returns
    -------
    Feature
    """
    while True:
        best, best_f = params.merge_threshold, None
        others = [f for f in features if f is not changed and f.kind == "line"]
        for f in _may_merge(changed, others, params):
            o = mutual_overlap(changed.segment, f.segment, params)
            if o > best:
                best, best_f = o, f
        if best_f is None:
            return changed
        # the longer line's normal is the better prior when the union is short
        prior = changed if changed.length >= best_f.length else best_f
        merged = Feature("line", list(best_f.points) + list(changed.points),
                         normal_angle=prior.normal_angle, min_spread=changed.min_spread)
        merged.refit()
        k = min(features.index(best_f), features.index(changed))
        features.remove(best_f)
        features.remove(changed)
        features.insert(k, merged)
        changed = merged
