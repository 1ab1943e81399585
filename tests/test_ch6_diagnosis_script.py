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
