"""The chapter 8 simulator: direct echoes from the model, multipath, edges, cylinders."""

import numpy as np
import pytest

from thesis_lib.sonar.model import THESIS_MODEL
from thesis_lib.sonar.simulate import SimulatorParams, Sonar
from thesis_lib.world import load_environment, parse_environment


def room(features, starts=((1.0, 1.0, 0.0),)):
    return parse_environment({"format": "thesis-environment", "version": 1, "name": "t",
                              "features": features, "starts": [list(s) for s in starts]})


def wall(i, a, b, s):
    return {"id": i, "kind": "wall", "surface": s, "a": list(a), "b": list(b)}


def box(surfaces, w=3.0, h=3.0):
    """A closed w x h room; surfaces for south, east, north, west."""
    c = [(0, 0), (w, 0), (w, h), (0, h)]
    names = ["south", "east", "north", "west"]
    return [wall(names[k], c[k], c[(k + 1) % 4], surfaces[k]) for k in range(4)]


def pings(x, y, heading, n):
    return np.tile([x, y, heading], (n, 1))


def test_rough_wall_at_normal_incidence_reads_its_distance():
    sonar = Sonar(room(box(["rough"] * 4)))
    r = sonar.ping(pings(1.5, 1.0, -np.pi / 2, 2000), np.random.default_rng(1))
    assert np.isfinite(r).all()  # p = 1 for rough walls (8.3.2)
    assert abs(np.mean(r) - 1.0) < 0.002
    assert abs(np.std(r) - THESIS_MODEL.rough.dr0) < 0.002  # sigma = dr0 at theta_r = 0


def test_ranges_are_quantised_to_one_centimetre():
    sonar = Sonar(load_environment("walls"))
    rng = np.random.default_rng(2)
    s = np.column_stack([rng.uniform(0.5, 2.0, 500), rng.uniform(0.5, 1.5, 500),
                         rng.uniform(-np.pi, np.pi, 500)])
    r = sonar.ping(s, rng)
    ok = r[np.isfinite(r)]
    assert np.allclose(ok * 100, np.round(ok * 100), atol=1e-9)
    assert ok.max() < 2.53 and ok.min() >= 0.0


def test_specular_wall_at_normal_incidence_follows_equation_8_2():
    sonar = Sonar(room(box(["rough", "rough", "specular", "rough"])))
    r = sonar.ping(pings(1.5, 1.5, np.pi / 2, 4000), np.random.default_rng(3))
    s = THESIS_MODEL.specular
    assert np.isfinite(r).mean() > 0.99  # p ~ 1 at log P = 0
    assert abs(np.mean(r) - (1.5 + s.eta)) < 0.002  # mu = d + eta_s
    assert abs(np.std(r) - s.sigma) < 0.002


def test_multipath_at_oblique_incidence_on_specular_walls_and_not_on_rough():
    """Readings longer than any direct echo at oblique incidence on a specular wall (8.3.3,
    figure 8.8), none from a rough wall at the same geometry."""
    heading = np.pi / 2 + np.radians(40)  # 40 degrees off the north wall's normal
    spec = Sonar(room(box(["rough", "rough", "specular", "rough"])))
    r, src, bounces = spec.ping(pings(1.0, 2.4, heading, 3000), np.random.default_rng(4),
                                return_source=True)
    direct_north = 0.6 / np.cos(np.radians(40))  # along the beam to the north wall
    assert (bounces == 1).mean() > 0.5
    assert np.nanmin(r[bounces == 1]) > direct_north
    rough = Sonar(room(box(["rough"] * 4)))
    r2, _, b2 = rough.ping(pings(1.0, 2.4, heading, 3000), np.random.default_rng(4),
                           return_source=True)
    assert (b2 == 0).all() and np.nanmax(r2) < np.nanmin(r[bounces == 1])
    assert abs(np.median(r2) - 0.6 / np.cos(np.radians(40) - THESIS_MODEL.rough.phi)) < 0.01


def test_walls_room_trace_has_multipath_readings():
    sonar = Sonar(load_environment("walls"))
    rng = np.random.default_rng(5)
    s = np.column_stack([rng.uniform(2.6, 4.2, 4000), rng.uniform(2.2, 3.1, 4000),
                         rng.uniform(-np.pi, np.pi, 4000)])
    _, _, bounces = sonar.ping(s, rng, return_source=True)
    assert (bounces >= 1).sum() > 20


def test_no_multipath_when_bounces_are_off():
    env = room(box(["rough", "rough", "specular", "rough"]))
    sonar = Sonar(env, params=SimulatorParams(max_bounces=0))
    _, _, bounces = sonar.ping(pings(1.8, 2.2, np.pi / 2 + 0.7, 500),
                               np.random.default_rng(6), return_source=True)
    assert sonar.n_virtual == 0 and (bounces <= 0).all()


def test_free_wall_end_echoes_as_an_edge():
    env = room([wall("w", (1.0, 0.0), (1.0, 2.0), "specular")], starts=[(2.0, 3.0, 0.0)])
    sonar = Sonar(env)
    # beam at the free end (1, 2) from (2, 3): 45 degrees off the wall's normal
    r, src, _ = sonar.ping(pings(2.0, 3.0, np.radians(-135), 2000), np.random.default_rng(7),
                           return_source=True)
    d = np.hypot(1.0, 1.0)
    assert np.isfinite(r).mean() > 0.9
    assert abs(np.nanmedian(r) - d) < 0.03


def test_cylinder_echo_comes_from_its_facing_surface():
    env = room(box(["rough"] * 4, 4.0, 4.0) + [
        {"id": "can", "kind": "cylinder", "center": [2.0, 2.0], "radius": 0.05}])
    sonar = Sonar(env)
    r = sonar.ping(pings(2.0, 1.0, np.pi / 2, 2000), np.random.default_rng(8))
    assert abs(np.nanmedian(r) - 0.95) < 0.02  # |c - s| - radius, not the centre
    # off axis by 25 degrees the can is not seen (the beam's power has fallen away)
    r2, src, _ = sonar.ping(pings(2.0, 1.0, np.pi / 2 + np.radians(25), 2000),
                            np.random.default_rng(8), return_source=True)
    assert np.nanmedian(r2) > 1.5


def test_occlusion_a_wall_hides_what_is_behind_it():
    env = room(box(["rough"] * 4, 4.0, 4.0) + [wall("screen", (1.5, 2.0), (2.5, 2.0), "rough")])
    sonar = Sonar(env)
    r = sonar.ping(pings(2.0, 1.0, np.pi / 2, 500), np.random.default_rng(9))
    assert abs(np.nanmedian(r) - 1.0) < 0.02


def test_same_generator_seed_gives_identical_readings():
    sonar = Sonar(load_environment("columns"))
    s = np.column_stack([np.linspace(0.5, 3.5, 200), np.linspace(0.5, 2.8, 200),
                         np.linspace(-3, 3, 200)])
    a = sonar.ping(s, np.random.default_rng(11))
    b = sonar.ping(s, np.random.default_rng(11))
    assert np.array_equal(a, b, equal_nan=True)


def test_unknown_surfaces_are_refused():
    env = room([wall("w", (0, 0), (1, 0), "unknown")])
    with pytest.raises(ValueError, match="unknown"):
        Sonar(env)
