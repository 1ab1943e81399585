"""9.3.3 to 9.3.4: the plausible features -- the local maxima of the mean-field score.

The edges and walls (both surfaces) found by :mod:`~thesis_lib.mapping.bayes.edges` and
:mod:`~thesis_lib.mapping.bayes.walls`, each rounded to a canonical form and with
duplicates (several simplex searches converging on one maximum) dropped: the candidates
the combination of 9.3.4 chooses from.
"""

from __future__ import annotations

import contextvars
import os
import threading

import numpy as np

from thesis_lib.mapping.bayes.edges import find_edges
from thesis_lib.mapping.bayes.params import BayesParams
from thesis_lib.mapping.bayes.readings import Readings
from thesis_lib.mapping.bayes.walls import find_walls
from thesis_lib.mapping.mapfile import edge as edge_feature
from thesis_lib.mapping.mapfile import wall as wall_feature


def plausible_features(readings: Readings, timings: dict | None = None) -> list[dict]:
    """The local maxima of the mean-field score (9.3.3): edges and walls of both surfaces.

    Each is a feature dict with its ``score`` (equation 9.6), refined, rounded by
    :func:`canonical_point` / :func:`canonical_ends` and de-duplicated, best first.

    Parameters
    ----------
    readings : Readings
        The (filtered) readings.
    timings : dict, optional
        Receives the seconds of the ``edges`` and ``walls`` searches.

    Returns
    -------
    list of dict
        The plausible features (positions in m).
    """
    edges, walls, seconds = _search(readings)
    if timings is not None:
        timings.update(seconds)
    base = float(readings.base.sum())
    out = []
    for pos, gain in edges:
        f = edge_feature(canonical_point(pos))
        f["score"] = gain + base
        out.append(f)
    for a, b, spec, gain in walls:
        f = wall_feature(*canonical_ends(a, b), "specular" if spec else "rough")
        f["score"] = gain + base
        out.append(f)
    return _dedupe(out, readings.params)


def _timed(name, fn, *args):
    import time

    t0 = time.perf_counter()
    out = fn(*args)
    return out, {name: time.perf_counter() - t0}


_POOL = None  # the edge search's thread, started at the first map
_POOL_LOCK = threading.Lock()


def _no_pool_after_fork():
    global _POOL, _POOL_LOCK
    _POOL, _POOL_LOCK = None, threading.Lock()  # a forked worker has neither's thread


os.register_at_fork(after_in_child=_no_pool_after_fork)


def _edge_thread():
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            from concurrent.futures import ThreadPoolExecutor

            _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bayes-edges")
        return _POOL


def _search(readings):
    """``(find_edges(readings), find_walls(readings), seconds)``: with the compiled kernels
    on a machine with two or more cores, the edge search runs on a second thread while this
    one searches the walls (the kernels release the GIL; the two searches share nothing but
    the readings, so the result is the same as one after the other, bit for bit). The thread
    runs in a copy of the caller's context (``numpy.errstate`` and the like); an error of the
    wall search is raised before one of the edge search."""
    serial = not (readings.params.compiled and len(readings) and _cores() > 1)
    pending = None
    if not serial:
        from thesis_lib.mapping.bayes.search import kernel_inputs

        kernel_inputs(readings)  # computed once, here, before both searches read it
        try:
            pending = _edge_thread().submit(contextvars.copy_context().run, _timed, "edges",
                                            find_edges, readings)
        except RuntimeError:  # the interpreter is shutting down: no new threads
            pending = None
    if pending is None:
        edges, t_e = _timed("edges", find_edges, readings)
        walls, t_w = _timed("walls", find_walls, readings)
        return edges, walls, {**t_e, **t_w}
    try:
        walls, t_w = _timed("walls", find_walls, readings)
    except BaseException:
        pending.cancel()
        try:
            pending.result()
        except BaseException:  # noqa: S110 -- the wall search's error is the one raised
            pass
        raise
    edges, t_e = pending.result()
    return edges, walls, {**t_e, **t_w}


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


FEATURE_DIGITS = 6  # decimals (m) a found feature is rounded to: 1 micrometre


def canonical_point(p) -> np.ndarray:
    """``p`` rounded to :data:`FEATURE_DIGITS` decimals, ``-0.0`` written as ``0.0``.

    impl.: the simplex searches end at maxima known to about 1e-12 m, and the last digits
    depend on the CPU's vector loops (numpy's AVX2/AVX-512 trigonometry differs from its
    baseline loops by an ulp). Rounding here, before the combination and the free-space
    grid use a feature, keeps those digits out of every map and every count derived from it
    (docs/decisions.md, Reproducibility).

    Parameters
    ----------
    p : array_like
        A position (m).

    Returns
    -------
    numpy.ndarray
        The rounded position (m).
    """
    return np.round(np.asarray(p, float), FEATURE_DIGITS) + 0.0


def canonical_ends(a, b) -> tuple[np.ndarray, np.ndarray]:
    """A wall's ends rounded by :func:`canonical_point`, the lexicographically smaller first.

    Ordered by (x, then y), so that the same wall always has the same ends, whichever way
    round the search (or a sign of zero in ``arctan2``) described it.

    Parameters
    ----------
    a, b : array_like (2,)
        The wall's endpoints (m).

    Returns
    -------
    tuple of numpy.ndarray (2,)
        ``(a, b)`` rounded and ordered (m).
    """
    a, b = canonical_point(a), canonical_point(b)
    return (a, b) if (a[0], a[1]) <= (b[0], b[1]) else (b, a)


def _dedupe(cands: list[dict], params: BayesParams) -> list[dict]:
    """Drop candidates that are the same feature as a better-scoring one (impl.: several
    simplex searches can converge on one maximum). Best first, a candidate is kept unless
    a kept one of its kind (and surface) lies within ``same_feature`` of it: edges by
    position, walls by the farther of their two matched endpoints."""
    if not cands:
        return []
    order = sorted(range(len(cands)), key=lambda i: (-cands[i]["score"], i))
    same = _same_feature_matrix(cands, params.same_feature)
    kept = np.zeros(len(cands), dtype=bool)
    for i in order:
        if not (same[i] & kept).any():
            kept[i] = True
    return [cands[i] for i in order if kept[i]]


def _same_feature_matrix(cands: list[dict], tol: float) -> np.ndarray:
    """(K, K) whether candidates i and j count as one feature for :func:`_dedupe`."""
    k = len(cands)
    kind = np.array([f["kind"] == "edge" for f in cands])
    surf = np.array([f.get("surface", "") for f in cands])
    pa = np.array([f["position"] if f["kind"] == "edge" else f["a"] for f in cands], float)
    pb = np.array([f["position"] if f["kind"] == "edge" else f["b"] for f in cands], float)

    def dist(p, q):
        return np.hypot(p[:, None, 0] - q[None, :, 0], p[:, None, 1] - q[None, :, 1])

    ends = np.minimum(np.maximum(dist(pa, pa), dist(pb, pb)),
                      np.maximum(dist(pa, pb), dist(pb, pa)))
    edge_pair = kind[:, None] & kind[None, :]
    wall_pair = ~kind[:, None] & ~kind[None, :] & (surf[:, None] == surf[None, :])
    same = np.where(edge_pair, dist(pa, pa) < tol, wall_pair & (ends < tol))
    same[np.arange(k), np.arange(k)] = False
    return same
