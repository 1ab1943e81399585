"""Tidy CSV tables for the experiments, written so the same rows give the same bytes."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def format_value(v) -> str:
    """A cell: 6 significant digits for floats, lower-case booleans, empty for undefined."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else f"{float(v):.6g}"
    return str(v)


def write_csv(path: Path, rows: list[dict], columns) -> None:
    """A tidy CSV with fixed number formatting (6 significant digits; empty = undefined)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([format_value(r[c]) for c in columns])
