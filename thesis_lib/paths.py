"""Every path of the project, anchored at the repository root.

No notebook, stage or module builds a path by hand: they import these.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
RAW = DATA / "raw"
DERIVED = DATA / "derived"
ENVIRONMENTS = RAW / "environments"
CALIBRATION = RAW / "calibration"
RUNS = RAW / "runs"
REAL = RAW / "real"
LOCALISED = DERIVED / "localised"
SENSOR_MODEL = DERIVED / "sensor_model.json"
REPORTS = ROOT / "reports"
FIGURES = REPORTS / "figures"
METRICS = REPORTS / "metrics"
NOTEBOOKS = ROOT / "notebooks"
PARAMS = ROOT / "params.yaml"
EXTERNAL = DATA / "external"  # other robots' recordings, copied unchanged (data/external/README.md)
IMPERIAL_NXT = EXTERNAL / "imperial-nxt"


def environment_path(name: str) -> Path:
    """Path of the bundled environment file ``NAME`` (``data/raw/environments/NAME.json``)."""
    return ENVIRONMENTS / f"{name}.json"


def relative(path: Path | str) -> str:
    """``path`` relative to the repository root when it lies inside it (for messages, files)."""
    p = Path(path).resolve()
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)
