"""The ARNE link (docs/arne-link.md): framing, the virtual firmware, the host's client."""

from __future__ import annotations

import socket
import threading

import numpy as np
import pytest
import serial

from thesis_lib import world
from thesis_lib.errors import InputError
from thesis_lib.robot import link
from thesis_lib.robot.arne import SimulatedArne
from thesis_lib.robot.link import (
    ArneLink,
    FrameError,
    LineBuffer,
    LinkParams,
    LinkRobot,
    checksum,
    decode_frame,
    encode_frame,
    parse_body,
)
from thesis_lib.robot.virtual import Faults, TcpServer, VirtualArne, parse_faults

FAST = LinkParams(timeout=0.2, work_allowance=0.0, attempts=10, reconnect_timeout=3.0)


# ---- framing -----------------------------------------------------------------------------
@pytest.mark.parametrize("frame", [
    "1 HELLO*53", "1 ARNE 1 sim-0.1*4D", "2 SCAN 20 1800 0*16", "2 R 0 0 127*54",
    "2 SCANEND 20*60", "3 MOVE 300*11", "3 MOVED 297*5A", "0 ERR CHK*35"])
def test_spec_example_frames_check(frame):
    body, hh = frame.split("*")
    assert checksum(body) == hh
    assert encode_frame(body) == (frame + "\r\n").encode()
    assert decode_frame((frame + "\n").encode()) == body  # a bare \n is accepted too


@pytest.mark.parametrize("line", [
    b"3 MOVED 297*5B\r\n",  # wrong checksum
    b"3 MOVED 297\r\n",  # none
    b"3 MOV\xc9D 297*5A\r\n",  # not ASCII
    b"\x00\xff\x13garbage*00\r\n",
    b"3 MOVED 297*5a\r\n",  # lower-case hex is not the spec's
    (b"1 HELLO " + b"x" * 200 + b"*00\r\n"),  # over 200 bytes
])
def test_bad_frames_are_discarded(line):
    with pytest.raises(FrameError):
        decode_frame(line)


def test_one_flipped_byte_is_always_detected():
    frame = encode_frame("7 R 3 5400 127")
    for k in range(len(frame) - 2):
        for flip in (1, 2, 0x20, 0x80, 0xFF):
            bad = frame[:k] + bytes([frame[k] ^ flip]) + frame[k + 1:]
            with pytest.raises(FrameError):
                decode_frame(bad)


def test_line_buffer_drops_overlong_lines_whole():
    buf = LineBuffer()
    out = buf.feed(b"1 A*41\r\n" + b"z" * 150)
    out += buf.feed(b"y" * 150 + b"tail*00\r\n2 B*42\n")
    assert out == [b"1 A*41\r\n", b"2 B*42\n"]
    assert buf.overlong == 1


def test_parse_body_and_seq_wrap():
    m = parse_body("12 SCAN 20 1800 0")
    assert (m.seq, m.verb, m.ints(3)) == (12, "SCAN", (20, 1800, 0))
    for bad in ("HELLO", "x HELLO", "1  HELLO", "70000 HELLO"):
        with pytest.raises(FrameError):
            parse_body(bad)
    assert link.next_seq(65535) == 1 and link.next_seq(1) == 2


def test_units_round_trip():
    assert link.m_to_mm(0.3) == 300 and link.mm_to_m(297) == 0.297
    assert link.rad_to_cdeg(np.pi / 10) == 1800
    assert link.range_to_cm(float("nan")) == 253 and np.isnan(link.cm_to_range(253))
    assert link.cm_to_range(127) == 1.27


def test_parse_faults():
    f = parse_faults("drop=0.05,corrupt=0.05,delay=0.2,disconnect=200")
    assert f == Faults(drop=0.05, corrupt=0.05, delay=0.2, disconnect=200)
    for bad in ("drop=1.5", "bogus=1", "delay=x", "drop"):
        with pytest.raises(InputError):
            parse_faults(bad)


# ---- the virtual firmware ----------------------------------------------------------------
@pytest.fixture
def firmware():
    env = world.load_environment("empty")
    fw = VirtualArne(SimulatedArne(env, env.starts[1], 0))
    assert [decode_frame(f) for f in fw.announce_boot()] == ["0 BOOT sim-0.1"]
    assert fw.announce_boot() == []  # once per power-up
    return fw


def _bodies(out):
    return [decode_frame(f) for _, f in out if f]


def test_repeated_seq_is_replayed_not_executed(firmware):
    first, _ = firmware.receive(encode_frame("5 MOVE 300"))
    pose = firmware.robot.true_pose.copy()
    again, _ = firmware.receive(encode_frame("5 MOVE 300"))
    assert _bodies(again) == _bodies(first)
    assert firmware.robot.moves == 1 and np.array_equal(firmware.robot.true_pose, pose)
    firmware.receive(encode_frame("6 MOVE 300"))
    assert firmware.robot.moves == 2


def test_firmware_answers(firmware):
    out, _ = firmware.receive(encode_frame("1 HELLO") + encode_frame("2 SCAN 20 1800 0")
                              + encode_frame("3 FLY 1") + encode_frame("4 MOVE") + b"junk\r\n")
    b = _bodies(out)
    assert b[0] == "1 ARNE 1 sim-0.1"
    assert [x.split()[1] for x in b[1:21]] == ["R"] * 20
    assert [int(x.split()[3]) for x in b[1:21]] == [i * 1800 for i in range(20)]
    assert b[21] == "2 SCANEND 20"
    assert b[22].startswith("3 ERR VERB") and b[23] == "4 ERR ARGS" and b[24] == "0 ERR CHK"
    assert firmware.robot.moves == 0


def test_blocked_move_bumps(firmware):
    # start 1 of 'empty' is 0.45 m from the south wall; drive 1 m backwards into it
    firmware.receive(encode_frame("1 TURN 9000"))
    out, _ = firmware.receive(encode_frame("2 MOVE -1000"))
    b = _bodies(out)
    assert b[0] == "0 BUMP" and b[1].startswith("2 ERR BLOCKED ")
    moved = int(b[1].split()[3])
    assert -400 < moved < -250
    y = firmware.robot.true_pose[1]
    assert 0.125 < y < 0.14  # stopped at the wall, a few mm short of contact


# ---- the client against a hostile robot ----------------------------------------------------
class _Scripted:
    """A robot on a TCP socket that wraps every answer in noise that must be ignored."""

    def __init__(self, fw):
        self.fw = fw
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.url = f"socket://127.0.0.1:{self.sock.getsockname()[1]}"
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        conn, _ = self.sock.accept()
        self.sock.close()
        with conn:
            while True:
                data = conn.recv(4096)
                if not data:
                    return
                out, _ = self.fw.receive(data)
                for _, frame in out:
                    seq = decode_frame(frame).split()[0]
                    noise = [f"{seq} R 0 0 5*00\r\n".encode(),  # bad checksum
                             b"\x00\xfe\xff\x80 binary\r\n",
                             b"Q" * 300 + b"\r\n",  # over-long
                             encode_frame(f"{seq} WOBBLE 3"),  # unknown verb, good checksum
                             encode_frame(f"{int(seq) + 7} MOVED 1")]  # someone else's seq
                    conn.sendall(b"".join(noise) + frame)


def test_client_ignores_garbage(firmware):
    env = world.load_environment("empty")
    twin = SimulatedArne(env, env.starts[1], 0)
    robot = _Scripted(firmware)
    with ArneLink(robot.url, FAST) as lk:
        assert lk.connect() == "sim-0.1"
        r = LinkRobot(lk)
        got = [r.scan(20, np.pi / 10, 0.0), r.move(0.3), r.turn(0.5), r.scan(20, np.pi / 10, 0)]
        want = [twin.scan(20, np.pi / 10, 0.0), twin.move(0.3), twin.turn(0.5),
                twin.scan(20, np.pi / 10, 0)]
        assert lk.stats.errors > 0
    robot.thread.join(5)
    for g, w in zip(got[::3], want[::3], strict=True):
        np.testing.assert_array_equal(g.angles, w.angles)
        np.testing.assert_array_equal(g.ranges, w.ranges)
    assert got[1] == want[1] and got[2] == want[2]
    assert firmware.robot.moves == 2


def test_client_survives_faults_in_thread(firmware):
    env = world.load_environment("empty")
    twin = SimulatedArne(env, env.starts[1], 0)
    firmware.faults = Faults(drop=0.2, corrupt=0.2, disconnect=40)
    srv = TcpServer(firmware)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    try:
        with ArneLink(srv.url, FAST) as lk:
            lk.connect()
            r = LinkRobot(lk)
            for _ in range(4):
                g, w = r.scan(20, np.pi / 10, 0.0), twin.scan(20, np.pi / 10, 0.0)
                np.testing.assert_array_equal(g.ranges, w.ranges)
                assert r.move(0.2) == twin.move(0.2)
            assert lk.stats.reconnects >= 1 and lk.stats.retries >= 1
        assert firmware.robot.moves == 4  # never a move executed twice
    finally:
        srv.running = False
        th.join(5)
        srv.close()


def test_ports_open_only_through_serial_for_url():
    with ArneLink("loop://", FAST) as lk:
        lk.open()
        assert lk._port.is_open
    with pytest.raises(serial.SerialException):
        ArneLink("/nonexistent/tty", FAST).open()
