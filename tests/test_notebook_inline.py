"""Notebooks show their figures inline, deterministically, and opened by hand write only to
the scratch folder: running one changes no tracked file (issue 22)."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess

import matplotlib.pyplot as plt
import pytest

from thesis_lib import notebooks_run, paths
from thesis_lib.plotting import figure_png, show_inline


def test_inline_png_repeats_byte_for_byte_and_carries_no_version():
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    a, b = figure_png(fig), figure_png(fig)
    plt.close(fig)
    assert a == b and a.startswith(b"\x89PNG")
    assert b"Software" not in a and b"matplotlib" not in a.lower()


def test_outside_a_kernel_nothing_is_displayed(capsys):
    fig, _ = plt.subplots()
    assert show_inline(fig) is False
    plt.close(fig)
    assert capsys.readouterr().out == ""


def test_scratch_folder_is_git_ignored_and_overridable(tmp_path, monkeypatch):
    monkeypatch.delenv(notebooks_run.SCRATCH_ENV, raising=False)
    monkeypatch.setattr(notebooks_run, "SCRATCH", tmp_path / "scratch")
    out = notebooks_run.scratch("figures", "ch8")
    assert out == tmp_path / "scratch" / "figures" / "ch8" and out.is_dir()
    assert (tmp_path / "scratch" / ".gitignore").read_text().splitlines()[-1] == "*"
    monkeypatch.setenv(notebooks_run.SCRATCH_ENV, str(tmp_path / "elsewhere"))
    assert notebooks_run.output_path(None, "metrics", "ch8.json") == (
        tmp_path / "elsewhere" / "metrics" / "ch8.json")
    assert notebooks_run.output_path("reports/x") == paths.ROOT / "reports" / "x"


def test_only_the_pipeline_passes_the_committed_paths():
    """Every chapter notebook's output parameters default to None (the scratch folder);
    `thesis notebook run` passes reports/ paths, which -p overrides."""
    for name, outputs in notebooks_run.PIPELINE_OUTPUTS.items():
        nb = json.loads((paths.NOTEBOOKS / f"{name}.ipynb").read_text(encoding="utf-8"))
        cell = next(c for c in nb["cells"] if "parameters" in c["metadata"].get("tags", []))
        src = "".join(cell["source"])
        for key, value in outputs.items():
            assert f"{key} = None" in src, (name, key)
            assert value.startswith("reports/")
    p = notebooks_run.pipeline_parameters("01_ch8_sensor_model", {"figures_dir": "/tmp/x"})
    assert p == {"figures_dir": "/tmp/x", "metrics_path": "reports/metrics/ch8.json"}


def _tracked_digests() -> dict[str, str]:
    out = subprocess.run(["git", "ls-files", "-z", "reports", "data", "notebooks"],
                         cwd=paths.ROOT, capture_output=True, check=True).stdout
    files = [f for f in out.decode().split("\0") if f]
    return {f: hashlib.sha256((paths.ROOT / f).read_bytes()).hexdigest() for f in files
            if (paths.ROOT / f).is_file()}


@pytest.mark.slow
def test_running_a_notebook_by_hand_changes_no_tracked_file(monkeypatch):
    """Notebook 05 with its defaults (as "Run all" in JupyterLab runs it): it reads the
    imported data, writes figures and metrics to scratch/, and leaves reports/, data/ and
    notebooks/ as they were."""
    if shutil.which("git") is None or not (paths.ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    import papermill as pm

    monkeypatch.delenv(notebooks_run.SCRATCH_ENV, raising=False)
    before = _tracked_digests()
    out = notebooks_run.scratch("test-runs") / "05_real_data.ipynb"
    pm.execute_notebook(str(paths.NOTEBOOKS / "05_real_data.ipynb"), str(out),
                        kernel_name="python3", progress_bar=False, cwd=str(paths.ROOT))
    assert _tracked_digests() == before
    assert (notebooks_run.SCRATCH / "figures" / "real" / "maps.png").stat().st_size > 0
    assert (notebooks_run.SCRATCH / "metrics" / "real.json").exists()
    ignored = subprocess.run(["git", "check-ignore", "-q", str(out)], cwd=paths.ROOT)
    assert ignored.returncode == 0  # scratch/ never shows in git status
    executed = json.loads(out.read_text(encoding="utf-8"))
    images = sum("image/png" in o.get("data", {}) for c in executed["cells"]
                 for o in c.get("outputs", []))
    assert images == 4  # scans, model, maps, sensitivity: inline
