"""Chapter 8's claims (thesis_lib.experiments.ch8): the model world's say that they recover
their simulator's inputs, and the physical world's test chapter 8's models against acoustics
(issue 18). Each verdict must turn when the property it names is broken."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from scipy.special import expit

from thesis_lib.errors import InputError
from thesis_lib.experiments import ch8
from thesis_lib.sonar import fit as F
from thesis_lib.sonar.model import THESIS_MODEL, log_power


@pytest.fixture(scope="module")
def sessions(tiny_calibrations):
    return {k: ch8.load_session(v) for k, v in tiny_calibrations.items()}


def test_model_world_claims_say_they_recover_the_simulators_inputs(sessions):
    m = sessions["model"]
    assert m.world == "model" and m.physics is None and m.simulated
    claims = {c.id: c for c in ch8.fitted_claims(m)}
    assert claims["ch8.first-null"].notes == ""  # arithmetic of the piston, no data
    for cid, c in claims.items():
        if cid != "ch8.first-null":
            assert c.notes == ch8.MODEL_WORLD_NOTE, cid
    # the same claims on the physical world's calibration carry no such note
    assert all(c.notes == "" for c in ch8.fitted_claims(sessions["physical"]))


def test_physical_ka_is_the_transducers_and_scales_with_the_radius(sessions):
    large, small = sessions["physical"], sessions["physical_r15"]
    assert large.world == "physical" and large.physics.radius == pytest.approx(0.0192)
    assert small.physics.radius == pytest.approx(0.015)
    got = {c.id: c for c in ch8.physics_claims(large, small)}
    assert got["ch8.physics-ka"].verdict == "holds"
    assert got["ch8.physics-ka-radius"].verdict == "holds"
    # a header claiming another transducer breaks both: the verdicts follow the physics
    wrong = replace(large, physics=replace(large.physics, radius=0.8 * large.physics.radius))
    assert {c.id: c for c in ch8.physics_claims(wrong)}["ch8.physics-ka"].verdict == "fails"
    half = replace(small, physics=replace(small.physics, radius=0.0096))
    got = {c.id: c for c in ch8.physics_claims(large, half)}
    assert got["ch8.physics-ka-radius"].verdict == "fails"


def test_physics_claims_refuse_a_model_world_session(sessions):
    with pytest.raises(InputError, match="physical-world"):
        ch8.physics_claims(sessions["model"])


def _specular_readings(p_of_theta, rng, per_bin=400):
    """Specular-wall readings at 1 m over 0-30 degrees, direct with probability
    ``p_of_theta``, else a long (multipath) reading."""
    theta = np.repeat(np.radians(np.arange(0.0, 30.0, 1.8)), per_bin)  # bin centres
    direct = rng.random(len(theta)) < p_of_theta(theta)
    r = np.where(direct, 1.0, 1.6)
    return pd.DataFrame({"kind": F.SPECULAR, "theta": theta, "d": 1.0, "r": r})


def test_glm_adequacy_accepts_a_logistic_law_and_rejects_another(tmp_path):
    rng = np.random.default_rng(0)
    sp = THESIS_MODEL.specular

    def logistic(t):
        return expit(sp.alpha + sp.beta * log_power(t, THESIS_MODEL.ka,
                                                    THESIS_MODEL.power_floor))

    good = SimpleNamespace(model=THESIS_MODEL, readings=_specular_readings(logistic, rng))
    a = ch8.glm_adequacy(good, F.SPECULAR)
    assert a["p_value"] > 0.05 and a["df"] > 5
    # a return probability that falls linearly with angle is not logistic in log P
    bad = SimpleNamespace(model=THESIS_MODEL, readings=_specular_readings(
        lambda t: np.clip(1.0 - t / np.radians(30.0), 0.02, 0.98), rng))
    b = ch8.glm_adequacy(bad, F.SPECULAR)
    assert b["p_value"] < 1e-3
    assert set(a["groups"].columns) == {"log_power", "observed", "fitted", "n", "pearson"}


def test_example_ping_reads_the_wall_distance(sessions):
    ping = ch8.example_ping(sessions["physical"], np.random.default_rng(0))
    assert abs(ping["range"] - ping["d"]) <= 0.01 + 1e-9
    assert ping["threshold"] > 0 and len(ping["t"]) == len(ping["envelope"])
    # the figure's range axis: the envelope after the gain first crosses the threshold,
    # after the blanking, where c t / 2 is the reading
    n = min(len(ping["t"]), len(ping["gain_ratio"]))
    t = np.asarray(ping["t"][:n])
    amp = np.abs(np.asarray(ping["envelope"][:n])) * np.asarray(ping["gain_ratio"][:n])
    first = t[(t > ping["blanking"]) & (amp >= ping["threshold"])][0]
    assert abs(ping["counter_speed"] * first / 2 - ping["range"]) <= 0.01
    with pytest.raises(InputError):
        ch8.example_ping(sessions["model"], np.random.default_rng(0))


def test_the_headline_claims_test_the_models_against_physics(sessions):
    """The README's chapter 8 rows are claims against the physical world, not a fit that
    recovers its own simulator's inputs (issue 18)."""
    claims = ch8.claims(sessions["model"], sessions["physical"], sessions["physical_r15"])
    heads = [c.id for c in claims if c.headline]
    assert heads == ["ch8.physics-ka", "ch8.physics-specular-p"]
