"""Capture against a robot that reboots, drops answers, or is swapped (issue 15).

The robot is :mod:`fault_robot`, written from docs/arne-link.md without thesis_lib's
robot code. "Equal to what the robot did" is checked against the robot's own log of every
command it executed.
"""

from __future__ import annotations

import copy
import json

import pytest
from fault_robot import FaultRobot, RobotServer

from thesis_lib import trace
from thesis_lib.cli import main
from thesis_lib.robot.capture import capture
from thesis_lib.robot.link import LinkParams

FAST = LinkParams(timeout=0.3, work_allowance=0.0, attempts=10, reconnect_timeout=5.0,
                  boot_timeout=1.0)
STEPS = 8


def robot_did(robot: FaultRobot) -> tuple[list, list]:
    """(motions, scans) as the robot executed them, in protocol units.

    A scan executed again under the same seq (its first answer lost) counts once, with
    the answer that was delivered last.
    """
    motions = [(verb, int(ans[0].split()[2])) for _, verb, _, ans in robot.motion_log]
    scans: dict[int, list[int]] = {}
    order: list[int] = []
    for seq, verb, _, ans in robot.log:
        if verb == "SCAN":
            if seq not in scans:
                order.append(seq)
            scans[seq] = [int(x.split()[4]) for x in ans[:-1]]
    return motions, [scans[s] for s in order]


def trace_says(path) -> tuple[list, list]:
    """(motions, scans) as the trace records them, in protocol units."""
    tr = trace.read_trace(path)
    motions = []
    for m in tr.moves:
        if m["command"]["kind"] == "forward":
            motions.append(("MOVE", round(m["measured"] * 1000)))
        else:
            motions.append(("TURN", round(m["measured"] * 18000 / 3.141592653589793)))
    scans = [[253 if r != r else round(r * 100) for r in s.ranges] for s in tr.scans]
    return motions, scans


def clean_log(steps: int = STEPS, tmp_path=None) -> list[tuple]:
    """The commands of an undisturbed capture: [(seq, verb)], to aim faults at."""
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        s = capture(srv.url, tmp_path / "clean.jsonl", steps, params=FAST)
    assert s["reason"] == "completed"
    return [(seq, verb) for seq, verb, _, _ in robot.log]


def nth(log, verb, k):
    return [s for s, v in log if v == verb][k]


def test_clean_capture_equals_the_robot(tmp_path):
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        s = capture(srv.url, tmp_path / "t.jsonl", STEPS, params=FAST)
    assert s["reason"] == "completed"
    assert trace_says(tmp_path / "t.jsonl") == robot_did(robot)
    assert len(robot.motion_log) >= 3


@pytest.mark.parametrize("verb", ["MOVE", "TURN"])
def test_reboot_with_an_unanswered_motion_stops_clearly(verb, tmp_path, capsys):
    """The robot moves, loses power before its answer, comes back with 0 BOOT: the capture
    must not send the motion again; it stops, exit 1, with an end record saying why."""
    robot = FaultRobot()
    robot.reboot_after.add((verb, 1))
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        rc = main(["capture", "--port", srv.url, "--out", str(out), "--steps", str(STEPS),
                   "--timeout", "0.3", "--work-allowance", "0", "--quiet"])
    assert rc == 1 and "rebooted" in capsys.readouterr().err
    seqs = [seq for seq, *_ in robot.motion_log]
    assert len(seqs) == len(set(seqs))  # nothing executed twice
    tr = trace.read_trace(out)
    assert tr.end["reason"] == "error" and tr.end["cause"] == "reboot"
    assert "rebooted" in tr.end["message"]
    motions, scans = trace_says(out)
    did_m, did_s = robot_did(robot)
    assert motions == did_m[:len(motions)] and len(motions) == len(did_m) - 1
    assert scans == did_s[:len(scans)]
    # a resume is refused: where the robot is no longer follows from the trace
    assert main(["capture", "--port", "socket://127.0.0.1:9", "--out", str(out),
                 "--resume", "--quiet"]) == 2


@pytest.mark.parametrize("verb", ["MOVE", "TURN"])
def test_silent_reboot_during_a_retried_motion_is_caught(verb, tmp_path):
    """The BOOT line is lost: the resend makes the rebooted robot move a second time. The
    STATUS counters show it; the record of the twice-run motion is removed, the records
    before it are intact, and the end record says why."""
    log = clean_log(tmp_path=tmp_path)
    robot = FaultRobot()
    robot.silent_reboot_after.add((verb, 1))
    target = nth(log, verb, 1)  # its seq: up to the fault the run is the clean one
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "error" and s["cause"] == "reboot"
    assert [seq for seq, *_ in robot.motion_log].count(target) == 2  # the fault happened
    motions, scans = trace_says(out)
    did_m, did_s = robot_did(robot)
    k = [seq for seq, *_ in robot.motion_log].index(target)
    assert motions == did_m[:k]  # everything up to, not including, the doubled motion
    assert scans == did_s[:len(scans)]
    got, clean = _content(out), _content(tmp_path / "clean.jsonl")
    assert got[1:-1] == clean[1:len(got) - 1]  # the earlier records, intact
    assert got[-1]["record"] == "end" and "twice" in got[-1]["message"]


def test_reboot_during_a_scan_is_resynchronised(tmp_path):
    """A scan is no motion: after a reboot it is simply taken again, and the run goes on,
    equal to what the robot did."""
    robot = FaultRobot()
    robot.reboot_after.add(("SCAN", 2))
    robot.silent_reboot_after.add(("SCAN", 4))
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "completed"
    assert trace_says(out) == robot_did(robot)
    assert s["link"]["resets"] >= 1


def test_dropped_motion_answers_are_retried_and_checked(tmp_path):
    robot = FaultRobot()
    robot.drop_answer |= {("MOVE", 0), ("TURN", 0)}
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "completed" and s["link"]["checks"] >= 3
    assert trace_says(out) == robot_did(robot)


@pytest.mark.parametrize("announce", [True, False])
def test_another_device_behind_the_same_address_stops_the_capture(announce, tmp_path):
    """The connection drops after a move; what answers at the same address afterwards is
    another robot (with or without a BOOT line). The capture must notice, not continue."""
    robot = FaultRobot()
    robot.disconnect_after.add(("MOVE", 1))
    robot.successor = FaultRobot(announce_boot=announce)
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "error" and s["cause"] == "reboot"
    motions, _ = trace_says(out)
    did_m, _ = robot_did(robot)
    assert motions == did_m[:len(motions)] and len(motions) == len(did_m) - 1


def test_a_boot_behind_a_reopened_port_stops_even_without_counters(tmp_path):
    """Robots without STATUS counters: only the BOOT line after the reconnect shows that
    another device answers; a scan from it would be taken where *it* stands."""
    robot = FaultRobot(counters=False)
    robot.disconnect_after.add(("SCAN", 3))
    robot.successor = FaultRobot(counters=False)
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "error" and s["cause"] == "reboot"
    assert "reopened" in s["message"]
    motions, scans = trace_says(out)
    did_m, did_s = robot_did(robot)
    assert motions == did_m and scans == did_s[:3] and len(did_s) == 4  # the 4th: lost
    assert trace.read_trace(out).header["status_counters"] is False


def test_the_same_device_after_a_reconnect_carries_on(tmp_path):
    robot = FaultRobot()
    robot.disconnect_after |= {("MOVE", 1), ("SCAN", 3)}
    out = tmp_path / "t.jsonl"
    with RobotServer(robot) as srv:
        s = capture(srv.url, out, STEPS, params=FAST)
    assert s["reason"] == "completed" and s["link"]["reconnects"] == 2
    assert trace_says(out) == robot_did(robot)


# ---- start pose honesty ------------------------------------------------------------------
def test_a_start_pose_needs_a_robot_that_just_booted(tmp_path, capsys):
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        args = ["--port", srv.url, "--steps", "2", "--timeout", "0.3",
                "--work-allowance", "0", "--quiet", "--start-pose", "0.5,0.5,0"]
        assert main(["capture", "--out", str(tmp_path / "a.jsonl"), *args]) == 0
        h = trace.read_trace(tmp_path / "a.jsonl").header
        assert h["start_pose"] == [0.5, 0.5, 0.0] and h["robot_fresh"]
        # the same robot, still running where the first run left it
        capsys.readouterr()
        assert main(["capture", "--out", str(tmp_path / "b.jsonl"), *args]) == 2
        err = capsys.readouterr().err
        assert "cannot vouch for the start pose" in err and "--start-pose" in err
        assert not (tmp_path / "b.jsonl").exists()
        # without a start pose it runs, and the header says the start is unknown
        assert main(["capture", "--out", str(tmp_path / "c.jsonl"), *args[:-2]]) == 0
    h = trace.read_trace(tmp_path / "c.jsonl").header
    assert h["start_pose"] is None and h["robot_fresh"] is False
    assert h["start_odometry"] == [0.0, 0.0, 0.0]


def test_a_robot_without_counters_or_boot_line_cannot_vouch(tmp_path):
    robot = FaultRobot(counters=False, announce_boot=False)
    with RobotServer(robot) as srv:
        with pytest.raises(Exception, match="cannot vouch"):
            capture(srv.url, tmp_path / "a.jsonl", 2, params=FAST, odometry=(0.5, 0.5, 0.0))
    assert not (tmp_path / "a.jsonl").exists()


# ---- no overwrite ------------------------------------------------------------------------
def test_an_existing_out_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "run.jsonl"
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        args = ["capture", "--port", srv.url, "--out", str(out), "--timeout", "0.3",
                "--work-allowance", "0", "--quiet"]
        assert main(args + ["--steps", "3"]) == 0
        before = out.read_bytes()
        executed = len(robot.log)
        capsys.readouterr()
        assert main(args + ["--steps", "1"]) == 2
        assert "--force" in capsys.readouterr().err
        assert out.read_bytes() == before and len(robot.log) == executed  # not even asked
        assert main(args + ["--steps", "1", "--force"]) == 0
    assert len(trace.read_trace(out).scans) == 1


# ---- torn writes -------------------------------------------------------------------------
def _content(path) -> list[dict]:
    """The records without what legitimately differs between two runs (times, seqs)."""
    out = []
    for _, rec in trace.iter_records(path):
        rec = {k: v for k, v in rec.items()
               if k not in ("t", "created", "link_seq", "robot_executed", "link", "port")}
        out.append(rec)
    return out


@pytest.mark.slow
def test_resume_after_a_torn_last_record_at_every_byte(tmp_path, monkeypatch):
    """A write cut at any byte of the last record (power lost while writing it): --resume
    sends that record's command again under its seq, the robot replays its stored answer,
    and the resumed trace equals an uninterrupted one."""
    import types

    from serial.urlhandler import protocol_socket

    # pyserial's socket:// close() sleeps 0.3 s "for quick reconnects"; ~500 resumes here
    monkeypatch.setattr(protocol_socket, "time", types.SimpleNamespace(sleep=lambda s: None))
    first, total = 4, 5
    ref = FaultRobot()
    with RobotServer(ref) as srv:
        assert capture(srv.url, tmp_path / "ref.jsonl", total, params=FAST)["reason"] == \
            "completed"
    want = _content(tmp_path / "ref.jsonl")
    # the run up to 'first' scans; the robot then holds the last scan's seq and answer
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        assert capture(srv.url, tmp_path / "part.jsonl", first, params=FAST)["reason"] == \
            "completed"
    data = (tmp_path / "part.jsonl").read_bytes()
    body = data[:data.rstrip(b"\n").rfind(b"\n") + 1]  # without the end record
    start = body.rstrip(b"\n").rfind(b"\n") + 1  # where the last record (a scan) begins
    assert json.loads(body[start:])["record"] == "scan"
    cuts = range(start, len(body) + 1)
    for k in cuts:
        r = copy.deepcopy(robot)  # the robot as the torn write left it
        out = tmp_path / f"cut{k}.jsonl"
        out.write_bytes(body[:k])
        with RobotServer(r) as srv:
            s = capture(srv.url, out, total, params=FAST, resume=True)
        assert s["reason"] == "completed", (k, s)
        assert _content(out) == want, k
        seqs = [e[0] for e in r.log]
        assert len(seqs) == len(set(seqs)), k  # the robot never ran a command twice
        out.unlink()
    assert len(cuts) > 300


@pytest.mark.parametrize("announce", [True, False])
def test_resume_after_the_robot_rebooted_meanwhile_never_moves_twice(announce, tmp_path):
    """The host died after sending a move the robot executed (its record never written);
    then the robot was power-cycled. The resume's resend would run the move a second time:
    it must stop, without recording it (BOOT line seen, or counters gone back)."""
    robot = FaultRobot()
    with RobotServer(robot) as srv:
        assert capture(srv.url, tmp_path / "t.jsonl", 4, params=FAST)["reason"] == "completed"
    lines = (tmp_path / "t.jsonl").read_text().splitlines(keepends=True)
    last_move = max(i for i, x in enumerate(lines) if '"record": "move"' in x)
    (tmp_path / "t.jsonl").write_text("".join(lines[:last_move]))  # torn before the move
    target = [e for e in robot.log if e[1] in ("MOVE", "TURN")][-1][0]
    robot._power_up()  # power-cycled while the host was down: its memory is gone
    robot.boot_pending = announce
    with RobotServer(robot) as srv:
        s = capture(srv.url, tmp_path / "t.jsonl", 6, params=FAST, resume=True)
    assert s["reason"] == "error" and s["cause"] == "reboot", s
    assert [e[0] for e in robot.motion_log].count(target) in (1, 2)
    motions, _ = trace_says(tmp_path / "t.jsonl")
    k = [e[0] for e in robot.motion_log].index(target)
    assert motions == robot_did(robot)[0][:k]  # the move (run once or twice) not recorded
