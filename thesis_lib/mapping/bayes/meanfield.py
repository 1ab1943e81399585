"""9.3.2: the mean-field score of a single feature (equation 9.6, appendix C).

``SC_mf(f_0) = sum_alpha log[A_alpha P(X_0 >= r_alpha) - B_alpha P(X_0 > r_alpha)]``:
the log likelihood of the readings given that ``f_0`` is in the map, the other features
summed out under the Poisson prior (equation 9.2) and an "average" feature's echo
probabilities (appendix C). Its local maxima are the plausible features searched for in
9.3.3 (:mod:`~thesis_lib.mapping.bayes.edges`, :mod:`~thesis_lib.mapping.bayes.walls`).
"""

from __future__ import annotations

import numpy as np

from thesis_lib.mapping.bayes import edges, walls
from thesis_lib.mapping.bayes.echoes import feature_bin_probabilities
from thesis_lib.mapping.bayes.params import DEFAULT_PARAMS, BayesParams
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel


def expected_echo_probabilities(r, params: BayesParams = DEFAULT_PARAMS,
                                model: SensorModel = THESIS_MODEL):
    """``x_alpha, y_alpha`` of appendix C: an average feature's ``P(X >= r)``, ``P(X > r)``.

    The average feature echoes with probability ``p_expect`` (0.4) and, if it does, every
    reading bin below the maximum (0, 0.01, ..., 2.52 m: 253 bins) is equally likely
    (appendix C; errata). A no-echo reading (NaN or at the maximum) gets ``x = 1 - p_expect``
    and ``y = 0`` (censored: its ``B`` term vanishes).
    """
    r = np.asarray(r, dtype=float)
    n = int(round(model.max_range / model.resolution))
    h = model.resolution / 2
    censored = ~np.isfinite(r) | (r >= model.max_range - h)
    k = np.clip(np.round(np.where(censored, 0.0, r) / model.resolution), 0, n - 1)
    pe = params.p_expect
    x = np.where(censored, 1.0 - pe, (1.0 - pe) + pe * (n - k) / n)
    y = np.where(censored, 0.0, (1.0 - pe) + pe * (n - k - 1) / n)
    return x, y


def mean_field_coefficients(x, y, lam: float):
    """``A_alpha = e^-lambda (e^(lambda x) - 1) / x`` and the same for ``B`` in ``y``
    (appendix C): the sum over the Poisson number of other features of their averaged
    products. ``x = 0`` gives the limit ``lambda e^-lambda``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)

    def coef(v):
        safe = np.where(v > 0, v, 1.0)
        return np.where(v > 0, np.exp(-lam) * np.expm1(lam * safe) / safe, lam * np.exp(-lam))

    return coef(x), coef(y)


def mean_field_term(ge, gt, A, B, p_min: float):
    """One reading's term of equation 9.6 / C.1: ``log[A P(X >= r) - B P(X > r)]``, with the
    floor ``p_min`` on the bracket (``B = 0`` for a censored reading)."""
    return np.log(np.maximum(A * ge - B * gt, p_min))


def mean_field_score(readings, features) -> np.ndarray:
    """Equation 9.6 / C.1 for each single feature (K,): ``sum_alpha log[A P(X >= r) -
    B P(X > r)]`` over every reading, by the chapter 8 models (the reference version)."""
    ge, gt = feature_bin_probabilities(readings, features)
    terms = mean_field_term(ge, gt, readings.A[:, None], readings.B[:, None],
                            readings.params.p_min)
    return terms.sum(axis=0)


def mean_field_edge_scores(readings, points) -> np.ndarray:
    """Mean-field score (9.6) of an edge at each point ``(M, 2)``: the landscape of
    figures 9.4-9.6 and 9.15. Fast: only the readings whose beam can reach a point count,
    the rest add their feature-free term."""
    gain = edges.edge_gains(readings, np.asarray(points, float).reshape(-1, 2))
    return gain + float(readings.base.sum())


def mean_field_wall_scores(readings, r_h, theta_h, surface: str = "rough"):
    """Best finite sub-line of each infinite line ``(r_h, theta_h)`` (m, rad; Hough
    coordinates about the world origin, figure 9.7) by the ``f(l), g(l)`` method of
    figures 9.8 and 9.9. Returns ``(score, l1, l2)``: the mean-field score (9.6) of the
    best sub-line (``-inf`` where no sub-line qualifies) and its endpoints along the line
    (m from the foot of the origin)."""
    r_h = np.atleast_1d(np.asarray(r_h, float))
    theta_h = np.atleast_1d(np.asarray(theta_h, float))
    gain, l1, l2 = walls.wall_line_gains(readings, r_h, theta_h, surface == "specular")
    return gain + float(readings.base.sum()), l1, l2
