"""Joint estimation of poses and the chapter 9 map (9.7.1, ``mapping/bayes/localise.py``),
``thesis map bayes --localise`` and the ``ch9 localise`` claims."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from thesis_lib import geometry, trace, world
from thesis_lib.experiments import ch9_localise
from thesis_lib.mapping import bayes
from thesis_lib.mapping.bayes import localise
from thesis_lib.mapping.ekf import pose_errors
from thesis_lib.mapping.quality import wall_accuracy
from thesis_lib.robot.arne import ArneParams
from thesis_lib.robot.runs import simulate_run
from thesis_lib.sonar.model import THESIS_MODEL

SCANS = 14


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short simulated wall-following run in the walls room (simulated data)."""
    path = tmp_path_factory.mktemp("loc") / "run.jsonl"
    simulate_run(world.load_environment(world.resolve("walls")), 0, SCANS, 3, path)
    return path, trace.read_trace(path)


def _perturbed(scans, dtheta: float = 0.03):
    """The scans with odometry rebuilt from the true increments, each turned by an extra
    ``dtheta`` (rad): a heading drift the sonar must correct."""
    out, odo = [], np.asarray(scans[0].true_pose, float)
    for k, sc in enumerate(scans):
        if k:
            inc = localise.odometry_increment(scans[k - 1].true_pose, sc.true_pose)
            inc[2] += dtheta
            odo = geometry.compose(odo, inc)
        out.append(dataclasses.replace(sc, odometry=odo.copy(), pose=None))
    return out


def _walls(features):
    w = [f for f in features if f["kind"] == "wall"]
    return [f["a"] for f in w], [f["b"] for f in w]


def test_joint_estimate_beats_perturbed_odometry(run):
    _, tr = run
    env = world.load_environment(world.resolve("walls"))
    scans = _perturbed(tr.scans)
    truth = np.array([s.true_pose for s in scans])
    odo = np.array([s.odometry for s in scans])
    est = localise.localise(scans)
    err_odo = pose_errors(odo, truth)[0].mean()
    err_joint = pose_errors(est.poses, truth)[0].mean()
    assert err_odo > 0.05  # the perturbation matters
    assert err_joint < 0.5 * err_odo
    # ... and the map from the estimated poses is nearer the true walls
    odo_map = bayes.build(scans).sonar_map
    cover_odo, true_odo = wall_accuracy(env, *_walls(odo_map.features))
    cover_joint, true_joint = wall_accuracy(env, *_walls(est.sonar_map.features))
    assert cover_joint > cover_odo + 0.04
    assert true_joint > true_odo + 0.1
    assert est.poses[0].tolist() == list(scans[0].odometry)  # the frame is held


def test_map_features_are_the_mappers_features(run):
    _, tr = run
    work = dataclasses.replace(bayes.DEFAULT_PARAMS, nm_max_iter=50, grid_min_gain=3.0)
    placed = localise._placed(tr.scans[:9], [s.odometry for s in tr.scans[:9]])
    feats = localise.map_features(placed, THESIS_MODEL, work)
    assert feats and feats == bayes.build(placed, params=work).sonar_map.features


def test_sonar_weight_tempers_only_the_likelihood(run):
    _, tr = run
    scans = tr.scans[:6]
    feats = bayes.build(scans).sonar_map.features
    fac = localise.motion_factors(scans)
    cand = np.array(scans[5].odometry)[None, :] + np.array([[0, 0, 0], [0.02, -0.01, 0.03]])
    sonar = localise.scan_scores(scans[5], cand, feats)
    cost = localise.factor_cost(fac[4], scans[4].odometry, cand)
    for w in (1.0, 0.5):
        val = localise.objective_at(scans[5], cand, feats, (fac[4], scans[4].odometry),
                                          weight=w)
        assert val == pytest.approx(w * sonar - cost, rel=1e-12)


def test_a_later_pass_is_kept_only_when_ahead_by_the_margin(run):
    _, tr = run
    scans = _perturbed(tr.scans[:10])
    p = localise.LocaliseParams(levels=4)
    single = {w: localise.localise(
        scans, params=dataclasses.replace(p, sonar_weights=(w,))) for w in (1.0, 0.5)}
    assert single[1.0].objective != single[0.5].objective  # the passes differ
    gap = (single[0.5].objective - single[1.0].objective) / len(scans)  # per scan
    assert gap > 0  # here the tempered pass scores higher
    for margin, want in ((0.0, 0.5), (0.99 * gap, 0.5), (1.01 * gap, 1.0)):
        # a later pass replaces the first only when ahead by more than the margin
        both = localise.localise(scans, params=dataclasses.replace(
            p, sonar_weights=(1.0, 0.5), switch_margin=margin))
        assert both.objective == single[want].objective
        assert both.poses.tolist() == single[want].poses.tolist()
        assert both.sonar_map.features == single[want].sonar_map.features
        assert both.sonar_map.extra["bayes"]["localised"]["sonar_weight"] == want
    loc = both.sonar_map.extra["bayes"]["localised"]
    assert [q["sonar_weight"] for q in loc["passes"]] == [1.0, 0.5]
    assert both.maps_built == single[1.0].maps_built + single[0.5].maps_built


def test_increment_covariance_follows_the_robot_model():
    p = localise.LocaliseParams()
    a = p.arne
    d = 0.3
    cov = localise.increment_covariance([d, 0.0, 0.0], p)
    along = d ** 2 * (a.distance_sd ** 2 + a.distance_bias ** 2) + p.min_sd ** 2
    heading = a.drift_sd ** 2 * d + (a.drift_bias * d) ** 2 + p.min_sd ** 2
    assert cov[0, 0] == pytest.approx(along, rel=1e-6)
    assert cov[2, 2] == pytest.approx(heading, rel=1e-6)
    # the wander acts half-way: lateral s.d. d/2 times the heading's driving part
    assert cov[1, 1] == pytest.approx((d / 2) ** 2 * (heading - p.min_sd ** 2)
                                      + p.min_sd ** 2, rel=1e-6)
    # a turn's heading variance grows with the angle turned, by the turn model
    turn = localise.increment_covariance([0.0, 0.0, 1.0], p)
    assert turn[2, 2] == pytest.approx(a.turn_sd ** 2 + a.turn_bias ** 2 + p.min_sd ** 2,
                                       rel=1e-6)
    noisier = dataclasses.replace(p, arne=ArneParams(distance_sd=2 * a.distance_sd))
    assert localise.increment_covariance([d, 0, 0], noisier)[0, 0] > 3 * (
        cov[0, 0] - d ** 2 * a.distance_bias ** 2 - p.min_sd ** 2)


def test_cli_poses_out_is_a_valid_trace_and_reproducible(run, tmp_path, run_cli):
    path, tr = run
    outs = []
    for k in range(2):
        est, smap = tmp_path / f"est{k}.jsonl", tmp_path / f"map{k}.json"
        code, out, err = run_cli(["map", "bayes", path, "--scans", 8, "--localise",
                                  "--poses-out", est, "--out", smap, "--json"])
        assert code == 0, err
        assert json.loads(out)["features"] > 0
        outs.append((est.read_bytes(), smap.read_bytes()))
    assert outs[0] == outs[1]  # same inputs, same bytes
    back = trace.read_trace(tmp_path / "est0.jsonl")
    assert back.header["localised"]["method"] == "bayes-joint"
    assert back.header["localised"]["sonar_weight"] in (1.0, 0.5)
    assert len(back.scans) == len(tr.scans)
    from thesis_lib.sonar.model import load_default_model

    direct = localise.localise(tr.scans[:8], model=load_default_model(None))
    for k, sc in enumerate(back.scans):
        if k < 8:
            assert sc.pose.tolist() == pytest.approx(direct.poses[k].tolist(), abs=1e-6)
            assert sc.odometry.tolist() == tr.scans[k].odometry.tolist()
        else:
            assert sc.pose is None


@pytest.mark.parametrize("argv,field", [
    (["map", "leerecce", "{trace}", "--out", "{tmp}/m.json", "--localise"], "--localise"),
    (["map", "bayes", "{trace}", "--out", "{tmp}/m.json", "--poses-out", "{tmp}/e.jsonl"],
     "--poses-out"),
    (["map", "bayes", "{trace}", "--out", "{tmp}/m.json", "--localise", "--poses-out",
      "{trace}"], "--poses-out"),
])
def test_cli_bad_arguments_one_clear_error(run, tmp_path, run_cli, argv, field):
    path, _ = run
    before = path.read_bytes()
    code, out, err = run_cli([a.format(trace=path, tmp=tmp_path) for a in argv])
    assert code == 2
    assert field in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.json").exists() and not (tmp_path / "e.jsonl").exists()
    assert path.read_bytes() == before


def _table(joint_err: float, ekf_err: float, joint_cover: float, joint_true: float,
           bayes_wins_joint: bool) -> pd.DataFrame:
    rows = []
    for room in ("empty", "walls", "columns"):
        for r in range(6):
            for poses, err, cover, within in (("odometry", 0.2, 0.2, 0.3),
                                              ("ekf", ekf_err, 0.3, 0.5),
                                              ("joint", joint_err, joint_cover, joint_true),
                                              ("true", 0.0, 0.75, 0.8)):
                for method in ("bayes", "leerecce"):
                    q = 0.8 + 0.01 * r if method == "bayes" else 0.6 + 0.01 * r
                    if poses == "joint" and not bayes_wins_joint and method == "bayes":
                        q = 0.5 + 0.01 * r
                    rows.append({"room": room, "run": f"run-{r:02d}", "poses": poses,
                                 "method": method, "scans": 60, "quality": q,
                                 "true_within": cover, "mapped_within": within,
                                 "pose_error_mean": err + 0.001 * r})
    return pd.DataFrame(rows)


def test_claims_follow_the_numbers():
    good = {c.id: c.verdict for c in ch9_localise.claims(_table(0.03, 0.1, 0.65, 0.75, True))}
    assert set(good.values()) == {"holds"}
    bad = {c.id: c.verdict for c in ch9_localise.claims(_table(0.06, 0.1, 0.5, 0.6, False))}
    assert bad == {"ch9.localise-pose-error": "fails", "ch9.localise-walls-covered": "fails",
                   "ch9.localise-walls-true": "fails", "ch9.localise-verdicts": "fails"}
    # at most half the EKF's error, not only 0.05 m
    half = {c.id: c.verdict for c in ch9_localise.claims(_table(0.04, 0.07, 0.65, 0.75, True))}
    assert half["ch9.localise-pose-error"] == "fails"
    assert all(c.simulated for c in ch9_localise.claims(_table(0.03, 0.1, 0.65, 0.75, True)))


def test_ch9_localise_command_tables_and_bytes(run, tmp_path, run_cli):
    path, _ = run
    runs = tmp_path / "runs" / "walls"
    runs.mkdir(parents=True)
    (runs / "run-00.jsonl").write_bytes(path.read_bytes())  # unlocalised: the EKF runs here
    code, out, err = run_cli(["ch9", "localise", "--runs", tmp_path / "runs", "--rooms",
                              "walls", "--runs-per-room", 1, "--counts", 6, "--out",
                              tmp_path / "o0", "--json"])
    assert code == 0, err
    assert json.loads(out)["rows"] == 8
    df = ch9_localise.load_table(tmp_path / "o0")
    assert tuple(df.columns) == ch9_localise.COLUMNS
    assert len(df) == 4 * 2  # four pose sources x two mappers at 6 scans
    err = df[df["method"] == "bayes"].set_index("poses")["pose_error_mean"]
    assert err["true"] == 0.0 and err["odometry"] > 0.0
    code, _, err = run_cli(["ch9", "localise", "--runs", tmp_path / "runs", "--rooms",
                            "walls", "--runs-per-room", 2, "--out", tmp_path / "o3"])
    assert code == 2 and "--runs-per-room" in err
