"""Chapter 9's small worked examples, computed live by notebook 03: the four cases of a
reading's score (figure 9.2), the mean-field edge score's landscape and its close-ups
(figures 9.4-9.6), the long wall of figure 9.10 and the crater round a column (figure
9.15).

:func:`spurious_example` is the explored space and the classified features of the example
run's map (the figure of spurious features). The claims (``ch9.four-cases``,
``ch9.long-wall``, ``ch9.crater``) are made by :func:`thesis_lib.experiments.ch9.claims`
from what these functions return.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np

from thesis_lib import geometry
from thesis_lib.errors import InputError
from thesis_lib.experiments.ch9 import PROPER_LOG_PRIOR, Ch9Params, ExploredSpace, classify_features
from thesis_lib.mapping import bayes
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel
from thesis_lib.world import Environment


def mapper_readings(scans, model: SensorModel = THESIS_MODEL,
                    params: bayes.BayesParams = bayes.DEFAULT_PARAMS) -> bayes.Readings:
    """The readings the Bayesian mapper uses for ``scans``: the viewpoint filter (9.3.5)."""
    pos = np.array([np.asarray(s.best_pose, float)[:2] for s in scans]).reshape(-1, 2)
    kept = bayes.filter_viewpoints(pos, params.filter_radius)
    return bayes.readings_from_scans([scans[k] for k in kept], model, params)


def landscape(readings: bayes.Readings, lo, hi, step: float):
    """The mean-field edge score (eq. 9.6) on a grid ``lo``-``hi`` (m) spaced ``step``:
    ``(X, Y, Z)`` (figures 9.4-9.6, 9.15)."""
    xs = np.arange(lo[0], hi[0] + step / 2, step)
    ys = np.arange(lo[1], hi[1] + step / 2, step)
    X, Y = np.meshgrid(xs, ys)
    Z = bayes.mean_field_edge_scores(readings, np.column_stack([X.ravel(), Y.ravel()]))
    return X, Y, Z.reshape(X.shape)


def closeup(readings: bayes.Readings, centre, half: float = 0.15, step: float = 0.01):
    """:func:`landscape` in a square of half-side ``half`` (m) about ``centre`` at ``step``."""
    c = np.asarray(centre, float)
    return landscape(readings, c - half, c + half, step)


def four_cases(model: SensorModel = THESIS_MODEL,
               params: bayes.BayesParams = bayes.DEFAULT_PARAMS, r: float = 1.0) -> list[dict]:
    """Figure 9.2 computed: a reading of range ``r`` (m) straight ahead, and a hypothesised
    wall predicting a shorter reading (A), the reading (B), a longer one (C), and a
    specular wall at an oblique angle that predicts no echo (D). For each: ``P(X >= r)``,
    ``P(X > r)`` and the change of the reading's mean-field term (eq. 9.6)."""
    sensor = np.array([[0.0, 0.0, np.pi / 2]])
    rd = bayes.Readings(sensor, np.array([r]), np.zeros(1, int), model, params)
    half = 0.4
    tilt = np.radians(40.0)
    u = np.array([np.cos(tilt), np.sin(tilt)])
    walls = {"A": ([-half, r - 0.3], [half, r - 0.3], "rough"),
             "B": ([-half, r], [half, r], "rough"),
             "C": ([-half, r + 0.3], [half, r + 0.3], "rough"),
             "D": (list(np.array([0, r]) - half * u), list(np.array([0, r]) + half * u),
                   "specular")}
    out = []
    for case, (a, b, surface) in walls.items():
        f = {"kind": "wall", "surface": surface, "a": [float(v) for v in a],
             "b": [float(v) for v in b]}
        ge, gt = bayes.feature_bin_probabilities(rd, [f])
        term = bayes.mean_field_term(ge[0, 0], gt[0, 0], rd.A[0], rd.B[0], params.p_min)
        out.append({"case": case, "feature": f, "P_ge": float(ge[0, 0]),
                    "P_gt": float(gt[0, 0]), "delta": float(term - rd.base[0]),
                    "sensor": sensor[0].tolist(), "r": r})
    return out


LONG_WALL_PRIORS = (0.0, -1.0, PROPER_LOG_PRIOR, -5.0)  # log P_f of the sensitivity run


def best_subset(readings: bayes.Readings, candidates: list[dict],
                max_candidates: int = 12) -> tuple[float, tuple[int, ...]]:
    """The highest map score (eq. 9.4) over every subset of ``candidates`` (at most
    ``max_candidates``: 2^K maps) and that subset (the smallest, then first, on ties)."""
    if len(candidates) > max_candidates:
        raise InputError(f"{len(candidates)} candidates: too many subsets", field="candidates")
    best = (-math.inf, ())
    for n in range(len(candidates) + 1):
        for sub in itertools.combinations(range(len(candidates)), n):
            v = bayes.map_score(readings, [candidates[k] for k in sub])
            if v > best[0]:
                best = (v, sub)
    return best


def long_wall_example(model: SensorModel = THESIS_MODEL,
                      params: bayes.BayesParams = bayes.DEFAULT_PARAMS,
                      priors=LONG_WALL_PRIORS) -> dict:
    """Figure 9.10 computed: six readings of one long rough wall 1 m away from viewpoints
    spread along it, their plausible features (9.3.3) and the hill-climbing's map (9.3.4),
    with the map scores (eq. 9.4) of the longest candidate wall alone, of the
    hill-climbing's map, of every candidate together and of the best of every subset.

    ``sensitivity``: the same for each per-feature prior density ``log P_f`` of ``priors``
    (eq. 9.2; 0 is the mapper's default, :data:`PROPER_LOG_PRIOR` a flat prior normalised
    over the room's floor)."""
    xs = np.array([0.0, 0.3, 0.6, 0.9, 1.2, 1.5])
    sensor = np.column_stack([xs, np.zeros(6), np.full(6, np.pi / 2)])
    r = np.full(6, 1.0)
    rd = bayes.Readings(sensor, r, np.arange(6), model, params)
    cands = [{k: v for k, v in f.items() if k != "score"} for f in bayes.plausible_features(rd)]
    walls = [k for k, f in enumerate(cands) if f["kind"] == "wall"]
    if not walls:
        raise RuntimeError("the long-wall example found no wall")  # the mapper's job
    long = max(walls, key=lambda k: (np.hypot(*np.subtract(cands[k]["b"], cands[k]["a"])), -k))

    def scores(rdp: bayes.Readings) -> dict:
        comb = bayes.combine_features(rdp, cands)
        best, sub = best_subset(rdp, cands)
        return {"chosen_idx": [int(k) for k in comb.chosen],
                "chosen": len(comb.chosen), "long_wall_chosen": long in comb.chosen,
                "score_long": bayes.map_score(rdp, [cands[long]]),
                "score_chosen": bayes.map_score(rdp, [cands[k] for k in comb.chosen]),
                "score_all": bayes.map_score(rdp, cands), "score_best": best,
                "best": [int(k) for k in sub], "long_alone_best": tuple(sub) == (long,)}

    base = scores(rd)
    sens = []
    for lp in priors:
        p = replace(params, feature_log_prior=float(lp))
        row = scores(bayes.Readings(sensor, r, np.arange(6), model, p))
        sens.append({"log_prior": float(lp), **{k: v for k, v in row.items()
                                                  if k != "chosen_idx"}})
    chosen = [cands[k] for k in base.pop("chosen_idx")]
    return {"readings": rd, "candidates_list": cands, "chosen_list": chosen,
            "long_wall": cands[long], "long_index": long, "candidates": len(cands),
            "walls": len(walls), **base, "log_prior": float(params.feature_log_prior),
            # the same without the prior: the sum of the reading scores (eq. 9.5)
            "loglik_long": float(bayes.reading_scores(rd, [cands[long]]).sum()),
            "loglik_all": float(bayes.reading_scores(rd, cands).sum()),
            "unexplained_by_long": int((bayes.reading_scores(rd, [cands[long]])
                                        <= math.log(params.p_min) + 1e-9).sum()),
            "sensitivity": sens}


def closeup_targets(env: Environment) -> dict:
    """Where figures 9.5 and 9.6 look: ``end``, the free wall end nearest the middle of the
    room (the end of the central cardboard wall), and ``corner``, its first convex corner
    (each ``None`` if the room has none)."""
    refl = env.edge_reflectors()
    lo, hi = env.bounds()
    mid = (lo + hi) / 2
    ends = [e for e in refl if e.source == "free-end"]
    corners = [e for e in refl if e.source == "convex-corner"]
    end = min(ends, key=lambda e: (float(np.hypot(*(np.asarray(e.position) - mid))), e.id),
              default=None)
    return {"end": None if end is None else tuple(end.position),
            "corner": tuple(corners[0].position) if corners else None}


def best_seen_column(env: Environment, scans, params: Ch9Params | None = None) -> int:
    """Index of the cylinder most echoes came from (a range within 5 cm of its surface, in
    the beam of ``params.beam_half_width``, default :class:`Ch9Params`'s): the column
    figure 9.15 looks at."""
    params = params or Ch9Params()
    if not env.cylinders:
        raise InputError("the room has no cylinder", field="crater")
    counts = np.zeros(len(env.cylinders), int)
    for s in scans:
        pose = np.asarray(s.best_pose, float)
        for k, c in enumerate(env.cylinders):
            v = np.asarray(c.center) - pose[:2]
            d = np.hypot(*v) - c.radius
            off = np.abs(geometry.wrap_angle(np.arctan2(v[1], v[0]) - (pose[2] + s.angles)))
            counts[k] += int(((off <= params.beam_half_width) & (np.abs(s.ranges - d) < 0.05))
                             .sum())
    return int(np.argmax(counts))


def crater(readings: bayes.Readings, center, radius: float, half: float = 0.15,
           step: float = 0.01) -> dict:
    """Figure 9.15 computed: the 1 cm landscape about a column and its radial summary:
    where the maximum lies (m from the centre) and how far the centre is below it."""
    X, Y, Z = closeup(readings, center, half, step)
    k = np.unravel_index(int(np.argmax(Z)), Z.shape)
    rr = np.hypot(X - center[0], Y - center[1])
    c = np.unravel_index(int(np.argmin(rr)), rr.shape)
    return {"X": X, "Y": Y, "Z": Z, "center": [float(v) for v in center],
            "radius": float(radius), "argmax_distance": float(rr[k]),
            "centre_below_max": float(Z[k] - Z[c])}


def spurious_example(env: Environment, scans, features: list[dict],
                     params: Ch9Params | None = None) -> tuple[ExploredSpace, list[dict]]:
    """The explored space swept by ``scans`` (:class:`~thesis_lib.experiments.ch9.ExploredSpace`)
    and ``features`` (a map of those scans) classified against it and the room's ideal map
    (:func:`~thesis_lib.experiments.ch9.classify_features`): what the figure of spurious
    features draws."""
    params = params or Ch9Params()
    space = ExploredSpace.for_environment(env, params)
    for sc in scans:
        space.add_scan(sc.best_pose, sc.angles, sc.ranges)
    return space, classify_features(features, env, space, env.ideal_grid(), params)


__all__ = ["mapper_readings", "landscape", "closeup", "four_cases", "best_subset",
           "LONG_WALL_PRIORS", "long_wall_example", "closeup_targets", "best_seen_column",
           "crater", "spurious_example"]
