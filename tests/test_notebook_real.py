"""The real-data notebook runs end to end on a small setting and writes its outputs."""

import json

import pytest

from thesis_lib import paths
from thesis_lib.notebooks_run import run_notebook


@pytest.mark.slow
def test_notebook_runs_and_writes_claims(tmp_path):
    run_notebook("05_real_data", {"src": str(paths.IMPERIAL_NXT),
                                  "data_dir": str(tmp_path / "data"),
                                  "figures": str(tmp_path / "figures"),
                                  "metrics": str(tmp_path / "real.json"),
                                  "methods": ["leerecce", "limcho"]},
                 out_dir=tmp_path, html=False)
    claims = json.loads((tmp_path / "real.json").read_text())
    assert {c["id"] for c in claims["claims"]} >= {"real.headings", "real.learned-model"}
    assert all(c["simulated"] is False for c in claims["claims"])
    for name in ("scans.png", "model.png", "maps.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 0
