"""Fitting chapter 8's models to a calibration directory (thesis_lib.sonar.fit) and
``thesis fit-sensor``: the fit recovers the sensor that made the data, whichever it is."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from scipy.special import expit

from thesis_lib import trace
from thesis_lib.errors import InputError
from thesis_lib.sonar import fit as F
from thesis_lib.sonar.calibration import CalibrationDesign, simulate_calibration
from thesis_lib.sonar.model import THESIS_MODEL, load_model, log_power

DESIGN = CalibrationDesign(scans=10)  # 10 scans per position instead of 50: wider intervals
# A quite different sensor (8.5.2: Leonard and Durrant-Whyte's ka = 17.2).
OTHER = THESIS_MODEL.with_values(
    specular={"ka": 17.2, "alpha": 12.0, "beta": 2.5, "eta": -0.02, "zeta": 0.0015,
              "sigma": 0.02},
    rough={"phi": float(np.radians(5.0)), "dr0": 0.008, "dtheta_r": 0.03},
    edge={"alpha": 18.0, "beta": 3.0, "eta": 0.005, "zeta": 0.0008, "sigma": 0.01})


@pytest.fixture(scope="module")
def thesis_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal") / "thesis"
    simulate_calibration(out, np.random.default_rng(8), seed=8, design=DESIGN)
    return out


def _misses(result, truth):
    out = []
    for key, iv in result.intervals().items():
        group, name = key.split(".")
        true = getattr(getattr(truth, group), name)
        if not iv.contains(true):
            out.append(f"{key}: {true} not in [{iv.low}, {iv.high}] (fit {iv.value})")
    return out


FITTED = {"rough.phi", "rough.dr0", "rough.dtheta_r", "specular.ka", "specular.alpha",
          "specular.beta", "specular.eta", "specular.zeta", "specular.sigma", "edge.alpha",
          "edge.beta", "edge.eta", "edge.zeta", "edge.sigma"}


@pytest.mark.slow
def test_recovers_the_thesis_values_within_their_intervals(thesis_dir):
    result = F.fit_sensor(thesis_dir)
    assert set(result.model.ci95) == FITTED  # an interval for every fitted value
    assert _misses(result, THESIS_MODEL) == []
    fit = result.model.fit
    assert fit["specular_outlier_angle_deg"] == pytest.approx(14.4)  # derived, not given
    assert fit["rough_p_band"] > 0.98  # p = 1 for rough walls (8.3.2)
    assert fit["readings"] > 0 and "edge.wavelength" in fit["not_fitted"]
    assert result.warnings == []


@pytest.mark.slow
def test_recovers_a_quite_different_sensor(tmp_path):
    out = tmp_path / "other"
    simulate_calibration(out, np.random.default_rng(8), seed=8, model=OTHER, design=DESIGN)
    result = F.fit_sensor(out)
    assert _misses(result, OTHER) == []
    # and the thesis's values are not what came out
    iv = result.intervals()
    assert not iv["specular.ka"].contains(15.5)
    assert not iv["specular.sigma"].contains(THESIS_MODEL.specular.sigma)
    assert not iv["rough.phi"].contains(THESIS_MODEL.rough.phi)
    # the outlier bin follows the fitted ka's first null: arcsin(3.83 / 17.2) = 12.9 deg
    assert result.model.fit["specular_outlier_angle_deg"] == pytest.approx(12.6)


def test_ka_from_model_drawn_probabilities():
    # readings drawn straight from equation 8.2 with ka = 16.3: the profile likelihood
    # interval holds it; the thesis's 15.5 is far outside
    rng = np.random.default_rng(1)
    theta = np.radians(np.arange(0, 50, 1.8))
    n = np.full(len(theta), 400.0)
    lp = log_power(theta, 16.3, THESIS_MODEL.power_floor)
    succ = rng.binomial(400, expit(13.0 + 2.6 * lp)).astype(float)
    ka, grid, prof = F.choose_ka(theta, succ, n, floor=THESIS_MODEL.power_floor)
    assert ka.contains(16.3) and not ka.contains(15.5)
    assert ka.high - ka.low < 0.5
    assert np.nanargmax(prof) == pytest.approx(np.argmin(np.abs(grid - ka.value)), abs=2)


def test_residual_sd_is_corrected_for_the_1cm_bins():
    rng = np.random.default_rng(2)
    x = rng.uniform(-7, 0, 20000)
    r = np.round((-0.04 + 0.001 * x * x + 0.0073 * rng.standard_normal(len(x))) * 100) / 100
    eta, zeta, sigma = F.fit_overestimate(x, r, 0.01)
    assert eta.contains(-0.04) and zeta.contains(0.001) and sigma.contains(0.0073)
    # the raw residual s.d. is inflated by the binning (Sheppard) beyond the interval
    raw = np.std(r - (eta.value + zeta.value * x * x))
    assert raw > sigma.high


def test_first_null_and_direct_returns():
    assert np.degrees(F.first_null(15.5)) == pytest.approx(14.3, abs=0.05)
    d = np.array([1.0, 1.0, 1.0, 1.0])
    r = np.array([1.10, 0.90, 1.11, np.nan])
    assert list(F.direct_returns(r, d, F.FitParams().direct_window)) == [True, True, False, False]


def test_perfect_separation_is_an_error():
    x = np.array([-8.0, -7.0, -6.0, -5.0, -4.0, -3.0])
    succ = np.array([0, 0, 0, 50, 50, 50])
    with pytest.raises(InputError, match="separation"):
        F._glm(x, succ, 50 - succ, "cal")


def test_bad_directories(tmp_path):
    with pytest.raises(InputError, match="no such folder"):
        F.fit_sensor(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no traces"):
        F.fit_sensor(empty)


def _copy(src, dst, keep):
    dst.mkdir()
    for p in src.iterdir():
        if keep(p.name):
            shutil.copy(p, dst / p.name)
    return dst


def test_trace_naming_an_absent_environment_or_lacking_true_pose(thesis_dir, tmp_path):
    d = _copy(thesis_dir, tmp_path / "noenv", lambda n: n.endswith(".jsonl"))
    (d / "x.json").write_text((thesis_dir / "calibration-edge-rule-040.json").read_text())
    with pytest.raises(InputError) as exc:
        F.load_calibration(d)
    assert exc.value.field == "environment"
    d2 = _copy(thesis_dir, tmp_path / "nopose", lambda n: n.startswith("calibration-walls")
               or n == "walls-p00.jsonl")
    recs = [rec for _, rec in trace.iter_records(d2 / "walls-p00.jsonl")]
    recs[1]["true_pose"] = None
    (d2 / "walls-p00.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    with pytest.raises(InputError) as exc:
        F.load_calibration(d2)
    assert exc.value.field == "true_pose" and exc.value.line == 2


def test_missing_reflector_type_is_an_error_unless_partial(thesis_dir, tmp_path):
    d = _copy(thesis_dir, tmp_path / "edges", lambda n: "edge" in n)
    with pytest.raises(InputError, match="rough-wall"):
        F.fit_sensor(d)
    # too little data is an error too, never a nonsense fit
    one = F.readings_table(F.load_calibration(_copy(
        thesis_dir, tmp_path / "one", lambda n: n.startswith(("calibration-walls", "walls-p00")))))
    with pytest.raises(InputError, match="too few direct returns from specular"):
        F.fit_specular(one[one["kind"] == "specular"], THESIS_MODEL.resolution,
                       F.FitParams(min_readings=10, min_direct=5000),
                       floor=THESIS_MODEL.power_floor)
    with pytest.raises(InputError, match="too few rough-wall readings"):
        F.fit_rough(one[one["kind"] == "rough"], THESIS_MODEL.resolution,
                    F.FitParams(min_readings=5000), max_range=THESIS_MODEL.max_range)
    result = F.fit_sensor(d, partial=True)
    fit = result.model.fit
    assert set(fit["not_fitted"]) >= {"rough", "specular"}
    assert result.model.rough == THESIS_MODEL.rounded().rough  # kept (at file precision)
    assert {k for k in result.model.ci95} == {f"edge.{k}" for k in
                                              ("alpha", "beta", "eta", "zeta", "sigma")}
    assert any("not fitted" in w for w in result.warnings)


@pytest.mark.slow
def test_cli_fit_sensor(thesis_dir, tmp_path, run_cli):
    out = tmp_path / "model.json"
    code, stdout, stderr = run_cli(["fit-sensor", thesis_dir, "--out", out, "--json"])
    assert code == 0, stderr
    printed = json.loads(stdout)  # exactly one JSON object
    model = load_model(out)
    assert printed["specular"]["ka"] == pytest.approx(model.ka)
    assert set(printed["ci95"]) == FITTED
    assert model.fit["readings"] == printed["readings"]
    code, stdout, stderr = run_cli(["fit-sensor", tmp_path / "nothing", "--out", out])
    assert code == 2 and stdout == ""
    assert len(stderr.strip().splitlines()) == 1 and "nothing" in stderr


def test_model_file_sensor_fields_are_optional_and_round_trip(tmp_path):
    from dataclasses import replace

    # the Polaroid's defaults write no `sensor` object: every existing file stays as it was
    THESIS_MODEL.save(tmp_path / "thesis.json")
    assert "sensor" not in json.loads((tmp_path / "thesis.json").read_text())
    assert load_model(tmp_path / "thesis.json") == THESIS_MODEL.rounded()
    wide = replace(THESIS_MODEL, max_range=2.67, endpoint_half_width=0.5)
    wide.save(tmp_path / "wide.json")
    obj = json.loads((tmp_path / "wide.json").read_text())
    assert obj["sensor"] == {"max_range": 2.67, "endpoint_half_width": 0.5}
    back = load_model(tmp_path / "wide.json")
    assert (back.max_range, back.endpoint_half_width, back.resolution) == (2.67, 0.5, 0.01)
    obj["sensor"]["max_range"] = "far"
    (tmp_path / "bad.json").write_text(json.dumps(obj))
    with pytest.raises(InputError, match=r"sensor\.max_range"):
        load_model(tmp_path / "bad.json")
