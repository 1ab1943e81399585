"""Chapter 9's evaluation (thesis_lib.experiments.ch9, `thesis ch9 grid`): the explored-space
and spurious-feature definitions on hand-made cases, decimation, identical data for both
methods, the claims' verdicts following the numbers, and a small end-to-end grid."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from conftest import square_room

from thesis_lib.errors import InputError
from thesis_lib.experiments import ch9, ch9_examples
from thesis_lib.mapping import bayes
from thesis_lib.mapping import quality as Q
from thesis_lib.trace import Scan, read_trace
from thesis_lib.world import load_environment, parse_environment

P = ch9.Ch9Params()
ALL_ROUND = np.radians(np.arange(0, 360, 18))  # 20 bearings, as ARNE's scan


def square():
    return parse_environment(square_room())


def one_scan_space(env, pose=(1.0, 1.0, 0.0), r=0.5):
    space = ch9.ExploredSpace.for_environment(env, P)
    space.add_scan(np.array(pose), ALL_ROUND, np.full(20, r))
    return space


# ---- explored space and spurious features -------------------------------------------------
def test_explored_space_is_the_swept_beams():
    space = one_scan_space(square())
    c = space.grid.centres()
    d = np.hypot(c[:, 0] - 1.0, c[:, 1] - 1.0).reshape(space.grid.shape)
    # beams of +-15 deg every 18 deg cover all round: a disc of the reading's range
    assert space.swept[d <= 0.45].all()
    assert not space.swept[d > 0.55].any()
    # depth: ~0.45 m at the centre, 0 outside
    assert space.depth_at([[1.0, 1.0]])[0] == pytest.approx(0.45, abs=0.06)
    assert space.depth_at([[1.9, 1.9], [50.0, 50.0]]).tolist() == [0.0, 0.0]


def test_no_echo_reading_sweeps_to_maximum_range():
    lo, hi = square().bounds()
    space = ch9.ExploredSpace(lo, hi, P)  # no walls to stop the beam
    space.add_scan(np.array([1.0, 1.0, 0.0]), np.array([0.0]), np.array([np.nan]))
    i, j, _ = space.grid.cell_of(np.array([[3.45, 1.05], [3.75, 1.05]]))
    assert space.swept[i[0], j[0]] and not space.swept[i[1], j[1]]


def test_beams_stop_at_the_true_walls():
    """A long (multipath) or no-echo reading does not sweep the space behind a wall."""
    space = ch9.ExploredSpace.for_environment(square(), P)  # east wall at x = 2.05
    space.add_scan(np.array([1.0, 1.0, 0.0]), np.array([0.0, 0.3]), np.array([np.nan, 2.5]))
    i, j, _ = space.grid.cell_of(np.array([[1.95, 1.05], [2.25, 1.05], [2.25, 1.55]]))
    assert space.swept[i[0], j[0]]
    assert not space.swept[i[1], j[1]] and not space.swept[i[2], j[2]]


def test_a_column_does_not_punch_a_hole_in_explored_space():
    space = ch9.ExploredSpace.for_environment(square(), P)  # a 3 cm can at (1.45, 1.45)
    for pose in ([1.0, 1.0, 0.0], [1.9, 1.9, 0.0], [1.0, 1.9, 0.0], [1.9, 1.0, 0.0]):
        space.add_scan(np.array(pose), ALL_ROUND, np.full(20, 0.9))
    i, j, _ = space.grid.cell_of(np.array([[1.45, 1.45]]))
    assert not space.swept[i[0], j[0]]  # its own cell is behind its surface
    assert space.region()[i[0], j[0]]  # ... but counts as explored
    assert space.depth_at([[1.45, 1.45]])[0] > P.edge_margin


def test_spurious_and_edge_classification_on_a_hand_made_case():
    env = square()
    space = one_scan_space(env)
    feats = [
        {"kind": "wall", "surface": "rough", "a": [0.3, 0.05], "b": [1.7, 0.05]},  # true wall
        {"kind": "edge", "position": [1.0, 1.0]},  # spurious, deep inside explored space
        {"kind": "edge", "position": [1.0, 1.42]},  # spurious, at the edge of it
        {"kind": "edge", "position": [1.7, 1.0]},  # spurious, outside explored space
        {"kind": "wall", "surface": "rough", "a": [0.7, 1.0], "b": [1.3, 1.0]},  # crosses it
        {"kind": "edge", "position": [2.6, 1.0]},  # spurious, outside the room
    ]
    cls = ch9.classify_features(feats, env, space, env.ideal_grid(), P)
    assert [c["spurious"] for c in cls] == [False, True, True, True, True, True]
    assert [c["at_edge"] for c in cls] == [True, False, True, True, False, True]
    assert [c["outside"] for c in cls] == [False, False, False, False, False, True]
    assert cls[0]["distance"] == pytest.approx(0.0, abs=1e-9)
    counts = ch9.feature_counts(cls)
    assert counts == {"features": 6, "walls": 2, "edges": 4, "spurious": 5,
                      "spurious_edge": 3, "spurious_outside": 1}


def test_a_feature_exactly_on_a_true_feature_is_not_spurious_even_far_from_sight():
    env = square()
    space = ch9.ExploredSpace.for_environment(env, P)  # nothing explored
    cls = ch9.classify_features([{"kind": "edge", "position": [1.45, 1.48]}], env, space,
                                None, P)
    assert cls[0]["distance"] == pytest.approx(0.0, abs=1e-9)  # on the can's surface
    assert not cls[0]["spurious"] and cls[0]["at_edge"]


# ---- decimation and scan counts -----------------------------------------------------------
def test_decimation_keeps_every_nth_scan():
    scans = list(range(100))
    assert ch9.decimate(scans, 1) == scans
    assert ch9.decimate(scans, 8) == list(range(0, 100, 8))
    assert len(ch9.decimate(scans, 2)) == 50 and len(ch9.decimate(scans, 8)) == 13
    with pytest.raises(InputError):
        ch9.decimate(scans, 0)


def test_scan_counts_always_end_at_the_run_length():
    assert ch9.scan_counts(ch9.DEFAULT_COUNTS, 100)[-1] == 100
    assert {1, 5, 40} <= set(ch9.DEFAULT_COUNTS)
    assert ch9.scan_counts(ch9.DEFAULT_COUNTS, 13) == list(range(1, 11)) + [12, 13]
    assert ch9.scan_counts((5, 40), 6) == [5, 6]


# ---- identical data for both methods --------------------------------------------------------
def _scans(env, n=6):
    from thesis_lib.sonar.simulate import Sonar

    sonar = Sonar(env)
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        pose = np.array([0.5 + 0.2 * k, 0.6, 0.1 * k])
        s = np.column_stack([np.full(20, pose[0]), np.full(20, pose[1]), pose[2] + ALL_ROUND])
        out.append(Scan(k, float(k), pose, pose, pose, ALL_ROUND, sonar.ping(s, rng)))
    return out


def test_both_methods_get_identical_data(monkeypatch):
    env = square()
    scans = _scans(env)
    seen = {"bayes": {}, "leerecce": []}
    real_build = ch9.bayes.build

    def build(s, **kw):
        seen["bayes"][len(s)] = [repr((x.best_pose.tolist(), x.ranges.tolist())) for x in s]
        return real_build(s, **kw)

    real_add = ch9.LeeRecceMapper.add_scan

    def add(self, pose, angles, ranges):
        seen["leerecce"].append(repr((np.asarray(pose).tolist(), np.asarray(ranges).tolist())))
        return real_add(self, pose, angles, ranges)

    monkeypatch.setattr(ch9.bayes, "build", build)
    monkeypatch.setattr(ch9.LeeRecceMapper, "add_scan", add)
    res = ch9.evaluate_run("square", "run-00", scans, env, Q.make_journeys(env), every=2)
    assert len(seen["leerecce"]) == 3 and set(seen["bayes"]) == {1, 2, 3}
    for n, got in seen["bayes"].items():
        assert got == seen["leerecce"][:n]  # the same first n scans, in the same order
    rows = pd.DataFrame(res.rows)
    assert sorted(rows["viewpoints"].unique()) == [1, 2, 3]
    assert sorted(rows["scans"].unique()) == [1, 3, 5]  # original scan numbers spanned
    per = rows.groupby("viewpoints")["method"].apply(sorted)
    assert all(v == ["bayes", "leerecce"] for v in per)


def test_lee_and_recce_maps_nothing_before_three_viewpoints():
    """4.5.3 / 9.6.1: a feature needs three consecutive viewpoints."""
    env = square()
    res = ch9.evaluate_run("square", "run-00", _scans(env, 3), env, Q.make_journeys(env))
    lr = [r for r in res.rows if r["method"] == "leerecce"]
    assert [r["features"] for r in lr[:2]] == [0, 0]


# ---- the claims follow the numbers ---------------------------------------------------------
def _table(bayes_early, lr_early, bayes_late, lr_late, runs=10):
    rows = []
    rng = np.random.default_rng(0)
    for room in ("empty", "walls", "columns"):
        for k in range(runs):
            for method, (e, late) in {"bayes": (bayes_early[room], bayes_late[room]),
                                      "leerecce": (lr_early[room], lr_late[room])}.items():
                for n in (1, 5, 10, 40, 80, 100):
                    q = (e if n <= 10 else late) + rng.normal(0, 0.01)
                    rows.append({"room": room, "run": f"run-{k:02d}", "method": method,
                                 "scans": n, "quality": q, "features": 3 if method == "bayes"
                                 else (0 if n == 1 else 3), "spurious": 1, "spurious_edge": 1,
                                 "spurious_outside": 0, "explored_cells": 100,
                                 "edge_cells": 40})
    return pd.DataFrame(rows)


def test_claim_verdicts_follow_the_numbers():
    rooms = ("empty", "walls", "columns")
    hi = dict.fromkeys(rooms, 0.6)
    lo = dict.fromkeys(rooms, 0.2)
    late_b = {"empty": 0.95, "walls": 0.5, "columns": 0.6}
    late_l = {"empty": 0.7, "walls": 0.3, "columns": 0.8}
    claims, metrics = ch9.claims(_table(hi, lo, late_b, late_l), None)
    v = {c.id: c.verdict for c in claims}
    assert v["ch9.early-quality"] == "holds"
    assert v["ch9.asymptotic-empty-walls"] == "holds"
    assert v["ch9.asymptotic-columns"] == "holds"
    assert v["ch9.first-scan"] == "holds"
    assert v["ch9.spurious-edge"] == "holds"
    assert metrics["early_walls"]["bayes"] == pytest.approx(0.6, abs=0.01)
    # the same tables with the methods' early qualities swapped: the claim fails
    claims, _ = ch9.claims(_table(lo, hi, late_l, late_b), None)
    v = {c.id: c.verdict for c in claims}
    assert v["ch9.early-quality"] == "fails"
    assert v["ch9.asymptotic-empty-walls"] == "fails"
    assert v["ch9.asymptotic-columns"] == "fails"
    assert sum(c.headline for c in claims) <= 3


def _decimation(rise2, rise8, runs=10, seed=0):
    """A decimation table: Bayes n = 1, 2, 8 (n = 2, 8 offset by ``rise2``, ``rise8`` plus
    noise), Lee and Recce n = 1, 2."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(runs):
        for method, every, shift in (("bayes", 1, 0.0), ("bayes", 2, rise2),
                                     ("bayes", 8, rise8), ("leerecce", 1, 0.0),
                                     ("leerecce", 2, -0.25)):
            for v in (1, 2, 3, 4):
                rows.append({"room": "empty", "run": f"run-{k:02d}", "method": method,
                             "every": every, "viewpoints": v, "scans": (v - 1) * every + 1,
                             "quality": 0.5 + shift + rng.normal(0, 0.02), "features": 3})
    return pd.DataFrame(rows)


def test_decimation_rises_only_on_a_significant_rise():
    """9.5.3: "even rises" holds only where quality is significantly higher at every n;
    "does not drop" is its own claim."""
    def verdicts(r2, r8):
        out = ch9._decimation_claims(_decimation(r2, r8), P, True, {})
        return {c.id: c.verdict for c in out}

    v = verdicts(0.0, 0.2)  # n = 2 no different, n = 8 higher
    assert v["ch9.decimation-bayes"] == "partly"
    assert v["ch9.decimation-bayes-no-drop"] == "holds"
    v = verdicts(0.1, 0.2)
    assert v["ch9.decimation-bayes"] == "holds"
    assert v["ch9.decimation-bayes-no-drop"] == "holds"
    v = verdicts(0.0, 0.0)  # nothing rises: "rises" fails, "does not drop" holds
    assert v["ch9.decimation-bayes"] == "fails"
    assert v["ch9.decimation-bayes-no-drop"] == "holds"
    v = verdicts(-0.1, 0.2)
    assert v["ch9.decimation-bayes-no-drop"] == "partly"
    assert verdicts(-0.1, -0.1)["ch9.decimation-bayes-no-drop"] == "fails"


def test_quality_legends_leave_the_simulated_tag_visible():
    """Figures 9.13 and 9.14: no legend covers the "simulated data" tag of a panel."""
    import matplotlib.pyplot as plt

    from thesis_lib.figures import ch9 as F
    from thesis_lib.plotting import label_simulated

    q = _table(dict.fromkeys(("empty", "walls", "columns"), 0.6),
               dict.fromkeys(("empty", "walls", "columns"), 0.2),
               dict.fromkeys(("empty", "walls", "columns"), 0.9),
               dict.fromkeys(("empty", "walls", "columns"), 0.7), runs=3)
    for fig, ax in (F.quality_curves(q), F.decimation_curves(_decimation(0.1, 0.2, runs=3))):
        tags = []
        for a in np.atleast_1d(ax):
            label_simulated(a)
            tags.append(a.texts[-1])
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        legends = fig.legends + [a.get_legend() for a in np.atleast_1d(ax)
                                 if a.get_legend() is not None]
        assert legends
        for leg in legends:
            box = leg.get_window_extent(r)
            for t in tags:
                assert not box.overlaps(t.get_window_extent(r))
        plt.close(fig)


def test_a_persistent_spurious_feature_counts_once():
    """9.5.1 counted per distinct feature: the same spurious edge in three maps is one
    feature seen in 3 maps; one that moves 0.5 m is another."""
    env = square()
    space = one_scan_space(env, r=0.9)
    tr = ch9.SpuriousTracker(env, P)
    near = {"kind": "edge", "position": [1.0, 1.2]}
    for k, f in ((1, near), (2, {"kind": "edge", "position": [1.02, 1.2]}), (3, near)):
        classes = ch9.classify_features([f], env, space, None, P)
        assert classes[0]["spurious"]
        tr.add_map(k, [f], classes, 0.3)
    far = {"kind": "edge", "position": [1.0, 0.7]}
    tr.add_map(4, [far], ch9.classify_features([far], env, space, None, P), 0.3)
    rows = tr.rows(room="square", run="r", method="bayes")
    assert [(r["first"], r["last"], r["maps"]) for r in rows] == [(1, 3, 3), (4, 4, 1)]
    assert all(r["inside"] for r in rows)


def test_a_phantom_is_the_mirror_image_of_a_feature_in_a_wall():
    """An edge mapped behind a wall, where a true feature's image in that wall lies, is a
    multipath phantom; one far from every image is not."""
    env = square()
    imgs = ch9.mirror_images(env)
    assert len(imgs)
    tr = ch9.SpuriousTracker(env, P)
    space = one_scan_space(env)
    far = imgs[np.argmax(env.distance_to_features(imgs))]  # an image off every true feature
    phantom = {"kind": "edge", "position": [float(v) for v in far]}
    lo, hi = env.bounds()
    other = {"kind": "edge", "position": [float(hi[0]) + 5.0, float(hi[1]) + 5.0]}
    feats = [phantom, other]
    classes = ch9.classify_features(feats, env, space, env.ideal_grid(), P)
    tr.add_map(1, feats, classes, 0.3)
    rows = tr.rows(room="square", run="r", method="bayes")
    assert [r["phantom"] for r in rows] == [True, False]
    assert not rows[1]["inside"]


def test_spurious_claim_is_on_the_inside_features_against_chance():
    """The edge statistic counts only distinct features inside the room: outside ones (at
    the edge by definition) do not raise it."""
    def table(inside_edge, inside_deep, outside):
        rows = []
        for n, (ins, edge) in ((inside_edge, (True, True)), (inside_deep, (True, False)),
                               (outside, (False, True))):
            rows += [{"method": "bayes", "room": "empty", "run": "run-00", "inside": ins,
                      "at_edge_first": edge, "at_edge_always": edge, "phantom": not ins,
                      "edge_share_first": 0.3, "maps": 2}] * n
        return pd.DataFrame(rows)

    # 18/60 inside at the edge: chance (0.3); pooled with the outside ones it would be 0.96
    c = ch9._spurious_claim(table(18, 42, 1000), P, True, {})
    assert c.verdict == "fails" and "18/60" in c.our_value
    c = ch9._spurious_claim(table(60, 40, 0), P, True, {})  # above chance, not "only"
    assert c.verdict == "partly"
    assert ch9._spurious_claim(table(99, 1, 0), P, True, {}).verdict == "holds"


def test_spurious_positions_figure_smoke():
    """Smoke: the figure of where the distinct spurious features lie draws every room."""
    import matplotlib.pyplot as plt

    from thesis_lib.figures import ch9 as F

    sp = pd.DataFrame([
        {"room": "empty", "method": "bayes", "kind": "edge", "inside": True,
         "at_edge_first": True, "phantom": False, "x": 1.0, "y": 1.0, "ax": None, "ay": None,
         "bx": None, "by": None},
        {"room": "empty", "method": "bayes", "kind": "wall", "inside": False,
         "at_edge_first": True, "phantom": True, "x": 5.0, "y": 1.0, "ax": 5.0, "ay": 0.5,
         "bx": 5.0, "by": 1.5}])
    fig, ax = F.spurious_positions(sp, {"empty": load_environment("empty")})
    assert len(ax) == 1 and "1 outside, 1 inside, 1 phantoms" in ax[0].get_title("left")
    plt.close(fig)


def test_can_placement_finds_and_misses_cans():
    env = parse_environment({
        "format": "thesis-environment", "version": 1, "name": "c", "description": "t",
        "features": [{"id": "k", "kind": "cylinder", "center": [1.0, 1.0], "radius": 0.05},
                     {"id": "m", "kind": "cylinder", "center": [2.0, 1.0], "radius": 0.05},
                     {"id": "w", "kind": "wall", "surface": "rough", "a": [0, 0],
                      "b": [3, 0]}]})
    got = ch9.can_placement([{"kind": "edge", "position": [1.0, 1.07]},
                             {"kind": "wall", "a": [1.9, 1.0], "b": [2.1, 1.0]}], env, P)
    assert got[0]["nearest_edge"] == pytest.approx(0.07) and not got[0]["missed"]
    assert got[1]["missed"] and got[1]["nearest_feature"] == pytest.approx(0.0)


def test_columns_verdict_states_how_it_depends_on_the_can_model():
    """9.6.3: the columns verdict is given for the default cans, and the knife-edge run's
    verdict is stated beside it."""
    rooms = ("empty", "walls", "columns")
    hi, lo = dict.fromkeys(rooms, 0.6), dict.fromkeys(rooms, 0.2)
    late_b = {"empty": 0.95, "walls": 0.5, "columns": 0.6}
    late_l = {"empty": 0.7, "walls": 0.3, "columns": 0.8}
    other = _table(hi, lo, late_l, late_b)  # with these cans the new method is higher
    claims, _ = ch9.claims(_table(hi, lo, late_b, late_l), None,
                           can_models={"knife-edge": (other, None)})
    c = {c.id: c for c in claims}["ch9.asymptotic-columns"]
    assert c.verdict == "holds"
    assert "knife-edge cans it would be 'fails'" in c.notes and "knife-edge" in c.our_value


# ---- the small examples of the notebook ------------------------------------------------------
def test_four_cases_of_figure_9_2():
    """Shorter prediction: decreased; equal: increased; longer or none: unaffected."""
    cases = {c["case"]: c for c in ch9_examples.four_cases()}
    assert cases["A"]["delta"] < 0 and cases["A"]["P_ge"] < 0.01
    assert cases["B"]["delta"] > 0 and cases["B"]["P_ge"] > 0.5 > cases["B"]["P_gt"]
    assert cases["C"]["delta"] == pytest.approx(0.0, abs=1e-9)
    assert cases["D"]["delta"] == pytest.approx(0.0, abs=1e-6)
    assert cases["C"]["P_gt"] == pytest.approx(1.0) and cases["D"]["P_ge"] == pytest.approx(1.0)


def test_the_long_wall_alone_explains_the_readings_best():
    """Figure 9.10: the long wall alone explains all six readings, and on the map score
    (eq. 9.4, with the thesis's flat prior normalised over the room) it beats every other
    combination of the plausible features, all of them together included."""
    ex = ch9_examples.long_wall_example(priors=(ch9.PROPER_LOG_PRIOR,))
    cands, long = ex["candidates_list"], ex["long_index"]
    assert ex["candidates"] > 1 and ex["walls"] >= 1
    w = ex["long_wall"]
    assert abs(w["a"][1] - 1.0) < 0.05 and abs(w["b"][1] - 1.0) < 0.05
    assert ex["unexplained_by_long"] == 0
    rd = ex["readings"]
    rd = bayes.Readings(rd.sensor, rd.r, rd.scan, rd.model,
                        replace(rd.params, feature_log_prior=ch9.PROPER_LOG_PRIOR))
    alone = bayes.map_score(rd, [cands[long]])
    for n in range(len(cands) + 1):
        for sub in itertools.combinations(range(len(cands)), n):
            if sub != (long,):
                assert alone > bayes.map_score(rd, [cands[k] for k in sub]), sub
    row = ex["sensitivity"][0]
    assert row["long_alone_best"] and row["chosen"] == 1 and row["long_wall_chosen"]


def test_long_wall_sensitivity_to_the_per_feature_prior():
    """With log P_f = 0 the Poisson prior pays for features that explain nothing new, so
    the hill-climbing keeps more than the long wall; a stronger per-feature charge never
    keeps more features."""
    ex = ch9_examples.long_wall_example(priors=(0.0, -1.0, -5.0))
    kept = [r["chosen"] for r in ex["sensitivity"]]
    assert kept[0] > 1 and kept == sorted(kept, reverse=True)
    assert ex["sensitivity"][-1]["long_alone_best"]


def test_spurious_example_is_the_explored_space_of_its_scans():
    env = square()
    scans = _scans(env, 3)
    feats = [{"kind": "wall", "a": [0.05, 0.05], "b": [2.05, 0.05]},
             {"kind": "edge", "position": [1.0, 1.0]}]
    space, classes = ch9_examples.spurious_example(env, scans, feats, P)
    want = ch9.ExploredSpace.for_environment(env, P)
    for sc in scans:
        want.add_scan(sc.best_pose, sc.angles, sc.ranges)
    assert np.array_equal(space.region(), want.region()) and space.cells > 0
    assert classes == ch9.classify_features(feats, env, want, env.ideal_grid(), P)
    assert not classes[0]["spurious"] and classes[1]["spurious"]


def test_closeup_targets_of_the_walls_room():
    t = ch9_examples.closeup_targets(load_environment("walls"))
    assert t["end"] == (2.3, 1.75)  # the central divider's free end
    assert t["corner"] is not None


# ---- the command line and a small end-to-end grid -------------------------------------------
def test_cli_rejects_bad_counts_and_missing_runs(run_cli, tmp_path):
    code, _, err = run_cli(["ch9", "grid", "--runs", tmp_path, "--out", tmp_path / "o",
                            "--counts", "x"])
    assert code == 2 and "--counts" in err
    code, _, err = run_cli(["ch9", "grid", "--runs", tmp_path / "none", "--out", tmp_path / "o"])
    assert code == 2 and "none" in err
    code, _, err = run_cli(["ch9", "grid", "--runs", tmp_path, "--out", tmp_path / "o",
                            "--rooms", "empty"])
    assert code == 2 and "empty" in err
    from thesis_lib.commands.ch9 import parse_counts

    assert parse_counts(["all"]) == tuple(range(1, 101))
    assert parse_counts(["1,5", "40"]) == (1, 5, 40)
    assert parse_counts(["default"]) is None and parse_counts(None) is None


def make_runs(root, rooms=("empty", "walls"), runs=2, steps=6):
    """Tiny simulated runs ROOM/run-NN.jsonl (odometry poses: ``best_pose`` falls back)."""
    from thesis_lib.robot.runs import simulate_run

    for room in rooms:
        env = load_environment(room)
        (root / room).mkdir(parents=True, exist_ok=True)
        for k in range(runs):
            simulate_run(env, k, steps, k, root / room / f"run-{k:02d}.jsonl")
    return root


@pytest.mark.slow
def test_small_grid_end_to_end_and_deterministic(tmp_path, run_cli):
    runs = make_runs(tmp_path / "runs")
    argv = ["ch9", "grid", "--runs", runs, "--rooms", "empty", "walls", "--runs-per-room", "2",
            "--counts", "1", "5", "--quiet"]
    code, out, err = run_cli(argv + ["--out", tmp_path / "a", "--jobs", "1", "--json"])
    assert code == 0, err
    assert '"maps": 4' in out
    a = tmp_path / "a"
    q = pd.read_csv(a / "quality.csv")
    d = pd.read_csv(a / "decimation.csv")
    assert tuple(q.columns) == ch9.QUALITY_COLUMNS
    assert tuple(d.columns) == ch9.DECIMATION_COLUMNS
    # 2 rooms x 2 runs x (Bayes at 1, 5 and the last scan, 6; Lee and Recce after each of 6)
    assert len(q) == 36
    assert sorted(q[q["method"] == "bayes"]["scans"].unique()) == [1, 5, 6]
    assert set(q[q["method"] == "leerecce"].groupby(["room", "run"]).size()) == {6}
    # decimation (empty): Bayes n = 1, 2, 8 -> 3 + 2 + 1 maps; Lee and Recce n = 1, 2 -> 6 + 3
    assert len(d) == 2 * 15 and set(d["room"]) == {"empty"}
    assert sorted(d[d["method"] == "bayes"]["every"].unique()) == [1, 2, 8]
    assert sorted(d[d["method"] == "leerecce"]["every"].unique()) == [1, 2]
    n2 = d[(d["method"] == "bayes") & (d["every"] == 2)]
    assert sorted(n2["viewpoints"].unique()) == [1, 3] and sorted(n2["scans"].unique()) == [1, 5]
    assert q["quality"].between(0, 1).all()
    assert (q[(q["method"] == "leerecce") & (q["scans"] <= 2)]["features"] == 0).all()
    assert sorted(p.name for p in (a / "maps").iterdir()) == [
        "walls-run-00-bayes-001.json", "walls-run-00-bayes-005.json",
        "walls-run-00-leerecce-001.json", "walls-run-00-leerecce-005.json"]
    # the same bytes from two worker processes
    code, _, err = run_cli(argv + ["--out", tmp_path / "b", "--jobs", "2"])
    assert code == 0, err
    for name in ("quality.csv", "decimation.csv", "summary.json",
                 "maps/walls-run-00-bayes-005.json"):
        assert (a / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert read_trace(runs / "walls" / "run-00.jsonl").scans  # inputs untouched
