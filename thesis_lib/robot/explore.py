"""Simple wall-following exploration (Lee and Recce 1997), used for the chapter 9 data sets.

Every data set of chapter 9 was collected "using the same exploration strategy -- simple
wall following" (9.4.3), in steps of about 30 cm (9.5.3, 9.6.6), with a 20-reading scan
after every movement (4.5.2). The thesis gives no more detail; :class:`WallFollower` is
this project's version: keep a wall on one side at about 0.4 m, turn away from what is in
front, round a wall's end by turning towards it when it is lost, and after a bump back off
and turn away. Only echoes nearly abreast of the robot (``side_behind``..``side_ahead``)
count as the wall being followed: an isolated can passes through that window in a step or
two and is then simply passed (it still counts as an obstacle ahead), while a wall or
divider stays in it; and a wall's end is rounded tightly (``corner_turn``) as soon as it
is passed, so the follower goes round the dividers of the walls room (9.4.3, 9.6.6:
"the robot must explore thoroughly") instead of swinging wide and looping in one half.
If it still turns towards its wall through more than ``circle_turn`` in ``circle_steps``
steps (round a can), it drives away for ``leave_steps`` steps; turning the other way, round
the inside corners of a room or a bay, is following the room's walls, not circling.
It decides only from the last scan and its own odometry and bumper (never from the true
room), so the same code drives the simulated and a real robot.

:class:`Explorer` runs it on any robot (:class:`thesis_lib.robot.arne.Robot`) and hands
each trace record to a callback; its state can be rebuilt from a trace (``--resume``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from thesis_lib import geometry, trace
from thesis_lib.errors import InputError
from thesis_lib.robot.units import cdeg_to_rad, m_to_mm, mm_to_m, rad_to_cdeg


@dataclass(frozen=True)
class WallFollowParams:
    """Settings of the wall follower; the thesis fixes only the step and the scan."""

    step: float = 0.30  # m, Lee and Recce's step (9.5.3: 2 steps = "60cm"; 9.6.6)
    readings: int = 20  # readings per scan (4.5.2)
    spacing: float = math.radians(18.0)  # rad between readings (4.5.2, figure 4.3)
    side: int = 1  # +1: keep the wall on the left; -1: on the right
    wall_distance: float = 0.4  # m, the distance kept from the wall
    lost_distance: float = 0.8  # m: nothing nearer than this on the side = wall lost
    # the side window: only echoes nearly abreast count as the wall being followed, so a
    # can or a wall end ahead does not pull the robot off its wall early, and a wall's end
    # is noticed as soon as the robot passes it (not 0.4 m later, when it is too far off
    # to round through the 0.8 m passage of the walls room, 9.4.3)
    side_behind: float = 0.2  # m: echoes up to this far behind the robot are beside it
    side_ahead: float = 0.3  # m: ... and up to this far ahead
    robot_radius: float = 0.125  # m, ARNE's base (4.5.1)
    corridor: float = 0.19  # m, half-width of the path checked for obstacles
    safety: float = 0.10  # m kept clear in front after a step
    min_step: float = 0.05  # m: a shorter forward move is not worth making
    lookahead: float = 0.6  # m: how far ahead the follower aims to regain the wall distance
    max_steer: float = math.radians(40.0)  # rad, largest steering turn per step
    corner_turn: float = 1.2  # rad (69 degrees) towards the lost wall, per step: rounds a
    # divider's end within about 0.4 m, where 45 degrees swung wide into the far wall
    corner_steps: int = 6  # steps spent turning round a lost wall's end before searching
    search_step: float = math.radians(18.0)  # rad: away-turns are tried in these increments
    backoff: float = 0.10  # m driven backwards after a bump
    bump_turn: float = math.radians(60.0)  # rad turned away after a bump (more if repeated)
    circle_steps: int = 12  # steps over which the follower checks it is not circling
    circle_turn: float = 1.3 * math.pi  # rad: turning more than this in them = circling
    leave_steps: int = 3  # steps driven straight away from an object it was circling
    # which turning counts as circling: +1, only turning towards the followed wall, as
    # round a can (every chapter); 0, either way (the chapter 7 and 9 runs before issue
    # 17's last pass). Going round the inside of a room, or of a bay between a wall and a
    # divider, turns the other way at every corner, and three corners within 12 steps
    # already exceed circle_turn: with 0 the follower then drives away from its wall into
    # the bay and loops there (room B's north-west bay, 30 of 120 steps), or leaves half of
    # the walls room unvisited (docs/decisions.md, "The wall follower's circling check").
    circle_direction: int = 1
    # the bumper as a sensor (our choice, docs/decisions.md): where a forward move bumped,
    # an obstacle the sonar missed (a specular wall at oblique incidence) is remembered as
    # a row of points across the front, carried with the robot's measured motion, and
    # treated as echoes for this many steps, so the follower does not drive into it again
    bump_memory: int = 8  # steps a bump is remembered (0: forgotten at once)
    bump_points: int = 5  # points across the front bumper (over +-corridor)

    def __post_init__(self):
        if self.circle_direction not in (0, 1):
            raise ValueError(f"circle_direction must be 0 or 1, got {self.circle_direction}")


@dataclass(frozen=True)
class Command:
    """One motion: ``forward`` metres or ``turn`` radians, already in the link's units."""

    kind: str
    value: float

    @staticmethod
    def forward(d: float) -> Command:
        return Command("forward", mm_to_m(m_to_mm(d)))

    @staticmethod
    def turn(a: float) -> Command:
        return Command("turn", cdeg_to_rad(rad_to_cdeg(float(geometry.wrap_angle(a)))))


class PlannedMoves:
    """The plan a policy hands out motion by motion (the protocol of every policy): a bump
    drops the forward moves still planned and sets ``bumped`` for the next decision."""

    def __init__(self):
        self.plan: list[Command] = []
        self.bumped = False

    def next_command(self) -> Command | None:
        return self.plan[0] if self.plan else None

    def outcome(self, cmd: Command, measured: float, bumped: bool = False) -> None:
        """Report what ``cmd`` (the head of the plan) measured, and the bumper."""
        if not self.plan or self.plan[0] != cmd:
            raise ValueError(f"{cmd} is not the next planned motion")
        self.plan.pop(0)
        if cmd.kind == "forward" and bumped:
            self.bumped = True
            self.plan = [c for c in self.plan if c.kind != "forward"]


class WallFollower(PlannedMoves):
    """Decides each step's motions from the last scan, odometry and the bumper.

    ``observe(angles, ranges)`` after every scan makes the plan of the next step;
    ``next_command()`` hands out its motions one by one; ``outcome(cmd, measured,
    bumped)`` reports each result. The state is a function of those calls only, so
    replaying a trace through them restores it exactly.
    """

    def __init__(self, params: WallFollowParams | None = None):
        super().__init__()
        self.p = params or WallFollowParams()
        self.following = False  # a wall has been seen on the side
        self.lost = 0  # steps since the wall was last seen on the side
        self.prev_side: float | None = None  # side distance at the previous scan (m)
        self.forward_since_scan = 0.0  # m measured forward since the previous scan
        self.turned_after_forward = False
        self.bumps = 0  # consecutive steps ending in a bump
        self.turns: list[float] = []  # measured turn of each recent step (rad)
        self.turn_in_step = 0.0
        self.leaving = 0  # steps left of driving away from a circled object
        self.bumped_back = False  # the last bump was on a backward move
        self.contacts = np.zeros((0, 2))  # remembered bump points, robot frame (m)
        self.contact_age = np.zeros(0, dtype=int)  # steps since each was bumped

    # ---- what the scan says --------------------------------------------------------------
    @staticmethod
    def points(angles, ranges) -> np.ndarray:
        """Echo points (K, 2) in the robot frame (m); no-echo readings are left out."""
        a = np.asarray(angles, dtype=float)
        r = np.asarray(ranges, dtype=float)
        ok = np.isfinite(r)
        return np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)

    def path_clearance(self, pts: np.ndarray, direction: float) -> float:
        """How far (m) the disc could drive along ``direction`` (robot frame) before the
        nearest echo point in its corridor; ``inf`` if none (no echo is taken as open)."""
        if len(pts) == 0:
            return math.inf
        c, s = math.cos(direction), math.sin(direction)
        x = pts[:, 0] * c + pts[:, 1] * s
        y = -pts[:, 0] * s + pts[:, 1] * c
        ahead = (x > 0) & (np.abs(y) < self.p.corridor)
        if not ahead.any():
            return math.inf
        return float(x[ahead].min()) - self.p.robot_radius

    def side_distance(self, pts: np.ndarray) -> float | None:
        """Distance (m) to the nearest echo beside the robot on the wall side, or None."""
        if len(pts) == 0:
            return None
        lateral = self.p.side * pts[:, 1]
        beside = (lateral > 0) & (pts[:, 0] > -self.p.side_behind) \
            & (pts[:, 0] < self.p.side_ahead)
        if not beside.any():
            return None
        d = float(lateral[beside].min())
        return d if d <= self.p.lost_distance else None

    # ---- deciding ------------------------------------------------------------------------
    def observe(self, angles, ranges, odometry=None) -> list[Command]:
        """Take a scan (bearings rad, ranges m, NaN = no echo); the next step's plan.

        ``odometry`` (the pose the scan was taken at, by dead reckoning) is part of every
        strategy's interface (:mod:`thesis_lib.robot.strategies`); the wall follower,
        purely reactive, does not use it."""
        p = self.p
        keep = self.contact_age < p.bump_memory
        self.contacts, self.contact_age = self.contacts[keep], self.contact_age[keep] + 1
        pts = np.concatenate([self.points(angles, ranges), self.contacts])
        side = self.side_distance(pts)
        moved = self.forward_since_scan
        self.turns = (self.turns + [self.turn_in_step])[-p.circle_steps:]
        self.turn_in_step = 0.0
        turned = sum(self.turns)
        circling = (self.following and len(self.turns) == p.circle_steps
                    and (p.side * turned if p.circle_direction > 0 else abs(turned))
                    > p.circle_turn)
        if circling:
            # round and round a can: it is not a wall worth following; drive away
            self.leaving, self.following, self.turns = p.leave_steps, False, []
        if self.bumped:
            self.bumps += 1
            turn = -p.side * p.bump_turn * min(self.bumps, 3)
            # backing off after a bump behind would drive into what was just hit
            plan = [Command.turn(turn)] if self.bumped_back else \
                [Command.forward(-p.backoff), Command.turn(turn)]
        else:
            self.bumps = 0
            if self.leaving:
                first = self.leaving == p.leave_steps
                self.leaving -= 1
                plan = self._go(pts, -p.side * math.pi / 2 if first else 0.0)
            elif side is not None:
                self.following, self.lost = True, 0
                # heading relative to the wall (positive: towards it), from how the side
                # distance changed over the last forward move; 0 if unknown
                psi = 0.0
                if self.prev_side is not None and moved > p.min_step \
                        and not self.turned_after_forward:
                    psi = math.asin(float(np.clip((self.prev_side - side) / moved, -0.7, 0.7)))
                want = math.atan2(side - p.wall_distance, p.lookahead)
                steer = float(np.clip(want - psi, -p.max_steer, p.max_steer))
                plan = self._go(pts, p.side * steer)
            elif self.following and self.lost < p.corner_steps:
                self.lost += 1
                plan = self._go(pts, p.side * p.corner_turn)
            else:
                self.following = False
                plan = self._go(pts, 0.0, blocked_turn=-p.side * math.pi / 2)
        self.prev_side = side
        self.forward_since_scan = 0.0
        self.turned_after_forward = False
        self.bumped = self.bumped_back = False
        self.plan = plan
        return list(plan)

    def _go(self, pts: np.ndarray, turn: float, blocked_turn: float | None = None):
        """Turn by ``turn`` then step forward; if that path is blocked, turn further away
        from the wall side until it is clear (or, from open space, by ``blocked_turn``)."""
        p = self.p
        need = p.step + p.safety
        if blocked_turn is not None and self.path_clearance(pts, turn) < need:
            turn = blocked_turn
        k = 0
        while self.path_clearance(pts, turn) < need and k * p.search_step < math.pi:
            k += 1
            turn -= p.side * p.search_step
        room = self.path_clearance(pts, turn) - p.safety
        dist = min(p.step, room)
        plan = []
        if abs(rad_to_cdeg(float(geometry.wrap_angle(turn)))) > 0:
            plan.append(Command.turn(turn))
        if dist >= p.min_step:
            plan.append(Command.forward(dist))
        elif not plan:
            plan.append(Command.turn(-p.side * math.pi / 2))
        return plan

    def outcome(self, cmd: Command, measured: float, bumped: bool = False) -> None:
        """Report what ``cmd`` (the head of the plan) measured, and the bumper."""
        super().outcome(cmd, measured, bumped)
        if cmd.kind == "forward":
            self.forward_since_scan += measured
            self.contacts = self.contacts - np.array([measured, 0.0])
            if bumped:
                self.bumped_back = cmd.value < 0
            if bumped and self.p.bump_memory > 0:
                # where the bumper touched: across the front, or across the back when the
                # move was backwards (backing off after a bump)
                y = np.linspace(-self.p.corridor, self.p.corridor, self.p.bump_points)
                x = -self.p.robot_radius if self.bumped_back else self.p.robot_radius
                touched = np.column_stack([np.full_like(y, x), y])
                self.contacts = np.concatenate([self.contacts, touched])
                self.contact_age = np.concatenate([self.contact_age,
                                                   np.zeros(len(y), dtype=int)])
        else:
            self.turn_in_step += measured
            if self.forward_since_scan:
                self.turned_after_forward = True
            c, s = math.cos(measured), math.sin(measured)
            self.contacts = self.contacts @ np.array([[c, -s], [s, c]])


def dead_reckon(odometry, kind: str, measured: float) -> np.ndarray:
    """The odometry pose after a measured ``forward`` (m) or ``turn`` (rad) motion."""
    x, y, th = (float(v) for v in odometry)
    if kind == "forward":
        return np.array([x + measured * math.cos(th), y + measured * math.sin(th), th])
    return np.array([x, y, float(geometry.wrap_angle(th + measured))])


class Explorer:
    """Runs the wall follower (or another strategy) on a robot and emits the trace's scan
    and move records.

    Parameters
    ----------
    odometry : (3,) start of dead reckoning (the start pose, when it is known)
    params : WallFollowParams (its ``readings`` and ``spacing`` set every strategy's scan)
    policy : the strategy deciding the moves, with the wall follower's interface
        (``observe(angles, ranges, odometry)``, ``next_command()``, ``outcome(...)``);
        default the wall follower of ``params``
    """

    def __init__(self, odometry, params: WallFollowParams | None = None, *, policy=None):
        self.params = params or WallFollowParams()
        self.follower = policy if policy is not None else WallFollower(self.params)
        self.odometry = np.asarray(odometry, dtype=float).reshape(3)
        self.next_step = 0  # step number of the next scan
        self.t = 0.0  # the last record's time (s)

    def replay(self, path) -> None:
        """Restore the state reached by the run recorded in the trace ``path`` (``--resume``).

        Scans and moves are fed to the wall follower in file order, exactly as the live
        run fed them (the live run, too, works from the values as written).
        """
        for line, rec in trace.iter_records(path):
            if rec is None or rec["record"] in ("header", "goal", "end"):
                continue
            if rec["record"] == "scan":
                if rec["step"] != self.next_step:
                    raise InputError(f"expected scan step {self.next_step}, got {rec['step']}",
                                     path=path, line=line, field="step")
                self._take_scan(rec)
            else:
                cmd = Command(rec["command"]["kind"], float(rec["command"]["value"]))
                want = self.follower.next_command()
                if want is None or want.kind != cmd.kind or abs(want.value - cmd.value) > 1e-6:
                    raise InputError(f"this move is not what the wall follower would do next "
                                     f"({want})", path=path, line=line, field="command")
                self._take_move(want, rec)

    def _take_scan(self, rec: dict) -> None:
        ranges = np.array([np.nan if r is None else r for r in rec["ranges"]], dtype=float)
        self.odometry = np.asarray(rec["odometry"], dtype=float)
        self.follower.observe(np.asarray(rec["angles"], dtype=float), ranges,
                              odometry=self.odometry.copy())
        self.next_step = rec["step"] + 1
        self.t = float(rec["t"])

    def _take_move(self, cmd: Command, rec: dict) -> None:
        self.follower.outcome(cmd, float(rec["measured"]), bool(rec.get("bumped", False)))
        self.odometry = np.asarray(rec["odometry"], dtype=float)
        self.t = float(rec["t"])

    def run(self, robot, steps: int, emit: Callable[[dict], None], *,
            extra: Callable[[], dict] | None = None,
            on_step: Callable[[int], None] | None = None) -> int:
        """Explore until ``steps`` scans exist; returns the number of scans (steps).

        ``emit(record)`` receives each record as soon as it is complete; ``extra()``
        gives optional keys to add to every record (e.g. the link's seq).
        """
        p = self.params
        more = extra or dict
        while True:
            cmd = self.follower.next_command() if self.next_step > 0 else None
            if cmd is not None and self.next_step < steps:
                if cmd.kind == "forward":
                    res = robot.move(cmd.value)
                    measured, bumped = res.measured, res.bumped
                else:
                    measured, bumped = robot.turn(cmd.value), False
                odo = dead_reckon(self.odometry, cmd.kind, measured)
                rec = trace.move_record(self.next_step - 1, robot.clock(), cmd.kind, cmd.value,
                                        measured, odo, bumped=bumped, **more())
                emit(rec)
                self._take_move(cmd, rec)
                continue
            if self.next_step >= steps:
                return self.next_step
            sc = robot.scan(p.readings, p.spacing, 0.0)
            rec = trace.scan_record(self.next_step, robot.clock(), self.odometry, sc.angles,
                                    sc.ranges, true_pose=getattr(robot, "true_pose", None),
                                    **more())
            emit(rec)
            self._take_scan(rec)
            if on_step is not None:
                on_step(self.next_step)
