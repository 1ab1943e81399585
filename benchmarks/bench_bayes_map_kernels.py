"""Benchmark: the chapter 9 mapper's steps after the searches, compiled vs numpy (issue 7).

For maps from the first 20, 40 and 80 scans of the 10 simulated `walls` runs of
``bench_bayes.py``: the median time (ms, one core) of ``bayes.feature_bin_probabilities``,
``combine_features`` (9.3.4) and ``free_space_grid`` (9.4.1) on the map's own candidates,
with the kernels of ``mapping/bayes/map_kernels.py`` (``BayesParams.compiled``, the default) and
the numpy reference (``compiled=False``), and how many of the maps differ between the two (chosen
features, map score to 1e-9, grid marks). Target: combination + grid <= 10 ms at 40 scans.

    .venv/bin/python benchmarks/bench_bayes_map_kernels.py [--runs 10] [--repeat 5]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from bench_bayes import walls_runs  # noqa: E402

from thesis_lib.mapping import bayes  # noqa: E402

COUNTS = (20, 40, 80)


def _median_ms(repeat: int, fn, *args, **kw) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args, **kw)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def _case(scans):
    """The readings, candidates and path of the map from ``scans`` (kernel searches)."""
    res = bayes.build(scans)
    cands = [{k: v for k, v in f.items() if k != "score"} for f in res.candidates]
    path = np.array([np.asarray(s.best_pose, float)[:2] for s in scans]).reshape(-1, 2)
    return res.readings, cands, path


def _run_as(r, compiled: bool):
    """The readings ``r`` run by the compiled kernels or by the numpy reference."""
    return dataclasses.replace(r, params=dataclasses.replace(r.params, compiled=compiled))


def _after_search(r, cands, path):
    comb = bayes.combine_features(r, cands)
    grid = bayes.free_space_grid(r, [cands[k] for k in comb.chosen], path,
                                 ge=comb.ge[:, comb.chosen], gt=comb.gt[:, comb.chosen])
    return comb, grid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="walls runs (start/seed 0..runs-1)")
    ap.add_argument("--repeat", type=int, default=5, help="calls per timing (median)")
    args = ap.parse_args()
    runs = walls_runs(args.runs)
    _after_search(*_case(runs[0][:10]))  # compile / load the kernels
    for n in COUNTS:
        cases = [_case(scans[:n]) for scans in runs]
        row, differ = {}, 0
        for kernels in (True, False):
            t = {"bins": [], "combine": [], "grid": []}
            for r0, cands, path in cases:
                r = _run_as(r0, kernels)
                t["bins"].append(_median_ms(args.repeat, bayes.feature_bin_probabilities, r,
                                            cands))
                t["combine"].append(_median_ms(args.repeat, bayes.combine_features, r, cands))
                comb = bayes.combine_features(r, cands)
                feats = [cands[k] for k in comb.chosen]
                ge, gt = comb.ge[:, comb.chosen], comb.gt[:, comb.chosen]
                t["grid"].append(_median_ms(args.repeat, bayes.free_space_grid, r, feats, path,
                                            ge=ge, gt=gt))
            row[kernels] = {k: float(np.median(v)) for k, v in t.items()}
            row[kernels]["both"] = float(np.median(np.add(t["combine"], t["grid"])))
        for r, cands, path in cases:
            ck, gk = _after_search(_run_as(r, True), cands, path)
            cr, gr = _after_search(_run_as(r, False), cands, path)
            same = (ck.chosen == cr.chosen and np.array_equal(gk.marks, gr.marks)
                    and np.allclose(ck.scores, cr.scores, rtol=0, atol=1e-9))
            differ += not same
        k, ref = row[True], row[False]
        print(f"{n:>3} scans (median of {len(cases)} maps, ms): bin probabilities "
              f"{k['bins']:.2f} (numpy {ref['bins']:.2f}), combine {k['combine']:.2f} "
              f"({ref['combine']:.2f}), grid {k['grid']:.2f} ({ref['grid']:.2f}), "
              f"combine + grid {k['both']:.2f} ({ref['both']:.2f}); maps differing: {differ}")


if __name__ == "__main__":
    main()
