"""Exploration strategies re-evaluated with the Bayesian mapper (9.6.6, issue 24).

Lee and Recce (1997) compared exploration strategies with their own map-maker, which needs
steps of about 30 cm; the thesis's chapter 9 data all came from 30 cm wall following, and
9.6.6 proposes repeating the comparison with the new mapper, which can map with any step
length ("large step sizes, however, can lead to localisation errors"). This module is that
experiment, as a sweep of independent tasks:

- a *task* is one (room, strategy, step, run): ARNE, simulated, explores ``room`` from its
  start pose ``run`` with ``strategy`` (:mod:`thesis_lib.robot.strategies`) in steps of
  ``step`` metres for ``scans`` scans; Lee and Recce's EKF localises the trace (9.4.2, as
  for every chapter 9 run); each mapper maps the first ``n`` scans for every ``n`` in
  ``counts``, and each map is scored: map quality (4.5.6), the wall accuracy within 5 cm
  (:func:`~thesis_lib.mapping.quality.wall_accuracy`), the chamfer distances, with the
  distance the robot had driven (its encoders), the robot's clock (simulated seconds) and
  the bumps so far, and the EKF's mean position error against the simulator's true pose;
- the robot's seed is ``seed + run`` and its start pose is start ``run`` of the room, for
  every strategy and step (so the strategies meet the same robot, world and noise); a
  strategy's own random choices come from a generator seeded by the whole key. A task is
  therefore a pure function of its key and the sweep's settings: the results do not
  depend on the scheduler, the number of workers or the order of completion;
- :func:`run_sweep` hands the tasks to a ``dask.distributed`` client (a LocalCluster of
  worker processes, or an existing cluster), writes each finished task's rows to
  ``DIR/tasks/KEY.json`` as it arrives (atomically), skips the tasks already there, and
  then writes ``DIR/results.csv`` (one row per room, strategy, step, run, mapper and scan
  count, sorted by key) and ``DIR/summary.json``. ``DIR/sweep.json`` records the settings
  the task files were computed with; a re-run with other settings is refused.

:func:`claims` answers 9.6.6's question at equal distance travelled (simulated data; the
runs are computed in the physical world, or drawn from the chapter 8 models when ``world``
is ``model``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from thesis_lib import SOFTWARE
from thesis_lib.claims import Claim, verdict
from thesis_lib.errors import InputError
from thesis_lib.experiments.stats import paired_test
from thesis_lib.experiments.tables import write_csv
from thesis_lib.jsonio import dumps, load_json, write_json

ROOMS = ("empty", "walls", "columns")
MAPPERS = ("bayes", "leerecce")
MAPPER_NAMES = {"bayes": "Bayesian (ch. 9)", "leerecce": "Lee and Recce"}
DEFAULT_COUNTS = (1,) + tuple(range(5, 101, 5))
COLUMNS = ("room", "strategy", "step", "run", "mapper", "scans", "distance", "time", "bumps",
           "quality", "journeys", "succeeded", "true_within", "mapped_within",
           "chamfer_true_to_map", "chamfer_map_to_true", "features", "walls", "pose_error")
TOLERANCE = 0.05  # m, the wall accuracy's tolerance
BASELINE = ("wall", 0.3)  # the thesis's data: wall following in 30 cm steps (9.4.3, 9.6.6)
ALPHA = 0.05
LONG_STEP_MARGIN = 0.05  # quality: a loss smaller than this is "can map with any step" (ours)


@dataclass(frozen=True)
class SweepParams:
    """What a sweep runs. Only ``scans``, ``counts``, ``seed``, ``world``, ``sonar`` and the
    sensor model change a task's result; the rest select which tasks there are."""

    rooms: tuple[str, ...] = ROOMS
    strategies: tuple[str, ...] = ("wall", "random", "frontier")
    steps: tuple[float, ...] = (0.3, 0.6, 0.9)
    runs: int = 10
    scans: int = 100
    mappers: tuple[str, ...] = MAPPERS
    counts: tuple[int, ...] = DEFAULT_COUNTS  # scan counts the maps are scored at
    seed: int = 0  # run K uses the robot seed ``seed + K`` and start pose K
    world: str = "physical"  # physical: acoustics; model: chapter 8's models draw the echoes
    sonar: str = ""  # the physical world's settings, KEY=VALUE,... (``--sonar``)

    def __post_init__(self):
        from thesis_lib.robot.strategies import STRATEGIES

        _need(self.rooms, "--rooms")
        _need(self.strategies, "--strategies")
        _need(self.steps, "--steps")
        _need(self.mappers, "--mappers")
        for s in self.strategies:
            if s not in STRATEGIES:
                raise InputError(f"unknown strategy {s!r} (one of {', '.join(STRATEGIES)})",
                                 field="--strategies")
        for m in self.mappers:
            if m not in MAPPERS:
                raise InputError(f"unknown mapper {m!r} (one of {', '.join(MAPPERS)})",
                                 field="--mappers")
        for st in self.steps:
            if not (isinstance(st, (int, float)) and math.isfinite(st) and 0.05 <= st <= 2.0):
                raise InputError(f"step lengths are metres between 0.05 and 2, got {st}",
                                 field="--steps")
        if self.runs < 1:
            raise InputError("must be at least 1", field="--runs")
        if self.scans < 1:
            raise InputError("must be at least 1", field="--scans")
        if not self.counts or min(self.counts) < 1:
            raise InputError("scan counts must be positive integers", field="--counts")
        self.world_of()  # --world and --sonar checked (and parsed) here, not in a worker
        for field_name, values in (("--rooms", self.rooms), ("--strategies", self.strategies),
                                   ("--steps", self.steps), ("--mappers", self.mappers)):
            if len(set(values)) != len(values):
                raise InputError("lists a value twice", field=field_name)

    def world_of(self):
        """The :class:`~thesis_lib.sonar.worlds.World` the runs are simulated in."""
        return world_spec(self.world, self.sonar)

    def settings(self, model_json: dict) -> dict:
        """What the task files depend on (``sweep.json``)."""
        return {"software": SOFTWARE, "scans": self.scans, "counts": list(self.counts),
                "seed": self.seed, "world": self.world, "sonar": self.sonar,
                "model_sha256": hashlib.sha256(dumps(model_json).encode()).hexdigest()}


def world_spec(name: str, sonar: str):
    """The :class:`~thesis_lib.sonar.worlds.World` of a sweep's ``world`` and ``sonar``
    strings (how the settings travel to the workers)."""
    from thesis_lib.sonar.worlds import WORLDS, world_from

    if name not in WORLDS:
        raise InputError(f"must be one of {', '.join(WORLDS)}", field="--world")
    return world_from(name, sonar or None)


def _need(values, name: str) -> None:
    if not values:
        raise InputError("no values given", field=name)


# ---- tasks ---------------------------------------------------------------------------------
def step_name(step: float) -> str:
    return f"{step:.2f}"


def task_name(key: tuple) -> str:
    """``room-strategy-0.30-run-03``: a task file's stem."""
    room, strategy, step, run = key
    return f"{room}-{strategy}-{step_name(step)}-run-{run:02d}"


def task_keys(params: SweepParams) -> list[tuple]:
    """Every (room, strategy, step, run) of the sweep, in results order."""
    return [(room, s, float(st), k) for room in params.rooms for s in params.strategies
            for st in params.steps for k in range(params.runs)]


def policy_seed(seed: int, key: tuple) -> np.random.SeedSequence:
    """The seed of a strategy's own random choices: a function of the key alone."""
    room, strategy, step, run = key
    return np.random.SeedSequence([int(seed), zlib.crc32(room.encode()),
                                   zlib.crc32(strategy.encode()), int(round(step * 1000)),
                                   int(run)])


def task_spec(params: SweepParams, envs: dict, model_json: dict) -> dict:
    """What every task needs besides its key, as plain data (it travels to remote workers:
    the environments and the model go by value, not by file name)."""
    return {"scans": params.scans, "counts": list(params.counts), "seed": params.seed,
            "world": params.world, "sonar": params.sonar, "mappers": list(params.mappers),
            "environments": envs, "model": model_json}


def run_task(key: tuple, spec: dict) -> dict:
    """One task: simulate, localise, map at every count, score. Returns ``{"key", "rows",
    "steps"}`` (plain data; deterministic given ``key`` and ``spec``)."""
    import tempfile

    from thesis_lib import trace
    from thesis_lib.mapping import bayes
    from thesis_lib.mapping.ekf import localise, pose_errors
    from thesis_lib.mapping.leerecce import LeeRecceMapper
    from thesis_lib.mapping.quality import assess, make_journeys, wall_accuracy
    from thesis_lib.robot.runs import simulate_run
    from thesis_lib.robot.strategies import make_policy
    from thesis_lib.sonar.model import model_from_json
    from thesis_lib.world import parse_environment

    room, strategy, step, run = key
    env = parse_environment(spec["environments"][room], path=f"<{room}>")
    if not 0 <= run < len(env.starts):
        raise InputError(f"room {room} has {len(env.starts)} start poses: run {run} has none",
                         field="--runs")
    model = model_from_json(spec["model"])
    policy, follow = make_policy(strategy, step, np.random.default_rng(
        policy_seed(spec["seed"], key)))
    world = world_spec(spec["world"], spec["sonar"])
    with tempfile.TemporaryDirectory(prefix="thesis-strategy-") as tmp:
        out = Path(tmp) / "run.jsonl"
        simulate_run(env, run, spec["scans"], spec["seed"] + run, out, follow=follow,
                     policy=policy, world=world)
        tr = trace.read_trace(out)
    scans = tr.scans
    loc = localise(scans)
    scans = [replace(sc, pose=np.asarray(p, float)) for sc, p in zip(scans, loc.poses,
                                                                     strict=True)]
    pe, _ = pose_errors(loc.poses, [sc.true_pose for sc in scans])
    # the robot's encoders: distance driven (forward and back) and bumps before each scan
    dist_at, bumps_at, d, b = [], [], 0.0, 0
    moves = iter(tr.moves)
    pending = next(moves, None)
    for sc in scans:
        while pending is not None and pending["step"] < sc.step:
            if pending["command"]["kind"] == "forward":
                d += abs(float(pending["measured"]))
                b += bool(pending.get("bumped", False))
            pending = next(moves, None)
        dist_at.append(d)
        bumps_at.append(b)
    counts = sorted({c for c in spec["counts"] if c <= len(scans)} | {len(scans)})
    journeys = make_journeys(env)
    rows = []
    base = {"room": room, "strategy": strategy, "step": step, "run": run}
    lr = LeeRecceMapper() if "leerecce" in spec["mappers"] else None
    done = 0
    for n in counts:
        maps = {}
        if lr is not None:
            for sc in scans[done:n]:
                lr.add_scan(sc.best_pose, sc.angles, sc.ranges)
            done = n
            maps["leerecce"] = lr.to_map()
        if "bayes" in spec["mappers"]:
            maps["bayes"] = bayes.build(scans[:n], model=model).sonar_map
        for mapper in spec["mappers"]:
            smap = maps[mapper]
            q = assess(smap, env, journeys)
            wa, wb = smap.wall_arrays()
            tw, mw = wall_accuracy(env, wa, wb, tolerance=TOLERANCE)
            rows.append(dict(base, mapper=mapper, scans=n, distance=dist_at[n - 1],
                             time=float(scans[n - 1].t), bumps=bumps_at[n - 1],
                             quality=q["quality"], journeys=q["journeys"],
                             succeeded=q["succeeded"], true_within=tw, mapped_within=mw,
                             chamfer_true_to_map=q["chamfer_true_to_map"],
                             chamfer_map_to_true=q["chamfer_map_to_true"],
                             features=len(smap.features), walls=len(wa),
                             pose_error=float(pe[:n].mean())))
    return {"key": list(key), "rows": [_plain(r) for r in rows], "steps": len(scans)}


def _plain(row: dict) -> dict:
    """A row of JSON-safe plain values, floats rounded to 9 significant digits (the CSV
    keeps 6): nothing below that reaches a written result."""
    out = {}
    for k, v in row.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            out[k] = int(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = None if not math.isfinite(float(v)) else float(f"{float(v):.9g}")
        else:
            out[k] = v
    return out


# ---- the task store ------------------------------------------------------------------------
def check_settings(out: str | Path, settings: dict) -> bool:
    """Whether ``out`` already holds a sweep; an InputError naming ``sweep.json`` and the
    field if that sweep was computed with other settings (its task files would not fit)."""
    manifest = Path(out) / "sweep.json"
    if not manifest.exists():
        return False
    have = load_json(manifest)
    if not isinstance(have, dict):
        raise InputError("expected a JSON object", path=manifest)
    for k, v in settings.items():
        if have.get(k) != v:
            raise InputError(f"this folder holds a sweep with {k} = {json.dumps(have.get(k))}"
                             f", not {json.dumps(v)}: use another --out, or delete it",
                             path=manifest, field=k)
    return True


class TaskStore:
    """``DIR/sweep.json`` (the settings) and ``DIR/tasks/KEY.json`` (one finished task)."""

    def __init__(self, out: str | Path, settings: dict):
        self.out = Path(out)
        self.tasks = self.out / "tasks"
        self.settings = settings
        if not check_settings(out, settings):
            self.out.mkdir(parents=True, exist_ok=True)
            write_json(self.out / "sweep.json", settings)
        self.tasks.mkdir(parents=True, exist_ok=True)

    def path(self, key: tuple) -> Path:
        return self.tasks / f"{task_name(key)}.json"

    def load(self, key: tuple) -> dict | None:
        """The finished task ``key``, or None (missing, or not a complete task file)."""
        p = self.path(key)
        if not p.exists():
            return None
        try:
            obj = json.loads(p.read_text(encoding="utf-8"))
        except (ValueError, OSError):
            return None
        if not isinstance(obj, dict) or tuple(obj.get("key", ())) != tuple(key) \
                or not isinstance(obj.get("rows"), list):
            return None
        return obj

    def save(self, result: dict) -> None:
        """Write one finished task atomically (a crash leaves the old file or none)."""
        key = tuple(result["key"])
        key = (key[0], key[1], float(key[2]), int(key[3]))
        p = self.path(key)
        tmp = p.with_suffix(".json.tmp")
        tmp.write_text(dumps(result) + "\n", encoding="utf-8")
        os.replace(tmp, p)


# ---- the sweep -----------------------------------------------------------------------------
@dataclass
class SweepOutcome:
    ran: int = 0
    skipped: int = 0
    failed: list = field(default_factory=list)  # (task name, error)


def run_sweep(params: SweepParams, out: str | Path, model_json: dict, envs: dict, *,
              client, progress: Callable[[int], None] | None = None,
              on_total: Callable[[int], None] | None = None) -> SweepOutcome:
    """Run the sweep's unfinished tasks on the dask ``client`` and write the outputs.

    Each finished task is saved as it arrives; a failed one is recorded with its key while
    the others go on. ``progress(k)`` is called with the number of tasks just finished.
    """
    from dask.distributed import as_completed

    store = TaskStore(out, params.settings(model_json))
    keys = task_keys(params)
    todo = [k for k in keys if store.load(k) is None]
    outcome = SweepOutcome(skipped=len(keys) - len(todo))
    if on_total is not None:
        on_total(len(todo))
    if todo:
        spec = client.scatter(task_spec(params, envs, model_json), broadcast=True)
        futures = {client.submit(run_task, k, spec, key=f"strategy-task-{task_name(k)}",
                                 pure=False): k for k in todo}
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                store.save(fut.result())
                outcome.ran += 1
            except Exception as exc:  # noqa: BLE001 -- reported per task; the others finish
                outcome.failed.append((task_name(k), f"{type(exc).__name__}: {exc}"))
            finally:
                fut.release()
            if progress is not None:
                progress(1)
    write_outputs(store, params, outcome)
    return outcome


def write_outputs(store: TaskStore, params: SweepParams, outcome: SweepOutcome) -> dict:
    """``results.csv`` from the finished tasks (sorted by key), and ``summary.json``."""
    rows = []
    for k in task_keys(params):
        res = store.load(k)
        if res is not None:
            rows += res["rows"]
    write_csv(store.out / "results.csv", rows, COLUMNS)
    summary = summarise(rows, params, outcome)
    write_json(store.out / "summary.json", summary)
    return summary


def summarise(rows: list[dict], params: SweepParams, outcome: SweepOutcome) -> dict:
    """The sweep's summary: what ran, and per strategy, step and mapper the means at the
    last scan count (quality, wall accuracy, distance, pose error)."""
    groups: dict = {}
    last = {}
    for r in rows:
        k = (r["room"], r["strategy"], r["step"], r["run"], r["mapper"])
        if r["scans"] >= last.get(k, (0,))[0]:
            last[k] = (r["scans"], r)
    for (_room, s, st, _run, m), (_n, r) in sorted(last.items()):
        groups.setdefault((s, st, m), []).append(r)
    table = []
    for (s, st, m), rs in sorted(groups.items()):
        table.append({"strategy": s, "step": st, "mapper": m, "runs": len(rs),
                      **{f"mean_{c}": _mean([r[c] for r in rs]) for c in (
                          "quality", "true_within", "mapped_within", "distance",
                          "pose_error", "bumps")}})
    total = len(task_keys(params))
    return {"software": SOFTWARE, "simulated": True, "world": params.world,
            "settings": {**asdict(params), "counts": list(params.counts)},
            "tasks": total, "complete": outcome.ran + outcome.skipped, "ran": outcome.ran,
            "skipped": outcome.skipped,
            "failed": [{"task": n, "error": e} for n, e in outcome.failed],
            "rows": len(rows), "at_last_scan": table}


def _mean(values) -> float | None:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return float(f"{np.mean(v):.6g}") if v else None


# ---- analysis ------------------------------------------------------------------------------
def load_results(data_dir: str | Path):
    """``results.csv`` of a sweep folder as a DataFrame."""
    import pandas as pd

    path = Path(data_dir) / "results.csv"
    if not path.exists():
        raise InputError("missing results.csv (run `thesis strategies` first)", path=path)
    return pd.read_csv(path, keep_default_na=True)


def reference_distance(df) -> float:
    """The distance (m) at which configurations are compared: the shortest distance the
    baseline (30 cm wall following) drove in a whole run, so every baseline run gets
    there."""
    s, st = BASELINE
    b = df[(df["strategy"] == s) & (np.isclose(df["step"], st))]
    if b.empty:
        raise InputError("the sweep has no 30 cm wall-following runs to compare with",
                         field="--strategies")
    last = b.loc[b.groupby(["room", "run", "mapper"])["scans"].idxmax()]
    return float(last["distance"].min())


def at_distance(df, distance: float, measure: str = "quality"):
    """Each run's ``measure`` at ``distance`` m travelled, linearly interpolated between
    the scored scan counts (a run that never drove that far gives its last value; the
    ``reached`` column says which). One row per room, strategy, step, run and mapper."""
    import pandas as pd

    out = []
    for key, g in df.sort_values("scans").groupby(["room", "strategy", "step", "run",
                                                   "mapper"], sort=True):
        x = g["distance"].to_numpy(float)
        y = g[measure].to_numpy(float)
        ok = np.isfinite(y)
        x, y = x[ok], y[ok]
        if len(x) == 0:
            continue
        reached = bool(x[-1] >= distance)
        v = float(np.interp(distance, x, y)) if reached else float(y[-1])
        out.append(dict(zip(("room", "strategy", "step", "run", "mapper"), key, strict=True),
                        value=v, reached=reached))
    return pd.DataFrame(out)


def distance_curves(df, measure: str = "quality", spacing: float = 1.0):
    """Mean and s.e.m. over runs (all rooms) of ``measure`` against distance travelled, on
    a grid every ``spacing`` m, per strategy, step and mapper; a run counts at a distance
    only up to the farthest it drove (``runs`` says how many did)."""
    import pandas as pd

    top = float(df["distance"].max()) if len(df) else 0.0
    grid = np.arange(0.0, top + 1e-9, spacing)
    out = []
    for (s, st, m), g in df.groupby(["strategy", "step", "mapper"], sort=True):
        vals = []
        for _k, r in g.sort_values("scans").groupby(["room", "run"], sort=True):
            x = r["distance"].to_numpy(float)
            y = r[measure].to_numpy(float)
            v = np.interp(grid, x, y)
            v[(grid > x[-1]) | (grid < x[0])] = np.nan
            vals.append(v)
        a = np.array(vals)
        ok = np.isfinite(a)
        n = ok.sum(axis=0)
        z = np.where(ok, a, 0.0)
        mean = np.divide(z.sum(axis=0), n, out=np.full(len(grid), np.nan), where=n > 0)
        ss = (np.where(ok, a - mean, 0.0) ** 2).sum(axis=0)
        sd = np.sqrt(np.divide(ss, n - 1, out=np.full(len(grid), np.nan), where=n > 1))
        out.append(pd.DataFrame({"strategy": s, "step": st, "mapper": m, "distance": grid,
                                 "mean": mean, "sem": sd / np.sqrt(np.maximum(n, 1)),
                                 "runs": n}))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def comparisons(df, distance: float, mapper: str, measure: str = "quality"):
    """Every configuration against the baseline at ``distance``: paired over (room, run),
    with Holm's correction over the configurations. A DataFrame, best first."""
    import pandas as pd

    v = at_distance(df[df["mapper"] == mapper], distance, measure)
    s0, st0 = BASELINE
    base = v[(v["strategy"] == s0) & np.isclose(v["step"], st0)].set_index(["room", "run"])
    rows = []
    for (s, st), g in v.groupby(["strategy", "step"], sort=True):
        if s == s0 and math.isclose(st, st0):
            continue
        g = g.set_index(["room", "run"])
        common = base.index.intersection(g.index)
        t = paired_test(g.loc[common, "value"], base.loc[common, "value"])
        rows.append({"strategy": s, "step": st, "mapper": mapper, "reached": int(
            g.loc[common, "reached"].sum()), **t})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    for side in ("p_greater", "p_less"):
        out[side + "_holm"] = _holm(out[side].to_numpy(float))
    return out.sort_values("diff", ascending=False, kind="stable").reset_index(drop=True)


def _long_step_tests(df, distance: float, mapper: str) -> list[dict]:
    """Wall following with each step longer than 30 cm against 30 cm, at ``distance``,
    paired over (room, run), Holm over the longer steps."""
    v = at_distance(df[(df["mapper"] == mapper) & (df["strategy"] == "wall")], distance)
    base = v[np.isclose(v["step"], BASELINE[1])].set_index(["room", "run"])["value"]
    tests = []
    for st in sorted(set(v["step"])):
        if st <= BASELINE[1] + 1e-9:
            continue
        g = v[np.isclose(v["step"], st)].set_index(["room", "run"])["value"]
        common = base.index.intersection(g.index)
        tests.append({"step": st, **paired_test(g.loc[common], base.loc[common])})
    for t, p in zip(tests, _holm(np.array([t["p_less"] for t in tests])), strict=True):
        t["p_less_holm"] = float(p)
    return tests


def _holm(p) -> np.ndarray:
    """Holm's step-down adjustment of the p-values ``p``."""
    from statsmodels.stats.multitest import multipletests

    return multipletests(np.asarray(p, float), method="holm")[1]


def summary_table(df, distance: float):
    """Mean over runs of quality and wall accuracy at ``distance``, and at the last scan,
    per strategy, step and mapper."""
    import pandas as pd

    parts = []
    for measure in ("quality", "true_within"):
        v = at_distance(df, distance, measure)
        parts.append(v.groupby(["strategy", "step", "mapper"])["value"].mean()
                     .rename(f"{measure}_at_{distance:.0f}m"))
    last = df.loc[df.groupby(["room", "strategy", "step", "run", "mapper"])["scans"].idxmax()]
    g = last.groupby(["strategy", "step", "mapper"])
    parts += [g["quality"].mean().rename("quality_last"),
              g["distance"].mean().rename("distance_last"),
              g["pose_error"].mean().rename("pose_error_last"),
              g["bumps"].mean().rename("bumps_last")]
    return pd.concat(parts, axis=1).reset_index()


def claims(df, simulated: bool = True) -> list[Claim]:
    """9.6.6's questions as claims, at equal distance travelled (see the module doc)."""
    dist = reference_distance(df)
    base_cm, base_m = f"{100 * BASELINE[1]:.0f} cm", f"{BASELINE[1]:g} m"  # the thesis's steps
    note = ("Simulated runs (ARNE, its rooms and its sonar are simulated; the thesis never "
            "ran this experiment). Compared at equal distance travelled, "
            f"{dist:.1f} m (the shortest whole run of {base_cm} wall following); paired over "
            "rooms and runs, one-sided Wilcoxon, Holm-corrected over the configurations.")
    out = []
    best = {}
    for mapper in ("bayes", "leerecce"):
        if mapper not in set(df["mapper"]):
            continue
        c = comparisons(df, dist, mapper)
        best[mapper] = c
    if "bayes" in best and not best["bayes"].empty:
        c = best["bayes"]
        top = c.iloc[0]
        sig = c[c["p_greater_holm"] < ALPHA]
        out.append(Claim(
            "ch9.strategies-better",
            "With the Bayesian mapper, some exploration strategy or step length gives better "
            f"maps than {base_cm} wall following for the same distance travelled (the question "
            "of 9.6.6)",
            "9.6.6 (proposed, not done in the thesis)", "not done",
            f"best: {top['strategy']} at {top['step']:.1f} m, quality {top['mean_a']:.3f} vs "
            f"{top['mean_b']:.3f} (p {top['p_greater_holm']:.3g}, n {top['n']}); "
            f"{len(sig)} of {len(c)} configurations significantly better, "
            f"{int((c['p_less_holm'] < ALPHA).sum())} significantly worse",
            f"map quality at equal distance, paired Wilcoxon against wall following {base_m}, "
            f"Holm over configurations, alpha {ALPHA}",
            verdict(len(sig) > 0), simulated=simulated, notes=note))
    if {"bayes", "leerecce"} <= set(best):
        long = {m: _long_step_tests(df, dist, m) for m in ("bayes", "leerecce")}
        if all(len(v) for v in long.values()):
            worse_l = sum(t["p_less_holm"] < ALPHA for t in long["leerecce"])
            kept_b = all(t["diff"] > -LONG_STEP_MARGIN for t in long["bayes"])
            parts = [f"{name}: " + ", ".join(
                f"{t['step']:.1f} m {t['diff']:+.3f} (p {t['p_less_holm']:.3g})"
                for t in long[m]) for m, name in (("bayes", "Bayes"), ("leerecce", "L&R"))]
            out.append(Claim(
                "ch9.strategies-long-steps",
                "The new mapper can build maps with any step length, whereas Lee and "
                f"Recce's suffers with steps longer than about {base_cm}: at equal distance "
                "travelled, wall following with longer steps maps significantly worse with "
                "Lee and Recce's map-maker, and loses less than "
                f"{LONG_STEP_MARGIN} in quality with the Bayesian mapper",
                "9.6.6", "stated as a reason, not measured",
                f"quality difference from {base_cm} steps; " + "; ".join(parts),
                f"paired one-sided Wilcoxon (worse) against wall following {base_m} over rooms "
                f"and runs, Holm over the longer steps, alpha {ALPHA}; margin "
                f"{LONG_STEP_MARGIN} "
                "(ours) on the mean difference for the Bayesian mapper",
                verdict(worse_l == len(long["leerecce"]) and kept_b), simulated=simulated,
                notes=note))
        from scipy import stats

        vals = {m: at_distance(df[df["mapper"] == m], dist) for m in ("bayes", "leerecce")}
        means = {m: v.groupby(["strategy", "step"])["value"].mean() for m, v in vals.items()}
        common = means["bayes"].index.intersection(means["leerecce"].index)
        top = {m: means[m].loc[common].idxmax() for m in means}
        tau = float(stats.kendalltau(means["bayes"].loc[common],
                                     means["leerecce"].loc[common]).statistic)
        same = top["bayes"][0] == top["leerecce"][0] and math.isclose(top["bayes"][1],
                                                                      top["leerecce"][1])
        # does each mapper's best beat the other mapper's best, under that mapper?
        sep = {}
        for m, other in (("bayes", "leerecce"), ("leerecce", "bayes")):
            v = vals[m]

            def config(c, v=v):
                return v[(v["strategy"] == c[0]) & np.isclose(v["step"], c[1])].set_index(
                    ["room", "run"])["value"]

            a, b = config(top[m]), config(top[other])
            idx = a.index.intersection(b.index)
            sep[m] = paired_test(a.loc[idx], b.loc[idx]) if not same else None
        if same:
            ok, seps = False, "the same configuration"
        else:
            ok = all(t["p_greater"] < ALPHA for t in sep.values())
            seps = "; ".join(f"under {MAPPER_NAMES[m]} its best beats the other's best by "
                             f"{t['diff']:+.3f} (p {t['p_greater']:.3g})"
                             for m, t in sep.items())
        out.append(Claim(
            "ch9.strategies-different",
            "Repeating Lee and Recce's comparison with the new mapper leads to different "
            "results: the best configuration differs between the two mappers",
            "9.6.6, 9.8 ('our intuition is that it would')", "expected, not measured",
            f"best at equal distance: Bayes {top['bayes'][0]} {top['bayes'][1]:.1f} m, Lee "
            f"and Recce {top['leerecce'][0]} {top['leerecce'][1]:.1f} m; {seps}; Kendall "
            f"tau of the {len(common)} configurations' mean qualities between the mappers "
            f"{tau:.2f}",
            "configuration with the largest mean quality at equal distance, per mapper; "
            "holds when each mapper's best beats the other's best under it (paired "
            f"one-sided Wilcoxon, alpha {ALPHA}), partly when the bests differ without that",
            "fails" if same else ("holds" if ok else "partly"), simulated=simulated,
            notes=note))
    # localisation errors with long steps (9.6.6)
    last = df.loc[df.groupby(["room", "strategy", "step", "run", "mapper"])["scans"].idxmax()]
    w = last[(last["strategy"] == "wall") & (last["mapper"] == last["mapper"].iloc[0])]
    steps = sorted(set(w["step"]))
    if len(steps) > 1:
        lo, hi = steps[0], steps[-1]
        a = w[np.isclose(w["step"], hi)].set_index(["room", "run"])["pose_error"]
        b = w[np.isclose(w["step"], lo)].set_index(["room", "run"])["pose_error"]
        common = a.index.intersection(b.index)
        t = paired_test(a.loc[common], b.loc[common])
        out.append(Claim(
            "ch9.strategies-localisation",
            "Large step sizes can lead to localisation errors: the EKF's mean position "
            "error over a wall-following run is larger with the longest steps than with "
            "the shortest",
            "9.6.6", "stated, not measured",
            f"{hi:.1f} m steps {t['mean_a']:.3f} m vs {lo:.1f} m steps {t['mean_b']:.3f} m "
            f"(p {t['p_greater']:.3g}, n {t['n']})",
            "mean EKF position error against true_pose over each whole run, one-sided "
            f"paired Wilcoxon over rooms and runs, alpha {ALPHA}",
            verdict(t["p_greater"] < ALPHA), simulated=simulated, notes=note))
    return out


__all__ = ["SweepParams", "ROOMS", "MAPPERS", "COLUMNS", "DEFAULT_COUNTS", "BASELINE",
           "task_keys", "task_name", "task_spec", "run_task", "policy_seed", "check_settings",
           "TaskStore",
           "SweepOutcome", "run_sweep", "write_outputs", "summarise", "load_results",
           "reference_distance", "at_distance", "distance_curves", "comparisons",
           "summary_table", "claims"]
