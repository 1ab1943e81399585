"""Beyond the thesis (9.7.1): do the chapter 9 maps improve when localisation joins the
Bayesian search, and do the Bayes-over-Lee-and-Recce verdicts change?

Over the runs of figure 9.13 (the localised traces ``ROOM/run-NN.jsonl`` of the ch9 grid,
which hold each scan's ``odometry``, Lee and Recce's EKF ``pose`` and the simulator's
``true_pose``), :func:`run_localise` places the first ``n`` scans of every run four ways:

- ``odometry``: the encoders alone;
- ``ekf``: Lee and Recce's localisation (4.5.5; the figure 9.13 grid's input, 9.4.2): the
  trace's ``pose``, or, in a trace without poses, the EKF run over it here;
- ``joint``: :func:`thesis_lib.mapping.bayes.localise.localise` from odometry alone (the
  EKF's poses are removed first), the poses estimated with the map;
- ``true``: the simulator's poses (an upper bound no robot has);

and builds both mappers' maps from each (the joint estimate's own map for Bayes; Lee and
Recce's map-maker fed the joint poses). It writes ``localise.csv``: per room, run, poses,
method and scan count, the map quality (4.5.6), the wall accuracy
(:func:`thesis_lib.mapping.quality.wall_accuracy`, 5 cm: the fraction of the true walls'
length within 5 cm of a mapped wall, and of the mapped walls' length within 5 cm of a true
wall) and the pose error against ``true_pose`` (mean and maximum position error, m; mean
heading error, rad) over the scans used; and ``summary.json``. Timings go to a separate
file only when asked (they differ between identical runs). The runs are simulated in
the physical world (:mod:`thesis_lib.sonar.physics`; the model world's copies in
``data/derived/model-world/``), and the mappers use the sensor model fitted to that world's
calibration: the claims say they are simulated.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from thesis_lib import trace
from thesis_lib.claims import Claim, verdict
from thesis_lib.errors import InputError
from thesis_lib.experiments.ch9 import find_runs
from thesis_lib.experiments.runs import run_tasks
from thesis_lib.experiments.stats import paired_test
from thesis_lib.experiments.tables import write_csv
from thesis_lib.jsonio import write_json
from thesis_lib.mapping import bayes
from thesis_lib.mapping.bayes import localise
from thesis_lib.mapping.ekf import localise as ekf_localise
from thesis_lib.mapping.ekf import pose_errors
from thesis_lib.mapping.leerecce import LeeRecceMapper
from thesis_lib.mapping.quality import assess, make_journeys, wall_accuracy
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel
from thesis_lib.world import Environment, load_environment

POSES = ("odometry", "ekf", "joint", "true")
METHODS = ("bayes", "leerecce")
COUNTS = (20, 40, 60, 100)  # scan counts (the run's last scan is the largest)
COLUMNS = ("room", "run", "poses", "method", "scans", "quality", "true_within",
           "mapped_within", "features", "walls", "pose_error_mean", "pose_error_max",
           "heading_error_mean")
TIMING_COLUMNS = ("room", "run", "scans", "seconds", "maps_built")
TOLERANCE = 0.05  # m, wall accuracy (the lead's measure)


@dataclass(frozen=True)
class LocaliseExperimentParams:
    """Settings of the experiment."""

    rooms: tuple[str, ...] = ("empty", "walls", "columns")  # figure 9.13
    runs_per_room: int = 10
    counts: tuple[int, ...] = COUNTS
    target_count: int = 60  # the scan count the targets are stated at

    def __post_init__(self):
        if self.runs_per_room < 1:
            raise InputError("must be at least 1", field="--runs-per-room")
        if not self.counts or min(self.counts) < 1:
            raise InputError("scan counts must be positive integers", field="--counts")
        if not self.rooms:
            raise InputError("no rooms given", field="--rooms")


@dataclass
class _At:
    """A scan placed at a chosen pose (what the mappers read)."""

    best_pose: np.ndarray
    angles: np.ndarray
    ranges: np.ndarray


def _walls(features: list[dict]):
    w = [f for f in features if f["kind"] == "wall"]
    return (np.array([f["a"] for f in w], float).reshape(-1, 2),
            np.array([f["b"] for f in w], float).reshape(-1, 2))


def _row(base: dict, smap, env: Environment, journeys, poses, truth) -> dict:
    a, b = _walls(smap.features)
    true_within, mapped_within = wall_accuracy(env, a, b, tolerance=TOLERANCE)
    pe, he = pose_errors(poses, truth)
    q = assess(smap, env, journeys)
    return dict(base, quality=q["quality"], true_within=true_within,
                mapped_within=mapped_within, features=len(smap.features), walls=len(a),
                pose_error_mean=float(pe.mean()), pose_error_max=float(pe.max()),
                heading_error_mean=float(he.mean()))


def evaluate_run(room: str, run: str, scans: list, env: Environment, journeys,
                 params: LocaliseExperimentParams = LocaliseExperimentParams(),
                 model: SensorModel = THESIS_MODEL,
                 localise_params: localise.LocaliseParams | None = None
                 ) -> tuple[list[dict], list[dict]]:
    """Every pose source and both mappers on the first ``n`` scans of one run, for each
    scan count; returns ``(rows, timing rows)``."""
    if any(s.true_pose is None for s in scans):
        raise InputError("a scan has no true_pose (the experiment needs simulated runs)",
                         field="true_pose")
    if all(s.pose is not None for s in scans):
        ekf_poses = np.array([s.pose for s in scans])
    else:  # an unlocalised run: the EKF now, as `thesis localise` would
        ekf_poses = ekf_localise(scans).poses
    rows, timing = [], []
    counts = sorted({min(c, len(scans)) for c in params.counts})
    for n in counts:
        used = scans[:n]
        truth = np.array([s.true_pose for s in used])
        odo_only = [dataclasses.replace(s, pose=None) for s in used]
        t0 = time.perf_counter()
        est = localise.localise(odo_only, model=model, params=localise_params)
        timing.append({"room": room, "run": run, "scans": n,
                       "seconds": time.perf_counter() - t0, "maps_built": est.maps_built})
        sources = {"odometry": np.array([s.odometry for s in used]),
                   "ekf": ekf_poses[:n],
                   "joint": est.poses, "true": truth}
        for name in POSES:
            poses = sources[name]
            placed = [_At(np.asarray(p, float), s.angles, s.ranges)
                      for s, p in zip(used, poses, strict=True)]
            base = {"room": room, "run": run, "poses": name, "scans": n}
            smap = (est.sonar_map if name == "joint"
                    else bayes.build(placed, model=model).sonar_map)
            rows.append(_row(dict(base, method="bayes"), smap, env, journeys, poses, truth))
            lr = LeeRecceMapper()
            for s in placed:
                lr.add_scan(s.best_pose, s.angles, s.ranges)
            rows.append(_row(dict(base, method="leerecce"), lr.to_map(), env, journeys,
                             poses, truth))
    return rows, timing


def run_localise(runs_dir: str | Path, out_dir: str | Path,
                 params: LocaliseExperimentParams = LocaliseExperimentParams(), *,
                 model_path: str | None = None, progress: bool = False,
                 timing_path: str | Path | None = None) -> dict:
    """The experiment over ``runs_dir/ROOM/*.jsonl`` (one process); writes ``out_dir``
    (``localise.csv``, ``summary.json``) and returns the summary (with ``seconds``)."""
    from thesis_lib.sonar.model import load_default_model

    runs = find_runs(runs_dir, params.rooms, params.runs_per_room)
    rooms = tuple(dict.fromkeys(params.rooms))
    envs = {r: load_environment(r) for r in rooms}
    traces = [(room, p, trace.read_trace(p)) for room, p in runs]  # fail early on bad input
    journeys = {r: make_journeys(e) for r, e in envs.items()}
    model = load_default_model(model_path)
    t0 = time.perf_counter()

    def one(task):
        room, p, tr = task
        return evaluate_run(room, p.stem, tr.scans, envs[room], journeys[room], params, model)

    done = run_tasks(one, traces, desc="ch9 localise", unit="run", progress=progress)
    rows = [row for run_rows, _ in done for row in run_rows]
    timing = [row for _, run_timing in done for row in run_timing]
    elapsed = time.perf_counter() - t0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "localise.csv", rows, COLUMNS)
    if timing_path is not None:
        write_csv(Path(timing_path), timing, TIMING_COLUMNS)
    summary = {"experiment": "ch9 localise (9.7.1, beyond the thesis)",
               "params": {k: list(v) if isinstance(v, tuple) else v
                          for k, v in asdict(params).items()},
               "localise": {k: v for k, v in asdict(localise.DEFAULT_LOCALISE).items()
                            if k != "arne"},
               "model": model_path or "default", "rows": len(rows),
               "runs": [f"{room}/{p.stem}" for room, p, _ in traces], "simulated": True}
    write_json(out / "summary.json", summary)
    return summary | {"seconds": round(elapsed, 3)}


# ---- reading the table and the claims --------------------------------------------------------
def load_table(data_dir: str | Path):
    """The ``localise.csv`` DataFrame of a :func:`run_localise` folder."""
    import pandas as pd

    path = Path(data_dir) / "localise.csv"
    if not path.exists():
        raise InputError("missing localise.csv (run `thesis ch9 localise` first)", path=path)
    return pd.read_csv(path, keep_default_na=True)


def summary_table(df, scans: int):
    """Means over runs at ``scans``: one row per pose source and method."""
    d = df[df["scans"] == scans]
    cols = ["quality", "true_within", "mapped_within", "pose_error_mean", "heading_error_mean"]
    return d.groupby(["poses", "method"], sort=False)[cols].mean().reindex(
        [(p, m) for p in POSES for m in METHODS]).reset_index()


ALPHA = 0.05


def claims(df, params: LocaliseExperimentParams = LocaliseExperimentParams(),
           world: str = "physical") -> list[Claim]:
    """The issue's targets and the verdict question, as claims (simulated data; ``world``:
    the world the runs were simulated in, a trace header's ``world``, for the notes)."""
    n = params.target_count
    d = df[df["scans"] == n]
    if d.empty:
        raise InputError(f"no rows at {n} scans", field="scans")
    b = d[d["method"] == "bayes"].set_index(["room", "run", "poses"])
    if world == "model":
        note = ("Simulated in the model world: the runs come from the chapter 8 model, which "
                "is also the mapper's sensor model, so the sonar likelihood is exact here; on "
                "real sonar it is not.")
    else:
        note = ("Simulated in the physical world (echoes computed from acoustics): the sonar "
                "likelihood of the poses and the map is the model fitted to that world's "
                "calibration, not the world's own, as on a real robot.")
    err = {p: b.xs(p, level="poses")["pose_error_mean"] for p in POSES}
    j, e = float(err["joint"].mean()), float(err["ekf"].mean())
    o = float(err["odometry"].mean())
    wins = int((err["joint"] < err["ekf"]).sum())
    out = [Claim("ch9.localise-pose-error",
                 "Joint estimation of poses and map (9.7.1) from odometry alone gives a mean "
                 "pose error of at most 0.05 m, at most half the EKF's",
                 "9.7.1 (proposed, not done in the thesis)", "not done",
                 f"mean position error over {n} scans of {len(err['joint'])} runs: joint "
                 f"{j:.3f} m, EKF {e:.3f} m, odometry {o:.3f} m; joint better than the EKF "
                 f"on {wins} runs",
                 "mean over runs of each run's mean position error against true_pose",
                 verdict(j <= 0.05 and j <= 0.5 * e), notes=note)]
    tw = b.xs("joint", level="poses")["true_within"]
    mw = b.xs("joint", level="poses")["mapped_within"]
    tw_ekf = b.xs("ekf", level="poses")["true_within"]
    tw_true = b.xs("true", level="poses")["true_within"]
    out.append(Claim("ch9.localise-walls-covered",
                     f"With joint estimation the Bayesian map covers at least 0.6 of the true "
                     f"wall length within 5 cm at {n} scans",
                     "9.7.1 (beyond the thesis)", "not done",
                     f"mean {float(tw.mean()):.3f} (EKF poses {float(tw_ekf.mean()):.3f}, "
                     f"true poses {float(tw_true.mean()):.3f})",
                     "wall_accuracy(tolerance=0.05), mean over runs",
                     verdict(float(tw.mean()) >= 0.6), notes=note))
    mw_true = b.xs("true", level="poses")["mapped_within"]
    out.append(Claim("ch9.localise-walls-true",
                     f"With joint estimation at least 0.7 of the mapped wall length lies within "
                     f"5 cm of a true wall at {n} scans",
                     "9.7.1 (beyond the thesis)", "not done",
                     f"mean {float(np.nanmean(mw)):.3f} (true poses "
                     f"{float(np.nanmean(mw_true)):.3f})",
                     "wall_accuracy(tolerance=0.05), mean over runs with mapped walls",
                     verdict(float(np.nanmean(mw)) >= 0.7), notes=note))
    # the verdicts: Bayes > Lee and Recce per room, with EKF poses and with joint poses
    parts, changed = [], 0
    for room in params.rooms:
        dr = d[d["room"] == room]
        res = {}
        for p in ("ekf", "joint"):
            x = dr[dr["poses"] == p].pivot(index="run", columns="method", values="quality")
            t = paired_test(x["bayes"], x["leerecce"])
            res[p] = (t["p_greater"] < ALPHA, t)
        changed += res["ekf"][0] != res["joint"][0]
        parts.append(f"{room}: EKF bayes {res['ekf'][1]['mean_a']:.3f} vs L&R "
                     f"{res['ekf'][1]['mean_b']:.3f} (p {res['ekf'][1]['p_greater']:.3g}), "
                     f"joint bayes {res['joint'][1]['mean_a']:.3f} vs L&R "
                     f"{res['joint'][1]['mean_b']:.3f} (p {res['joint'][1]['p_greater']:.3g})")
    out.append(Claim("ch9.localise-verdicts",
                     f"The Bayes-over-Lee-and-Recce verdicts (quality at {n} scans, per room) "
                     "are the same with joint poses as with the EKF's",
                     "9.5.2, figure 9.13; 9.7.1", "Bayes higher than Lee and Recce",
                     "; ".join(parts) + f"; {changed} of {len(params.rooms)} verdicts change",
                     f"one-sided paired Wilcoxon bayes > L&R over runs, alpha {ALPHA}",
                     verdict(changed == 0), notes=note))
    return out


def mean_or_nan(values) -> float:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan
