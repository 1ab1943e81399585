"""Notebook 01 (chapter 8) runs end to end on a tiny simulated calibration and writes its
figures and claims."""

from __future__ import annotations

import json

import pytest

from thesis_lib import paths

FIGURES = ["fig8_3_distribution", "fig8_4a_rough_simple_beam", "fig8_4b_rough_corrected",
           "fig8_6_return_angle", "fig8_7_rough_sd", "fig8_8_specular_scatter",
           "fig8_9_specular_vs_angle", "fig8_10_specular_vs_log_power",
           "fig8_11_edge_vs_log_power", "fig8_12_virtual_features"]
PHYSICS_FIGURES = ["physics_one_ping", "physics_specular_vs_angle", "physics_rough_corrected",
                   "physics_return_angle", "physics_specular_vs_log_power",
                   "physics_edge_vs_log_power", "physics_glm_residuals"]


def test_committed_notebook_is_stripped_and_parametrised():
    nb = json.loads((paths.NOTEBOOKS / "01_ch8_sensor_model.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)


@pytest.mark.slow
def test_notebook_runs_on_a_tiny_calibration(tmp_path, tiny_calibrations):
    from thesis_lib.notebooks_run import run_notebook

    figs, metrics = tmp_path / "figs", tmp_path / "ch8.json"
    run_notebook("01_ch8_sensor_model", {"data_dir": str(tiny_calibrations["model"]),
                                         "physical_dir": str(tiny_calibrations["physical"]),
                                         "physical_small_dir":
                                             str(tiny_calibrations["physical_r15"]),
                                         "subsample": 1, "figures_dir": str(figs),
                                         "metrics_path": str(metrics)},
                 out_dir=tmp_path / "out", html=True)
    assert sorted(p.stem for p in figs.glob("fig8_*.png")) == sorted(FIGURES)
    assert sorted(p.stem for p in figs.glob("physics_*.png")) == sorted(PHYSICS_FIGURES)
    # every figure inline in the executed notebook (ka profile too), and embedded in its HTML
    n_images = len(FIGURES) + 1 + len(PHYSICS_FIGURES)
    nb = json.loads((tmp_path / "out" / "01_ch8_sensor_model.ipynb").read_text())
    images = [o for c in nb["cells"] for o in c.get("outputs", []) if "image/png" in
              o.get("data", {})]
    assert len(images) == n_images
    html = (tmp_path / "out" / "01_ch8_sensor_model.html").read_text()
    assert html.count('src="data:image/png;base64,') == n_images  # (the CSS has one)
    claims = {c["id"]: c for c in json.loads(metrics.read_text())["claims"]}
    assert claims["ch8.first-null"]["verdict"] == "holds"  # 14.3 deg for ka = 15.5
    assert claims["ch8.outlier-angle"]["verdict"] == "holds"
    assert claims["ch8.rough-p"]["verdict"] == "holds"
    assert claims["ch8.multipath"]["verdict"] == "holds"
    assert all(c["simulated"] for k, c in claims.items() if k != "ch8.first-null")
    # the physical world's claims are there, and the model world's say what they show
    assert claims["ch8.physics-ka"]["verdict"] == "holds"
    assert "recovers its simulator's inputs" in claims["ch8.ka"]["notes"]
