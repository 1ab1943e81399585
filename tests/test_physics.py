"""The physical Polaroid world (thesis_lib.sonar.physics, issue 18): behaviour, not code paths.

Each test names a property physics must have and a fit, a range or an echo that shows it.
Small rooms, few pings, seeded Generators.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from thesis_lib.sonar import physics as ph
from thesis_lib.sonar.fit import FitParams, angle_bins, choose_ka, direct_returns
from thesis_lib.sonar.model import THESIS_MODEL
from thesis_lib.world import Edge, Environment, Wall


def _wall_room(surface="specular", y=3.0):
    """One long wall along ``y`` (m), far from everything else."""
    return Environment("one-wall", "test: one wall", [Wall("w", (-20.0, y), (20.0, y), surface)],
                       starts=[(0.0, 0.0, 0.0)])


def _edge_room(d):
    """A single listed edge ``d`` m north of the origin, no walls in reach."""
    return Environment("one-edge", "test: one edge", [Wall("far", (-20.0, 30.0), (20.0, 30.0),
                                                          "rough")],
                       edges=[Edge("e", (0.0, d))], starts=[(0.0, 0.0, 0.0)])


def _fitted_ka(radius, rng, ka_range=(4.0, 26.0)):
    """ka from the return probability of a specular wall against incidence (8.3.3), by
    the fit's own profile likelihood on 1.8-degree bins."""
    params = replace(ph.PHYSICAL, radius=radius)
    step = np.radians(1.8)
    angles = np.arange(0, 34) * step
    groups = []
    for d in (0.8, 1.4, 2.0):
        sonar = ph.PhysicalSonar(_wall_room(y=d), params)
        poses = np.column_stack([np.zeros(len(angles)), np.zeros(len(angles)),
                                 np.pi / 2 - angles])
        poses = np.tile(poses, (12, 1))
        r = sonar.ping(poses, rng)
        th = np.pi / 2 - poses[:, 2]
        groups.append((th, direct_returns(r, d, FitParams().direct_window)))
    th = np.concatenate([g[0] for g in groups])
    ok = np.concatenate([g[1] for g in groups])
    b = angle_bins(th, step)
    bins = np.unique(b)
    gth = np.array([np.abs(th[b == k]).mean() for k in bins])
    n = np.array([(b == k).sum() for k in bins], float)
    s = np.array([ok[b == k].sum() for k in bins], float)
    ka, _, _ = choose_ka(gth, s, n, FitParams(ka_range=ka_range, ka_step=0.1),
                         floor=THESIS_MODEL.power_floor)
    return ka.value, params.ka


def test_halving_the_radius_halves_the_fitted_ka():
    rng = np.random.default_rng(18)
    ka_full, true_full = _fitted_ka(0.0192, rng)
    ka_half, true_half = _fitted_ka(0.0096, rng)
    assert true_half == pytest.approx(true_full / 2)
    assert ka_half / ka_full == pytest.approx(0.5, rel=0.10)
    assert ka_full == pytest.approx(true_full, rel=0.05)  # and it is the transducer's ka


@pytest.mark.parametrize("d", [0.6, 1.0, 1.73, 2.3])
def test_a_wall_at_normal_incidence_reads_its_distance_to_1_cm(d):
    sonar = ph.PhysicalSonar(_wall_room("specular", y=d))
    r = sonar.ping(np.tile([0.0, 0.0, np.pi / 2], (40, 1)), np.random.default_rng(1))
    assert np.all(np.isfinite(r))
    assert np.all(np.abs(r - d) <= 0.01 + 1e-9), (d, np.unique(r))


def test_a_wall_beyond_the_timeout_gives_no_echo():
    sonar = ph.PhysicalSonar(_wall_room("specular", y=2.6))
    r = sonar.ping(np.tile([0.0, 0.0, np.pi / 2], (40, 1)), np.random.default_rng(2))
    assert np.isnan(r).mean() > 0.95


def test_an_edge_echo_is_weaker_than_a_walls_at_the_same_range():
    rng = np.random.default_rng(3)
    peaks = {}
    for name, env in (("wall", _wall_room("specular", y=1.2)), ("edge", _edge_room(1.2))):
        ping = ph.PhysicalSonar(env).one_ping([0.0, 0.0, np.pi / 2], rng)
        peaks[name] = ping["envelope"].max()
        assert ping["range"] == pytest.approx(1.2, abs=0.02)
    # Keller: |D| sqrt(2 / r) relative to a wall, about 0.015 at 1.2 m and 49.4 kHz
    assert peaks["edge"] < 0.05 * peaks["wall"]
    assert peaks["edge"] > 0.002 * peaks["wall"]


def test_an_edge_echo_fades_with_range_where_a_walls_does_not():
    # after the gain, a wall's echo is the same at every range; an edge's falls as r^-1/2
    rng = np.random.default_rng(4)
    near = ph.PhysicalSonar(_edge_room(0.6)).one_ping([0.0, 0.0, np.pi / 2], rng)
    far = ph.PhysicalSonar(_edge_room(2.4)).one_ping([0.0, 0.0, np.pi / 2], rng)
    ratio = far["envelope"].max() / near["envelope"].max()
    assert ratio == pytest.approx(0.5, rel=0.25)


def test_multipath_phantom_appears_behind_the_mirror_at_the_mirrored_range():
    # wall A (specular, y = 1) is lit at 45 degrees: no direct return. Its reflection meets
    # wall B at normal incidence and comes back the same way: a phantom at path length
    # 2.0 m along the beam, behind A.
    A = Wall("A", (-3.0, 1.0), (4.0, 1.0), "specular")
    B = Wall("B", (1.114, 0.286), (1.714, 0.886), "specular")
    env = Environment("phantom", "test: a phantom behind a mirror", [A, B],
                      starts=[(0.0, 0.0, 0.0)])
    pose = np.tile([0.0, 0.0, np.pi / 4], (60, 1))
    r, kind, bounces = ph.PhysicalSonar(env).ping(pose, np.random.default_rng(5),
                                                  return_source=True)
    hit = np.isfinite(r)
    assert hit.mean() > 0.9
    assert np.all(np.abs(r[hit] - 2.0) <= 0.02)
    assert np.all(bounces[hit] == 1)
    phantom = 2.0 * np.array([np.cos(np.pi / 4), np.sin(np.pi / 4)])
    assert phantom[1] > 1.0  # behind wall A
    # without image sources the phantom is gone
    r0 = ph.PhysicalSonar(env, replace(ph.PHYSICAL, max_order=0)).ping(
        pose, np.random.default_rng(5))
    assert not np.any(np.abs(r0 - 2.0) <= 0.02)


def test_the_receiver_reads_weak_echoes_later():
    # the range bias of chapter 8 (eta, zeta) from the ring-up: off axis, the echo is weaker
    # and climbs to the threshold later
    sonar = ph.PhysicalSonar(_wall_room("specular", y=1.5))
    rng = np.random.default_rng(6)
    on = sonar.ping(np.tile([0.0, 0.0, np.pi / 2], (80, 1)), rng)
    # the angle in the main lobe where P is 1.5 thresholds: detected, but barely
    from scipy.optimize import brentq

    p = ph.PHYSICAL
    theta = brentq(lambda t: ph.piston_power(t, p.ka) - 1.5 * p.threshold, 0.05,
                   np.arcsin(3.8317 / p.ka) - 1e-3)
    off = sonar.ping(np.tile([0.0, 0.0, np.pi / 2 - theta], (400, 1)), rng)
    off = off[np.isfinite(off)]
    assert len(off) > 20
    assert np.mean(off) - np.mean(on) > 0.004  # ~tau ln 3 = 0.9 cm at 1.5 thresholds


def test_air_absorption_and_sound_speed_follow_their_sources():
    assert ph.speed_of_sound(20.0) == pytest.approx(343.2, abs=0.05)
    # ISO 9613-1 at 49.4 kHz, 20 deg C: ~0.9 dB/m at 20 %, ~1.6 dB/m at 50 %
    kpa = ph.PHYSICAL.pressure
    assert ph.air_absorption(49.4e3, 20.0, 20.0, kpa) == pytest.approx(0.93, abs=0.05)
    assert ph.air_absorption(49.4e3, 20.0, 50.0, kpa) == pytest.approx(1.64, abs=0.05)


def test_sonar_option_parses_and_rejects():
    p = ph.parse_sonar("radius=0.015,frequency=40000")
    assert p.radius == 0.015 and p.frequency == 40000.0
    assert p.ka == pytest.approx(2 * np.pi * 40000 / ph.speed_of_sound(20.0) * 0.015)
    from thesis_lib.errors import InputError

    with pytest.raises(InputError):
        ph.parse_sonar("radius=-1")
    with pytest.raises(InputError):
        ph.parse_sonar("diameter=0.03")
    # the gain law starts before the timeout (2 x 2.53 m / 343.2 m/s = 14.7 ms)
    with pytest.raises(InputError, match="tvg_start"):
        ph.parse_sonar("tvg_start=0.02")
    assert ph.parse_sonar("tvg_start=0.01").tvg_start == 0.01


def test_pings_are_reproducible_from_the_generator():
    sonar = ph.PhysicalSonar(_wall_room("rough", y=1.0))
    poses = np.column_stack([np.zeros(50), np.zeros(50), np.linspace(0.5, 2.6, 50)])
    a = sonar.ping(poses, np.random.default_rng(7))
    b = sonar.ping(poses, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("d", [0.20, 0.30])
def test_arnes_blank_inhibit_reads_a_wall_nearer_than_the_modules_own_blanking(d):
    """ARNE ranges below the 6500's 0.41 m (its calibration has 40 cm positions, 8.2): a
    wall at 0.2-0.3 m reads its distance; with the module's own 2.38 ms blanking it does
    not (the echo comes during the blanking)."""
    rng = np.random.default_rng(3)
    poses = np.tile([0.0, 0.0, np.pi / 2], (10, 1))
    near = ph.PhysicalSonar(_wall_room("rough", y=d)).ping(poses, rng)
    assert np.all(np.abs(near - d) <= 0.015)
    module = replace(ph.PHYSICAL, blanking=2.38e-3)
    blanked = ph.PhysicalSonar(_wall_room("rough", y=d), module).ping(poses, rng)
    assert not np.any(np.abs(blanked - d) <= 0.015)
