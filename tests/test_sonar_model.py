"""Chapter 8's models (thesis_lib.sonar.model) at values the thesis states or that follow
by hand from section 8.5.1."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import optimize

from thesis_lib.sonar.model import (
    THESIS_MODEL,
    bin_probabilities,
    load_model,
    log_power,
    piston_power,
    reading_bins,
    return_angle,
    rough_wall,
    sharp_edge,
    specular_wall,
)


def test_piston_first_null_at_14_3_degrees_for_ka_15_5():
    # errata: "first null at 14.3 degrees for ka = 15.5"
    null = optimize.minimize_scalar(lambda t: piston_power(t, 15.5),
                                    bounds=(np.radians(10), np.radians(18)), method="bounded",
                                    options={"xatol": 1e-10}).x
    assert round(float(np.degrees(null)), 1) == 14.3
    assert piston_power(null, 15.5) < 1e-12
    assert float(piston_power(0.0, 15.5)) == pytest.approx(1.0)


def test_power_at_the_outlier_angle_matches_the_thesis():
    # 8.3.3: P(14.4 deg) = 2e-5, "log P = -10.7" (natural log, errata)
    assert float(piston_power(np.radians(14.4), 15.5)) == pytest.approx(2e-5, rel=0.2)
    lp = float(log_power(np.radians(14.4), 15.5, THESIS_MODEL.power_floor))
    assert lp == pytest.approx(-10.7, abs=0.05)


def test_power_is_symmetric_and_floored():
    t = np.radians([3.0, 10.0, 25.0])
    assert_allclose(piston_power(t, 15.5), piston_power(-t, 15.5))
    assert np.all(np.isfinite(log_power(np.arcsin(3.8317059702 / 15.5), 15.5,
                                          THESIS_MODEL.power_floor)))


def test_return_angle_dead_zone_equation_8_1():
    phi = np.radians(3.4)
    tb = np.radians([-20.0, -3.4, -1.0, 0.0, 2.0, 3.4, 20.0])
    assert_allclose(np.degrees(return_angle(tb, phi)), [-16.6, -0.0, 0, 0, 0, 0.0, 16.6],
                    atol=1e-9)


def test_rough_wall_by_hand():
    # d = 1 m, theta_b = 20 deg: theta_r = 16.6 deg (8.5.1)
    p, mu, sigma = rough_wall(1.0, np.radians(20.0))
    tr = np.radians(16.6)
    assert float(p) == 1.0
    assert float(mu) == pytest.approx(1 / np.cos(tr))
    assert float(sigma) == pytest.approx(0.005 + 0.02 * np.sin(tr) / np.cos(tr) ** 2)
    # symmetric in theta_b (the |sin| of the errata)
    assert_allclose(rough_wall(1.0, -np.radians(20.0)), (p, mu, sigma))


def test_specular_wall_by_hand():
    # normal incidence: log P = 0, so p = logistic(14.38), mu = d + eta_s (equation 8.2)
    p, mu, sigma = specular_wall(1.2, 0.0)
    assert float(p) == pytest.approx(1 / (1 + np.exp(-14.38)))
    assert float(mu) == pytest.approx(1.2 - 0.0422)
    assert float(sigma) == pytest.approx(0.0126)
    # 10 degrees: by hand from the piston
    x = 15.5 * np.sin(np.radians(10.0))
    from scipy.special import j1

    lp = np.log((2 * j1(x) / x) ** 2)
    p, mu, _ = specular_wall(0.8, np.radians(10.0))
    assert float(p) == pytest.approx(1 / (1 + np.exp(-14.38 - 2.83 * lp)))
    assert float(mu) == pytest.approx(0.8 - 0.0422 + 0.0010 * lp ** 2)


def test_sharp_edge_on_received_power_by_hand():
    # equation 8.3 on P(theta, d) = (lambda / d) P(theta), for p and mu (errata)
    lp = np.log(0.00695 / 1.0)
    p, mu, sigma = sharp_edge(1.0, 0.0)
    assert float(p) == pytest.approx(1 / (1 + np.exp(-21.24 - 3.33 * lp)))
    assert float(mu) == pytest.approx(1.0 + 0.00023 + 0.00056 * lp ** 2)
    assert float(sigma) == pytest.approx(0.0073)
    # farther edges are weaker
    assert float(sharp_edge(2.4, 0.0)[0]) < float(p)


@pytest.mark.parametrize(("p", "mu", "sigma"), [(1.0, 1.0, 0.005), (0.6, 0.4, 0.0126),
                                                (0.3, 2.52, 0.02), (0.9, 0.004, 0.01),
                                                (0.0, 1.0, 0.01)])
def test_bin_probabilities_with_no_return_sum_to_one(p, mu, sigma):
    r = reading_bins()
    eq, ge, gt = bin_probabilities(r, p, mu, sigma)
    no_echo, _, _ = bin_probabilities(np.nan, p, mu, sigma)
    assert float(eq.sum() + no_echo) == pytest.approx(1.0, abs=1e-9)
    assert np.all(eq >= 0)
    assert_allclose(ge - gt, eq)
    # no return is at least the probability of no direct echo
    assert float(no_echo) >= 1 - p - 1e-12


def test_model_file_round_trip(tmp_path):
    m = THESIS_MODEL.with_values(specular={"ka": 17.2})
    path = tmp_path / "m.json"
    m.save(path)
    back = load_model(path)
    assert back == m.rounded()  # the file holds FIT_DIGITS significant digits
    assert back.ka == 17.2
    assert back.rough.phi == 0.0593412  # radians(3.4), at 6 significant digits
    assert load_model(path) == back  # and reading it again changes nothing


def test_one_ulp_of_noise_in_a_model_file_is_cut_off(tmp_path):
    """A fit repeated on another CPU differs in the last bits; the model every reader
    gets must not (thesis_lib.precision)."""
    m = THESIS_MODEL.with_values(specular={"sigma": 0.012646661385491599},
                                 edge={"alpha": 20.894199312371523}).rounded()
    noisy = m.with_values(specular={"sigma": float(np.nextafter(m.specular.sigma, 1.0)),
                                    "ka": float(np.nextafter(m.ka, 0.0))},
                          edge={"alpha": float(np.nextafter(m.edge.alpha, 99.0))})
    assert noisy != m
    from thesis_lib.jsonio import load_json, write_json
    from thesis_lib.sonar.model import model_from_json

    write_json(tmp_path / "noisy.json", noisy.to_json())
    assert load_model(tmp_path / "noisy.json") == m
    assert model_from_json(noisy.to_json()) == m
    m.save(tmp_path / "a.json")
    noisy.save(tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert load_json(tmp_path / "a.json")["specular"]["sigma"] == 0.0126467
