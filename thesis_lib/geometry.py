"""Poses, frames and ray geometry, vectorised over many rays and many features.

Conventions (``docs/formats.md``): metres and radians; angles counter-clockwise
positive; world frame x east, y north; robot frame x forward, y left; a pose is
``[x, y, theta]``. Array shapes are given as ``(N, 2)`` for N points.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
BOX_SLACK = 1e-6  # m, bounding boxes padded by this in segments_intersect's cull


def wrap_angle(a):
    """Angle(s) wrapped to ``[-pi, pi)``.

    >>> float(wrap_angle(3 * np.pi / 2))
    -1.5707963267948966
    """
    return (np.asarray(a, dtype=float) + np.pi) % TWO_PI - np.pi


def unit(theta):
    """Unit vectors ``(..., 2)`` pointing along angle(s) ``theta`` (radians)."""
    theta = np.asarray(theta, dtype=float)
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def rotation(theta: float) -> np.ndarray:
    """2x2 counter-clockwise rotation matrix for angle ``theta`` (radians)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_world(pose, points):
    """Robot-frame points ``(N, 2)`` to world frame, for robot ``pose = [x, y, theta]``."""
    pose = np.asarray(pose, dtype=float)
    pts = np.asarray(points, dtype=float)
    return pts @ rotation(pose[2]).T + pose[:2]


def to_robot(pose, points):
    """World-frame points ``(N, 2)`` to the frame of a robot at ``pose``."""
    pose = np.asarray(pose, dtype=float)
    pts = np.asarray(points, dtype=float)
    return (pts - pose[:2]) @ rotation(pose[2])


def compose(pose, delta):
    """Pose reached by moving ``delta = [dx, dy, dtheta]`` (robot frame) from ``pose``."""
    pose = np.asarray(pose, dtype=float)
    delta = np.asarray(delta, dtype=float)
    xy = pose[:2] + rotation(pose[2]) @ delta[:2]
    return np.array([xy[0], xy[1], float(wrap_angle(pose[2] + delta[2]))])


def ray_segment_distance(origins, directions, a, b):
    """Distance along each ray to each segment, ``inf`` where a ray misses.

    Parameters
    ----------
    origins, directions : (N, 2) arrays
        Ray starts (m) and unit direction vectors.
    a, b : (M, 2) arrays
        Segment endpoints (m).

    Returns
    -------
    (N, M) array of distances t >= 0 (m) with ``origin + t * direction`` on the segment.

    >>> float(ray_segment_distance([[0, 0]], [[1, 0]], [[2, -1]], [[2, 1]])[0, 0])
    2.0
    """
    return _ray_hits(np.asarray(origins, dtype=float)[:, None, :],
                     np.asarray(directions, dtype=float)[:, None, :],
                     np.asarray(a, dtype=float)[None, :, :],
                     np.asarray(b, dtype=float)[None, :, :])


def _ray_hits(o, d, a, b):
    """:func:`ray_segment_distance` for rays ``o, d`` and segments ``a, b`` that broadcast
    against each other (``(..., 2)``): elementwise, so each (ray, segment) pair's distance
    is the same bits however the pairs are laid out."""
    e = b - a
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    ao = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[..., 1] - ao[..., 1] * e[..., 0]) / denom
        s = (ao[..., 0] * d[..., 1] - ao[..., 1] * d[..., 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(hit, t, np.inf)


def ray_circle_distance(origins, directions, centers, radii):
    """Distance along each ray to the first crossing of each circle, ``inf`` on a miss.

    A ray that starts inside a circle gets ``inf`` (a sensor is never inside a column).
    Shapes: origins, directions ``(N, 2)``; centers ``(M, 2)``; radii ``(M,)``; result
    ``(N, M)`` in metres.
    """
    o = np.asarray(origins, dtype=float)[:, None, :]
    d = np.asarray(directions, dtype=float)[:, None, :]
    c = np.asarray(centers, dtype=float)[None, :, :]
    r = np.asarray(radii, dtype=float)[None, :]
    oc = o - c
    bq = np.sum(oc * d, axis=-1)
    cq = np.sum(oc * oc, axis=-1) - r * r
    disc = bq * bq - cq
    with np.errstate(invalid="ignore"):
        t = -bq - np.sqrt(disc)
    hit = (disc >= 0.0) & (cq > 0.0) & (t >= 0.0)
    return np.where(hit, t, np.inf)


def point_segment_distance(points, a, b):
    """Euclidean distance from each point ``(N, 2)`` to each segment ``a, b (M, 2)``: ``(N, M)``."""
    p = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(a, dtype=float)[None, :, :]
    e = np.asarray(b, dtype=float)[None, :, :] - a
    ee = np.sum(e * e, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(ee > 0, np.sum((p - a) * e, axis=-1) / ee, 0.0)
    s = np.clip(s, 0.0, 1.0)
    q = a + s[..., None] * e
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def perpendicular_foot(points, a, b):
    """Foot of the perpendicular from each point ``(N, 2)`` onto each *infinite* line a-b.

    Returns ``(foot (N, M, 2), s (N, M))``, where ``s`` is the fraction along a-b
    (0 at ``a``, 1 at ``b``): the foot lies on the segment when ``0 <= s <= 1``.
    """
    p = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(a, dtype=float)[None, :, :]
    e = np.asarray(b, dtype=float)[None, :, :] - a
    s = np.sum((p - a) * e, axis=-1) / np.sum(e * e, axis=-1)
    return a + s[..., None] * e, s


def mirror_points(points, a, b):
    """Mirror images ``(N, M, 2)`` of points ``(N, 2)`` in the lines through ``a, b (M, 2)``."""
    foot, _ = perpendicular_foot(points, a, b)
    p = np.asarray(points, dtype=float)[:, None, :]
    return 2.0 * foot - p


def segments_intersect(p, q, a, b):
    """Whether segments p-q ``(N, 2)`` cross segments a-b ``(M, 2)``: boolean ``(N, M)``.

    Touching at an endpoint counts as crossing; collinear overlap does not.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    d = q - p
    length = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(length[:, None] > 0, d / np.maximum(length, 1e-300)[:, None], 0.0)
    # only pairs whose bounding boxes meet (padded by BOX_SLACK) can cross; the exact test
    # below is elementwise, so running it on those pairs alone gives the same answer
    lo_pq, hi_pq = np.minimum(p, q), np.maximum(p, q)
    lo_ab, hi_ab = np.minimum(a, b) - BOX_SLACK, np.maximum(a, b) + BOX_SLACK
    near = ((lo_pq[:, None, 0] <= hi_ab[None, :, 0]) & (hi_pq[:, None, 0] >= lo_ab[None, :, 0])
            & (lo_pq[:, None, 1] <= hi_ab[None, :, 1]) & (hi_pq[:, None, 1] >= lo_ab[None, :, 1]))
    out = np.zeros(near.shape, dtype=bool)
    i, j = np.nonzero(near)
    if len(i):
        out[i, j] = _ray_hits(p[i], u[i], a[j], b[j]) <= length[i] + 1e-12
    return out


def reflect(points, a, b):
    """Mirror images of points ``(K, 2)`` in the single line through ``a`` and ``b`` (2,)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    a = np.asarray(a, dtype=float)
    e = np.asarray(b, dtype=float) - a
    s = ((p - a) @ e) / (e @ e)
    foot = a + s[:, None] * e
    return 2.0 * foot - p


def reflect_angle(theta, a, b):
    """Direction(s) ``theta`` (rad) mirrored in the line through ``a`` and ``b``."""
    phi = np.arctan2(b[1] - a[1], b[0] - a[0])
    return wrap_angle(2.0 * phi - np.asarray(theta, dtype=float))


def crossing(p, q, a, b):
    """Elementwise: where segment p-q crosses segment a-b (all ``(..., 2)``, broadcast).

    Returns ``(crosses, u)``: a boolean array, and the fraction ``u`` along p-q of the
    crossing point (NaN where the segments are parallel).
    """
    p, q, a, b = (np.asarray(x, dtype=float) for x in (p, q, a, b))
    d = q - p
    e = b - a
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    ap = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (ap[..., 0] * e[..., 1] - ap[..., 1] * e[..., 0]) / denom
        v = (ap[..., 0] * d[..., 1] - ap[..., 1] * d[..., 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
    return ok, np.where(np.abs(denom) > 1e-12, u, np.nan)


def within_bearing(order, sorted_bearings, centre: float, half: float) -> np.ndarray:
    """Indices of the bearings (rad, in ``[-pi, pi)``) that lie within ``half`` of ``centre``,
    the window wrapping round at +-pi. ``order`` is ``np.argsort(bearings, kind="stable")``
    and ``sorted_bearings`` is ``bearings[order]``; the indices are into ``bearings``, in
    sorted order (the part past +pi last)."""
    lo = float(wrap_angle(centre - half))
    hi = lo + 2.0 * half
    idx = order[np.searchsorted(sorted_bearings, lo):np.searchsorted(sorted_bearings, hi,
                                                                      side="right")]
    if hi > np.pi:
        idx = np.concatenate([idx, order[:np.searchsorted(sorted_bearings, hi - 2.0 * np.pi,
                                                          side="right")]])
    return idx
