"""The ARNE link's units (``docs/arne-link.md``) and the project's metres and radians.

The protocol carries whole millimetres, hundredths of a degree and whole centimetres
(253 = no echo). The simulated robot and the link client both convert through these
functions, so a simulated run and a captured one give the very same floats.
"""

from __future__ import annotations

import math

NO_ECHO_CM = 253  # the sonar's maximum range, 253 cm (4.5.1): no echo came back


def m_to_mm(d: float) -> int:
    """Metres to the protocol's whole millimetres."""
    return int(round(float(d) * 1000.0))


def mm_to_m(mm: int) -> float:
    """The protocol's millimetres to metres."""
    return int(mm) / 1000.0


def rad_to_cdeg(a: float) -> int:
    """Radians to the protocol's hundredths of a degree."""
    return int(round(math.degrees(float(a)) * 100.0))


def cdeg_to_rad(c: int) -> float:
    """The protocol's hundredths of a degree to radians."""
    return math.radians(int(c) / 100.0)


def range_to_cm(r: float, max_cm: int = NO_ECHO_CM) -> int:
    """A range in metres (NaN: no echo) to the protocol's centimetres (253: no echo)."""
    if not math.isfinite(r):
        return max_cm
    return min(max_cm, max(0, int(round(r * 100.0))))


def cm_to_range(cm: int, max_cm: int = NO_ECHO_CM) -> float:
    """The protocol's centimetres to metres; 253 (the maximum) is no echo, NaN."""
    return math.nan if int(cm) >= max_cm else int(cm) / 100.0


