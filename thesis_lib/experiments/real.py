"""The methods on real sonar data: the Imperial College NXT arena scans (issues 10, 20).

Steps, each a pure function of arrays and parameter objects; :func:`run` chains them and
writes the tables, maps, claims and the learned model (``thesis real run``):

1. Headings. The scan positions are known, the headings not. Every scan's range profile
   has a flat minimum around each wall's normal (the rough-wall shape of equation 8.1):
   :func:`wall_normals` reads those minima as wall lines ``(bearing, range)``.
   :func:`estimate_headings` searches the headings jointly for the largest agreement
   between the lines of different scans, with no map (9.7.1 in spirit);
   :func:`map_implied_headings` fits the same lines to the room's walls instead.
2. Learning the sensor (9.7.2, :func:`learn`): the readings that pass the beam test of
   figure 8.2 are put in correspondence with the wall that should have made them (the
   10 cm spatial criterion of 8.3.3 / 9.7.2), and the chapter 8 rough-wall family is
   fitted to them with :mod:`thesis_lib.sonar.fit`. Which headings placed the scans and
   how the room was placed are recorded in the model file's ``fit``.
3. Out of sample (:func:`leave_one_out`): fit on all scans but one, score the held-out
   scan's readings under the learned and the Polaroid models, and map the held-out scan
   alone with both (and with the model learned from every scan).
4. Maps (:func:`compare_maps`): every mapper of :data:`thesis_lib.mapping.METHODS` on the
   scans, judged by Lee and Recce's quality, the Chamfer distances and the wall accuracy
   (:func:`thesis_lib.mapping.quality.wall_accuracy`, 5 cm); :func:`sensitivity` varies
   the thesis's choices that a wide beam touches (the endpoint beam, the swept beam, the
   ``p_expect`` prior, the reading filter, the bearing spacing).
5. :func:`claims`: the chapter's claims from those tables.

Everything here is real data, not simulated.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import ndimage

from thesis_lib import geometry
from thesis_lib.claims import Claim
from thesis_lib.errors import InputError
from thesis_lib.mapping import METHODS, quality, registry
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
    # every scan's lines at every searched heading: normals and offsets, (headings, lines)
    wl = []
    for i, (b, d) in enumerate(lines):
        normal = np.asarray(b)[None, :] + hs[:, None]
        offset = (np.cos(normal) * pos[i, 0] + np.sin(normal) * pos[i, 1]
                  + np.asarray(d)[None, :])
        wl.append((normal, offset))
    tables = {}
    for i, j in itertools.combinations(range(len(scans)), 2):
        # line_agreement of scan i at heading a with scan j at heading b, for all a, b
        da = geometry.wrap_angle(wl[i][0][:, None, :, None] - wl[j][0][None, :, None, :])
        do = wl[i][1][:, None, :, None] - wl[j][1][None, :, None, :]
        tables[i, j] = np.exp(-0.5 * (da / params.sd_angle) ** 2
                              - 0.5 * (do / params.sd_offset) ** 2).sum(axis=(2, 3))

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


def wall_accuracy(smap, env: Environment, tolerance: float = 0.05) -> tuple[float, float | None]:
    """:func:`thesis_lib.mapping.quality.wall_accuracy` of a map's walls: the fraction of
    the true wall length within ``tolerance`` (m) of a mapped wall, and the fraction of the
    mapped wall length within ``tolerance`` of a true wall (``None``: no walls mapped)."""
    a, b = smap.wall_arrays()
    return quality.wall_accuracy(env, a, b, tolerance=tolerance)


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
    journeys = quality.make_journeys(env)
    rows, maps = [], {}
    for name, (scans, model) in variants.items():
        for method in methods:
            if name.startswith("bayes-only") and method != "bayes":
                continue
            try:
                smap = registry.build_map(method, scans, model)
            except ImportError as exc:  # a mapper not (yet) in this checkout: say so
                rows.append({"method": method, "variant": name, "scans": len(scans),
                             "missing": f"{type(exc).__name__}: {exc}"})
                continue
            res = quality.assess(smap, env, journeys)
            maps[method, name] = smap
            true_within, mapped_within = wall_accuracy(smap, env)
            rows.append({"method": method, "variant": name, "scans": len(scans),
                         "readings": int(sum(len(s.ranges) for s in scans)), **res,
                         "true_within_5cm": true_within, "mapped_within_5cm": mapped_within,
                         "features": len(smap.features),
                         "spurious_features": spurious_features(smap, env),
                         "missing": ""})
    return pd.DataFrame(rows), maps


# ---- learning the sensor from a trace and its room (9.7.2) ----------------------------------
#: where each scan's heading comes from: ``map`` fitted to the room's walls one scan at a
#: time (:func:`map_implied_headings`), ``scans`` the map-free joint search
#: (:func:`estimate_headings`), ``trace`` the poses as the trace has them
HEADING_SOURCES = ("map", "scans", "trace")
PLACEMENT = ("the environment file's walls as given (no shift or rotation), all taken as "
             "rough; each scan at its recorded position with the heading below")


def scan_headings(scans: list[Scan], env: Environment, source: str = "map") -> np.ndarray:
    """Each scan's heading (rad) from ``source`` (:data:`HEADING_SOURCES`)."""
    if source == "map":
        return map_implied_headings(scans, env)
    if source == "scans":
        return estimate_headings(scans).headings
    if source == "trace":
        return np.array([float(s.best_pose[2]) for s in scans])
    raise ValueError(f"unknown heading source {source!r} (have {', '.join(HEADING_SOURCES)})")


#: rad, the endpoint beam half-widths (figure 9.3) searched by :func:`fit_endpoint_beam`
ENDPOINT_GRID = tuple(round(0.02 + 0.04 * k, 2) for k in range(13))


def room_as_map(env: Environment, surface: str = "rough") -> list[dict]:
    """The room as a chapter 9 map: every wall (of ``surface``: the room's materials are
    unknown) and every edge reflector (free wall ends, convex corners) as an edge."""
    from thesis_lib.mapping.mapfile import edge, wall

    return ([wall(w.a, w.b, surface) for w in env.walls]
            + [edge(e.position) for e in env.edge_reflectors()])


def map_log_likelihood(scans: list[Scan], env: Environment, model: SensorModel,
                       surface: str | None = None) -> float:
    """Mean log probability per reading (equation 9.5, floor ``p_min``) of every reading of
    ``scans`` -- echoes and no-echo readings alike -- given the room as a map
    (:func:`room_as_map`) under ``model``: how well the model explains a whole recording.
    ``surface`` None: the walls' surface that explains the readings better (rough or
    specular), since the room's materials are unknown."""
    from thesis_lib.mapping import bayes

    rd = bayes.readings_from_scans(scans, model)
    if not len(rd):
        return 0.0
    kinds = ("rough", "specular") if surface is None else (surface,)
    return max(float(np.mean(bayes.reading_scores(rd, room_as_map(env, k)))) for k in kinds)


def fit_endpoint_beam(scans: list[Scan], env: Environment, model: SensorModel,
                      grid=ENDPOINT_GRID) -> tuple[float, list[float]]:
    """The endpoint beam's half-width (rad, figure 9.3) that makes the readings most likely
    given the room (:func:`map_log_likelihood`, maximum over ``grid``; of widths within
    ``TIE`` nats per reading of the maximum, the one nearest the thesis's 0.25 rad): the
    part of the chapter 9 sensor model that the chapter 8 fit does not give. Returns the
    best width and the profile (one mean log-likelihood per grid value)."""
    prof = [map_log_likelihood(scans, env, replace(model, endpoint_half_width=w))
            for w in grid]
    best = max(prof)
    ties = [w for w, v in zip(grid, prof, strict=True) if v >= best - TIE]
    thesis = THESIS_MODEL.endpoint_half_width
    return float(min(ties, key=lambda w: (abs(w - thesis), w))), prof


TIE = 1e-6  # nats per reading: endpoint widths this close in likelihood are equally likely


def learn(placed: list[Scan], env: Environment, *, base: SensorModel = THESIS_MODEL,
          params: RealFitParams = RealFitParams(), where: str = "",
          record: dict | None = None, specular: bool = True,
          endpoint: bool = True) -> tuple[SensorModel, dict, pd.DataFrame]:
    """The sensor model learned from scans placed in a known room (9.7.2): the readings
    that pass the beam test, corresponded with the 10 cm criterion, fitted with the rough
    family (:func:`fit_real_model`); with ``specular``, the specular family too, as a beam
    of any width (:func:`wide_beam_specular`: the room's materials are unknown, so both
    families are learned from the same walls and the mapper chooses); with ``endpoint``,
    the endpoint beam of figure 9.3 by
    maximum likelihood of all the readings given the room (:func:`fit_endpoint_beam`).
    ``record`` (which headings, which scans) is added to the model's ``fit`` with the
    placement. Returns ``(model, fit summary, readings)``."""
    df = correspondence(placed, env, params)
    df["trace"] = where or df["trace"]
    model, summary = fit_real_model(df, base, params)
    info = {**model.fit, "source": where or model.fit.get("source", ""),
            "environment": env.name, "placement": PLACEMENT, **(record or {}),
            "direct": int(df["direct"].sum())}
    if specular:
        try:
            model = wide_beam_specular(replace(model, fit=info), df)
            info["specular"] = "fitted to the same walls as a beam of any width (ka from 2)"
        except InputError as exc:  # too few angles or direct returns: keep the base's
            info["not_fitted"] = {"specular": exc.message}
    if endpoint:
        w, prof = fit_endpoint_beam(placed, env, model.rounded())
        model = replace(model, endpoint_half_width=w)
        info["endpoint_half_width"] = {
            "method": "maximum likelihood of every reading given the room as a map "
                      "(walls rough, edge reflectors as edges), grid search",
            "grid": [ENDPOINT_GRID[0], ENDPOINT_GRID[-1], round(ENDPOINT_GRID[1]
                                                                - ENDPOINT_GRID[0], 6)],
            "mean_log_likelihood": round(float(max(prof)), 6)}
    return replace(model, fit=info), summary, df


def learn_from_trace(trace_path, env_path, *, headings: str = "map",
                     base: SensorModel = THESIS_MODEL, params: RealFitParams | None = None,
                     every: int = 1):
    """``thesis fit-sensor --trace TRACE --env ENV``: learn the sensor of any trace of a known
    room (9.7.2). Each scan is placed at its recorded position with a heading from
    ``headings`` (:data:`HEADING_SOURCES`); the no-echo range is the trace header's
    ``sensor.max_range`` (else ``params.max_range``). Returns ``(model, summary, readings,
    headings in rad)``."""
    from thesis_lib import paths
    from thesis_lib.trace import read_trace
    from thesis_lib.world import load_environment

    tr = read_trace(trace_path)
    env = load_environment(env_path)
    scans = tr.scans[::every]
    if not scans:
        raise InputError("the trace has no scans", path=trace_path)
    if params is None:
        mr = (tr.header.get("sensor") or {}).get("max_range")
        params = RealFitParams() if mr is None else replace(RealFitParams(),
                                                            max_range=float(mr))
    h = scan_headings(scans, env, headings)
    record = {"headings": headings, "headings_deg": [round(float(np.degrees(x)), 3) for x in h],
              "scans": [int(s.step) for s in scans], "trace": paths.relative(trace_path)}
    model, summary, df = learn(placed_scans(scans, h), env, base=base, params=params,
                               where=paths.relative(trace_path), record=record)
    return model, summary, df, h


def wide_beam_specular(model: SensorModel, df: pd.DataFrame,
                       ka_range: tuple[float, float] = (2.0, 20.0)) -> SensorModel:
    """``model`` with its specular group (and so the transducer's ``ka``, the beam width
    of 8.3.3) fitted to the corresponded readings as if every wall were specular, ``ka``
    searched over ``ka_range`` (the Polaroid's 12-20 excludes a wide beam): the
    beam-width variant of :func:`sensitivity`."""
    fp = replace(sonar_fit.FitParams(), ka_range=ka_range, ka_step=0.25, min_readings=50)
    res = sonar_fit.fit_specular(df.assign(kind="specular"), model.resolution, fp,
                                 floor=model.power_floor,
                                 where=str(model.fit.get("source", "")))
    keys = ("ka", "alpha", "beta", "eta", "zeta", "sigma")
    ci = {**model.ci95, **{f"specular.{k}": (res[k].low, res[k].high) for k in keys}}
    return replace(model.with_values(specular={k: res[k].value for k in keys}),
                   ci95=dict(sorted(ci.items()))).rounded()


def polaroid_for(params: RealFitParams = RealFitParams()) -> SensorModel:
    """The thesis's Polaroid model with this sensor's no-echo range: the comparison model."""
    return replace(THESIS_MODEL, max_range=params.max_range)


# ---- out of sample -------------------------------------------------------------------------
def leave_one_out(placed: list[Scan], env: Environment, full: SensorModel, *,
                  params: RealFitParams = RealFitParams(), where: str = "",
                  progress=None) -> tuple[pd.DataFrame, dict]:
    """Leave one scan out: learn from the other scans, score the held-out scan's
    corresponded readings (mean log probability, :func:`reading_log_likelihood`) under the
    model so learned and under the Polaroid model, and map the held-out scan alone with
    ``bayes`` under the held-out model, the Polaroid model and ``full`` (learned from every
    scan). Returns the table (one row per held-out scan) and the held-out models by scan."""
    polaroid = polaroid_for(params)
    rows, models = [], {}
    for k in range(len(placed)):
        train = [s for j, s in enumerate(placed) if j != k]
        model, summary, _ = learn(train, env, params=params, where=where,
                                  record={"held_out": int(placed[k].step),
                                          "scans": [int(s.step) for s in train]})
        models[k] = model.rounded()
        test = correspondence([placed[k]], env, params)
        row = {"held_out": int(placed[k].step), "train_readings": int(summary["readings"]),
               "test_readings": len(test),
               "ll_learned": reading_log_likelihood(test, models[k]),
               "ll_polaroid": reading_log_likelihood(test, polaroid),
               "map_ll_learned": map_log_likelihood([placed[k]], env, models[k]),
               "map_ll_polaroid": map_log_likelihood([placed[k]], env, polaroid),
               "endpoint_half_width": models[k].endpoint_half_width,
               "within_10cm_learned": direct_fraction(test, models[k]),
               "within_10cm_polaroid": direct_fraction(test, polaroid),
               "phi": models[k].rough.phi, "dr0": models[k].rough.dr0,
               "dtheta_r": models[k].rough.dtheta_r}
        for name, m in (("heldout", models[k]), ("polaroid", polaroid), ("full", full)):
            smap = registry.build_map("bayes", [placed[k]], m)
            t, mw = wall_accuracy(smap, env)
            row[f"true_within_{name}"] = t
            row[f"mapped_within_{name}"] = mw
            row[f"walls_{name}"] = len(smap.walls)
        rows.append(row)
        if progress is not None:
            progress.update(1)
    return pd.DataFrame(rows), models


# ---- which of the thesis's choices matter for a wide beam ----------------------------------
def sensitivity_variants(model: SensorModel) -> list[tuple[str, str, SensorModel, object, int]]:
    """``(choice, value, model, BayesParams, bearing spacing)`` for the Bayes mapper: the
    thesis's settings, then one choice changed at a time."""
    from thesis_lib.mapping.bayes import DEFAULT_PARAMS as P

    w, bw = model.endpoint_half_width, P.beam_half_width
    return [("thesis settings", "", model, P, 1),
            ("endpoint beam (rad)", f"{w / 2:g}", replace(model, endpoint_half_width=w / 2), P, 1),
            ("endpoint beam (rad)", f"{2 * w:g}", replace(model, endpoint_half_width=2 * w), P, 1),
            ("swept beam (rad)", f"{bw / 2:g}", model, replace(P, beam_half_width=bw / 2), 1),
            ("swept beam (rad)", f"{2 * bw:g}", model, replace(P, beam_half_width=2 * bw), 1),
            ("p_expect", "0.2", model, replace(P, p_expect=0.2), 1),
            ("p_expect", "0.7", model, replace(P, p_expect=0.7), 1),
            ("reading filter (m)", "0.5", model, replace(P, filter_radius=0.5), 1),
            ("reading filter (m)", "0", model, replace(P, filter_radius=0.0), 1),
            ("bearing spacing (deg)", "6", model, P, 6),
            ("bearing spacing (deg)", "18", model, P, 18),
            ("wall search: Hough angle step (rad)", f"{P.theta_h_step / 3:.4g}", model,
             replace(P, theta_h_step=P.theta_h_step / 3), 1)]


def sensitivity(scans: list[Scan], headings, env: Environment, models: dict,
                progress=None) -> pd.DataFrame:
    """The Bayes map of the scans (placed at ``headings``) for every variant of
    :func:`sensitivity_variants` of each model in ``models`` (name -> model): wall accuracy,
    Lee and Recce's quality and the feature counts."""
    journeys = quality.make_journeys(env)
    rows = []
    for mname, model in models.items():
        for choice, value, m, p, every in sensitivity_variants(model):
            smap = registry.build_map("bayes", placed_scans(scans, headings, every), m, p)
            t, mw = wall_accuracy(smap, env)
            q, _, _ = quality.map_quality(smap.grid, journeys)
            rows.append({"model": mname, "choice": choice, "value": value,
                         "true_within_5cm": t, "mapped_within_5cm": mw, "quality": q,
                         "walls": len(smap.walls), "edges": len(smap.edges)})
            if progress is not None:
                progress.update(1)
    return pd.DataFrame(rows)


# ---- the claims ----------------------------------------------------------------------------
TARGET_TRUE, TARGET_MAPPED = 0.60, 0.80  # issue 20's wall-accuracy targets (5 cm)
SAME_ACCURACY = 0.05  # a held-out model maps "with the same accuracy": within 5 points


def _row(table: pd.DataFrame, method: str, variant: str):
    t = table[(table.method == method) & (table.variant == variant)]
    if t.empty or "quality" not in t or pd.isna(t.iloc[0].get("quality")):
        return None
    return t.iloc[0]


def percent(v) -> str:
    """A fraction as a whole percentage (``"none mapped"`` when there is none)."""
    return "none mapped" if v is None or pd.isna(v) else f"{100 * v:.0f}%"


def claims(headings: pd.DataFrame, loo: pd.DataFrame, maps: pd.DataFrame,
           spans=(), max_baseline: float | None = None) -> list[Claim]:
    """The real-data claims from the tables of :func:`run` (real data: ``simulated=False``)."""
    diff = np.abs(headings["difference_deg"].to_numpy())
    out = [Claim("real.headings", "Scan headings can be estimated from the data itself, "
                 "jointly with the map's lines (9.7.1 in spirit)", "9.7.1",
                 "not tested in the thesis",
                 f"max |estimated - map-implied| = {diff.max():.1f} deg, mean "
                 f"{diff.mean():.1f} deg", "agreement within 10 deg for every scan",
                 "holds" if diff.max() <= 10 else "fails", simulated=False)]
    better = loo["ll_learned"] > loo["ll_polaroid"]
    whole = loo["map_ll_learned"] > loo["map_ll_polaroid"]
    mean_better = (loo.ll_learned.mean() > loo.ll_polaroid.mean()
                   and loo.map_ll_learned.mean() > loo.map_ll_polaroid.mean())
    out.append(Claim(
        "real.learned-model", "A sensor model learned with the 10 cm spatial criterion "
        "explains a new recording of the sensor better than the given (Polaroid) model "
        "(9.7.2)", "9.7.2", "proposed, not tested",
        f"held-out mean log-likelihood per corresponded reading {loo.ll_learned.mean():.2f} "
        f"(learned) vs {loo.ll_polaroid.mean():.2f} (Polaroid), better on "
        f"{int(better.sum())} of {len(loo)} scans; per reading of the whole scan given the "
        f"room {loo.map_ll_learned.mean():.2f} vs {loo.map_ll_polaroid.mean():.2f}, better "
        f"on {int(whole.sum())} of {len(loo)}",
        "leave one scan out: learn from the other scans, score the held-out scan (its "
        "corresponded readings under the rough-wall model; all its readings given the room "
        "as a map, eq. 9.5); holds if better on every scan by both, partly if better on "
        "the means",
        "holds" if (better & whole).all() else ("partly" if mean_better else "fails"),
        simulated=False, notes="correspondence uses the arena map placed by the scans' "
        "map-fitted headings, each scan's fitted alone"))
    b = _row(maps, "bayes", "bayes-only-full-learned")
    if b is not None:
        ok_t = b.true_within_5cm >= TARGET_TRUE
        ok_m = b.mapped_within_5cm is not None and not pd.isna(b.mapped_within_5cm) and \
            b.mapped_within_5cm >= TARGET_MAPPED
        out.append(Claim(
            "real.bayes-walls", "The Bayesian mapper with the learned model places the "
            "arena's walls accurately", "9.5, 9.7.2", "not tested on this sensor",
            f"{percent(b.true_within_5cm)} of the true wall length within 5 cm of a mapped "
            f"wall; {percent(b.mapped_within_5cm)} of the mapped wall length within 5 cm of a "
            "true wall", f"wall accuracy at 5 cm: true >= {TARGET_TRUE:.0%} and mapped >= "
            f"{TARGET_MAPPED:.0%} (issue 20)",
            "holds" if ok_t and ok_m else ("partly" if ok_t or ok_m else "fails"),
            simulated=False, notes="five full scans; the wall accuracy does not use the "
            "journeys"))
    dt = (loo["true_within_heldout"] - loo["true_within_full"]).abs()
    dm = (loo["mapped_within_heldout"].astype(float)
          - loo["mapped_within_full"].astype(float)).abs()
    same = (dt <= SAME_ACCURACY) & ((dm <= SAME_ACCURACY) | dm.isna())
    out.append(Claim(
        "real.loo-mapping", "A model learned from some recordings maps another recording "
        "of the sensor as accurately as the model learned from all of them", "9.7.2",
        "not tested", f"held-out scan mapped alone: true-within-5cm "
        f"{', '.join(percent(v) for v in loo.true_within_heldout)} (held-out model) vs "
        f"{', '.join(percent(v) for v in loo.true_within_full)} (all-scan model)",
        f"wall accuracy of each held-out scan's Bayes map, held-out vs all-scan model, "
        f"within {SAME_ACCURACY:.0%} on both fractions for every scan",
        "holds" if same.all() else ("partly" if same.any() else "fails"), simulated=False))
    spacing = ""
    if max_baseline is not None and len(spans):
        spacing = (f"its circle test needs three consecutive viewpoints within "
                   f"{max_baseline:g} m (9.5.3); these scans span "
                   f"{', '.join(f'{s:.2f}' for s in spans)} m")
    for method in maps["method"].unique():
        r = _row(maps, method, "full-polaroid")
        out.append(Claim(
            f"real.map-{method}", f"{method} maps the real arena from five scans",
            "9.5, 4.5.6", "not tested on this sensor",
            "missing" if r is None else f"quality {r.quality:.3f}; walls: "
            f"{percent(r.true_within_5cm)} of true within 5 cm, {percent(r.mapped_within_5cm)} of "
            "mapped within 5 cm", "Lee and Recce map quality >= 0.5",
            "not tested" if r is None else ("holds" if r.quality >= 0.5 else "fails"),
            simulated=False, notes=spacing if method == "leerecce" else ""))
    return out


# ---- the whole experiment ------------------------------------------------------------------
MAP_COLUMNS = ["method", "variant", "scans", "readings", "quality", "true_within_5cm",
               "mapped_within_5cm", "chamfer_true_to_map", "chamfer_map_to_true",
               "spurious_obstacle_cells", "features", "spurious_features", "missing"]


def _write_trace(path: Path, header: dict, scans: list[Scan], notes: str) -> None:
    """The scans as a trace with their (estimated) headings in ``pose``."""
    from thesis_lib import trace
    from thesis_lib.jsonio import dumps

    head = {**header, "notes": f"{header.get('notes', '')}; {notes}".lstrip("; "),
            "heading_known": True}
    recs = [head]
    for k, s in enumerate(scans):
        recs.append(trace.scan_record(k, float(k), s.odometry, s.angles, s.ranges,
                                      pose=s.pose, source_step=int(s.step)))
    recs.append({"record": "end", "steps": len(scans), "reason": "completed"})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(dumps(r, indent=None) + "\n" for r in recs), encoding="utf-8")


def run(trace_path, env_path, out, *, methods=METHODS[:4], headings: str = "map",
        sensitivity_models=("learned", "rough", "Polaroid"), progress: bool = False) -> dict:
    """The real-data experiment (``thesis real run``): headings, the learned model (every
    scan), leave-one-scan-out, the maps of every method and the sensitivity table, written
    under ``out``: ``sensor_model.json``, ``headings.csv``, ``fit.csv``, ``loo.csv``,
    ``maps.csv``, ``sensitivity.csv``, ``readings.csv`` (the corresponded readings),
    ``claims.json``, the maps ``maps/METHOD--VARIANT.json``, the placed scans
    ``placed.jsonl`` and, per held-out scan K, ``loo/scan-K.jsonl`` and ``loo/model-K.json``
    (``thesis map bayes loo/scan-K.jsonl --model loo/model-K.json`` redoes its map).
    ``sensitivity_models`` picks the models of the sensitivity table (``learned``, ``rough``:
    the learned rough-wall group with the Polaroid's specular group and endpoint beam,
    ``Polaroid``)."""
    import time

    from thesis_lib import paths
    from thesis_lib.claims import write_claims
    from thesis_lib.experiments.ch9_checks import three_scan_baselines
    from thesis_lib.experiments.runs import Progress
    from thesis_lib.experiments.tables import write_csv
    from thesis_lib.mapping.leerecce import LeeRecceParams
    from thesis_lib.trace import read_trace
    from thesis_lib.world import load_environment

    t0 = time.perf_counter()
    out = Path(out)
    tr = read_trace(trace_path)
    env = load_environment(env_path)
    scans = tr.scans
    where = paths.relative(trace_path)
    mr = (tr.header.get("sensor") or {}).get("max_range")
    params = RealFitParams() if mr is None else replace(RealFitParams(), max_range=float(mr))
    n_sens = len(sensitivity_models) * len(sensitivity_variants(THESIS_MODEL))
    bar = Progress(len(scans) + 2 + n_sens, "real", "step", progress)
    est = estimate_headings(scans)
    implied = map_implied_headings(scans, env)
    h = scan_headings(scans, env, headings) if headings != "map" else implied
    htab = pd.DataFrame({"scan": [int(s.step) for s in scans],
                         "estimated_deg": np.degrees(est.headings).round(1),
                         "map_implied_deg": np.degrees(implied).round(1)})
    htab["difference_deg"] = (htab.estimated_deg - htab.map_implied_deg).round(1)
    htab["used_deg"] = np.degrees(h).round(1)
    bar.update(1)
    placed = placed_scans(scans, h)
    record = {"headings": headings, "headings_deg": [round(float(np.degrees(x)), 3) for x in h],
              "scans": [int(s.step) for s in scans], "trace": where}
    learned, fitted, df = learn(placed, env, params=params, where=where, record=record)
    learned = learned.rounded()
    polaroid = polaroid_for(params)
    fit_rows = [{"model": name, "phi_deg": float(np.degrees(m.rough.phi)),
                 "dr0_cm": 100 * m.rough.dr0, "dtheta_r": m.rough.dtheta_r,
                 "in_sample_ll": reading_log_likelihood(df, m),
                 "within_10cm": direct_fraction(df, m)}
                for name, m in (("Polaroid (thesis 8.5.1)", polaroid),
                                ("learned (all scans, 9.7.2)", learned))]
    loo, loo_models = leave_one_out(placed, env, learned, params=params, where=where,
                                    progress=bar)
    sub = placed_scans(scans, h, every=18)
    variants = {"full-polaroid": (placed, polaroid), "arne18-polaroid": (sub, polaroid),
                "bayes-only-full-learned": (placed, learned),
                "bayes-only-arne18-learned": (sub, learned)}
    maps_t, maps = compare_maps(variants, env, methods=methods)
    bar.update(1)
    sens_models = {}
    for key in sensitivity_models:
        if key == "rough":  # the learned model with the Polaroid's specular group
            sens_models["learned rough walls, Polaroid specular and endpoint"] = replace(
                learned, specular=polaroid.specular,
                endpoint_half_width=polaroid.endpoint_half_width)
        elif key in ("learned", "Polaroid"):
            sens_models[key] = learned if key == "learned" else polaroid
        else:
            raise ValueError(f"unknown sensitivity model {key!r}")
    sens = sensitivity(scans, h, env, sens_models, progress=bar)
    bar.close()
    # ---- write
    out.mkdir(parents=True, exist_ok=True)
    learned.save(out / "sensor_model.json")
    write_csv(out / "headings.csv", htab.to_dict("records"), list(htab.columns))
    write_csv(out / "fit.csv", fit_rows, list(fit_rows[0]))
    write_csv(out / "loo.csv", loo.to_dict("records"), list(loo.columns))
    mt = maps_t.reindex(columns=MAP_COLUMNS)
    write_csv(out / "maps.csv", mt.to_dict("records"), MAP_COLUMNS)
    write_csv(out / "sensitivity.csv", sens.to_dict("records"), list(sens.columns))
    rcols = ["scan", "bearing", "feature", "d", "theta", "r", "direct"]
    write_csv(out / "readings.csv", df[rcols].to_dict("records"), rcols)
    (out / "maps").mkdir(exist_ok=True)
    for (method, variant), smap in sorted(maps.items()):
        smap.save(out / "maps" / f"{method}--{variant}.json")
    note = f"headings from {headings!r} (issue 20)"
    _write_trace(out / "placed.jsonl", tr.header, placed, note)
    for k, m in loo_models.items():
        _write_trace(out / "loo" / f"scan-{k}.jsonl", tr.header, [placed[k]],
                     f"{note}; scan {k} alone")
        m.save(out / "loo" / f"model-{k}.json")
    cl = claims(htab, loo, maps_t, three_scan_baselines(scans), LeeRecceParams().max_baseline)
    write_claims("real", cl, path=out / "claims.json",
                 extra={"fit_summary": {k: (vars(v) if hasattr(v, "value") else v)
                                        for k, v in fitted.items()
                                        if k in ("phi", "dr0", "dtheta_r", "readings",
                                                 "echoes", "p_band")}})
    b = _row(maps_t, "bayes", "bayes-only-full-learned")
    return {"out": str(out), "scans": len(scans), "readings": len(df),
            "claims": len(cl), "holds": sum(c.verdict == "holds" for c in cl),
            "bayes_true_within": None if b is None else float(b.true_within_5cm),
            "bayes_mapped_within": None if b is None else b.mapped_within_5cm,
            "seconds": time.perf_counter() - t0}


__all__ = ["HEADING_SOURCES", "scan_headings", "learn", "learn_from_trace", "polaroid_for",
           "leave_one_out", "sensitivity_variants", "sensitivity", "claims", "run",
           "wall_accuracy", "HeadingParams", "HeadingEstimate", "full_profile", "wall_normals",
           "world_lines", "line_agreement", "estimate_headings", "map_implied_headings",
           "placed_scans", "RealFitParams", "correspondence", "fit_real_model",
           "reading_log_likelihood", "direct_fraction", "spurious_features", "compare_maps",
           "percent"]
