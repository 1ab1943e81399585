"""Every stage of dvc.yaml lists exactly the library modules its command can run."""

from pathlib import Path

import pytest

from thesis_lib import paths, pipeline_deps


def test_every_stage_lists_exactly_the_modules_it_imports():
    diff = pipeline_deps.differences()
    assert not diff, ("stage deps differ from the commands' imports (missing, not imported); "
                      f"run `python -m thesis_lib.pipeline_deps --write`: {diff}")


def test_the_import_closure_follows_function_level_and_dynamic_imports():
    mods = pipeline_deps.stage_modules("thesis map bayes run.jsonl --out m.json")
    # map.py loads its mapper with importlib.import_module(f"thesis_lib.mapping.{...}")
    assert {"thesis_lib.mapping.bayes", "thesis_lib.mapping.neural",
            "thesis_lib.mapping.bayes.search_kernels"} <= mods
    # the sensor model is imported inside _run, and with it the package's __init__
    assert {"thesis_lib.sonar.model", "thesis_lib.sonar"} <= mods
    # another subcommand's module only registers options: not a dependency
    assert "thesis_lib.commands.capture" not in mods
    assert "thesis_lib.robot.link" not in mods


def test_subcommands_resolve_to_their_handlers():
    assert pipeline_deps.handler_module(["simulate", "calibration"]) == (
        "thesis_lib.commands._simulate_calibration")
    assert pipeline_deps.handler_module(["import", "imperial-nxt"]) == (
        "thesis_lib.commands.import_data")
    words = pipeline_deps.invocations('for f in a/*.jsonl; do thesis localise "$f" --out x '
                                      "--quiet || exit 1; done")
    assert words == [["localise"]]


def test_notebook_stages_include_what_the_notebook_imports():
    mods = pipeline_deps.stage_modules("thesis notebook run 01_ch8_sensor_model")
    assert "thesis_lib.figures.ch8" in mods and "thesis_lib.notebooks_run" in mods


@pytest.mark.parametrize("drop", ["thesis_lib/geometry.py", "thesis_lib/world.py"])
def test_a_missing_dependency_is_caught(tmp_path, drop):
    text = (paths.ROOT / "dvc.yaml").read_text()
    broken = tmp_path / "dvc.yaml"
    broken.write_text(text.replace(f"      - {drop}\n", "", 1))
    diff = pipeline_deps.differences(broken)
    assert any(drop in missing for missing, _ in diff.values())


def test_a_superfluous_dependency_is_caught(tmp_path):
    text = (paths.ROOT / "dvc.yaml").read_text()
    broken = tmp_path / "dvc.yaml"
    broken.write_text(text.replace("      - thesis_lib/report.py\n",
                                   "      - thesis_lib/report.py\n"
                                   "      - thesis_lib/robot/link.py\n", 1))
    diff = pipeline_deps.differences(broken)
    assert diff["report"] == ([], ["thesis_lib/robot/link.py"])


def test_rewrite_restores_the_committed_deps(tmp_path):
    text = (paths.ROOT / "dvc.yaml").read_text()
    damaged = text.replace("      - thesis_lib/geometry.py\n", "", 3)
    assert damaged != text
    fixed = pipeline_deps.rewrite(damaged, pipeline_deps.required())
    assert fixed == text
    assert Path(paths.ROOT / "dvc.yaml").read_text() == text
