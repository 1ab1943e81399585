"""A fault-injecting ARNE-class robot written from docs/arne-link.md alone.

It shares no code with ``thesis_lib.robot`` (framing, checksums, seq memory, STATUS
counters and BOOT are implemented here again from the protocol page), so the capture's
client is tested against the document, not against its own twin. The robot is a
deterministic toy: its answers depend on how many motions and scans it has executed, so a
command executed twice changes everything after it and shows in the trace.

Faults are keyed by ``(VERB, k)``, the k-th (0-based) execution of VERB; each fires once:
``reboot_after`` (execute it, lose the answer, power-cycle, send ``0 BOOT``),
``silent_reboot_after`` (the same, but the ``BOOT`` line is lost on the wire),
``drop_answer`` (execute it, lose the answer), ``disconnect_after`` (execute it, lose the
answer and close the connection). ``successor`` replaces the robot by another device
after a disconnect (a different robot behind the same address).
"""

from __future__ import annotations

import math
import socket
import threading
import time


def xor_hex(body: str) -> str:
    x = 0
    for ch in body.encode("ascii"):
        x ^= ch
    return f"{x:02X}"


def frame(body: str) -> bytes:
    return f"{body}*{xor_hex(body)}\r\n".encode("ascii")


def unframe(line: bytes) -> str | None:
    """The body of a good frame, else None (discarded whole, as the page says)."""
    line = line.rstrip(b"\n").rstrip(b"\r")
    if len(line) + 2 > 200 or b"*" not in line:
        return None
    body, _, hh = line.rpartition(b"*")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        return None
    return text if hh.decode("ascii", "replace") == xor_hex(text) else None


class FaultRobot:
    """The firmware: one host at a time on a loopback TCP port."""

    FIRMWARE = "fault-1"

    def __init__(self, *, counters: bool = True, announce_boot: bool = True):
        self.counters = counters
        self.x = 1000.0  # mm
        self.y = 1000.0
        self.heading = 0  # cdeg
        self.motions = 0  # motions executed (ever, across reboots: the body keeps moving)
        self.scans = 0
        self.log: list[tuple] = []  # every execution: (seq, verb, args, answer bodies)
        self.reboot_after: set[int] = set()
        self.silent_reboot_after: set[int] = set()
        self.drop_answer: set[int] = set()
        self.disconnect_after: set[int] = set()
        self.successor: FaultRobot | None = None
        self.announce = announce_boot
        self._power_up()
        self.boot_pending = announce_boot

    def _power_up(self) -> None:
        self.last_seq: int | None = None
        self.last_answer: list[str] = []
        self.executed = 0
        self.t0 = time.monotonic()

    @property
    def motion_log(self) -> list[tuple]:
        return [e for e in self.log if e[1] in ("MOVE", "TURN")]

    # ---- commands ------------------------------------------------------------------------
    def execute(self, seq: int, verb: str, args: list[str]) -> list[str]:
        self.executed += 1
        try:
            nums = [int(a) for a in args]
        except ValueError:
            return [f"{seq} ERR ARGS"]
        if verb == "HELLO":
            out = [f"{seq} ARNE 1 {self.FIRMWARE}"]
        elif verb == "STATUS":
            up = int((time.monotonic() - self.t0) * 1000)
            out = [f"{seq} STATUS 7400 0" + (f" {self.executed} {up}" if self.counters else "")]
        elif verb == "MOVE" and len(nums) == 1:
            mm = nums[0]
            measured = mm + (self.motions % 3) * (1 if mm > 0 else -1 if mm < 0 else 0)
            a = math.radians(self.heading / 100.0)
            self.x += measured * math.cos(a)
            self.y += measured * math.sin(a)
            self.motions += 1
            out = [f"{seq} MOVED {measured}"]
        elif verb == "TURN" and len(nums) == 1:
            measured = nums[0] + (self.motions % 5) - 2
            self.heading = (self.heading + measured) % 36000
            self.motions += 1
            out = [f"{seq} TURNED {measured}"]
        elif verb == "SCAN" and len(nums) == 3:
            n, step, start = nums
            out = []
            for i in range(n):
                cm = 25 + (int(self.x) // 9 * 31 + int(self.y) // 9 * 17
                           + self.heading // 100 * 13 + i * 37 + self.scans * 11) % 200
                out.append(f"{seq} R {i} {start + i * step} {cm}")
            out.append(f"{seq} SCANEND {n}")
            self.scans += 1
        else:
            out = [f"{seq} ERR VERB"]
        self.log.append((seq, verb, tuple(nums), tuple(out)))
        return out

    def answer(self, body: str) -> tuple[list[str], str | None]:
        """(lines to send, fault that fired or None) for one good frame."""
        parts = body.split(" ")
        if len(parts) < 2 or not parts[0].isdigit() or parts[0] == "0":
            return ["0 ERR ARGS"], None
        seq = int(parts[0])
        if seq == self.last_seq:
            return list(self.last_answer), None  # "Retries are safe": the stored answer
        out = self.execute(seq, parts[1], parts[2:])
        self.last_seq, self.last_answer = seq, out
        key = (parts[1], sum(1 for e in self.log if e[1] == parts[1]) - 1)
        for name in ("reboot_after", "silent_reboot_after", "drop_answer", "disconnect_after"):
            faults = getattr(self, name)
            if key in faults:
                faults.discard(key)
                if name in ("reboot_after", "silent_reboot_after"):
                    self._power_up()  # the answer is lost, the seq forgotten
                    return ([f"0 BOOT {self.FIRMWARE}"] if name == "reboot_after" else []), name
                return [], name
        return out, None


class RobotServer:
    """Serves a :class:`FaultRobot` (and its successors) on 127.0.0.1; ``url`` to open."""

    def __init__(self, robot: FaultRobot):
        self.robot = robot
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.sock.settimeout(0.02)
        self.url = f"socket://127.0.0.1:{self.sock.getsockname()[1]}"
        self.running = True
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def __enter__(self) -> RobotServer:
        return self

    def __exit__(self, *exc) -> None:
        self.running = False
        self.thread.join(5)
        self.sock.close()

    def _serve(self) -> None:
        while self.running:
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            with conn:
                self._session(conn)

    def _session(self, conn: socket.socket) -> None:
        conn.settimeout(0.02)
        r = self.robot
        buf = b""
        while self.running:
            try:
                data = conn.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            if r.boot_pending:
                # power-up: the boot line answers the first bytes the host sends, which the
                # booting firmware does not hear (the host sends again). Sent at connect
                # time instead, it races the host's flush of its input when it opens the
                # port, and is lost now and then.
                r.boot_pending = False
                conn.sendall(frame(f"0 BOOT {r.FIRMWARE}"))
                continue
            buf += data
            while b"\n" in buf:
                line, _, buf = buf.partition(b"\n")
                body = unframe(line)
                if body is None:
                    conn.sendall(frame("0 ERR CHK"))
                    continue
                lines, fault = r.answer(body)
                if lines:
                    conn.sendall(b"".join(frame(x) for x in lines))
                if fault == "disconnect_after":
                    if r.successor is not None:
                        self.robot = r.successor
                    try:
                        conn.shutdown(socket.SHUT_RDWR)
                    except OSError:
                        pass
                    return
