"""Lee and Recce's map quality metric (4.5.6) and the modern measures."""

import json

import numpy as np
import pytest

from thesis_lib.cli import main
from thesis_lib.mapping import quality
from thesis_lib.mapping.grid import FREE, Grid
from thesis_lib.mapping.mapfile import SonarMap, edge, wall
from thesis_lib.world import Environment, bundled_names, load_environment


def ideal_map(env: Environment) -> SonarMap:
    feats = [wall(w.a, w.b, w.surface) for w in env.walls]
    feats += [edge(c.center) for c in env.cylinders] + [edge(e.position) for e in env.edges]
    return SonarMap("leerecce", 0, feats, env.ideal_grid())


@pytest.mark.parametrize("name", bundled_names())
def test_ideal_map_scores_one_and_empty_map_zero(name):
    env = load_environment(name)
    js = quality.make_journeys(env)
    assert len(js.pairs) > 100
    q, n, k = quality.map_quality(env.ideal_grid(), js)
    assert q == 1.0 and k == n
    assert quality.map_quality(None, js)[0] == 0.0
    assert quality.map_quality(env.ideal_grid().like(), js)[0] == 0.0


def test_walls_without_divider_scores_clearly_less_than_one():
    env = load_environment("walls")
    js = quality.make_journeys(env)
    open_room = Environment(env.name, "", [w for w in env.walls
                                           if not w.id.startswith("divider")],
                            env.cylinders, env.edges, env.starts)
    q, n, k = quality.map_quality(open_room.ideal_grid(), js)
    assert 0.0 < q < 0.8


def test_robot_grid_with_other_origin_is_resampled():
    env = load_environment("walls")
    js = quality.make_journeys(env)
    ideal = env.ideal_grid()
    # the same map on a bigger grid whose origin is 3 cells further south-west
    big = Grid.empty(ideal.origin - 0.3, (ideal.shape[0] + 6, ideal.shape[1] + 6))
    big.marks[3:-3, 3:-3] = ideal.marks
    assert quality.map_quality(big, js)[0] == 1.0
    # cut off the east half: journeys there become impossible
    cut = Grid(ideal.origin, ideal.resolution, ideal.marks[:, : ideal.shape[1] // 2])
    assert 0.0 < quality.map_quality(cut, js)[0] < 1.0


def test_free_everywhere_map_fails_journeys_that_cut_corners():
    env = load_environment("walls")
    js = quality.make_journeys(env)
    g = env.ideal_grid()
    g.marks[:] = FREE  # a robot that believes there is nothing anywhere
    q = quality.map_quality(g, js)[0]
    assert 0.0 < q < 1.0


def test_journey_points_are_on_a_300mm_lattice_of_free_cells():
    env = load_environment("empty")
    js = quality.make_journeys(env)
    lo, _ = env.bounds()
    frac = (js.points - lo - 0.15) / 0.3
    np.testing.assert_allclose(frac, np.round(frac), atol=1e-9)
    i, j, ok = js.ideal.cell_of(js.points)
    assert ok.all() and (js.ideal.marks[i, j] == FREE).all()


def test_modern_measures_of_ideal_and_shifted_maps():
    env = load_environment("walls")
    r = quality.assess(ideal_map(env), env)
    assert r["occupied_precision"] == 1.0 and r["occupied_recall"] == 1.0
    assert r["spurious_obstacle_cells"] == 0
    assert r["chamfer_map_to_true"] < 1e-3
    # cans are mapped as points at their centres: 5 cm from their surfaces
    assert r["chamfer_true_to_map"] < 0.01
    shifted = [wall(np.add(w.a, [0.0, 0.1]), np.add(w.b, [0.0, 0.1])) for w in env.walls]
    r2 = quality.assess(SonarMap("leerecce", 0, shifted, None), env)
    assert 0.02 < r2["chamfer_map_to_true"] <= 0.1 + 1e-9
    assert r2["quality"] == 0.0 and r2["occupied_precision"] is None


def test_wall_accuracy_of_true_shifted_half_and_phantom_walls():
    env = load_environment("empty")
    wa, wb = env.wall_a, env.wall_b
    assert quality.wall_accuracy(env, wa, wb) == (1.0, 1.0)
    # every wall moved 4 cm along its normal is still within 5 cm; 6 cm is not
    normal = np.stack([-(wb - wa)[:, 1], (wb - wa)[:, 0]], axis=1)
    normal /= np.hypot(*normal.T)[:, None]
    near = quality.wall_accuracy(env, wa + 0.04 * normal, wb + 0.04 * normal)
    far = quality.wall_accuracy(env, wa + 0.06 * normal, wb + 0.06 * normal)
    assert near[1] == 1.0 and far[1] < 0.1
    # only the first half of each wall mapped: about half the true length is covered
    half, precise = quality.wall_accuracy(env, wa, (wa + wb) / 2)
    # (plus up to 5 cm past each midpoint and beside each corner: 7 walls, 15.5 m)
    assert precise == 1.0 and 0.5 < half < 0.56
    # a phantom wall in mid-room adds mapped length that is not true
    lo, hi = wa.min(axis=0), wa.max(axis=0)
    mid = (lo + hi) / 2
    pa = np.vstack([wa, mid - [0.5, 0.0]])
    pb = np.vstack([wb, mid + [0.5, 0.0]])
    covered, within = quality.wall_accuracy(env, pa, pb)
    assert covered == 1.0 and within < 1.0
    assert quality.wall_accuracy(env, np.zeros((0, 2)), np.zeros((0, 2))) == (0.0, None)


def test_spurious_obstacles_in_open_space_are_counted():
    env = load_environment("empty")
    g = env.ideal_grid()
    js = quality.make_journeys(env)
    i, j, _ = g.cell_of(js.points[:5])
    g.marks[i, j] = 3
    r = quality.assess(SonarMap("leerecce", 0, [], g), env, js)
    assert r["spurious_obstacle_cells"] == 5
    assert r["quality"] < 1.0
    assert r["chamfer_true_to_map"] is None


def test_cli_prints_exactly_the_contract_keys(tmp_path, capsys):
    env = load_environment("columns")
    path = tmp_path / "map.json"
    ideal_map(env).save(path)
    assert main(["quality", str(path), "--env", "columns", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == ["quality", "journeys", "succeeded", "chamfer_true_to_map",
                         "chamfer_map_to_true", "occupied_precision", "occupied_recall",
                         "spurious_obstacle_cells"]
    assert out["quality"] == 1.0


def test_cli_bad_map_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "sonar-map", "version": 1, "method": "x", "features": 3}')
    assert main(["quality", str(path), "--env", "walls"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "features" in err
