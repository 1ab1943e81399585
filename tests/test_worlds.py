"""The world a simulation's echoes come from (issue 18): physical by default on the command
line, the model world unchanged, options that do not fit the world refused."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib import trace, world
from thesis_lib.errors import InputError
from thesis_lib.robot.runs import simulate_run
from thesis_lib.sonar.worlds import MODEL_WORLD, World


def test_the_command_line_simulates_the_physical_world_by_default(tmp_path, run_cli):
    out = tmp_path / "run.jsonl"
    code, _, stderr = run_cli(["simulate", "run", "--env", "walls", "--start", "0",
                               "--steps", "3", "--seed", "0", "--out", out, "--quiet"])
    assert code == 0, stderr
    h = trace.read_trace(out).header
    assert h["world"] == "physical" and h["sonar"]["radius"] == pytest.approx(0.0192)


def test_the_model_world_is_the_first_simulator_byte_for_byte(tmp_path, run_cli):
    """``--world model`` writes exactly what the library's model-world run writes."""
    env = world.load_environment("walls")
    simulate_run(env, 1, 4, 3, tmp_path / "lib.jsonl")
    code, _, stderr = run_cli(["simulate", "run", "--env", "walls", "--start", "1",
                               "--steps", "4", "--seed", "3", "--world", "model",
                               "--out", tmp_path / "cli.jsonl", "--quiet"])
    assert code == 0, stderr
    assert (tmp_path / "cli.jsonl").read_bytes() == (tmp_path / "lib.jsonl").read_bytes()
    assert "world" not in trace.read_trace(tmp_path / "cli.jsonl").header


def test_the_two_worlds_give_different_echoes(tmp_path):
    env = world.load_environment("walls")
    simulate_run(env, 0, 3, 0, tmp_path / "m.jsonl", world=MODEL_WORLD)
    simulate_run(env, 0, 3, 0, tmp_path / "p.jsonl", world=World())
    m, p = trace.read_trace(tmp_path / "m.jsonl"), trace.read_trace(tmp_path / "p.jsonl")
    assert not np.array_equal(np.asarray(m.scans[0].ranges, float),
                              np.asarray(p.scans[0].ranges, float))


@pytest.mark.parametrize("extra, field", [
    (["--model", "data/derived/sensor_model.json"], "--model"),
    (["--can-model", "knife-edge"], "--can-model"),
    (["--world", "model", "--sonar", "radius=0.015"], "--sonar"),
])
def test_an_option_of_the_other_world_is_refused_by_name(tmp_path, run_cli, extra, field):
    out = tmp_path / "run.jsonl"
    code, _, stderr = run_cli(["simulate", "run", "--env", "walls", "--start", "0",
                               "--steps", "2", "--out", out, "--quiet", *extra])
    assert code == 2 and field in stderr and len(stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_world_checks_its_own_fields():
    with pytest.raises(InputError, match="unknown world"):
        World("dream")
    with pytest.raises(InputError, match="can model"):
        World("physical", can_model="knife-edge")
    with pytest.raises(InputError, match="physics"):
        World("model", physics=object())
    assert World("model", can_model="knife-edge").header() == {"can_model": "knife-edge"}


def test_the_world_table_agrees_with_the_chapters_scorecards():
    """``data/derived/worlds`` (the report's comparison) judges the physical world exactly as
    the chapter 7 and 9 scorecards do, and holds a model-world verdict for every claim."""
    import json

    from thesis_lib import paths
    from thesis_lib.experiments import worlds

    df = worlds.load(paths.DERIVED / "worlds")
    card = {}
    for ch in ("ch7", "ch9"):
        for c in json.loads((paths.METRICS / f"{ch}.json").read_text())["claims"]:
            card[c["id"]] = c["verdict"]
    assert len(df) >= 20
    for r in df.itertuples():
        assert card[r.claim] == r.physical, r.claim
        assert r.model in ("holds", "fails", "partly")
        assert (r.physical == r.model) == (str(r.same) == "True")
