"""Output paths are checked before any work (exit 2), and --quiet means one thing (issue 15)."""

from __future__ import annotations

import pytest

from thesis_lib.cli import main
from thesis_lib.errors import InputError
from thesis_lib.outputs import check_dir, check_file

UNWRITABLE = "/proc/thesis-no-such-dir"  # /proc refuses new files, even to root


def test_check_file(tmp_path):
    check_file(tmp_path / "new" / "deeper" / "out.json")  # folders to be made: fine
    assert not (tmp_path / "new").exists()  # nothing created by the check
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="is a file, not a folder") as exc:
        check_file(tmp_path / "afile" / "out.json")
    assert exc.value.field == "--out"
    with pytest.raises(InputError, match="is a folder"):
        check_file(tmp_path)
    with pytest.raises(InputError, match="cannot write"):
        check_file(f"{UNWRITABLE}/out.json", "--png")
    assert list(tmp_path.iterdir()) == [tmp_path / "afile"]  # no probe left behind


def test_check_dir(tmp_path):
    check_dir(tmp_path / "a" / "b")
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        check_dir(tmp_path / "f")
    with pytest.raises(InputError, match="is a file"):
        check_dir(tmp_path / "f" / "sub")
    with pytest.raises(InputError, match="cannot write"):
        check_dir(UNWRITABLE)


@pytest.fixture(scope="module")
def small_trace(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    assert main(["simulate", "run", "--env", "walls", "--start", "0", "--steps", "3",
                 "--seed", "0", "--out", str(d / "run.jsonl"), "--quiet"]) == 0
    return d / "run.jsonl"


def _blocked(tmp_path):
    """An output path under a file: unwritable for everyone."""
    (tmp_path / "blocker").write_text("x")
    return tmp_path / "blocker" / "out"


def commands(trace, tmp_path):
    bad = _blocked(tmp_path)
    missing = str(tmp_path / "missing.jsonl")  # the input is bad too: output goes first
    return {
        "map": ["map", "bayes", missing, "--out", f"{bad}.json"],
        "simulate run": ["simulate", "run", "--env", "walls", "--start", "0", "--steps",
                         "2", "--seed", "0", "--out", f"{bad}.jsonl"],
        "simulate runs": ["simulate", "runs", "--env", "nowhere", "--out", str(bad)],
        "localise": ["localise", missing, "--out", f"{bad}.jsonl"],
        "env show --png": ["env", "show", "nowhere", "--png", f"{bad}.png"],
        "env render": ["env", "render", "--figures", str(bad), "--table", "t.csv"],
        "ch9 grid": ["ch9", "grid", "--runs", missing, "--out", str(bad)],
        "ch9 grid --timing": ["ch9", "grid", "--runs", missing, "--out", str(tmp_path),
                              "--timing", f"{bad}.csv"],
        "capture": ["capture", "--port", "socket://127.0.0.1:9", "--out", f"{bad}.jsonl"],
        "report": ["report", "--out-dir", str(bad)],
        "fit-sensor": ["fit-sensor", missing, "--out", f"{bad}.json"],
        "import": ["import", "imperial-nxt", missing, "--out", str(bad)],
        "simulate calibration": ["simulate", "calibration", "--out", str(bad)],
        "ch7 compare": ["ch7", "compare", "--runs", missing, "--env", "walls", "--out",
                        str(bad)],
        "watermaze": ["watermaze", "--env", "nowhere", "--seed", "0", "--out", str(bad)],
        "ch6 quality": ["ch6", "quality", "--out", str(bad), "--seed", "0"],
        "ch6 placeunits": ["ch6", "placeunits", "--out", str(bad), "--seed", "0"],
    }


@pytest.mark.parametrize("name", ["map", "simulate run", "simulate runs", "localise",
                                  "env show --png", "env render", "ch9 grid",
                                  "ch9 grid --timing", "capture", "report", "fit-sensor",
                                  "import", "simulate calibration", "ch7 compare",
                                  "watermaze", "ch6 quality", "ch6 placeunits"])
def test_an_unwritable_output_is_bad_input_before_any_work(name, small_trace, tmp_path,
                                                          capsys):
    argv = commands(small_trace, tmp_path)[name]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "blocker" in err and "is a file, not a folder" in err, err
    assert "field '--" in err


QUIET = {
    "simulate run": lambda t, d: ["simulate", "run", "--env", "walls", "--start", "0",
                                  "--steps", "2", "--seed", "0", "--out", str(d / "r.jsonl")],
    "map": lambda t, d: ["map", "leerecce", str(t), "--out", str(d / "m.json")],
    "localise": lambda t, d: ["localise", str(t), "--out", str(d / "l.jsonl")],
    "trace check": lambda t, d: ["trace", "check", str(t)],
    "env list": lambda t, d: ["env", "list"],
    "env show": lambda t, d: ["env", "show", "walls"],
}


@pytest.mark.parametrize("name", sorted(QUIET))
def test_quiet_means_nothing_on_stdout(name, small_trace, tmp_path, capsys):
    argv = QUIET[name](small_trace, tmp_path)
    assert main(argv) == 0
    assert capsys.readouterr().out != ""  # without --quiet it says something
    assert main(argv + ["--quiet"]) == 0
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_quiet_quality(small_trace, tmp_path, capsys):
    assert main(["map", "leerecce", str(small_trace), "--out", str(tmp_path / "m.json"),
                 "--quiet"]) == 0
    argv = ["quality", str(tmp_path / "m.json"), "--env", "walls"]
    assert main(argv) == 0 and capsys.readouterr().out != ""
    assert main(argv + ["--quiet"]) == 0 and capsys.readouterr().out == ""
    assert main(argv + ["--quiet", "--json"]) == 0
    assert capsys.readouterr().out.startswith("{")  # --json still prints its object
