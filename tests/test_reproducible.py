"""The same inputs and seeds give the committed outputs byte for byte, on this CPU and on
other CPU code paths, and floating-point noise in a fitted model does not reach a result.

Another machine is emulated by switching the code paths that differ between CPUs:
OpenBLAS's kernel family (``OPENBLAS_CORETYPE``), numpy's SIMD loops
(``NPY_DISABLE_CPU_FEATURES``) and numba's code generation (``NUMBA_CPU_NAME``).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from thesis_lib import paths

THESIS = [sys.executable, "-m", "thesis_lib"]


def _numpy_features() -> set[str]:
    from numpy._core._multiarray_umath import __cpu_features__

    return {k for k, v in __cpu_features__.items() if v}


def _env(other_cpu: bool) -> dict:
    env = {**os.environ, "SOURCE_DATE_EPOCH": "0", "PYTHONHASHSEED": "0",
           "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    if other_cpu:
        env["OPENBLAS_CORETYPE"] = "Prescott"  # OpenBLAS's oldest x86-64 kernels
        # numpy's AVX-512 and AVX2 loops off where this CPU has them (a CPU without them)
        have = _numpy_features()
        groups = [f for f in ("X86_V4", "X86_V3") if f in have]  # numpy >= 2.4's targets
        off = groups or [f for f in ("AVX512_SKX", "AVX512F", "AVX2", "FMA3") if f in have]
        if off:
            env["NPY_DISABLE_CPU_FEATURES"] = " ".join(off)
    return env


def _thesis(*args, other_cpu: bool = False) -> subprocess.CompletedProcess:
    res = subprocess.run([*THESIS, *map(str, args), "--quiet"], cwd=paths.ROOT,
                         env=_env(other_cpu), capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    return res


@pytest.mark.slow
@pytest.mark.parametrize("other_cpu", [False, True], ids=["this-cpu", "other-cpu"])
def test_a_run_and_its_localisation_equal_the_committed_files(tmp_path, other_cpu):
    run, loc = tmp_path / "run.jsonl", tmp_path / "loc.jsonl"
    _thesis("simulate", "run", "--env", "walls", "--start", 0, "--steps", 100, "--seed", 0,
            "--out", run, other_cpu=other_cpu)
    assert run.read_bytes() == (paths.RUNS / "walls" / "run-00.jsonl").read_bytes()
    _thesis("localise", run, "--out", loc, other_cpu=other_cpu)
    assert loc.read_bytes() == (paths.LOCALISED / "walls" / "run-00.jsonl").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("other_cpu", [False, True], ids=["this-cpu", "other-cpu"])
def test_the_fitted_sensor_model_equals_the_committed_file(tmp_path, other_cpu):
    """The 8.3-8.4 fits (statsmodels IRLS, BLAS) give the committed model on any CPU:
    before the fits were rounded, OpenBLAS's Haswell and Prescott kernels gave two
    different files, and neither equalled the committed one."""
    out = tmp_path / "sensor_model.json"
    _thesis("fit-sensor", paths.RAW / "calibration-physical", "--out", out, other_cpu=other_cpu)
    assert out.read_bytes() == paths.SENSOR_MODEL.read_bytes()


def test_the_real_import_equals_the_committed_files(tmp_path):
    _thesis("import", "imperial-nxt", paths.IMPERIAL_NXT, "--out", tmp_path)
    for name in ("imperial-nxt.json", "scans-360.jsonl"):
        assert (tmp_path / name).read_bytes() == (paths.REAL / "imperial-nxt" / name).read_bytes()


def _ulp_perturbed(model: dict) -> dict:
    """Every fitted value one ulp away, as a fit on another CPU could give it."""
    out = json.loads(json.dumps(model))
    for k, group in enumerate(("rough", "specular", "edge")):
        for j, key in enumerate(sorted(out[group])):
            v = out[group][key]
            out[group][key] = float(np.nextafter(v, np.inf if (j + k) % 2 else -np.inf))
    return out


@pytest.mark.slow
def test_one_ulp_in_the_fitted_model_changes_no_map_and_no_quality(tmp_path):
    """Maps are discontinuous in the model (a feature kept or dropped); the rounding of
    :mod:`thesis_lib.precision` must leave them, and their quality, exactly as they were."""
    committed = json.loads(paths.SENSOR_MODEL.read_text())
    noisy = tmp_path / "noisy.json"
    noisy.write_text(json.dumps(_ulp_perturbed(committed)))  # full precision, no rounding
    assert noisy.read_text() != json.dumps(committed)
    cases = [("walls", "run-00", 10), ("walls", "run-03", 40), ("columns", "run-01", 20),
             ("empty", "run-02", 5)]
    for room, run, scans in cases:
        trace = paths.LOCALISED / room / f"{run}.jsonl"
        maps = []
        for model in (paths.SENSOR_MODEL, noisy):
            out = tmp_path / f"{room}-{run}-{model.stem}.json"
            _thesis("map", "bayes", trace, "--scans", scans, "--model", model, "--out", out)
            q = subprocess.run([*THESIS, "quality", out, "--env", room, "--json"],
                               cwd=paths.ROOT, env=_env(False), capture_output=True, text=True)
            assert q.returncode == 0, q.stderr
            maps.append((out.read_bytes(), q.stdout))
        assert maps[0] == maps[1], (room, run, scans)


def test_precision_module_rounds_in_decimal():
    from thesis_lib.precision import significant

    assert significant(0.012646661385491599) == significant(0.012646661385491583) == 0.0126467
    assert significant(20.894199312371523) == significant(20.89419931237153) == 20.8942
    assert significant(float(np.nextafter(15.508, 0))) == 15.508
    assert Path(paths.SENSOR_MODEL).is_file()


@pytest.mark.slow
def test_a_bayes_map_is_the_same_with_another_cpus_vector_loops(tmp_path):
    """numpy's AVX2/AVX-512 trigonometry differs from its baseline loops in the last bit;
    the mapper once returned a wall along x = const (on x = 0 of the model world's empty
    run-01) with its ends swapped there, so its free-space cells (and the figure 9.13 row)
    changed. Found features are rounded and a wall's ends ordered
    (``bayes.canonical_ends``), so the map file is byte-identical. The case: a map with
    such a wall (x = 4.6 after 4 scans of the physical world's empty run-04)."""
    trace = paths.LOCALISED / "empty" / "run-04.jsonl"
    maps = []
    for other_cpu in (False, True):
        out = tmp_path / f"map-{other_cpu}.json"
        _thesis("map", "bayes", trace, "--scans", 4, "--model", paths.SENSOR_MODEL,
                "--out", out, other_cpu=other_cpu)
        maps.append(json.loads(out.read_text()))
    walls = [f for f in maps[0]["features"] if f["kind"] == "wall"]
    assert any(f["a"][0] == f["b"][0] for f in walls)  # a wall whose ends' order could flip
    assert all(tuple(f["a"]) <= tuple(f["b"]) for f in walls)
    assert maps[0] == maps[1]


def test_canonical_ends_order_a_wall_whichever_way_it_was_found():
    from thesis_lib.mapping.bayes import canonical_ends

    a, b = np.array([0.0, 1.11112]), np.array([-0.0, 0.9606800000001])
    for p, q in ((a, b), (b, a)):
        lo, hi = canonical_ends(p, q)
        assert lo.tolist() == [0.0, 0.96068] and hi.tolist() == [0.0, 1.11112]
        assert str(lo[0]) == "0.0"  # no signed zero reaches the file


def test_a_found_walls_score_does_not_hang_on_the_last_digits_of_its_ends():
    """The wall search ends a wall exactly on the beam edge of the reading bounding it. The
    map score must not flip that reading between "sees the wall" and "does not" when the ends
    move by less than the 1 micrometre they are rounded to (it did: 0.2-0.95 in P(X >= r)
    of one reading, 8 nats of map score, and another CPU's maps)."""
    from thesis_lib import trace
    from thesis_lib.mapping import bayes
    from thesis_lib.mapping.mapfile import wall
    from thesis_lib.sonar.model import load_model

    scans = trace.read_trace(paths.LOCALISED / "empty" / "run-00.jsonl").scans[:1]
    result = bayes.build(scans, model=load_model(paths.SENSOR_MODEL))
    walls = [f for f in result.candidates if f["kind"] == "wall"]
    assert len(walls) >= 2
    worst = 0.0
    for f in walls:
        a, b = np.array(f["a"]), np.array(f["b"])
        u = (b - a) / np.hypot(*(b - a))
        base = bayes.feature_bin_probabilities(result.readings, [wall(a, b, f["surface"])])
        for da, db in ((4e-7, -4e-7), (-4e-7, 4e-7)):  # both ends in, then both out
            moved = wall(a + da * u, b + db * u, f["surface"])
            got = bayes.feature_bin_probabilities(result.readings, [moved])
            pairs = zip(got, base, strict=True)
            worst = max(worst, *(float(np.abs(g - h).max()) for g, h in pairs))
    assert worst < 1e-3
