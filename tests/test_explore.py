"""The map explorer (thesis_lib.explore): its widgets, driven in Python, draw the cached maps
of the step they show; the reading under the cursor gets its sensor-model likelihood."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib import explore as X
from thesis_lib.robot.runs import simulate_run
from thesis_lib.world import load_environment

METHODS = ("elfes", "leerecce", "bayes")
STEPS = 6


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run-00.jsonl"
    simulate_run(load_environment("empty"), 0, STEPS, 3, path)
    run = X.load_run(trace_path=path)
    return X.MapCache(run, METHODS, bayes_every=3, quality_every=2).build()


@pytest.fixture()
def explorer(cache):
    return X.Explorer(cache, shown_methods=METHODS)


def offsets(artist):
    return np.asarray(artist.get_offsets()).reshape(-1, 2)


def test_cache_holds_every_step_of_the_incremental_mappers(cache):
    assert cache.n == STEPS
    assert sorted(cache.maps["elfes"]) == list(range(1, STEPS + 1))
    assert sorted(cache.maps["bayes"]) == [1, 3, STEPS]  # rebuilt every 3 scans, and last
    assert sorted(cache.quality["leerecce"]) == [1, 2, 4, 6]
    assert cache.map_at("bayes", 5) is cache.maps["bayes"][3]
    assert all(0 <= q <= 1 for m in METHODS for q in cache.quality[m].values())


def test_slider_draws_the_cached_maps_and_readings_of_its_step(explorer, cache):
    e = explorer
    e.slider.value = 4
    assert e.n == 4
    # readings: scans 1-3 grey, scan 4 highlighted, nothing later
    old = e.point_scan < 3
    assert np.array_equal(offsets(e.readings_old), e.points[old])
    assert np.array_equal(offsets(e.readings_now), e.points[e.point_scan == 3])
    # each method's features are its map after 4 scans (bayes: its last rebuild, after 3)
    for m, k in (("elfes", 4), ("leerecce", 4), ("bayes", 3)):
        x, y = e.walls[m].get_data()
        drawn = np.c_[x, y].reshape(-1, 3, 2)  # a, b, then a NaN break
        want = cache.maps[m][k].walls
        assert np.isnan(drawn[:, 2]).all() and np.allclose(drawn[:, :2], want)
    # the free-space grid shown is the chosen method's after 4 scans
    e.grid_choice.value = "elfes"
    assert np.array_equal(np.asarray(e.grid_img.get_array()), cache.maps["elfes"][4].rgba)
    assert tuple(e.grid_img.get_extent()) == pytest.approx(cache.maps["elfes"][4].extent)
    # the robot is at scan 4's pose, its path the first four poses
    assert np.allclose(np.c_[e.path.get_data()], e.poses[:4, :2])
    # quality so far stops at scan 4
    xs, ys = e.qlines["leerecce"].get_data()
    assert list(xs) == [1, 2, 4]
    assert list(ys) == [cache.quality["leerecce"][k] for k in (1, 2, 4)]
    assert "scan 4/6" in e.status.value
    e.slider.value = STEPS
    assert np.array_equal(offsets(e.readings_now), e.points[e.point_scan == STEPS - 1])
    assert list(e.qlines["leerecce"].get_data()[0]) == [1, 2, 4, 6]


def test_layer_toggles_hide_and_show_their_artists(explorer):
    e = explorer
    e.method_box["leerecce"].value = False
    assert not e.walls["leerecce"].get_visible() and e.walls["bayes"].get_visible()
    e.layer["true room"].value = False
    assert not e.true_room.get_visible()
    e.layer["readings"].value = False
    assert not e.readings_old.get_visible() and not e.readings_now.get_visible()
    e.grid_choice.value = "none"
    assert not e.grid_img.get_visible()
    e.layer["true room"].value = True
    e.method_box["leerecce"].value = True
    assert e.true_room.get_visible() and e.walls["leerecce"].get_visible()


def test_reading_under_the_cursor_shows_its_beam_and_likelihood(explorer):
    e = explorer
    e.slider.value = 2
    target = e.points[e.point_scan == 1][0]
    shown = e.pick(target[0] + 0.02, target[1] - 0.02)
    assert shown is not None and shown["scan"] == 2
    bx, by = e.beam.get_data()
    assert np.allclose([bx[1], by[1]], target)  # the beam ends at that reading
    assert np.allclose([bx[0], by[0]], e.poses[1, :2])  # from the robot
    scan = e.run.scans[1]
    want = X.reading_likelihood(e.sonar, scan.true_pose, shown["bearing"], shown["range"])
    assert shown["likelihood"] == pytest.approx(want) and 0 < want <= 1
    assert f"{want:.3g}" in e.likelihood.value
    assert e.pick(100.0, 100.0) is None  # nothing near: nothing drawn
    e.layer["beam"].value = False
    assert e.pick(*target) is None


def test_likelihood_peaks_at_the_true_range():
    """A sonar facing a rough wall 1 m away: the reading 1 m is far likelier than 0.5 m or
    2 m (the first echo is the wall's, 8.5.1 / 9.3.1)."""
    from thesis_lib.sonar.simulate import Sonar

    env = load_environment("empty")
    sonar = Sonar(env)
    lo, hi = env.bounds()
    pose = np.array([lo[0] + 1.0, 0.5 * (lo[1] + hi[1]), np.pi])  # facing the west wall
    assert not env.wall_specular[np.argmin([min(w.a[0], w.b[0]) for w in env.walls])]
    lik = {r: X.reading_likelihood(sonar, pose, 0.0, r) for r in (0.5, 1.0, 2.0)}
    assert lik[1.0] > 10 * lik[0.5] and lik[1.0] > 10 * lik[2.0]


def test_cache_saves_and_loads_by_key(cache, tmp_path):
    f = cache.save(tmp_path)
    again = X.MapCache(cache.run, METHODS, bayes_every=3, quality_every=2)
    assert again.load(tmp_path) and f.stem == again.key()
    assert again.quality == cache.quality
    assert np.array_equal(again.maps["elfes"][6].rgba, cache.maps["elfes"][6].rgba)
    other = X.MapCache(cache.run, METHODS, bayes_every=2, quality_every=2)
    assert other.key() != cache.key() and not other.load(tmp_path)


def test_trial_player_steps_through_a_trial():
    env = load_environment("watermaze")
    path = [[0.4, 0.4], [0.6, 0.6], [0.9, 0.8], [1.2, 1.1]]
    p = X.TrialPlayer({"trial_details": [{"start": 0, "reached": True, "path": path,
                                          "modes": ["orientation", "exploration",
                                                    "recall", "recall"],
                                          "active_units": [[], [[0.6, 0.6]], [], []]}]}, env)
    assert p.slider.max == 3
    p.slider.value = 1
    assert np.allclose(np.c_[p.line.get_data()], path[:2])
    assert np.allclose(offsets(p.units), [[0.6, 0.6]])
    assert "exploration" in p.status.value and "1 place units" in p.status.value
    p.slider.value = 3
    assert np.allclose(np.c_[p.rat.get_data()], [path[3]])
