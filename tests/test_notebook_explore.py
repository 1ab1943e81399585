"""Notebook 06 (the map explorer) is committed clean and runs under papermill on a short
run, showing its widgets."""

from __future__ import annotations

import json

import pytest

from thesis_lib import paths

NAME = "06_explore"


def test_committed_notebook_is_stripped_and_parametrised():
    nb = json.loads((paths.NOTEBOOKS / f"{NAME}.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)
    src = "".join(code[0]["source"])
    for name in ("room", "run", "trace_path", "methods"):
        assert f"{name} =" in src


@pytest.mark.slow
def test_notebook_shows_the_explorer_on_a_short_run(tmp_path, monkeypatch):
    from thesis_lib.notebooks_run import run_notebook
    from thesis_lib.robot.runs import simulate_run
    from thesis_lib.world import load_environment

    monkeypatch.setenv("THESIS_SCRATCH", str(tmp_path / "scratch"))
    trace = tmp_path / "run-00.jsonl"
    simulate_run(load_environment("empty"), 0, 5, 2, trace)
    out = run_notebook(NAME, {"trace_path": str(trace), "methods": ["elfes", "leerecce"],
                              "quality_every": 2, "watermaze": None},
                       out_dir=tmp_path / "out", html=False)
    nb = json.loads(out.read_text())
    views = [o for c in nb["cells"] for o in c.get("outputs", [])
             if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert views  # the explorer's box
    assert list((tmp_path / "scratch" / "explore").glob("*.pkl"))  # maps cached in scratch
