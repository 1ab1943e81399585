"""Notebook 04 (chapter 6) runs end to end on tiny experiments and writes figures and claims."""

from __future__ import annotations

import json

import pytest

from thesis_lib import paths

NAME = "04_ch6_hippocampus"
FIGURES = ["fig6_1_overlap", "fig6_2_control_system", "fig6_4_modes", "fig6_5_watermaze",
           "fig6_6_quality", "fig6_7_ratemaps"]


def test_committed_notebook_is_stripped_and_parametrised():
    nb = json.loads((paths.NOTEBOOKS / f"{NAME}.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)


@pytest.mark.slow
def test_notebook_runs_on_tiny_experiments(tmp_path):
    from thesis_lib.notebooks_run import run_notebook

    figs, metrics = tmp_path / "figs", tmp_path / "ch6.json"
    run_notebook(NAME, {"data_dir": str(tmp_path / "ch6"), "small": True,
                        "figures_dir": str(figs), "metrics_path": str(metrics)},
                 out_dir=tmp_path / "out", html=False)
    made = sorted(p.stem for p in figs.glob("fig6_*.png"))
    assert set(FIGURES) <= set(made)
    claims = {c["id"]: c for c in json.loads(metrics.read_text())["claims"]}
    assert {"ch6.watermaze-reached", "ch6.quality-early",
            "ch6.placeunits-specific"} <= set(claims)
    assert all(c["simulated"] for c in claims.values())
