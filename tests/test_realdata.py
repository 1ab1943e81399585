"""Headings, the 9.7.2 fit and the map comparison on the real NXT scans
(:mod:`thesis_lib.experiments.real`)."""

from dataclasses import replace

import numpy as np
import pytest

from thesis_lib import geometry, paths, world
from thesis_lib.experiments import real as realdata
from thesis_lib.importers import imperial_nxt
from thesis_lib.sonar.model import THESIS_MODEL
from thesis_lib.trace import read_trace

# The estimated headings must agree with those the arena map implies within this
# tolerance (degrees), every scan: half the README's +-20 degree uncertainty. Measured:
# differences 3.0, 1.5, 1.0, 2.5, 9.5 degrees (the common rotation of all five headings
# is the weakly determined direction of a map-free search).
TOLERANCE_DEG = 10.0


@pytest.fixture(scope="module")
def nxt(tmp_path_factory):
    out = tmp_path_factory.mktemp("nxt")
    imperial_nxt.convert(paths.IMPERIAL_NXT, out)
    tr = read_trace(out / imperial_nxt.TRACE_NAME)
    env = world.load_environment(out / imperial_nxt.ENV_FILE)
    est = realdata.estimate_headings(tr.scans)
    return tr, env, est


def test_estimated_headings_agree_with_map_implied(nxt):
    tr, env, est = nxt
    implied = realdata.map_implied_headings(tr.scans, env)
    diff = np.degrees(np.abs(geometry.wrap_angle(est.headings - implied)))
    assert diff.max() <= TOLERANCE_DEG, diff
    # the README: the true headings lie within +-20 degrees of the nominal 0
    assert np.all(np.abs(np.degrees(est.headings)) <= 20.0)


def test_wall_normals_find_a_wall_at_its_normal():
    # a rough wall 0.5 m away with its normal at 30 degrees and a 10 degree dead zone
    b = np.radians(np.arange(360))
    tb = geometry.wrap_angle(b - np.radians(30))
    tr = np.sign(tb) * np.maximum(np.abs(tb) - np.radians(10), 0)
    prof = np.where(np.abs(tr) < np.radians(60), 0.5 / np.cos(tr), np.nan)
    bearings, dists = realdata.wall_normals(np.round(prof, 2))
    assert len(bearings) == 1
    assert np.degrees(bearings[0]) == pytest.approx(30.0, abs=1.0)
    assert dists[0] == pytest.approx(0.5)


def test_arne_subsample_has_twenty_bearings(nxt):
    tr, _, est = nxt
    sub = realdata.placed_scans(tr.scans, est.headings, every=18)
    for s in sub:
        assert len(s.angles) <= 20
        k = np.degrees(s.angles) / 18
        np.testing.assert_allclose(k, np.rint(k), atol=1e-4)
    assert sum(len(s.angles) for s in sub) == 100  # no dropout falls on a multiple of 18


def test_learned_model_fits_its_own_readings(nxt):
    # in sample: the fit's own readings (the held-out claim is tests/test_real_experiment.py)
    tr, env, est = nxt
    df = realdata.correspondence(realdata.placed_scans(tr.scans, est.headings), env)
    assert len(df) > 500 and df["direct"].mean() > 0.8
    learned, summary = realdata.fit_real_model(df)
    polaroid = replace(THESIS_MODEL, max_range=2.67)
    assert learned.max_range == pytest.approx(2.67)
    assert summary["dr0"].low < learned.rough.dr0 < summary["dr0"].high
    assert (realdata.reading_log_likelihood(df, learned)
            > realdata.reading_log_likelihood(df, polaroid))


def test_smoke_compare_maps_leerecce(nxt):
    tr, env, est = nxt
    sub = realdata.placed_scans(tr.scans, est.headings, every=18)
    table, maps = realdata.compare_maps({"arne18": (sub, THESIS_MODEL)}, env,
                                        methods=("leerecce",))
    assert len(table) == 1 and 0.0 <= table.iloc[0]["quality"] <= 1.0
    assert ("leerecce", "arne18") in maps
