"""Chapter 7 end to end: `thesis ch7 compare` on two short runs, then notebook 02 on its output.

(The process pool's determinism is tested in test_ch7_experiment.py.)
"""

from __future__ import annotations

import json

import pytest

from thesis_lib.experiments import ch7
from thesis_lib.notebooks_run import run_notebook
from thesis_lib.robot.runs import simulate_run
from thesis_lib.world import load_environment

STEPS = 8


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    env = load_environment("mixed")
    for k in range(2):
        simulate_run(env, k, STEPS, k, d / f"run-{k:02d}.jsonl")
    return d


@pytest.mark.slow
def test_compare_then_notebook(runs_dir, tmp_path, run_cli):
    out = tmp_path / "ch7"
    code, stdout, err = run_cli(["ch7", "compare", "--runs", runs_dir, "--env", "mixed",
                                 "--out", out, "--snapshots", "3", "8", "--jobs", "1",
                                 "--json"])
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["runs"] == ["run-00", "run-01"] and summary["simulated"] is True
    q = ch7.load_results(out).quality
    # every incremental method scored after every step; chapter 9's at 1, 3, 5 and 8
    for m in ("neural", "limcho", "elfes", "leerecce"):
        assert sorted(q[q["method"] == m]["steps"].unique()) == list(range(1, STEPS + 1))
    assert sorted(q[q["method"] == "bayes"]["steps"].unique()) == [1, 3, 5, 8]
    assert ((q["quality"] >= 0) & (q["quality"] <= 1)).all()
    assert sorted(p.name for p in (out / "maps" / "run-00").iterdir()) == sorted(
        f"{m}-{k:02d}.json" for m in ch7.METHODS for k in (3, 8))
    assert not (out / "timing.csv").exists()
    # every mapper on the EKF poses; figure 7.5's three again on the true poses, beside
    assert summary["poses"] == "ekf" and summary["sensitivity"]["poses"] == "true"
    res = ch7.load_results(out)
    assert sorted(res.sensitivity_quality["method"].unique()) == sorted(ch7.FIGURE_7_5)
    assert res.summary["replay"]["run"] == "run-00"
    assert res.summary["replay"]["round_trip"] == 1.0  # the shift loses nothing

    figs, metrics = tmp_path / "figures", tmp_path / "ch7.json"
    run_notebook("02_ch7_grid_mapping", {"data_dir": str(out), "fig_dir": str(figs),
                                         "metrics_path": str(metrics)},
                 out_dir=tmp_path / "nb", html=False)
    claims = json.loads(metrics.read_text())["claims"]
    ids = {c["id"] for c in claims}
    assert {"ch7.coherence", "ch7.fictitious-obstacles", "ch7.grids-faster",
            "ch7.feature-accurate", "ch7.elfes-specular", "ch7.complete-maps"} <= ids
    assert all(c["verdict"] in ("holds", "fails", "partly", "not tested") for c in claims)
    assert 1 <= sum(c["headline"] for c in claims) <= 2
    for name in ("fig7_1_architecture", "fig7_2_receptive_fields", "fig7_3_connections",
                 "fig7_4_environment", "fig7_5_maps", "fig7_quality_vs_steps",
                 "fig7_spurious_vs_steps", "fig7_wall_error_vs_steps",
                 "fig7_coverage_specular_rough"):
        assert (figs / f"{name}.png").stat().st_size > 0, name


def test_notebook_is_stripped_and_parametrised():
    from thesis_lib import paths

    nb = json.loads((paths.NOTEBOOKS / "02_ch7_grid_mapping.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in code[0]["metadata"].get("tags", [])
    assert all(c["outputs"] == [] and c["execution_count"] is None for c in code)
    params = "".join(code[0]["source"])
    for name in ("data_dir", "fig_dir", "metrics_path"):
        assert name in params
