"""scripts/ch6_recall_diagnosis.py, the tool behind issue 17's recall measurements, runs
and reports what it promises: per firing unit its score, recalled-goal error and distance
to its training place, and each trial's outcome."""

import importlib.util
import re
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "ch6_recall_diagnosis.py"


def _load():
    spec = importlib.util.spec_from_file_location("ch6_recall_diagnosis", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_the_recall_diagnosis_reports_each_firing_unit_and_each_trial(capsys):
    # 120 training steps as in 6.4: start 0 enters recall mode at step 11 (seed 1)
    assert _load().main(["--seed", "1", "--trials", "0", "--max-steps", "12",
                         "--angles"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("simulated; seed 1: ")
    assert "correct angle index" in out
    steps = [ln for ln in out.splitlines() if re.match(r"^\s*\d+ (orientation|exploration"
                                                      r"|recall)\s+lines \d", ln)]
    assert len(steps) == 12  # --angles: a line per step
    units = re.findall(r"unit \d+ score (\d\.\d\d) goal off (\d+\.\d\d) m trained "
                       r"(\d+\.\d\d) m away", out)
    assert units, "no firing unit was reported at a recall step"
    for score, _goal, _dist in units:
        assert float(score) > 0.6  # only firing units are listed (threshold 6.2.1)
    assert re.search(r"^start 0: (reached at step \d+|not reached in 12 steps)$", out,
                     re.M)


def _load_poses():
    path = SCRIPT.with_name("ch6_placeunit_poses.py")
    spec = importlib.util.spec_from_file_location("ch6_placeunit_poses", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _pose_errors(out_dir):
    """Largest position error (m) of the map-maker's pose over every visit's scans."""
    import numpy as np

    from thesis_lib import trace
    from thesis_lib.experiments.ch6 import to_world

    worst = 0.0
    for path in sorted(Path(out_dir, "traces").glob("visit-*.jsonl")):
        scans = trace.read_trace(path).scans
        start = scans[0].true_pose
        for s in scans:
            est = to_world(np.asarray(s.pose[:2], float)[None], start)[0]
            worst = max(worst, float(np.hypot(*(est - np.asarray(s.true_pose[:2])))))
    return worst


@pytest.mark.slow
def test_the_place_unit_script_gives_the_map_maker_true_poses_only_when_asked(tmp_path,
                                                                             capsys):
    mod = _load_poses()
    steps = ["--steps", "10", "10", "6", "6"]
    assert mod.main(["--poses", "perfect", "--out", str(tmp_path / "p"), *steps]) == 0
    assert mod.main(["--poses", "ekf", "--out", str(tmp_path / "e"), *steps]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("simulated; seed 1, poses perfect: ")
    assert out[1].startswith("simulated; seed 1, poses ekf: ")
    assert _pose_errors(tmp_path / "p") < 1e-3  # the true poses
    assert _pose_errors(tmp_path / "e") > 0.01  # the encoders drift
