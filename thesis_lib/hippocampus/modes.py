"""The behavioural modes of section 6.3 and figure 6.4.

ARNE is always in one of three modes: *orientation* (just placed in a room: is it new or
known?), *exploration* (a new room: store a place unit at every position) and *recall*
(a known room: go to a recalled goal). Two running averages decide the transitions:

- *map quality*: the running average of the fraction of sonar readings ascribed to
  existing features (4.5.3);
- *recall quality*: the running average of the number of place units firing;

both with ``a_t = 0.7 a_(t-1) + 0.3 x_t`` (6.3), starting from 0.
"""

from __future__ import annotations

from dataclasses import dataclass

ORIENTATION, EXPLORATION, RECALL = "orientation", "exploration", "recall"
MODES = (ORIENTATION, EXPLORATION, RECALL)


@dataclass(frozen=True)
class ModeParams:
    """Thresholds of the mode transitions (6.3, figure 6.4; errata chapter 6)."""

    keep: float = 0.7  # running average a_t = 0.7 a_(t-1) + 0.3 x_t (6.3)
    min_lines: int = 2  # line features needed to leave orientation mode (6.3)
    explore_map_quality: float = 0.4  # orientation -> exploration: map quality >= 0.4
    explore_recall_quality: float = 1.0  # ... and recall quality <= 1.0
    recall_map_quality: float = 0.2  # orientation -> recall: map quality >= 0.2
    recall_recall_quality: float = 1.0  # ... and recall quality >= 1.0
    explored_recall_quality: float = 3.0  # exploration -> recall: recall quality > 3.0
    min_counted_steps: int = 5  # orientation is left only after firing was counted this
    # many steps (with >= 2 lines): our choice, so the recall-quality average can rise and
    # the per-angle averages settle (issue 17: 3 steps left a corner's 90 degree twin or a
    # still-rising average at the correct angle; docs/decisions.md, chapter 6)


class RunningAverage:
    """``a_t = keep * a_(t-1) + (1 - keep) * x_t`` from ``a = 0`` (6.3).

    Parameters
    ----------
    keep : float
        Weight of the previous average, in [0, 1] (:attr:`ModeParams.keep`).
    """

    def __init__(self, keep: float):
        self.keep = keep
        self.value = 0.0

    def update(self, x: float) -> float:
        """Add one observation ``x``; the new average.

        Parameters
        ----------
        x : float

        Returns
        -------
        float
        """
        self.value = self.keep * self.value + (1.0 - self.keep) * float(x)
        return self.value


def next_mode(mode: str, map_quality: float, recall_quality: float, lines: int,
              params: ModeParams = ModeParams()) -> str:
    """The mode after this time step (figure 6.4).

    From orientation: to exploration if map quality >= 0.4, at least 2 lines and recall
    quality <= 1.0; else to recall if map quality >= 0.2, at least 2 lines and recall
    quality >= 1.0 (at exactly 1.0 with map quality >= 0.4 both hold: the thesis lists
    exploration first, and so do we). From exploration: to recall when recall quality
    exceeds 3.0. Recall mode is kept.

    Parameters
    ----------
    mode : str
        ``orientation``, ``exploration`` or ``recall``.
    map_quality : float
        The running average of the fraction of readings ascribed to features.
    recall_quality : float
        The running average of the number of place units firing.
    lines : int
        Line features in the map.
    params : ModeParams
        The thresholds.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If ``mode`` is unknown.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}")
    if mode == ORIENTATION and lines >= params.min_lines:
        if (map_quality >= params.explore_map_quality
                and recall_quality <= params.explore_recall_quality):
            return EXPLORATION
        if (map_quality >= params.recall_map_quality
                and recall_quality >= params.recall_recall_quality):
            return RECALL
    if mode == EXPLORATION and recall_quality > params.explored_recall_quality:
        return RECALL
    return mode
