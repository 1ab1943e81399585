"""Where floating-point noise is cut off before it reaches a result.

Two runs of the same computation on different CPUs (OpenBLAS's kernel families, numpy's
SIMD loops, numba's code generation) agree only to rounding: the last one or two digits of
a fitted value can differ. Anything downstream that is discontinuous in those values (a
feature kept or dropped, a map cell marked or not, a verdict) would then differ too. So
the values where such noise enters are rounded, to a number of significant digits far
inside their own uncertainty, before they are written and before anything uses them:

- fitted sensor-model parameters and their 95% limits: :data:`FIT_DIGITS` significant
  digits (relative 5e-7; the narrowest 95% interval of the chapter 8 fits is 0.2% wide);
- every float a JSON file is given: 10 significant digits (``jsonio.WRITTEN_DIGITS``);
  CSV tables: 6 (``experiments/tables.py``); traces: fixed decimals (``trace``).
"""

from __future__ import annotations

import math

FIT_DIGITS = 6  # significant digits of every fitted parameter (see the module docstring)


def significant(x: float, digits: int = FIT_DIGITS) -> float:
    """``x`` rounded to ``digits`` significant digits, in decimal (so the file shows it).

    Decimal rounding through the shortest repr is exact and the same on every machine:

    >>> significant(0.012646661385491599), significant(20.894199312371523)
    (0.0126467, 20.8942)
    >>> significant(-0.0), significant(1e-300, 3)
    (0.0, 1e-300)
    """
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return x + 0.0
    return float(f"{x:.{digits - 1}e}") + 0.0


__all__ = ["FIT_DIGITS", "significant"]
