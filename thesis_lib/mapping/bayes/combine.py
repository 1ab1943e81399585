"""9.3.4: combining the plausible features by hill-climbing on the map score.

From the empty map, each iteration adds the plausible feature that raises the map score
(equation 9.4, Poisson prior included) most, from the cached ``P(X_i >= r_alpha)``,
``P(X_i > r_alpha)`` of every candidate and reading; the search stops when no feature
raises it. Runs as the kernel ``hill_climb`` of :mod:`~thesis_lib.mapping.bayes.map_kernels`
unless ``readings.params.compiled`` is False.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from thesis_lib.mapping.bayes import compiled
from thesis_lib.mapping.bayes import map_kernels as mk
from thesis_lib.mapping.bayes.echoes import feature_bin_probabilities
from thesis_lib.mapping.bayes.readings import Readings
from thesis_lib.mapping.bayes.score import log_poisson, reading_score


@dataclass
class Combination:
    """The result of the hill-climbing of 9.3.4."""

    chosen: list[int]  # indices of the candidates added, in order
    scores: list[float]  # the map score after each addition (the first: the empty map)
    ge: np.ndarray  # (N, K) P(X_i >= r) of every candidate, cached
    gt: np.ndarray  # (N, K) P(X_i > r)


def combine_features(readings: Readings, candidates: list[dict]) -> Combination:
    """Hill-climbing of 9.3.4 on the map score (equation 9.4) from the empty map.

    On each iteration, the change in map score (equation 9.4, Poisson prior of equation 9.2
    included) of adding each remaining plausible feature is computed from the cached
    ``P(X >= r)``, ``P(X > r)`` of every candidate and reading and the running products of
    the map (the reading scores of equation 9.5; errata: the products over the map's
    features take the place of ``A``, ``B``); the best is added if it raises the score, else
    the search stops. Runs as the kernel ``map_kernels.hill_climb`` (the same sums in the
    same order) unless ``readings.params.compiled`` is False.

    Parameters
    ----------
    readings : Readings
        The (filtered) readings.
    candidates : list of dict
        The plausible features (positions in m), without their scores.

    Returns
    -------
    Combination
        The candidates chosen, in order, the map score after each addition and the cached
        bin probabilities.
    """
    params = readings.params
    ge, gt = feature_bin_probabilities(readings, candidates)
    keep_b = ~readings.censored
    G = np.ones(len(readings))
    H = np.ones(len(readings))
    cur = reading_score(G, H, readings.censored, params.p_min)
    total = float(cur.sum())
    scores = [total + log_poisson(0, params.lam)]
    if readings.params.compiled:
        chosen, sc = mk.hill_climb(ge, gt, np.ascontiguousarray(keep_b), cur.copy(),
                                   float(params.p_min),
                                   _log_prior_table(len(candidates), params.lam,
                                                    params.feature_log_prior), scores[0])
        return Combination([int(k) for k in chosen], [float(v) for v in sc], ge, gt)
    chosen: list[int] = []
    free = np.ones(len(candidates), dtype=bool)
    # A candidate with P(X >= r) = 1 and (or no second product) P(X > r) = 1 leaves a
    # reading's term exactly as it is, so only the other (reading, candidate) pairs are
    # summed; in reading order, as the dense sum over readings would.
    rows, cols = np.nonzero((ge != 1.0) | (keep_b[:, None] & (gt != 1.0)))
    pge = ge[rows, cols]
    pgtb = gt[rows, cols] * keep_b[rows]
    kb = keep_b.astype(float)
    while free.any():
        new = np.log(np.maximum(G[rows] * pge - (H[rows] * kb[rows]) * pgtb, params.p_min))
        gain = np.bincount(cols, weights=new - cur[rows],
                           minlength=len(candidates)).astype(float)  # float if no pairs
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        n = len(chosen)
        delta = gain[k] + log_poisson(n + 1, params.lam) - log_poisson(n, params.lam)
        if params.feature_log_prior:
            delta += params.feature_log_prior
        if not delta > 0:
            break
        chosen.append(k)
        free[k] = False
        G = G * ge[:, k]
        H = H * gt[:, k]
        mine = cols == k
        cur[rows[mine]] = new[mine]
        scores.append(scores[-1] + float(delta))
    return Combination(chosen, scores, ge, gt)


def _log_prior_table(n_max: int, lam: float, feature_log_prior: float = 0.0) -> np.ndarray:
    """:func:`log_poisson` of ``n = 0 .. n_max`` (equation 9.2), the same arithmetic, plus
    ``n`` times the per-feature ``log P_f`` when that is not 0."""
    n = np.arange(n_max + 1)
    out = -lam + n * math.log(lam) - compiled.log_factorial(n)
    if feature_log_prior:
        out = out + n * feature_log_prior
    return out
