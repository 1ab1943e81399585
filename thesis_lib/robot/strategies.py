"""Exploration strategies for ARNE: the policies compared by ``thesis strategies`` (9.6.6).

Lee and Recce (1997) built their mapping system to compare exploration strategies, "from
those that are totally reactive, such as wall-following, to those that use the developing
map to focus attention on the unexamined parts of the environment" (their abstract); the
thesis's chapter 9 data all came from one of them, wall following in steps of about 30 cm
(9.4.3), and 9.6.6 proposes repeating the comparison with the new mapper, which can map
with any step length. The policies here (issue 24) all take a ``step`` length (m), run on
the same robot, sonar world and seeds, and decide from what the robot itself has, never
from the true room:

``wall``
    :class:`~thesis_lib.robot.explore.WallFollower` (the chapter 9 runs).
``random``
    :class:`RandomWalk`: a random walk that only uses the bumper. It drives straight in
    steps of ``step``, its heading wandering by a uniform random turn of at most
    ``wander`` before each step; after a bump it backs off and turns by a uniform random
    angle between 90 and 270 degrees. (Our choice of random walk: "bounce" rather than a
    fresh random heading every step, which diffuses far more slowly.)
``frontier``
    :class:`FrontierExplorer`: Yamauchi's (1997) frontier-based exploration on the robot's
    own free-space grid (4.5.4): the robot runs Lee and Recce's EKF and map-maker on line
    (the same :mod:`thesis_lib.mapping.ekf` the pipeline runs afterwards, so its poses are
    the ones the mappers get), and after each scan plans the shortest path through free
    cells (Jarvis and Byrne, :mod:`thesis_lib.mapping.planning`) to the nearest frontier:
    a free cell next to an unknown one, in a frontier region of at least ``min_region``
    cells, at least ``min_distance`` along the path and not within ``visited_radius`` of
    a viewpoint already used. It then turns towards the path point one step along and
    drives up to one step. A frontier it keeps aiming at without getting nearer (for
    ``patience`` steps) is marked inaccessible, as Yamauchi does, and no longer a target.
    With no frontier left (or none reachable) it drives towards the most open direction
    of its last scan.
``hybrid``
    :class:`HybridExplorer`: our reconstruction of the hybrid strategies Lee and Recce
    found most promising ("the robustness of reactive navigation and the directive power
    of map-based strategies"; we do not have their exact rules): wall following until
    the robot is back within ``loop_radius`` of a viewpoint at least ``loop_age`` scans
    old (it has gone round something), then frontier exploration for up to
    ``frontier_steps`` steps, then wall following again from wherever it is.

Every policy has the wall follower's interface (``observe(angles, ranges, odometry)``
after each scan, ``next_command()``, ``outcome(cmd, measured, bumped)``) and so runs in
:class:`~thesis_lib.robot.explore.Explorer` unchanged; the random policies draw from a
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from thesis_lib import geometry
from thesis_lib.errors import InputError
from thesis_lib.mapping import ekf
from thesis_lib.mapping.grid import FREE, UNKNOWN
from thesis_lib.mapping.planning import CellGraph, distance_transform, path_nodes
from thesis_lib.robot.explore import Command, PlannedMoves, WallFollower, WallFollowParams

STRATEGIES = ("wall", "random", "frontier", "hybrid")
DESCRIPTIONS = {
    "wall": "wall following (Lee and Recce; the chapter 9 runs)",
    "random": "random walk with the bumper",
    "frontier": "frontier exploration on the free-space grid (Yamauchi 1997)",
    "hybrid": "wall following, frontier exploration after each loop (our reconstruction)",
}


@dataclass(frozen=True)
class RandomWalkParams:
    """The random walk: straight steps, a little wander, a random turn after a bump."""

    step: float = 0.30  # m per step
    wander: float = math.radians(30.0)  # rad: largest random heading change per step
    backoff: float = 0.10  # m driven backwards after a bump
    bounce_min: float = math.pi / 2  # rad: the turn after a bump is uniform in
    bounce_max: float = 1.5 * math.pi  # [bounce_min, bounce_max]


@dataclass(frozen=True)
class FrontierParams:
    """Frontier exploration on the robot's own free-space grid."""

    step: float = 0.30  # m: longest forward move per step
    min_distance: float = 0.3  # m along the path: nearer frontier cells are not targets
    min_region: int = 2  # cells: smaller frontier regions are ignored (noise)
    visited_radius: float = 0.25  # m: frontier cells this near a past viewpoint are done
    robot_radius: float = 0.125  # m, ARNE's base (4.5.1)
    corridor: float = 0.19  # m, half-width of the path checked against the last scan
    safety: float = 0.10  # m kept clear in front after a step
    min_step: float = 0.05  # m: a shorter forward move is not worth making
    search_step: float = math.radians(18.0)  # rad: blocked headings are tried in these steps
    same_target: float = 0.3  # m: a target this near the last one is the same frontier
    patience: int = 4  # steps aiming at one frontier without getting nearer: inaccessible
    ekf: ekf.EkfParams = field(default_factory=ekf.EkfParams)


@dataclass(frozen=True)
class HybridParams:
    """Wall following with map-directed excursions."""

    step: float = 0.30
    loop_radius: float = 0.3  # m: back this near an old viewpoint = a loop is closed
    loop_age: int = 15  # scans: how old that viewpoint must be
    frontier_steps: int = 8  # steps of frontier exploration after a closed loop


def _turn(a: float) -> Command:
    return Command.turn(float(geometry.wrap_angle(a)))


class RandomWalk(PlannedMoves):
    """A random walk with the bumper (see the module docstring)."""

    def __init__(self, params: RandomWalkParams, rng: np.random.Generator):
        super().__init__()
        self.p = params
        self.rng = rng

    def observe(self, angles, ranges, odometry=None) -> list[Command]:
        p = self.p
        if self.bumped:
            turn = float(self.rng.uniform(p.bounce_min, p.bounce_max))
            self.plan = [Command.forward(-p.backoff), _turn(turn)]
        else:
            turn = float(self.rng.uniform(-p.wander, p.wander))
            self.plan = [_turn(turn), Command.forward(p.step)]
        self.plan = [c for c in self.plan if c.value != 0.0]
        self.bumped = False
        return list(self.plan)


class OnlineLocaliser(ekf.Localiser):
    """Lee and Recce's EKF and map-maker, one scan at a time (:class:`ekf.Localiser`),
    keeping the viewpoints."""

    def __init__(self, params: ekf.EkfParams):
        super().__init__(params)
        self.viewpoints: list[np.ndarray] = []

    def add_scan(self, angles, ranges, odometry) -> np.ndarray:
        """Fold one scan in; the pose estimate it was taken at."""
        x, _, _ = self.step(odometry, angles, ranges)
        self.viewpoints.append(x[:2].copy())
        return x


def clearance(pts: np.ndarray, direction: float, corridor: float, radius: float) -> float:
    """How far (m) the disc could drive along ``direction`` (robot frame) before the nearest
    echo point (robot frame) in its corridor; ``inf`` if none."""
    if len(pts) == 0:
        return math.inf
    c, s = math.cos(direction), math.sin(direction)
    x = pts[:, 0] * c + pts[:, 1] * s
    y = -pts[:, 0] * s + pts[:, 1] * c
    ahead = (x > 0) & (np.abs(y) < corridor)
    return float(x[ahead].min()) - radius if ahead.any() else math.inf


def frontier_target(grid, pose, viewpoints, params: FrontierParams):
    """The path (K, 2) (m) from the robot's cell to the nearest frontier cell, or None.

    Frontier cells are free cells with an unknown 4-neighbour, in 8-connected frontier
    regions of at least ``min_region`` cells, at least ``min_distance`` along the path
    and farther than ``visited_radius`` from every viewpoint in ``viewpoints``.
    """
    if grid.marks.size == 0:
        return None
    free = grid.marks == FREE
    i, j, ok = grid.cell_of(np.asarray(pose[:2], float)[None])
    if not ok[0]:
        return None
    passable = free.copy()
    passable[i[0], j[0]] = True  # the robot stands here, whatever the map says
    unknown = np.pad(grid.marks == UNKNOWN, 1, constant_values=True)
    near_unknown = (unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2]
                    | unknown[1:-1, 2:])
    frontier = free & near_unknown
    labels, n = ndimage.label(frontier, structure=np.ones((3, 3), bool))
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())
    frontier &= sizes[labels] >= params.min_region
    centres = grid.centres()
    flat = np.flatnonzero(frontier.ravel())
    if len(viewpoints) and len(flat):
        vp = np.asarray(viewpoints, float)
        d2 = ((centres[flat, None, :] - vp[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        flat = flat[d2 > params.visited_radius ** 2]
    if len(flat) == 0:
        return None
    graph = CellGraph(passable)
    src = int(graph.node(i, j)[0])
    dist, parent = distance_transform(graph, [src])
    nodes = graph.node_of[flat]
    reach = (nodes >= 0)
    flat, nodes = flat[reach], nodes[reach]
    d = dist[0, nodes] * grid.resolution
    good = np.isfinite(d) & (d >= params.min_distance)
    if not good.any():
        return None
    k = int(np.flatnonzero(good)[np.argmin(d[good])])  # nearest; ties: lowest cell index
    cells = graph.nodes[path_nodes(parent[0], int(nodes[k]))]
    return centres[cells]


class FrontierExplorer(PlannedMoves):
    """Yamauchi's frontier exploration on the robot's own map (see the module docstring)."""

    def __init__(self, params: FrontierParams, localiser: OnlineLocaliser | None = None):
        super().__init__()
        self.p = params
        self.loc = localiser or OnlineLocaliser(params.ekf)
        self.pose: np.ndarray | None = None
        self.target: np.ndarray | None = None  # the frontier cell aimed at (m), or None
        self.inaccessible: list[np.ndarray] = []  # frontiers given up (m)
        self._aimed: list[list] = []  # [frontier (m), shortest path (m), steps stalled]

    def observe(self, angles, ranges, odometry=None, *, localised: bool = False
                ) -> list[Command]:
        """Plan the next step. ``localised``: the shared localiser already has this scan."""
        if odometry is None:
            raise ValueError("frontier exploration needs the scan's odometry")
        if not localised:
            self.loc.add_scan(angles, ranges, odometry)
        self.pose = self.loc.x.copy()
        pts = WallFollower.points(angles, ranges)
        grid = self.loc.mapper.grid()
        path = frontier_target(grid, self.pose, self.loc.viewpoints + self.inaccessible,
                               self.p)
        if path is not None and self._no_progress(path):
            self.inaccessible.append(path[-1].copy())
            path = frontier_target(grid, self.pose, self.loc.viewpoints + self.inaccessible,
                                   self.p)
            if path is not None:
                self._no_progress(path)
        self.target = None if path is None else path[-1]
        if path is None:
            heading = self._most_open(pts)
        else:
            heading = self._aim(path)
        self.plan = self._go(pts, heading)
        return list(self.plan)

    def _no_progress(self, path: np.ndarray) -> bool:
        """Track the progress towards ``path``'s frontier (each frontier aimed at keeps its
        own record, so alternating between two frontiers is no way out); True once it has
        been aimed at ``patience`` times without a shorter path (it is then inaccessible)."""
        length = float(np.hypot(*np.diff(path, axis=0).T).sum())
        end = path[-1]
        for k, rec in enumerate(self._aimed):
            if float(np.hypot(*(end - rec[0]))) <= self.p.same_target:
                if length < rec[1] - 1e-9:
                    rec[1], rec[2] = length, 0
                    return False
                rec[2] += 1
                if rec[2] >= self.p.patience:
                    del self._aimed[k]
                    return True
                return False
        self._aimed.append([end.copy(), length, 0])
        return False

    def _aim(self, path: np.ndarray) -> float:
        """Bearing (robot frame) of the path point about one step along the path."""
        s = self.pose[:2]
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        k = int(np.searchsorted(along, self.p.step, side="right")) - 1
        k = max(1, min(k, len(path) - 1))
        d = path[k] - s
        return float(geometry.wrap_angle(math.atan2(d[1], d[0]) - self.pose[2]))

    def _most_open(self, pts: np.ndarray) -> float:
        """The scan direction with the most clearance (first of ties)."""
        dirs = np.arange(20) * (2 * math.pi / 20)
        c = [clearance(pts, float(a), self.p.corridor, self.p.robot_radius) for a in dirs]
        return float(geometry.wrap_angle(dirs[int(np.argmax(c))]))

    def _go(self, pts: np.ndarray, turn: float) -> list[Command]:
        """Turn to ``turn``, then forward; a blocked heading is swung alternately left and
        right in ``search_step`` increments until the path is clear."""
        p = self.p
        need = p.step + p.safety
        best, k = turn, 0
        while clearance(pts, best, p.corridor, p.robot_radius) < need and k < 20:
            k += 1
            best = turn + (1 if k % 2 else -1) * ((k + 1) // 2) * p.search_step
        if clearance(pts, best, p.corridor, p.robot_radius) < need:
            best = turn
        room = clearance(pts, best, p.corridor, p.robot_radius) - p.safety
        dist = min(p.step, room)
        plan = []
        if abs(float(geometry.wrap_angle(best))) > 1e-4:
            plan.append(_turn(best))
        if dist >= p.min_step:
            plan.append(Command.forward(dist))
        elif not plan:
            plan.append(_turn(math.pi / 2))
        return plan


class HybridExplorer:
    """Wall following with frontier excursions after closed loops (module docstring)."""

    def __init__(self, params: HybridParams, follow: WallFollowParams,
                 frontier: FrontierParams):
        self.p = params
        self.follow_params = follow
        self.loc = OnlineLocaliser(frontier.ekf)
        self.frontier = FrontierExplorer(frontier, self.loc)
        self.follower = WallFollower(follow)
        self.excursion = 0  # frontier steps left
        self.active = self.follower

    def observe(self, angles, ranges, odometry=None) -> list[Command]:
        if odometry is None:
            raise ValueError("the hybrid strategy needs the scan's odometry")
        x = self.loc.add_scan(angles, ranges, odometry)
        old = np.asarray(self.loc.viewpoints[:-self.p.loop_age] or np.zeros((0, 2)))
        looped = len(old) > 0 and bool(
            (np.hypot(*(old - x[:2]).T) < self.p.loop_radius).any())
        if self.excursion == 0 and looped:
            self.excursion = self.p.frontier_steps
        if self.excursion > 0:
            self.excursion -= 1
            self.active = self.frontier
            plan = self.frontier.observe(angles, ranges, odometry, localised=True)
            if self.frontier.target is None:
                self.excursion = 0
            if self.excursion == 0:
                self.follower = WallFollower(self.follow_params)  # resume afresh
            return plan
        self.active = self.follower
        return self.follower.observe(angles, ranges)

    def next_command(self) -> Command | None:
        return self.active.next_command()

    def outcome(self, cmd: Command, measured: float, bumped: bool = False) -> None:
        self.active.outcome(cmd, measured, bumped)


def make_policy(name: str, step: float, rng: np.random.Generator):
    """The policy ``name`` (one of :data:`STRATEGIES`) with step length ``step`` (m), and
    the wall-follower parameters that set its scans."""
    if not step > 0:
        raise InputError(f"step lengths must be positive, got {step}", field="--steps")
    follow = WallFollowParams(step=step)
    if name == "wall":
        return WallFollower(follow), follow
    if name == "random":
        return RandomWalk(RandomWalkParams(step=step), rng), follow
    if name == "frontier":
        return FrontierExplorer(FrontierParams(step=step)), follow
    if name == "hybrid":
        return HybridExplorer(HybridParams(step=step), follow, FrontierParams(step=step)), follow
    raise InputError(f"unknown strategy {name!r} (one of {', '.join(STRATEGIES)})",
                     field="--strategies")


__all__ = ["STRATEGIES", "DESCRIPTIONS", "RandomWalkParams", "FrontierParams", "HybridParams",
           "RandomWalk", "OnlineLocaliser", "FrontierExplorer", "HybridExplorer",
           "clearance", "frontier_target", "make_policy"]
