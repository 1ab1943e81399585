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

    Parameters
    ----------
    r : array_like (N,)
        Ranges (m; NaN for no echo).
    params : BayesParams
        Gives ``p_expect``.
    model : SensorModel
        Gives the maximum range and the bin size (m).

    Returns
    -------
    x, y : numpy.ndarray (N,)
        The average feature's ``P(X >= r_alpha)`` and ``P(X > r_alpha)``.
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
    """``A_alpha, B_alpha`` of equation 9.6 (appendix C).

    ``A_alpha = e^-lambda (e^(lambda x) - 1) / x`` and the same for ``B`` in ``y``: the sum
    over the Poisson number (equation 9.2) of other features of their averaged products.
    ``x = 0`` gives the limit ``lambda e^-lambda``.

    Parameters
    ----------
    x, y : array_like (N,)
        :func:`expected_echo_probabilities` of the readings.
    lam : float
        The Poisson mean lambda (``BayesParams.lam``, 10 in the thesis).

    Returns
    -------
    A, B : numpy.ndarray (N,)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)

    def coef(v):
        safe = np.where(v > 0, v, 1.0)
        return np.where(v > 0, np.exp(-lam) * np.expm1(lam * safe) / safe, lam * np.exp(-lam))

    return coef(x), coef(y)


def mean_field_term(ge, gt, A, B, p_min: float):
    """One reading's term of equation 9.6 / C.1: ``log[A P(X >= r) - B P(X > r)]``.

    The floor ``p_min`` applies to the bracket (``B = 0`` for a censored reading).

    Parameters
    ----------
    ge, gt : array_like
        The feature's ``P(X_0 >= r_alpha)`` and ``P(X_0 > r_alpha)``.
    A, B : array_like
        :func:`mean_field_coefficients` of the readings (broadcast against ``ge``).
    p_min : float
        The probability floor limit (``BayesParams.p_min``).

    Returns
    -------
    numpy.ndarray
        The terms (natural log), shaped as ``ge``.
    """
    return np.log(np.maximum(A * ge - B * gt, p_min))


def mean_field_score(readings, features) -> np.ndarray:
    """Mean-field score, equation 9.6 / C.1, of each single feature.

    ``sum_alpha log[A P(X >= r) - B P(X > r)]`` over every reading, by the chapter 8 models
    (the reference version: no reading skipped).

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    features : list of dict
        Candidate features, each scored alone (positions in m).

    Returns
    -------
    numpy.ndarray (K,)
        Each feature's mean-field score (natural log).
    """
    ge, gt = feature_bin_probabilities(readings, features)
    terms = mean_field_term(ge, gt, readings.A[:, None], readings.B[:, None],
                            readings.params.p_min)
    return terms.sum(axis=0)


def mean_field_edge_scores(readings, points) -> np.ndarray:
    """Mean-field score (equation 9.6) of an edge at each point: figures 9.4-9.6 and 9.15.

    Fast: only the readings whose beam can reach a point count (``edges.edge_gains``), the
    rest add their feature-free term.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    points : array_like (M, 2)
        Edge positions (m).

    Returns
    -------
    numpy.ndarray (M,)
        The score of an edge at each point (natural log).
    """
    gain = edges.edge_gains(readings, np.asarray(points, float).reshape(-1, 2))
    return gain + float(readings.base.sum())


def mean_field_wall_scores(readings, r_h, theta_h, surface: str = "rough"):
    """Mean-field score (equation 9.6) of the best finite sub-line of each infinite line.

    The sub-line by the ``f(l), g(l)`` method of figures 9.8 and 9.9
    (``walls.wall_line_gains``).

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    r_h, theta_h : array_like (B,)
        Hough coordinates of the lines about the world origin, figure 9.7 (m, rad).
    surface : {"rough", "specular"}
        Which wall model.

    Returns
    -------
    score : numpy.ndarray (B,)
        The best sub-line's score (natural log; ``-inf`` where no sub-line qualifies).
    l1, l2 : numpy.ndarray (B,)
        Its endpoints along the line (m from the foot of the origin).
    """
    r_h = np.atleast_1d(np.asarray(r_h, float))
    theta_h = np.atleast_1d(np.asarray(theta_h, float))
    gain, l1, l2 = walls.wall_line_gains(readings, r_h, theta_h, surface == "specular")
    return gain + float(readings.base.sum()), l1, l2
