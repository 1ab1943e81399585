"""Chapter 9: the Bayesian feature-based sonar mapper, one module per section.

A map is a set of features (specular walls, rough walls, edges; 9.3.1). Its *map score*
(equation 9.4) is the log posterior of the map given every reading (Bayes' theorem,
equation 9.1): the sum of the *reading scores* (equations 9.3, 9.5) plus the log Poisson
prior on the number of features (equation 9.2, lambda = 10). Searching all maps is
intractable, so the *mean-field score* (equation 9.6, appendix C) of a single feature is
searched instead (9.3.3: edges on a 10 cm grid, walls in Hough coordinates), every local
maximum is refined by Nelder-Mead, and the plausible features are combined by
hill-climbing on the map score (9.3.4). The readings are first filtered by viewpoint
(9.3.5); the free-space map of 9.4.1 is drawn from the feature map so that every map can
be scored with Lee and Recce's quality.

=====================  ==================================================================
module                 thesis
=====================  ==================================================================
``params``             every constant of the mapper (:class:`BayesParams`)
``score``              9.2: reading score and map score (equations 9.1-9.5)
``echoes``             9.3.1: each feature's echo for each reading (the chapter 8 models)
``meanfield``          9.3.2: the mean-field score (equation 9.6, appendix C)
``search``             9.3.3: the searches' shared pieces (gain, grid maxima, simplex)
``edges``              9.3.3: the edge search
``walls``              9.3.3: the wall search (Hough lines, best sub-line)
``plausible``          9.3.3: the plausible features the searches found
``combine``            9.3.4: combining features by hill-climbing
``readings``           the readings, and the reading filter of 9.3.5
``freespace``          9.4.1: the free-space map
``mapper``             all of the above: :func:`build`, :func:`build_map`
``localise``           beyond the thesis (9.7.1): localisation inside the search
``bounds``             reach bounds of the models, shared by the numpy and compiled code
``search_kernels``     compiled kernels of ``search``, ``edges``, ``walls``
``map_kernels``        compiled kernels of ``echoes``, ``combine``, ``freespace``
``compiled``           how the kernels run: ahead of time (built by ``make setup``) or JIT
=====================  ==================================================================

Each compiled kernel has a numpy reference beside its caller; ``BayesParams(compiled=False)``
runs the references, and the tests check that the two agree.

Conventions: metres, radians, natural logs; a reading's range is NaN when no echo came
back (the sensor's censored maximum, 2.53 m; ``docs/decisions.md``).
"""

from thesis_lib.mapping.bayes.combine import Combination, combine_features
from thesis_lib.mapping.bayes.echoes import (
    feature_arrays,
    feature_bin_probabilities,
    feature_echoes,
)
from thesis_lib.mapping.bayes.freespace import FREE_RAYS, free_space_grid
from thesis_lib.mapping.bayes.mapper import BayesResult, build, build_map
from thesis_lib.mapping.bayes.meanfield import (
    expected_echo_probabilities,
    mean_field_coefficients,
    mean_field_edge_scores,
    mean_field_score,
    mean_field_term,
    mean_field_wall_scores,
)
from thesis_lib.mapping.bayes.params import DEFAULT_PARAMS, BayesParams
from thesis_lib.mapping.bayes.plausible import (
    FEATURE_DIGITS,
    canonical_ends,
    canonical_point,
    plausible_features,
)
from thesis_lib.mapping.bayes.readings import Readings, filter_viewpoints, readings_from_scans
from thesis_lib.mapping.bayes.score import log_poisson, map_score, reading_score, reading_scores

__all__ = [
    "DEFAULT_PARAMS", "FEATURE_DIGITS", "FREE_RAYS", "BayesParams", "BayesResult",
    "Combination", "Readings", "build", "build_map", "canonical_ends", "canonical_point",
    "combine_features", "expected_echo_probabilities", "feature_arrays",
    "feature_bin_probabilities", "feature_echoes", "filter_viewpoints", "free_space_grid",
    "log_poisson", "map_score", "mean_field_coefficients", "mean_field_edge_scores",
    "mean_field_score", "mean_field_term", "mean_field_wall_scores", "plausible_features",
    "reading_score", "reading_scores", "readings_from_scans",
]
