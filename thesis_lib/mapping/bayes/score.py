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

from thesis_lib.mapping.bayes import compiled
from thesis_lib.mapping.bayes.echoes import feature_bin_probabilities
from thesis_lib.mapping.bayes.readings import Readings


def reading_score(ge_products, gt_products, censored, p_min: float):
    """Reading score, equations 9.3 and 9.5: ``log[prod_i P(X_i >= r) - prod_i P(X_i > r)]``.

    The bracket is equation 9.3, the probability that the first echo (the smallest
    ``X_i``) falls in the reading's bin; its log, floored at ``p_min``, is equation 9.5. A
    censored (no-echo) reading has no second product (errata): its score is
    ``log prod_i P(X_i >= max)``. The floor ``p_min`` (9.2.1) applies to the bracket, the
    predicted probability of the reading.

    Parameters
    ----------
    ge_products, gt_products : array_like (N,)
        ``prod_i P(X_i >= r_alpha)`` and ``prod_i P(X_i > r_alpha)`` over the map's
        features (1 for an empty map); probabilities, no unit.
    censored : array_like of bool (N,)
        Whether each reading is a no-echo reading.
    p_min : float
        The probability floor limit (``BayesParams.p_min``, 10^-4 in the thesis).

    Returns
    -------
    numpy.ndarray (N,)
        Each reading's score (natural log of a probability).
    """
    ge = np.asarray(ge_products, dtype=float)
    gt = np.where(censored, 0.0, np.asarray(gt_products, dtype=float))
    return np.log(np.maximum(ge - gt, p_min))


def log_poisson(n: int, lam: float) -> float:
    """``log P(N_f = n)`` of the Poisson prior on the number of features (equation 9.2).

    Parameters
    ----------
    n : int
        Number of features in the map.
    lam : float
        The Poisson mean lambda (``BayesParams.lam``, 10 in the thesis).

    Returns
    -------
    float
        ``-lambda + n log(lambda) - log(n!)``.
    """
    return float(-lam + n * math.log(lam) - compiled.log_factorial(n))


def reading_scores(readings: Readings, features) -> np.ndarray:
    """Reading score (equations 9.3, 9.5) of every reading, given a map.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    features : list of dict
        The map (:mod:`thesis_lib.mapping.mapfile` feature dicts; positions in m).

    Returns
    -------
    numpy.ndarray (N,)
        Each reading's score (natural log).
    """
    ge, gt = feature_bin_probabilities(readings, features)
    return reading_score(ge.prod(axis=1), gt.prod(axis=1), readings.censored,
                         readings.params.p_min)


def map_score(readings: Readings, features) -> float:
    """Map score, equation 9.4 without its constant: the log posterior of the map (9.1).

    By Bayes' theorem (equation 9.1) the log posterior is the log likelihood of the readings
    plus the log prior of the map, less ``log P(R)``, which does not depend on the map and is
    dropped. The likelihood is the sum of the reading scores (equation 9.5, the readings
    independent given the map); the prior (equation 9.2) is the Poisson ``log P(N_f)`` plus
    ``N_f`` times ``BayesParams.feature_log_prior`` (``log P_f``, 0 for the thesis's flat
    reference prior).

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    features : list of dict
        The map (feature dicts; positions in m).

    Returns
    -------
    float
        The map score (natural log).
    """
    out = float(reading_scores(readings, features).sum()
                + log_poisson(len(features), readings.params.lam))
    if readings.params.feature_log_prior:  # prod_i P_f(f_i) of eq. 9.2 (0: flat)
        out += len(features) * readings.params.feature_log_prior
    return out
