"""The calibration experiment of section 8.2, simulated: rooms, positions, and the directory.

Figure 8.1A: the sensor is placed by hand on a 40 cm grid measured from the smooth wood
north wall and the rough brick west wall (five distances from the brick wall, six from the
wood wall: the five bands of figure 8.4 and the six of figure 8.8), its zero angle set
on the north wall; 50 complete scans are taken at each position, at 1.8 degree spacing,
with the 17 readings behind the robot missing (a pole, 8.2). Figure 8.1B: the robot
stays at one place facing the south wall, and two edge reflectors (the edge of a metal
metre rule, the corner of a small filing cabinet) are put at 40, 80, ..., 240 cm from it
on the north-south line, 50 scans each (8.2.2).

The rooms' sizes are not in the thesis (figure 8.1 is lost in the text); they are chosen
so that every wall other than the two test walls lies beyond the sensor's 2.53 m reach
from every position, so only the test walls (and the mirror images that the specular
wall makes of them) are in range -- as the thesis's kept readings were.

The directory holds one environment file per room (one per reflector position for 8.1B)
and one trace per position, laid out as ``thesis fit-sensor`` reads it
(``docs/cli.md``): header ``environment`` = the room's name, ``true_pose`` (the
hand-measured pose) on every scan record, ``odometry`` the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from thesis_lib import trace
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel
from thesis_lib.world import Edge, Environment, Wall


@dataclass(frozen=True)
class CalibrationDesign:
    """The experiment of section 8.2 (figure 8.1). Lengths in metres, angles in radians."""

    grid: float = 0.40  # m, spacing of the measuring positions (figure 8.1A)
    rough_distances: int = 5  # distances from the brick wall (figure 8.4: five bands)
    specular_distances: int = 6  # distances from the wood wall (figure 8.8: six bands)
    scans: int = 50  # complete scans per position (8.2.1, 8.2.2)
    step: float = float(np.radians(1.8))  # angular spacing of a scan (8.2)
    missing: int = 17  # readings directly behind the robot that cannot be taken (8.2)
    edge_distances: tuple[float, ...] = (0.4, 0.8, 1.2, 1.6, 2.0, 2.4)  # m (8.2.2)
    reflectors: tuple[str, ...] = ("rule", "cabinet")  # metre rule, filing cabinet (8.2.2)
    # Not in the thesis (figure 8.1's drawing is lost): room sizes chosen so that no other
    # wall is within the sensor's 2.53 m reach of any position.
    room_a_size: tuple[float, float] = (5.0, 5.0)  # m, east-west x north-south (8.1A)
    room_b_size: tuple[float, float] = (6.0, 6.4)  # m (8.1B)
    scan_period: float = 10.0  # s of simulated time per complete scan (not in the thesis)


def scan_bearings(design: CalibrationDesign = CalibrationDesign()) -> np.ndarray:
    """Sensor bearings of one complete scan (rad, robot frame, zero straight ahead).

    A full turn holds ``2 pi / step`` (200) readings; the ``missing`` (17) centred behind
    the robot are left out, leaving 183 bearings from -163.8 to +163.8 degrees.

    Parameters
    ----------
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    ndarray, shape (B,)
        Bearings (rad, robot frame), ascending.

    Examples
    --------
    >>> b = scan_bearings()
    >>> len(b), round(float(np.degrees(b[-1])), 1)
    (183, 163.8)
    """
    full = int(round(2 * np.pi / design.step))
    half = (full - design.missing) // 2
    return np.arange(-half, half + 1) * design.step


def room_a(design: CalibrationDesign = CalibrationDesign()) -> Environment:
    """The room of figure 8.1A: smooth wood north wall (specular), rough brick west wall.

    Parameters
    ----------
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    Environment
        Named ``calibration-walls`` (room frame: origin at the south-west corner, m), its
        start the first measuring position.
    """
    w, h = design.room_a_size
    walls = [Wall("north", (0.0, h), (w, h), "specular"),
             Wall("west", (0.0, 0.0), (0.0, h), "rough"),
             Wall("east", (w, h), (w, 0.0), "rough"),
             Wall("south", (w, 0.0), (0.0, 0.0), "rough")]
    return Environment("calibration-walls",
                       "section 8.2.1 / figure 8.1A: smooth wood north wall (specular), rough "
                       "brick west wall; simulated calibration room", walls,
                       starts=[tuple(p) for p in room_a_positions(design)[:1].tolist()])


def room_a_positions(design: CalibrationDesign = CalibrationDesign()) -> np.ndarray:
    """Sensor poses ``(K, 3)`` of figure 8.1A: a 40 cm grid from the west and north walls,
    heading north (the sensor's zero angle set on the north wall).

    Parameters
    ----------
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    ndarray, shape (K, 3)
        ``[x, y, heading]`` (m, rad, room frame), ``K = rough_distances *
        specular_distances``, row by row from the north wall.
    """
    _, h = design.room_a_size
    xs = design.grid * np.arange(1, design.rough_distances + 1)
    ys = h - design.grid * np.arange(1, design.specular_distances + 1)
    return np.array([[x, y, np.pi / 2] for y in ys for x in xs])


def room_b_pose(design: CalibrationDesign = CalibrationDesign()) -> np.ndarray:
    """The fixed robot pose of figure 8.1B: mid-room, facing the south wall.

    Parameters
    ----------
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    ndarray, shape (3,)
        ``[x, y, heading]`` (m, rad, room frame).
    """
    w, h = design.room_b_size
    return np.array([w / 2, h / 2, -np.pi / 2])


def room_b(reflector: str, distance: float,
           design: CalibrationDesign = CalibrationDesign()) -> Environment:
    """The room of figure 8.1B with one edge reflector ``distance`` (m) south of the robot.

    Parameters
    ----------
    reflector : str
        The reflector's name (``rule`` or ``cabinet``), used in the room's name.
    distance : float
        Distance from the robot to the reflector (m).
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    Environment
        Named ``calibration-edge-<reflector>-<distance in cm>`` (m, room frame).
    """
    w, h = design.room_b_size
    x, y, _ = room_b_pose(design)
    walls = [Wall("north", (0.0, h), (w, h), "rough"),
             Wall("west", (0.0, 0.0), (0.0, h), "rough"),
             Wall("east", (w, h), (w, 0.0), "rough"),
             Wall("south", (w, 0.0), (0.0, 0.0), "rough")]
    name = f"calibration-edge-{reflector}-{int(round(distance * 100)):03d}"
    return Environment(name, f"section 8.2.2 / figure 8.1B: the {reflector} edge reflector "
                       f"{distance:.2f} m south of the robot; simulated calibration room",
                       walls, edges=[Edge(reflector, (float(x), float(y - distance)))],
                       starts=[tuple(room_b_pose(design).tolist())])


def experiment(design: CalibrationDesign = CalibrationDesign()):
    """Every trace of the experiment as ``(trace name, environment, sensor pose)``.

    Parameters
    ----------
    design : CalibrationDesign
        The experiment's layout (m, rad).

    Returns
    -------
    list of (str, Environment, ndarray)
        Room A's positions first, then each reflector at each distance; poses
        ``[x, y, heading]`` (m, rad, room frame).
    """
    runs = []
    env = room_a(design)
    for k, pose in enumerate(room_a_positions(design)):
        runs.append((f"walls-p{k:02d}", env, pose))
    for refl in design.reflectors:
        for d in design.edge_distances:
            e = room_b(refl, d, design)
            runs.append((e.name.removeprefix("calibration-"), e, room_b_pose(design)))
    return runs


def scan_poses(pose, bearings) -> np.ndarray:
    """World sensor poses ``(B, 3)`` ``[x, y, beam heading]`` of one scan from ``pose``.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Robot pose ``[x, y, heading]`` (m, rad, room frame).
    bearings : array_like, shape (B,)
        Sensor bearings (rad, robot frame).

    Returns
    -------
    ndarray, shape (B, 3)
        Sensor poses (m, rad, room frame).
    """
    pose = np.asarray(pose, dtype=float)
    out = np.empty((len(bearings), 3))
    out[:, :2] = pose[:2]
    out[:, 2] = pose[2] + np.asarray(bearings)
    return out


def simulate_calibration(out_dir: str | Path, rng: np.random.Generator, *, seed: int,
                         model: SensorModel = THESIS_MODEL,
                         design: CalibrationDesign = CalibrationDesign(),
                         progress=None, sonar_for=None, notes: str | None = None,
                         header_extra: dict | None = None) -> list[Path]:
    """Simulate the whole experiment with ``model`` as the true sensor; write ``out_dir``.

    Each trace gets its own child of ``rng`` (``rng.spawn``), so the bytes of one trace do
    not depend on the others. ``seed`` only goes into the headers. ``progress`` is an
    optional ``callable(n)`` called after each trace. ``sonar_for(env)`` may give another
    world's sonar (anything with ``ping(poses, rng)``, e.g. ``physics.PhysicalSonar``), with
    its ``notes`` and ``header_extra`` for the trace headers. Returns the files written.

    Parameters
    ----------
    out_dir : str or Path
        Folder to write (created if missing).
    rng : numpy.random.Generator
    seed : int
        Recorded in the trace headers.
    model : SensorModel
        The true sensor of the default sonar.
    design : CalibrationDesign
    progress : callable, optional
    sonar_for : callable, optional
    notes : str, optional
        The headers' ``notes`` (default: names the model's source).
    header_extra : dict, optional
        More header keys.

    Returns
    -------
    list of Path
        The environment files and traces written, in that order.
    """
    if sonar_for is None:
        from thesis_lib.sonar.simulate import Sonar

        def sonar_for(env):
            return Sonar(env, model)
    if notes is None:
        notes = ("calibration experiment of section 8.2 (figure 8.1), simulated with "
                 f"sensor model: {model.fit.get('source', 'given')}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = experiment(design)
    bearings = scan_bearings(design)
    written, sonars = [], {}
    for _name, env, _ in runs:
        if env.name not in sonars:
            env.save(out / f"{env.name}.json")
            written.append(out / f"{env.name}.json")
            sonars[env.name] = sonar_for(env)
    for (name, env, pose), child in zip(runs, rng.spawn(len(runs)), strict=True):
        poses = np.tile(scan_poses(pose, bearings), (design.scans, 1))
        ranges = sonars[env.name].ping(poses, child).reshape(design.scans, len(bearings))
        header = trace.make_header("simulated", environment=env.name, seed=seed, notes=notes,
                                   **(header_extra or {}))
        path = out / f"{name}.jsonl"
        with trace.TraceWriter(path, header) as w:
            for k in range(design.scans):
                w.write(trace.scan_record(k, k * design.scan_period, pose, bearings,
                                          ranges[k], true_pose=pose))
            w.end(design.scans)
        written.append(path)
        if progress is not None:
            progress(1)
    return written
