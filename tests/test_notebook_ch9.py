"""Notebook 03 (chapter 9) runs end to end on a tiny grid and writes its figures and claims."""

from __future__ import annotations

import json

import pytest

from thesis_lib import paths

FIGURES = ["fig9_2_four_cases", "fig9_4_edge_landscape", "fig9_5_closeup_end",
           "fig9_6_closeup_corner", "fig9_10_long_wall", "fig9_12_example_maps",
           "fig9_13_quality_vs_scans", "fig9_14_decimation", "fig9_15_column_crater",
           "fig9_spurious_features", "fig9_spurious_positions", "fig9_localise",
           "fig9_strategies"]
CLAIMS = ["ch9.early-quality", "ch9.asymptotic-empty-walls", "ch9.asymptotic-columns",
          "ch9.walls-slower", "ch9.walls-lowest", "ch9.first-scan", "ch9.decimation-bayes",
          "ch9.decimation-leerecce", "ch9.spurious-edge", "ch9.four-cases", "ch9.long-wall",
          "ch9.crater", "ch9.decimation-bayes-no-drop", "ch9.columns-mislocated",
          "ch9.localise-pose-error", "ch9.localise-walls-covered", "ch9.localise-walls-true",
          "ch9.localise-verdicts", "ch9.strategies-better", "ch9.strategies-long-steps",
          "ch9.strategies-different", "ch9.strategies-localisation"]


def test_committed_notebook_is_stripped_and_parametrised():
    nb = json.loads((paths.NOTEBOOKS / "03_ch9_bayesian_mapping.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)
    src = "".join(code[0]["source"])
    for name in ("data_dir", "runs_dir", "fig_dir", "metrics_path"):
        assert f"{name} =" in src


@pytest.mark.slow
def test_notebook_runs_on_a_tiny_grid(tmp_path):
    from test_ch9_experiment import make_runs

    from thesis_lib.experiments import ch9, ch9_localise
    from thesis_lib.notebooks_run import run_notebook

    runs = make_runs(tmp_path / "runs", rooms=("empty", "walls", "columns"), runs=2, steps=6)
    data = tmp_path / "ch9"
    ch9.run_grid(runs, data, ch9.Ch9Params(runs_per_room=2, jobs=1))
    loc = tmp_path / "ch9_localise"
    ch9_localise.run_localise(runs, loc, ch9_localise.LocaliseExperimentParams(
        runs_per_room=2, counts=(6,)))
    figs, metrics = tmp_path / "figs", tmp_path / "ch9.json"
    run_notebook("03_ch9_bayesian_mapping",
                 {"data_dir": str(data), "runs_dir": str(runs), "fig_dir": str(figs),
                  "metrics_path": str(metrics), "landscape_scans": 6, "early": [1, 3],
                  "late": [4, 6], "mid": [1, 6], "knife_dir": "",
                  "localise_dir": str(loc), "localise_scans": 6,
                  # the pipeline's own sweep (committed): the section reads only its table
                  "strategies_dir": str(paths.ROOT / "data" / "derived" / "ch9_strategies")},
                 out_dir=tmp_path / "out", html=False)
    assert sorted(p.stem for p in figs.glob("*.png")) == sorted(FIGURES)
    obj = json.loads(metrics.read_text())
    claims = {c["id"]: c for c in obj["claims"]}
    assert sorted(claims) == sorted(CLAIMS)
    assert 1 <= sum(c["headline"] for c in claims.values()) <= 3
    # statements the thesis makes that hold for any data: figure 9.2's four cases, and
    # Lee and Recce's empty map after one scan (it needs three viewpoints)
    assert claims["ch9.four-cases"]["verdict"] == "holds"
    assert "Lee and Recce 0/" in claims["ch9.first-scan"]["our_value"]
    assert all(c["simulated"] for k, c in claims.items()
               if k not in ("ch9.four-cases", "ch9.long-wall"))
    assert "early_empty" in obj["metrics"]
