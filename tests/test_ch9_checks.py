"""Issue 19's measures: the knife-edge can option of the simulator (9.6.3) and the circle
test's baselines (9.5.3)."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib.experiments import ch9_checks
from thesis_lib.sonar.model import THESIS_MODEL, sharp_edge
from thesis_lib.sonar.simulate import SimulatorParams, Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import parse_environment

CAN_ROOM = {"format": "thesis-environment", "version": 1, "name": "can", "description": "t",
            "features": [{"id": "k", "kind": "cylinder", "center": [1.0, 0.0],
                          "radius": 0.05}]}


def _can_echo(can_model):
    env = parse_environment(CAN_ROOM)
    sonar = Sonar(env, THESIS_MODEL, SimulatorParams(max_bounces=0, can_model=can_model))
    row, col, p, mu, sigma, q = sonar.echo_distributions(np.array([[0.0, 0.0, 0.0]]))
    return p, mu, sigma


def test_knife_edge_cans_echo_as_sharp_edges():
    """Opt-in: a can's facing point (0.95 m away) echoes with the sharp-edge model; the
    default convex-mirror can is several times stronger there (9.6.3)."""
    p, mu, sigma = _can_echo("knife-edge")
    ep, emu, esig = sharp_edge(np.array([0.95]), np.array([0.0]), THESIS_MODEL)
    np.testing.assert_allclose([p[0], mu[0], sigma[0]], [ep[0], emu[0], esig[0]])
    ps, _, _ = _can_echo("surface")
    assert ps[0] > p[0]
    assert SimulatorParams().can_model == "surface"
    with pytest.raises(ValueError):
        SimulatorParams(can_model="wire")


def test_three_scan_baselines_of_decimated_runs():
    """Viewpoints 0.3 m apart: 0.6 m from first to last of three; 1.2 m at n = 2."""
    pose = [np.array([0.3 * k, 0.0, 0.0]) for k in range(7)]
    scans = [Scan(k, float(k), p, p, p, np.zeros(1), np.ones(1)) for k, p in enumerate(pose)]
    np.testing.assert_allclose(ch9_checks.three_scan_baselines(scans), 0.6)
    np.testing.assert_allclose(ch9_checks.three_scan_baselines(scans, 2), 1.2)
    assert len(ch9_checks.three_scan_baselines(scans[:2])) == 0


def test_summary_of_the_sensitivity_table():
    rows = [{"max_baseline": 0.7, "every": n, "run": f"r{k}", "viewpoints": 5,
             "quality": 0.1 * n + k, "features": n, "median_baseline": 0.6 * n}
            for n in (1, 2) for k in (0, 1)]
    s = ch9_checks.summarise_baselines(rows)
    assert [(r["every"], r["runs"], r["quality"], r["features"]) for r in s] == [
        (1, 2, 0.6, 1.0), (2, 2, 0.7, 2.0)]
