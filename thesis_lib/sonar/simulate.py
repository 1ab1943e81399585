"""The world that produces sonar readings: chapter 8's models as a simulator (8.5.2, 10.5.2).

For each ping (sensor position and beam heading) every reflector's direct echo is drawn
from the chapter 8 model at its geometry; the first echo to arrive wins (9.2.1, figure
9.1); ranges are quantised to 1 cm; no echo within 2.53 m is the maximum reading (NaN).

What the models leave open (8.5.2) is filled in physically:

- *Multiple specular reflection* by the virtual features of figure 8.12: every feature
  mirrored in every specular wall, and those images mirrored again (up to two bounces).
  An image is valid only where the unfolded path from the sensor to its reflection point
  really passes through the mirror segment(s); its echo is drawn from the model at the
  unfolded geometry (distance and incidence). So an obliquely lit specular wall gives no
  direct return but often a long one via a wall beside it, as in figure 8.8.
- *Wall ends and convex corners* act as sharp edges (``world.Environment.edge_reflectors``),
  seen only from the open side of the corner.
- *Concave corners between two specular walls* act as corner reflectors: a point target at
  the corner whose strength follows the specular model (a 90-degree corner returns sound
  along its incoming path, like a wall at normal incidence).
- *Cylinders* are convex specular reflectors, not knife edges (the cause of the column
  mislocation of 9.6.3): the echo comes from the surface point facing the sensor, at range
  ``|c - s| - radius``, with received power ``P(theta) * R / (R + 2 d)`` (the spreading of a
  convex cylindrical mirror), scored with the sharp-edge regression on received power.
- *Rough walls* return from the beam portion at ``theta_r`` (equation 8.1) when that ray
  meets the wall; near a wall end, where it misses but the wall is still inside the
  figure 9.3 beam, the return comes from the nearest end.
- *Occlusion*: an echo counts only if every leg of its path is clear of other walls and
  cylinders.

Randomness comes only from the Generator passed to :meth:`Sonar.ping`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from thesis_lib import geometry
from thesis_lib.sonar.model import (
    THESIS_MODEL,
    SensorModel,
    log_power,
    return_angle,
    rough_wall,
    sharp_edge,
    specular_wall,
)
from thesis_lib.world import Environment

EDGE, CORNER, CYLINDER = 0, 1, 2
_EPS = 1e-3  # m: legs of a path are shortened by this at each end for occlusion tests


@dataclass(frozen=True)
class SimulatorParams:
    """Settings of the simulator that are not chapter 8 model parameters."""

    max_bounces: int = 2  # multiple specular reflections followed (8.5.2, figure 8.12)
    rough_end_returns: bool = True  # a rough wall's end inside the 9.3 beam still echoes
    corner_reflectors: bool = True  # concave corners between specular walls echo
    can_model: str = "surface"  # cylinders: "surface" (a convex mirror, above) or
    #   "knife-edge" (opt-in: the facing surface point echoes as a sharp edge, power
    #   P(theta) lambda / d; the cans 9.6.3 says the edge model was made for)

    def __post_init__(self):
        if self.can_model not in ("surface", "knife-edge"):
            raise ValueError(f"can_model must be 'surface' or 'knife-edge', not "
                             f"{self.can_model!r}")


@dataclass
class _Reflectors:
    """Reflectors (real and virtual) as flat arrays, with the mirror chain of each."""

    # wall-like entries
    wa: np.ndarray
    wb: np.ndarray
    wspec: np.ndarray
    wsrc: np.ndarray  # index of the real wall
    # point-like entries
    pp: np.ndarray
    pkind: np.ndarray
    pradius: np.ndarray
    psector: np.ndarray  # (K, 2) start, width (rad) seen from; width 2 pi = everywhere
    powners: list  # real walls that make a derived edge or corner, per entry
    pcyl: np.ndarray  # index of the real cylinder, -1 otherwise
    # mirror chains: for each entry (walls first, then points) the real mirror walls
    # (-1 = none) and the mirror segments in unfolded space
    order: np.ndarray
    m1: np.ndarray
    m2: np.ndarray
    m1a: np.ndarray
    m1b: np.ndarray
    m2a: np.ndarray
    m2b: np.ndarray


class Sonar:
    """The simulated Polaroid sonar in a room.

    Parameters
    ----------
    env : Environment
        The room (m, room frame); every wall rough or specular.
    model : SensorModel, optional
        The true sensor (default: the thesis's values, ``THESIS_MODEL``).
    params : SimulatorParams, optional
        Bounces followed and the cylinder model (default: ``SimulatorParams()``).

    Raises
    ------
    ValueError
        If a wall of ``env`` has surface ``unknown``.

    Examples
    --------
    >>> from thesis_lib.world import load_environment
    >>> sonar = Sonar(load_environment("empty"))
    >>> r = sonar.ping(np.array([[2.0, 1.0, -np.pi / 2]]), np.random.default_rng(0))
    >>> bool(0.9 < r[0] < 1.1)   # the south wall, 1 m away, brick
    True
    """

    def __init__(self, env: Environment, model: SensorModel | None = None,
                 params: SimulatorParams | None = None):
        if any(w.surface == "unknown" for w in env.walls):
            bad = next(w.id for w in env.walls if w.surface == "unknown")
            raise ValueError(f"environment {env.name!r}: wall {bad!r} has surface 'unknown'; "
                             "the simulator needs specular or rough")
        self.env = env
        self.model = model or THESIS_MODEL
        self.params = params or SimulatorParams()
        self._walls_a = env.wall_a
        self._walls_b = env.wall_b
        self._cyl_c = env.cylinder_centers
        self._cyl_r = env.cylinder_radii
        self.ref = self._build()

    # ---- building the reflector set ----------------------------------------------------
    def _base_points(self):
        pts, kind, rad, sector, owners, cyl = [], [], [], [], [], []
        for e in self.env.edge_reflectors():
            pts.append(e.position)
            kind.append(EDGE)
            rad.append(0.0)
            sector.append(e.sector if e.sector is not None else (0.0, geometry.TWO_PI))
            owners.append(tuple(e.walls))
            cyl.append(-1)
        if self.params.corner_reflectors:
            for pos, walls, sec in _concave_specular_corners(self.env):
                pts.append(pos)
                kind.append(CORNER)
                rad.append(0.0)
                sector.append(sec)
                owners.append(walls)
                cyl.append(-1)
        for k, c in enumerate(self.env.cylinders):
            pts.append(c.center)
            kind.append(CYLINDER)
            rad.append(c.radius)
            sector.append((0.0, geometry.TWO_PI))
            owners.append(())
            cyl.append(k)
        return (np.array(pts, float).reshape(-1, 2), np.array(kind, int),
                np.array(rad, float), np.array(sector, float).reshape(-1, 2), owners,
                np.array(cyl, int))

    def _build(self) -> _Reflectors:
        A, B = self._walls_a, self._walls_b
        spec = self.env.wall_specular
        nw = len(A)
        P, kind, rad, sector, owners, cyl = self._base_points()
        mirrors = np.flatnonzero(spec)
        nan2 = np.full(2, np.nan)
        W = {"a": [], "b": [], "spec": [], "src": [], "order": [], "m1": [], "m2": [],
             "m1a": [], "m1b": [], "m2a": [], "m2b": []}
        Q = {"p": [], "kind": [], "rad": [], "sector": [], "owners": [], "cyl": [],
             "order": [], "m1": [], "m2": [], "m1a": [], "m1b": [], "m2a": [], "m2b": []}

        def add_wall(a, b, j, order, k1, k2, m1a, m1b, m2a, m2b):
            W["a"].append(a), W["b"].append(b), W["spec"].append(spec[j]), W["src"].append(j)
            W["order"].append(order), W["m1"].append(k1), W["m2"].append(k2)
            W["m1a"].append(m1a), W["m1b"].append(m1b), W["m2a"].append(m2a)
            W["m2b"].append(m2b)

        def add_point(p, i, sec, order, k1, k2, m1a, m1b, m2a, m2b):
            Q["p"].append(p), Q["kind"].append(kind[i]), Q["rad"].append(rad[i])
            Q["sector"].append(sec), Q["owners"].append(owners[i]), Q["cyl"].append(cyl[i])
            Q["order"].append(order), Q["m1"].append(k1), Q["m2"].append(k2)
            Q["m1a"].append(m1a), Q["m1b"].append(m1b), Q["m2a"].append(m2a)
            Q["m2b"].append(m2b)

        for j in range(nw):
            add_wall(A[j], B[j], j, 0, -1, -1, nan2, nan2, nan2, nan2)
        for i in range(len(P)):
            add_point(P[i], i, sector[i], 0, -1, -1, nan2, nan2, nan2, nan2)
        if self.params.max_bounces >= 1:
            for k in mirrors:
                ka, kb = A[k], B[k]
                for j in range(nw):
                    if j == k:
                        continue
                    ia, ib = geometry.reflect(np.vstack([A[j], B[j]]), ka, kb)
                    add_wall(ia, ib, j, 1, k, -1, ka, kb, nan2, nan2)
                for i in range(len(P)):
                    if k in owners[i]:
                        continue
                    add_point(geometry.reflect(P[i], ka, kb)[0], i,
                              _mirror_sector(sector[i], ka, kb), 1, k, -1, ka, kb, nan2, nan2)
        if self.params.max_bounces >= 2:
            for k1 in mirrors:
                for k2 in mirrors:
                    if k2 == k1:
                        continue
                    a1, b1 = A[k1], B[k1]
                    m2a, m2b = geometry.reflect(np.vstack([A[k2], B[k2]]), a1, b1)
                    for j in range(nw):
                        if j in (k1, k2):
                            continue
                        img = geometry.reflect(np.vstack([A[j], B[j]]), A[k2], B[k2])
                        img = geometry.reflect(img, a1, b1)
                        add_wall(img[0], img[1], j, 2, k1, k2, a1, b1, m2a, m2b)
                    for i in range(len(P)):
                        if k1 in owners[i] or k2 in owners[i]:
                            continue
                        img = geometry.reflect(geometry.reflect(P[i], A[k2], B[k2]), a1, b1)[0]
                        sec = _mirror_sector(_mirror_sector(sector[i], A[k2], B[k2]), a1, b1)
                        add_point(img, i, sec, 2, k1, k2, a1, b1, m2a, m2b)

        def arr(x, shape=(-1, 2)):
            return np.array(x, float).reshape(shape)

        order = np.array(W["order"] + Q["order"], int)
        return _Reflectors(
            wa=arr(W["a"]), wb=arr(W["b"]), wspec=np.array(W["spec"], bool),
            wsrc=np.array(W["src"], int), pp=arr(Q["p"]), pkind=np.array(Q["kind"], int),
            pradius=np.array(Q["rad"], float), psector=arr(Q["sector"]),
            powners=Q["owners"], pcyl=np.array(Q["cyl"], int), order=order,
            m1=np.array(W["m1"] + Q["m1"], int), m2=np.array(W["m2"] + Q["m2"], int),
            m1a=arr(W["m1a"] + Q["m1a"]), m1b=arr(W["m1b"] + Q["m1b"]),
            m2a=arr(W["m2a"] + Q["m2a"]), m2b=arr(W["m2b"] + Q["m2b"]))

    @property
    def n_virtual(self) -> int:
        """How many virtual (mirrored) reflectors the room has.

        Returns
        -------
        int
        """
        return int((self.ref.order > 0).sum())

    # ---- echoes ------------------------------------------------------------------------
    def echo_distributions(self, sensor):
        """Every echo that could come back, as flat arrays over (ping, reflector) pairs.

        Pairs that cannot echo within range (too far, facing away, outside an edge's open
        sector, off the wall) are left out before the model is evaluated.

        Parameters
        ----------
        sensor : array_like, shape (N, 3)
            Sensor poses ``[x, y, beam heading]`` (m, rad, room frame).

        Returns
        -------
        row, col : ndarray of int, shape (K,)
            The ping and the reflector (index into ``self.ref``) of each pair.
        p : ndarray, shape (K,)
            The echo's probability.
        mu, sigma : ndarray, shape (K,)
            Its mean range and s.d. (m).
        q : ndarray, shape (K, 2)
            Its reflection point in unfolded space (m).
        """
        s = np.asarray(sensor, dtype=float).reshape(-1, 3)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            w = self._wall_echoes(s)
            pt = self._point_echoes(s)
            row, col, p, mu, sigma, q = (np.concatenate([x, y]) for x, y in zip(w, pt,
                                                                                 strict=True))
            virt = self.ref.order[col] > 0
            if virt.any():
                i = np.flatnonzero(virt)
                c = col[i]
                s2 = s[row[i], :2]
                ok1, u1 = geometry.crossing(s2, q[i], self.ref.m1a[c], self.ref.m1b[c])
                two = self.ref.order[c] == 2
                ok2, u2 = geometry.crossing(s2, q[i], self.ref.m2a[c], self.ref.m2b[c])
                ok = ok1 & np.where(two, ok2 & (u2 > u1), True)
                p[i] = p[i] * ok
        keep = p > 0
        return row[keep], col[keep], p[keep], mu[keep], sigma[keep], q[keep]

    def _wall_echoes(self, s):
        m = self.model
        R = self.ref
        reach = m.max_range + 0.1
        d, theta_b, normal = _incidence(s, R.wa, R.wb)
        ok = (np.abs(theta_b) < np.pi / 2) & (d < reach)
        foot, frac = geometry.perpendicular_foot(s[:, :2], R.wa, R.wb)
        spec = np.broadcast_to(R.wspec[None, :], d.shape)
        ok &= ~spec | ((frac >= 0.0) & (frac <= 1.0))
        row, col = np.nonzero(ok)
        d, tb, nrm, sp = d[row, col], theta_b[row, col], normal[row, col], spec[row, col]
        sxy = s[row, :2]
        p = np.zeros(len(row))
        mu = np.zeros(len(row))
        sigma = np.zeros(len(row))
        q = foot[row, col].copy()
        # specular: the perpendicular foot on the wall (8.3.3)
        i = np.flatnonzero(sp)
        p[i], mu[i], sigma[i] = specular_wall(d[i], tb[i], m)
        # rough: the ray at theta_r from the normal (8.3.2, equation 8.1)
        j = np.flatnonzero(~sp)
        tr = return_angle(tb[j], m.rough.phi)
        psi = nrm[j] + tr
        a, b = R.wa[col[j]], R.wb[col[j]]
        t = _ray_hits_flat(sxy[j], psi, a, b)
        hit = np.isfinite(t)
        pj, muj, sj = rough_wall(d[j], tb[j], m)
        qj = sxy[j] + np.where(hit, t, 0.0)[:, None] * np.column_stack([np.cos(psi),
                                                                        np.sin(psi)])
        if self.params.rough_end_returns:
            # near a wall end the theta_r ray misses; the end still echoes if the wall is
            # inside the figure 9.3 beam around theta_r
            end = (~hit) & (R.order[col[j]] == 0) & _in_beam_flat(
                sxy[j], psi, a, b, m.endpoint_half_width)
            da = np.hypot(*(a - sxy[j]).T)
            db = np.hypot(*(b - sxy[j]).T)
            near_a = da <= db
            dend = np.where(near_a, da, db)
            qend = np.where(near_a[:, None], a, b)
            ang = np.arccos(np.clip(d[j] / np.maximum(dend, 1e-9), -1.0, 1.0))
            _, _, send = rough_wall(d[j], ang + m.rough.phi, m)
            muj = np.where(end, dend, muj)
            sj = np.where(end, send, sj)
            qj = np.where(end[:, None], qend, qj)
            hit = hit | end
        p[j], mu[j], sigma[j], q[j] = pj * hit, muj, sj, qj
        return row, col, p, mu, sigma, q

    def _point_echoes(self, s):
        m = self.model
        R = self.ref
        nwl = len(R.wa)
        v = R.pp[None] - s[:, None, :2]
        dist = np.hypot(v[..., 0], v[..., 1])
        bearing = np.arctan2(v[..., 1], v[..., 0])
        theta = geometry.wrap_angle(s[:, 2:3] - bearing)
        rad = R.pradius[None]
        back = geometry.wrap_angle(bearing + np.pi - R.psector[None, :, 0])
        back = np.where(back < 0, back + geometry.TWO_PI, back)
        ok = ((np.abs(theta) < np.pi / 2) & (back <= R.psector[None, :, 1])
              & (dist > rad) & (dist - rad < m.max_range + 0.1))
        row, col = np.nonzero(ok)
        dist, th, vv = dist[row, col], theta[row, col], v[row, col]
        kind = R.pkind[col]
        r = R.pradius[col]
        p = np.zeros(len(row))
        mu = np.zeros(len(row))
        sigma = np.zeros(len(row))
        i = np.flatnonzero(kind == EDGE)
        p[i], mu[i], sigma[i] = sharp_edge(dist[i], th[i], m)
        i = np.flatnonzero(kind == CORNER)
        p[i], mu[i], sigma[i] = specular_wall(dist[i], th[i], m)
        i = np.flatnonzero(kind == CYLINDER)
        # a convex cylindrical mirror: the surface point facing the sensor, power spread
        # by R / (R + 2 d)
        dsurf = np.maximum(dist[i] - r[i], 1e-3)
        if self.params.can_model == "knife-edge":  # opt-in: a sharp edge at that point
            p[i], mu[i], sigma[i] = sharp_edge(dsurf, th[i], m)
        else:
            lp = log_power(th[i], m.ka, m.power_floor) + np.log(r[i] / (r[i] + 2.0 * dsurf))
            e = m.edge
            p[i] = expit(e.alpha + e.beta * lp)
            mu[i] = dsurf + e.eta + e.zeta * lp * lp
            sigma[i] = e.sigma
        q = R.pp[col] - r[:, None] * vv / np.maximum(dist, 1e-9)[:, None]
        return row, col + nwl, p, mu, sigma, q

    def ping(self, sensor, rng: np.random.Generator, *, return_source: bool = False):
        """Simulated readings for sensor poses ``(N, 3)`` ``[x, y, beam heading]`` (m, rad).

        The first echo to arrive along a clear path gives the reading.

        Parameters
        ----------
        sensor : array_like, shape (N, 3)
            Sensor poses (m, rad, room frame).
        rng : numpy.random.Generator
            Draws which echoes come back and their ranges.
        return_source : bool
            Also return the source and bounces of each reading.

        Returns
        -------
        r : ndarray, shape (N,)
            Ranges (m; multiples of the resolution, NaN for no echo).
        source : ndarray of int, shape (N,)
            With ``return_source``: the reflector that gave each reading (-1 for none).
        bounces : ndarray of int, shape (N,)
            With ``return_source``: its specular bounces (0 direct; -1 none).
        """
        s = np.asarray(sensor, dtype=float).reshape(-1, 3)
        m = self.model
        n = len(s)
        row, col, p, mu, sigma, q = self.echo_distributions(s)
        u = rng.random(len(p))
        x = mu + sigma * rng.standard_normal(len(p))
        h = m.resolution / 2
        cand = (u < p) & (x < m.max_range - h)
        row, col, x, q = row[cand], col[cand], np.maximum(x[cand], 0.0), q[cand]
        # the first echo to arrive wins, if its path is clear: nearest first per ping
        order = np.lexsort((x, row))
        row, col, x, q = row[order], col[order], x[order], q[order]
        best = np.full(n, np.inf)
        src = np.full(n, -1)
        alive = np.ones(len(row), dtype=bool)
        while alive.any():
            idx = np.flatnonzero(alive)
            first = idx[np.r_[True, row[idx][1:] != row[idx][:-1]]]
            clear = self._clear(s[row[first]], col[first], q[first])
            won = first[clear]
            best[row[won]] = x[won]
            src[row[won]] = col[won]
            alive[first[~clear]] = False
            alive &= ~np.isin(row, row[won])
        with np.errstate(invalid="ignore"):
            r = np.round(best / m.resolution) * m.resolution
        r = np.where(np.isfinite(best) & (r < m.max_range - h), np.round(r, 6), np.nan)
        if return_source:
            bounces = np.where(src >= 0, self.ref.order[np.maximum(src, 0)], -1)
            return r, src, bounces
        return r

    # ---- occlusion -----------------------------------------------------------------------
    def _clear(self, s, cols, q):
        """Whether the path of reflector ``cols[i]`` from sensor ``s[i]`` is unobstructed."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self._clear_inner(s, cols, q)

    def _clear_inner(self, s, cols, q):
        R = self.ref
        nwl = len(R.wa)
        order = R.order[cols]
        m1 = R.m1[cols]
        m2 = R.m2[cols]
        # the real reflectors to exclude: the reflector itself, owner walls, the mirrors
        own_wall = np.where(cols < nwl, R.wsrc[np.minimum(cols, nwl - 1)], -1)
        pi = cols - nwl
        own_cyl = np.full(len(cols), -1)
        is_pt = cols >= nwl
        own_cyl[is_pt] = R.pcyl[pi[is_pt]]
        nw = len(self._walls_a)
        excl = np.zeros((len(cols), nw), dtype=bool)
        rows = np.arange(len(cols))
        has_own = own_wall >= 0
        excl[rows[has_own], own_wall[has_own]] = True
        for i in np.flatnonzero(cols >= nwl):
            for w in R.powners[pi[i]]:
                excl[i, w] = True
        # the legs of the path in real space
        s2 = s[:, :2]
        legs = []
        one = order >= 1
        if not one.any():
            legs.append((s2, q, excl, None))
        else:
            q_real = q.copy()
            # first mirror crossing (unfolded space = real space up to the first mirror)
            c1 = np.where(one[:, None], _cross_point(s2, q, R.m1a[cols], R.m1b[cols]), q)
            two = order == 2
            c2u = np.where(two[:, None], _cross_point(s2, q, R.m2a[cols], R.m2b[cols]), q)
            # fold back to real space
            c2 = c2u.copy()
            for i in np.flatnonzero(one):
                a1, b1 = self._walls_a[m1[i]], self._walls_b[m1[i]]
                if two[i]:
                    c2[i] = geometry.reflect(c2u[i], a1, b1)[0]
                    a2, b2 = self._walls_a[m2[i]], self._walls_b[m2[i]]
                    q_real[i] = geometry.reflect(geometry.reflect(q[i], a1, b1), a2, b2)[0]
                else:
                    q_real[i] = geometry.reflect(q[i], a1, b1)[0]
            e1 = excl.copy()
            e1[rows[one], m1[one]] = True
            legs.append((s2, c1, e1, None))  # sensor to first mirror (or reflector)
            e2 = e1.copy()
            e2[rows[two], m2[two]] = True
            legs.append((c1, np.where(two[:, None], c2, q_real), e2, one))
            e3 = excl.copy()
            e3[rows[two], m2[two]] = True
            legs.append((c2, q_real, e3, two))
        blocked = np.zeros(len(cols), dtype=bool)
        for p0, p1, ex, active in legs:
            blocked |= self._leg_blocked(p0, p1, ex, own_cyl, active)
        return ~blocked

    def _leg_blocked(self, p0, p1, excl, own_cyl, active):
        d = p1 - p0
        length = np.hypot(d[:, 0], d[:, 1])
        use = length > 2 * _EPS
        if active is not None:
            use &= active
        if not use.any():
            return np.zeros(len(p0), dtype=bool)
        u = d / np.maximum(length, 1e-12)[:, None]
        a0 = p0 + _EPS * u
        a1 = p1 - _EPS * u
        out = np.zeros(len(p0), dtype=bool)
        if len(self._walls_a):
            hit, _ = geometry.crossing(a0[:, None], a1[:, None], self._walls_a[None],
                                       self._walls_b[None])
            out |= (hit & ~excl).any(axis=1)
        if len(self._cyl_c):
            t = geometry.ray_circle_distance(a0, u, self._cyl_c, self._cyl_r)
            hitc = t < (length - 2 * _EPS)[:, None]
            k = np.arange(len(self._cyl_c))[None]
            hitc &= k != own_cyl[:, None]
            out |= hitc.any(axis=1)
        return out & use


def _incidence(s, a, b):
    foot, _ = geometry.perpendicular_foot(s[:, :2], a, b)
    v = foot - s[:, None, :2]
    d = np.hypot(v[..., 0], v[..., 1])
    normal = np.arctan2(v[..., 1], v[..., 0])
    return d, geometry.wrap_angle(s[:, 2:3] - normal), normal


def _ray_hits_flat(origins, psi, a, b):
    """Distance along rays at angles ``psi`` (K,) from ``origins`` (K, 2) to segments a-b (K, 2)."""
    dx, dy = np.cos(psi), np.sin(psi)
    e = b - a
    denom = dx * e[:, 1] - dy * e[:, 0]
    ao = a - origins
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[:, 0] * e[:, 1] - ao[:, 1] * e[:, 0]) / denom
        u = (ao[:, 0] * dy - ao[:, 1] * dx) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf)


def _in_beam_flat(origins, direction, a, b, half_width):
    """Figure 9.3's test, row by row: does segment a-b meet the beam around ``direction``?"""
    ua = geometry.wrap_angle(np.arctan2(a[:, 1] - origins[:, 1], a[:, 0] - origins[:, 0])
                             - direction)
    ub = geometry.wrap_angle(np.arctan2(b[:, 1] - origins[:, 1], b[:, 0] - origins[:, 0])
                             - direction)
    lo, hi = np.minimum(ua, ub), np.maximum(ua, ub)
    wraps = hi - lo > np.pi
    return np.where(wraps, (hi <= half_width) | (lo >= -half_width),
                    (lo <= half_width) & (hi >= -half_width))


def _cross_point(p, q, a, b):
    """Crossing point of segments p-q and a-b, row by row (``(K, 2)`` each)."""
    _, u = geometry.crossing(p, q, a, b)
    u = np.nan_to_num(u, nan=1.0)
    return p + u[:, None] * (q - p)


def _mirror_sector(sector, a, b):
    """The sector ``(start, width)`` seen in a mirror: directions reflect, order reverses."""
    start, width = float(sector[0]), float(sector[1])
    if width >= geometry.TWO_PI - 1e-9:
        return (0.0, geometry.TWO_PI)
    end = geometry.reflect_angle(start, a, b)
    return (float(geometry.wrap_angle(end - width)), width)


def _concave_specular_corners(env: Environment):
    """Concave corners where two specular walls meet: ``(position, walls, sector)``.

    The sector is the open gap (narrower than pi) between the two walls.
    """
    out = []
    a, b = env.wall_a, env.wall_b
    n = len(env.walls)
    spec = env.wall_specular
    ends = np.vstack([a, b])
    reach = env._reachable_fine()
    for i in range(n):
        for j in range(i + 1, n):
            if not (spec[i] and spec[j]):
                continue
            for pi_ in (a[i], b[i]):
                for pj in (a[j], b[j]):
                    if np.hypot(*(pi_ - pj)) > 1e-3:
                        continue
                    far_i = b[i] if np.allclose(pi_, a[i]) else a[i]
                    far_j = b[j] if np.allclose(pj, a[j]) else a[j]
                    ti = np.arctan2(far_i[1] - pi_[1], far_i[0] - pi_[0])
                    tj = np.arctan2(far_j[1] - pi_[1], far_j[0] - pi_[0])
                    gap = float(geometry.wrap_angle(tj - ti))
                    start, width = (ti, gap) if gap > 0 else (tj, -gap)
                    if width >= np.pi - 1e-6:
                        continue
                    probe = pi_ + 0.05 * geometry.unit(start + width / 2)
                    if reach is not None and not reach(probe):
                        continue
                    out.append(((float(pi_[0]), float(pi_[1])), (i, j),
                                (float(geometry.wrap_angle(start)), float(width))))
    del ends
    return out
