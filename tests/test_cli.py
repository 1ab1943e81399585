"""The ``thesis`` command line (cli.md): env and trace subcommands, exit codes, --help, --json."""

from __future__ import annotations

import argparse
import doctest
import hashlib
import json
import subprocess
import sys

import pytest
import yaml
from conftest import run_exe, sample_records, subprocess_env, trace_text

from thesis_lib import errors, paths, world
from thesis_lib.cli import build_parser


def _commands(parser: argparse.ArgumentParser, prefix=()):
    """Every subcommand path under ``parser``, e.g. ``("env",)``, ``("env", "show")``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from _commands(sub, (*prefix, name))


ALL_COMMANDS = sorted(set(_commands(build_parser())))


def test_the_foundation_commands_are_registered():
    for path in [("env",), ("env", "list"), ("env", "show"), ("env", "render"), ("trace",),
                 ("trace", "check")]:
        assert path in ALL_COMMANDS


@pytest.mark.parametrize("command", [(), *ALL_COMMANDS], ids=lambda c: " ".join(c) or "thesis")
def test_every_help_works_and_shows_an_example(command, run_cli):
    code, out, err = run_cli([*command, "--help"])
    assert code == 0, err
    assert "example:" in out
    assert out.startswith("usage: thesis")


# ---- env ---------------------------------------------------------------------------------
def test_env_list(run_cli):
    code, out, err = run_cli(["env", "list"])
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert [ln.split()[0] for ln in lines] == world.bundled_names()
    walls = world.load_environment("walls")
    assert any(ln.startswith("walls ") and ln.endswith(walls.description) for ln in lines)


def test_env_list_json(run_cli):
    code, out, _ = run_cli(["env", "list", "--json"])
    assert code == 0 and out.count("\n") == 1
    names = [e["name"] for e in json.loads(out)["environments"]]
    assert names == world.bundled_names()


def test_env_show_json_is_one_object_and_nothing_else(run_cli):
    code, out, err = run_cli(["env", "show", "walls", "--json"])
    assert code == 0 and err == ""
    assert out.endswith("\n") and out.count("\n") == 1
    obj = json.loads(out)
    assert obj == world.load_environment("walls").summary() | {
        "description": world.load_environment("walls").description}
    assert obj["cylinders"] == 6


def test_env_show_text(run_cli, tmp_env_file):
    code, out, _ = run_cli(["env", "show", tmp_env_file()])
    assert code == 0
    assert out.splitlines()[0] == "square: a test room (tests/conftest.py)"
    assert "  walls: 4" in out.splitlines()


def test_env_show_png(run_cli, tmp_path):
    png = tmp_path / "sub" / "walls.png"
    code, out, _ = run_cli(["env", "show", "walls", "--png", png, "--ideal", "--json"])
    assert code == 0
    assert json.loads(out)["png"] == str(png)
    data = png.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 5000
    assert b"Software" not in data and b"matplotlib" not in data.lower()


def test_env_show_bad_file_exits_2_with_one_line(run_cli, tmp_env_file):
    path = tmp_env_file(text='{"format": "thesis-environment", "version": 1, "name": "x", '
                             '"features": [{"kind": "wall", "surface": "rough", '
                             '"a": [0, 0], "b": [0, 0]}]}')
    code, out, err = run_cli(["env", "show", path])
    assert code == 2 and out == ""
    assert err == (f"thesis: error: {path}: field 'features[0].b': "
                   "wall has zero length (a and b coincide)\n")


def test_env_show_unknown_room_exits_2(run_cli):
    code, _, err = run_cli(["env", "show", "atlantis"])
    assert code == 2 and err.count("\n") == 1
    assert "no bundled environment 'atlantis'" in err and "walls" in err


# ---- trace check -------------------------------------------------------------------------
def test_trace_check_good(run_cli, tmp_trace_file):
    path = tmp_trace_file()
    code, out, err = run_cli(["trace", "check", path])
    assert code == 0 and err == ""
    assert out.splitlines()[0] == f"{path}: valid trace, complete"
    assert "source: simulated (environment square, seed 7)" in out
    assert "scans: 3" in out and "readings: 12 (9 echoes, 3 no echo)" in out


def test_trace_check_json(run_cli, tmp_trace_file):
    code, out, _ = run_cli(["trace", "check", tmp_trace_file(), "--json"])
    assert code == 0 and out.count("\n") == 1
    s = json.loads(out)
    assert (s["source"], s["steps"], s["scans"], s["readings"], s["complete"]) == \
        ("simulated", 3, 3, 12, True)


def test_trace_check_cut_off(run_cli, tmp_trace_file):
    text = trace_text(sample_records(3))
    path = tmp_trace_file(text=text[: text.rindex('{"record": "scan"') + 30])
    code, out, _ = run_cli(["trace", "check", path])
    assert code == 0
    assert "cut off (no end record)" in out and "partial last line 6 was dropped" in out
    code, out, _ = run_cli(["trace", "check", path, "--json"])
    s = json.loads(out)
    assert code == 0 and s["complete"] is False and s["cut_off"] and s["partial_line"]
    assert s["scans"] == 2


def test_trace_check_bad_exits_2_with_one_line(run_cli, tmp_trace_file):
    recs = sample_records(2)
    recs[3]["ranges"] = [1.0]
    path = tmp_trace_file(recs)
    code, out, err = run_cli(["trace", "check", path, "--json"])
    assert code == 2 and out == ""
    assert err == f"thesis: error: {path}:4: field 'ranges': expected 4 numbers, got 1\n"


def test_trace_check_only_a_partial_header_exits_2(run_cli, tmp_trace_file):
    path = tmp_trace_file(text='{"record": "header", "format": "arne-')
    code, _, err = run_cli(["trace", "check", path])
    assert code == 2
    assert err == f"thesis: error: {path}:1: no complete header line\n"


# ---- usage errors ------------------------------------------------------------------------
def test_input_error_is_one_line_naming_file_line_and_field():
    assert doctest.testmod(errors).failed == 0
    assert str(errors.InputError("bad", path="a.json", field="features[2].b")) == \
        "a.json: field 'features[2].b': bad"
    assert str(errors.InputError("no such file", path="x.jsonl")) == "x.jsonl: no such file"
    assert str(errors.InputError("must be at least 1", field="--every")) == \
        "field '--every': must be at least 1"
    err = errors.UsageError("x", line=3)
    assert isinstance(err, errors.InputError) and isinstance(err, ValueError)
    assert (err.path, err.line, err.field) == (None, 3, None)


@pytest.mark.parametrize("argv", [["teleport"], ["env", "list", "--colour"],
                                  ["env", "show"], ["trace", "check"], ["env", "bogus"],
                                  ["trace", "check", "x.jsonl", "--verbose"]])
def test_usage_errors_exit_2_with_one_line(argv, run_cli):
    code, out, err = run_cli(argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "error:" in err and "--help" in err


def test_no_command_prints_help_and_exits_2(run_cli):
    code, _, err = run_cli([])
    assert code == 2 and "usage: thesis" in err


def test_version(run_cli):
    code, out, _ = run_cli(["--version"])
    assert code == 0 and out.strip() == "thesis_lib 0.1.0"


# ---- the installed console script, in a fresh process -----------------------------------
def test_console_script_env_list(thesis_exe):
    p = run_exe(thesis_exe, "env", "list")
    assert p.returncode == 0 and p.stderr == ""
    assert len(p.stdout.splitlines()) == len(world.bundled_names())


def test_console_script_bad_trace_no_traceback(thesis_exe, tmp_trace_file):
    path = tmp_trace_file(text=trace_text(sample_records(1)).replace('"scan"', '"sacn"'))
    p = run_exe(thesis_exe, "trace", "check", path)
    assert p.returncode == 2 and p.stdout == ""
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1
    assert p.stderr.startswith(f"thesis: error: {path}:2: field 'record': unknown record kind")


def test_python_m_thesis_lib(thesis_exe):
    python = thesis_exe.parent / "python"
    p = subprocess.run([str(python), "-m", "thesis_lib", "teleport"], capture_output=True,
                       text=True, env=subprocess_env(), timeout=60, check=False)
    assert p.returncode == 2 and "invalid choice" in p.stderr and "Traceback" not in p.stderr


# ---- the pipeline's first stage ----------------------------------------------------------
@pytest.mark.slow  # two fresh processes drawing 7 rooms: ~2.5 s on an idle machine
def test_environments_stage_is_byte_identical(thesis_exe, tmp_path):
    """`dvc repro`'s environments command, run twice: the same PNGs and CSV, byte for byte,
    and the same as the committed outputs (so `make repro` leaves git status clean)."""
    stage = yaml.safe_load(paths.ROOT.joinpath("dvc.yaml").read_text())["stages"]["environments"]
    argv = stage["cmd"].split()
    assert argv[:3] == ["thesis", "env", "render"]
    figures, table = argv[argv.index("--figures") + 1], argv[argv.index("--table") + 1]
    outs = [next(iter(o)) if isinstance(o, dict) else o for o in stage["outs"]]
    assert sorted(outs) == sorted([figures, table])
    runs = []
    for k in (1, 2):  # both at once: two cores
        out = tmp_path / f"run{k}"
        args = [a.replace(figures, str(out / "figures")).replace(table, str(out / "t.csv"))
                for a in argv[1:]]
        runs.append((out, subprocess.Popen([str(thesis_exe), *args, "--json"],
                                           stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                           env=subprocess_env(), cwd=paths.ROOT)))
    for _, proc in runs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err.decode()
    (a, _), (b, _) = runs
    names = sorted(p.name for p in (a / "figures").iterdir())
    assert names == [f"{n}.png" for n in world.bundled_names()]
    for n in names:
        assert (a / "figures" / n).read_bytes() == (b / "figures" / n).read_bytes(), n
        assert (a / "figures" / n).read_bytes() == (paths.ROOT / figures / n).read_bytes(), n
    assert (a / "t.csv").read_bytes() == (b / "t.csv").read_bytes()
    assert (a / "t.csv").read_bytes() == (paths.ROOT / table).read_bytes()


def _dvc_ignored(path) -> bool:
    """The project's .dvcignore: Python and numba caches."""
    return "__pycache__" in path.parts or path.suffix in (".pyc", ".nbi", ".nbc")


def _dvc_md5(path) -> str:
    """DVC 3's md5 of a file, or of a folder (``.dir``: the md5 of its sorted listing)."""
    if path.is_file():
        return hashlib.md5(path.read_bytes()).hexdigest()
    entries = sorted(({"md5": _dvc_md5(f), "relpath": f.relative_to(path).as_posix()}
                      for f in path.rglob("*") if f.is_file() and not _dvc_ignored(f)),
                     key=lambda e: e["relpath"])
    return hashlib.md5(json.dumps(entries, sort_keys=True).encode()).hexdigest() + ".dir"


def test_dvc_lock_is_up_to_date():
    """`dvc status` is clean: every recorded dependency and output that is present (outputs
    kept in git, sources) has the hash dvc.lock records, and the parameters match."""
    lock = yaml.safe_load(paths.ROOT.joinpath("dvc.lock").read_text())["stages"]
    params = yaml.safe_load(paths.PARAMS.read_text())
    stages = yaml.safe_load(paths.ROOT.joinpath("dvc.yaml").read_text())["stages"]
    names = set()
    for name, stage in stages.items():  # a foreach stage is NAME@ITEM in dvc.lock
        items = stage.get("foreach")
        names |= {f"{name}@{item}" for item in items} if isinstance(items, list) else {name}
    assert set(lock) == names, "a stage of dvc.yaml was never run: run `dvc repro`"
    stale = []
    for name, stage in lock.items():
        for entry in stage.get("deps", []) + stage.get("outs", []):
            path = paths.ROOT / entry["path"]
            if path.exists() and _dvc_md5(path) != entry["md5"]:
                stale.append(f"{name}: {entry['path']}")
        for key, value in stage.get("params", {}).get("params.yaml", {}).items():
            current = params
            for part in key.split("."):  # a group, or a dotted key such as a.b
                current = current.get(part) if isinstance(current, dict) else None
            if current != value:
                stale.append(f"{name}: params {key}")
    assert not stale, f"dvc.lock is stale ({', '.join(stale)}): run `dvc repro`, commit dvc.lock"


def test_the_command_line_starts_without_loading_the_numeric_stack():
    """``thesis --help`` and ``--version`` build every subcommand's options; a subcommand
    imports what it computes with only when it runs (issues 14 and 21: startup time)."""
    code = ("import sys; from thesis_lib.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'numba', 'matplotlib', 'pandas', "
            "'statsmodels') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "[]"
