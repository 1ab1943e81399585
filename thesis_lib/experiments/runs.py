"""Running an experiment's tasks, shared by every chapter (issue 23): the worker pool, the
seeds, the progress bar and the one-line summary.

- :func:`run_tasks` -- call ``fn`` on every task, in one process or in a pool of worker
  processes, and return the results in task order, whatever order they were scheduled in;
- :func:`progress_bar` -- a tqdm bar on stderr that leaves no line behind, or nothing when
  progress is off;
- :func:`child_seeds` -- independent integer seeds spawned from one seed;
- :func:`summary_line` -- the line a command prints when it is done.

Each chapter's module holds only its own experiment: what a task is, what a worker needs
(``init``) and how the results are written. A task's result must depend on the task alone
(and on what ``init`` set up), never on which process ran it or when: then the pool and
the serial path give the same results, and the written outputs the same bytes.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np

#: the numeric libraries' thread counts, one per worker process (2 processes, 2 cores)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class Progress:
    """A progress bar: a tqdm bar on stderr (``leave=False``), or nothing when disabled.

    It is true only when it shows something, so a caller can pass ``bar.callback`` (or
    ``None``) where a step callback is optional.
    """

    def __init__(self, total: int, desc: str, unit: str = "run", enabled: bool = True):
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False)

    def __bool__(self) -> bool:
        return self._bar is not None

    def update(self, n: int = 1) -> None:
        """``n`` more done."""
        if self._bar is not None:
            self._bar.update(n)

    def tick(self, *_args) -> None:
        """One more done, whatever a step callback passes (``on_step(k, info, system)``)."""
        self.update(1)

    @property
    def callback(self) -> Callable | None:
        """:meth:`tick`, or ``None`` when the bar is off (no callback at all)."""
        return self.tick if self else None

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


@contextmanager
def progress_bar(total: int, desc: str, *, unit: str = "run",
                 enabled: bool = True) -> Iterator[Progress]:
    """A :class:`Progress` of ``total`` units, closed on leaving the block (errors too)."""
    bar = Progress(total, desc, unit, enabled)
    try:
        yield bar
    finally:
        bar.close()


@contextmanager
def single_threaded_children():
    """Child processes started in this block run one BLAS/OpenMP thread each: they inherit
    the environment, which is restored on leaving."""
    old = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: "1" for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_tasks(fn: Callable, tasks: Iterable, *, jobs: int = 1, init: Callable | None = None,
              initargs: tuple = (), order: Sequence[int] | None = None, desc: str = "",
              unit: str = "run", progress: bool = False) -> list:
    """``[fn(task) for task in tasks]``, in one process or shared among ``jobs`` processes.

    Parameters
    ----------
    fn : callable
        One task's work. With ``jobs > 1`` it and the tasks are pickled to the workers, so
        ``fn`` must be a module-level function.
    tasks : iterable
        The tasks.
    jobs : int
        Worker processes; 1 (or a single task) runs every task in this process.
    init, initargs : callable, tuple
        Called as ``init(*initargs)`` once in each worker before its first task (in this
        process when serial): loads what every task shares.
    order : sequence of int, optional
        The order the tasks are handed out in, as task indices (default: task order), e.g.
        the heaviest first so the workers finish together.
    desc, unit : str
        The progress bar's label and unit.
    progress : bool
        Show the progress bar (:func:`progress_bar`).

    Returns
    -------
    list
        ``fn``'s results in task order, whatever ``order`` and ``jobs`` are.

    Notes
    -----
    The pool starts its workers with ``spawn`` (no fork of a process that may hold threads)
    and one BLAS/OpenMP thread each (:func:`single_threaded_children`). An exception raised
    by ``fn`` reaches the caller, in either path.
    """
    tasks = list(tasks)
    order = list(range(len(tasks))) if order is None else [int(i) for i in order]
    if sorted(order) != list(range(len(tasks))):
        raise ValueError("order must list every task index once")
    results: list = [None] * len(tasks)
    with progress_bar(len(tasks), desc, unit=unit, enabled=progress) as bar:
        if jobs <= 1 or len(tasks) <= 1:
            if init is not None:
                init(*initargs)
            for i in order:
                results[i] = fn(tasks[i])
                bar.update()
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            with single_threaded_children(), ctx.Pool(min(jobs, len(tasks)), initializer=init,
                                                      initargs=initargs) as pool:
                done = pool.imap(fn, [tasks[i] for i in order])  # imap: in handed-out order
                for i, r in zip(order, done, strict=True):
                    results[i] = r
                    bar.update()
    return results


def child_seeds(entropy, n: int) -> list[int]:
    """``n`` independent integer seeds spawned from ``entropy`` (an int, or a list of ints):
    the first 32-bit word of each of ``SeedSequence(entropy).spawn(n)``."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(entropy).spawn(n)]


def summary_line(what: str, parts: Sequence[str], seconds: float, out=None) -> str:
    """``WHAT: PART, PART, ... in S s -> OUT``: what a command says when it is done."""
    line = f"{what}: {', '.join(parts)} in {seconds:.1f} s"
    return line if out is None else f"{line} -> {out}"


__all__ = ["THREAD_VARIABLES", "Progress", "progress_bar", "single_threaded_children",
           "run_tasks", "child_seeds", "summary_line"]
