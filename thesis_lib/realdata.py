"""The methods on real sonar data: the Imperial College NXT arena scans (issue 10).

Three steps, each a pure function of arrays and parameter objects:

1. Headings from the data alone (9.7.1's joint search, in its simplest form). The scan
   positions are known, the headings not. Every scan's range profile has a flat minimum
   of width ~2 x the beam's dead zone around each wall's normal (the rough-wall shape of
   equation 8.1): :func:`wall_normals` reads those minima as wall lines ``(bearing,
   range)`` in the robot frame. A heading turns them into world lines (normal angle,
   offset); :func:`estimate_headings` searches the five headings jointly for the largest
   agreement between the lines of different scans (:func:`line_agreement`), by
   coordinate ascent with common shifts. No map is used. :func:`map_implied_headings`
   fits the same lines to the arena's walls instead: the reference the estimates are
   judged against.
2. The sensor model (9.7.2): the chapter 8 rough-wall family fitted with
   :mod:`thesis_lib.sonar.fit` to the readings that pass the beam test of figure 8.2, with
   the 10 cm spatial correspondence criterion of 8.3.3 / 9.7.2. The "distance the beam
   should see" is taken from the arena map, placed by the *estimated* headings: the only
   use of the map outside judging (said so in the report and :func:`correspondence`).
3. The maps (:func:`compare_maps`): every mapper on the five scans and on the 20-reading,
   18-degree subsample an ARNE scan would take, judged by :func:`thesis_lib.mapping.
   quality.assess` and by the count of spurious features.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy import ndimage

from thesis_lib import geometry
from thesis_lib.mapping import quality
from thesis_lib.sonar import fit as sonar_fit
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel, bin_probabilities, rough_wall
from thesis_lib.trace import Scan
from thesis_lib.world import Environment, Wall


@dataclass(frozen=True)
class HeadingParams:
    """Constants of the map-free heading search (our choices; the thesis has none)."""

    window: float = float(np.radians(20.0))  # rad, a minimum must be the least within +-20 deg
    tolerance: float = 0.015  # m, readings within 1.5 cm of the minimum belong to it
    min_width: int = 3  # readings a minimum needs
    max_width: float = float(np.radians(90.0))  # rad, wider plateaus are not one wall
    reach: float = 2.22  # m, the sensor's reliable range (2.10 m + 0.12 m offset)
    sd_angle: float = float(np.radians(6.0))  # rad, line normals agree within ~6 deg
    sd_offset: float = 0.03  # m, line offsets agree within ~3 cm
    span: float = float(np.radians(20.0))  # rad, headings searched in +-20 deg (README)
    step: float = float(np.radians(0.5))  # rad, search grid
    sweeps: int = 10  # coordinate-ascent sweeps


HEADINGS = HeadingParams()


def full_profile(scan: Scan, n: int = 360) -> np.ndarray:
    """The scan's ranges on a full ring of ``n`` bearings ``2 pi k / n`` (m); NaN where
    no echo or no reading (a dropout)."""
    out = np.full(n, np.nan)
    k = np.rint(geometry.wrap_angle(scan.angles) % geometry.TWO_PI / (geometry.TWO_PI / n))
    out[k.astype(int) % n] = scan.ranges
    return out


def wall_normals(profile, params: HeadingParams = HEADINGS) -> tuple[np.ndarray, np.ndarray]:
    """Wall lines seen by one full-ring scan: normal bearings (rad, robot frame) and
    perpendicular distances (m).

    A wall's readings are least, and flat, where the beam's dead zone holds the wall's
    normal (equation 8.1): a run of bearings whose ranges lie within ``tolerance`` of the
    least range within ``window`` is one wall, its normal at the run's middle.
    """
    r = np.asarray(profile, dtype=float)
    n = len(r)
    step = geometry.TWO_PI / n
    rr = np.where(np.isfinite(r), r, np.inf)
    w = int(round(params.window / step))
    m = ndimage.minimum_filter1d(rr, 2 * w + 1, mode="wrap")
    cand = (rr <= m + params.tolerance) & (m < params.reach)
    lab, _ = ndimage.label(cand)
    if cand[0] and cand[-1]:  # a run across bearing 0
        lab[lab == lab[-1]] = lab[0]
    bearings, dists = [], []
    for L in np.unique(lab[lab > 0]):
        idx = np.flatnonzero(lab == L)
        if idx[0] == 0 and idx[-1] == n - 1:
            cut = int(np.argmax(np.diff(idx)))
            idx = np.concatenate([idx[cut + 1:], idx[:cut + 1] + n])
        width = idx.max() - idx.min() + 1
        if width < params.min_width or width * step > params.max_width:
            continue
        bearings.append(float(geometry.wrap_angle(0.5 * (idx.min() + idx.max()) * step)))
        dists.append(float(rr[idx % n].min()))
    return np.array(bearings), np.array(dists)


def world_lines(position, bearings, dists, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """Normal angles (rad) and offsets ``n . x = offset`` (m) of a scan's wall lines."""
    normal = np.asarray(bearings) + heading
    return normal, geometry.unit(normal) @ np.asarray(position, float) + np.asarray(dists)


def line_agreement(n1, o1, n2, o2, params: HeadingParams = HEADINGS) -> float:
    """Soft count of matching lines: sum of ``exp(-da^2 / 2 sa^2 - do^2 / 2 so^2)``."""
    da = geometry.wrap_angle(np.asarray(n1)[:, None] - np.asarray(n2)[None])
    do = np.asarray(o1)[:, None] - np.asarray(o2)[None]
    return float(np.exp(-0.5 * (da / params.sd_angle) ** 2
                        - 0.5 * (do / params.sd_offset) ** 2).sum())


def heading_grid(params: HeadingParams = HEADINGS) -> np.ndarray:
    """The searched headings (rad): ``-span .. span`` in ``step``."""
    k = int(round(params.span / params.step))
    return np.arange(-k, k + 1) * params.step


@dataclass
class HeadingEstimate:
    """Headings (rad) of each scan and the agreement score they reach."""

    headings: np.ndarray
    score: float
    lines: list  # per scan (bearings, dists) of its wall lines


def estimate_headings(scans: list[Scan], positions=None,
                      params: HeadingParams = HEADINGS) -> HeadingEstimate:
    """Each scan's heading from the scans alone (no map): the joint maximum of the
    pairwise line agreement (9.7.1 in spirit: the map's lines and the poses together).

    ``positions`` default to the scans' ``best_pose``. The search is coordinate ascent
    over the grid of :func:`heading_grid`, from all headings 0, alternating one-scan
    moves with common shifts of every heading (the weakly determined direction).
    """
    pos = np.array([s.best_pose[:2] for s in scans] if positions is None else positions,
                   float)
    lines = [wall_normals(full_profile(s), params) for s in scans]
    hs = heading_grid(params)
    wl = [[world_lines(pos[i], b, d, h) for h in hs] for i, (b, d) in enumerate(lines)]
    tables = {}
    for i, j in itertools.combinations(range(len(scans)), 2):
        t = np.zeros((len(hs), len(hs)))
        for a in range(len(hs)):
            for b in range(len(hs)):
                t[a, b] = line_agreement(*wl[i][a], *wl[j][b], params)
        tables[i, j] = t

    def total(idx) -> float:
        return float(sum(t[idx[i], idx[j]] for (i, j), t in tables.items()))

    idx = [len(hs) // 2] * len(scans)
    for _ in range(params.sweeps):
        before = list(idx)
        for k in range(len(scans)):
            sc = [total(idx[:k] + [v] + idx[k + 1:]) for v in range(len(hs))]
            idx[k] = int(np.argmax(sc))
        shifts = [s for s in range(-len(hs), len(hs)) if all(0 <= x + s < len(hs) for x in idx)]
        sc = [total([x + s for x in idx]) for s in shifts]
        idx = [x + shifts[int(np.argmax(sc))] for x in idx]
        if idx == before:
            break
    return HeadingEstimate(hs[idx], total(idx), lines)


def wall_lines_of(env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """Both sides of every wall of ``env`` as lines: normal angles (rad) and offsets (m)."""
    a, b = env.wall_a, env.wall_b
    d = b - a
    n = np.column_stack([d[:, 1], -d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    n = np.vstack([n, -n])
    off = np.einsum("ij,ij->i", n, np.vstack([a, a]))
    return np.arctan2(n[:, 1], n[:, 0]), off


def map_implied_headings(scans: list[Scan], env: Environment, positions=None,
                         params: HeadingParams = HEADINGS) -> np.ndarray:
    """Each scan's heading (rad) fitted against the arena's walls: the same wall lines as
    :func:`estimate_headings`, each matched to its best wall. For judging only."""
    pos = np.array([s.best_pose[:2] for s in scans] if positions is None else positions,
                   float)
    wn, wo = wall_lines_of(env)
    hs = heading_grid(params)
    out = []
    for i, s in enumerate(scans):
        b, d = wall_normals(full_profile(s), params)
        sc = []
        for h in hs:
            n, o = world_lines(pos[i], b, d, h)
            da = geometry.wrap_angle(n[:, None] - wn[None])
            do = o[:, None] - wo[None]
            sc.append(np.exp(-0.5 * (da / params.sd_angle) ** 2
                             - 0.5 * (do / params.sd_offset) ** 2).max(axis=1).sum())
        out.append(hs[int(np.argmax(sc))])
    return np.array(out)


# ---- scans placed at the estimated headings ------------------------------------------------
def placed_scans(scans: list[Scan], headings, every: int = 1) -> list[Scan]:
    """Copies of ``scans`` with ``pose`` heading set to ``headings`` (rad), keeping every
    ``every``-th degree of the full ring (``every=18``: the 20 readings of an ARNE scan)."""
    out = []
    for s, h in zip(scans, headings, strict=True):
        deg = np.rint(np.degrees(geometry.wrap_angle(s.angles) % geometry.TWO_PI)).astype(int)
        keep = deg % every == 0
        pose = np.array([s.best_pose[0], s.best_pose[1], float(h)])
        out.append(Scan(s.step, s.t, pose.copy(), pose, None, s.angles[keep].copy(),
                        s.ranges[keep].copy(), s.line))
    return out


# ---- the 9.7.2 fit --------------------------------------------------------------------------
@dataclass(frozen=True)
class RealFitParams:
    """Settings of the sensor-model fit on real scans."""

    direct_window: float = 0.10  # m, the 9.7.2 / 8.3.3 spatial criterion
    beam_half_angle: float = float(np.radians(18.0))  # rad, the beam test of figure 8.2
    max_range: float = 2.67  # m, the NXT's no-echo reading, centre-referenced


def correspondence(scans: list[Scan], env: Environment,
                   params: RealFitParams = RealFitParams()) -> pd.DataFrame:
    """Readings that pass the beam test of figure 8.2, with the wall that should have
    made them: columns of :func:`thesis_lib.sonar.fit.readings_table` plus ``direct``
    (within ``direct_window`` of the distance the beam should see, 9.7.2).

    The room's walls are treated as rough (the family whose dead zone the NXT's wide beam
    shows). The walls come from ``env`` placed by the scans' poses (the estimated
    headings): this is the one use of the arena map outside judging.
    """
    rough = Environment(env.name, env.description,
                        [Wall(w.id, w.a, w.b, "rough") for w in env.walls],
                        env.cylinders, env.edges, env.starts)
    rows = []
    for k, s in enumerate(scans):
        m = len(s.angles)
        pose = s.best_pose
        rows.append(np.column_stack([np.full(m, k), np.arange(m), np.tile(pose[:2], (m, 1)),
                                     pose[2] + s.angles, s.ranges]))
    a = np.vstack(rows)
    fp = replace(sonar_fit.FitParams(), beam_half_angle=params.beam_half_angle,
                 direct_window=params.direct_window)
    walls, _ = sonar_fit.beam_test(rough, a[:, 2:5], fp)
    ok = walls["wall"] >= 0
    ids = np.array([w.id for w in env.walls])
    df = pd.DataFrame({"trace": "imperial-nxt", "environment": env.name,
                       "scan": a[ok, 0].astype(int), "bearing": a[ok, 1].astype(int),
                       "position": [f"scan{int(k)}" for k in a[ok, 0]], "kind": "rough",
                       "feature": ids[walls["wall"][ok]], "d": walls["d"][ok],
                       "theta": walls["theta"][ok], "r": a[ok, 5]})
    _, mu, _ = rough_wall(df["d"].to_numpy(), df["theta"].to_numpy(), THESIS_MODEL)
    df["beam_distance"] = mu
    df["direct"] = sonar_fit.direct_returns(df["r"].to_numpy(), mu, params.direct_window)
    return df


def fit_real_model(df: pd.DataFrame, base: SensorModel = THESIS_MODEL,
                   params: RealFitParams = RealFitParams()) -> tuple[SensorModel, dict]:
    """The chapter 8 rough-wall model fitted to the corresponded readings (9.7.2).

    Uses :func:`thesis_lib.sonar.fit.fit_rough` (phi by least squares on the ranges, then
    dr0 and dtheta_r by binned maximum likelihood). Returns the model (``base`` with the
    rough group and ``max_range`` replaced) and the fit's summary with 95% intervals.
    """
    fp = replace(sonar_fit.FitParams(), direct_window=params.direct_window,
                 min_readings=50)
    res = sonar_fit.fit_rough(df, base.resolution, fp, where="imperial-nxt",
                              max_range=params.max_range)
    model = replace(base.with_values(rough={"phi": res["phi"].value, "dr0": res["dr0"].value,
                                            "dtheta_r": res["dtheta_r"].value}),
                    max_range=params.max_range,
                    ci95={f"rough.{k}": (res[k].low, res[k].high)
                          for k in ("phi", "dr0", "dtheta_r")},
                    fit={"source": "imperial-nxt real scans (9.7.2)",
                         "readings": int(res["readings"])})
    summary = {k: res[k] for k in ("phi", "dr0", "dtheta_r")}
    summary |= {"readings": res["readings"], "echoes": res["echoes"],
                "p_band": res["p_band"], "intercepts": res["intercepts"]}
    return model, summary


def reading_log_likelihood(df: pd.DataFrame, model: SensorModel) -> float:
    """Mean log probability (natural log) of the corresponded readings under ``model``'s
    rough-wall prediction, binned as in 9.3.1, floored at ``p_min = 1e-4`` (9.2.1)."""
    p, mu, sigma = rough_wall(df["d"].to_numpy(), df["theta"].to_numpy(), model)
    pr, _, _ = bin_probabilities(df["r"].to_numpy(), p, mu, sigma, model)
    return float(np.mean(np.log(np.maximum(pr, 1e-4))))


def direct_fraction(df: pd.DataFrame, model: SensorModel, window: float = 0.10) -> float:
    """Fraction of the corresponded echoes within ``window`` of ``model``'s mean range."""
    _, mu, _ = rough_wall(df["d"].to_numpy(), df["theta"].to_numpy(), model)
    r = df["r"].to_numpy()
    echo = np.isfinite(r)
    return float(np.mean(np.abs(r[echo] - mu[echo]) <= window))


# ---- the maps -------------------------------------------------------------------------------
def spurious_features(sonar_map, env: Environment, distance: float = 0.2) -> int:
    """Mapped features whose nearest point lies more than ``distance`` (m) from every true
    feature (walls: their midpoint and both ends all that far)."""
    n = 0
    for f in sonar_map.features:
        pts = (np.array([f["a"], f["b"], np.add(f["a"], f["b"]) / 2])
               if f["kind"] == "wall" else np.array([f["position"]]))
        n += int(env.distance_to_features(pts).min() > distance)
    return n


def compare_maps(variants: dict, env: Environment, methods=("bayes", "leerecce", "neural",
                                                            "limcho")) -> tuple[pd.DataFrame,
                                                                                dict]:
    """Every method on every variant: ``variants`` maps a name to ``(scans, model)``.

    Returns the table (one row per method and variant: quality, journeys, Chamfer
    distances in m, occupied precision and recall, spurious obstacle cells, features,
    spurious features) and the maps themselves by ``(method, variant)``. ``model`` is only
    given to ``bayes`` (the other methods have none); a variant whose name starts with
    ``bayes-only`` is mapped by ``bayes`` alone.
    """
    from thesis_lib.commands.map import build

    journeys = quality.make_journeys(env)
    rows, maps = [], {}
    for name, (scans, model) in variants.items():
        for method in methods:
            if name.startswith("bayes-only") and method != "bayes":
                continue
            try:
                smap, _ = build(method, scans, model)  # (times vary: not kept)
            except ImportError as exc:  # a mapper not (yet) in this checkout: say so
                rows.append({"method": method, "variant": name, "scans": len(scans),
                             "missing": f"{type(exc).__name__}: {exc}"})
                continue
            res = quality.assess(smap, env, journeys)
            maps[method, name] = smap
            rows.append({"method": method, "variant": name, "scans": len(scans),
                         "readings": int(sum(len(s.ranges) for s in scans)), **res,
                         "features": len(smap.features),
                         "spurious_features": spurious_features(smap, env),
                         "missing": ""})
    return pd.DataFrame(rows), maps


def maps_figure(maps: dict, env: Environment, table: pd.DataFrame | None = None):
    """The maps of :func:`compare_maps`, one panel per (method, variant): free-space grid,
    the arena, mapped walls in red. Titles on two short lines (method; variant and
    quality), axis labels on the outer panels only, one legend below: nothing overlaps.
    Returns ``(fig, axes)``."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from thesis_lib.plotting import GRID_COLOURS, SURFACE_COLOURS, draw_environment, draw_grid

    keys = sorted(maps)
    cols = max(1, (len(keys) + 1) // 2)
    rows = 2 if len(keys) > 1 else 1
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.4 * rows + 0.6),
                             squeeze=False, sharex=True, sharey=True, layout="constrained")
    for ax, key in zip(axes.flat, keys, strict=False):
        m = maps[key]
        if m.grid is not None:
            draw_grid(m.grid, ax)
        draw_environment(env, ax, reflectors=False, starts=False)
        for f in m.walls:
            ax.plot([f["a"][0], f["b"][0]], [f["a"][1], f["b"][1]], "r-", lw=1.5)
        q = ""
        if table is not None and "quality" in table:
            row = table[(table.method == key[0]) & (table.variant == key[1])]
            if len(row) and pd.notna(row.iloc[0]["quality"]):
                q = f", quality {row.iloc[0]['quality']:.2f}"
        ax.set_title(f"{key[0]}\n{key[1]}{q}", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in axes.flat[len(keys):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("x (m)", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)", fontsize=8)
    handles = [Line2D([], [], color="r", lw=1.5, label="mapped wall"),
               *[Line2D([], [], color=SURFACE_COLOURS[k], lw=3, label=f"arena wall ({k})")
                 for k in sorted({w.surface for w in env.walls})],
               Patch(color=GRID_COLOURS[1], label="free"),
               Patch(color=GRID_COLOURS[2], label="dangerous"),
               Patch(color=GRID_COLOURS[3], label="occupied")]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle("Maps of the real NXT arena (real data)", fontsize=10)
    return fig, axes


__all__ = ["HeadingParams", "HeadingEstimate", "full_profile", "wall_normals", "world_lines",
           "line_agreement", "estimate_headings", "map_implied_headings", "placed_scans",
           "RealFitParams", "correspondence", "fit_real_model", "reading_log_likelihood",
           "direct_fraction", "spurious_features", "compare_maps", "maps_figure"]
