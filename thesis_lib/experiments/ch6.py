"""The three experiments of section 6.4, simulated with the project's ARNE.

- :func:`water_maze` -- training exploration, then a trial from each test start (figure
  6.5; the thesis: all 6 reached, 14.7 +- 7.0 steps), with the measures water-maze
  researchers use and a larger set of test starts;
- :func:`quality_experiment` -- map quality with and without the hippocampus over 10
  consecutive runs in ``columns`` (figure 6.6), with a paired test per time step;
- :func:`place_unit_experiment` -- place units over four visits to two rooms (figure 6.7;
  the thesis: 186 trained, 94 / 90 / 2, 107 active on both visits, all but 2 coding a
  single location), with Skaggs information, sparsity and population-vector correlation.

Each function takes an output folder and writes its tables (CSV), its summary (JSON) and
its simulated traces there; the same arguments give the same bytes.
"""

from __future__ import annotations

import copy
import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from thesis_lib import geometry, trace
from thesis_lib.experiments.runs import Progress, child_seeds, progress_bar
from thesis_lib.hippocampus.control import ControlParams, replay_scans, run_session
from thesis_lib.hippocampus.modes import RECALL
from thesis_lib.hippocampus.place import Hippocampus, HippocampusParams
from thesis_lib.jsonio import write_json
from thesis_lib.mapping.grid import FREE, Grid
from thesis_lib.mapping.quality import make_journeys, map_quality
from thesis_lib.sonar.worlds import World
from thesis_lib.world import load_environment

THESIS = {
    "watermaze": {"trials": 6, "reached": 6, "mean_steps": 14.7, "sd_steps": 7.0,
                  "train_steps": 120},
    "placeunits": {"trained": 186, "only_a": 94, "only_b": 90, "both": 2,
                   "active_both_visits": 107, "not_single_location": 2},
}


def _write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as f:
        if not rows:
            f.write("")
            return
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(v) for k, v in r.items()})


def _fmt(v):
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    if isinstance(v, (np.floating,)):
        return _fmt(float(v))
    return v


def _mean_sd(x) -> tuple[float | None, float | None]:
    x = np.asarray(x, float)
    if len(x) == 0:
        return None, None
    return float(x.mean()), (float(x.std(ddof=1)) if len(x) > 1 else 0.0)


def to_world(points, start) -> np.ndarray:
    """Map-maker frame (the start pose) to room coordinates (m)."""
    return geometry.to_world(start, np.asarray(points, float).reshape(-1, 2))


# ==== the water maze (6.4, figure 6.5) ======================================================
@dataclass(frozen=True)
class WaterMazeParams:
    """Settings of the water-maze experiment."""

    train_steps: int = 120  # training exploration (6.4)
    max_steps: int = 60  # a test trial ends unreached after this many steps: our choice
    train_at_goal: bool = True  # training begins under the camera: our choice (see notes)
    train_start_index: int = 0  # else from this start pose of the room
    extra_starts: int = 24  # the larger set of test starts (the issue: at least 24)
    extra_clearance: tuple[float, float] = (0.35, 0.55)  # m from the walls, like the 6
    extra_goal_distance: float = 1.0  # m, extra starts at least this far from the goal
    control: ControlParams = field(default_factory=ControlParams)
    hippocampus: HippocampusParams = field(default_factory=HippocampusParams)
    world: World = field(default_factory=World)  # where the echoes come from (issue 18)


def extra_starts(env, n: int, seed: int, clearance=(0.35, 0.55),
                 goal_distance: float = 1.0) -> list[tuple[float, float, float]]:
    """``n`` test starts spread round the room: free cells of the ideal map between
    ``clearance`` (m) from every feature, farthest-point sampled, random headings."""
    ideal = env.ideal_grid()
    c = ideal.centres()[(ideal.marks == FREE).ravel()]
    d = env.distance_to_features(c)
    ok = (d >= clearance[0]) & (d <= clearance[1])
    if env.goal is not None:
        ok &= np.hypot(*(c - np.asarray(env.goal)).T) >= goal_distance
    c = c[ok]
    if len(c) == 0:
        return []
    first = int(np.argmin(np.hypot(*(c - np.asarray(env.starts[0][:2] if env.starts
                                                        else c[0])).T)))
    chosen = [first]
    dist = np.hypot(*(c - c[first]).T)
    while len(chosen) < min(n, len(c)):
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.hypot(*(c - c[k]).T))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 6, 4]))
    heads = rng.uniform(-np.pi, np.pi, len(chosen))
    return [(float(c[k, 0]), float(c[k, 1]), float(h)) for k, h in zip(chosen, heads,
                                                                         strict=True)]


def angle_error(phi: float, start, train_phi: float, train_start) -> float:
    """Error (rad, wrapped) of a trial's rotational angle ``phi``: the stored maps have the
    orientation ``train_phi - theta_train``, so the correct angle is
    ``train_phi + theta_start - theta_train`` (6.3, 6.1.3)."""
    return float(geometry.wrap_angle(phi - (train_phi + start[2] - train_start[2])))


def trial_measures(res, goal, start, train_phi: float | None = None,
                   train_start=None) -> dict:
    """Steps, path length, Gallagher proximity and heading errors of one test trial.

    Gallagher proximity: the mean distance (m) from the goal of the robot's true
    position at every step (start included, the final position added). Initial heading
    error: the angle (rad) between the first forward displacement and the direction to
    the goal from the start; at recall: the same for the first goal-directed step.
    """
    goal = np.asarray(goal, float)
    pos = np.vstack([res.true_poses[:, :2], res.path[-1:]]) if len(res.true_poses) else \
        res.path[-1:]
    proximity = float(np.hypot(*(pos - goal).T).mean())
    init_err = None
    moved = np.flatnonzero(np.hypot(*(res.path - res.path[0]).T) > 0.05)
    if len(moved):
        v = res.path[moved[0]] - res.path[0]
        g = goal - res.path[0]
        init_err = abs(float(geometry.wrap_angle(np.arctan2(v[1], v[0]) - np.arctan2(g[1],
                                                                                  g[0]))))
    recall_err = None
    recall_step = None
    for k, info in enumerate(res.infos):
        if info.mode == RECALL and recall_step is None:
            recall_step = k
        if info.goal_directed and k + 1 < len(res.true_poses):
            p0, p1 = res.true_poses[k, :2], res.true_poses[k + 1, :2]
            v, g = p1 - p0, goal - p0
            if np.hypot(*v) > 0.02:
                recall_err = abs(float(geometry.wrap_angle(np.arctan2(v[1], v[0])
                                                           - np.arctan2(g[1], g[0]))))
                break
    # the first recalled goal, in room coordinates through the true start (for judging)
    goal_error = None
    recalled_goals = 0
    for info in res.infos:
        if info.goal_estimate is not None:
            g = to_world(info.goal_estimate[None], start)[0]
            if goal_error is None:
                goal_error = float(np.hypot(*(g - goal)))
            recalled_goals += 1
    locked = final = None
    if train_phi is not None and recall_step is not None:
        locked = abs(angle_error(res.infos[recall_step].phi, start, train_phi, train_start))
        # recall mode may revise the angle (ControlParams.recall_search): the last one used
        final = abs(angle_error(res.infos[-1].phi, start, train_phi, train_start))
    directed = [k for k, i in enumerate(res.infos) if i.goal_directed]
    # the goal was reached by a goal-directed move: the last move made was one
    by_goal_move = bool(res.goal_step is not None and directed
                        and directed[-1] == res.goal_step - 1)
    # ... and that move headed for a search point round the recalled goal (search_points)
    in_search = bool(by_goal_move and res.infos[directed[-1]].searching)
    searched = sum(bool(i.searching) for i in res.infos)
    return {"reached": res.goal_step is not None,
            "steps": res.goal_step if res.goal_step is not None else len(res.infos),
            "goal_directed_arrival": by_goal_move, "goal_directed_steps": len(directed),
            "arrival_in_search": in_search, "search_steps": searched,
            "recalled_goal_error": goal_error, "steps_with_recalled_goal": recalled_goals,
            "locked_angle_error": locked, "final_angle_error": final,
            "path_length": res.path_length, "proximity": proximity,
            "initial_heading_error": init_err, "recall_step": recall_step,
            "recall_heading_error": recall_err,
            "start_distance": float(np.hypot(*(np.asarray(start[:2]) - goal)))}


def water_maze(env_name, seed: int, out_dir, params: WaterMazeParams | None = None, *,
               progress: bool = False, extra: bool = True) -> dict:
    """The water-maze task (6.4, figure 6.5) in ``env_name``; writes ``out_dir``.

    Training: ``train_steps`` time steps with an empty hippocampus (under the camera at
    first, with ``train_at_goal``). Tests: from each of the room's ``starts`` (and, with
    ``extra``, the larger set), each trial starting from the hippocampus as training left
    it, until the camera sees ARNE or ``max_steps`` pass. Returns the summary (cli.md keys
    first) that is also written to ``out_dir/watermaze.json``.
    """
    params = params or WaterMazeParams()
    env = load_environment(env_name)
    if env.goal is None or not env.starts:
        from thesis_lib.errors import InputError

        raise InputError("the water maze needs a 'goal' and 'starts'", path=env.path,
                         field="goal" if env.goal is None else "starts")
    out = Path(out_dir)
    tdir = out / "traces"
    hip = Hippocampus(params.hippocampus)
    seeds = child_seeds(int(seed), 2 + len(env.starts) + params.extra_starts)
    train_start = ((env.goal[0], env.goal[1], 0.0) if params.train_at_goal
                   else env.starts[params.train_start_index])
    with progress_bar(params.train_steps, "training", unit="step", enabled=progress) as bar:
        train = run_session(env, train_start, hip, params.train_steps, seeds[0],
                            params=params.control, world=params.world,
                            trace_path=tdir / "train.jsonl",
                            header_extra={"experiment": "watermaze", "phase": "training"},
                            on_step=bar.callback)
    starts = [("thesis", k, tuple(s)) for k, s in enumerate(env.starts)]
    if extra and params.extra_starts:
        more = extra_starts(env, params.extra_starts, seed, params.extra_clearance,
                            params.extra_goal_distance)
        starts += [("extra", k, s) for k, s in enumerate(more)]
    rows, trials, snapshot = [], [], None
    bar = Progress(len(starts), "trials", "step", progress)
    for n, (kind, k, st) in enumerate(starts):
        snap = {}

        def grab(step, info, system, _snap=snap, _st=st):
            if not _snap and info.mode == RECALL and (len(system.overlay.lines)
                                                      or len(system.overlay.cells)):
                _snap.update(recall_snapshot(system, _st, step))

        path = tdir / (f"test-{k:02d}.jsonl" if kind == "thesis" else f"extra-{k:02d}.jsonl")
        res = run_session(env, st, copy.deepcopy(hip), params.max_steps, seeds[2 + n],
                          params=params.control, world=params.world, stop_at_goal=True,
                          trace_path=path,
                          header_extra={"experiment": "watermaze", "phase": "test",
                                        "set": kind, "start": k}, on_step=grab)
        m = trial_measures(res, env.goal, st, train.system.phi, train_start)
        row = {"set": kind, "start": k, "x": st[0], "y": st[1], "theta": st[2], **m}
        rows.append(row)
        if kind == "thesis":
            trials.append({"start": k, "reached": m["reached"], "steps": m["steps"],
                           "path_length": m["path_length"], "proximity": m["proximity"],
                           "initial_heading_error": m["initial_heading_error"],
                           "recall_heading_error": m["recall_heading_error"],
                           "goal_directed_arrival": m["goal_directed_arrival"],
                           "arrival_in_search": m["arrival_in_search"],
                           "recalled_goal_error": m["recalled_goal_error"],
                           "locked_angle_error": m["locked_angle_error"],
                           "final_angle_error": m["final_angle_error"],
                           "path": res.path.round(4).tolist()})
            if (snapshot is None or snapshot.get("set") == "extra") and snap:
                snapshot = dict(snap, set="thesis", start_index=k)
        elif snapshot is None and snap:  # figure 6.3 from a further start if need be
            snapshot = dict(snap, set="extra", start_index=k)
        bar.update()
    bar.close()
    _write_csv(out / "trials.csv", rows)
    summary = summarise_water_maze(rows, trials, train, hip, params, env)
    summary["training_path"] = train.path.round(4).tolist()
    summary["recall_example"] = snapshot
    write_json(out / "watermaze.json", summary)
    return summary


def summarise_water_maze(rows, trials, train, hip, params, env) -> dict:
    """The cli.md summary (trials, reached, mean_steps, sd_steps) and added keys."""
    th = [r for r in rows if r["set"] == "thesis"]
    ok = [r["steps"] for r in th if r["reached"]]
    mean, sd = _mean_sd(ok)
    summary = {"trials": [{"start": t["start"], "reached": t["reached"], "steps": t["steps"]}
                          for t in trials],
               "reached": len(ok), "mean_steps": mean, "sd_steps": sd}
    ex = [r for r in rows if r["set"] == "extra"]
    ex_ok = [r["steps"] for r in ex if r["reached"]]
    em, es = _mean_sd(ex_ok)

    def measure(rs, key):
        v = [r[key] for r in rs if r[key] is not None]
        return _mean_sd(v)

    def honest(rs) -> dict:
        """Every success by a goal-directed move? Recalled goals and locked angles."""
        reached = [r for r in rs if r["reached"]]
        ge = [r["recalled_goal_error"] for r in rs if r["recalled_goal_error"] is not None]
        la = [r["locked_angle_error"] for r in rs if r["locked_angle_error"] is not None]
        return {"reached_by_goal_directed_move": sum(r["goal_directed_arrival"]
                                                     for r in reached),
                "reached_in_search": sum(bool(r.get("arrival_in_search")) for r in reached),
                "trials_recalling_a_goal": len(ge),
                "recalled_goal_within_0_2m": sum(e <= 0.2 for e in ge),
                "recalled_goal_error": dict(zip(("mean", "sd"), _mean_sd(ge), strict=True)),
                "trials_locking_an_angle": len(la),
                "locked_angle_within_11_25deg": sum(e <= np.radians(11.25) + 1e-9
                                                    for e in la),
                "final_angle_within_11_25deg": sum(
                    r["final_angle_error"] <= np.radians(11.25) + 1e-9 for r in rs
                    if r.get("final_angle_error") is not None)}

    summary.update({
        "environment": env.name, "train_steps": params.train_steps,
        "checks": honest(th), "extra_checks": honest(ex),
        "camera_radius": params.control.camera.radius if params.control.camera.radius
        is not None else env.goal_radius,
        "max_steps": params.max_steps, "units_trained": hip.trained,
        "units_with_goal": int(np.isfinite(hip.goals).all(axis=1).sum()) if hip.trained
        else 0,
        "training_goal_step": train.goal_step,
        "training_modes": {m: train.modes.count(m) for m in ("orientation", "exploration",
                                                              "recall")},
        "thesis": THESIS["watermaze"],
        "measures": {key: dict(zip(("mean", "sd"), measure(th, key), strict=True))
                     for key in ("path_length", "proximity", "initial_heading_error",
                                 "recall_heading_error")},
        "extra": {"trials": len(ex), "reached": len(ex_ok), "mean_steps": em, "sd_steps": es,
                  "measures": {key: dict(zip(("mean", "sd"), measure(ex, key), strict=True))
                               for key in ("path_length", "proximity",
                                           "initial_heading_error",
                                           "recall_heading_error")}},
        "trial_details": trials,
    })
    return summary


def recall_snapshot(system, start, step: int) -> dict:
    """Figure 6.3: the fragmentary confirmed map and the merged (recalled) map, in room
    coordinates via the trial's true start pose (for drawing only)."""
    grid = system.mapper.grid()
    merged = system.merged_grid()

    def cells(g: Grid, confirmed_only=None):
        marked = g.marks != 0
        if confirmed_only is not None:
            marked &= g.confirmed == confirmed_only
        c = g.centres()[marked.ravel()]
        return {"centres": to_world(c, start).round(4).tolist(),
                "marks": g.marks[marked].astype(int).tolist()}

    lines = system.confirmed_lines()
    return {"step": step, "start": list(start),
            "robot": to_world(system.x[None, :2], start)[0].round(4).tolist(),
            "confirmed_lines": to_world(lines.reshape(-1, 2), start).reshape(-1, 2, 2)
            .round(4).tolist(),
            "provisional_lines": to_world(system.overlay.lines.reshape(-1, 2), start)
            .reshape(-1, 2, 2).round(4).tolist(),
            "confirmed_cells": cells(grid), "provisional_cells": cells(merged, False),
            "goal": None if system.overlay.goal is None else
            to_world(system.overlay.goal[None], start)[0].round(4).tolist(),
            "resolution": grid.resolution}


# ==== map quality with and without the hippocampus (6.4, figure 6.6) =======================
@dataclass(frozen=True)
class QualityExperimentParams:
    """Settings of the map-quality experiment (6.4)."""

    environment: str = "columns"  # the runs were in "columns" (6.4)
    runs: int = 10  # 10 consecutive runs (6.4)
    steps: int = 60  # time steps per run: our choice (the thesis does not say)
    control: ControlParams = field(default_factory=ControlParams)
    hippocampus: HippocampusParams = field(default_factory=HippocampusParams)
    world: World = field(default_factory=World)  # where the echoes come from (issue 18)


def grid_in_room(grid: Grid, start, onto: Grid) -> Grid:
    """A map-maker grid (frame of the run's start pose) resampled onto room cells."""
    marks = np.zeros(onto.shape, np.uint8)
    if grid.marks.size:
        p = geometry.to_robot(start, onto.centres())
        i, j, ok = grid.cell_of(p)
        flat = marks.ravel()
        flat[ok] = grid.marks[i[ok], j[ok]]
        marks = flat.reshape(onto.shape)
    return Grid(onto.origin.copy(), onto.resolution, marks)


def quality_experiment(seed: int, out_dir, params: QualityExperimentParams | None = None,
                       *, progress: bool = False) -> dict:
    """Map quality against time, with and without the simulated hippocampus (figure 6.6).

    The runs are recorded first (wall following from start ``r`` of the room, a trace
    each, like the thesis's trace files), then fed to the full system, whose hippocampus
    is kept from run to run while the map-maker is reset. The system without the
    hippocampus is the map-maker alone: its map is the full system's confirmed part,
    since recalled elements never feed back into the map-maker.
    """
    from scipy import stats

    from thesis_lib.robot.runs import simulate_run

    params = params or QualityExperimentParams()
    env = load_environment(params.environment)
    out = Path(out_dir)
    journeys = make_journeys(env)
    hip = Hippocampus(params.hippocampus)
    seeds = child_seeds(int(seed), params.runs)
    rows = []
    bar = Progress(params.runs * params.steps, "quality", "step", progress)
    for r in range(params.runs):
        k = r % len(env.starts)
        path = out / "traces" / f"run-{r:02d}.jsonl"
        simulate_run(env, k, params.steps, seeds[r], path, world=params.world)
        tr = trace.read_trace(path)
        start = env.starts[k]
        for info, system in replay_scans(tr.scans, hip, params.control):
            q_with = map_quality(grid_in_room(system.merged_grid(), start, journeys.ideal),
                                 journeys)[0]
            q_without = map_quality(grid_in_room(system.mapper.grid(), start,
                                                 journeys.ideal), journeys)[0]
            rows.append({"run": r, "start": k, "step": info.step, "with": q_with,
                         "without": q_without, "difference": q_with - q_without,
                         "mode": info.mode, "firing": len(info.firing),
                         "units": hip.trained})
            bar.update()
    bar.close()
    _write_csv(out / "quality.csv", rows)
    per_step = []
    diff = np.array([[x["difference"] for x in rows if x["run"] == r]
                     for r in range(params.runs)])
    for t in range(params.steps):
        d = diff[:, t]
        mean, sd = _mean_sd(d)
        if np.allclose(d, d[0]):
            tstat, p = float("nan"), float("nan")
        else:
            res = stats.ttest_1samp(d, 0.0)
            tstat, p = float(res.statistic), float(res.pvalue)
        try:
            wp = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else float("nan")
        except ValueError:
            wp = float("nan")
        per_step.append({"step": t, "runs": len(d), "mean_difference": mean,
                         "sd_difference": sd, "t": tstat, "p": p, "wilcoxon_p": wp,
                         "significant": bool(p < 0.05) if math.isfinite(p) else False})
    _write_csv(out / "quality_stats.csv", per_step)
    last = [x for x in rows if x["run"] == params.runs - 1]
    third = max(1, params.steps // 3)
    early = diff[:, :third].mean(axis=1)
    late = diff[:, -third:].mean(axis=1)
    summary = {
        "environment": env.name, "runs": params.runs, "steps": params.steps,
        "units_trained": hip.trained,
        "last_run": {"with": [x["with"] for x in last], "without": [x["without"] for x in last],
                     "mean_with": float(np.mean([x["with"] for x in last])),
                     "mean_without": float(np.mean([x["without"] for x in last]))},
        "early_mean_difference": float(early.mean()),
        "late_mean_difference": float(late.mean()),
        "early_steps": third,
        "significant_steps": [s["step"] for s in per_step if s["significant"]],
        "per_step": per_step,
        "modes_last_run": [x["mode"] for x in last],
    }
    write_json(out / "quality.json", summary)
    return summary


# ==== place units in two rooms (6.4, figure 6.7) ============================================
@dataclass(frozen=True)
class PlaceUnitParams:
    """Settings of the place-unit experiment (6.4, figure 6.7)."""

    visits: tuple = (("room-a", 0, 120), ("room-b", 0, 120), ("room-a", 1, 80),
                     ("room-b", 1, 80))  # (room, start index, steps): 6.4; starts ours
    bin_size: float = 0.3  # m, firing-rate map bins: our choice (figure 6.7 gives none)
    cluster_distance: float = 0.5  # m, firing positions closer than this are one field
    control: ControlParams = field(default_factory=ControlParams)
    hippocampus: HippocampusParams = field(default_factory=HippocampusParams)
    world: World = field(default_factory=World)  # where the echoes come from (issue 18)
    # a diagnostic, never the pipeline's: the map-maker is given the true motion as its
    # odometry (run_session's ideal_odometry; scripts/ch6_placeunit_poses.py)
    ideal_odometry: bool = False


def rate_map(positions, fired, lo, shape, bin_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Firing-rate map (figure 6.7): firings / time steps spent per bin, NaN unvisited.

    ``positions`` ``(N, 2)`` true positions at each step, ``fired`` ``(N,)`` bool.
    Returns ``(rate, occupancy)`` of ``shape`` ``(rows, cols)``.
    """
    p = np.asarray(positions, float).reshape(-1, 2)
    j = np.clip(np.floor((p[:, 0] - lo[0]) / bin_size).astype(int), 0, shape[1] - 1)
    i = np.clip(np.floor((p[:, 1] - lo[1]) / bin_size).astype(int), 0, shape[0] - 1)
    occ = np.zeros(shape)
    fire = np.zeros(shape)
    np.add.at(occ, (i, j), 1.0)
    np.add.at(fire, (i, j), np.asarray(fired, float))
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(occ > 0, fire / np.where(occ > 0, occ, 1.0), np.nan)
    return rate, occ


def skaggs_information(rate: np.ndarray, occupancy: np.ndarray) -> float | None:
    """Skaggs spatial information (bits per firing): ``sum p_i (l_i/l) log2(l_i/l)``
    with ``p_i`` the occupancy probability of bin i, ``l_i`` its rate and ``l = sum p_i l_i``
    (Skaggs et al. 1993). None for a unit that never fires."""
    ok = occupancy > 0
    p = occupancy[ok] / occupancy[ok].sum()
    lam = rate[ok]
    mean = float((p * lam).sum())
    if mean <= 0:
        return None
    r = lam / mean
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(r > 0, p * r * np.log2(np.where(r > 0, r, 1.0)), 0.0)
    return float(terms.sum())


def sparsity(rate: np.ndarray, occupancy: np.ndarray) -> float | None:
    """Skaggs sparsity ``(sum p_i l_i)^2 / sum p_i l_i^2`` (Skaggs et al. 1996), in (0, 1]."""
    ok = occupancy > 0
    p = occupancy[ok] / occupancy[ok].sum()
    lam = rate[ok]
    den = float((p * lam ** 2).sum())
    return None if den <= 0 else float((p * lam).sum() ** 2 / den)


def n_clusters(points, distance: float) -> int:
    """Single-linkage clusters of points ``(N, 2)`` joined below ``distance`` (m)."""
    p = np.asarray(points, float).reshape(-1, 2)
    if len(p) == 0:
        return 0
    from scipy.sparse.csgraph import connected_components

    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    return int(connected_components(d < distance, directed=False)[0])


def _pv_correlation(ra: np.ndarray, rb: np.ndarray) -> float | None:
    """Mean over bins visited in both of the Pearson correlation of population vectors
    (rate of every unit in the bin); ``ra``, ``rb`` are ``(units, rows, cols)``."""
    ok = np.isfinite(ra[0]) & np.isfinite(rb[0])
    cs = []
    for i, j in zip(*np.nonzero(ok), strict=True):
        a, b = ra[:, i, j], rb[:, i, j]
        if a.std() > 0 and b.std() > 0:
            cs.append(float(np.corrcoef(a, b)[0, 1]))
    return float(np.mean(cs)) if cs else None


def place_unit_experiment(seed: int, out_dir, params: PlaceUnitParams | None = None, *,
                          progress: bool = False) -> dict:
    """Place units over the visits ``room-a`` 120, ``room-b`` 120, ``room-a`` 80,
    ``room-b`` 80 (6.4), one hippocampus throughout; writes ``out_dir``."""
    params = params or PlaceUnitParams()
    out = Path(out_dir)
    hip = Hippocampus(params.hippocampus)
    seeds = child_seeds(int(seed), len(params.visits))
    sessions = []
    total = sum(v[2] for v in params.visits)
    bar = Progress(total, "place units", "step", progress)
    for n, (room, k, steps) in enumerate(params.visits):
        env = load_environment(room)
        res = run_session(env, env.starts[k], hip, steps, seeds[n],
                          params=params.control, world=params.world,
                          trace_path=out / "traces" / f"visit-{n + 1}-{room}.jsonl",
                          header_extra={"experiment": "placeunits", "visit": n + 1},
                          on_step=bar.callback, ideal_odometry=params.ideal_odometry)
        sessions.append((room, env, res))
    bar.close()
    u = hip.trained
    rooms = sorted({s[0] for s in sessions})
    fired = []  # per session: (steps, units) bool
    for _room, _env, res in sessions:
        f = np.zeros((len(res.infos), u), bool)
        for t, info in enumerate(res.infos):
            f[t, info.firing] = True
        fired.append(f)
    # the same without each unit's firing at the step that trained it (its own map scores
    # 1.0 there: docs/decisions.md, chapter 6, order within a step)
    fired_elsewhere = []
    for (_room, _env, res), f in zip(sessions, fired, strict=True):
        g = f.copy()
        for t, info in enumerate(res.infos):
            if info.trained >= 0:
                g[t, info.trained] = False
        fired_elsewhere.append(g)
    silent_elsewhere = int(sum(not any(g[:, k].any() for g in fired_elsewhere)
                               for k in range(u)))
    trained_in = {}
    for room, _env, res in sessions:
        for info in res.infos:
            if info.trained >= 0:
                trained_in[info.trained] = room
    # rate maps on one bin grid per room
    boxes = {}
    for room in rooms:
        env = next(e for r, e, _ in sessions if r == room)
        lo, hi = env.bounds()
        shape = tuple(int(v) for v in np.ceil((hi - lo) / params.bin_size)[::-1])
        boxes[room] = (lo, shape)
    rates, occs = [], []
    for (room, _env, res), f in zip(sessions, fired, strict=True):
        lo, shape = boxes[room]
        pos = res.true_poses[:, :2]
        r = np.zeros((u,) + shape)
        occ = None
        for k in range(u):
            r[k], occ = rate_map(pos, f[:, k], lo, shape, params.bin_size)
        rates.append(r)
        occs.append(occ if occ is not None else np.zeros(shape))
    unit_rows = []
    counts = {"only_a": 0, "only_b": 0, "both": 0, "silent": 0, "active_both_visits": 0,
              "single_location": 0, "not_single_location": 0}
    counts_trained = {"own_room_only": 0, "other_room_only": 0, "both": 0, "silent": 0,
                      "fired_in_training_visit": 0}
    counts_by_room: dict = {}
    trained_session = {}
    for _room, _env, res in sessions:
        for info in res.infos:
            if info.trained >= 0:
                trained_session[info.trained] = res
    room_a, room_b = (rooms + rooms)[:2]
    both_strict = 0
    # fields of the units that fired at some step besides the one that trained them (a unit
    # firing only there has one field by construction)
    strict_fields = {"single": 0, "not_single": 0}
    for k in range(u):
        per = [int(f[:, k].sum()) for f in fired]
        in_room = {room: sum(c for (rm, _, _), c in zip(sessions, per, strict=True)
                             if rm == room) for room in rooms}
        fa, fb = in_room.get(room_a, 0) > 0, in_room.get(room_b, 0) > 0
        kind = "both" if fa and fb else ("only_a" if fa else ("only_b" if fb else "silent"))
        counts[kind] += 1
        # by the room that trained the unit (issue 17): its own room, the other, both; the
        # firing at the step that trained it (its own map) is left out of this count
        own = trained_in.get(k)
        in_room_ex = {room: sum(int(g[:, k].sum()) for (rm, _, _), g in
                                zip(sessions, fired_elsewhere, strict=True) if rm == room)
                      for room in rooms}
        f_own = in_room_ex.get(own, 0) > 0
        f_other = sum(c for rm, c in in_room_ex.items() if rm != own) > 0
        by_training = ("both" if f_own and f_other else "own_room_only" if f_own else
                       "other_room_only" if f_other else "silent")
        counts_trained[by_training] += 1
        per_room = counts_by_room.setdefault(own, {"trained": 0, "own_room_only": 0,
                                                   "other_room_only": 0, "both": 0,
                                                   "silent": 0})
        per_room["trained"] += 1
        per_room[by_training] += 1
        fired_training_visit = any(c > 0 for (rm, _, res), c in zip(sessions, per,
                                                                   strict=True)
                                   if rm == own and res is trained_session.get(k))
        counts_trained["fired_in_training_visit"] += int(fired_training_visit)
        pref = own if own is not None else max(rooms, key=lambda rm: in_room[rm])
        visits = [c for (rm, _, _), c in zip(sessions, per, strict=True) if rm == pref]
        both_visits = len(visits) >= 2 and all(c > 0 for c in visits)
        counts["active_both_visits"] += int(both_visits)
        strict = [int(g[:, k].sum()) for (rm, _, _), g in zip(sessions, fired_elsewhere,
                                                               strict=True) if rm == pref]
        both_strict += int(len(strict) >= 2 and all(c > 0 for c in strict))
        pts = []
        nclu = 0
        for room in rooms:
            room_pts = np.vstack([np.zeros((0, 2))] + [
                res.true_poses[f[:, k], :2] for (rm, _, res), f in zip(sessions, fired,
                                                                      strict=True)
                if rm == room])
            nclu += n_clusters(room_pts, params.cluster_distance)
            pts.append(room_pts)
        if kind != "silent":
            counts["single_location" if nclu == 1 else "not_single_location"] += 1
        if any(g[:, k].any() for g in fired_elsewhere):  # fired beyond its training step
            strict_fields["single" if nclu == 1 else "not_single"] += 1
        info = {}
        for room in rooms:
            idx = [n for n, (rm, _, _) in enumerate(sessions) if rm == room]
            occ = sum(occs[n] for n in idx)
            fires = sum(np.nan_to_num(rates[n][k]) * occs[n] for n in idx)
            with np.errstate(invalid="ignore", divide="ignore"):
                rr = np.where(occ > 0, fires / np.where(occ > 0, occ, 1), np.nan)
            info[room] = (skaggs_information(rr, occ), sparsity(rr, occ))
        unit_rows.append({"unit": k, "trained_in": trained_in.get(k, ""),
                          "trained_step": hip.units[k].trained_at.get("step", -1),
                          "by_training_room": by_training,
                          "fired_in_training_visit": fired_training_visit,
                          **{f"fired_visit{n + 1}": c for n, c in enumerate(per)},
                          "kind": kind, "preferred": pref, "active_both_visits": both_visits,
                          "fields": nclu,
                          **{f"information_{rm}": info[rm][0] for rm in rooms},
                          **{f"sparsity_{rm}": info[rm][1] for rm in rooms}})
    _write_csv(out / "units.csv", unit_rows)

    def combined(room):
        idx = [n for n, (rm, _, _) in enumerate(sessions) if rm == room]
        occ = sum(occs[n] for n in idx)
        fires = sum(np.nan_to_num(rates[n]) * occs[n][None] for n in idx)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(occ[None] > 0, fires / np.where(occ > 0, occ, 1)[None], np.nan)

    pv = {}
    if u > 1:
        ra, rb = combined(room_a), combined(room_b)
        common = tuple(min(a, b) for a, b in zip(ra.shape[1:], rb.shape[1:], strict=True))
        pv["between_rooms"] = _pv_correlation(ra[:, :common[0], :common[1]],
                                              rb[:, :common[0], :common[1]])
        for room in rooms:
            idx = [n for n, (rm, _, _) in enumerate(sessions) if rm == room]
            if len(idx) >= 2:
                pv[f"within_{room}"] = _pv_correlation(rates[idx[0]], rates[idx[1]])
    infos = [r[f"information_{rm}"] for r in unit_rows for rm in rooms
             if r[f"information_{rm}"] is not None]
    spars = [r[f"sparsity_{rm}"] for r in unit_rows for rm in rooms
             if r[f"sparsity_{rm}"] is not None]
    im, isd = _mean_sd(infos)
    sm, ssd = _mean_sd(spars)
    # the example units of figure 6.7: the most active unit trained in each room
    examples = []
    for room in rooms:
        cands = [r for r in unit_rows if r["trained_in"] == room]
        if cands:
            best = max(cands, key=lambda r: (sum(r[f"fired_visit{n + 1}"]
                                                 for n in range(len(sessions))), -r["unit"]))
            examples.append(best["unit"])
    maps = {"bin_size": params.bin_size,
            "visits": [{"room": rm, "start": k, "steps": st} for rm, k, st in params.visits],
            "boxes": {rm: {"lo": boxes[rm][0].tolist(), "shape": list(boxes[rm][1])}
                      for rm in rooms},
            "units": {str(k): [rates[n][k].round(4).tolist() for n in range(len(sessions))]
                      for k in examples},
            "paths": [res.true_poses[:, :2].round(4).tolist() for _, _, res in sessions]}
    firing_units = u - counts_trained["silent"]
    summary = {"trained": u, **counts, "rooms": [room_a, room_b],
               "silent_apart_from_training_step": silent_elsewhere,
               "active_both_visits_apart_from_training_step": both_strict,
               "fields_apart_from_training_step": strict_fields,
               "by_training_room": {**counts_trained, "firing": firing_units,
                                    "share_own_room_only": counts_trained["own_room_only"]
                                    / firing_units if firing_units else None,
                                    "share_silent": counts_trained["silent"] / u if u
                                    else None,
                                    "share_active_both_visits": counts["active_both_visits"]
                                    / u if u else None,
                                    "rooms": counts_by_room},
               "visits": [{"room": rm, "start": k, "steps": st, "modes": {
                   m: res.modes.count(m) for m in ("orientation", "exploration", "recall")},
                   "firing_steps": int(f.any(axis=1).sum()),
                   "mean_firing": float(f.sum(axis=1).mean()) if len(f) else 0.0}
                   for (rm, k, st), (_, _, res), f in zip(params.visits, sessions, fired,
                                                          strict=True)],
               "information_bits": {"mean": im, "sd": isd, "units": len(infos)},
               "sparsity": {"mean": sm, "sd": ssd, "units": len(spars)},
               "population_vector_correlation": pv,
               "examples": examples, "thesis": THESIS["placeunits"],
               "params": {"bin_size": params.bin_size,
                          "cluster_distance": params.cluster_distance}}
    write_json(out / "placeunits.json", summary)
    write_json(out / "ratemaps.json", maps)
    return summary


def params_dict(p) -> dict:
    """A parameter dataclass as a plain dict (for the summaries)."""
    return asdict(p)


# ==== the chapter's claims checked against our numbers =====================================
def _f(x, nd=1):
    return "n/a" if x is None else f"{x:.{nd}f}"


def claims(wm: dict | None, q: dict | None, pu: dict | None, cons: dict | None = None
           ) -> list:
    """Section 6.4's claims beside our numbers (:class:`thesis_lib.claims.Claim`); with
    ``cons`` (:func:`consistency_experiment`) also the map-maker's consistency."""
    from thesis_lib.claims import Claim, verdict

    out = []
    if wm is not None:
        n = len(wm["trials"])
        tw = THESIS["watermaze"]
        out.append(Claim(
            "ch6.watermaze-reached", "ARNE reached the hidden goal from every test start",
            "6.4, figure 6.5", f"{tw['reached']} of {tw['trials']} starts",
            f"{wm['reached']} of {n} starts (and "
            f"{wm['extra']['reached']} of {wm['extra']['trials']} further starts) within "
            f"{wm['max_steps']} steps", "count of trials in which the camera saw ARNE",
            verdict(wm["reached"] == n), headline=True))
        ck = wm.get("checks", {})
        out.append(Claim(
            "ch6.watermaze-goal-directed", "ARNE heads directly to the recalled goal",
            "6.3, 6.4", "every test trial reached the goal",
            f"{ck.get('reached_by_goal_directed_move', 0)} of {wm['reached']} successes "
            f"ended with a goal-directed move ({ck.get('reached_in_search', 0)} of them in "
            "the search round the recalled goal); "
            f"{ck.get('recalled_goal_within_0_2m', 0)} of {ck.get('trials_recalling_a_goal', 0)}"
            " first recalled goals within 0.2 m; locked angle within 11.25 deg in "
            f"{ck.get('locked_angle_within_11_25deg', 0)} of "
            f"{ck.get('trials_locking_an_angle', 0)} (the last angle used, after any "
            f"revision in recall mode: {ck.get('final_angle_within_11_25deg', 0)})",
            "holds if every success ended with a goal-directed move (chance passes do not "
            "count)", verdict(wm["reached"] > 0 and
                              ck.get("reached_by_goal_directed_move", 0) == wm["reached"]),
            notes="a departure counts here: the moves of the search round a recalled goal "
            "(to points 0.3 m round it, before the goal is deleted) are goal-directed moves "
            "(docs/decisions.md, chapter 6)" if ck.get("reached_in_search") else ""))
        ok = wm["reached"] == n and wm["mean_steps"] is not None and \
            abs(wm["mean_steps"] - tw["mean_steps"]) <= tw["sd_steps"]
        out.append(Claim(
            "ch6.watermaze-steps", "mean number of steps from introduction to the goal",
            "6.4", f"{tw['mean_steps']} +- {tw['sd_steps']} steps",
            f"{_f(wm['mean_steps'])} +- {_f(wm['sd_steps'])} "
            f"steps over {wm['reached']} reached trials", "mean and s.d. over reached "
            "trials; holds if all reached and the mean lies within one thesis s.d.",
            verdict(ok)))
    if q is not None:
        ps = q["per_step"]
        third = q["early_steps"]
        early_sig = [s["step"] for s in ps[:third] if s["significant"]
                     and (s["mean_difference"] or 0) > 0]
        late_sig = [s["step"] for s in ps[-third:] if s["significant"]]
        out.append(Claim(
            "ch6.quality-early", "early in exploration the full system's map quality is "
            "significantly higher than the map-maker's alone", "6.4, figure 6.6B",
            "significantly higher early", f"mean difference {q['early_mean_difference']:+.3f} "
            f"over the first {third} steps; p < 0.05 at steps {early_sig or 'none'}",
            "one-sample t-test of the paired differences per step, 10 runs",
            verdict(bool(early_sig) and q["early_mean_difference"] > 0), headline=True))
        out.append(Claim(
            "ch6.quality-late", "later there is no significant difference", "6.4, figure 6.6B",
            "no significant difference late", f"mean difference "
            f"{q['late_mean_difference']:+.3f} over the last {third} steps; p < 0.05 at "
            f"steps {late_sig or 'none'}", "paired t-test per step", verdict(not late_sig)))
        w, wo = np.array(q["last_run"]["with"]), np.array(q["last_run"]["without"])
        out.append(Claim(
            "ch6.quality-last-run", "on the last run quality is consistently higher with the "
            "hippocampus", "6.4, figure 6.6A", "consistently higher",
            f"higher at {int((w > wo).sum())} of {len(w)} steps, lower at "
            f"{int((w < wo).sum())}", "step-by-step comparison",
            verdict(bool((w >= wo).all() and (w > wo).any()))))
    if pu is not None:
        th = THESIS["placeunits"]
        active = pu["trained"] - pu["silent"]
        out.append(Claim(
            "ch6.placeunits-trained", "place units trained over the four visits", "6.4",
            f"{th['trained']}", f"{pu['trained']}", "count; holds within 20 %",
            verdict(abs(pu["trained"] - th["trained"]) <= 0.2 * th["trained"])))
        bt = pu.get("by_training_room", {})
        own, firing = bt.get("own_room_only", 0), bt.get("firing", active)
        out.append(Claim(
            "ch6.placeunits-specific", "place units are environment-specific", "6.4, 6.5",
            f"{th['only_a']} only in A, {th['only_b']} only in B, {th['both']} in both",
            f"leaving each unit's training step out: {own} of {firing} firing units fired "
            f"only in the room that trained them, {bt.get('other_room_only', 0)} only in the "
            f"other, {bt.get('both', 0)} in both, {bt.get('silent', 0)} of {pu['trained']} "
            f"never fired (with the training step, where a unit's own map scores 1.0 by "
            f"construction: {pu['only_a']} only in A, {pu['only_b']} only in B, "
            f"{pu['both']} in both, {pu['silent']} never fired)",
            "holds if at least 95 % of the units that fired fired only in the room that "
            "trained them", verdict(firing > 0 and own >= 0.95 * firing), headline=True))
        out.append(Claim(
            "ch6.placeunits-silent", "every trained place unit fired "
            f"({th['only_a']} + {th['only_b']} + {th['both']} = {th['trained']})",
            "6.4", f"0 of {th['trained']} silent",
            f"{pu.get('silent_apart_from_training_step', pu['silent'])} of {pu['trained']} "
            "fired at no step but the one that trained them (where a unit's own map would "
            f"score 1.0 by construction; {pu['silent']} never fired at all: units are scored "
            "before storing, so none is scored at its training step)",
            "holds if at most 10 % fired at no step but the one that trained them",
            verdict(pu["trained"] > 0 and pu.get("silent_apart_from_training_step",
                                                   pu["silent"]) <= 0.10 * pu["trained"])))
        strict = pu.get("active_both_visits_apart_from_training_step",
                        pu["active_both_visits"])
        frac = strict / pu["trained"] if pu["trained"] else 0.0
        th_frac = th["active_both_visits"] / th["trained"]
        out.append(Claim(
            "ch6.placeunits-both-visits", "place units active on both visits to their room",
            "6.4", f"{th['active_both_visits']} of {th['trained']} ({100 * th_frac:.0f} %)",
            f"{strict} of {pu['trained']} ({100 * frac:.0f} %) "
            f"leaving each unit's training step out ({pu['active_both_visits']} with it)",
            "counted without the step that trained the unit; holds within 15 percentage "
            f"points of {100 * th_frac:.0f} %", verdict(abs(frac - th_frac) <= 0.15)))
        sf = pu.get("fields_apart_from_training_step",
                    {"single": pu["single_location"], "not_single": pu["not_single_location"]})
        multi, re_firing = sf["not_single"], sf["single"] + sf["not_single"]
        out.append(Claim(
            "ch6.placeunits-single", "place units code for a single location", "6.4, 6.7",
            f"all but {th['not_single_location']}",
            f"{multi} of {re_firing} units that fired beyond their training step "
            f"fired in more than one place (fields joined below "
            f"{pu['params']['cluster_distance']} m; {pu['not_single_location']} of {active} "
            "counting the units that fired only where they were trained)",
            "holds if at most 5 % of the units that fired beyond their training step have "
            "more than one field", verdict(re_firing > 0 and multi <= 0.05 * re_firing)))
    if cons is not None:
        out.append(consistency_claim(cons))
    return out


# ==== the neocortex's consistency: two perfect-pose runs in one room (issue 17) =============
@dataclass(frozen=True)
class ConsistencyParams:
    """Settings of the map-consistency check (a diagnostic of the chapter 6 system)."""

    room: str = "watermaze"
    other_room: str = "room-a"  # the wrong room's units
    steps: int = 120  # steps of each run
    train_start: int = 0  # start pose of the training run
    test_start: int = 3  # start pose of the second run
    wrong_angle_steps: int = 2  # head-direction steps off (2 x 11.25 deg) that count as wrong
    min_lines: int = 2  # steps are counted once the map has this many lines (6.3)
    control: ControlParams = field(default_factory=ControlParams)
    hippocampus: HippocampusParams = field(default_factory=HippocampusParams)
    world: World = field(default_factory=World)  # where the echoes come from (issue 18)


def perfect_pose_maps(env, start: int, steps: int, seed: int, trace_path, control,
                      world: World | None = None):
    """A run of chapter 6's wall follower (``control.follow``) in ``env`` (in ``world``,
    default the physical one) mapped at the true poses (room frame): yields ``(true pose,
    lines (L, 2, 2), grid)`` after every scan (simulated)."""
    from thesis_lib.mapping.leerecce import LeeRecceMapper
    from thesis_lib.robot.runs import simulate_run

    simulate_run(env, start, steps, seed, trace_path, world=world or World(),
                 follow=control.follow)
    from thesis_lib.hippocampus.control import established_lines

    mapper = LeeRecceMapper(control.ekf.mapper)
    for sc in trace.read_trace(trace_path).scans:
        mapper.add_scan(sc.true_pose, sc.angles, sc.ranges)
        lines = established_lines(mapper.features, control, sc.true_pose[:2])
        yield np.asarray(sc.true_pose, float), lines, mapper.grid()


def map_consistency(seed: int, out_dir, params: ConsistencyParams | None = None) -> dict:
    """Do two perfect-pose runs of the map-maker in one room give maps a place unit matches?

    Run 1 (``train_start``) trains a unit at every step, in the room's frame (rotational
    angle 0). Run 2 (``test_start``, another seed) is scored against them at every step:
    the score of the unit trained nearest (true positions) at the correct angle; the best
    score of any unit at an angle ``wrong_angle_steps`` or more steps off; and the best
    score at any angle of units trained the same way in ``other_room``. Simulated data.
    """
    params = params or ConsistencyParams()
    hp = params.hippocampus
    out = Path(out_dir)
    seeds = child_seeds([int(seed), 17], 3)
    env = load_environment(params.room)
    other = load_environment(params.other_room)
    hip, hip_other = Hippocampus(hp), Hippocampus(hp)
    from thesis_lib.hippocampus.frames import egocentric_map

    where = []
    for pose, lines, grid in perfect_pose_maps(env, params.train_start, params.steps,
                                               seeds[0], out / "traces" / "train.jsonl",
                                               params.control, params.world):
        if len(lines) >= params.min_lines:
            hip.train(egocentric_map(lines, grid, None, pose[:2], 0.0, hp.resolution,
                                     hp.window))
            where.append(pose[:2])
    for pose, lines, grid in perfect_pose_maps(other, 0, params.steps, seeds[1],
                                               out / "traces" / "other.jsonl",
                                               params.control, params.world):
        if len(lines) >= params.min_lines:
            hip_other.train(egocentric_map(lines, grid, None, pose[:2], 0.0, hp.resolution,
                                           hp.window))
    where = np.array(where).reshape(-1, 2)
    n = hp.head_directions
    phis = 2.0 * np.pi * np.arange(n) / n
    off = np.minimum(np.arange(n), n - np.arange(n))
    wrong = off >= params.wrong_angle_steps
    rows = []
    for t, (pose, lines, grid) in enumerate(perfect_pose_maps(
            env, params.test_start, params.steps, seeds[2], out / "traces" / "test.jsonl",
            params.control, params.world)):
        if len(lines) < params.min_lines or hip.trained == 0:
            continue
        sc = hip.scores_at(lines, grid, pose[:2], phis)  # (P, U)
        d = np.hypot(*(where - pose[:2]).T)
        k = int(np.argmin(d))
        so = hip_other.scores_at(lines, grid, pose[:2], phis) if hip_other.trained else \
            np.zeros((n, 1))
        rows.append({"step": t, "lines": len(lines), "nearest_unit": k,
                     "nearest_distance": float(d[k]), "nearest_score": float(sc[0, k]),
                     "best_correct": float(sc[0].max()),
                     "firing_correct": int((sc[0] > hp.fire_threshold).sum()),
                     "best_wrong_angle": float(sc[wrong].max()),
                     "nearest_wrong_angle": float(sc[wrong, k].max()),
                     "best_wrong_room": float(so.max())})
    _write_csv(out / "consistency.csv", rows)

    def frac_below(key):
        v = np.array([r[key] for r in rows])
        return float((v <= hp.fire_threshold).mean()) if len(v) else None

    ns = np.array([r["nearest_score"] for r in rows])
    summary = {"room": params.room, "other_room": params.other_room, "steps": params.steps,
               "units": hip.trained, "scored_steps": len(rows),
               "median_nearest_score": float(np.median(ns)) if len(ns) else None,
               "share_nearest_firing": float((ns > hp.fire_threshold).mean()) if len(ns)
               else None,
               "share_wrong_angle_below": frac_below("best_wrong_angle"),
               "share_nearest_wrong_angle_below": frac_below("nearest_wrong_angle"),
               "share_wrong_room_below": frac_below("best_wrong_room"),
               "simulated": True}
    write_json(out / "consistency.json", summary)
    return summary


def consistency_experiment(seed: int, repeats: int, out_dir,
                           params: ConsistencyParams | None = None, *,
                           progress: bool = False) -> dict:
    """:func:`map_consistency` for seeds ``seed`` .. ``seed + repeats - 1`` (issue 17: "the
    pipeline, and seeds 1-4"), each into ``out_dir/seed-S``; writes ``consistency.json``
    with every seed's summary. Simulated data, true poses: a test of the map-maker's
    consistency and of the place units' score, not of localisation."""
    params = params or ConsistencyParams()
    out = Path(out_dir)
    seeds = [int(seed) + k for k in range(int(repeats))]
    bar = Progress(len(seeds), "consistency", "step", progress)
    rows = []
    for s in seeds:
        rows.append({"seed": s, **map_consistency(s, out / f"seed-{s}", params)})
        bar.update()
    bar.close()
    summary = {"room": params.room, "other_room": params.other_room, "steps": params.steps,
               "train_start": params.train_start, "test_start": params.test_start,
               "wrong_angle_steps": params.wrong_angle_steps,
               "fire_threshold": params.hippocampus.fire_threshold, "seeds": rows,
               "simulated": True}
    write_json(out / "consistency.json", summary)
    return summary


def consistency_claim(cons: dict):
    """Issue 17's test of the neocortex: two perfect-pose runs in one room, place units
    trained on the first, scored on the second (:func:`consistency_experiment`)."""
    from thesis_lib.claims import Claim, verdict

    rows = cons["seeds"]
    med = [r["median_nearest_score"] for r in rows]
    angle = [r["share_nearest_wrong_angle_below"] for r in rows]
    room = [r["share_wrong_room_below"] for r in rows]
    ok = bool(rows) and all(m is not None and m >= 0.65 for m in med) and all(
        a is not None and a >= 0.95 for a in angle) and all(
        b is not None and b >= 0.95 for b in room)
    seeds = ", ".join(str(r["seed"]) for r in rows)

    def pct(v):
        return "/".join("-" if x is None else f"{100 * x:.0f}%" for x in v)

    return Claim(
        "ch6.map-consistency", "the map-maker draws one room the same way twice, so a place "
        "unit trained on one run recognises the other there, and not when turned, nor in "
        "another room",
        "6.2.1, 6.4 (what the place units presuppose)",
        f"units fire on a revisit ({THESIS['placeunits']['active_both_visits']} of "
        f"{THESIS['placeunits']['trained']} active on both visits of their room)",
        "median score of the unit trained nearest, at the correct angle: "
        + "/".join("-" if m is None else f"{m:.2f}" for m in med)
        + f" (seeds {seeds}; {cons['room']}, {cons['steps']} steps per run, true poses); "
        f"that unit turned {cons['wrong_angle_steps']} or more search steps scores <= 0.6 in "
        f"{pct(angle)} of steps; the best unit of {cons['other_room']} at any angle in "
        f"{pct(room)}; any unit of this room at a wrong angle (rotational twins included) "
        f"in {pct([r['share_wrong_angle_below'] for r in rows])}",
        "holds if every seed's median is at least 0.65, and the nearest unit turned 2 or more "
        "search steps and the other room's best unit score at most 0.6 in at least 95% of "
        "steps (issue 17's thresholds; the best of all units at a wrong angle is reported, "
        "not tested)",
        verdict(ok), simulated=True,
        notes="perfect poses: the map-maker's consistency, not localisation")
