"""Exploration strategies (issue 24): the policies' behaviour, and the sweep on dask.

The sweep tests run the real command line in subprocesses (each with its own LocalCluster
or a separately started ``dask scheduler`` and ``dask worker`` processes), on a sweep small
enough to take seconds.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.conftest import subprocess_env
from thesis_lib.experiments import strategies as S
from thesis_lib.mapping.grid import FREE, OCCUPIED, Grid
from thesis_lib.robot.explore import Command
from thesis_lib.robot.runs import simulate_run
from thesis_lib.robot.strategies import (
    STRATEGIES,
    FrontierParams,
    HybridExplorer,
    RandomWalk,
    RandomWalkParams,
    frontier_target,
    make_policy,
)
from thesis_lib.trace import read_trace
from thesis_lib.world import load_environment

SMALL = ["--rooms", "walls", "--strategies", "random,frontier", "--steps", "0.3,0.6",
         "--runs", "2", "--scans", "6", "--counts", "3,6", "--mappers", "bayes,leerecce"]


def thesis(*args, timeout=300) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "thesis"
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          env=subprocess_env(), timeout=timeout)


# ---- the policies --------------------------------------------------------------------------
def test_random_walk_bounces_off_a_bump_and_is_seeded():
    p = RandomWalkParams(step=0.5)
    walk = RandomWalk(p, np.random.default_rng(3))
    plan = walk.observe([], [])
    assert plan[-1] == Command.forward(0.5) and len(plan) <= 2
    assert plan[0].kind == "forward" or abs(plan[0].value) <= p.wander + 1e-3
    for cmd in list(plan):
        walk.outcome(cmd, cmd.value, bumped=cmd.kind == "forward")
    back = walk.observe([], [])
    assert back[0] == Command.forward(-p.backoff)
    assert abs(back[1].value) >= math.pi / 2 - 1e-3  # 90-270 degrees, wrapped to +-180
    again = RandomWalk(p, np.random.default_rng(3)).observe([], [])
    assert again == plan


def _grid_with_unknown_east() -> Grid:
    """A walled free area (x 0.1-0.7 m, y 0.1-1.1 m) whose east side opens onto unknown
    cells (x from 0.7 m)."""
    g = Grid.empty([0.0, 0.0], (12, 12), 0.1)
    g.marks[:, :7] = OCCUPIED
    g.marks[1:11, 1:7] = FREE
    return g


def test_frontier_target_is_the_nearest_boundary_with_unknown_space():
    g = _grid_with_unknown_east()
    path = frontier_target(g, np.array([0.15, 0.55, 0.0]), [], FrontierParams())
    assert path is not None
    end = path[-1]
    assert math.isclose(end[0], 0.65, abs_tol=1e-9)  # the last free column, next to unknown
    assert math.isclose(end[1], 0.55, abs_tol=1e-9)  # straight east: the nearest
    assert np.all(np.hypot(*np.diff(path, axis=0).T) <= math.sqrt(2) * 0.1 + 1e-9)
    # standing right at the frontier: it is nearer than min_distance, so the next one along
    near = frontier_target(g, np.array([0.55, 0.55, 0.0]), [], FrontierParams())
    assert near is not None and np.hypot(*(near[-1] - [0.55, 0.55])) >= 0.3 - 1e-9


def test_frontier_target_skips_visited_frontiers_and_walls():
    g = _grid_with_unknown_east()
    g.marks[:, 3] = OCCUPIED  # a wall between the robot and the frontier ...
    assert frontier_target(g, np.array([0.15, 0.55, 0.0]), [], FrontierParams()) is None
    g.marks[10, 3] = FREE  # ... with a gap at its north end: the path goes through it
    path = frontier_target(g, np.array([0.15, 0.55, 0.0]), [], FrontierParams())
    assert path is not None and path[:, 1].max() >= 1.0
    # every frontier cell already visited: none left
    seen = [[0.65, y] for y in np.arange(0.15, 1.1, 0.1)]
    assert frontier_target(_grid_with_unknown_east(), np.array([0.15, 0.55, 0.0]), seen,
                           FrontierParams(visited_radius=0.2)) is None


def _true_path(strategy: str, step: float, scans: int, tmp_path, room="walls", start=1):
    env = load_environment(room)
    policy, follow = make_policy(strategy, step, np.random.default_rng(5))
    out = tmp_path / f"{strategy}.jsonl"
    simulate_run(env, start, scans, 11, out, follow=follow, policy=policy)
    return env, read_trace(out)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_every_strategy_explores_the_room_without_leaving_it(strategy, tmp_path):
    env, tr = _true_path(strategy, 0.6, 30, tmp_path)
    xy = np.array([sc.true_pose[:2] for sc in tr.scans])
    lo, hi = env.bounds()
    assert np.all((xy >= lo) & (xy <= hi))
    cells = {tuple(c) for c in np.floor(xy / 0.5).astype(int)}
    assert len(cells) >= 8, f"{strategy} stayed in {len(cells)} half-metre cells"
    forward = [m for m in tr.moves if m["command"]["kind"] == "forward"]
    assert max(m["measured"] for m in forward) <= 0.6 + 0.01


def test_frontier_explorer_turns_towards_the_frontier_not_the_open_space():
    """Facing north in a free area whose only frontier lies east, with no echo anywhere
    (every direction equally open), the explorer turns right and drives one step."""
    from thesis_lib.robot.strategies import FrontierExplorer

    fx = FrontierExplorer(FrontierParams(step=0.3))
    grid = _grid_with_unknown_east()
    fx.loc.mapper.grid = lambda: grid
    pose = np.array([0.15, 0.55, math.pi / 2])

    def fake_scan(angles, ranges, odometry):
        fx.loc.x = pose.copy()
        fx.loc.viewpoints.append(pose[:2].copy())
        return pose.copy()

    fx.loc.add_scan = fake_scan
    angles = np.arange(20) * math.radians(18.0)
    plan = fx.observe(angles, np.full(20, np.nan), odometry=pose)
    assert plan[0].kind == "turn" and math.isclose(plan[0].value, -math.pi / 2, abs_tol=0.2)
    assert plan[1] == Command.forward(0.3)
    assert fx.target is not None and math.isclose(fx.target[0], 0.65, abs_tol=1e-9)


def test_a_frontier_it_cannot_get_nearer_to_is_given_up():
    """Yamauchi's inaccessible frontiers: a robot that stays put (as if every move were
    blocked) gives up its frontier after ``patience`` steps and aims at another."""
    from thesis_lib.robot.strategies import FrontierExplorer

    fx = FrontierExplorer(FrontierParams(step=0.3, patience=3))
    grid = _grid_with_unknown_east()
    fx.loc.mapper.grid = lambda: grid
    pose = np.array([0.15, 0.55, 0.0])

    def fake_scan(angles, ranges, odometry):
        fx.loc.x = pose.copy()
        return pose.copy()  # viewpoints are not recorded: nothing is ever "visited"

    fx.loc.add_scan = fake_scan
    targets = []
    for _ in range(5):
        fx.observe(np.zeros(0), np.zeros(0), odometry=pose)
        targets.append(fx.target.copy())
    assert np.allclose(targets[0], targets[2])  # aimed at three times ...
    assert len(fx.inaccessible) == 1 and np.allclose(fx.inaccessible[0], targets[0])
    assert np.hypot(*(targets[3] - targets[0])) > 0.3  # ... then another frontier


def test_frontier_exploration_covers_more_than_the_random_walk(tmp_path):
    """From the same start, frontier exploration covers more of the walls room in 40 scans
    than the random walk does."""
    cover = {}
    for strategy in ("frontier", "random"):
        _env, tr = _true_path(strategy, 0.3, 40, tmp_path)
        xy = np.array([sc.true_pose[:2] for sc in tr.scans])
        cover[strategy] = len({tuple(c) for c in np.floor(xy / 0.3).astype(int)})
    assert cover["frontier"] > cover["random"], cover


def test_hybrid_leaves_the_wall_after_a_closed_loop():
    h, _ = make_policy("hybrid", 0.3, np.random.default_rng(0))
    assert isinstance(h, HybridExplorer)
    h.loc.viewpoints = [np.array([0.5, 0.5])] + [np.array([5.0, 5.0])] * 20
    h.loc.x = np.array([0.55, 0.5, 0.0])
    # the next scan is taken back at (0.55, 0.5): within loop_radius of a viewpoint 20 old
    h.loc.add_scan = lambda a, r, o: h.loc.x.copy()
    h.observe(np.zeros(0), np.zeros(0), odometry=np.array([0.55, 0.5, 0.0]))
    assert h.active is h.frontier
    h2, _ = make_policy("hybrid", 0.3, np.random.default_rng(0))
    h2.loc.viewpoints = [np.array([5.0, 5.0])] * 20
    h2.loc.x = np.array([0.55, 0.5, 0.0])
    h2.loc.add_scan = lambda a, r, o: h2.loc.x.copy()
    h2.observe(np.zeros(0), np.zeros(0), odometry=np.array([0.55, 0.5, 0.0]))
    assert h2.active is h2.follower


# ---- the sweep -----------------------------------------------------------------------------
def test_sweep_is_identical_on_one_and_two_workers_and_skips_finished_tasks(tmp_path):
    a, b = tmp_path / "one", tmp_path / "two"
    r1 = thesis("strategies", *SMALL, "--workers", "1", "--out", a, "--json")
    assert r1.returncode == 0, r1.stderr
    s1 = json.loads(r1.stdout)
    assert (s1["tasks"], s1["ran"], s1["skipped"], s1["failed"]) == (8, 8, 0, [])
    r2 = thesis("strategies", *SMALL, "--workers", "2", "--out", b, "--json")
    assert r2.returncode == 0, r2.stderr
    assert (a / "results.csv").read_bytes() == (b / "results.csv").read_bytes()
    df = pd.read_csv(a / "results.csv")
    assert len(df) == 8 * 2 * 2  # tasks x mappers x counts
    assert set(df["scans"]) == {3, 6} and (df.groupby("run")["distance"].max() > 0).all()
    # run again: nothing to do, the same bytes
    r3 = thesis("strategies", *SMALL, "--workers", "1", "--out", a, "--json")
    s3 = json.loads(r3.stdout)
    assert (s3["ran"], s3["skipped"]) == (0, 8)
    assert (a / "results.csv").read_bytes() == (b / "results.csv").read_bytes()


def test_an_interrupted_sweep_resumes_without_redoing_finished_tasks(tmp_path):
    ref, out = tmp_path / "ref", tmp_path / "cut"
    assert thesis("strategies", *SMALL, "--workers", "1", "--out", ref).returncode == 0
    exe = Path(sys.executable).parent / "thesis"
    proc = subprocess.Popen([str(exe), "strategies", *SMALL, "--workers", "1", "--out",
                             str(out), "--quiet"], env=subprocess_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "tasks").glob("*.json"))) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group: client and workers
    proc.wait(timeout=60)
    done = {p.name: p.read_bytes() for p in (out / "tasks").glob("*.json")}
    assert 2 <= len(done) < 8
    assert not (out / "results.csv").exists()
    r = thesis("strategies", *SMALL, "--workers", "1", "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["skipped"] == len(done) and s["ran"] == 8 - len(done)
    for name, data in done.items():  # finished tasks were not redone
        assert (out / "tasks" / name).read_bytes() == data
    assert (out / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()


def test_a_separate_dask_cluster_gives_the_same_results(tmp_path):
    ref = tmp_path / "local"
    assert thesis("strategies", *SMALL, "--workers", "2", "--out", ref).returncode == 0
    bindir = Path(sys.executable).parent
    sched_file = tmp_path / "scheduler.json"
    env = subprocess_env()
    procs = [subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file",
                               str(sched_file)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(bindir / "dask"), "worker", address, "--nthreads", "1",
                 "--no-dashboard", "--host", "127.0.0.1"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        out = tmp_path / "cluster"
        r = thesis("strategies", *SMALL, "--scheduler", address, "--out", out, "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["ran"] == 8
        assert (out / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()
    finally:
        for p in procs[::-1]:
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


def test_a_failing_task_is_reported_with_its_key_and_the_others_finish(tmp_path):
    from dask.distributed import Client

    from thesis_lib import world
    from thesis_lib.jsonio import load_json
    from thesis_lib.sonar.model import THESIS_MODEL

    params = S.SweepParams(rooms=("walls", "empty"), strategies=("wall",), steps=(0.3,),
                           runs=1, scans=3, counts=(3,), mappers=("leerecce",))
    envs = {r: load_json(world.resolve(r)) for r in params.rooms}
    envs["empty"] = dict(envs["empty"], features="not a list")  # breaks in the worker
    with Client(processes=False, n_workers=1, threads_per_worker=1,
                dashboard_address=None) as client:
        outcome = S.run_sweep(params, tmp_path, THESIS_MODEL.to_json(), envs, client=client)
    assert outcome.ran == 1 and [n for n, _ in outcome.failed] == ["empty-wall-0.30-run-00"]
    assert "features" in outcome.failed[0][1]
    df = pd.read_csv(tmp_path / "results.csv")
    assert set(df["room"]) == {"walls"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["failed"][0]["task"] == "empty-wall-0.30-run-00"


@pytest.mark.parametrize("args, field", [
    (["--steps", "0.3,x"], "--steps"),
    (["--steps", "0"], "--steps"),
    (["--strategies", "wall,spiral"], "--strategies"),
    (["--mappers", "bayes,elfes"], "--mappers"),
    (["--rooms", "walls,nowhere"], "nowhere"),
    (["--runs", "0"], "--runs"),
    (["--runs", "11"], "starts"),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
    (["--world", "model", "--sonar", "radius=0.01"], "--sonar"),
    (["--sonar", "radius=abc"], "--sonar"),  # parsed at the command line, not in a worker
])
def test_bad_arguments_get_one_clear_error(run_cli, tmp_path, args, field):
    code, out, err = run_cli(["strategies", "--out", tmp_path / "o", *args])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], err
    assert not (tmp_path / "o").exists()


def test_a_folder_of_other_settings_is_refused(run_cli, tmp_path):
    from thesis_lib.sonar.model import load_default_model

    settings = S.SweepParams(scans=7, counts=(3, 6)).settings(load_default_model().to_json())
    S.TaskStore(tmp_path, settings)
    before = (tmp_path / "sweep.json").read_bytes()
    code, _out, err = run_cli(["strategies", *SMALL, "--out", tmp_path])
    assert code == 2 and "sweep.json" in err and "'scans'" in err, err
    assert (tmp_path / "sweep.json").read_bytes() == before


def test_an_unreachable_scheduler_is_one_clear_error(run_cli, tmp_path):
    code, _out, err = run_cli(["strategies", *SMALL, "--scheduler", "tcp://127.0.0.1:9",
                               "--out", tmp_path / "o"])
    assert code == 2 and "--scheduler" in err and len(err.strip().splitlines()) == 1, err


# ---- the analysis --------------------------------------------------------------------------
def _fake_results(gain: float) -> pd.DataFrame:
    """Results where frontier exploration at 0.3 m beats wall following by ``gain`` at
    every distance, in every room and run, and the rest equal wall following."""
    rng = np.random.default_rng(0)
    rows = []
    for room in ("empty", "walls", "columns"):
        for run in range(4):
            base = rng.uniform(0.3, 0.5)
            for s, st in (("wall", 0.3), ("wall", 0.9), ("frontier", 0.3)):
                for mapper in ("bayes", "leerecce"):
                    for n in (1, 50, 100):
                        d = (n - 1) * st
                        q = base + 0.003 * d + (gain if s == "frontier" else 0.0) \
                            + rng.normal(0, 0.002)
                        rows.append(dict(room=room, strategy=s, step=st, run=run, mapper=mapper,
                                         scans=n, distance=d, quality=q, true_within=q,
                                         pose_error=0.05 * st + rng.normal(0, 0.001),
                                         bumps=0))
    return pd.DataFrame(rows)


def test_the_claims_find_a_better_strategy_only_when_there_is_one():
    better = {c.id: c for c in S.claims(_fake_results(0.1))}
    assert better["ch9.strategies-better"].verdict == "holds"
    assert "frontier at 0.3 m" in better["ch9.strategies-better"].our_value
    assert better["ch9.strategies-localisation"].verdict == "holds"
    same = {c.id: c for c in S.claims(_fake_results(0.0))}
    assert same["ch9.strategies-better"].verdict == "fails"
    assert all(c.simulated for c in same.values())


def test_quality_at_equal_distance_is_interpolated_and_never_extrapolated():
    df = pd.DataFrame([dict(room="walls", strategy="wall", step=0.3, run=0, mapper="bayes",
                            scans=n, distance=d, quality=q)
                       for n, d, q in ((1, 0.0, 0.0), (10, 2.0, 0.4), (20, 4.0, 0.5))])
    v = S.at_distance(df, 3.0)
    assert math.isclose(v["value"].iloc[0], 0.45) and bool(v["reached"].iloc[0])
    far = S.at_distance(df, 9.0)
    assert math.isclose(far["value"].iloc[0], 0.5) and not bool(far["reached"].iloc[0])
    c = S.distance_curves(df, spacing=1.0)
    assert c["distance"].max() == 4.0 and math.isclose(
        c.loc[c["distance"] == 1.0, "mean"].iloc[0], 0.2)
