"""Reach bounds of chapter 9's sensor models: how far off axis, and how far away, a feature
can still give a reading a probability worth computing (section 9.3's candidate pruning).

Shared by the numpy searches (:mod:`~thesis_lib.mapping.bayes.edges`,
:mod:`~thesis_lib.mapping.bayes.walls`) and the compiled kernels
(:mod:`~thesis_lib.mapping.bayes.search_kernels`), so that both prune with the same tables.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from thesis_lib.mapping.bayes import compiled
from thesis_lib.sonar.model import sharp_edge

_HALF_PI = np.pi / 2

#: m: a beam end farther than this along a line counts as "never meets it" (impl.: no room
#: is that large; the wall searches clip the beam intervals of figure 9.8 to it)
BEAM_END_SPAN = 450.0


@lru_cache(maxsize=16)
def edge_reach_table(model, params):
    """``theta_reach(d)``: beyond this off-axis angle an edge at distance >= d echoes with
    probability below ``p_negligible`` (8.4 model; tabulated every 5 cm)."""
    step = 0.05

    def compute():
        reach = model.max_range + params.reach_margin
        d = np.maximum(np.arange(0.0, reach + step, step), params.near_range)
        th = np.linspace(0.0, _HALF_PI, 4001)
        p, _, _ = sharp_edge(d[:, None], th[None, :], model)
        over = p > params.p_negligible
        last = np.where(over.any(axis=1), th.size - 1 - np.argmax(over[:, ::-1], axis=1), 0)
        # a little slack for the table's angular step
        return np.minimum(th[last] + 2 * (th[1] - th[0]), _HALF_PI)

    key = repr((model, params.reach_margin, params.near_range, params.p_negligible))
    return step, compiled.cached_table("edge-reach", key, compute)


def edge_mu_offset(model, params) -> float:
    """The smallest ``mu - d`` the edge model gives (m), for the range test."""
    lp_min = float(np.log(model.power_floor)) + np.log(model.edge.wavelength /
                                                       (model.max_range + 1.0))
    return model.edge.eta + min(0.0, model.edge.zeta) * lp_min * lp_min


@lru_cache(maxsize=16)
def rough_range_bound(model, params):
    """``(cos_limit, f_lo)``: for a rough wall met at ``|theta_b| <= arccos(cos_limit)``,
    the coefficient ``mu1 - n_sigma s1`` of :func:`_wall_constants` is at least ``f_lo``
    (tabulated, with slack), so the wall is out of reach beyond
    ``d = (top + n_sigma dr0) / f_lo``. ``f_lo = 0`` disables the bound."""
    t_max = 1.3  # rad of theta_r; beyond it (grazing) no bound is used
    t = np.linspace(0.0, t_max, 200_001)
    c = np.cos(t)
    coef = 1.0 / c - params.n_sigma * model.rough.dtheta_r * np.sin(t) / (c * c)
    f_lo = float(coef.min()) - 1e-3
    if f_lo < 0.05:
        return 1.0, 0.0
    return float(np.cos(t_max + model.rough.phi)), f_lo


__all__ = ["BEAM_END_SPAN", "edge_reach_table", "edge_mu_offset", "rough_range_bound"]
