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
from thesis_lib.sonar.worlds import PHYSICAL_WORLD, World

FAST = LinkParams(timeout=0.4, work_allowance=0.0, reconnect_timeout=10.0)
PY = [sys.executable, "-m", "thesis_lib"]


@contextlib.contextmanager
def virtual_arne(*, env="walls", start=0, seed=0, listen="pty", faults="", world=None):
    """A ``thesis virtual-arne`` subprocess; yields the URL of its first stdout line."""
    cmd = PY + ["virtual-arne", "--env", env, "--start", str(start), "--seed", str(seed),
                "--listen", listen, "--quiet"] + (["--faults", faults] if faults else []) \
        + (["--world", world] if world else [])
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


@pytest.mark.parametrize(("listen", "world_name"), [("pty", None), ("tcp://127.0.0.1:0", None),
                                                   ("tcp://127.0.0.1:0", "model")])
def test_capture_equals_simulation(listen, world_name, tmp_path, walls):
    """The virtual ARNE (the physical world by default, like every simulated run) captured
    over the link writes the run ``simulate run`` writes."""
    simulate_run(walls, 0, 15, 0, tmp_path / "sim.jsonl",
                 world=World(world_name or "physical"))
    with virtual_arne(listen=listen, world=world_name) as url:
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
    simulate_run(walls, 0, steps, 0, tmp_path / "sim.jsonl", world=PHYSICAL_WORLD)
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
    simulate_run(walls, 0, steps, 0, tmp_path / "sim.jsonl", world=PHYSICAL_WORLD)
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


@pytest.mark.parametrize("listen", ["pty", "tcp://127.0.0.1:0"])
def test_virtual_robot_announces_its_boot_on_every_transport(listen):
    """Like real firmware: one '0 BOOT' after power-up, whatever the transport (a pty
    cannot see the host open it, so the robot drops the first bytes and announces)."""
    import serial

    from thesis_lib.robot.link import decode_frame, encode_frame

    with virtual_arne(listen=listen) as url:
        port = serial.serial_for_url(url, timeout=0.3)
        got: list[str] = []
        try:
            t_end = time.monotonic() + 10
            while time.monotonic() < t_end and "1 ARNE 1 sim-0.1" not in got:
                port.write(encode_frame("1 HELLO"))
                got += [decode_frame(x) for x in port.readlines()]
        finally:
            port.close()
    assert got[0] == "0 BOOT sim-0.1" and got.count("0 BOOT sim-0.1") == 1
    assert "1 ARNE 1 sim-0.1" in got


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pty", "tcp"])
def test_a_restarted_robot_is_never_continued_silently(kind, tmp_path, walls):
    """Kill the virtual robot mid-run and start another behind the same name (the same
    pty path, the same TCP port): the new one stands at the start pose and knows no seqs.
    The capture must stop with an error saying why, every record before it intact."""
    listen = (f"pty:{tmp_path / 'robot'}" if kind == "pty"
              else f"tcp://127.0.0.1:{_free_port()}")
    steps = 40
    simulate_run(walls, 0, steps, 0, tmp_path / "sim.jsonl", world=PHYSICAL_WORLD)
    out = tmp_path / "cap.jsonl"
    result: dict = {}
    with virtual_arne(listen=listen, faults="delay=0.03") as url:
        th = threading.Thread(target=lambda: result.update(
            capture(url, out, steps, params=FAST, odometry=walls.starts[0],
                    environment="walls")))
        th.start()
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and (
                not out.exists() or out.read_bytes().count(b'"record": "scan"') < 5):
            time.sleep(0.02)
    with virtual_arne(listen=listen):  # the same name, another power-up
        th.join(60)
    assert result["reason"] == "error" and result["cause"] == "reboot", result
    tr = trace.read_trace(out)
    assert tr.end["cause"] == "reboot" and 5 <= len(tr.scans) < steps
    sim = trace.read_trace(tmp_path / "sim.jsonl")
    for a, b in zip(sim.scans, tr.scans, strict=False):
        np.testing.assert_array_equal(a.ranges, b.ranges)
        np.testing.assert_array_equal(a.odometry, b.odometry)
    keys = ("command", "measured", "odometry")
    assert [[m[k] for k in keys] for m in tr.moves] == \
        [[m[k] for k in keys] for m in sim.moves[:len(tr.moves)]]
    assert main(["trace", "check", str(out)]) == 0


@pytest.mark.parametrize("faults", ["reset=97", "reset=230,drop=0.03,corrupt=0.03,disconnect=150"])
def test_power_cycles_of_the_virtual_robot_never_falsify_the_trace(faults, tmp_path, walls):
    """Through reboots (and drops, corruption, disconnects) the capture either completes
    with exactly the motions the robot executed, or stops saying why, with no motion
    recorded that the robot did not execute exactly once."""
    from thesis_lib.robot.arne import SimulatedArne
    from thesis_lib.robot.virtual import TcpServer, VirtualArne, parse_faults

    fw = VirtualArne(SimulatedArne(walls, walls.starts[0], 0), parse_faults(faults), 3)
    srv = TcpServer(fw)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    try:
        s = capture(srv.url, tmp_path / "t.jsonl", 30, params=FAST, environment="walls")
    finally:
        srv.running = False
        th.join(5)
        srv.close()
    tr = trace.read_trace(tmp_path / "t.jsonl")
    assert s["link"]["resets"] >= 1  # the fault happened
    if s["reason"] == "completed":
        assert fw.robot.moves == len(tr.moves) and len(tr.scans) == 30
    else:
        assert s["cause"] == "reboot" and tr.end["cause"] == "reboot"
        assert fw.robot.moves - len(tr.moves) in (0, 1, 2)  # an unprovable one: not recorded
