"""Lee and Recce's EKF localisation (4.5.5) and ``thesis localise``."""

import json

import numpy as np
import pytest

from thesis_lib import geometry, trace
from thesis_lib.cli import main
from thesis_lib.mapping.ekf import (
    EkfParams,
    localise,
    odometry_increment,
    plant_noise,
    pose_errors,
    predict,
    update,
)
from thesis_lib.mapping.features import Feature
from thesis_lib.mapping.leerecce import LeeRecceParams, extract_rcds
from thesis_lib.world import load_environment

ANGLES = np.radians(np.arange(20) * 18.0)
MAPPER = LeeRecceParams()


def test_odometry_increment_recomposes():
    a = np.array([1.0, 2.0, 0.7])
    b = np.array([1.3, 2.4, -2.9])
    d = odometry_increment(a, b)
    np.testing.assert_allclose(geometry.compose(a, d), b, atol=1e-12)


def test_plant_noise_grows_with_distance_and_turn():
    q0 = plant_noise([0.0, 0.0, 0.0])
    assert np.all(q0 == 0)
    q1, q2 = plant_noise([0.3, 0.0, 0.0]), plant_noise([0.6, 0.0, 0.0])
    assert q2[0, 0] > q1[0, 0] > 0 and q2[2, 2] > q1[2, 2] > 0
    qt = plant_noise([0.0, 0.0, np.pi / 2])
    assert qt[2, 2] == pytest.approx((1.0 / 90.0 * np.pi / 2 + np.radians(0.2)) ** 2)
    assert qt[0, 0] == 0


def test_prediction_rotates_the_uncertainty():
    x, p = predict([0.0, 0.0, np.pi / 2], np.zeros((3, 3)), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(x, [0.0, 1.0, np.pi / 2], atol=1e-12)
    assert p[1, 1] > p[0, 0] > 0  # along-track (now y) is the larger


def test_update_pulls_the_pose_towards_a_mapped_wall():
    wall = Feature("line", [np.array([x, 1.0]) for x in (-1.0, 0.0, 1.0)],
                   normal_angle=np.pi / 2)
    wall.refit()
    r = np.full(20, np.nan)
    r[5] = 1.0  # the beam at 90 degrees sees the wall 1 m away: the robot is at y = 0
    rcds = extract_rcds(ANGLES, r, MAPPER.rcd_tolerance, MAPPER.max_range)
    p = np.diag([0.05 ** 2, 0.05 ** 2, 0.01 ** 2])
    x, p2, note = update([0.0, 0.06, 0.0], p, rcds, [wall])
    assert note.used == 1
    assert abs(x[1]) < 0.06 and x[1] == pytest.approx(0.06 * 0.1 ** 2 / (0.1 ** 2 + 0.05 ** 2))
    assert x[0] == pytest.approx(0.0) and p2[1, 1] < p[1, 1] and p2[0, 0] == p[0, 0]
    # an innovation far outside the gate is refused
    x, _, note = update([0.0, 0.29, 0.0], np.diag([1e-4, 1e-4, 1e-6]), rcds, [wall])
    assert note.used == 0 and x[1] == pytest.approx(0.29)


def test_perfect_odometry_in_a_featureless_run_is_kept():
    from thesis_lib.trace import Scan

    scans = [Scan(k, 0.0, np.array([0.3 * k, 0.0, 0.0]), None, None, ANGLES,
                  np.full(20, np.nan)) for k in range(4)]
    res = localise(scans)
    np.testing.assert_allclose(res.poses, [s.odometry for s in scans])


@pytest.fixture(scope="module")
def simulated_runs(tmp_path_factory):
    from thesis_lib.robot.runs import simulate_run

    d = tmp_path_factory.mktemp("runs")
    out = []
    for room in ("empty", "walls", "columns"):
        env = load_environment(room)
        for k in range(3):
            path = d / f"{room}-{k:02d}.jsonl"
            simulate_run(env, k, 100, k, path)
            out.append(path)
    return out


@pytest.mark.slow
def test_ekf_beats_odometry_and_never_diverges(simulated_runs):
    e_all, o_all, he_all, ho_all = [], [], [], []
    for path in simulated_runs:
        scans = trace.read_trace(path).scans
        res = localise(scans, EkfParams())
        truth = [s.true_pose for s in scans]
        pe, he = pose_errors(res.poses, truth)
        po, ho = pose_errors([s.odometry for s in scans], truth)
        # no divergence: the error stays bounded on every run (it need not beat odometry on
        # every run: empty run 1 takes an 8 degree heading error along the west wall and
        # peaks at 0.67 m at step 36, odometry 0.19 m there, then falls back to 0.17-0.49 m;
        # the worst of the 60 chapter 9 pipeline runs of both worlds is the same run's
        # 0.67 m: docs/decisions.md, 4.5.5), and the covariance stays sane
        assert pe.max() < 0.75, path.name
        assert np.all(np.isfinite(res.covariances))
        assert np.all(np.linalg.eigvalsh(res.covariances[1:]) > 0)
        e_all.append(pe)
        o_all.append(po)
        he_all.append(he)
        ho_all.append(ho)

    def rms(x):
        return float(np.sqrt(np.mean(np.concatenate(x) ** 2)))

    assert rms(e_all) < 0.75 * rms(o_all)
    assert rms(he_all) < 0.75 * rms(ho_all)


def test_localise_command_fills_pose_and_keeps_the_rest(simulated_runs, tmp_path, capsys):
    src = simulated_runs[0]
    out = tmp_path / "loc.jsonl"
    assert main(["localise", str(src), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scans"] == 100 and "position_rms_ekf" in summary
    before = [json.loads(x) for x in src.read_text().splitlines()]
    after = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(before) == len(after)
    assert after[0]["localised"]["method"] == "ekf"
    for b, a in zip(before[1:], after[1:], strict=True):
        if b["record"] == "scan":
            assert b["pose"] is None and len(a["pose"]) == 3
            b = dict(b, pose=a["pose"])
        assert a == b
    tr = trace.read_trace(out)
    assert tr.summary()["localised"] and tr.complete
    # the first pose is the first odometry: the map's frame is the odometry's
    assert tr.scans[0].pose.tolist() == tr.scans[0].odometry.tolist()
    out2 = tmp_path / "loc2.jsonl"
    assert main(["localise", str(src), "--out", str(out2), "--quiet"]) == 0
    assert out.read_bytes() == out2.read_bytes()


def test_localise_directory_mode(simulated_runs, tmp_path, capsys):
    raw = tmp_path / "runs" / "walls"
    raw.mkdir(parents=True)
    (raw / "run-00.jsonl").write_bytes(simulated_runs[3].read_bytes())
    assert main(["localise", str(tmp_path / "runs"), "--out", str(tmp_path / "loc"),
                 "--quiet"]) == 0
    assert trace.read_trace(tmp_path / "loc" / "walls" / "run-00.jsonl").summary()["localised"]


def test_localise_bad_trace_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"record": "scan"}\n')
    assert main(["localise", str(bad), "--out", str(tmp_path / "x.jsonl")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_point_features_correct_the_pose_only_if_asked():
    pt = Feature("point", [np.array([0.0, 1.0])])
    pt.refit()
    r = np.full(20, np.nan)
    r[5] = 1.0
    rcds = extract_rcds(ANGLES, r, MAPPER.rcd_tolerance, MAPPER.max_range)
    p = np.diag([0.05 ** 2, 0.05 ** 2, 0.01 ** 2])
    x, _, note = update([0.0, 0.06, 0.0], p, rcds, [pt], EkfParams(use_points=False))
    assert note.used == 0 and x[1] == pytest.approx(0.06)
    x, _, note = update([0.0, 0.06, 0.0], p, rcds, [pt])  # Lee and Recce's default
    assert note.used == 1 and abs(x[1]) < 0.06


@pytest.mark.slow
def test_ekf_with_chapter_6s_neocortex_improves_noisy_odometry(tmp_path):
    """120-step open-loop runs in the water-maze room (issue 17): better than odometry on
    each run; with ideal odometry the error stays at a few cm. The mean over these two runs
    is 0.108 m with chapter 6's 0.15 m association window (0.083 m over 12 runs with 0.3 m,
    0.119 m with 0.15 m: docs/decisions.md, 4.5.5); the closed-loop training runs of the
    water maze are below 0.1 m (tests/test_ch6_ekf.py)."""
    import dataclasses

    from thesis_lib.hippocampus.control import NEOCORTEX_EKF
    from thesis_lib.robot.runs import simulate_run

    env = load_environment("watermaze")
    prm = NEOCORTEX_EKF
    means = []
    for seed in (1, 2):
        path = tmp_path / f"run-{seed}.jsonl"
        simulate_run(env, 0, 120, seed, path)
        scans = trace.read_trace(path).scans
        s0, o0 = scans[0].true_pose, scans[0].odometry

        def rel(a, b):
            xy = geometry.to_robot(a, np.asarray(b)[None, :2])[0]
            return np.array([xy[0], xy[1], float(geometry.wrap_angle(b[2] - a[2]))])

        truth = np.array([rel(s0, s.true_pose) for s in scans])
        odo = np.array([rel(o0, s.odometry) for s in scans])
        noisy = [dataclasses.replace(s, odometry=odo[k]) for k, s in enumerate(scans)]
        pe, _ = pose_errors(localise(noisy, prm).poses, truth)
        po, _ = pose_errors(odo, truth)
        assert pe.mean() < po.mean()
        means.append(pe.mean())
        ideal = [dataclasses.replace(s, odometry=truth[k]) for k, s in enumerate(scans)]
        pi, _ = pose_errors(localise(ideal, prm).poses, truth)
        assert pi.mean() < 0.06
    assert np.mean(means) < 0.12
