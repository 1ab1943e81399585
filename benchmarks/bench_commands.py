"""Benchmark: whole commands as a user runs them (issue 21, item 5).

Each figure is the wall time of one whole ``thesis`` command in its own process
(interpreter start, imports, reading, mapping, writing), and its peak memory (the child's
``ru_maxrss`` from ``os.wait4``, i.e. ``resource.getrusage`` of that child):

- ``thesis --help`` and ``thesis --version``;
- ``thesis map METHOD data/derived/localised/walls/run-00.jsonl --scans 40`` for each
  method, with the CLI's default sensor model (``data/derived/sensor_model.json`` when
  it exists), as a user types it;
- the floor numba sets under any command that calls a compiled kernel: a fresh
  interpreter that imports numba, and one that also calls a trivial ``njit(cache=True)``
  function from its cache (numba's import plus its target context's start-up), so the
  whole-command figure of ``map bayes`` can be read against what no mapper change can remove.

Every command is run once first (the warm-up: page cache, numba cache; reported on its
own), then ``--repeat`` more times (default 5): median, min and max. Targets are printed
beside the figures (issue 21: ``--help`` / ``--version`` at most 0.25 s, a warm 40-scan
``map bayes`` at most 0.5 s); nothing is asserted. Ends with a one-line summary.

    .venv/bin/python benchmarks/bench_commands.py [--repeat N] [--methods bayes,elfes]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TRACE = "data/derived/localised/walls/run-00.jsonl"
METHODS = ("bayes", "leerecce", "neural", "limcho", "elfes")
TARGETS = {"--help": 0.25, "--version": 0.25, "map bayes": 0.5}  # s, issue 21


def thesis() -> list[str]:
    """The ``thesis`` entry point next to this interpreter (as installed), else ``-m``."""
    exe = Path(sys.executable).parent / "thesis"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "thesis_lib"]


def run(argv: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (MB) of one command in its own process."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "PYTHONHASHSEED": "0"}
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed with exit code {proc.returncode}")
    return seconds, usage.ru_maxrss / 1024.0  # Linux: kB


def measure(name: str, argv: list[str], repeat: int) -> dict:
    first, first_mb = run(argv)
    times, mbs = [], []
    for _ in range(repeat):
        t, mb = run(argv)
        times.append(t)
        mbs.append(mb)
    row = {"name": name, "first": first, "first_mb": first_mb,
           "median": statistics.median(times), "min": min(times), "max": max(times),
           "mb": max(mbs)}
    target = TARGETS.get(name)
    goal = f"target <= {target:.2f} s" if target is not None else "no target"
    print(f"{name:16s} warm-up {first:6.3f} s {first_mb:6.0f} MB | median {row['median']:6.3f}"
          f"  min {row['min']:6.3f}  max {row['max']:6.3f} s  peak {row['mb']:5.0f} MB"
          f"  ({goal})", flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed calls after the warm-up")
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    ap.add_argument("--trace", default=TRACE)
    ap.add_argument("--scans", type=int, default=40)
    args = ap.parse_args(argv)
    cmd = thesis()
    print(f"whole commands, {args.repeat} calls after a warm-up each; "
          f"{' '.join(cmd)}; map: {args.trace} --scans {args.scans}, default model")
    rows = [measure("--help", [*cmd, "--help"], args.repeat),
            measure("--version", [*cmd, "--version"], args.repeat)]
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "floor_kernel.py").write_text(
            "import numba\n\n\n@numba.njit(cache=True)\ndef one(x):\n    return x + 1\n",
            encoding="utf-8")
        py = [sys.executable, "-c"]
        rows.append(measure("import numba", [*py, "import numba"], args.repeat))
        rows.append(measure("numba cached call",
                            [*py, f"import sys; sys.path.insert(0, {tmp!r}); "
                                  "import floor_kernel; floor_kernel.one(1)"], args.repeat))
    with tempfile.TemporaryDirectory() as tmp:
        for m in [m for m in args.methods.split(",") if m]:
            out = str(Path(tmp) / f"{m}.json")
            rows.append(measure(f"map {m}", [*cmd, "map", m, args.trace, "--scans",
                                             str(args.scans), "--out", out, "--quiet"],
                                args.repeat))
    parts = [f"{r['name']} {r['median']:.2f} s" for r in rows]
    print("summary: whole-command medians: " + "; ".join(parts)
          + f"; peak {max(r['mb'] for r in rows):.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
