"""Shared fixtures: small rooms and traces on disk, and the ``thesis`` command line."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from thesis_lib import trace

# A 2 m x 2 m room whose walls lie inside grid cells (not on their boundaries), one can.
SQUARE_ROOM = {
    "format": "thesis-environment", "version": 1, "name": "square",
    "description": "a test room (tests/conftest.py)",
    "features": [
        {"id": "south", "kind": "wall", "surface": "rough", "a": [0.05, 0.05], "b": [2.05, 0.05]},
        {"id": "east", "kind": "wall", "surface": "specular", "a": [2.05, 0.05],
         "b": [2.05, 2.05]},
        {"id": "north", "kind": "wall", "surface": "specular", "a": [2.05, 2.05],
         "b": [0.05, 2.05]},
        {"id": "west", "kind": "wall", "surface": "rough", "a": [0.05, 2.05], "b": [0.05, 0.05]},
        {"id": "can", "kind": "cylinder", "center": [1.45, 1.45], "radius": 0.03},
    ],
    "starts": [[0.6, 0.6, 0.0], [1.0, 1.6, 1.5708]],
}


def square_room() -> dict:
    """A fresh copy of :data:`SQUARE_ROOM` to modify."""
    return copy.deepcopy(SQUARE_ROOM)


@pytest.fixture
def tmp_env_file(tmp_path):
    """``write(obj=None, *, text=None, name="room.json") -> Path``: an environment file.

    ``obj`` defaults to the square test room; ``text`` writes raw text instead.
    """

    def write(obj: dict | None = None, *, text: str | None = None,
              name: str = "room.json") -> Path:
        path = tmp_path / name
        if text is None:
            text = json.dumps(square_room() if obj is None else obj, indent=1)
        path.write_text(text, encoding="utf-8")
        return path

    return write


def sample_records(n_scans: int = 3, *, end: bool = True) -> list[dict]:
    """The records of a small simulated trace: header, scans with moves between, end."""
    recs = [trace.make_header("simulated", environment="square", seed=7)]
    x = 0.6
    for k in range(n_scans):
        pose = [x, 0.6, 0.0]
        recs.append(trace.scan_record(k, 2.0 * k, pose, [0.0, 1.5708, 3.1416, -1.5708],
                                      [1.45, 1.45, 0.55 + 0.3 * k, float("nan")],
                                      true_pose=pose))
        recs.append(trace.move_record(k, 2.0 * k + 1.0, "forward", 0.3, 0.297,
                                      [x + 0.297, 0.6, 0.0]))
        x += 0.297
    if end:
        recs.append({"record": "end", "steps": n_scans, "reason": "completed"})
    return recs


def trace_text(records: list[dict]) -> str:
    """JSON Lines text of ``records``, as :class:`thesis_lib.trace.TraceWriter` writes it."""
    return "".join(json.dumps(r, allow_nan=False) + "\n" for r in records)


@pytest.fixture
def tmp_trace_file(tmp_path):
    """``write(records=None, *, text=None, name="run.jsonl") -> Path``: a trace file.

    ``records`` defaults to :func:`sample_records`; ``text`` writes raw text instead.
    """

    def write(records: list[dict] | None = None, *, text: str | None = None,
              name: str = "run.jsonl") -> Path:
        path = tmp_path / name
        if text is None:
            text = trace_text(sample_records() if records is None else records)
        path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
        return path

    return write


@pytest.fixture
def run_cli(capsys):
    """``run(argv) -> (code, stdout, stderr)``: ``thesis_lib.cli.main`` in-process."""
    from thesis_lib.cli import main

    def run(argv) -> tuple[int, str, str]:
        capsys.readouterr()
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse: --help, usage errors
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture(scope="session")
def thesis_exe() -> Path:
    """The installed console script ``.venv/bin/thesis``, for subprocess tests."""
    exe = Path(sys.executable).parent / "thesis"
    assert exe.exists(), f"console script missing: {exe} (is the package installed?)"
    return exe


def subprocess_env() -> dict:
    """The environment of the Makefile (fixed timestamps, hash seed, Agg backend)."""
    env = dict(os.environ)
    env.update(SOURCE_DATE_EPOCH="0", PYTHONHASHSEED="0", MPLBACKEND="Agg",
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    env.pop("THESIS_DEBUG", None)
    return env


def run_exe(exe: Path, *args, cwd=None) -> subprocess.CompletedProcess:
    """Run ``thesis ARGS`` in a fresh process; returns the completed process (text)."""
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          env=subprocess_env(), cwd=cwd, timeout=120, check=False)


@pytest.fixture(scope="session")
def tiny_calibrations(tmp_path_factory):
    """Tiny calibration sessions (2 scans per position, seed 8): ``{"model": dir,
    "physical": dir, "physical_r15": dir}`` -- the model world's, and the physical world's with
    the 19.2 mm and a 15 mm transducer (issue 18)."""
    from dataclasses import replace

    import numpy as np

    from thesis_lib.sonar import physics
    from thesis_lib.sonar.calibration import CalibrationDesign, simulate_calibration

    root = tmp_path_factory.mktemp("calibrations")
    design = CalibrationDesign(scans=2)
    out = {"model": root / "model", "physical": root / "physical",
           "physical_r15": root / "physical_r15"}
    simulate_calibration(out["model"], np.random.default_rng(8), seed=8, design=design)
    for key, radius in (("physical", physics.PHYSICAL.radius), ("physical_r15", 0.015)):
        physics.simulate_calibration(out[key], np.random.default_rng(8), seed=8, design=design,
                                     params=replace(physics.PHYSICAL, radius=radius))
    return out


def numpy_reference(readings):
    """The same readings with the chapter 9 mapper's numpy reference in place of its
    compiled kernels (``BayesParams(compiled=False)``), for the equivalence tests."""
    params = dataclasses.replace(readings.params, compiled=False)
    return dataclasses.replace(readings, params=params)
