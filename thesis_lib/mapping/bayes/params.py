"""Every constant of the chapter 9 mapper, with the thesis's values (one frozen dataclass).

``params.yaml`` overrides them for the pipeline; each field's comment gives the section that
states it, or ``impl.`` for a choice of this implementation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BayesParams:
    """Every constant of the chapter 9 mapper, with the thesis's values."""

    lam: float = 10.0  # Poisson mean of the number of features, lambda (9.2.1, eq. 9.2)
    feature_log_prior: float = 0.0  # log P_f(f) of each feature (eq. 9.2): 0 = the thesis's
    #   flat reference prior; negative values charge each feature (a sensitivity run, 9.3.4)
    p_min: float = 1e-4  # probability floor limit (9.2.1)
    p_expect: float = 0.4  # echo probability of an "average" feature (appendix C; errata)
    edge_grid: float = 0.1  # m, exhaustive edge search spacing (9.3.3)
    r_h_step: float = 0.1  # m, Hough r_h spacing of the wall search (9.3.3)
    theta_h_step: float = float(np.radians(30.0))  # rad, Hough theta_h spacing (9.3.3)
    nm_ftol: float = 0.05  # Nelder-Mead fractional tolerance (9.3.3)
    nm_max_iter: int = 50  # Nelder-Mead searches taking longer are abandoned (9.3.3)
    nm_edge_step: float = 0.05  # m, initial simplex size: half the edge grid (impl.)
    nm_r_step: float = 0.05  # m, initial simplex size in r_h (impl.)
    nm_theta_step: float = float(np.radians(15.0))  # rad, initial simplex in theta_h (impl.)
    filter_radius: float = 0.2  # m, reading filter: one viewpoint per 20 cm (9.3.5)
    robot_width: float = 0.25  # m, "dangerous" within one ARNE width (9.4.1, 4.5.4)
    free_grid: float = 0.1  # m, the free-space map's cells (9.4.1)
    beam_half_width: float = 0.2618  # rad, sonar beam swept free in 9.4.1 (15 deg, 4.5.1)
    # -- implementation: which (reading, feature) pairs can matter --------------------------
    p_negligible: float = 1e-4  # echo probabilities below this leave a reading unchanged
    n_sigma: float = 6.0  # an echo mean more than this many s.d. past a bin cannot reach it
    reach_margin: float = 0.1  # m: no echo from a feature farther than max range + this
    near_range: float = 0.1  # m: edges closer than this are never pruned by angle
    min_gain: float = 0.0  # a refined feature is plausible only above this gain
    grid_min_gain: float = 0.0  # grid local maxima with no gain start no search (impl.)
    nm_max_move: float = 0.3  # m: a search that wanders farther than this is abandoned
    same_feature: float = 0.02  # m: refined features this close are one candidate
    same_angle: float = float(np.radians(2.0))  # rad: ... and walls this parallel
    # -- implementation: how it runs (the maps do not depend on it) -------------------------
    compiled: bool = True  # numba kernels; False: the numpy reference beside each caller
    #   (the equivalence tests and benchmarks; the same maps to within rounding)


DEFAULT_PARAMS = BayesParams()
