"""The real-data experiment (issue 20): the learned sensor scored on held-out scans, the
wall accuracy of the maps, the learned model through ``thesis map`` and ``thesis
fit-sensor --trace``, and the claims built from the tables."""

import inspect
import json

import numpy as np
import pandas as pd
import pytest

from thesis_lib import paths, world
from thesis_lib.experiments import real
from thesis_lib.importers import imperial_nxt
from thesis_lib.mapping import mapfile
from thesis_lib.sonar.model import load_model
from thesis_lib.trace import read_trace


@pytest.fixture(scope="module")
def placed(tmp_path_factory):
    out = tmp_path_factory.mktemp("nxt")
    imperial_nxt.convert(paths.IMPERIAL_NXT, out)
    tr = read_trace(out / imperial_nxt.TRACE_NAME)
    env = world.load_environment(out / imperial_nxt.ENV_FILE)
    h = real.scan_headings(tr.scans, env, "map")
    return out, tr, env, real.placed_scans(tr.scans, h)


@pytest.fixture(scope="module")
def experiment(placed, tmp_path_factory):
    """``thesis real run``'s outputs (one cheap mapper besides Bayes, one sensitivity model)."""
    room = placed[0]
    out = tmp_path_factory.mktemp("real")
    real.run(room / imperial_nxt.TRACE_NAME, room / imperial_nxt.ENV_FILE, out,
             methods=("bayes", "leerecce"), sensitivity_models=("learned",))
    return out


def test_learned_model_beats_polaroid_on_every_held_out_scan(experiment):
    loo = pd.read_csv(experiment / "loo.csv")
    models = {k: load_model(experiment / "loo" / f"model-{k}.json") for k in loo.held_out}
    assert len(loo) == len(models) == 5
    # each held-out model was fitted without its scan's readings
    assert all(m.fit["held_out"] == k and k not in m.fit["scans"] for k, m in models.items())
    assert (loo.train_readings + loo.test_readings).nunique() == 1  # readings split, none lost
    assert (loo.ll_learned > loo.ll_polaroid).all(), loo[["ll_learned", "ll_polaroid"]]
    assert loo.map_ll_learned.mean() > loo.map_ll_polaroid.mean()
    # the endpoint beam is learned (figure 9.3), within the searched grid, and written
    assert loo.endpoint_half_width.between(real.ENDPOINT_GRID[0], real.ENDPOINT_GRID[-1]).all()
    assert [m.endpoint_half_width for m in models.values()] == loo.endpoint_half_width.tolist()
    for col in ("true_within_heldout", "true_within_full", "true_within_polaroid"):
        assert loo[col].between(0, 1).all()


def test_map_command_maps_a_held_out_scan_with_its_model_file(experiment, placed, tmp_path,
                                                               run_cli):
    # `thesis map bayes OTHER --model MODEL` gives the experiment's held-out map accuracy
    env = placed[2]
    loo = pd.read_csv(experiment / "loo.csv")
    for k in (0, 3):
        code, _, err = run_cli(["map", "bayes", experiment / "loo" / f"scan-{k}.jsonl",
                                "--model", experiment / "loo" / f"model-{k}.json", "--out",
                                tmp_path / f"map-{k}.json"])
        assert code == 0, err
        t, m = real.wall_accuracy(mapfile.load_map(tmp_path / f"map-{k}.json"), env)
        assert t == pytest.approx(loo.true_within_heldout[k], abs=1e-5)
        assert m == pytest.approx(loo.mapped_within_heldout[k], abs=1e-5)
    full = load_model(experiment / "sensor_model.json")
    assert full.max_range == 2.67 and full.fit["scans"] == [0, 1, 2, 3, 4]


def test_the_model_file_round_trips_a_learned_model(placed, tmp_path):
    _, _, env, scans = placed
    model, _, _ = real.learn(scans[1:], env, specular=False, endpoint=False)
    model = model.rounded()
    model.save(tmp_path / "model.json")
    assert load_model(tmp_path / "model.json") == model  # max_range 2.67 survives the file


@pytest.mark.slow
def test_notebook_draws_the_experiment_and_writes_its_claims(experiment, placed, tmp_path):
    # notebook 05 runs no importer and no mapper: it reads `thesis real run` and draws
    from thesis_lib.notebooks_run import run_notebook

    built = json.loads((experiment / "claims.json").read_text())
    run_notebook("05_real_data", {"real_dir": str(experiment), "room_dir": str(placed[0]),
                                  "figures": str(tmp_path / "figures"),
                                  "metrics": str(tmp_path / "real.json")},
                 out_dir=tmp_path, html=False)
    claims = json.loads((tmp_path / "real.json").read_text())
    assert claims["claims"] == built["claims"]  # the experiment's claims, unchanged
    assert {c["id"] for c in claims["claims"]} >= {"real.headings", "real.learned-model",
                                                   "real.bayes-walls", "real.loo-mapping"}
    assert all(c["simulated"] is False for c in claims["claims"])
    for name in ("scans.png", "model.png", "maps.png", "sensitivity.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 0
    src = (paths.NOTEBOOKS / "05_real_data.ipynb").read_text()
    assert "imperial_nxt.convert" not in src and "build_map(" not in src


def test_fit_sensor_learns_from_a_trace_and_records_how(placed, tmp_path, run_cli):
    out, _, _, _ = placed
    code, stdout, err = run_cli(["fit-sensor", "--trace", out / imperial_nxt.TRACE_NAME,
                                 "--env", out / imperial_nxt.ENV_FILE, "--out",
                                 tmp_path / "m.json", "--json"])
    assert code == 0, err
    obj = json.loads((tmp_path / "m.json").read_text())
    assert obj["sensor"]["max_range"] == 2.67  # the trace header's no-echo range
    assert obj["sensor"]["endpoint_half_width"] in real.ENDPOINT_GRID  # learned
    assert obj["specular"]["ka"] < 12  # a wide beam: outside the Polaroid's 12-20 search
    assert obj["fit"]["headings"] == "map" and len(obj["fit"]["headings_deg"]) == 5
    assert obj["fit"]["scans"] == [0, 1, 2, 3, 4] and "placement" in obj["fit"]
    assert json.loads(stdout)["readings"] > 500
    code, _, err = run_cli(["fit-sensor", "--trace", out / imperial_nxt.TRACE_NAME,
                            "--out", tmp_path / "n.json"])
    assert code == 2 and "--env" in err


def test_the_experiment_uses_the_mapper_registry_not_a_command():
    src = inspect.getsource(real)
    assert "thesis_lib.commands" not in src and "registry.build_map(" in src
    assert "import_module" not in src  # no dispatch of its own (tests/test_registry.py)


def _tables(ll_learned=(-3.0, -3.0), true_within=0.7, mapped_within=0.9,
            heldout=(0.20, 0.30), full=(0.21, 0.29)):
    headings = pd.DataFrame({"difference_deg": [1.0, -2.0]})
    loo = pd.DataFrame({"ll_learned": ll_learned, "ll_polaroid": [-4.0, -4.0],
                        "map_ll_learned": ll_learned, "map_ll_polaroid": [-4.0, -4.0],
                        "true_within_heldout": heldout, "true_within_full": full,
                        "mapped_within_heldout": [0.9, 0.9], "mapped_within_full": [0.9, 0.9]})
    maps = pd.DataFrame([{"method": "bayes", "variant": v, "quality": 0.8,
                          "true_within_5cm": true_within, "mapped_within_5cm": mapped_within}
                         for v in ("full-polaroid", "bayes-only-full-learned")])
    return headings, loo, maps


def _verdicts(**kw):
    return {c.id: c.verdict for c in real.claims(*_tables(**kw))}


def test_claims_follow_the_tables():
    v = _verdicts()
    assert v["real.learned-model"] == "holds" and v["real.bayes-walls"] == "holds"
    assert v["real.loo-mapping"] == "holds" and v["real.headings"] == "holds"
    assert _verdicts(ll_learned=(-3.0, -4.5))["real.learned-model"] == "partly"
    assert _verdicts(ll_learned=(-5.0, -5.0))["real.learned-model"] == "fails"
    assert _verdicts(true_within=0.59)["real.bayes-walls"] == "partly"
    assert _verdicts(true_within=0.5, mapped_within=0.7)["real.bayes-walls"] == "fails"
    assert _verdicts(heldout=(0.20, 0.40))["real.loo-mapping"] == "partly"
    assert all(c.simulated is False for c in real.claims(*_tables()))


def test_wall_accuracy_of_a_map_is_the_quality_measure(placed):
    _, _, env, _ = placed
    exact = mapfile.SonarMap("test", 0, [mapfile.wall(w.a, w.b) for w in env.walls])
    assert real.wall_accuracy(exact, env) == (1.0, 1.0)
    w = env.walls[-1]  # the wall y = 0, mapped 6 cm inside the room
    off = mapfile.SonarMap("test", 0, [mapfile.wall(np.add(w.a, (-0.3, 0.06)),
                                                    np.add(w.b, (0.3, 0.06)))])
    assert real.wall_accuracy(off, env) == (0.0, 0.0)
