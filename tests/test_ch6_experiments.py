"""Chapter 6's experiments (6.4) on small step counts, their measures, and their commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from thesis_lib.experiments import ch6
from thesis_lib.hippocampus.control import run_session
from thesis_lib.hippocampus.place import Hippocampus
from thesis_lib.sonar.worlds import MODEL_WORLD
from thesis_lib.world import load_environment


# ---- the measures -------------------------------------------------------------------------
def test_skaggs_information_and_sparsity():
    occ = np.full((2, 2), 5.0)
    uniform = np.full((2, 2), 0.4)
    assert ch6.skaggs_information(uniform, occ) == pytest.approx(0.0)
    assert ch6.sparsity(uniform, occ) == pytest.approx(1.0)
    one = np.zeros((2, 2))
    one[0, 1] = 1.0  # fires in one of four equally visited bins: log2(4) bits
    assert ch6.skaggs_information(one, occ) == pytest.approx(2.0)
    assert ch6.sparsity(one, occ) == pytest.approx(0.25)
    assert ch6.skaggs_information(np.zeros((2, 2)), occ) is None


def test_rate_map_is_firings_over_time_spent_with_unvisited_bins_masked():
    pos = np.array([[0.1, 0.1], [0.15, 0.1], [0.5, 0.1]])
    rate, occ = ch6.rate_map(pos, np.array([True, False, True]), np.zeros(2), (2, 2), 0.3)
    assert occ.tolist() == [[2.0, 1.0], [0.0, 0.0]]
    assert rate[0, 0] == pytest.approx(0.5) and rate[0, 1] == pytest.approx(1.0)
    assert np.isnan(rate[1]).all()


def test_clusters_count_separate_firing_fields():
    pts = np.array([[0, 0], [0.2, 0], [0.4, 0.1], [3.0, 3.0]])
    assert ch6.n_clusters(pts, 0.5) == 2
    assert ch6.n_clusters(pts[:3], 0.5) == 1
    assert ch6.n_clusters(np.zeros((0, 2)), 0.5) == 0


def test_extra_starts_are_spread_round_the_room_clear_of_walls():
    env = load_environment("watermaze")
    starts = ch6.extra_starts(env, 24, 1)
    assert len(starts) == 24
    xy = np.array([s[:2] for s in starts])
    d = env.distance_to_features(xy)
    assert (d >= 0.35).all() and (d <= 0.55).all()
    assert (np.hypot(*(xy - env.goal).T) >= 1.0).all()
    assert len({(round(x, 3), round(y, 3)) for x, y in xy}) == 24
    assert starts == ch6.extra_starts(env, 24, 1)


def test_goal_detection_stops_a_trial_and_is_recorded(tmp_path):
    env = load_environment("watermaze")
    hip = Hippocampus()
    path = tmp_path / "t.jsonl"
    res = run_session(env, (env.goal[0], env.goal[1], 0.0), hip, 5, 3, stop_at_goal=True,
                      trace_path=path)
    assert res.goal_step == 0 and len(res.infos) == 0  # placed under the camera
    lines = path.read_text().splitlines()
    assert json.loads(lines[1])["record"] == "goal"
    assert json.loads(lines[-1])["record"] == "end"


# ---- the experiments, small -----------------------------------------------------------------
SMALL_WM = ch6.WaterMazeParams(train_steps=16, max_steps=3, extra_starts=2)


@pytest.mark.slow
def test_water_maze_small_run_writes_its_files_and_repeats(tmp_path):
    a = ch6.water_maze("watermaze", 2, tmp_path / "a", SMALL_WM)
    b = ch6.water_maze("watermaze", 2, tmp_path / "b", SMALL_WM)
    for name in ("watermaze.json", "trials.csv", "traces/train.jsonl", "traces/test-00.jsonl",
                 "traces/extra-01.jsonl"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert list(a)[:4] == ["trials", "reached", "mean_steps", "sd_steps"]
    assert len(a["trials"]) == 6 and a["extra"]["trials"] == 2
    assert a["training_goal_step"] == 0  # training begins under the camera
    # training stores one place unit at each step that ends in exploration mode (scoring
    # comes before storing, the thesis's order: the step that enters exploration stores)
    modes = [r["mode"] for r in map(json.loads, (tmp_path / "a" / "traces" / "train.jsonl")
                                    .read_text().splitlines()) if r.get("record") == "scan"]
    assert modes.count("exploration") > 0
    assert a["units_trained"] == sum(m == "exploration" for m in modes)
    assert a["units_with_goal"] == a["units_trained"]
    assert a == b


def test_quality_experiment_first_run_has_no_memory(tmp_path):
    p = ch6.QualityExperimentParams(runs=2, steps=6)
    s = ch6.quality_experiment(1, tmp_path, p)
    rows = (tmp_path / "quality.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 6
    first = s["per_step"]
    assert len(first) == 6
    # in the first run the hippocampus is empty: with and without are the same map
    import csv

    with open(tmp_path / "quality.csv", encoding="utf-8") as f:
        data = list(csv.DictReader(f))
    assert all(float(r["difference"]) == 0.0 for r in data if r["run"] == "0")
    assert all(0.0 <= float(r["with"]) <= 1.0 for r in data)


def test_place_unit_experiment_counts_add_up(tmp_path):
    p = ch6.PlaceUnitParams(visits=(("room-a", 0, 14), ("room-b", 0, 14), ("room-a", 1, 6),
                                    ("room-b", 1, 6)))
    s = ch6.place_unit_experiment(1, tmp_path, p)
    assert s["only_a"] + s["only_b"] + s["both"] + s["silent"] == s["trained"]
    assert s["single_location"] + s["not_single_location"] == s["trained"] - s["silent"]
    assert s["active_both_visits"] <= s["trained"]
    # scoring comes before storing (the thesis's order): a unit is first scored a step
    # after it was trained, so leaving its training step out changes no count
    bt = s["by_training_room"]
    assert bt["silent"] == s["silent_apart_from_training_step"] == s["silent"]
    assert s["active_both_visits_apart_from_training_step"] == s["active_both_visits"]
    assert bt["own_room_only"] + bt["other_room_only"] + bt["both"] + bt["silent"] == \
        s["trained"]
    assert (tmp_path / "units.csv").exists() and (tmp_path / "ratemaps.json").exists()


# ---- the commands ---------------------------------------------------------------------------
def test_watermaze_command_prints_the_cli_keys(run_cli, tmp_path):
    code, out, err = run_cli(["watermaze", "--env", "watermaze", "--seed", "1", "--out",
                              tmp_path, "--train-steps", "12", "--max-steps", "3",
                              "--extra-starts", "0", "--json"])
    assert code == 0, err
    obj = json.loads(out)
    assert list(obj)[:4] == ["trials", "reached", "mean_steps", "sd_steps"]
    assert [set(t) for t in obj["trials"]] == [{"start", "reached", "steps"}] * 6
    assert out.count("\n") == 1


def test_watermaze_command_rejects_bad_input(run_cli, tmp_path):
    code, _out, err = run_cli(["watermaze", "--env", "columns", "--seed", "1", "--out",
                               tmp_path, "--json"])
    assert code == 2 and "goal" in err and err.count("\n") == 1
    code, _out, err = run_cli(["watermaze", "--env", "watermaze", "--seed", "1", "--out",
                               tmp_path, "--max-steps", "0"])
    assert code == 2 and "--max-steps" in err


def test_ch6_command_quality_rejects_one_run(run_cli, tmp_path):
    code, _out, err = run_cli(["ch6", "quality", "--out", tmp_path, "--seed", "1",
                               "--runs", "1"])
    assert code == 2 and "--runs" in err


def test_ch6_consistency_command_rejects_bad_input(run_cli, tmp_path):
    for flag in ("--repeats", "--steps"):
        code, _out, err = run_cli(["ch6", "consistency", "--out", tmp_path / "c", "--seed",
                                   "1", flag, "0"])
        assert code == 2 and flag in err and err.count("\n") == 1
    assert not (tmp_path / "c").exists()


def test_ch6_consistency_command_runs_every_seed(run_cli, tmp_path):
    code, out, err = run_cli(["ch6", "consistency", "--world", "model", "--out",
                              tmp_path / "c", "--seed", "3", "--repeats", "2", "--steps",
                              "14", "--json"])
    assert code == 0, err
    obj = json.loads(out)
    assert [r["seed"] for r in obj["seeds"]] == [3, 4]
    summary = json.loads((tmp_path / "c" / "consistency.json").read_text())
    assert [r["seed"] for r in summary["seeds"]] == [3, 4] and summary["simulated"]
    assert (tmp_path / "c" / "seed-4" / "consistency.csv").exists()


def test_the_consistency_claim_holds_only_when_every_seed_meets_the_thresholds():
    row = {"seed": 1, "median_nearest_score": 0.7, "share_nearest_wrong_angle_below": 0.97,
           "share_wrong_room_below": 0.96, "share_wrong_angle_below": 0.5}
    cons = {"room": "watermaze", "other_room": "room-a", "steps": 120,
            "wrong_angle_steps": 2, "seeds": [row, {**row, "seed": 2}]}
    assert ch6.consistency_claim(cons).verdict == "holds"
    for key, bad in (("median_nearest_score", 0.64), ("share_nearest_wrong_angle_below", 0.94),
                     ("share_wrong_room_below", 0.9)):
        worse = {**cons, "seeds": [row, {**row, "seed": 2, key: bad}]}
        assert ch6.consistency_claim(worse).verdict == "fails", key


# ---- behaviour (issue 17) -------------------------------------------------------------------
@pytest.mark.slow
def test_a_unit_refires_on_a_revisit_and_not_in_the_wrong_room_or_angle(tmp_path):
    """Two perfect-pose runs in one room (different starts and seeds): on the second, the
    unit trained nearest fires at the correct angle; wrong rooms and angles stay silent."""
    p = ch6.ConsistencyParams()  # 120 steps each, as the training of 6.4
    s = ch6.map_consistency(1, tmp_path, p)
    assert s["scored_steps"] > 30
    assert s["median_nearest_score"] >= 0.6
    assert s["share_nearest_firing"] >= 0.5
    assert s["share_nearest_wrong_angle_below"] >= 0.95
    assert s["share_wrong_room_below"] >= 0.9
    assert (tmp_path / "consistency.csv").exists()


@pytest.fixture(scope="module")
def short_water_maze(tmp_path_factory):
    """The model world's water maze (the tests of the rotational-twin mechanism were
    measured there; the physical world's is below)."""
    p = ch6.WaterMazeParams(max_steps=40, extra_starts=0, world=MODEL_WORLD)
    return ch6.water_maze("watermaze", 1, tmp_path_factory.mktemp("wm"), p, extra=False)


@pytest.fixture(scope="module")
def physical_water_maze(tmp_path_factory):
    p = ch6.WaterMazeParams(max_steps=40, extra_starts=0)  # the default, physical world
    return ch6.water_maze("watermaze", 1, tmp_path_factory.mktemp("wmp"), p, extra=False)


@pytest.mark.slow
def test_water_maze_trial_reaches_the_goal_by_a_goal_directed_move(short_water_maze):
    s = short_water_maze
    assert s["reached"] >= 1
    # every success ended with a move planned to the recalled goal, never a chance pass
    assert s["checks"]["reached_by_goal_directed_move"] == s["reached"]


@pytest.mark.slow
def test_the_physical_worlds_water_maze_reaches_the_goal_mostly_by_recall(
        physical_water_maze):
    """In the physical world (issue 18) ARNE still finds the platform from at least 5 of
    the 6 starts within 40 steps, and some arrivals are moves planned to a recalled goal."""
    s = physical_water_maze
    assert s["reached"] >= 5 and s["units_trained"] >= 50
    assert s["checks"]["reached_by_goal_directed_move"] >= 1


@pytest.mark.slow
def test_every_physical_water_maze_arrival_is_goal_directed(physical_water_maze):
    """Issue 17: no chance passes. Before the search round the recalled goal
    (``ControlParams.search_points``) 3 of 5 arrivals in 40 steps came while wall following:
    the robot stopped just outside the camera's field, deleted the goal and went on."""
    s = physical_water_maze
    assert s["reached"] >= 5
    assert s["checks"]["reached_by_goal_directed_move"] == s["reached"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 17, open: seed 1 start 3 reaches the goal with "
                   "its angle locked 90 degrees off (a twin corner of the room), heading for "
                   "a goal recalled 0.9 m from the true one")
def test_every_water_maze_success_has_its_angle_locked_within_one_step(short_water_maze):
    details = [t for t in short_water_maze["trial_details"] if t["reached"]]
    assert details and all(t["locked_angle_error"] is not None and t["locked_angle_error"] <=
                           np.radians(11.25) for t in details)


@pytest.mark.slow
def test_a_trial_locked_at_a_twin_angle_finds_the_goal_after_the_twin_goal_is_disproved(
        short_water_maze):
    """Issue 17: in a room with rotational twins a trial may lock the angle turned by 180
    degrees and head for the twin's goal; the camera sees nothing there, the angle is
    discredited, and the trial still ends under the camera by a goal-directed move."""
    details = short_water_maze["trial_details"]
    assert sum(t["reached"] for t in details) >= 5
    twins = [t for t in details if t["locked_angle_error"] is not None
             and t["locked_angle_error"] > np.radians(150)]
    assert twins  # seed 1 locks a 180 degree twin at some start
    assert all(t["reached"] and t["goal_directed_arrival"] for t in twins)
    assert any(t["final_angle_error"] <= np.radians(11.25) for t in twins)
