"""The run orchestration every chapter shares (issue 23, ``experiments/runs.py``): results
come back in task order whatever the order handed out and the number of workers, the pool
and the serial path agree, and a worker's exception reaches the caller."""

from __future__ import annotations

import os

import numpy as np
import pytest

from thesis_lib.experiments import runs

_STATE: dict = {}


def _init(offset: int) -> None:
    _STATE["offset"] = offset


def _work(task: int) -> dict:
    """A task's result: what ``_init`` set, the task, and the worker's thread setting."""
    if task == 13:
        raise ValueError("task 13 fails")
    return {"task": task, "value": task * task + _STATE["offset"],
            "threads": os.environ.get("OMP_NUM_THREADS"), "pid": os.getpid()}


def _without_pid(results):
    return [{k: v for k, v in r.items() if k not in ("pid", "threads")} for r in results]


def test_serial_results_in_task_order_and_handed_out_in_order():
    seen = []

    def fn(task):
        seen.append(task)
        return task * 10

    out = runs.run_tasks(fn, [5, 6, 7, 8], order=[3, 1, 0, 2])
    assert out == [50, 60, 70, 80]
    assert seen == [8, 6, 5, 7]
    assert runs.run_tasks(fn, []) == []


def test_order_must_be_a_permutation():
    with pytest.raises(ValueError, match="every task index once"):
        runs.run_tasks(abs, [1, 2, 3], order=[0, 0, 1])
    with pytest.raises(ValueError):
        runs.run_tasks(abs, [1, 2], order=[0])


def test_pool_and_serial_give_the_same_results_in_task_order(monkeypatch):
    tasks = list(range(8))
    order = sorted(tasks, key=lambda i: (i % 3, i))  # not task order
    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    pool = runs.run_tasks(_work, tasks, jobs=2, init=_init, initargs=(100,), order=order)
    assert os.environ["OMP_NUM_THREADS"] == "4"  # the parent's setting is restored
    assert [r["task"] for r in pool] == tasks
    assert {r["threads"] for r in pool} == {"1"}  # one BLAS/OpenMP thread per worker
    assert os.getpid() not in {r["pid"] for r in pool}  # ... in worker processes
    _STATE.clear()
    serial = runs.run_tasks(_work, tasks, jobs=1, init=_init, initargs=(100,), order=order)
    assert {r["pid"] for r in serial} == {os.getpid()}
    assert _without_pid(pool) == _without_pid(serial)
    assert [r["value"] for r in serial] == [t * t + 100 for t in tasks]


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_exception_in_a_task_reaches_the_caller(jobs):
    with pytest.raises(ValueError, match="task 13 fails"):
        runs.run_tasks(_work, [1, 13, 2], jobs=jobs, init=_init, initargs=(0,))


def test_single_threaded_children_restores_the_environment(monkeypatch):
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    with runs.single_threaded_children():
        assert all(os.environ[k] == "1" for k in runs.THREAD_VARIABLES)
    assert "MKL_NUM_THREADS" not in os.environ
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"


def test_progress_off_is_silent_and_false(capsys):
    with runs.progress_bar(3, "quiet", enabled=False) as bar:
        assert not bar and bar.callback is None
        bar.update()
        bar.tick(1, "info", "system")
    assert capsys.readouterr() == ("", "")
    on = runs.Progress(2, "shown", "step", enabled=True)
    assert on and on.callback is not None
    on.tick(0, None, None)
    on.close()
    err = capsys.readouterr().err
    assert "shown" in err


def test_child_seeds_are_the_seed_sequence_children():
    want = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(7).spawn(3)]
    assert runs.child_seeds(7, 3) == want
    assert runs.child_seeds([7, 17], 2) == [
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence([7, 17]).spawn(2)]
    assert len(set(runs.child_seeds(0, 10))) == 10


def test_summary_line():
    assert runs.summary_line("ch9 grid", ["3 runs", "12 maps"], 1.25, "out") == \
        "ch9 grid: 3 runs, 12 maps in 1.2 s -> out"
    assert runs.summary_line("x", ["1 run"], 0.0) == "x: 1 run in 0.0 s"
