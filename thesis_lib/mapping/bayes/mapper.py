"""The chapter 9 mapper end to end: filter, search, combine, draw the free space.

:func:`build` filters the scans by viewpoint (9.3.5), finds the plausible features by the
mean-field searches (9.3.3), combines them by hill-climbing on the map score (9.3.4) and
draws the free-space grid from the chosen features (9.4.1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib.mapping.bayes.combine import Combination, combine_features
from thesis_lib.mapping.bayes.freespace import free_space_grid
from thesis_lib.mapping.bayes.params import DEFAULT_PARAMS, BayesParams
from thesis_lib.mapping.bayes.plausible import plausible_features
from thesis_lib.mapping.bayes.readings import Readings, filter_viewpoints, readings_from_scans
from thesis_lib.mapping.mapfile import SonarMap
from thesis_lib.sonar.model import THESIS_MODEL, SensorModel


@dataclass
class BayesResult:
    """Everything the mapper found, for notebooks: the map and the steps leading to it."""

    sonar_map: SonarMap
    readings: Readings  # the filtered readings the map was built from
    kept_scans: np.ndarray
    candidates: list[dict]  # plausible features (9.3.3), with their mean-field scores
    combination: Combination
    timings: dict = field(default_factory=dict)


def build(scans, *, model: SensorModel | None = None,
          params: BayesParams | None = None) -> BayesResult:
    """The chapter 9 mapper on a list of scans, with its workings.

    Scans sit at their ``best_pose``; the readings are filtered by viewpoint (9.3.5), the
    plausible features found by the mean-field searches (9.3.3), combined by hill-climbing
    on the map score (9.3.4, equation 9.4) and the free-space grid drawn from them (9.4.1).

    Parameters
    ----------
    scans : sequence of Scan
        :class:`~thesis_lib.trace.Scan` objects (poses in m, rad; ranges in m).
    model : SensorModel, optional
        The chapter 8 sensor model (default the thesis's).
    params : BayesParams, optional
        The mapper's constants (default the thesis's).

    Returns
    -------
    BayesResult
        The map and the steps leading to it.
    """
    import time

    model = model or THESIS_MODEL
    params = params or DEFAULT_PARAMS
    timings: dict = {}
    t0 = time.perf_counter()
    positions = np.array([np.asarray(s.best_pose, float)[:2] for s in scans]).reshape(-1, 2)
    kept = filter_viewpoints(positions, params.filter_radius)
    readings = readings_from_scans([scans[k] for k in kept], model, params)
    timings["readings"] = time.perf_counter() - t0
    cands = plausible_features(readings, timings) if len(readings) else []
    t1 = time.perf_counter()
    clean = [{k: v for k, v in f.items() if k != "score"} for f in cands]
    comb = combine_features(readings, clean)
    t2 = time.perf_counter()
    timings["combine"] = t2 - t1
    features = [clean[k] for k in comb.chosen]
    grid = free_space_grid(readings, features, positions, ge=comb.ge[:, comb.chosen],
                           gt=comb.gt[:, comb.chosen])
    timings["grid"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    smap = SonarMap("bayes", len(scans), features, grid,
                    {"bayes": {"map_score": round(comb.scores[-1], 6),
                               "scans_kept": int(len(kept)), "candidates": len(cands)}})
    return BayesResult(smap, readings, kept, cands, comb, timings)


def build_map(scans, *, model: SensorModel | None = None,
              params: BayesParams | None = None) -> SonarMap:
    """The chapter 9 map of a list of scans (``thesis map bayes``): :func:`build`'s map.

    Parameters
    ----------
    scans : sequence of Scan
        :class:`~thesis_lib.trace.Scan` objects (poses in m, rad; ranges in m).
    model : SensorModel, optional
        The chapter 8 sensor model (default the thesis's).
    params : BayesParams, optional
        The mapper's constants (default the thesis's).

    Returns
    -------
    SonarMap
        The features (m) and the free-space grid.
    """
    return build(scans, model=model, params=params).sonar_map
