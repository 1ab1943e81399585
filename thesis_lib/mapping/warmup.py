"""Compile the chapter 9 mapper's numba kernels once, at set-up, not on a user's first map.

``make setup`` runs ``python -m thesis_lib.mapping.warmup``: it simulates a short run of
ARNE in the bundled ``walls`` room (labelled simulated, written to a temporary folder and
deleted) and maps it with the Bayesian mapper, which compiles every kernel the mapper calls,
then calls the three kernels a map does not (``map_kernels.feature_echoes``,
``map_kernels.beam_cells``, ``search_kernels.wall_line_gains``: the tests and the numpy
reference's callers use them), so that every kernel of :mod:`thesis_lib.mapping.bayes` is
stored in numba's cache (``__pycache__`` beside the sources; machine-specific, ignored by
git and DVC). Later processes load the cached code instead of compiling it:
the first ``thesis map bayes`` after set-up then takes seconds, not half a minute.
:func:`main` then compiles the same kernels ahead of time (``bayes.compiled.build``), so a
process that maps does not even import numba.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def warm_up(scans: int = 40) -> float:
    """Build one Bayesian map from a simulated run; returns the seconds it took."""
    from thesis_lib import trace, world
    from thesis_lib.mapping import bayes
    from thesis_lib.robot.runs import simulate_run
    from thesis_lib.sonar.model import load_default_model

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="thesis-warmup-") as tmp:
        path = Path(tmp) / "warmup.jsonl"
        simulate_run(world.load_environment(world.resolve("walls")), 0, scans, 0, path)
        result = bayes.build(trace.read_trace(path).scans, model=load_default_model())
    _compile_the_rest(result)
    return time.perf_counter() - t0


def _compile_the_rest(result) -> None:
    """Call the kernels that building a map does not, on ``result``'s readings and map."""
    import numpy as np

    from thesis_lib.mapping.bayes import echoes, freespace, search, search_kernels

    r, feats = result.readings, result.sonar_map.features
    echoes.feature_echoes(r, feats)  # map_kernels.feature_echoes
    ge, gt = echoes.feature_bin_probabilities(r, feats)
    a, b, _, _ = echoes.feature_arrays(feats)
    reach = freespace.free_reach(r, feats, ge, gt)
    freespace.beam_free_cells(r, reach, a, b, np.zeros(2), r.params.free_grid, (10, 10),
                              r.params.beam_half_width)  # map_kernels.beam_cells
    rd, c, _ = search.kernel_inputs(r)
    n = len(r)
    search_kernels.wall_line_gains(rd, c, search.f64([1.0]), search.f64([0.0]),
                                   search.i64([0]), search.i64([n]), search.i64(range(n)),
                                   False)


def build_ahead_of_time() -> Path | None:
    """Under ``THESIS_KERNELS=jit``: :func:`warm_up`, then ``bayes.compiled.build``.

    A failed ahead-of-time build (it needs a C compiler) is reported and leaves the JIT,
    warmed up, to run the kernels: returns None then.
    """
    from thesis_lib.mapping.bayes import compiled

    warm_up()
    try:
        return compiled.build()
    except Exception as exc:  # noqa: BLE001 -- any failure leaves the JIT in place
        print(f"thesis: the ahead-of-time build of the Bayesian mapper's kernels failed "
              f"({type(exc).__name__}: {exc}); numba's JIT will run them", file=sys.stderr)
        return None


def main() -> int:
    """Fill numba's cache, then build the ahead-of-time module (``bayes.compiled``).

    Both run in a child process under ``THESIS_KERNELS=jit``, whatever this process's
    setting, so the JIT compiles (and caches) every kernel and the build sees it.
    """
    import os
    import subprocess

    env = {**os.environ, "THESIS_KERNELS": "jit"}
    t0 = time.perf_counter()
    code = "from thesis_lib.mapping import warmup; print(warmup.build_ahead_of_time())"
    res = subprocess.run([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                         text=True)
    if res.returncode != 0:
        print("thesis: building the Bayesian mapper's kernels failed (see above)",
              file=sys.stderr)
        return res.returncode
    where = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else "None"
    done = "" if where == "None" else f" and compiled ahead of time into {where}"
    print(f"thesis: the Bayesian mapper's kernels are cached{done} "
          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
