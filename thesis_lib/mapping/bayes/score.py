"""9.2: the reading score and the map score (equations 9.1-9.5).

By Bayes' theorem (equation 9.1) the log posterior of a map given the readings is, up to a
constant, the log likelihood of the readings plus the log prior of the map (the Poisson
prior on the number of features, equation 9.2). A reading's range is the smallest of the
features' echoes, so its probability is ``prod_i P(X_i >= r) - prod_i P(X_i > r)``
(equation 9.3); its log, floored at ``p_min``, is the *reading score* (equation 9.5), and
their sum plus ``log P(N_f)`` the *map score* (equation 9.4).

Conventions: natural logs; ``readings`` a
:class:`~thesis_lib.mapping.bayes.readings.Readings`, a map a list of feature dicts
(:mod:`thesis_lib.mapping.mapfile`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gammaln

from thesis_lib.mapping.bayes.echoes import feature_bin_probabilities
from thesis_lib.mapping.bayes.readings import Readings


def reading_score(ge_products, gt_products, censored, p_min: float):
    """Equation 9.5: ``log[prod_i P(X_i >= r) - prod_i P(X_i > r)]``, floored at ``p_min``.

    ``ge_products``, ``gt_products`` are the products over the map's features (1 for an
    empty map). A censored (no-echo) reading has no second product (errata): its score is
    ``log prod_i P(X_i >= max)``. The floor ``p_min`` (9.2.1) applies to the bracket, the
    predicted probability of the reading.
    """
    ge = np.asarray(ge_products, dtype=float)
    gt = np.where(censored, 0.0, np.asarray(gt_products, dtype=float))
    return np.log(np.maximum(ge - gt, p_min))


def log_poisson(n: int, lam: float) -> float:
    """``log P(N_f = n)`` of the Poisson prior (equation 9.2)."""
    return float(-lam + n * math.log(lam) - gammaln(n + 1))


def reading_scores(readings: Readings, features) -> np.ndarray:
    """Equation 9.5 for every reading (N,), given a map (a list of feature dicts)."""
    ge, gt = feature_bin_probabilities(readings, features)
    return reading_score(ge.prod(axis=1), gt.prod(axis=1), readings.censored,
                         readings.params.p_min)


def map_score(readings: Readings, features) -> float:
    """Equation 9.4 without its constant: the sum of the reading scores plus ``log P(N_f)``."""
    out = float(reading_scores(readings, features).sum()
                + log_poisson(len(features), readings.params.lam))
    if readings.params.feature_log_prior:  # prod_i P_f(f_i) of eq. 9.2 (0: flat)
        out += len(features) * readings.params.feature_log_prior
    return out
