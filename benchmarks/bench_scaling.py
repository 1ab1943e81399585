"""Benchmark: how the trace reader and the grid mappers scale with the trace (issue 21, 6).

On a long simulated wall-following run in the ``walls`` room (simulated data), cut to its
first N scans for N = 2,500, 5,000 and 10,000 (each prefix keeps the header and the moves
between its scans), it times in a fresh process each of:

- ``read``: :func:`thesis_lib.trace.read_trace` (parse, validate, hold the trace);
- ``elfes``, ``limcho``, ``neural``, ``leerecce``: the whole ``thesis map METHOD PREFIX --out MAP``
  (streamed: one scan at a time as it is read);
- ``localise``: the whole ``thesis localise PREFIX --out TRACE`` (Lee and Recce's EKF,
  streamed too: it keeps of each scan only its line, pose, odometry and true pose).

For each it prints the wall time, the time per 1,000 scans, the increment per 1,000
scans from the previous size (linear scaling: the increments stay level) and the peak
resident memory of the process (``os.wait4``'s ``ru_maxrss``). Nothing is asserted; it ends
with a one-line summary. The run is simulated once (``thesis simulate run --env walls
--start 0 --seed 0``, about a minute for 10,000 steps) unless ``--trace`` names one.

    .venv/bin/python benchmarks/bench_scaling.py [--trace RUN.jsonl] [--sizes 2500,5000,10000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("read", "elfes", "limcho", "neural", "leerecce", "localise")
READ = "import sys; from thesis_lib.trace import read_trace; read_trace(sys.argv[1])"


def run(argv: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (MB) of one command in its own process."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "PYTHONHASHSEED": "0"}
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(argv)} failed")
    return seconds, usage.ru_maxrss / 1024.0  # Linux: kB


def prefix(src: Path, dst: Path, scans: int) -> int:
    """Write the first ``scans`` scans of trace ``src`` (with its header and the records
    between them) to ``dst``; returns the scans written."""
    n = 0
    with open(src, encoding="utf-8") as f, open(dst, "w", encoding="utf-8") as out:
        for line in f:
            if '"record": "scan"' in line:
                if n == scans:
                    break
                n += 1
            out.write(line)
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default=None, help="a long run (default: simulate one)")
    ap.add_argument("--sizes", default="2500,5000,10000", help="scan counts, comma-separated")
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated")
    args = ap.parse_args(argv)
    sizes = sorted(int(v) for v in args.sizes.split(","))
    tasks = [t for t in args.tasks.split(",") if t]
    thesis = [sys.executable, "-m", "thesis_lib"]
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(args.trace) if args.trace else Path(tmp) / "run.jsonl"
        if args.trace is None:
            print(f"simulating {max(sizes)} steps of the walls room (simulated data) ...",
                  flush=True)
            subprocess.run([*thesis, "simulate", "run", "--env", "walls", "--start", "0",
                            "--steps", str(max(sizes)), "--seed", "0", "--out", str(src),
                            "--quiet"], cwd=ROOT, check=True)
        print(f"{'task':7s} {'scans':>6s} {'time s':>8s} {'s/1k':>7s} {'+s/1k':>7s} "
              f"{'peak MB':>8s}")
        for n in sizes:
            part = Path(tmp) / f"prefix-{n}.jsonl"
            got = prefix(src, part, n)
            if got < n:
                print(f"the trace has only {got} scans; stopping at {got}")
            for task in tasks:
                if task == "read":
                    cmd = [sys.executable, "-c", READ, str(part)]
                elif task == "localise":
                    cmd = [*thesis, "localise", str(part), "--out",
                           str(Path(tmp) / "localised.jsonl"), "--quiet"]
                else:
                    cmd = [*thesis, "map", task, str(part), "--out",
                           str(Path(tmp) / f"{task}.json"), "--quiet"]
                t, mb = run(cmd)
                prev = [(k, v) for k, v in rows.items() if k[0] == task]
                inc = "      -"
                if prev:
                    (_, n0), (t0, _) = prev[-1]
                    inc = f"{1e3 * (t - t0) / max(got - n0, 1):7.2f}"
                rows[(task, got)] = (t, mb)
                print(f"{task:7s} {got:6d} {t:8.2f} {1e3 * t / got:7.2f} {inc} {mb:8.0f}",
                      flush=True)
            if got < n:
                break
    big = max(n for _, n in rows)
    parts = [f"{task} {1e3 * rows[(task, big)][0] / big:.2f} s/1k scans "
             f"({rows[(task, big)][1]:.0f} MB)" for task in tasks if (task, big) in rows]
    print(f"summary: at {big} scans: " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
