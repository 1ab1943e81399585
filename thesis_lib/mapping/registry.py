"""The one dispatch to the mapping methods (issue 23).

Every method of :data:`thesis_lib.mapping.METHODS` is built here, for the command line
(``thesis map``), the experiments and the real data alike:

- :func:`build_map` -- a method's map of a list of scans, each at its ``best_pose`` (its
  module's ``build_map``);
- :func:`incremental` -- a mapper fed scan by scan (``add_scan(pose, angles, ranges)``,
  ``to_map()``) whose map after the first n scans of a run is ``build_map(scans[:n])``;
  ``None`` for chapter 9's method, which is rebuilt from the scans.

=========  ============================  ======================================
method     module                        thesis
=========  ============================  ======================================
bayes      :mod:`~.bayes`                chapter 9, the Bayesian feature mapper
leerecce   :mod:`~.leerecce`             4.5, Lee and Recce's map-maker
neural     :mod:`~.neural`               7.3, the integrate-and-fire grid
limcho     :mod:`~.certainty`            7.4, Lim and Cho's certainty grid
elfes      :mod:`~.certainty`            7.4, the Elfes / Moravec certainty grid
=========  ============================  ======================================
"""

from __future__ import annotations

import importlib

from thesis_lib.mapping import METHODS

#: the module of :mod:`thesis_lib.mapping` that builds each method
MODULES = {"bayes": "bayes", "leerecce": "leerecce", "neural": "neural",
           "limcho": "certainty", "elfes": "certainty"}
#: the methods whose module builds more than one method (``method=`` selects it)
_SHARED = {"limcho", "elfes"}


def module(method: str):
    """The module of :mod:`thesis_lib.mapping` that builds ``method`` (imported).

    Parameters
    ----------
    method : str
        One of :data:`thesis_lib.mapping.METHODS`.

    Returns
    -------
    module

    Raises
    ------
    ValueError
        If ``method`` is unknown.
    """
    if method not in METHODS:
        raise ValueError(f"unknown mapping method {method!r} (have {', '.join(METHODS)})")
    return importlib.import_module(f"thesis_lib.mapping.{MODULES[method]}")


def build_map(method: str, scans: list, model=None, params=None):
    """``method``'s :class:`~thesis_lib.mapping.mapfile.SonarMap` of ``scans``.

    Parameters
    ----------
    method : str
        One of :data:`thesis_lib.mapping.METHODS`.
    scans : list of thesis_lib.trace.Scan
        Placed at their ``best_pose`` (m, rad): ``pose`` where localised, else odometry.
    model : SensorModel, optional
        The chapter 8 sensor model; only ``bayes`` uses it (None: its default).
    params : optional
        The method's parameter dataclass (None: the method's defaults).

    Returns
    -------
    SonarMap

    Raises
    ------
    ValueError
        If ``method`` is unknown.
    """
    mod = module(method)
    kwargs = {"model": model}
    if params is not None:
        kwargs["params"] = params
    if method in _SHARED:
        kwargs["method"] = method
    return mod.build_map(scans, **kwargs)


def incremental(method: str, poses=None, params=None):
    """A mapper of ``method`` fed one scan at a time, or ``None`` for ``bayes``.

    Parameters
    ----------
    method : str
        One of :data:`thesis_lib.mapping.METHODS`.
    poses : array_like, shape (N, 3), optional
        Every pose (m, rad) the run will visit: the certainty grids lay their grid round
        them from the start (required for ``limcho`` and ``elfes``).
    params : optional
        The method's parameter dataclass (None: the method's defaults).

    Returns
    -------
    object or None
        With ``add_scan(pose, angles, ranges)`` and ``to_map() -> SonarMap``; its map after
        the first n scans of a run is :func:`build_map` of those scans.

    Raises
    ------
    ValueError
        If ``method`` is unknown, or ``limcho`` or ``elfes`` is given no ``poses``.
    """
    mod = module(method)
    if method == "bayes":
        return None
    if method in _SHARED:
        if poses is None:
            raise ValueError(f"{method} needs the run's poses to lay out its grid")
        return mod.CertaintyMapper(method, poses, params)
    if method == "neural":
        return mod.NeuralMapper(params)
    return mod.LeeRecceMapper(params)


__all__ = ["MODULES", "module", "build_map", "incremental"]
