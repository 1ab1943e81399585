"""Lee and Recce's circle-test baseline (9.5.3, figure 4.4): the sensitivity table of
issue 19.

The thesis says the map-maker "requires scans from three closely-spaced viewpoints" and,
at n = 2 (60 cm steps), "does not detect a single feature" (9.5.3). The circle test's
maximum baseline (:attr:`~thesis_lib.mapping.leerecce.LeeRecceParams.max_baseline`) is
our value; :func:`baseline_sensitivity` shows how the n = 1 and n = 2 maps of figure 9.14
depend on it (``thesis ch9 baselines``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from thesis_lib import trace
from thesis_lib.experiments.ch9 import Ch9Params, decimate, evaluate_run, find_runs
from thesis_lib.experiments.tables import write_csv
from thesis_lib.mapping.leerecce import LeeRecceParams
from thesis_lib.mapping.quality import make_journeys
from thesis_lib.world import Environment, load_environment

BASELINES = (0.6, 0.65, 0.7, 0.8, 1.0, math.inf)  # m, maxima of the sensitivity table
SENSITIVITY_COLUMNS = ("max_baseline", "every", "runs", "quality", "features",
                       "median_baseline")


# ---- 1. Lee and Recce's viewpoint spacing ------------------------------------------------------
def three_scan_baselines(scans, every: int = 1) -> np.ndarray:
    """Distances (m) between the first and last of every three consecutive viewpoints of
    ``decimate(scans, every)``: the circle test's baselines."""
    used = decimate(scans, every)
    pos = np.array([np.asarray(s.best_pose, float)[:2] for s in used]).reshape(-1, 2)
    if len(pos) < 3:
        return np.zeros(0)
    return np.hypot(*(pos[2:] - pos[:-2]).T)


def baseline_sensitivity(runs: list[tuple[str, list]], env: Environment, *,
                         baselines=BASELINES, everies=(1, 2), vmax: int | None = None,
                         params: Ch9Params | None = None) -> list[dict]:
    """Lee and Recce's mean quality over viewpoints 1-``vmax`` and features at viewpoint
    ``vmax`` (default: the most decimated run's length) for each maximum baseline and n.

    ``runs``: ``(run name, scans)`` of one room. One row per (max baseline, n, run)."""
    params = params or Ch9Params()
    journeys = make_journeys(env)
    if vmax is None:
        vmax = min(len(decimate(sc, max(everies))) for _, sc in runs)
    rows = []
    for mb in baselines:
        lrp = replace(LeeRecceParams(), max_baseline=float(mb))
        for n in everies:
            for name, scans in runs:
                res = evaluate_run(env.name, name, decimate(scans, n)[:vmax], env, journeys,
                                   1, ("leerecce",), params, leerecce_params=lrp)
                q = [r["quality"] for r in res.rows]
                base = three_scan_baselines(scans, n)
                rows.append({"max_baseline": mb, "every": n, "run": name,
                             "viewpoints": vmax, "quality": float(np.mean(q)),
                             "features": int(res.rows[-1]["features"]),
                             "median_baseline": float(np.median(base)) if len(base) else
                             math.nan})
    return rows


def summarise_baselines(rows: list[dict]) -> list[dict]:
    """Mean over runs of :func:`baseline_sensitivity` per (max baseline, n)."""
    out = []
    keys = sorted({(r["max_baseline"], r["every"]) for r in rows})
    for mb, n in keys:
        g = [r for r in rows if r["max_baseline"] == mb and r["every"] == n]
        out.append({"max_baseline": mb, "every": n, "runs": len(g),
                    "quality": round(float(np.mean([r["quality"] for r in g])), 4),
                    "features": round(float(np.mean([r["features"] for r in g])), 2),
                    "median_baseline": round(float(np.median([r["median_baseline"]
                                                              for r in g])), 3)})
    return out


def run_baselines(runs_dir: str | Path, out: str | Path, *, room: str = "empty",
                  runs_per_room: int = 10, baselines=BASELINES) -> list[dict]:
    """:func:`baseline_sensitivity` over the first ``runs_per_room`` runs of ``room`` in
    ``runs_dir/ROOM/*.jsonl``; writes the summary table (:data:`SENSITIVITY_COLUMNS`,
    ``max_baseline`` empty = no maximum) to ``out`` and returns it."""
    env = load_environment(room)
    runs = [(Path(p).stem, trace.read_trace(p).scans)
            for _, p in find_runs(runs_dir, (room,), runs_per_room)]
    table = summarise_baselines(baseline_sensitivity(runs, env, baselines=baselines))
    write_csv(Path(out), table, SENSITIVITY_COLUMNS)
    return table


__all__ = ["BASELINES", "three_scan_baselines", "baseline_sensitivity", "summarise_baselines",
           "run_baselines"]
