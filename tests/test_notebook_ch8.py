"""Notebook 01 (chapter 8) runs end to end on a tiny simulated calibration and writes its
figures and claims."""

from __future__ import annotations

import json

import numpy as np
import pytest

from thesis_lib import paths
from thesis_lib.sonar.calibration import CalibrationDesign, simulate_calibration

FIGURES = ["fig8_3_distribution", "fig8_4a_rough_simple_beam", "fig8_4b_rough_corrected",
           "fig8_6_return_angle", "fig8_7_rough_sd", "fig8_8_specular_scatter",
           "fig8_9_specular_vs_angle", "fig8_10_specular_vs_log_power",
           "fig8_11_edge_vs_log_power", "fig8_12_virtual_features"]


def test_committed_notebook_is_stripped_and_parametrised():
    nb = json.loads((paths.NOTEBOOKS / "01_ch8_sensor_model.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)


@pytest.mark.slow
def test_notebook_runs_on_a_tiny_calibration(tmp_path):
    from thesis_lib.notebooks_run import run_notebook

    data = tmp_path / "cal"
    simulate_calibration(data, np.random.default_rng(8), seed=8,
                         design=CalibrationDesign(scans=2))
    figs, metrics = tmp_path / "figs", tmp_path / "ch8.json"
    run_notebook("01_ch8_sensor_model", {"data_dir": str(data), "subsample": 1,
                                         "figures_dir": str(figs),
                                         "metrics_path": str(metrics)},
                 out_dir=tmp_path / "out", html=True)
    assert sorted(p.stem for p in figs.glob("fig8_*.png")) == sorted(FIGURES)
    # every figure inline in the executed notebook (ka profile too), and embedded in its HTML
    nb = json.loads((tmp_path / "out" / "01_ch8_sensor_model.ipynb").read_text())
    images = [o for c in nb["cells"] for o in c.get("outputs", []) if "image/png" in
              o.get("data", {})]
    assert len(images) == len(FIGURES) + 1
    html = (tmp_path / "out" / "01_ch8_sensor_model.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(FIGURES) + 1  # (the CSS has one)
    claims = {c["id"]: c for c in json.loads(metrics.read_text())["claims"]}
    assert claims["ch8.first-null"]["verdict"] == "holds"  # 14.3 deg for ka = 15.5
    assert claims["ch8.outlier-angle"]["verdict"] == "holds"
    assert claims["ch8.rough-p"]["verdict"] == "holds"
    assert claims["ch8.multipath"]["verdict"] == "holds"
    assert all(c["simulated"] for k, c in claims.items() if k != "ch8.first-null")
