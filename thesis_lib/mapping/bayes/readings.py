"""The readings a chapter 9 map is built from, and the reading filter of 9.3.5.

:class:`Readings` flattens scans into one reading per row (sensor pose and range) with the
per-reading terms of appendix C (``A_alpha``, ``B_alpha``: they depend on the range only,
:mod:`~thesis_lib.mapping.bayes.meanfield`); :func:`filter_viewpoints` keeps the newest
scan per 20 cm of viewpoint (9.3.5).

Conventions: metres, radians; a reading's range is NaN when no echo came back (the
sensor's censored maximum, 2.53 m; ``docs/decisions.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry
from thesis_lib.mapping.bayes.meanfield import (
    expected_echo_probabilities,
    mean_field_coefficients,
)
from thesis_lib.mapping.bayes.params import DEFAULT_PARAMS, BayesParams
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel


@dataclass
class Readings:
    """Readings flattened from scans, with the per-reading terms of appendix C.

    Parameters
    ----------
    sensor : array_like (N, 3)
        Each reading's sensor pose ``[x, y, beam heading]`` (m, m, rad).
    r : array_like (N,)
        Range (m; NaN = no echo).
    scan : array_like of int (N,)
        Index of the scan each reading came from.
    model : SensorModel
        The chapter 8 sensor model (maximum range, bin size).
    params : BayesParams
        The mapper's constants.

    Notes
    -----
    Derived on construction: ``censored`` (no echo), the bin edges ``lo, hi`` (m), ``top``
    (m: an echo mean must come below it to change ``P(X >= r)`` or ``P(X > r)``), ``A, B``
    (appendix C, :func:`~thesis_lib.mapping.bayes.meanfield.mean_field_coefficients`) with
    ``base`` the mean-field term of a reading that the candidate feature cannot reach, and
    the cosine and sine of each heading.
    """

    sensor: np.ndarray
    r: np.ndarray
    scan: np.ndarray
    model: SensorModel = field(default=THESIS_MODEL, repr=False)
    params: BayesParams = field(default=DEFAULT_PARAMS, repr=False)

    def __post_init__(self):
        self.sensor = np.asarray(self.sensor, dtype=float).reshape(-1, 3)
        self.r = np.asarray(self.r, dtype=float).reshape(-1)
        self.scan = np.asarray(self.scan, dtype=np.int64).reshape(-1)
        m = self.model
        h = m.resolution / 2
        self.censored = ~np.isfinite(self.r) | (self.r >= m.max_range - h)
        rr = np.where(self.censored, m.max_range, self.r)
        self.lo = np.where(rr <= h, -np.inf, rr - h)
        self.hi = np.where(self.censored, np.inf, rr + h)
        # an echo mean must come below `top` to change P(X >= r) or P(X > r)
        self.top = np.where(self.censored, self.lo, self.hi)
        x, y = expected_echo_probabilities(self.r, self.params, m)
        self.A, self.B = mean_field_coefficients(x, y, self.params.lam)
        self.B = np.where(self.censored, 0.0, self.B)
        self.base = np.log(np.maximum(self.A - self.B, self.params.p_min))
        self.cos_heading = np.cos(self.sensor[:, 2])
        self.sin_heading = np.sin(self.sensor[:, 2])

    def __len__(self) -> int:
        return len(self.r)

    def subset(self, keep) -> Readings:
        """The readings ``keep`` (an index or boolean mask) as new :class:`Readings`."""
        keep = np.asarray(keep)
        return Readings(self.sensor[keep], self.r[keep], self.scan[keep], self.model,
                        self.params)


def readings_from_scans(scans, model: SensorModel = THESIS_MODEL,
                        params: BayesParams = DEFAULT_PARAMS) -> Readings:
    """Flatten :class:`~thesis_lib.trace.Scan` objects into :class:`Readings`.

    Each scan sits at its ``best_pose``; the sonar is at the robot centre, so a reading's
    sensor pose is ``(x, y, theta + bearing)``.

    Parameters
    ----------
    scans : sequence of Scan
        The scans (poses in m, rad; bearings in rad; ranges in m, NaN for no echo).
    model : SensorModel
        The chapter 8 sensor model.
    params : BayesParams
        The mapper's constants.

    Returns
    -------
    Readings
        One row per reading, scan by scan.
    """
    sensor, r, idx = [], [], []
    for k, sc in enumerate(scans):
        pose = np.asarray(sc.best_pose, dtype=float)
        ang = np.asarray(sc.angles, dtype=float)
        sensor.append(np.column_stack([np.full(len(ang), pose[0]), np.full(len(ang), pose[1]),
                                       geometry.wrap_angle(pose[2] + ang)]))
        r.append(np.asarray(sc.ranges, dtype=float))
        idx.append(np.full(len(ang), k))
    if not sensor:
        return Readings(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), model, params)
    return Readings(np.vstack(sensor), np.concatenate(r), np.concatenate(idx), model, params)


def filter_viewpoints(positions, radius: float) -> np.ndarray:
    """The reading filter of 9.3.5 on viewpoints: indices of the scans kept.

    Scans are examined newest first; a scan is kept unless a kept scan was taken within
    ``radius`` of it (errata: every return of a scan shares its viewpoint, so the filter
    keeps or drops whole scans).

    Parameters
    ----------
    positions : array_like (K, 2)
        Each scan's viewpoint (m), oldest first.
    radius : float
        The filter radius (m; ``BayesParams.filter_radius``, 0.2 in the thesis).

    Returns
    -------
    numpy.ndarray of int64
        The kept indices in increasing order.
    """
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    kept: list[int] = []
    for k in range(len(pos) - 1, -1, -1):
        if kept:
            d = np.hypot(*(pos[kept] - pos[k]).T)
            if np.any(d < radius):
                continue
        kept.append(k)
    return np.array(sorted(kept), dtype=np.int64)
