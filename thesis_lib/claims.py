"""Claims as data (the reproduction report): each chapter notebook writes
``reports/metrics/chN.json`` from its computed results, never by hand.

A claim records the thesis's statement and value (with section and figure), our value,
the statistic or test behind it, and whether it holds.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from thesis_lib import paths
from thesis_lib.jsonio import write_json

VERDICTS = ("holds", "fails", "partly", "not tested")


@dataclass(frozen=True)
class Claim:
    """One of the thesis's claims checked against our numbers."""

    id: str  # e.g. "ch9.early-quality"
    statement: str  # the thesis's claim, in a sentence
    section: str  # e.g. "9.5.2, figure 9.13"
    thesis_value: str  # what the thesis reports ("all 6 reached, 14.7 +- 7.0 steps")
    our_value: str  # what our run gives
    statistic: str  # the test or statistic behind the verdict
    verdict: str  # one of VERDICTS
    simulated: bool = True  # our value comes from simulated data
    notes: str = ""
    headline: bool = False  # shown in the project README's results section

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


def verdict(ok: bool | None) -> str:
    """``holds`` / ``fails`` from a boolean test result (``None``: not tested)."""
    return "not tested" if ok is None else ("holds" if ok else "fails")


def write_claims(chapter: str, claims: list[Claim], *, path: str | Path | None = None,
                 extra: dict | None = None) -> Path:
    """Write ``reports/metrics/{chapter}.json`` (e.g. ``chapter="ch8"``)."""
    out = Path(path) if path is not None else paths.METRICS / f"{chapter}.json"
    ids = [c.id for c in claims]
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate claim ids in {chapter}")
    obj = {"chapter": chapter, "claims": [asdict(c) for c in claims]}
    if extra:
        obj["metrics"] = extra
    write_json(out, obj)
    return out
