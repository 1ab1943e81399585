"""9.3.1: the physical model -- each feature's echo for each reading.

The chapter 8 models (``sonar.model``: rough and specular walls with the endpoint beam of
figure 9.3, sharp edges) give each (reading, feature) pair an echo probability ``p`` and a
Gaussian range ``(mu, sigma)``; integrated over the reading's 1 cm bin they give
``P(X_i >= r_alpha)`` and ``P(X_i > r_alpha)``, the terms of equations 9.3, 9.5 and 9.6.

:func:`feature_echoes` and :func:`feature_bin_probabilities` run as the kernels
``feature_echoes`` and ``bin_probabilities`` of :mod:`~thesis_lib.mapping.bayes.map_kernels`
unless ``readings.params.compiled`` is False, when the numpy reference here runs.

``readings`` is a :class:`~thesis_lib.mapping.bayes.readings.Readings` throughout.
"""

from __future__ import annotations

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.bayes import map_kernels as mk
from thesis_lib.sonar.model import bin_probabilities, edge_echo, wall_echo


def feature_arrays(features):
    """Split map feature dicts into the arrays the models take.

    Parameters
    ----------
    features : list of dict
        Feature dicts (:mod:`thesis_lib.mapping.mapfile`).

    Returns
    -------
    a, b : numpy.ndarray (K, 2)
        Wall endpoints (m).
    specular : numpy.ndarray of bool (K,)
        Whether each wall is specular (``surface: unknown`` walls count as rough).
    pts : numpy.ndarray (E, 2)
        Edge positions (m).
    """
    walls = [f for f in features if f["kind"] == "wall"]
    edges = [f for f in features if f["kind"] == "edge"]
    a = np.array([f["a"] for f in walls], float).reshape(-1, 2)
    b = np.array([f["b"] for f in walls], float).reshape(-1, 2)
    spec = np.array([f.get("surface") == "specular" for f in walls], bool)
    pts = np.array([f["position"] for f in edges], float).reshape(-1, 2)
    return a, b, spec, pts


def kernel_readings(readings):
    """The readings as :mod:`~thesis_lib.mapping.bayes.map_kernels` takes them, cached on them.

    Parameters
    ----------
    readings : Readings
        The readings.

    Returns
    -------
    tuple
        ``(reading table (N, 5), constants vector)``: ``map_kernels.reading_table`` and
        ``map_kernels.constants`` with the reach limit ``max_range + reach_margin`` (m).
    """
    cache = readings.__dict__.get("_map_kernel_inputs")
    if cache is None:
        reach = readings.model.max_range + readings.params.reach_margin
        cache = (mk.reading_table(readings), mk.constants(readings.model, reach))
        readings.__dict__["_map_kernel_inputs"] = cache
    return cache


def kernel_features(readings, features):
    """Features as the kernels of :mod:`~thesis_lib.mapping.bayes.map_kernels` take them.

    Parameters
    ----------
    readings : Readings
        The readings (their sensor positions, m, fix the viewpoints).
    features : list of dict
        Feature dicts (positions in m).

    Returns
    -------
    tuple
        ``(kind, index, a, b, specular, pts, vp, angles)``: column k is wall ``index[k]``
        of ``a, b, specular`` (m) or edge ``index[k]`` of ``pts`` (m), as ``kind[k]`` says
        (``map_kernels.WALL``, ``EDGE``); ``vp, angles`` (rad) are
        ``map_kernels.viewpoint_angles`` of the readings.
    """
    kind = np.array([mk.WALL if f["kind"] == "wall" else mk.EDGE for f in features],
                    np.int64)
    index = np.zeros(len(features), np.int64)
    for w in (mk.WALL, mk.EDGE):
        index[kind == w] = np.arange(int((kind == w).sum()))
    a, b, spec, pts = (np.ascontiguousarray(x) for x in feature_arrays(features))
    vp, angles = mk.viewpoint_angles(readings.sensor[:, :2], a, b, pts)
    return kind, index, a, b, spec, pts, vp, angles


def feature_echoes(readings, features) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each feature's echo for each reading (9.3.1): ``(p, mu, sigma)`` (N, K).

    The chapter 8 models with the endpoint model of figure 9.3 (``sonar.model.wall_echo``,
    ``edge_echo``), in the order of ``features``, plus one physical cut: a feature whose
    nearest point is farther than the maximum range (+ ``reach_margin``) cannot return an
    echo within range (the rough-wall model's grazing-incidence tail would otherwise).
    ``surface: unknown`` walls are taken as rough. Runs as the kernel
    ``map_kernels.feature_echoes`` unless ``readings.params.compiled`` is False.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad).
    features : list of dict
        Feature dicts (positions in m).

    Returns
    -------
    p : numpy.ndarray (N, K)
        Probability of an echo.
    mu, sigma : numpy.ndarray (N, K)
        Mean and standard deviation of the echo's range (m).
    """
    n, k = len(readings), len(features)
    if readings.params.compiled:
        rd, c = kernel_readings(readings)
        return mk.feature_echoes(rd, c, *kernel_features(readings, features))
    p = np.zeros((n, k))
    mu = np.zeros((n, k))
    sigma = np.ones((n, k))
    if k == 0 or n == 0:
        return p, mu, sigma
    model, params = readings.model, readings.params
    reach = model.max_range + params.reach_margin
    s = readings.sensor
    iw = [i for i, f in enumerate(features) if f["kind"] == "wall"]
    ie = [i for i, f in enumerate(features) if f["kind"] == "edge"]
    a, b, spec, pts = feature_arrays(features)
    if iw:
        pw, mw, sw = wall_echo(s, a, b, spec, model)
        dist = geometry.point_segment_distance(s[:, :2], a, b)
        p[:, iw], mu[:, iw], sigma[:, iw] = pw * (dist <= reach), mw, sw
    if ie:
        pe, me, se = edge_echo(s, pts, model)
        dist = np.hypot(pts[None, :, 0] - s[:, 0:1], pts[None, :, 1] - s[:, 1:2])
        p[:, ie], mu[:, ie], sigma[:, ie] = pe * (dist <= reach), me, se
    return p, mu, sigma


def feature_bin_probabilities(readings, features):
    """``P(X_i >= r_alpha)``, ``P(X_i > r_alpha)`` for each reading and feature (9.3.1).

    :func:`feature_echoes` through ``sonar.model.bin_probabilities``: the Gaussian echo
    integrated over the reading's 1 cm bin; in one pass per pair as the kernel
    ``map_kernels.bin_probabilities`` unless ``readings.params.compiled`` is False. These are the
    terms of equations 9.3, 9.5 and 9.6.

    Parameters
    ----------
    readings : Readings
        The readings (sensor poses in m, rad; ranges in m).
    features : list of dict
        Feature dicts (positions in m).

    Returns
    -------
    ge, gt : numpy.ndarray (N, K)
        ``P(X_i >= r_alpha)`` and ``P(X_i > r_alpha)``.
    """
    if readings.params.compiled:
        rd, c = kernel_readings(readings)
        return mk.bin_probabilities(rd, c, *kernel_features(readings, features))
    p, mu, sigma = feature_echoes(readings, features)
    r = np.where(readings.censored, np.nan, readings.r)[:, None]
    _, ge, gt = bin_probabilities(r, p, mu, sigma, readings.model)
    return ge, gt
