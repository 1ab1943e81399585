"""The simulated calibration experiment of section 8.2 (thesis_lib.sonar.calibration) and
``thesis simulate calibration``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from thesis_lib import trace
from thesis_lib.sonar.calibration import (
    CalibrationDesign,
    experiment,
    room_a,
    room_a_positions,
    room_b,
    room_b_pose,
    scan_bearings,
    scan_poses,
    simulate_calibration,
)
from thesis_lib.sonar.fit import beam_test, load_calibration
from thesis_lib.world import load_environment

TINY = CalibrationDesign(scans=2)
SMALL = CalibrationDesign(scans=1, rough_distances=2, specular_distances=1,
                          edge_distances=(0.4,), reflectors=("rule",))


def test_scan_has_183_bearings_at_1_8_degrees_without_17_behind():
    b = scan_bearings()
    assert len(b) == 200 - 17
    assert np.allclose(np.diff(np.degrees(b)), 1.8)
    assert np.isclose(b[0], -b[-1]) and np.isclose(b[len(b) // 2], 0.0)
    # the 17 missing readings are the ones nearest straight behind
    behind = np.abs(np.degrees(np.pi - np.abs(b)))
    assert behind.min() == pytest.approx(9 * 1.8)


def test_room_a_positions_on_a_40cm_grid_from_west_and_north_walls():
    env = room_a()
    north = next(w for w in env.walls if w.id == "north")
    west = next(w for w in env.walls if w.id == "west")
    assert north.surface == "specular" and west.surface == "rough"
    pos = room_a_positions()
    assert len(pos) == 5 * 6
    from_west = np.unique(np.round(pos[:, 0] - west.a[0], 6))
    from_north = np.unique(np.round(north.a[1] - pos[:, 1], 6))
    assert np.allclose(from_west, [0.4, 0.8, 1.2, 1.6, 2.0])
    assert np.allclose(from_north, [0.4, 0.8, 1.2, 1.6, 2.0, 2.4])
    assert np.allclose(pos[:, 2], np.pi / 2)  # zero angle set on the north wall


def test_other_walls_are_out_of_reach_of_every_position():
    env = room_a()
    for w in env.walls:
        if w.id in ("north", "west"):
            continue
        from thesis_lib.geometry import point_segment_distance

        d = point_segment_distance(room_a_positions()[:, :2], [w.a], [w.b])
        assert d.min() > 2.53


def test_room_b_edges_on_the_line_from_the_robot():
    pose = room_b_pose()
    assert pose[2] == pytest.approx(-np.pi / 2)  # facing the south wall
    for d in CalibrationDesign().edge_distances:
        env = room_b("rule", d)
        (e,) = env.edges
        assert e.position[0] == pytest.approx(pose[0])
        assert pose[1] - e.position[1] == pytest.approx(d)
    assert len(experiment()) == 30 + 2 * 6


def test_beam_test_assigns_the_right_reflectors():
    env = room_a()
    x, y, h = room_a_positions()[0]  # 0.4 m from both walls
    sensor = scan_poses([x, y, h], np.radians([0.0, 90.0, 45.0, 10.0, 40.0]))
    walls, edges = beam_test(env, sensor)
    ids = [env.walls[w].id if w >= 0 else None for w in walls["wall"]]
    # straight at the north wall; straight at the west wall; into the corner (both walls
    # in the beam: rejected); 10 deg west of north (the +18 deg ray still meets the north
    # wall, 0.21 m along); 40 deg (the +18 deg ray meets the west wall: rejected)
    assert ids == ["north", "west", None, "north", None]
    assert walls["d"][0] == pytest.approx(0.4) and walls["theta"][0] == pytest.approx(0.0)
    assert np.all(edges["edge"] == -1)
    env_b = room_b("cabinet", 1.2)
    walls, edges = beam_test(env_b, scan_poses(room_b_pose(), np.radians([0.0, 5.4, 120.0])))
    assert list(edges["edge"]) == [0, 0, -1]
    assert edges["d"][0] == pytest.approx(1.2)
    assert abs(np.degrees(edges["theta"][1])) == pytest.approx(5.4)


def test_simulated_directory_layout(tmp_path):
    out = tmp_path / "cal"
    files = simulate_calibration(out, np.random.default_rng(3), seed=3, design=TINY)
    envs = {p.stem for p in out.glob("*.json")}
    traces = sorted(out.glob("*.jsonl"))
    assert len(traces) == 42 and len(envs) == 1 + 12
    assert set(files) == set(out.iterdir())
    for p in traces[:3] + traces[-2:]:
        tr = trace.read_trace(p)
        assert tr.header["source"] == "simulated" and tr.header["seed"] == 3
        assert tr.header["environment"] in envs
        assert load_environment(out / f"{tr.header['environment']}.json").name == \
            tr.header["environment"]
        assert tr.complete and len(tr.scans) == 2
        for s in tr.scans:
            assert s.true_pose is not None and np.allclose(s.true_pose, s.odometry)
            assert len(s.angles) == 183
            ok = np.isfinite(s.ranges)
            assert np.allclose(s.ranges[ok] * 100, np.round(s.ranges[ok] * 100))
            assert np.all(s.ranges[ok] < 2.53)
    # what fit-sensor reads back
    assert len(load_calibration(out)) == 42


def test_same_seed_same_bytes_different_seed_different(tmp_path):
    a, b, c = (tmp_path / n for n in "abc")
    for path, seed in ((a, 5), (b, 5), (c, 6)):
        simulate_calibration(path, np.random.default_rng(seed), seed=seed, design=SMALL)
    name = "walls-p01.jsonl"
    assert (a / name).read_bytes() == (b / name).read_bytes()
    assert (a / name).read_bytes() != (c / name).read_bytes()


def test_cli_simulate_calibration(tmp_path, run_cli):
    out = tmp_path / "cal"
    code, stdout, stderr = run_cli(["simulate", "calibration", "--out", out, "--seed", "1",
                                    "--scans", "1", "--json"])
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert summary["traces"] == 42 and summary["readings"] == 42 * 183
    # a folder holding other calibration files is refused (fit-sensor would read them)
    (out / "extra.jsonl").write_text("", encoding="utf-8")
    code, _, stderr = run_cli(["simulate", "calibration", "--out", out, "--seed", "1",
                               "--scans", "1"])
    assert code == 2 and "extra.jsonl" in stderr and len(stderr.strip().splitlines()) == 1
    code, _, stderr = run_cli(["simulate", "calibration", "--out", tmp_path / "x",
                               "--world", "model", "--model", tmp_path / "missing.json"])
    assert code == 2 and "missing.json" in stderr
