"""Chapter 7's comparison: the wall measures, the one-pass mappers, the claims' tests."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from thesis_lib import geometry, trace
from thesis_lib.experiments import ch7
from thesis_lib.mapping import certainty, leerecce, neural
from thesis_lib.mapping.grid import FREE, OCCUPIED, Grid
from thesis_lib.mapping.mapfile import SonarMap, wall
from thesis_lib.mapping.quality import make_journeys
from thesis_lib.robot.runs import simulate_run
from thesis_lib.world import load_environment


@pytest.fixture(scope="module")
def mixed():
    return load_environment("mixed")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """Twelve scans of a simulated run in the figure 7.4 room."""
    path = tmp_path_factory.mktemp("ch7") / "run-00.jsonl"
    simulate_run(load_environment("mixed"), 0, 12, 0, path)
    return trace.read_trace(path).scans


def straight_pieces(start, angle, n, length=0.1):
    d = length * np.array([np.cos(angle), np.sin(angle)])
    a = np.asarray(start, float) + np.arange(n)[:, None] * d
    return a, a + d


# ---- the measures -----------------------------------------------------------------------------
def test_wall_pieces_cut_walls_into_equal_cell_sized_pieces():
    a, b = ch7.wall_pieces([[0.0, 0.0], [1.0, 1.0]], [[0.35, 0.0], [1.0, 1.05]], 0.1)
    assert len(a) == 5  # 4 pieces of the 0.35 m wall, the 5 cm wall stays whole
    np.testing.assert_allclose(np.hypot(*(b[:4] - a[:4]).T), 0.0875)
    np.testing.assert_allclose(a[1:4], b[:3])  # contiguous
    np.testing.assert_allclose(b[3], [0.35, 0.0])
    assert ch7.wall_pieces(np.zeros((0, 2)), np.zeros((0, 2)))[0].shape == (0, 2)


def test_orientation_difference_is_unsigned_and_wraps_at_pi():
    assert ch7.orientation_difference(0.0, np.pi) == pytest.approx(0.0)
    assert ch7.orientation_difference(np.radians(170), np.radians(10)) == pytest.approx(
        np.radians(20))
    assert ch7.orientation_difference(0.0, np.pi / 2) == pytest.approx(np.pi / 2)


def test_a_straight_wall_is_perfectly_coherent_and_collinear():
    a, b = straight_pieces([0.3, 0.2], 0.37, 12)
    assert ch7.coherence(a, b) == pytest.approx(1.0)
    assert ch7.collinearity(a, b) == pytest.approx(1.0)


def test_random_segments_are_neither_coherent_nor_collinear():
    rng = np.random.default_rng(5)
    mid = rng.uniform(0, 1.0, (200, 2))
    th = rng.uniform(0, np.pi, 200)
    h = 0.05 * np.column_stack([np.cos(th), np.sin(th)])
    c = ch7.coherence(mid - h, mid + h)
    assert abs(c) < 0.1  # cos(2 dtheta) averages 0 for random orientations
    assert ch7.collinearity(mid - h, mid + h) < 0.1


def test_crossing_walls_have_coherence_minus_one_and_parallel_offset_walls_are_not_collinear():
    a = np.array([[-0.05, 0.0], [0.0, -0.05]])
    b = np.array([[0.05, 0.0], [0.0, 0.05]])
    assert ch7.coherence(a, b) == pytest.approx(-1.0)
    # two parallel rows of cells 10 cm apart: coherent, but not one line
    a1, b1 = straight_pieces([0.0, 0.0], 0.0, 3)
    a2, b2 = straight_pieces([0.0, 0.1], 0.0, 3)
    a, b = np.vstack([a1, a2]), np.vstack([b1, b2])
    assert ch7.coherence(a, b) == pytest.approx(1.0)
    assert ch7.collinearity(a, b) == pytest.approx(6 / 15)  # only the pairs within a row


def test_coherence_is_undefined_without_neighbours():
    a, b = straight_pieces([0.0, 0.0], 0.0, 1)
    assert np.isnan(ch7.coherence(a, b))
    assert np.isnan(ch7.collinearity(np.zeros((0, 2)), np.zeros((0, 2))))


def test_wall_alignment_against_the_true_walls(mixed):
    # pieces lying on the south wall (y = 0): no error, all aligned
    a, b = straight_pieces([1.0, 0.0], 0.0, 5)
    err, ok = ch7.wall_alignment(a, b, mixed)
    assert err == pytest.approx(0.0) and ok == pytest.approx(1.0)
    # the same pieces turned across the wall: 90 degrees off, none aligned
    mid = 0.5 * (a + b)
    err, ok = ch7.wall_alignment(mid - [0, 0.05], mid + [0, 0.05], mixed)
    assert err == pytest.approx(np.pi / 2) and ok == 0.0
    # parallel but 30 cm into the room: not aligned
    _, ok = ch7.wall_alignment(a + [0, 0.3], b + [0, 0.3], mixed)
    assert ok == 0.0


def test_the_ideal_map_covers_every_wall_and_scores_quality_one(mixed):
    ideal = mixed.ideal_grid()
    feats = [wall(w.a, w.b, w.surface) for w in mixed.walls]
    m = ch7.measure(SonarMap("ideal", 0, feats, ideal), mixed, make_journeys(mixed))
    assert m["quality"] == 1.0
    assert m["spurious_obstacle_cells"] == 0
    assert m["wall_coverage"] == m["specular_wall_coverage"] == m["rough_wall_coverage"] == 1.0
    assert all(v == 1.0 for v in m["walls"].values())
    assert m["chamfer_map_to_true"] == pytest.approx(0.0, abs=1e-9)
    assert m["orientation_error"] == pytest.approx(0.0, abs=1e-9)
    assert m["aligned_fraction"] == pytest.approx(1.0)
    assert m["collinearity"] > 0.8  # only pairs round a corner are not collinear


def test_coverage_tells_specular_from_rough_walls(mixed):
    g = mixed.ideal_grid()
    rough = [w for w in mixed.walls if w.surface == "rough"]
    d = np.min([_segment_distance(g.centres(), w) for w in rough], axis=0)
    marks = g.marks.copy().ravel()
    marks[(marks == OCCUPIED) & (d > 0.1)] = FREE  # keep only the rough walls' cells
    only_rough = Grid(g.origin, g.resolution, marks.reshape(g.shape))
    cov = ch7.wall_coverage(only_rough, mixed)
    assert cov["rough"] == 1.0
    assert cov["specular"] < 0.1  # only where a specular wall meets a rough one
    assert cov["walls"]["box-n"] == 1.0 and cov["walls"]["north"] < 0.1
    assert ch7.wall_coverage(Grid.empty([0, 0], (3, 3)), mixed)["rough"] == 0.0
    assert ch7.wall_coverage(None, mixed)["specular"] == 0.0


def _segment_distance(points, w):
    from thesis_lib.geometry import point_segment_distance

    return point_segment_distance(points, np.array([w.a]), np.array([w.b]))[:, 0]


# ---- one pass per run gives the maps each mapper's build_map gives --------------------------
@pytest.mark.parametrize("method", ["limcho", "elfes"])
def test_certainty_mapper_after_n_scans_is_build_map_of_the_first_n(short_run, method):
    poses = np.array([s.best_pose for s in short_run])
    mapper = certainty.CertaintyMapper(method, poses)
    for n, sc in enumerate(short_run, start=1):
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
        if n in (1, 5, 12):
            want = certainty.build_map(short_run[:n], method=method).to_json()
            assert mapper.to_map().to_json() == want


def test_map_sequence_matches_the_mappers_build_map(short_run):
    steps = [1, 4, 9, 12]
    builders = {"neural": neural.build_map, "leerecce": leerecce.build_map,
                "limcho": lambda s: certainty.build_map(s, method="limcho")}
    for method, build in builders.items():
        got = list(ch7.map_sequence(method, short_run, steps))
        assert [n for n, _, _ in got] == steps
        for n, smap, seconds in got:
            assert seconds > 0
            assert smap.to_json() == build(short_run[:n]).to_json(), (method, n)


def test_scored_steps():
    p = ch7.CompareParams(steps_every=4, rebuild_every=10, snapshots=(10, 30))
    assert ch7.scored_steps(25, p) == [1, 4, 8, 10, 12, 16, 20, 24, 25]
    assert ch7.scored_steps(25, p, incremental=False) == [1, 10, 20, 25]
    assert ch7.scored_steps(60, ch7.CompareParams(), incremental=False) == [
        1, 5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60]


def test_true_poses_replace_odometry(short_run):
    placed = ch7.place_scans(short_run, "true")
    np.testing.assert_array_equal(placed[3].best_pose, short_run[3].true_pose)
    assert ch7.place_scans(short_run, "best")[3] is short_run[3]


def test_every_mapper_gets_the_ekf_poses_of_chapter_9(short_run):
    from dataclasses import replace

    from thesis_lib.mapping import ekf

    placed = ch7.place_scans(short_run, "ekf")
    want = ekf.localise(short_run).poses
    np.testing.assert_array_equal(np.array([s.best_pose for s in placed]), want)
    # from odometry and sonar only: hiding the truth changes nothing
    blind = [replace(s, true_pose=None) for s in short_run]
    np.testing.assert_array_equal(np.array([s.best_pose for s in ch7.place_scans(blind)]),
                                  want)
    # and every method of the comparison maps at those poses
    res = ch7.compare_run("r", short_run, load_environment("mixed"),
                          params=ch7.CompareParams(methods=("neural", "leerecce"),
                                                   snapshots=(12,)))
    direct = ch7.compare_run("r", placed, load_environment("mixed"),
                             params=ch7.CompareParams(methods=("neural", "leerecce"),
                                                      snapshots=(12,)), placed=True)
    pd.testing.assert_frame_equal(pd.DataFrame(res.rows), pd.DataFrame(direct.rows))


# ---- the box: found only by a line along a side ---------------------------------------------
def test_a_box_side_is_found_only_by_an_overlapping_parallel_line(mixed):
    side = next(w for w in mixed.walls if w.id == "box-n")
    a, b = np.asarray(side.a, float), np.asarray(side.b, float)
    u = (b - a) / np.hypot(*(b - a))
    n = np.array([-u[1], u[0]])
    mid = 0.5 * (a + b)

    def found(p, q):
        return ch7.sides_found(np.array([p]), np.array([q]), mixed)["box-n"]

    assert found(a + 0.03 * n, b + 0.03 * n)  # along it, 3 cm off
    assert found(mid - 0.05 * u, mid + 0.05 * u)  # a short piece of it
    rot = geometry.rotation(np.radians(20.0))
    assert not found(mid - rot @ u * 0.2, mid + rot @ u * 0.2)  # 20 degrees off
    assert found(mid - geometry.rotation(np.radians(12.0)) @ u * 0.2,
                 mid + geometry.rotation(np.radians(12.0)) @ u * 0.2)  # 12 degrees: found
    assert not found(a + 0.2 * n, b + 0.2 * n)  # parallel, 20 cm away
    assert not found(b + 0.05 * u, b + 0.6 * u)  # on its line, beyond its end
    assert not ch7.sides_found(np.zeros((0, 2)), np.zeros((0, 2)), mixed)["box-n"]
    # a map with only point features at the box's corners finds no side
    corners = SonarMap("points", 1, [{"kind": "edge", "position": list(map(float, side.a))}])
    m = ch7.measure(corners, mixed, make_journeys(mixed))
    assert not any(v for k, v in m["found"].items() if k.startswith("box"))


# ---- the shift replay ---------------------------------------------------------------------
def test_retained_fraction_counts_neurons_where_the_move_takes_them():
    p = np.array([[1.0, 0.0], [1.0, 0.1], [-0.5, 0.7]])
    t = np.array([0.1, 0.1, 1.5])
    assert ch7.retained_fraction((p, t), (p, t), [0.0, 0.0, 0.0]) == 1.0
    # after a move 0.3 m forward the pattern must be 0.3 m nearer
    assert ch7.retained_fraction((p, t), (p - [0.3, 0.0], t), [0.3, 0.0, 0.0]) == 1.0
    assert ch7.retained_fraction((p, t), (p, t), [0.3, 0.0, 0.0]) == 0.0
    # a quarter turn left: ahead is now on the right, orientations a quarter less
    turned = p @ geometry.rotation(np.pi / 2)
    assert ch7.retained_fraction((p, t), (turned, (t - np.pi / 2) % np.pi),
                                 [0.0, 0.0, np.pi / 2]) == 1.0
    # two channels off in orientation, or two of the three neurons gone
    assert ch7.retained_fraction((p, t), (p, t + 2 * np.pi / 16), [0, 0, 0]) == 0.0
    assert ch7.retained_fraction((p, t), (p[2:], t[2:]), [0, 0, 0]) == pytest.approx(1 / 3)
    # a neighbour one cell away stands in for a neuron (within one cell)
    assert ch7.retained_fraction((p, t), (p[:1], t[:1]), [0, 0, 0]) == pytest.approx(2 / 3)


def test_shift_replay_keeps_the_pattern_of_a_real_run(short_run):
    r = ch7.shift_replay(ch7.place_scans(short_run),
                         ch7.CompareParams(replay_step=8, replay_chain=3))
    assert r["pattern_step"] == 8 and r["moves"] == 11 and r["chain"] == 3
    assert r["firing"] > 20
    assert r["single_min"] == 1.0 and r["chained"] == 1.0 and r["round_trip"] == 1.0


def test_bad_settings_are_input_errors():
    from thesis_lib.errors import InputError

    with pytest.raises(InputError, match="unknown method"):
        ch7.CompareParams(methods=("neural", "sonar"))
    with pytest.raises(InputError, match="expected one of"):
        ch7.CompareParams(poses="odometry")
    with pytest.raises(InputError, match="expected one of"):
        ch7.CompareParams(sensitivity="exact")
    with pytest.raises(InputError):
        ch7.CompareParams(steps_every=0)
    with pytest.raises(InputError, match="no such folder"):
        ch7.find_runs("/nonexistent/runs")


@pytest.mark.slow
def test_a_pool_of_two_writes_the_same_bytes_as_one_process(tmp_path):
    env = load_environment("mixed")
    runs = tmp_path / "runs"
    for k in range(3):
        simulate_run(env, k, 5, k, runs / f"run-{k:02d}.jsonl")
    params = ch7.CompareParams(snapshots=(3,), methods=("elfes", "leerecce"))
    one = ch7.compare(runs, "mixed", tmp_path / "one", params, jobs=1, timing=True)
    two = ch7.compare(runs, "mixed", tmp_path / "two", params, jobs=2)
    assert one["runs"] == two["runs"] == ["run-00", "run-01", "run-02"]
    for name in ("quality.csv", "walls.csv", "summary.json", "maps/run-00/leerecce-03.json",
                 "sensitivity/quality.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    assert (tmp_path / "one" / "timing.csv").exists()
    assert not (tmp_path / "two" / "timing.csv").exists()
    rows = (tmp_path / "one" / "quality.csv").read_text().splitlines()
    assert rows[0].split(",") == list(ch7.QUALITY_COLUMNS)
    assert len(rows) == 1 + 3 * 2 * 5
    # the true-pose sensitivity run: the figure 7.5 methods asked for (here Lee and Recce)
    sens = (tmp_path / "one" / "sensitivity" / "quality.csv").read_text().splitlines()
    assert len(sens) == 1 + 3 * 5 and all(",leerecce," in r for r in sens[1:])
    assert one["sensitivity"]["poses"] == "true" and one["poses"] == "ekf"


def synthetic_results(neural_better: bool, runs: int = 10) -> ch7.Results:
    """A results folder's tables with known numbers, every method at steps 1, 10, 30."""
    rng = np.random.default_rng(1)
    rows, walls = [], []
    for r in range(runs):
        for m in ch7.METHODS:
            for k in (1, 10, 30):
                good = (m == "neural") == neural_better
                row = {c: 0.5 for c in ch7.QUALITY_COLUMNS[3:]}
                row.update(run=f"run-{r:02d}", method=m, steps=k,
                           coherence=(0.9 if good else 0.4) + 0.01 * rng.random(),
                           collinearity=(0.8 if good else 0.2) + 0.01 * rng.random(),
                           spurious_obstacle_cells=(1 if good else 20) + r,
                           quality=0.1 * k / 30 + 0.01 * rng.random(),
                           wall_coverage=0.2 + 0.6 * k / 30 + 0.01 * rng.random(),
                           specular_wall_coverage=(0.1 if m == "elfes" else 0.6)
                           + 0.01 * rng.random(),
                           rough_wall_coverage=0.9)
                rows.append(row)
                walls.append({"run": f"run-{r:02d}", "method": m, "steps": k, "wall": "box-n",
                              "surface": "rough", "coverage": 0.5, "line_found": 0})
    maps = {(m, k): SonarMap(m, k) for m in ch7.METHODS for k in (10, 30)}
    return ch7.Results({"simulated": True, "environment": "mixed"}, pd.DataFrame(rows),
                       pd.DataFrame(walls), None, maps)


def test_claim_verdicts_follow_the_numbers():
    good = {c.id: c for c in ch7.claims(synthetic_results(True))}
    bad = {c.id: c for c in ch7.claims(synthetic_results(False))}
    assert good["ch7.coherence"].verdict == "holds"
    assert bad["ch7.coherence"].verdict == "fails"
    assert good["ch7.fictitious-obstacles"].verdict == "holds"
    assert bad["ch7.fictitious-obstacles"].verdict == "fails"
    assert good["ch7.complete-maps"].verdict == "holds"  # 0.2 -> 0.8 for everyone
    assert good["ch7.elfes-specular"].verdict == "holds"
    assert good["ch7.feature-misses-box"].verdict == "holds"  # occupied cells, no lines
    assert good["ch7.grids-faster"].verdict == "fails"  # every method's coverage the same
    assert sum(c.headline for c in good.values()) in (1, 2)
    assert all(c.simulated for c in good.values())
    json.dumps([c.__dict__ for c in good.values()])  # plain data


def test_faster_is_scored_on_wall_coverage_and_the_box_on_lines():
    res = synthetic_results(True)
    q = res.quality
    grid = q["method"].isin(["neural", "limcho"])
    q.loc[grid, "wall_coverage"] += 0.2  # grids mark walls sooner ...
    q.loc[q["method"] == "leerecce", "quality"] += 0.3  # ... the feature map has more journeys
    got = {c.id: c for c in ch7.claims(res)}
    assert got["ch7.grids-faster"].verdict == "holds"
    assert "map quality" in got["ch7.grids-faster"].our_value  # reported beside
    w = res.walls
    w.loc[(w["method"] == "leerecce") & (w["run"] < "run-06"), "line_found"] = 1
    assert {c.id: c for c in ch7.claims(res)}["ch7.feature-misses-box"].verdict == "fails"


def test_ch7_help_and_bad_runs_folder(run_cli, tmp_path):
    code, out, _ = run_cli(["ch7", "compare", "--help"])
    assert code == 0 and "example: thesis ch7 compare" in out
    code, _, err = run_cli(["ch7", "compare", "--runs", tmp_path, "--env", "mixed",
                            "--out", tmp_path / "out"])
    assert code == 2 and "no traces" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(["ch7", "compare", "--runs", tmp_path, "--env", "mixed",
                            "--out", tmp_path / "out", "--steps-every", "0"])
    assert code == 2 and "--steps-every" in err
