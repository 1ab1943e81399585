"""Lee and Recce's map-maker (sections 4.5.2-4.5.4), with the line merging of 6.1.1.

After every movement a scan of sonar returns is grouped into *regions of constant depth*
(RCDs, "readings", 4.5.2). Every reading is tested against every feature of the map: a
*contact point* is placed at the reading's range along the bearing the feature dictates
(the line's normal, or the direction to the point), and four criteria decide whether
the feature could have made the reading (4.5.3). A reading that exactly one feature
fits is ascribed to it, and the feature is refitted (and, for a line, merged with any
line that could be the same wall, 6.1.1); a reading several features fit is ignored; a
reading none fits waits for the *circle test*: when three readings from consecutive
viewpoints are consistent with one new line or point, the feature is created (4.5.3,
figure 4.4). The free-space map (4.5.4, figure 4.5) marks as free the cells the robot
passed through and the beams of ascribed readings, as occupied the cells features lie
in, and as dangerous the would-be-free cells within one ARNE width of a feature.

The thesis defers the constants of criteria 2-4 and of the circle test to Lee (1996),
which we do not have; our values are in :class:`LeeRecceParams`, marked "our choice".

Chapter 6's neocortex switches on four options (all off by default, so chapters 7 and 9
use the map-maker as 4.5 describes it): ``rough_lines`` ascribes oblique rough-wall
readings to a line by equation 8.1; ``point_chains`` turns collinear point features into a
line (:func:`chain_points`); ``merge_fragments`` merges the fragments and near doubles of
one wall (:func:`merge_fragments`); ``cut_lines`` deletes a line that readings see through
(:func:`cut_lines`). New features still need the circle test over three consecutive
viewpoints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.features import Feature, OverlapParams, merge_lines
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, Grid
from thesis_lib.mapping.mapfile import SonarMap, edge, wall


@dataclass(frozen=True)
class LeeRecceParams:
    """Every constant of the map-maker."""

    rcd_tolerance: float = 0.03  # m, returns in one RCD differ by no more than 3 cm (4.5.2)
    max_range: float = 2.53  # m, ARNE's sonar range; a no-echo reading (4.5.1)
    beam_half_width: float = float(np.radians(15.0))  # rad, half the ~30 deg beam (4.5.2)
    range_gate: float = 0.10  # m, criterion 3 (4.5.3): our choice
    endpoint_tolerance: float = 0.5  # m, criterion 4 (4.5.3): our choice (> a 30 cm step)
    occlusion_margin: float = 0.05  # m, criterion 1: a line this near the target is not in the way
    circle_tolerance: float = 0.02  # m, circle-test residual (4.5.3, fig. 4.4): our choice
    min_baseline: float = 0.1  # m, circle test needs viewpoints this far apart: our choice
    max_baseline: float = 0.7  # m, ... and no farther: "three closely-spaced viewpoints"
    #   (9.5.3, figure 4.4); 30 cm steps (0.6 m) pass, 60 cm steps (1.2 m) do not; our
    #   value (Lee 1996 has it), docs/decisions.md; ``math.inf`` for no maximum
    min_line_spread: float = 0.1  # m, below this a line keeps its normal (features.fit_line)
    grid_resolution: float = 0.1  # m, the free-space map (4.5.4)
    danger: float = 0.25  # m, one ARNE width (4.5.4)
    beam_free_margin: float = 0.05  # m, a beam marks free up to this short of its range
    overlap: OverlapParams = field(default_factory=OverlapParams)  # figure 6.1, 6.1.1
    # ---- the consistent neocortex of chapter 6 (docs/decisions.md, chapter 6): all off by
    # default, so Lee and Recce's map-maker of chapters 7 and 9 stays as 4.5 describes it
    rough_lines: bool = False  # also ascribe oblique RCDs to a line by equation 8.1
    rough_phi: float = float(np.radians(3.4))  # rad, eq. 8.1's dead zone (chapter 8)
    rough_max_incidence: float = float(np.radians(60.0))  # rad, oblique returns beyond: no
    rough_gate: float = 0.06  # m, |range - d / cos(theta_r)| allowed (our choice)
    rough_extension: float = 0.6  # m, a rough contact may lie this far beyond a line's end
    point_chains: bool = False  # collinear point features become a line (and points on
    # a line join it)
    chain_tolerance: float = 0.05  # m, largest distance of a chained point from its line
    chain_gap: float = 0.7  # m, largest gap between neighbouring points of a chain
    chain_min: int = 3  # points needed for a chain
    merge_fragments: bool = False  # collinear fragments and near doubles merge (6.1.1)
    fragment_gap: float = 0.3  # m, largest gap between two fragments of one wall
    double_offset: float = 0.25  # m, largest offset of two parallel lines of one wall
    fragment_angle: float = float(np.radians(10.0))  # rad, C of figure 6.1
    cut_lines: bool = False  # a line that readings see through at normal incidence is
    # deleted (the contradiction test 6.2.1 applies to provisional lines, here to all)
    cut_margin: float = 0.15  # m, a reading this much beyond the line's distance saw past it
    cut_end_margin: float = 0.15  # m, the normal's foot this far inside the line's ends
    cut_min: int = 2  # scans that saw through a line before it is deleted


# ---- regions of constant depth (4.5.2) ----------------------------------------------------
@dataclass
class Rcds:
    """The RCDs of one scan: arrays of length R (robot-frame bearings in rad, ranges in m).

    ``range`` is the shortest return of the group; ``lo`` and ``hi`` bound the bearings
    of its returns; ``first`` and ``count`` index the returns in scan order.
    """

    range: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    first: np.ndarray
    count: np.ndarray

    def __len__(self) -> int:
        return len(self.range)

    @property
    def bearing(self) -> np.ndarray:
        """Centre bearing of each RCD (rad, robot frame)."""
        return geometry.wrap_angle(self.lo + 0.5 * geometry.wrap_angle(self.hi - self.lo))

    def subset(self, keep) -> Rcds:
        """The RCDs selected by ``keep``.

        Parameters
        ----------
        keep : array_like
            Indices or boolean mask of length R.

        Returns
        -------
        Rcds
        """
        keep = np.asarray(keep)
        return Rcds(self.range[keep], self.lo[keep], self.hi[keep], self.first[keep],
                    self.count[keep])


def extract_rcds(angles, ranges, tolerance: float, max_range: float) -> Rcds:
    """Group a scan into regions of constant depth (section 4.5.2).

    An RCD is a run of angularly neighbouring returns whose ranges all lie within
    ``tolerance`` (m) of each other (max minus min). No-echo returns (NaN, or at or beyond
    ``max_range``) belong to no RCD. A scan that goes all the way round (its last bearing
    one spacing short of its first) is treated as a ring, so an RCD may wrap round.

    Parameters
    ----------
    angles : array_like, shape (B,)
        Sensor bearings (rad, robot frame).
    ranges : array_like, shape (B,)
        Readings (m; NaN or at least ``max_range``: no echo).
    tolerance : float
        Largest spread of ranges within one RCD (m).
    max_range : float
        The sensor's maximum range (m).

    Returns
    -------
    Rcds
        In the order of the scan (from just after a break for a ring).

    Examples
    --------
    >>> r = extract_rcds(np.radians([0, 18, 36, 54]), [1.0, 1.02, 1.5, np.nan], 0.03, 2.53)
    >>> r.count.tolist(), r.range.tolist()
    ([2, 1], [1.0, 1.5])
    """
    a = np.asarray(angles, dtype=float)
    r = np.asarray(ranges, dtype=float).copy()
    r[~(r < max_range - 1e-9)] = np.nan  # NaN compares False: no echo
    n = len(r)
    empty = Rcds(*(np.zeros(0) for _ in range(3)), np.zeros(0, int), np.zeros(0, int))
    if n == 0 or np.isnan(r).all():
        return empty
    ring = False
    if n >= 3:
        steps = np.diff(a)
        wrap = float(geometry.wrap_angle(a[0] - a[-1]))
        ring = abs(wrap - np.median(steps)) < 1e-3
    start = 0
    if ring:  # begin just after a break, so no RCD is cut in two by the scan's start
        joinable = np.abs(r - np.roll(r, 1)) <= tolerance + 1e-9  # NaN -> False
        breaks = np.flatnonzero(~joinable)
        start = int(breaks[0]) if len(breaks) else 0
    order = (np.arange(n) + start) % n
    groups: list[list[int]] = []
    cur: list[int] = []
    for k in order:
        if np.isnan(r[k]):
            if cur:
                groups.append(cur)
            cur = []
            continue
        if cur and max(r[cur].max(), r[k]) - min(r[cur].min(), r[k]) > tolerance + 1e-9:
            groups.append(cur)
            cur = []
        cur.append(int(k))
    if cur:
        groups.append(cur)
    if not groups:
        return empty
    rng = np.array([r[g].min() for g in groups])
    lo = np.array([a[g[0]] for g in groups])
    hi = np.array([a[g[-1]] for g in groups])
    first = np.array([g[0] for g in groups])
    count = np.array([len(g) for g in groups])
    return Rcds(rng, lo, hi, first, count)


def _in_interval(bearing, centre, half_width) -> np.ndarray:
    return np.abs(geometry.wrap_angle(bearing - centre)) <= half_width + 1e-12


def beam_interval(rcds: Rcds, heading: float, half_width: float) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """World-frame centre and half-width (rad) of each RCD's effective beam (criterion 2).

    The beam of an RCD spans its returns' bearings widened by the beam's half-width on
    each side.

    Parameters
    ----------
    rcds : Rcds
    heading : float
        The robot's heading (rad, map frame).
    half_width : float
        The beam's half-width (rad).

    Returns
    -------
    centre : ndarray, shape (R,)
        Beam centres (rad, map frame).
    half : ndarray, shape (R,)
        Half-widths (rad).
    """
    span = geometry.wrap_angle(rcds.hi - rcds.lo)
    centre = geometry.wrap_angle(heading + rcds.lo + 0.5 * span)
    return centre, 0.5 * np.abs(span) + half_width


# ---- the circle test (4.5.3, figure 4.4) --------------------------------------------------
@dataclass
class Viewpoint:
    """The still-unexplained readings of one scan, waiting for the circle test."""

    position: np.ndarray  # (2,) sensor position (m)
    rcds: Rcds
    centre: np.ndarray  # world beam centres (rad)
    half: np.ndarray  # beam half-widths (rad)
    index: int  # scan number in the run


def circle_test(views: list[Viewpoint], tolerance: float, min_baseline: float,
                max_baseline: float) -> list[tuple[str, tuple[int, int, int], float, np.ndarray]]:
    """New features from three consecutive viewpoints (section 4.5.3, figure 4.4).

    Each reading of range r from sensor position s puts its reflector on the circle of
    radius r about s. A *point* is consistent when the three circles meet at one point;
    a *line* when one line is tangent to all three, the sensors on one side of it. We
    solve with the first and last viewpoints (the longest baseline) and test the middle
    one: a hypothesis passes when the middle circle misses by at most ``tolerance`` (m)
    and the reflector's bearing lies in every reading's beam. The viewpoints must be
    closely spaced (9.5.3, figure 4.4): the first and last at least ``min_baseline`` and
    at most ``max_baseline`` (m) apart, else nothing is found.

    Returns the accepted hypotheses ``(kind, (i, j, k), residual, contact_points (3, 2))``,
    best first, no reading used twice; ``kind`` is ``"line"`` or ``"point"``.

    Parameters
    ----------
    views : list of Viewpoint
        Three consecutive viewpoints (m, rad, map frame).
    tolerance : float
        Largest miss of the middle circle (m).
    min_baseline, max_baseline : float
        Bounds on the first-to-last distance (m).

    Returns
    -------
    list of (str, (int, int, int), float, ndarray)
        Kind, RCD index in each viewpoint, residual (m), contact points (3, 2) (m, map
        frame).
    """
    va, vb, vc = views
    if min(len(va.rcds), len(vb.rcds), len(vc.rcds)) == 0:
        return []
    d = vc.position - va.position
    base = float(np.hypot(*d))
    if base < min_baseline or base > max_baseline:
        return []
    ia, ib, ic = np.meshgrid(np.arange(len(va.rcds)), np.arange(len(vb.rcds)),
                             np.arange(len(vc.rcds)), indexing="ij")
    ia, ib, ic = ia.ravel(), ib.ravel(), ic.ravel()
    ra, rb, rc = va.rcds.range[ia], vb.rcds.range[ib], vc.rcds.range[ic]
    psi = np.arctan2(d[1], d[0])
    u = d / base
    perp = np.array([-u[1], u[0]])
    cands = []  # (kind, residual (T,), ok (T,), normal-or-point)
    # line: unit normal n (sensor -> line) with n.(s_c - s_a) = r_a - r_c
    cosv = (ra - rc) / base
    has = np.abs(cosv) <= 1.0
    ang = np.arccos(np.clip(cosv, -1.0, 1.0))
    for sign in (1.0, -1.0):
        phi = psi + sign * ang
        n = geometry.unit(phi)
        rho = n @ va.position + ra
        res = np.abs(rho - n @ vb.position - rb)
        ok = has & (res <= tolerance)
        for v, i in ((va, ia), (vb, ib), (vc, ic)):
            ok &= _in_interval(phi, v.centre[i], v.half[i])
        cands.append(("line", res, ok, n))
    # point: intersections of the first and last circles
    along = (ra ** 2 - rc ** 2 + base ** 2) / (2.0 * base)
    h2 = ra ** 2 - along ** 2
    has = h2 >= -(tolerance * max(ra.max(), 1.0))  # nearly tangent circles still meet
    h = np.sqrt(np.clip(h2, 0.0, None))
    for sign in (1.0, -1.0):
        p = va.position + along[:, None] * u + sign * h[:, None] * perp
        res = np.abs(np.hypot(*(p - vb.position).T) - rb)
        ok = has & (res <= tolerance)
        for v, i in ((va, ia), (vb, ib), (vc, ic)):
            bearing = np.arctan2(p[:, 1] - v.position[1], p[:, 0] - v.position[0])
            ok &= _in_interval(bearing, v.centre[i], v.half[i])
        cands.append(("point", res, ok, p))
    found = []
    for kind, res, ok, geo in cands:
        for t in np.flatnonzero(ok):
            found.append((float(res[t]), kind, int(t), geo))
    found.sort(key=lambda x: (x[0], x[1], x[2]))
    used = [set(), set(), set()]
    out = []
    for res, kind, t, geo in found:
        idx = (int(ia[t]), int(ib[t]), int(ic[t]))
        if any(idx[k] in used[k] for k in range(3)):
            continue
        for k in range(3):
            used[k].add(idx[k])
        rs = np.array([ra[t], rb[t], rc[t]])
        pos = np.array([va.position, vb.position, vc.position])
        if kind == "line":
            contacts = pos + rs[:, None] * geo[t][None, :]
        else:
            dirs = geo[t][None, :] - pos
            dirs /= np.maximum(np.hypot(*dirs.T), 1e-12)[:, None]
            contacts = pos + rs[:, None] * dirs
        out.append((kind, idx, res, contacts))
    return out


# ---- ascription: contact points and the four criteria (4.5.3) -----------------------------
@dataclass
class Match:
    """Readings x features: which reflection hypotheses are feasible, and their geometry."""

    feasible: np.ndarray  # (R, F) bool
    contact: np.ndarray  # (R, F, 2) contact points (m)
    predicted: np.ndarray  # (F,) predicted range (m) from the sensor to each feature
    direction: np.ndarray  # (F, 2) unit vector from the sensor to each feature's contact
    rough: np.ndarray | None = None  # (R, F) bool: feasible only as an oblique rough return

    def __post_init__(self):
        if self.rough is None:
            self.rough = np.zeros(self.feasible.shape, bool)

    def unique(self) -> np.ndarray:
        """For each reading, the one feature it is ascribed to, or -1 (none or several).

        Returns
        -------
        ndarray of int, shape (R,)
        """
        if self.feasible.shape[1] == 0:
            return np.full(self.feasible.shape[0], -1)
        n = self.feasible.sum(axis=1)
        return np.where(n == 1, np.argmax(self.feasible, axis=1), -1)


def feature_geometry(features: list[Feature], position) -> tuple[np.ndarray, np.ndarray]:
    """Predicted range (m) and unit direction from ``position`` to each feature.

    For a line: its perpendicular distance, and its normal pointing towards it (a line
    is taken to reflect sound perpendicularly, 4.5.3). For a point: the distance and
    direction to it.

    Parameters
    ----------
    features : list of Feature
        The map's features (m, map frame).
    position : array_like, shape (2,)
        The sensor's position (m, map frame).

    Returns
    -------
    predicted : ndarray, shape (F,)
        Range (m).
    direction : ndarray, shape (F, 2)
        Unit vectors (map frame).
    """
    s = np.asarray(position, dtype=float)
    f = len(features)
    pred = np.zeros(f)
    dirs = np.zeros((f, 2))
    for k, ft in enumerate(features):
        if ft.kind == "line":
            n = geometry.unit(ft.normal_angle)
            delta = float(n @ (ft.a - s))
            pred[k] = abs(delta)
            dirs[k] = n if delta >= 0 else -n
        else:
            v = ft.position - s
            pred[k] = float(np.hypot(*v))
            dirs[k] = v / max(pred[k], 1e-12)
    return pred, dirs


def match(features: list[Feature], pose, rcds: Rcds,
          params: LeeRecceParams = LeeRecceParams()) -> Match:
    """Test every reading against every feature with the four criteria of 4.5.3.

    1) the feature is observable: it is not behind another mapped line; 2) the bearing
    to the contact point lies in the reading's effective beam; 3) the reading's range is
    within ``range_gate`` of the feature's distance; 4) for a line, the contact point lies
    no further than ``endpoint_tolerance`` beyond the line's ends. The contact point is
    at the reading's range along the feature's bearing (sonar range is trusted, its
    bearing is not).

    Parameters
    ----------
    features : list of Feature
        The map's features (m, map frame).
    pose : array_like, shape (3,)
        The robot's pose ``[x, y, heading]`` (m, rad, map frame).
    rcds : Rcds
        The scan's RCDs (bearings in rad, robot frame; ranges in m).
    params : LeeRecceParams

    Returns
    -------
    Match
    """
    pose = np.asarray(pose, dtype=float)
    s = pose[:2]
    nr, nf = len(rcds), len(features)
    if nr == 0 or nf == 0:
        return Match(np.zeros((nr, nf), bool), np.zeros((nr, nf, 2)), np.zeros(nf),
                     np.zeros((nf, 2)))
    pred, dirs = feature_geometry(features, s)
    bearing = np.arctan2(dirs[:, 1], dirs[:, 0])
    contact = s[None, None, :] + rcds.range[:, None, None] * dirs[None, :, :]
    # 1) observable: the sight line to the feature crosses no other mapped line
    observable = pred > 1e-6
    lines = [k for k, ft in enumerate(features) if ft.kind == "line"]
    if lines:
        la = np.array([features[k].a for k in lines])
        lb = np.array([features[k].b for k in lines])
        reach = np.maximum(pred - params.occlusion_margin, 0.0)
        ends = s[None, :] + reach[:, None] * dirs
        cross = geometry.segments_intersect(np.repeat(s[None], nf, 0), ends, la, lb)
        for c, k in enumerate(lines):
            cross[k, c] = False
        observable &= ~cross.any(axis=1) | (reach <= 0)
    # 2) beam
    centre, half = beam_interval(rcds, float(pose[2]), params.beam_half_width)
    in_beam = _in_interval(bearing[None, :], centre[:, None], half[:, None])
    # 3) range
    near = np.abs(rcds.range[:, None] - pred[None, :]) <= params.range_gate
    ok = observable[None, :] & in_beam & near
    # 4) a line's contact point near its extent
    for k in lines:
        ft = features[k]
        e = ft.b - ft.a
        length = float(np.hypot(*e))
        t = (contact[:, k, :] - ft.a) @ (e / max(length, 1e-12))
        ok[:, k] &= (t >= -params.endpoint_tolerance) & (t <= length +
                                                         params.endpoint_tolerance)
    rough = np.zeros_like(ok)
    if params.rough_lines and lines:
        rough = _rough_hypothesis(features, lines, s, float(pose[2]), rcds, pred, dirs,
                                  observable, ok, contact, params)
        ok |= rough
    return Match(ok, contact, pred, dirs, rough)


def _rough_hypothesis(features, lines, s, heading, rcds, pred, dirs, observable, ok,
                      contact, params) -> np.ndarray:
    """Oblique returns of a rough wall ascribed to a line by equation 8.1 (chapter 6 option).

    A rough wall at perpendicular distance ``d`` answers a beam at incidence ``theta_b``
    from the ray at ``theta_r = theta_b -+ phi`` with range ``d / cos(theta_r)`` (8.3.2).
    ``theta_b`` is the incidence of the RCD's bearing nearest the line's normal. The
    reading is feasible for the line when its range matches within ``rough_gate``, the
    contact point (at the reading's range along the ``theta_r`` ray) lies on the line or
    within ``rough_extension`` of its ends, and no other mapped line is in the way. Fills
    ``contact`` in place where the hypothesis holds and the normal one does not; returns
    the ``(R, F)`` mask.
    """
    nr, nf = len(rcds), len(features)
    out = np.zeros((nr, nf), bool)
    span = 0.5 * np.abs(geometry.wrap_angle(rcds.hi - rcds.lo))
    centre = geometry.wrap_angle(heading + rcds.lo + span)
    segs_a = np.array([features[k].a for k in lines])
    segs_b = np.array([features[k].b for k in lines])
    for c, k in enumerate(lines):
        if pred[k] <= 1e-6:
            continue
        ft = features[k]
        nb = float(np.arctan2(dirs[k, 1], dirs[k, 0]))
        delta = geometry.wrap_angle(nb - centre)  # normal relative to the RCD's centre
        tb = np.sign(delta) * np.maximum(np.abs(delta) - span, 0.0)  # incidence, signed
        tr = np.sign(tb) * np.maximum(np.abs(tb) - params.rough_phi, 0.0)
        mu = pred[k] / np.cos(tr)
        cand = (np.abs(tb) <= params.rough_max_incidence) & \
            (np.abs(rcds.range - mu) <= params.rough_gate) & ~ok[:, k]
        if not cand.any():
            continue
        ray = nb - tr  # the theta_r ray's world bearing
        q = s[None, :] + rcds.range[:, None] * np.column_stack([np.cos(ray), np.sin(ray)])
        e = ft.b - ft.a
        length = float(np.hypot(*e))
        t = (q - ft.a) @ (e / max(length, 1e-12))
        cand &= (t >= -params.rough_extension) & (t <= length + params.rough_extension)
        idx = np.flatnonzero(cand)
        if len(idx) == 0:
            continue
        # criterion 1 along the ray: no other mapped line crosses it short of the wall
        reach = np.maximum(rcds.range[idx] - params.occlusion_margin, 0.0)
        ends = s[None, :] + reach[:, None] * (q[idx] - s) / np.maximum(
            rcds.range[idx], 1e-12)[:, None]
        if len(lines) > 1:
            cross = geometry.segments_intersect(np.repeat(s[None], len(idx), 0), ends,
                                                segs_a, segs_b)
            cross[:, c] = False
            idx = idx[~cross.any(axis=1)]
        out[idx, k] = True
        contact[idx, k] = q[idx]
    return out


# ---- the consistent neocortex of chapter 6: chains, fragments and doubles -----------------
def _line_from(points, prior: float, p: LeeRecceParams) -> Feature:
    ft = Feature("line", [np.asarray(q, float).copy() for q in points], normal_angle=prior,
                 min_spread=p.min_line_spread)
    ft.refit()
    return ft


def chain_points(features: list[Feature], p: LeeRecceParams) -> int:
    """Collinear point features become line features (chapter 6 option); in place.

    A point feature within ``chain_tolerance`` of a line, and no further than
    ``chain_gap`` beyond its ends, joins the line (its reflection points are added). Then,
    repeatedly, the largest set of at least ``chain_min`` point features lying within
    ``chain_tolerance`` of one straight line, neighbours no more than ``chain_gap`` apart,
    becomes one line holding all their reflection points, which is merged as in 6.1.1.
    Returns the number of point features absorbed.

    Parameters
    ----------
    features : list of Feature
        The map's features (m, map frame), changed in place.
    p : LeeRecceParams
    """
    absorbed = 0
    while True:
        pts = [f for f in features if f.kind == "point"]
        lines = [f for f in features if f.kind == "line" and f.length > 0]
        joined = False
        if pts and lines:
            pos = np.array([f.position for f in pts])
            d = geometry.point_segment_distance(pos, np.array([f.a for f in lines]),
                                                np.array([f.b for f in lines]))
            for i, f in enumerate(pts):
                k = int(np.argmin(d[i]))
                ln = lines[k]
                n = geometry.unit(ln.normal_angle)
                e = (ln.b - ln.a) / ln.length
                t = float((f.position - ln.a) @ e)
                if abs(float((f.position - ln.a) @ n)) <= p.chain_tolerance and \
                        -p.chain_gap <= t <= ln.length + p.chain_gap:
                    new = _line_from(list(ln.points) + list(f.points), ln.normal_angle, p)
                    at = features.index(ln)
                    features[at] = new
                    features.remove(f)
                    merge_lines(features, new, p.overlap)
                    absorbed += 1
                    joined = True
                    break
        if joined:
            continue
        if len(pts) < p.chain_min:
            return absorbed
        pos = np.array([f.position for f in pts])
        best = None
        for i in range(len(pts)):
            for j in range(i + 1, len(pts)):
                v = pos[j] - pos[i]
                dij = float(np.hypot(*v))
                if dij <= 1e-9 or dij > p.chain_gap * (p.chain_min - 1):
                    continue
                u = v / dij
                off = np.abs((pos - pos[i]) @ np.array([-u[1], u[0]]))
                near = np.flatnonzero(off <= p.chain_tolerance)
                t = (pos[near] - pos[i]) @ u
                order = np.argsort(t, kind="stable")
                t, near = t[order], near[order]
                # the run of neighbours (gaps <= chain_gap) that holds point i
                cut = np.flatnonzero(np.diff(t) > p.chain_gap)
                bounds = np.concatenate([[0], cut + 1, [len(t)]])
                pos_i = int(np.flatnonzero(near == i)[0])
                seg = np.searchsorted(bounds, pos_i, side="right") - 1
                run = near[bounds[seg]:bounds[seg + 1]]
                if len(run) < p.chain_min:
                    continue
                # the members must fit one line: refit and re-check
                q = pos[run] - pos[run].mean(axis=0)
                nrm = np.linalg.svd(q, full_matrices=False)[2][1]
                if np.abs(q @ nrm).max() > p.chain_tolerance:
                    continue
                key = (len(run), -float(np.abs(q @ nrm).max()))
                if best is None or key > best[0]:
                    best = (key, run, float(np.arctan2(nrm[1], nrm[0])))
        if best is None:
            return absorbed
        _key, run, prior = best
        members = [pts[k] for k in run]
        new = _line_from([q for f in members for q in f.points], prior, p)
        at = min(features.index(f) for f in members)
        for f in members:
            features.remove(f)
        features.insert(at, new)
        merge_lines(features, new, p.overlap)
        absorbed += len(members)


def merge_fragments(features: list[Feature], p: LeeRecceParams) -> int:
    """Merge the fragments and near doubles of one wall (chapter 6 option of 6.1.1); in place.

    Two lines merge when they are within ``fragment_angle`` of parallel, the shorter's ends
    lie within ``double_offset`` of the longer's infinite line, and along it they overlap
    or leave a gap of at most ``fragment_gap``. Returns the number of merges.

    Parameters
    ----------
    features : list of Feature
        The map's features (m, map frame), changed in place.
    p : LeeRecceParams
    """
    merges = 0
    while True:
        lines = [f for f in features if f.kind == "line" and f.length > 0]
        found = None
        for i in range(len(lines)):
            for j in range(i + 1, len(lines)):
                a, b = lines[i], lines[j]
                long_, short = (a, b) if a.length >= b.length else (b, a)
                e = (long_.b - long_.a) / long_.length
                f = (short.b - short.a) / short.length
                ang = float(np.arccos(min(1.0, abs(float(e @ f)))))
                if ang > p.fragment_angle:
                    continue
                n = np.array([-e[1], e[0]])
                off = np.abs((short.segment - long_.a) @ n)
                if off.max() > p.double_offset:
                    continue
                t = (short.segment - long_.a) @ e
                gap = max(float(t.min()) - long_.length, -float(t.max()), 0.0)
                if gap > p.fragment_gap:
                    continue
                found = (long_, short)
                break
            if found:
                break
        if found is None:
            return merges
        long_, short = found
        new = _line_from(list(long_.points) + list(short.points), long_.normal_angle, p)
        at = min(features.index(long_), features.index(short))
        features.remove(long_)
        features.remove(short)
        features.insert(at, new)
        merges += 1


def cut_lines(features: list[Feature], pose, rcds: Rcds, p: LeeRecceParams) -> int:
    """Delete lines that sonar readings saw through (chapter 6 option); in place.

    A line at perpendicular distance ``d`` from the sensor, observable (no other mapped
    line in the way), whose normal's foot lies on it at least ``cut_end_margin`` inside its
    ends, would echo a beam that holds its normal (a wall reflects perpendicularly, 4.5.3).
    A reading whose effective beam (criterion 2) holds that normal and whose range exceeds
    ``d + cut_margin`` saw past the line: the scan counts against the line, and a line
    counted against in ``cut_min`` scans is deleted, as 6.2.1 deletes a provisional line a
    reading cuts through. Returns the number of lines deleted.

    Parameters
    ----------
    features : list of Feature
        The map's features (m, map frame), changed in place.
    pose : array_like, shape (3,)
        The robot's pose ``[x, y, heading]`` (m, rad, map frame).
    rcds : Rcds
        The scan's RCDs.
    p : LeeRecceParams
    """
    lines = [f for f in features if f.kind == "line" and f.length > 0]
    if not lines or len(rcds) == 0:
        return 0
    pose = np.asarray(pose, float)
    s = pose[:2]
    pred, dirs = feature_geometry(lines, s)
    bearing = np.arctan2(dirs[:, 1], dirs[:, 0])
    centre, half = beam_interval(rcds, float(pose[2]), p.beam_half_width)
    la = np.array([f.a for f in lines])
    lb = np.array([f.b for f in lines])
    foot = s[None, :] + pred[:, None] * dirs
    reach = np.maximum(pred - p.occlusion_margin, 0.0)
    cross = geometry.segments_intersect(np.repeat(s[None], len(lines), 0),
                                        s[None, :] + reach[:, None] * dirs, la, lb)
    np.fill_diagonal(cross, False)
    observable = ~cross.any(axis=1) & (pred > 1e-6)
    deleted = 0
    for k, ft in enumerate(lines):
        e = (ft.b - ft.a) / ft.length
        t = float((foot[k] - ft.a) @ e)
        if not observable[k] or t < p.cut_end_margin or t > ft.length - p.cut_end_margin:
            continue
        seen = _in_interval(bearing[k], centre, half) & (rcds.range > pred[k] + p.cut_margin)
        if seen.any():
            ft.cuts += 1
            if ft.cuts >= p.cut_min:
                features.remove(ft)
                deleted += 1
    return deleted


# ---- the free-space map (4.5.4) -----------------------------------------------------------
def beam_cells(position, centre: float, half: float, reach: float,
               resolution: float) -> np.ndarray:
    """World cell indices ``(K, 2)`` as (i, j) whose centres lie in a beam sector.

    The sector has its apex at ``position`` (m), spans ``centre +- half`` (rad) and
    reaches ``reach`` (m). Cell (i, j) has its lower-left corner at ``(j, i) * resolution``.

    Parameters
    ----------
    position : array_like, shape (2,)
        Apex (m, map frame).
    centre : float
        Beam centre (rad, map frame).
    half : float
        Half-width (rad).
    reach : float
        Radius (m); nothing if not positive.
    resolution : float
        Cell size (m).

    Returns
    -------
    ndarray of int, shape (K, 2)
    """
    if reach <= 0:
        return np.zeros((0, 2), dtype=np.int64)
    p = np.asarray(position, float)
    lo = np.floor((p - reach) / resolution).astype(int)
    hi = np.floor((p + reach) / resolution).astype(int)
    jj, ii = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    cx = (jj.ravel() + 0.5) * resolution - p[0]
    cy = (ii.ravel() + 0.5) * resolution - p[1]
    inside = (np.hypot(cx, cy) <= reach) & _in_interval(np.arctan2(cy, cx), centre, half)
    return np.column_stack([ii.ravel()[inside], jj.ravel()[inside]]).astype(np.int64)


def path_cells(p, q, resolution: float) -> np.ndarray:
    """World cell indices ``(K, 2)`` the straight path ``p``-``q`` (m) passes through.

    Parameters
    ----------
    p, q : array_like, shape (2,)
        Ends (m, map frame).
    resolution : float
        Cell size (m); cells as :func:`beam_cells`.

    Returns
    -------
    ndarray of int, shape (K, 2)
        With repeats, in order along the path.
    """
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    n = max(2, int(np.ceil(np.hypot(*(q - p)) / (resolution / 5))) + 1)
    pts = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
    return np.column_stack([np.floor(pts[:, 1] / resolution),
                            np.floor(pts[:, 0] / resolution)]).astype(np.int64)


# ---- the map-maker ------------------------------------------------------------------------
@dataclass
class ScanReport:
    """What one scan did to the map."""

    rcds: int = 0
    ascribed: int = 0
    ambiguous: int = 0
    unexplained: int = 0
    created: int = 0


def _add_cells(store: list, cells: np.ndarray) -> None:
    """Append the cell indices ``cells`` (K, 2) to ``store``, folding the list into its
    distinct cells every 256 appends: the free-space marks are read as a set (the map's
    extent and its free cells), so a long run in one room holds no more than the room's
    cells (issue 21 item 6) and the map is the same."""
    store.append(cells)
    if len(store) >= 256:
        store[:] = [np.unique(np.vstack(store), axis=0)]


class LeeRecceMapper:
    """Lee and Recce's map-maker, fed one scan at a time (sections 4.5.2-4.5.4, 6.1.1).

    Call :meth:`add_scan` with each scan's pose; read the map with :meth:`features_map`,
    :meth:`grid` or :meth:`to_map` at any time.

    Parameters
    ----------
    params : LeeRecceParams, optional
        Default: ``LeeRecceParams()``.
    """

    def __init__(self, params: LeeRecceParams | None = None):
        self.params = params or LeeRecceParams()
        self.features: list[Feature] = []
        self.views: list[Viewpoint] = []
        self.scans = 0
        self.totals = ScanReport()
        self._free_beam: list[np.ndarray] = []  # world cell indices (i, j)
        self._free_path: list[np.ndarray] = []
        self._last_position: np.ndarray | None = None

    # -- one scan ---------------------------------------------------------------------
    def add_scan(self, pose, angles, ranges) -> ScanReport:
        """Fold one scan taken at ``pose`` (m, rad) into the map (4.5.3, 4.5.4).

        Parameters
        ----------
        pose : array_like, shape (3,)
            The robot's pose ``[x, y, heading]`` (m, rad, map frame).
        angles : array_like, shape (B,)
            Sensor bearings (rad, robot frame).
        ranges : array_like, shape (B,)
            Readings (m; NaN or at least ``max_range``: no echo).

        Returns
        -------
        ScanReport
        """
        p = self.params
        pose = np.asarray(pose, dtype=float)
        s = pose[:2]
        start = s if self._last_position is None else self._last_position
        _add_cells(self._free_path, path_cells(start, s, p.grid_resolution))
        self._last_position = s.copy()
        rcds = extract_rcds(angles, ranges, p.rcd_tolerance, p.max_range)
        report = ScanReport(rcds=len(rcds))
        centre, half = beam_interval(rcds, float(pose[2]), p.beam_half_width)
        m = match(self.features, pose, rcds, p)
        owner = m.unique()
        nfeas = m.feasible.sum(axis=1)
        changed: list[Feature] = []
        for r in np.flatnonzero(owner >= 0):
            ft = self.features[owner[r]]
            ft.points.append(m.contact[r, owner[r]].copy())
            self._mark_beam(s, centre[r], half[r], rcds.range[r])
            if all(ft is not c for c in changed):
                changed.append(ft)
        report.ascribed = int((owner >= 0).sum())
        report.ambiguous = int((nfeas > 1).sum())
        for ft in changed:
            ft.refit()
        for ft in changed:
            if ft.kind == "line" and any(ft is f for f in self.features):
                merge_lines(self.features, ft, p.overlap)
        # readings no feature explains wait for the circle test
        loose = np.flatnonzero(nfeas == 0)
        report.unexplained = len(loose)
        view = Viewpoint(s.copy(), rcds.subset(loose), centre[loose], half[loose], self.scans)
        self.views = (self.views + [view])[-3:]
        if len(self.views) == 3:
            report.created = self._create_features()
        if p.cut_lines:
            cut_lines(self.features, pose, rcds, p)
        if p.point_chains:
            chain_points(self.features, p)
        if p.merge_fragments:
            merge_fragments(self.features, p)
        self.scans += 1
        for key in ("rcds", "ascribed", "ambiguous", "unexplained", "created"):
            setattr(self.totals, key, getattr(self.totals, key) + getattr(report, key))
        return report

    def _create_features(self) -> int:
        p = self.params
        found = circle_test(self.views, p.circle_tolerance, p.min_baseline,
                            p.max_baseline)
        if not found:
            return 0
        used = [set(), set(), set()]
        for kind, idx, _res, contacts in found:
            ft = Feature(kind, [c.copy() for c in contacts], min_spread=p.min_line_spread)
            if kind == "line":
                # the circle test's normal is the line's direction until the points spread
                v, c = self.views[0], contacts[0]
                ft.normal_angle = float(np.arctan2(c[1] - v.position[1], c[0] - v.position[0]))
            ft.refit()
            self.features.append(ft)
            for k, v in enumerate(self.views):
                self._mark_beam(v.position, v.centre[idx[k]], v.half[idx[k]],
                                v.rcds.range[idx[k]])
                used[k].add(idx[k])
            if kind == "line":
                merge_lines(self.features, ft, p.overlap)
        # a reading makes at most one feature
        for k, v in enumerate(self.views):
            keep = np.array([i for i in range(len(v.rcds)) if i not in used[k]], dtype=int)
            self.views[k] = Viewpoint(v.position, v.rcds.subset(keep), v.centre[keep],
                                      v.half[keep], v.index)
        return len(found)

    def _mark_beam(self, position, centre, half, rng) -> None:
        p = self.params
        _add_cells(self._free_beam, beam_cells(position, float(centre), float(half),
                                               float(rng) - p.beam_free_margin,
                                               p.grid_resolution))

    # -- reading the map ----------------------------------------------------------------
    def grid(self) -> Grid:
        """The free-space map (4.5.4) on a world-aligned 10 cm grid covering every mark.

        Returns
        -------
        Grid
            Map frame; empty (shape (0, 0)) before any mark.
        """
        p = self.params
        res = p.grid_resolution
        beam = np.vstack([np.zeros((0, 2), np.int64)] + self._free_beam)
        path = np.vstack([np.zeros((0, 2), np.int64)] + self._free_path)
        occ = self._feature_cells()
        allc = np.vstack([beam, path, occ])
        if len(allc) == 0:
            return Grid.empty([0.0, 0.0], (0, 0), res)
        lo = allc.min(axis=0) - 1
        hi = allc.max(axis=0) + 1
        g = Grid.empty(np.round(lo[::-1] * res, 10), tuple(int(v) for v in hi - lo + 1), res)
        free = np.zeros(g.shape, bool)
        free[beam[:, 0] - lo[0], beam[:, 1] - lo[1]] = True
        free[path[:, 0] - lo[0], path[:, 1] - lo[1]] = True
        g.marks[free] = FREE
        # would-be-free cells within one ARNE width of a feature are dangerous (4.5.4)
        if self.features:
            centres = g.centres()[free.ravel()]
            dist = self.distance_to_features(centres)
            fi, fj = np.nonzero(free)
            close = dist < p.danger
            g.marks[fi[close], fj[close]] = DANGEROUS
        g.marks[occ[:, 0] - lo[0], occ[:, 1] - lo[1]] = OCCUPIED
        return g

    def _feature_cells(self) -> np.ndarray:
        res = self.params.grid_resolution
        pts = [np.zeros((0, 2))]
        for ft in self.features:
            if ft.kind == "point":
                pts.append(ft.position[None])
            else:
                n = max(2, int(np.ceil(ft.length / (res / 4))) + 1)
                pts.append(ft.a + np.linspace(0, 1, n)[:, None] * (ft.b - ft.a))
        q = np.vstack(pts)
        return np.column_stack([np.floor(q[:, 1] / res),
                                np.floor(q[:, 0] / res)]).astype(np.int64)

    def distance_to_features(self, points) -> np.ndarray:
        """Distance (m) from each point ``(N, 2)`` to the nearest mapped feature.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Points (m, map frame).

        Returns
        -------
        ndarray, shape (N,)
            ``inf`` with no features.
        """
        q = np.asarray(points, float).reshape(-1, 2)
        best = np.full(len(q), np.inf)
        lines = [f for f in self.features if f.kind == "line"]
        pts = [f.position for f in self.features if f.kind == "point"]
        if lines:
            best = np.minimum(best, geometry.point_segment_distance(
                q, np.array([f.a for f in lines]), np.array([f.b for f in lines])).min(axis=1))
        if pts:
            e = np.array(pts)
            best = np.minimum(best, np.hypot(q[:, None, 0] - e[None, :, 0],
                                             q[:, None, 1] - e[None, :, 1]).min(axis=1))
        return best

    def feature_dicts(self) -> list[dict]:
        """The features as map-file dicts: lines as walls (surface unknown), points as edges.

        Returns
        -------
        list of dict
        """
        out = []
        for ft in self.features:
            out.append(wall(ft.a, ft.b, "unknown") if ft.kind == "line" else edge(ft.position))
        return out

    def to_map(self) -> SonarMap:
        """The map file's map: features, free-space grid and the run's RCD counts.

        Returns
        -------
        SonarMap
        """
        t = self.totals
        return SonarMap("leerecce", self.scans, self.feature_dicts(), self.grid(),
                        {"leerecce": {"rcds": t.rcds, "ascribed": t.ascribed,
                                      "ambiguous": t.ambiguous, "created": t.created}})


def build_map(scans, model=None, params: LeeRecceParams | None = None) -> SonarMap:
    """Lee and Recce's map from a list of :class:`~thesis_lib.trace.Scan` (4.5.2-4.5.4).

    Each scan is placed at its ``best_pose`` (pose if localised, else odometry). ``model``
    (a chapter 8 sensor model) is accepted for the common interface and not used: this
    method has no probabilistic sensor model.

    Parameters
    ----------
    scans : list of Scan
    model : SensorModel, optional
        Not used.
    params : LeeRecceParams, optional

    Returns
    -------
    SonarMap
    """
    mapper = LeeRecceMapper(params)
    for sc in scans:
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
    return mapper.to_map()
