"""Redraw time of the map explorer (issue 22): one slider step on a 100-scan run.

The target is at most 0.3 s per step, from cached maps. Builds (or reads from the scratch
folder) the five methods' maps of ``data/derived/localised/empty/run-00.jsonl``, then steps
the slider through every scan and prints the mean, median and worst step: the explorer's own
update plus the canvas redraw (blitted, as in JupyterLab with ipympl) and the PNG encoding
of the frame that ipympl sends to the browser.

    .venv/bin/python benchmarks/bench_explore.py [ROOM RUN]
"""

from __future__ import annotations

import io
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from thesis_lib import explore  # noqa: E402
from thesis_lib.notebooks_run import scratch  # noqa: E402

TARGET = 0.3  # s per step


def main(room: str = "empty", run: str = "run-00") -> int:
    r = explore.load_run(room, run)
    cache = explore.MapCache(r)
    t0 = time.perf_counter()
    if not cache.load(scratch("explore")):
        cache.build()
        cache.save(scratch("explore"))
    print(f"{r.name}: {cache.n} scans, maps ready in {time.perf_counter() - t0:.1f} s")
    e = explore.Explorer(cache, shown_methods=cache.methods)
    times = []
    for n in list(range(2, cache.n + 1)) + list(range(cache.n - 1, 0, -7)):
        t = time.perf_counter()
        e.slider.value = n
        buf = np.asarray(e.fig.canvas.buffer_rgba())
        Image.fromarray(buf).save(io.BytesIO(), format="png", compress_level=1)
        times.append(time.perf_counter() - t)
    t = np.array(times)
    print(f"step redraw over {len(t)} steps: mean {t.mean():.3f} s, median "
          f"{np.median(t):.3f} s, max {t.max():.3f} s (target {TARGET} s)")
    return 0 if np.median(t) <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
