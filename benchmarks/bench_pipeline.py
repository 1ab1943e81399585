"""Benchmark: the whole pipeline, stage by stage, from a fresh clone (issue 21, items 4-5).

Clones the repository's committed state (``HEAD``; uncommitted changes are not in it) into a
temporary folder and runs ``dvc repro --force`` there, as ``make repro`` does after its
set-up, timing every stage from dvc's ``Running stage`` lines. The clone uses this
environment's interpreter and packages (the set-up, ``make setup``, is timed apart: it
installs the lock and compiles the kernels) with the clone's own ``thesis_lib`` first on
``PYTHONPATH``, and the ahead-of-time kernel module of this checkout copied in when it is
current (what ``make setup`` would have built there). Prints each stage's wall time, the
total against the issue's target (a fresh-clone ``make repro`` in at most 6 minutes on 2
cores; nothing is asserted), the peak resident memory of any stage's process, and whether
the clone's outputs came back byte for byte (``git status`` shows nothing but ``dvc.lock``,
whose outputs' hashes are the committed ones; the code dependencies whose hashes changed
are named: the lock to commit after an edit that changes no output). Ends with a one-line
summary.

    .venv/bin/python benchmarks/bench_pipeline.py [STAGE ...] [--keep DIR]

With stage names, only those run (``dvc repro --force --single-item``, in the order given),
for timing one part of the pipeline.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = 6 * 60.0  # s: issue 21, a fresh-clone make repro on 2 cores
KERNELS = Path("thesis_lib/mapping/bayes/__pycache__")
STAGE_LINE = re.compile(r"^Running stage '([^']+)'")
PINNED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
          "PYTHONHASHSEED": "0", "SOURCE_DATE_EPOCH": "0", "MPLBACKEND": "Agg",
          "PYDEVD_DISABLE_FILE_VALIDATION": "1"}  # the Makefile's


def clone(dest: Path) -> None:
    """The committed state of this checkout in ``dest``, with the kernel module copied in
    when it matches the sources."""
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(dest)], check=True)
    stamp = ROOT / KERNELS / "thesis_bayes_kernels.json"
    if stamp.exists():
        from thesis_lib.mapping.bayes import compiled

        if json.loads(stamp.read_text()).get("built_from") == compiled.stamp():
            (dest / KERNELS).mkdir(parents=True, exist_ok=True)
            for f in (ROOT / KERNELS).glob("thesis_bayes_*"):
                if f.is_file():
                    shutil.copy2(f, dest / KERNELS / f.name)


def run_stages(where: Path, stages: list[str]) -> tuple[list[tuple[str, float]], float]:
    """``dvc repro --force`` in ``where`` (or each of ``stages`` alone): each stage's wall
    seconds, in the order run, and the total."""
    env = {**os.environ, **PINNED, "PYTHONPATH": str(where),
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    dvc = [str(Path(sys.executable).parent / "dvc")]
    runs = [dvc + ["repro", "--force"]] if not stages else [
        dvc + ["repro", "--force", "--single-item", s] for s in stages]
    times: list[tuple[str, float]] = []
    t_start = time.perf_counter()
    for argv in runs:
        current, t0 = None, time.perf_counter()
        proc = subprocess.Popen(argv, cwd=where, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        for line in proc.stdout:
            m = STAGE_LINE.match(line)
            if m:
                now = time.perf_counter()
                if current is not None:
                    times.append((current, now - t0))
                current, t0 = m.group(1), now
                print(f"  {time.strftime('%H:%M:%S')} {current}", flush=True)
        if proc.wait() != 0:
            raise SystemExit(f"{' '.join(argv)} failed (exit {proc.returncode}) in {where}")
        if current is not None:
            times.append((current, time.perf_counter() - t0))
    return times, time.perf_counter() - t_start


def _lock_hashes(text: str, kind: str) -> dict:
    """``(stage, path) -> md5`` of a dvc.lock's ``deps`` or ``outs``."""
    import yaml

    stages = (yaml.safe_load(text) or {}).get("stages", {})
    return {(name, e["path"]): e.get("md5") for name, st in stages.items()
            for e in st.get(kind, [])}


def clean(where: Path) -> tuple[bool, list[str], str]:
    """Whether the clone's outputs are the committed ones: ``git status`` shows nothing
    but ``dvc.lock``, whose outputs' hashes are the committed ones (its code dependencies'
    hashes may differ: an edit since the lock was written that leaves every output as it
    was); the dependencies whose hashes differ; and ``dvc status``'s verdict."""
    git = subprocess.run(["git", "status", "--porcelain"], cwd=where, capture_output=True,
                         text=True, check=True).stdout.splitlines()
    others = [line for line in git if line[3:].strip() != "dvc.lock"]
    old = subprocess.run(["git", "show", "HEAD:dvc.lock"], cwd=where, capture_output=True,
                         text=True, check=True).stdout
    new = (where / "dvc.lock").read_text()
    same = not others and _lock_hashes(old, "outs") == _lock_hashes(new, "outs")
    a, b = _lock_hashes(old, "deps"), _lock_hashes(new, "deps")
    changed = sorted({path for key, path in set(a) | set(b) if a.get((key, path)) != b.get(
        (key, path))})
    dvc = subprocess.run([str(Path(sys.executable).parent / "dvc"), "status"], cwd=where,
                         capture_output=True, text=True).stdout.strip()
    return same, changed, dvc.splitlines()[-1] if dvc else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stages", nargs="*", help="only these stages (default: every stage)")
    ap.add_argument("--keep", metavar="DIR", help="clone into DIR and keep it (must not exist)")
    args = ap.parse_args()
    if args.keep and Path(args.keep).exists():
        raise SystemExit(f"--keep {args.keep}: exists")
    with tempfile.TemporaryDirectory(prefix="thesis-bench-pipeline-") as tmp:
        where = Path(args.keep) if args.keep else Path(tmp) / "clone"
        t0 = time.perf_counter()
        clone(where)
        print(f"cloned {ROOT} (HEAD) into {where} in {time.perf_counter() - t0:.1f} s; "
              f"{os.cpu_count()} cores")
        times, total = run_stages(where, args.stages)
        same, changed, dvc_verdict = clean(where)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    width = max((len(s) for s, _ in times), default=5)
    for stage, sec in sorted(times, key=lambda t: -t[1]):
        print(f"{stage:<{width}}  {sec:7.1f} s  {100 * sec / max(total, 1e-9):5.1f} %")
    what = "the whole pipeline" if not args.stages else f"{len(times)} stage(s)"
    target = f" (target for the whole pipeline <= {TARGET / 60:.0f} min)" if not args.stages else ""
    print(f"summary: {what} in {total / 60:.1f} min{target}; peak resident memory of a "
          f"stage's process {peak:.0f} MB; outputs byte-identical to the committed ones: "
          f"{'yes' if same else 'NO'}"
          + (f" (dvc.lock: new hashes of {', '.join(changed)})" if changed else "")
          + f"; dvc status: {dvc_verdict or 'n/a'}")


if __name__ == "__main__":
    main()
