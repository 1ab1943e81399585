"""9.3.3: what the edge and wall searches share -- a reading's gain, grid maxima, the simplex.

The mean-field score of one feature (equation 9.6) is a sum over readings; a reading the
feature cannot reach adds its feature-free term ``log(A - B)``, so the searches compute
only the *gain* ``sum_alpha [log(A P(X >= r) - B P(X > r)) - log(A - B)]`` over the
readings within reach (:func:`gain_terms`). Within reach means: the feature faces the
beam, lies within the maximum range, is inside the beam's angular reach (for edges: where
the chapter 8 model gives an echo probability above ``p_negligible``,
:mod:`~thesis_lib.mapping.bayes.bounds`), and its echo mean comes below the reading's bin
within ``n_sigma`` standard deviations (otherwise ``P(X >= r) = P(X > r) = 1``).

Every grid local maximum (:func:`local_maxima`) is refined by the downhill simplex
(:func:`nelder_mead_batch`, Press et al. 1993, 10.4), as 9.3.3 does.

``BayesParams.compiled`` (read from ``readings.params``) chooses for every step of the
mapper between its compiled kernel
(:mod:`~thesis_lib.mapping.bayes.search_kernels` for the searches,
:mod:`~thesis_lib.mapping.bayes.map_kernels` for the echoes, the combination and the
free-space map) and the numpy reference version beside its caller; the tests check that
the two agree.
"""

from __future__ import annotations

import numpy as np

from thesis_lib.mapping.bayes import bounds
from thesis_lib.mapping.bayes import search_kernels as kern


def kernel_inputs(readings):
    """The readings as :mod:`~thesis_lib.mapping.bayes.search_kernels` takes them, cached on them.

    Parameters
    ----------
    readings : Readings
        The readings.

    Returns
    -------
    tuple
        ``(reading table (N, 11), constants vector, edge reach table (rad))``:
        ``search_kernels.reading_table``, ``search_kernels.constants`` and
        ``bounds.edge_reach_table``.
    """
    cache = readings.__dict__.get("_kernel_inputs")
    if cache is None:
        _, table = bounds.edge_reach_table(readings.model, readings.params)
        cache = (kern.reading_table(readings), kern.constants(readings.model, readings.params),
                 np.ascontiguousarray(table, dtype=np.float64))
        readings.__dict__["_kernel_inputs"] = cache
    return cache


def i64(a):
    """``a`` as a C-contiguous int64 array (what the kernels take)."""
    return np.ascontiguousarray(a, dtype=np.int64)


def f64(a):
    """``a`` as a C-contiguous float64 array (what the kernels take)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def ragged(lo, counts):
    """Flatten integer ranges ``lo .. lo + counts - 1``, one per row.

    Parameters
    ----------
    lo, counts : array_like of int (R,)
        Each row's first value and number of values (negative counts as 0).

    Returns
    -------
    rows, values : numpy.ndarray of int64
        The row and the value of every item, row by row.
    """
    counts = np.maximum(counts, 0).astype(np.int64)
    rows = np.repeat(np.arange(len(counts)), counts)
    start = np.cumsum(counts) - counts
    vals = np.arange(len(rows)) - start[rows] + np.repeat(lo, counts)
    return rows, vals


def gain_terms(readings, ridx, p, mu, sigma):
    """Each pair's change of its reading's mean-field term (equation 9.6).

    ``log max(A ge - B gt, p_min) - log max(A - B, p_min)``, the feature's
    ``ge = P(X_0 >= r)``, ``gt = P(X_0 > r)`` from its Gaussian echo over the reading's bin.

    Parameters
    ----------
    readings : Readings
        The readings.
    ridx : array_like of int (K,)
        Each pair's reading.
    p : array_like (K,)
        The feature's echo probability for the pair.
    mu, sigma : array_like (K,)
        Mean and standard deviation of the echo's range (m).

    Returns
    -------
    numpy.ndarray (K,)
        The gains (natural log).
    """
    from scipy.special import ndtr  # here, not at import: 0.2 s
    lo = readings.lo[ridx]
    hi = readings.hi[ridx]
    sig = np.maximum(sigma, 1e-9)
    with np.errstate(invalid="ignore"):
        q = 1.0 - p
        ge = p * ndtr((mu - lo) / sig) + q
        gt = p * ndtr((mu - hi) / sig) + q  # B = 0 for censored readings (hi = inf)
    val = readings.A[ridx] * ge - readings.B[ridx] * gt
    return np.log(np.maximum(val, readings.params.p_min)) - readings.base[ridx]


def produces(readings, ridx, p, mu, sigma):
    """Whether the feature *produces* each pair's reading (the criterion of 9.4.1).

    Its own probability of an echo in the reading's bin, ``P(X_0 = r) = P(X_0 >= r) -
    P(X_0 > r)``, exceeds ``p_min``. A reading it does not produce is figure 9.2's case C
    (the feature predicts a longer reading, or none): its gain is at most a rounding-size
    remnant of the Gaussian's tail and it does not support the feature (9.3.3).

    Parameters
    ----------
    readings : Readings
        The readings.
    ridx : array_like of int (K,)
        Each pair's reading.
    p : array_like (K,)
        The feature's echo probability for the pair.
    mu, sigma : array_like (K,)
        Mean and standard deviation of the echo's range (m).

    Returns
    -------
    numpy.ndarray of bool (K,)
        False for censored (no-echo) readings.
    """
    from scipy.special import ndtr  # here, not at import: 0.2 s
    lo = readings.lo[ridx]
    hi = readings.hi[ridx]
    sig = np.maximum(sigma, 1e-9)
    with np.errstate(invalid="ignore"):
        in_bin = p * (ndtr((mu - lo) / sig) - ndtr((mu - hi) / sig))
    return (~readings.censored[ridx]) & (in_bin > readings.params.p_min)


def local_maxima(values, min_value: float, wrap_rows: bool = False):
    """The grid local maxima of 9.3.3: cells at least as high as their 8 neighbours.

    Parameters
    ----------
    values : array_like (ny, nx)
        The grid's scores.
    min_value : float
        A maximum must be above this.
    wrap_rows : bool
        Join the first and last rows (rows of angles).

    Returns
    -------
    numpy.ndarray of int (K, 2)
        ``(row, column)`` of each maximum.
    """
    v = np.asarray(values, float)
    pad = np.pad(v, 1, constant_values=-np.inf)
    if wrap_rows:
        pad[0, 1:-1] = v[-1]
        pad[-1, 1:-1] = v[0]
    ok = v > min_value
    ny, nx = v.shape
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            ok &= v >= pad[1 + di:1 + di + ny, 1 + dj:1 + dj + nx]
    return np.argwhere(ok)


def nelder_mead_batch(fun, x0, steps, ftol: float, max_iter: int):
    """Minimise many functions at once by the downhill simplex (Press et al. 1993, 10.4).

    Each search starts from ``x0[b]`` with a simplex of the given ``steps`` along each axis
    and stops when ``2 |f_hi - f_lo| / (|f_hi| + |f_lo|) < ftol`` (Press's fractional
    tolerance, as 9.3.3).

    Parameters
    ----------
    fun : callable
        ``fun(x (K, D), which (K,)) -> (K,)`` evaluates search ``which[k]`` at ``x[k]``.
    x0 : array_like (B, D)
        The starting points (the units of ``fun``'s arguments: m, or m and rad).
    steps : array_like (D,)
        The initial simplex's size along each axis (same units).
    ftol : float
        The fractional tolerance (``BayesParams.nm_ftol``, 0.05 in the thesis).
    max_iter : int
        Searches taking more iterations are abandoned (``BayesParams.nm_max_iter``, 50).

    Returns
    -------
    x_best : numpy.ndarray (B, D)
    f_best : numpy.ndarray (B,)
    converged : numpy.ndarray of bool (B,)
        False for searches that took more than ``max_iter`` iterations.
    """
    x0 = np.asarray(x0, float)
    b, dim = x0.shape
    simplex = np.repeat(x0[:, None, :], dim + 1, axis=1)
    for k in range(dim):
        simplex[:, k + 1, k] += steps[k]
    allb = np.arange(b)
    fv = fun(simplex.reshape(-1, dim), np.repeat(allb, dim + 1)).reshape(b, dim + 1)
    active = np.ones(b, dtype=bool)
    converged = np.zeros(b, dtype=bool)
    tiny = 1e-10
    for _ in range(max_iter + 1):
        order = np.argsort(fv, axis=1, kind="stable")
        simplex = np.take_along_axis(simplex, order[:, :, None], axis=1)
        fv = np.take_along_axis(fv, order, axis=1)
        lo, hi = fv[:, 0], fv[:, -1]
        done = 2.0 * np.abs(hi - lo) <= ftol * (np.abs(hi) + np.abs(lo)) + tiny
        converged |= active & done
        active &= ~done
        if _ == max_iter or not active.any():
            break
        a = np.flatnonzero(active)
        cen = simplex[a, :-1].mean(axis=1)
        worst = simplex[a, -1]
        xr = 2.0 * cen - worst
        fr = fun(xr, a)
        fbest, fsecond, fworst = fv[a, 0], fv[a, -2], fv[a, -1]
        expand = fr < fbest
        accept_r = (fr >= fbest) & (fr < fsecond)
        contract = fr >= fsecond
        outside = contract & (fr < fworst)
        x2 = np.where(expand[:, None], 3.0 * cen - 2.0 * worst,
                      np.where(outside[:, None], 0.5 * (cen + xr), 0.5 * (cen + worst)))
        need = expand | contract
        f2 = np.full(len(a), np.inf)
        if need.any():
            f2[need] = fun(x2[need], a[need])
        new_x = worst.copy()
        new_f = fv[a, -1].copy()
        e_ok = expand & (f2 < fr)
        take_r = (expand & ~e_ok) | accept_r
        new_x[e_ok], new_f[e_ok] = x2[e_ok], f2[e_ok]
        new_x[take_r], new_f[take_r] = xr[take_r], fr[take_r]
        c_ok = contract & np.where(outside, f2 <= fr, f2 < fworst)
        new_x[c_ok], new_f[c_ok] = x2[c_ok], f2[c_ok]
        simplex[a, -1] = new_x
        fv[a, -1] = new_f
        shrink = contract & ~c_ok
        if shrink.any():
            sa = a[shrink]
            best = simplex[sa, :1]
            simplex[sa, 1:] = best + 0.5 * (simplex[sa, 1:] - best)
            pts = simplex[sa, 1:].reshape(-1, dim)
            fv[sa, 1:] = fun(pts, np.repeat(sa, dim)).reshape(len(sa), dim)
    order = np.argmin(fv, axis=1)
    return simplex[allb, order], fv[allb, order], converged
