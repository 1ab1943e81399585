"""ARNE, the robot of section 4.5.1, simulated: kinematics, encoders, bumper and sonar.

ARNE is a 25 cm disc that drives a given distance forward or backward, or turns on the
spot by a given angle; shaft encoders report what each motion measured; one sonar sits on
a motorised pivot at the centre of the disc (figure 4.2) and takes scans of 20 readings
18 degrees apart (4.5.2) through the chapter 8 simulator.

Every robot the project drives, this simulated one, the virtual one behind the link and a
real one, offers the same interface (:class:`Robot`): ``move(d) -> MoveResult``,
``turn(a) -> measured``, ``scan(n, step, start) -> ScanResult``, ``clock()``. Commands
and answers go through the link's integer units (mm, hundredths of a degree, cm) even
here, so a simulated run and a run captured through the link agree to the last digit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from thesis_lib import geometry
from thesis_lib.errors import InputError
from thesis_lib.robot.units import (
    NO_ECHO_CM,
    cdeg_to_rad,
    cm_to_range,
    m_to_mm,
    mm_to_m,
    rad_to_cdeg,
    range_to_cm,
)

FIRMWARE = "sim-0.1"


@dataclass(frozen=True)
class ArneParams:
    """ARNE's body, encoders and timing.

    The thesis gives the body and the sonar (4.5.1); it gives no encoder figures, so the
    noise below is a plausible documented choice for a small two-wheeled robot of the
    1990s: odometry error that grows with distance driven and angle turned.
    """

    diameter: float = 0.25  # m, the circular base (4.5.1)
    max_range_cm: int = NO_ECHO_CM  # cm, sonar range 253 cm, 1 cm resolution (4.5.1)
    # encoders (not in the thesis): the motor controller stops when the encoders reach the
    # command, overshooting a little; what the wheels really did differs from the count by
    # slip (random) and a mis-calibrated wheel diameter (systematic)
    stop_sd: float = 0.002  # m, controller overshoot of a forward move
    distance_sd: float = 0.02  # fraction: true distance / measured, s.d. 2 %
    distance_bias: float = 0.005  # fraction: wheels 0.5 % larger than calibrated
    turn_stop_sd: float = math.radians(0.2)  # rad, controller overshoot of a turn
    turn_sd: float = 1.0 / 90.0  # fraction: 1 degree s.d. per 90 degrees turned
    turn_bias: float = 0.003  # fraction: systematic over-turn
    drift_sd: float = math.radians(1.0)  # rad per sqrt(m): unmeasured heading wander
    drift_bias: float = math.radians(0.5)  # rad per m: unmeasured curve (unequal wheels)
    contact_margin: float = 0.004  # m: the bumper stops the disc this short of contact
    max_move_mm: int = 5000  # the firmware's limit on one MOVE
    max_turn_cdeg: int = 36000  # and on one TURN
    max_readings: int = 72  # and on the readings of one SCAN
    # simulated time (not in the thesis): only for the trace's ``t``
    speed: float = 0.1  # m/s
    turn_rate: float = 0.5  # rad/s
    reading_time: float = 0.2  # s per sonar reading (pivot step and ping)

    @property
    def radius(self) -> float:
        return self.diameter / 2.0


@dataclass(frozen=True)
class MoveResult:
    """What a forward/backward move measured (m), and whether the bumper stopped it."""

    measured: float
    bumped: bool


@dataclass(frozen=True)
class ScanResult:
    """One sonar scan: sensor bearings (rad, robot frame) and ranges (m, NaN = no echo)."""

    angles: np.ndarray
    ranges: np.ndarray


class Robot(Protocol):
    """What the wall follower and the trace recorder need of a robot."""

    true_pose: np.ndarray | None

    def move(self, distance: float) -> MoveResult: ...

    def turn(self, angle: float) -> float: ...

    def scan(self, n: int, step: float, start: float) -> ScanResult: ...

    def clock(self) -> float: ...


# ---- collisions --------------------------------------------------------------------------
def free_distance(env, xy, heading: float, radius: float) -> float:
    """How far (m) a disc of ``radius`` at ``xy`` can slide along ``heading`` before it
    touches a wall, a cylinder or a listed edge (``inf`` if never).

    The disc's centre may not come within ``radius`` of a feature: walls grow into
    capsules (two offset segments and two end circles), cylinders by ``radius``.
    """
    o = np.asarray(xy, dtype=float).reshape(1, 2)
    d = geometry.unit(heading).reshape(1, 2)
    best = math.inf
    if env.walls:
        a, b = env.wall_a, env.wall_b
        e = b - a
        n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
        for s in (1.0, -1.0):
            t = geometry.ray_segment_distance(o, d, a + s * radius * n, b + s * radius * n)
            best = min(best, float(t.min()))
        ends = np.vstack([a, b])
        t = geometry.ray_circle_distance(o, d, ends, np.full(len(ends), radius))
        best = min(best, float(t.min()))
    if env.cylinders:
        t = geometry.ray_circle_distance(o, d, env.cylinder_centers,
                                         env.cylinder_radii + radius)
        best = min(best, float(t.min()))
    if env.edges:
        p = np.array([e.position for e in env.edges], dtype=float)
        t = geometry.ray_circle_distance(o, d, p, np.full(len(p), radius))
        best = min(best, float(t.min()))
    return best


def clearance(env, xy) -> float:
    """Distance (m) from ``xy`` to the nearest feature (walls, cylinder surfaces, edges)."""
    return float(env.distance_to_features(np.asarray(xy, float).reshape(1, 2))[0])


# ---- the simulated robot -----------------------------------------------------------------
class SimulatedArne:
    """ARNE in a simulated room, with its own random numbers.

    Parameters
    ----------
    env : thesis_lib.world.Environment
    start : (3,) array
        True start pose [x (m), y (m), theta (rad)].
    seed : int
        The robot's randomness: ``SeedSequence(seed)`` spawns one Generator for motion
        and encoders and one for the sonar, so the same room, start and seed give the
        same readings however the robot is driven (in-process or through the link).
    params : ArneParams
    sonar : object with ``ping(sensor_poses (N, 3), rng) -> (N,) ranges``, optional
        Defaults to the chapter 8 simulator, :class:`thesis_lib.sonar.simulate.Sonar`.
    model : the sensor model for the default sonar (None: the thesis's values).
    """

    def __init__(self, env, start, seed: int, params: ArneParams | None = None, *,
                 sonar=None, model=None):
        self.env = env
        self.params = params or ArneParams()
        self.true_pose = np.array(start, dtype=float).reshape(3)
        if clearance(env, self.true_pose[:2]) < self.params.radius:
            raise InputError(f"start pose {list(map(float, start))} puts the robot inside "
                             "a feature", path=getattr(env, "path", None), field="starts")
        motion, sensing = np.random.SeedSequence(int(seed)).spawn(2)
        self.rng_motion = np.random.default_rng(motion)
        self.rng_sonar = np.random.default_rng(sensing)
        if sonar is None:
            from thesis_lib.sonar.simulate import Sonar

            sonar = Sonar(env, model=model)
        self.sonar = sonar
        self.time = 0.0
        self.moves = 0  # commands executed: the link's "never twice" is checked on this

    # ---- the firmware's integer interface (what the link carries) -----------------------
    def move_mm(self, mm: int) -> tuple[int, bool]:
        """Drive ``mm`` millimetres (negative: backwards); (encoder mm, bumped).

        Always draws the same random numbers, so the streams never depend on collisions.
        """
        p = self.params
        z = self.rng_motion.standard_normal(3)
        self.moves += 1
        cmd = mm_to_m(mm)
        measured = cmd + p.stop_sd * z[0] if mm != 0 else 0.0
        true = measured * (1.0 + p.distance_bias + p.distance_sd * z[1])
        dtheta = (p.drift_bias * abs(true) + p.drift_sd * math.sqrt(abs(true)) * z[2])
        x, y, th = self.true_pose
        heading = th + dtheta / 2.0 + (math.pi if true < 0 else 0.0)
        room = free_distance(self.env, (x, y), heading, p.radius) - p.contact_margin
        bumped = abs(true) > room
        if bumped:
            frac = max(0.0, room) / abs(true)
            true *= frac
            dtheta *= frac
            # the encoders count what the wheels turned up to the stop
            measured = true / (1.0 + p.distance_bias + p.distance_sd * z[1])
        dist = abs(true)
        self.true_pose = np.array([x + dist * math.cos(heading), y + dist * math.sin(heading),
                                   float(geometry.wrap_angle(th + dtheta))])
        self.time += dist / p.speed
        return m_to_mm(measured), bool(bumped)

    def turn_cdeg(self, cdeg: int) -> int:
        """Turn on the spot by ``cdeg`` hundredths of a degree (ccw); the encoder count."""
        p = self.params
        z = self.rng_motion.standard_normal(2)
        self.moves += 1
        cmd = cdeg_to_rad(cdeg)
        measured = cmd + p.turn_stop_sd * z[0] if cdeg != 0 else 0.0
        true = measured * (1.0 + p.turn_bias + p.turn_sd * z[1])
        x, y, th = self.true_pose
        self.true_pose = np.array([x, y, float(geometry.wrap_angle(th + true))])
        self.time += abs(true) / p.turn_rate
        return rad_to_cdeg(measured)

    def scan_cdeg(self, n: int, step: int, start: int) -> list[tuple[int, int]]:
        """``n`` readings at sensor bearings ``start + i*step`` (cdeg); [(cdeg, cm)].

        The sonar is at the centre of the disc (figure 4.2), so reading i's sensor pose is
        the robot's true position with heading ``theta + bearing``.
        """
        bearings = [start + i * step for i in range(n)]
        b = np.array([cdeg_to_rad(c) for c in bearings])
        poses = np.empty((n, 3))
        poses[:, :2] = self.true_pose[:2]
        poses[:, 2] = self.true_pose[2] + b
        ranges = np.asarray(self.sonar.ping(poses, self.rng_sonar), dtype=float)
        self.time += n * self.params.reading_time
        return [(c, range_to_cm(r, self.params.max_range_cm))
                for c, r in zip(bearings, ranges, strict=True)]

    # ---- the robot interface (metres, radians) ------------------------------------------
    def move(self, distance: float) -> MoveResult:
        mm, bumped = self.move_mm(m_to_mm(distance))
        return MoveResult(mm_to_m(mm), bumped)

    def turn(self, angle: float) -> float:
        return cdeg_to_rad(self.turn_cdeg(rad_to_cdeg(angle)))

    def scan(self, n: int, step: float, start: float) -> ScanResult:
        out = self.scan_cdeg(int(n), rad_to_cdeg(step), rad_to_cdeg(start))
        return ScanResult(np.array([cdeg_to_rad(c) for c, _ in out]),
                          np.array([cm_to_range(cm, self.params.max_range_cm)
                                    for _, cm in out]))

    def clock(self) -> float:
        """Simulated seconds since the start."""
        return self.time
