"""ARNE (4.5.1): kinematics, encoders, bumper, scans; the wall follower; simulated runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from thesis_lib import trace, world
from thesis_lib.cli import main
from thesis_lib.errors import InputError
from thesis_lib.robot.arne import ArneParams, SimulatedArne, free_distance
from thesis_lib.robot.explore import Command, Explorer, WallFollower, WallFollowParams
from thesis_lib.robot.runs import simulate_run

_NO_SONAR = object()  # for tests that only drive


@pytest.fixture(scope="module")
def empty():
    return world.load_environment("empty")


def test_scan_is_20_readings_18_degrees_apart(empty):
    r = SimulatedArne(empty, empty.starts[9], 0)
    sc = r.scan(20, math.radians(18), 0.0)
    np.testing.assert_allclose(np.degrees(sc.angles), np.arange(20) * 18.0)
    ok = np.isfinite(sc.ranges)
    assert ok.sum() >= 10
    np.testing.assert_allclose(sc.ranges[ok] * 100, np.round(sc.ranges[ok] * 100))  # 1 cm
    assert np.all(sc.ranges[ok] < 2.53)


def test_same_seed_same_robot_however_driven(empty):
    a, b = (SimulatedArne(empty, empty.starts[0], 7) for _ in range(2))
    ra = [a.move(0.3), a.turn(0.4), a.scan(20, np.pi / 10, 0).ranges]
    rb = [b.move(0.3), b.turn(0.4), b.scan(20, np.pi / 10, 0).ranges]
    assert ra[:2] == rb[:2]
    np.testing.assert_array_equal(ra[2], rb[2])
    c = SimulatedArne(empty, empty.starts[0], 8)
    assert c.move(0.3) != ra[0] or c.turn(0.4) != ra[1]


def test_encoder_error_grows_with_distance_and_turn(empty):
    """Odometry error: s.d. 2 % of distance driven, 1 degree per 90 degrees turned."""
    p = ArneParams()
    ratios, turn_err = [], []
    for seed in range(300):
        r = SimulatedArne(empty, [2.0, 1.7, 0.0], seed, sonar=_NO_SONAR)
        res = r.move(0.3)
        ratios.append((r.true_pose[0] - 2.0) / res.measured)
        m = r.turn(math.pi / 2)
        turn_err.append(float(r.true_pose[2]) - m)
    ratios, turn_err = np.array(ratios), np.degrees(turn_err)
    assert abs(ratios.mean() - (1 + p.distance_bias)) < 0.004
    assert 0.015 < ratios.std() < 0.025
    assert 0.7 < turn_err.std() < 1.3  # about 1 degree per 90


def test_bumper_stops_at_contact(empty):
    r = SimulatedArne(empty, [2.0, 0.45, -math.pi / 2], 0, sonar=_NO_SONAR)  # facing the south wall
    res = r.move(1.0)
    assert res.bumped
    assert 0.125 < r.true_pose[1] < 0.125 + 0.015
    assert 0.28 < res.measured < 0.35  # the encoders saw what the wheels did
    assert free_distance(empty, r.true_pose[:2], -math.pi / 2, 0.125) < 0.01
    free = r.move(-0.2)
    assert not free.bumped and free.measured < 0


def test_start_inside_a_feature_is_refused(empty):
    with pytest.raises(InputError):
        SimulatedArne(empty, [0.05, 1.0, 0.0], 0, sonar=_NO_SONAR)


def test_wall_follower_turns_away_from_a_wall_ahead():
    f = WallFollower()
    angles = np.radians(np.arange(20) * 18.0)
    ranges = np.full(20, np.nan)
    ranges[[0, 1, 19]] = 0.35  # something just ahead, nothing else
    plan = f.observe(angles, ranges)
    assert plan[0].kind == "turn" and plan[0].value < 0  # away, to the right (wall on left)
    # a wall 0.4 m on the left, parallel: go straight on
    ranges = np.full(20, np.nan)
    ranges[5] = 0.4
    plan = WallFollower().observe(angles, ranges)
    assert plan[-1] == Command.forward(0.3)
    assert all(abs(c.value) < math.radians(5) for c in plan if c.kind == "turn")


def test_bump_backs_off_and_turns():
    f = WallFollower()
    angles = np.radians(np.arange(20) * 18.0)
    plan = f.observe(angles, np.full(20, np.nan))
    fwd = [c for c in plan if c.kind == "forward"][0]
    for c in plan:
        f.outcome(c, c.value * 0.5, bumped=c.kind == "forward")
    assert fwd.value > 0
    plan = f.observe(angles, np.full(20, np.nan))
    assert plan[0] == Command.forward(-0.1) and plan[1].kind == "turn"


def test_a_bump_is_remembered_so_the_follower_does_not_drive_into_it_again():
    """Following a wall on the left, the follower loses it and turns towards it round the
    corner; an obstacle its sonar cannot see (no echo anywhere) stops it. After backing
    off, the corner turn would drive it back into the same spot (the bump loop of a mirror
    at oblique incidence); the remembered bump makes it steer clear."""
    p = WallFollowParams()
    f = WallFollower(p)
    angles = np.radians(np.arange(20) * 18.0)
    silent = np.full(20, np.nan)
    beside = silent.copy()
    beside[5] = 0.4
    pose = np.zeros(3)  # our own dead reckoning of the commands (exact motion)

    def execute(plan, bump_forward=False):
        nonlocal pose
        for c in plan:
            if c.kind == "turn":
                pose = pose + [0.0, 0.0, c.value]
                f.outcome(c, c.value)
            else:
                d = c.value * (0.5 if bump_forward else 1.0)
                pose = pose + [d * math.cos(pose[2]), d * math.sin(pose[2]), 0.0]
                f.outcome(c, d, bumped=bump_forward)
                if bump_forward:
                    return pose[:2] + p.robot_radius * np.array([math.cos(pose[2]),
                                                                 math.sin(pose[2])])
        return None

    execute(f.observe(angles, beside))  # following
    plan = f.observe(angles, silent)  # the wall lost: round its end
    assert plan[0].kind == "turn" and plan[0].value > 0
    hit = execute(plan, bump_forward=True)
    execute(f.observe(angles, silent))  # back off and turn away
    plan = f.observe(angles, silent)
    turn = sum(c.value for c in plan if c.kind == "turn")
    fwd = sum(c.value for c in plan if c.kind == "forward")
    heading = pose[2] + turn
    u = np.array([math.cos(heading), math.sin(heading)])
    rel = hit - pose[:2]
    along, across = rel @ u, rel @ np.array([-u[1], u[0]])
    # the disc's path (radius 0.125 m) must not reach the bump point
    assert not (0.0 < along < fwd + p.robot_radius and abs(across) < p.robot_radius)


def test_a_bump_while_backing_off_is_remembered_behind_the_robot():
    """The bumper touched on a backward move: the obstacle is behind the robot, and the
    forward path the follower plans next is not blocked by it."""
    f = WallFollower(WallFollowParams())
    back = Command.forward(-0.1)
    f.plan = [back]
    f.outcome(back, -0.05, bumped=True)
    assert len(f.contacts) == WallFollowParams().bump_points
    assert (f.contacts[:, 0] < 0).all()
    assert f.path_clearance(f.contacts, 0.0) == math.inf
    ahead = Command.forward(0.3)
    f.plan = [ahead]
    f.outcome(ahead, 0.1, bumped=True)
    assert (f.contacts[-WallFollowParams().bump_points:, 0] > 0).all()


def test_after_a_bump_behind_the_follower_turns_without_backing_off_again():
    f = WallFollower(WallFollowParams())
    silent = np.full(20, np.nan)
    angles = np.radians(np.arange(20) * 18.0)
    back = Command.forward(-0.1)
    f.plan = [back]
    f.outcome(back, -0.04, bumped=True)
    plan = f.observe(angles, silent)
    assert plan and all(c.kind == "turn" for c in plan)
    ahead = Command.forward(0.3)
    f.plan = [ahead]
    f.outcome(ahead, 0.1, bumped=True)
    plan = f.observe(angles, silent)
    assert plan[0].kind == "forward" and plan[0].value < 0  # a bump in front: back off
    with pytest.raises(ValueError):
        WallFollowParams(circle_direction=-1)


@pytest.mark.parametrize("world_name", ["model", "physical"])
@pytest.mark.parametrize("room", ["empty", "columns", "walls"])
def test_wall_following_covers_the_room(room, world_name, tmp_path):
    """Over 100 steps (the chapter 9 runs) the robot goes round, never stuck bumping, in
    both worlds (in the physical one a wall nearer than the sonar's minimum range, or a
    mirror at oblique incidence, gives no echo)."""
    from thesis_lib.sonar.worlds import World

    env = world.load_environment(room)
    s = simulate_run(env, 0, 100, 0, tmp_path / "r.jsonl", world=World(world_name))
    tr = trace.read_trace(tmp_path / "r.jsonl")
    tp = np.array([sc.true_pose for sc in tr.scans])
    lo, hi = env.bounds()
    span = (tp[:, :2].max(axis=0) - tp[:, :2].min(axis=0)) / (hi - lo)
    assert s["bumps"] <= 5
    if room != "walls":  # the walls room's halves: the test below, over every start
        assert np.all(span > 0.6)
    assert np.all(env.distance_to_features(tp[:, :2]) > 0.125)


@pytest.mark.parametrize("world_name", ["model", "physical"])
def test_every_walls_run_reaches_both_halves(world_name, tmp_path):
    """The 0.8 m passage of the walls room (9.4.3) is found from every start pose in 100
    steps, in both worlds. A follower that takes the inside corners of one half for
    circling a can (``circle_direction=0``, the check before issue 17's last pass) drives
    away from its wall and loops in that half: 8 of the 10 runs in the model world, 7 in
    the physical one, reached the other half."""
    from thesis_lib.sonar.worlds import World

    env = world.load_environment("walls")
    both = 0
    for k in range(len(env.starts)):
        simulate_run(env, k, 100, k, tmp_path / f"r{k}.jsonl", world=World(world_name))
        x = np.array([sc.true_pose[0] for sc in trace.read_trace(tmp_path / f"r{k}.jsonl").scans])
        both += bool((x < 2.3).any() and (x > 2.3).any())
    assert both == len(env.starts)


def test_simulate_run_is_deterministic_and_valid(tmp_path, capsys):
    args = ["simulate", "run", "--env", "walls", "--start", "2", "--steps", "12",
            "--seed", "5", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "a.jsonl")]) == 0
    assert main(args + ["--out", str(tmp_path / "b.jsonl")]) == 0
    a, b = (tmp_path / "a.jsonl").read_bytes(), (tmp_path / "b.jsonl").read_bytes()
    assert a == b
    tr = trace.read_trace(tmp_path / "a.jsonl")
    assert tr.complete and tr.end["reason"] == "completed" and tr.end["steps"] == 12
    assert [s.step for s in tr.scans] == list(range(12))
    assert tr.header["source"] == "simulated" and tr.header["seed"] == 5
    assert all(s.true_pose is not None and s.pose is None for s in tr.scans)
    np.testing.assert_allclose(tr.scans[0].odometry, world.load_environment("walls").starts[2])
    # moves sit between scans and carry the step of the scan before them
    assert all(0 <= m["step"] < 11 for m in tr.moves)


def test_replaying_a_trace_restores_the_wall_follower(tmp_path, empty):
    simulate_run(empty, 3, 20, 1, tmp_path / "full.jsonl")
    lines = (tmp_path / "full.jsonl").read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(lines[:25]))
    ex = Explorer([0, 0, 0])
    ex.replay(cut)
    full = Explorer([0, 0, 0])
    full.replay(tmp_path / "full.jsonl")
    # the plan after the cut is the one the full run went on to execute
    rec = [trace.json.loads(x) for x in lines[25:]]
    nxt = rec[0]
    if nxt["record"] == "move":
        want = ex.follower.next_command()
        assert want.kind == nxt["command"]["kind"]
        assert want.value == pytest.approx(nxt["command"]["value"], abs=1e-6)
    else:
        assert ex.follower.next_command() is None and nxt["step"] == ex.next_step


def test_simulate_runs_batch(tmp_path):
    assert main(["simulate", "runs", "--env", "columns", "--steps", "3", "--seed", "10",
                 "--out", str(tmp_path), "--quiet"]) == 0
    files = sorted((tmp_path / "columns").glob("run-*.jsonl"))
    assert len(files) == 10
    assert trace.read_trace(files[4]).header["seed"] == 14


def test_wall_end_is_rounded_as_soon_as_it_is_passed():
    """A wall that ends just behind the robot is lost at once and rounded towards it."""
    p = WallFollowParams()
    f = WallFollower(p)
    angles = np.radians(np.arange(20) * 18.0)
    beside = np.full(20, np.nan)
    beside[[4, 5, 6]] = [0.42, 0.40, 0.42]  # a wall 0.4 m on the left
    f.observe(angles, beside)
    assert f.following
    for c in list(f.plan):
        f.outcome(c, c.value)
    passed = np.full(20, np.nan)
    passed[[7, 8]] = [0.5, 0.75]  # only the wall's end, 0.3-0.7 m behind on the left
    plan = f.observe(angles, passed)
    assert plan[0] == Command.turn(p.corner_turn) and plan[-1].kind == "forward"


def _coverage(env, path) -> float:
    """Fraction of the ideal map's free cells within 0.5 m of the true path."""
    from thesis_lib.mapping.grid import FREE

    tp = np.array([s.true_pose[:2] for s in trace.read_trace(path).scans])
    pts = np.concatenate([np.linspace(a, b, 8) for a, b in zip(tp[:-1], tp[1:], strict=True)])
    g = env.ideal_grid()
    free = g.centres()[g.marks.ravel() == FREE]
    d = np.sqrt(((free[:, None, :] - pts[None]) ** 2).sum(-1)).min(axis=1)
    return float((d <= 0.5).mean())


def test_wall_following_goes_round_the_dividers(tmp_path):
    """In the walls room (9.4.3) the follower rounds the dividers into both halves."""
    env = world.load_environment("walls")
    cov, halves = [], []
    for k in (0, 1, 3):
        simulate_run(env, k, 100, k, tmp_path / f"r{k}.jsonl")
        cov.append(_coverage(env, tmp_path / f"r{k}.jsonl"))
        x = np.array([s.true_pose[0] for s in trace.read_trace(tmp_path / f"r{k}.jsonl").scans])
        halves.append((x < 2.3).any() and (x > 2.3).any())
    assert all(halves)
    assert np.mean(cov) > 0.8
