"""The chapter 9 mapper's kernels compiled ahead of time (``mapping.bayes.compiled``, issue 21).

``make test`` runs ``make setup`` first, which builds the ahead-of-time module; these tests
check that it is there and current, that it computes what numba's JIT computes bit for bit
(whole maps, written files compared byte for byte), that a command-line map then loads
neither numba nor SciPy, and that an out-of-date module or an argument of another type
falls back to the JIT instead of being used.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.special import gammaln

from thesis_lib import paths
from thesis_lib.mapping.bayes import compiled

TRACE = paths.ROOT / "data/derived/localised/walls/run-00.jsonl"
RAW = paths.ROOT / "data/raw/runs/columns/run-03.jsonl"
THESIS = [sys.executable, "-m", "thesis_lib"]


def _run(args, mode, **kw):
    env = {**os.environ, compiled.ENV: mode, "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1", "SOURCE_DATE_EPOCH": "0"}
    return subprocess.run(args, cwd=paths.ROOT, env=env, capture_output=True, text=True,
                          timeout=600, **kw)


def test_the_ahead_of_time_module_is_built_and_current():
    res = _run([sys.executable, "-c", "from thesis_lib.mapping.bayes import compiled; "
                "print(compiled.AOT is not None)"], "auto")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "True", (
        f"no current ahead-of-time kernels ({res.stderr.strip()}): make setup builds them")


@pytest.mark.parametrize("extra", [[], ["--localise"]], ids=["map", "localise"])
def test_a_map_is_the_same_byte_for_byte_ahead_of_time_and_under_the_jit(tmp_path, extra):
    trace = RAW if extra else TRACE
    scans = "20" if extra else "40"
    out = {}
    for mode in ("aot", "jit"):
        path = tmp_path / f"{mode}.json"
        res = _run([*THESIS, "map", "bayes", str(trace), "--scans", scans, *extra,
                    "--out", str(path), "--quiet"], mode)
        assert res.returncode == 0, res.stderr
        out[mode] = path.read_bytes()
    assert out["aot"] == out["jit"]
    assert len(json.loads(out["aot"])["features"]) > 5  # a map, not an empty file


def test_a_command_line_map_loads_neither_numba_nor_scipy(tmp_path):
    code = ("import sys; from thesis_lib.cli import main; "
            f"rc = main(['map', 'bayes', {str(TRACE)!r}, '--scans', '40', '--out', "
            f"{str(tmp_path / 'm.json')!r}, '--quiet']); "
            "print(rc, sorted(m for m in ('numba', 'scipy', 'scipy.special', 'llvmlite') "
            "if m in sys.modules))")
    for _ in range(2):  # the first may compute (and keep) the edge reach table with SciPy
        res = _run([sys.executable, "-c", code], "auto")
        assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "0 []"


def test_an_out_of_date_or_missing_module_is_not_used(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(compiled, "CACHE", tmp_path)
    assert compiled._load_aot("auto") is None  # nothing built here
    with pytest.raises(RuntimeError, match="no ahead-of-time kernels"):
        compiled._load_aot("aot")
    compiled.module_path().write_bytes(b"not a module")
    (tmp_path / compiled.LOG_FACTORIAL).write_bytes(b"")
    built = {**compiled.stamp(), "sources": "0" * 64}  # built from other sources
    (tmp_path / (compiled.MODULE + ".json")).write_text(
        json.dumps({"built_from": built, "signatures": {}}))
    assert compiled._load_aot("auto") is None  # not loaded: its stamp is not current
    assert "built from other sources" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="built from other sources"):
        compiled._load_aot("aot")
    # a current stamp beside a file that is no module (a truncated or foreign build)
    (tmp_path / (compiled.MODULE + ".json")).write_text(
        json.dumps({"built_from": compiled.stamp(), "signatures": {}}))
    assert compiled._load_aot("auto") is None
    assert "could not be loaded" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="could not be loaded"):
        compiled._load_aot("aot")


def test_a_bad_mode_is_one_clear_error():
    res = _run([*THESIS, "map", "bayes", str(TRACE), "--out", "/dev/null"], "fast")
    assert res.returncode != 0
    assert "THESIS_KERNELS='fast'" in res.stderr and "auto, aot, jit" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.skipif(compiled.AOT is None, reason="no ahead-of-time module in this process")
def test_arguments_of_another_type_run_under_the_jit():
    from thesis_lib.mapping.bayes import search_kernels as sk

    rng = np.random.default_rng(0)
    rd = rng.uniform(0.5, 2.0, size=(30, 11))
    c = np.ascontiguousarray(rng.uniform(0.1, 1.0, size=sk.N_CONST))
    thetas = np.linspace(0.0, np.pi, 7)
    kernel = sk.wall_grid
    assert kernel.accepts((rd, c, thetas, 5, 0.1, False))
    want = kernel(rd, c, thetas, 5, 0.1, False)
    assert kernel.dispatcher is None  # that call ran the ahead-of-time function
    wide = np.zeros((30, 22))
    wide[:, ::2] = rd
    strided = wide[:, ::2]  # the same values, not C-contiguous
    assert not kernel.accepts((strided, c, thetas, 5, 0.1, False))
    np.testing.assert_array_equal(kernel(strided, c, thetas, 5, 0.1, False), want)
    assert kernel.dispatcher is not None  # ... and this one the JIT
    assert not kernel.accepts((rd.astype(np.float32), c, thetas, 5, 0.1, False))
    assert not kernel.accepts((rd, c, thetas, 5.0, 0.1, False))  # a float for an int64


@pytest.mark.skipif(compiled.AOT is None, reason="no ahead-of-time module: no table in use")
def test_log_factorial_is_scipys_gammaln_bit_for_bit():
    assert compiled._log_factorial_table() is not None
    n = np.arange(compiled.LOG_FACTORIAL_SIZE + 100)  # the table's range, and beyond it
    assert np.array_equal(compiled.log_factorial(n), gammaln(n + 1))
    for k in (0, 1, 7, 100, compiled.LOG_FACTORIAL_SIZE + 3):
        got = compiled.log_factorial(k)
        assert float(got) == float(gammaln(k + 1)) and np.ndim(got) == 0
    for x in (2.5, np.array([0.5, 3.0])):  # not an integer: SciPy's value, not an index
        np.testing.assert_array_equal(compiled.log_factorial(x), gammaln(np.asarray(x) + 1))


def test_a_cached_table_is_computed_once_and_kept_exactly(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "CACHE", tmp_path)
    monkeypatch.setattr(compiled, "AOT", object())  # as if the module were in use
    calls = []

    def compute():
        calls.append(1)
        return np.array([0.1, 1 / 3, np.pi])

    first = compiled.cached_table("test", "key-a", compute)
    again = compiled.cached_table("test", "key-a", compute)
    other = compiled.cached_table("test", "key-b", compute)
    assert len(calls) == 2  # key-a once, key-b once
    assert np.array_equal(first, again) and np.array_equal(first, other)
    assert len(list((tmp_path / compiled.TABLES).glob("test-*.npy"))) == 2
    monkeypatch.setattr(compiled, "AOT", None)  # under the JIT nothing is kept
    compiled.cached_table("test", "key-c", compute)
    assert len(calls) == 3 and len(list((tmp_path / compiled.TABLES).iterdir())) == 2
