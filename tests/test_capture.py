"""Capture through the virtual ARNE equals simulation, reading for reading (issue 4 checks)."""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from thesis_lib import paths, trace, world
from thesis_lib.cli import main
from thesis_lib.robot.capture import capture
from thesis_lib.robot.link import LinkParams
from thesis_lib.robot.runs import simulate_run

FAST = LinkParams(timeout=0.4, work_allowance=0.0, reconnect_timeout=10.0)
PY = [sys.executable, "-m", "thesis_lib"]


@contextlib.contextmanager
def virtual_arne(*, env="walls", start=0, seed=0, listen="pty", faults=""):
    """A ``thesis virtual-arne`` subprocess; yields the URL of its first stdout line."""
    cmd = PY + ["virtual-arne", "--env", env, "--start", str(start), "--seed", str(seed),
                "--listen", listen, "--quiet"] + (["--faults", faults] if faults else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=paths.ROOT)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 20)
        assert ready, "virtual-arne printed no URL"
        url = proc.stdout.readline().decode().strip()
        assert url
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        proc.stdout.close()
        proc.stderr.close()


def same_run(sim_path, cap_path) -> None:
    """Scans (angles, ranges, odometry) and moves (command, measured, odometry) agree."""
    a, b = trace.read_trace(sim_path), trace.read_trace(cap_path)
    assert b.header["source"] == "serial" and a.header["source"] == "simulated"
    assert len(a.scans) == len(b.scans) and len(a.moves) == len(b.moves)
    for x, y in zip(a.scans, b.scans, strict=True):
        assert x.step == y.step
        np.testing.assert_array_equal(x.angles, y.angles)
        np.testing.assert_array_equal(x.ranges, y.ranges)
        np.testing.assert_array_equal(x.odometry, y.odometry)
        assert y.true_pose is None
    keys = ("step", "command", "measured", "odometry", "bumped")
    assert [[m[k] for k in keys] for m in a.moves] == [[m[k] for k in keys] for m in b.moves]


@pytest.fixture(scope="module")
def walls():
    return world.load_environment("walls")


@pytest.mark.parametrize("listen", ["pty", "tcp://127.0.0.1:0"])
def test_capture_equals_simulation(listen, tmp_path, walls):
    simulate_run(walls, 0, 15, 0, tmp_path / "sim.jsonl")
    with virtual_arne(listen=listen) as url:
        assert main(["capture", "--port", url, "--out", str(tmp_path / "cap.jsonl"),
                     "--steps", "15", "--env", "walls", "--start", "0", "--timeout", "0.5",
                     "--work-allowance", "0", "--quiet"]) == 0
    same_run(tmp_path / "sim.jsonl", tmp_path / "cap.jsonl")
    tr = trace.read_trace(tmp_path / "cap.jsonl")
    assert tr.end["reason"] == "completed" and tr.header["firmware"] == "sim-0.1"


@pytest.mark.slow
def test_capture_through_faults_loses_nothing(tmp_path, walls):
    """drop=0.05,corrupt=0.05,delay=0.2,disconnect=200, over a pty and over TCP at once."""
    steps = 12
    simulate_run(walls, 0, steps, 0, tmp_path / "sim.jsonl")
    faults = "drop=0.05,corrupt=0.05,delay=0.2,disconnect=200"
    results = {}
    with virtual_arne(listen="pty", faults=faults) as u1, \
            virtual_arne(listen="tcp://127.0.0.1:0", faults=faults) as u2:
        def go(name, url):
            results[name] = capture(url, tmp_path / f"{name}.jsonl", steps, params=FAST,
                                    odometry=walls.starts[0], environment="walls")

        threads = [threading.Thread(target=go, args=a) for a in (("pty", u1), ("tcp", u2))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
    for name in ("pty", "tcp"):
        assert results[name]["reason"] == "completed"
        same_run(tmp_path / "sim.jsonl", tmp_path / f"{name}.jsonl")
        end = trace.read_trace(tmp_path / f"{name}.jsonl").end
        link = end["link"]
        assert link["reconnects"] >= 1 and link["retries"] >= 1 and link["errors"] >= 1


def _wait_for_scans(path, n, proc, limit=30.0):
    t_end = time.monotonic() + limit
    while time.monotonic() < t_end:
        if path.exists() and path.read_bytes().count(b'"record": "scan"') >= n:
            return
        assert proc.poll() is None, "capture ended early"
        time.sleep(0.02)
    raise AssertionError("capture made no progress")


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGINT])
def test_cut_off_capture_resumes(how, tmp_path, walls):
    """SIGKILL leaves a cut-off trace; SIGINT an 'interrupted' one; --resume completes
    either, and the whole run still equals the simulation (no move executed twice)."""
    steps = 20
    simulate_run(walls, 0, steps, 0, tmp_path / "sim.jsonl")
    out = tmp_path / "cap.jsonl"
    # a small delay makes the capture slow enough to be caught in the middle
    with virtual_arne(listen="tcp://127.0.0.1:0", faults="delay=0.03") as url:
        args = ["capture", "--port", url, "--out", str(out), "--steps", str(steps),
                "--env", "walls", "--start", "0", "--timeout", "0.5",
                "--work-allowance", "0", "--quiet"]
        proc = subprocess.Popen(PY + args, cwd=paths.ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
        try:
            _wait_for_scans(out, 6, proc)
            os.kill(proc.pid, how)
            rc = proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
            proc.stderr.close()
        tr = trace.read_trace(out)
        if how == signal.SIGKILL:
            assert rc == -signal.SIGKILL and not tr.complete
        else:
            assert rc == 130 and tr.end["reason"] == "interrupted"
        assert 6 <= len(tr.scans) < steps
        assert main(["trace", "check", str(out), "--json"]) == 0
        assert main(args + ["--resume"]) == 0
    same_run(tmp_path / "sim.jsonl", out)
    tr = trace.read_trace(out)
    assert tr.end["reason"] == "completed" and tr.end["steps"] == steps
    seqs = [json.loads(x).get("link_seq") for x in out.read_text().splitlines()[1:-1]]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # one seq per command


def test_resume_refuses_a_complete_trace(tmp_path, walls, capsys):
    simulate_run(walls, 0, 2, 0, tmp_path / "sim.jsonl")
    rc = main(["capture", "--port", "loop://", "--out", str(tmp_path / "sim.jsonl"),
               "--resume", "--quiet"])
    assert rc == 2 and "serial" in capsys.readouterr().err


def test_without_port_lists_ports(capsys):
    assert main(["capture", "--json"]) == 0
    assert isinstance(json.loads(capsys.readouterr().out)["ports"], list)
