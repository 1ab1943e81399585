"""Every path of the project comes from ``thesis_lib.paths``, anchored at the repository root."""

from __future__ import annotations

from pathlib import Path

from thesis_lib import paths, world


def test_root_is_the_repository():
    assert (paths.ROOT / "pyproject.toml").is_file()
    assert (paths.ROOT / "thesis_lib" / "paths.py").is_file()
    assert paths.ROOT.is_absolute()


def test_layout_is_under_the_root():
    for p in (paths.DATA, paths.RAW, paths.DERIVED, paths.ENVIRONMENTS, paths.CALIBRATION,
              paths.RUNS, paths.REAL, paths.LOCALISED, paths.SENSOR_MODEL, paths.REPORTS,
              paths.FIGURES, paths.METRICS, paths.NOTEBOOKS, paths.PARAMS):
        assert p.is_relative_to(paths.ROOT), p
    assert paths.ENVIRONMENTS == paths.ROOT / "data" / "raw" / "environments"
    assert paths.SENSOR_MODEL == paths.ROOT / "data" / "derived" / "sensor_model.json"
    assert paths.PARAMS.is_file() and paths.ENVIRONMENTS.is_dir()
    assert paths.IMPERIAL_NXT == paths.ROOT / "data" / "external" / "imperial-nxt"
    assert (paths.IMPERIAL_NXT / "SHA256SUMS").is_file()


def test_environment_path():
    assert paths.environment_path("walls") == paths.ENVIRONMENTS / "walls.json"
    assert paths.environment_path("walls").is_file()
    assert world.resolve("walls") == paths.environment_path("walls")


def test_relative():
    assert paths.relative(paths.ENVIRONMENTS / "walls.json") == "data/raw/environments/walls.json"
    assert paths.relative(paths.ROOT) == "."
    outside = Path("/definitely/elsewhere/x.json")
    assert paths.relative(outside) == str(outside)


def test_paths_do_not_depend_on_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert paths.relative(paths.DERIVED / "a.csv") == "data/derived/a.csv"
    assert world.load_environment("empty").path == paths.environment_path("empty")
