"""The statistics every chapter's claims share (issue 23): paired comparisons over runs and
the verdict of several tests.

- :func:`paired_test` -- a paired comparison of two measures over the same runs: means, the
  mean difference and its s.e.m., wins, and Wilcoxon signed-rank p-values (two-sided and
  one-sided either way);
- :func:`paired_greater` -- its one-sided question "is ``x`` greater than ``y``?" as a
  :class:`Paired`, whose ``holds`` is the test at level ``alpha``;
- :func:`combined` -- one verdict from several tests' results.

Runs where either value is undefined (NaN) are left out of a pair; when every difference is
zero the p-values are 1 (no evidence either way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats


def paired_test(a, b) -> dict:
    """Paired comparison over runs of ``a`` against ``b``.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        One value per run, in the same run order (NaN: the run is left out).

    Returns
    -------
    dict
        ``n`` (runs compared), ``mean_a``, ``mean_b``, ``diff`` (mean of ``a - b``),
        ``sem`` (its standard error, ddof 1), ``wins`` and ``losses`` (runs with ``a`` above
        / below ``b``), and the Wilcoxon signed-rank p-values ``p`` (two-sided),
        ``p_greater`` (``a > b``) and ``p_less`` (``a < b``); each 1 when every difference
        is zero.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = len(a)
    d = a - b
    out = {"n": n, "mean_a": float(a.mean()) if n else math.nan,
           "mean_b": float(b.mean()) if n else math.nan,
           "diff": float(d.mean()) if n else math.nan,
           "sem": float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else math.nan,
           "wins": int((d > 0).sum()), "losses": int((d < 0).sum()),
           "p": 1.0, "p_greater": 1.0, "p_less": 1.0}
    if n and np.any(d != 0):
        out["p"] = float(stats.wilcoxon(a, b).pvalue)
        out["p_greater"] = float(stats.wilcoxon(a, b, alternative="greater").pvalue)
        out["p_less"] = float(stats.wilcoxon(a, b, alternative="less").pvalue)
    return out


@dataclass(frozen=True)
class Paired:
    """A one-sided paired comparison over runs: is ``x`` greater than ``y``?"""

    n: int  # runs where both are defined
    mean_x: float
    mean_y: float
    p: float  # Wilcoxon signed-rank, one-sided (x > y); 1 when every difference is 0
    alpha: float = 0.05

    @property
    def holds(self) -> bool:
        return self.n > 0 and self.p < self.alpha and self.mean_x > self.mean_y

    def text(self, fmt: str = ".3f") -> str:
        return (f"{self.mean_x:{fmt}} vs {self.mean_y:{fmt}} (mean of {self.n} runs, "
                f"one-sided Wilcoxon p = {self.p:.3g})")


def paired_greater(x, y, alpha: float = 0.05) -> Paired:
    """One-sided paired Wilcoxon signed-rank test of ``x > y`` over runs (:func:`paired_test`'s
    ``p_greater``; NaN pairs dropped; with no pair left, means and p are NaN)."""
    t = paired_test(x, y)
    if t["n"] == 0:
        return Paired(0, math.nan, math.nan, math.nan, alpha)
    return Paired(t["n"], t["mean_a"], t["mean_b"], t["p_greater"], alpha)


def combined(ok: list[bool], expected: int | None = None) -> str:
    """One verdict from several tests: ``holds`` when all hold, ``partly`` when some do,
    ``fails`` when none does.

    With ``expected`` (the number of tests the claim asks for), no test at all is ``not
    tested`` and fewer than ``expected`` tests, all holding, only ``partly``.
    """
    if expected is not None:
        if not ok:
            return "not tested"
        if all(ok) and len(ok) == expected:
            return "holds"
        return "partly" if any(ok) else "fails"
    if all(ok):
        return "holds"
    return "partly" if any(ok) else "fails"


__all__ = ["paired_test", "Paired", "paired_greater", "combined"]
