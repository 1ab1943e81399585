"""The virtual ARNE: a :class:`~thesis_lib.robot.arne.SimulatedArne` behind the ARNE link.

It answers the protocol of ``docs/arne-link.md`` on a pseudo-terminal or a loopback TCP
port, with the fault injection of ``--faults`` (cli.md): lost frames, flipped bytes, late
answers, pulled cables and power cycles. The robot's randomness lives in the robot; the
faults draw from their own Generator, so faults never change the readings.

A pty link is offered through a symlink that always points at the current pty: a
``disconnect`` closes the pty (the host sees an I/O error, as when a USB cable is pulled)
and makes a new one behind the same path, as a USB adapter reappearing would.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import tempfile
import time
import tty
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from thesis_lib.errors import InputError
from thesis_lib.robot.arne import FIRMWARE, SimulatedArne
from thesis_lib.robot.link import (
    MAX_SEQ,
    PROTOCOL_VERSION,
    FrameError,
    LineBuffer,
    Message,
    decode_frame,
    encode_frame,
    parse_body,
)

LOOPBACK = ("127.0.0.1", "localhost", "::1")


@dataclass(frozen=True)
class Faults:
    """Fault injection of ``--faults`` (cli.md); all off by default."""

    drop: float = 0.0  # probability of losing each outgoing frame
    corrupt: float = 0.0  # probability of flipping one byte of an outgoing frame
    delay: float = 0.0  # s: every answer goes out this late
    disconnect: int = 0  # close the link after every N outgoing frames (0: never)
    reset: int = 0  # power-cycle after every N outgoing frames: '0 BOOT', seq forgotten


def parse_faults(spec: str | None) -> Faults:
    """``drop=P,corrupt=P,delay=S,disconnect=N,reset=N`` (any subset) as :class:`Faults`."""
    if not spec:
        return Faults()
    vals: dict = {}
    for item in spec.split(","):
        name, eq, value = item.strip().partition("=")
        if not eq or name not in Faults.__dataclass_fields__:
            raise InputError(f"expected name=value with name one of drop, corrupt, delay, "
                             f"disconnect, reset; got {item!r}", field="--faults")
        try:
            v = int(value) if name in ("disconnect", "reset") else float(value)
        except ValueError:
            raise InputError(f"{name}: not a number: {value!r}", field="--faults") from None
        if name in ("drop", "corrupt") and not 0.0 <= v < 1.0:
            raise InputError(f"{name} must be a probability in [0, 1)", field="--faults")
        if v < 0:
            raise InputError(f"{name} must not be negative", field="--faults")
        vals[name] = v
    return Faults(**vals)


class VirtualArne:
    """The firmware: frames in, frames out, with stored answers and injected faults.

    Transport-free: :meth:`receive` takes bytes from the host and returns the frames to
    send (already faulted) and whether the link must now be closed.
    """

    def __init__(self, robot: SimulatedArne, faults: Faults | None = None, fault_seed: int = 0):
        self.robot = robot
        self.faults = faults or Faults()
        self.rng = np.random.default_rng(np.random.SeedSequence([0xFA17, int(fault_seed)]))
        self.lines = LineBuffer()
        self.last_seq: int | None = None
        self.last_answer: list[str] = []
        self.sent = 0  # outgoing frames so far (for disconnect= and reset=)
        self.executed = 0  # commands executed (not replayed)
        self.replayed = 0
        self.rejected = 0  # frames answered with ERR CHK
        self._closing = False
        self.boot_pending = True  # powered up: '0 BOOT' goes out before anything else
        self._power_up()

    def _power_up(self) -> None:
        """Power-up (or a power cycle): the seq memory and the counters start again."""
        self.last_seq, self.last_answer = None, []
        self.since_boot = 0  # STATUS's EXECUTED: commands executed since power-up
        self.booted_at = time.monotonic()

    # ---- the protocol --------------------------------------------------------------------
    def boot_lines(self) -> list[str]:
        return [f"0 BOOT {FIRMWARE}"]

    def announce_boot(self) -> list[bytes]:
        """The ``0 BOOT`` frame if the power-up was not announced yet (once per power-up).

        A line sent before the host listens is lost (pyserial empties its input when it
        opens a port, a socket:// one too), so on every transport :meth:`receive` answers
        the first bytes after power-up with the boot line and drops them, as a robot that
        is still booting would; the host sends its frame again.
        """
        if not self.boot_pending:
            return []
        self.boot_pending = False
        self.sent += 1
        return [encode_frame(self.boot_lines()[0])]

    def handle(self, body: str) -> tuple[list[str], list[str]]:
        """(answer lines, unsolicited lines) for one valid body."""
        try:
            msg = parse_body(body)
        except FrameError:
            return [], ["0 ERR ARGS malformed command"]
        if msg.seq == 0:
            return [], ["0 ERR ARGS seq 0 is the robot's"]
        if msg.seq == self.last_seq and self.last_answer:
            self.replayed += 1
            return list(self.last_answer), []
        extra: list[str] = []
        self.since_boot += 1
        answer = self._execute(msg, extra)
        self.executed += 1
        self.last_seq, self.last_answer = msg.seq, answer
        return answer, extra

    def _execute(self, msg: Message, extra: list[str]) -> list[str]:
        s, r, p = msg.seq, self.robot, self.robot.params
        try:
            if msg.verb == "HELLO":
                return [f"{s} ARNE {PROTOCOL_VERSION} {FIRMWARE}"]
            if msg.verb == "STATUS":
                up = int((time.monotonic() - self.booted_at) * 1000)
                return [f"{s} STATUS 7200 0 {self.since_boot} {up}"]
            if msg.verb == "MOVE":
                self._nargs(msg, 1)
                (mm,) = msg.ints(1)
                if abs(mm) > p.max_move_mm:
                    return [f"{s} ERR RANGE MOVE at most {p.max_move_mm} mm"]
                measured, bumped = r.move_mm(mm)
                if bumped:
                    extra.append("0 BUMP")
                    return [f"{s} ERR BLOCKED {measured}"]
                return [f"{s} MOVED {measured}"]
            if msg.verb == "TURN":
                self._nargs(msg, 1)
                (cdeg,) = msg.ints(1)
                if abs(cdeg) > p.max_turn_cdeg:
                    return [f"{s} ERR RANGE TURN at most {p.max_turn_cdeg}"]
                return [f"{s} TURNED {r.turn_cdeg(cdeg)}"]
            if msg.verb == "SCAN":
                self._nargs(msg, 3)
                n, step, start = msg.ints(3)
                if not 1 <= n <= p.max_readings or abs(step) > 36000 or abs(start) > 36000:
                    return [f"{s} ERR RANGE SCAN 1..{p.max_readings} readings"]
                out = [f"{s} R {i} {c} {cm}" for i, (c, cm) in
                       enumerate(r.scan_cdeg(n, step, start))]
                return out + [f"{s} SCANEND {n}"]
        except FrameError:
            return [f"{s} ERR ARGS"]
        return [f"{s} ERR VERB {msg.verb[:20]}"]

    @staticmethod
    def _nargs(msg: Message, n: int) -> None:
        if len(msg.args) != n:
            raise FrameError("wrong number of arguments")

    # ---- bytes in, bytes out -------------------------------------------------------------
    def receive(self, data: bytes) -> tuple[list[tuple[float, bytes]], bool]:
        """Bytes from the host -> ([(delay s, frame bytes)], close the link now?).

        A ``disconnect`` fault closes the link right after its N-th frame: the rest of
        that answer is lost on the wire (the robot has it stored for a resend).
        """
        out: list[tuple[float, bytes]] = []
        self._closing = False
        if self.boot_pending:  # the first bytes after power-up: booting, not listening
            return [(0.0, f) for f in self.announce_boot()], False
        before = self.lines.overlong
        lines = self.lines.feed(data)
        for _ in range(self.lines.overlong - before):
            self.rejected += 1
            out += self._emit(["0 ERR CHK"], 0.0)
        for line in lines:
            if self._closing:
                break
            try:
                body = decode_frame(line)
            except FrameError:
                self.rejected += 1
                out += self._emit(["0 ERR CHK"], 0.0)
                continue
            answer, extra = self.handle(body)
            out += self._emit(extra + answer, self.faults.delay)
        if self._closing:
            self.lines.clear()
        return out, self._closing

    def _emit(self, bodies: list[str], delay: float) -> list[tuple[float, bytes]]:
        out = []
        f = self.faults
        for i, body in enumerate(bodies):
            if self._closing:
                break
            frame = encode_frame(body)
            self.sent += 1
            u = self.rng.random(3)
            if u[0] < f.drop:
                frame = b""
            elif u[1] < f.corrupt:
                k = int(u[2] * len(frame)) % len(frame)
                flip = int(self.rng.integers(1, 256))
                frame = frame[:k] + bytes([frame[k] ^ flip]) + frame[k + 1:]
            out.append((delay if i == 0 else 0.0, frame))
            if f.reset and self.sent % f.reset == 0:
                # a power cycle: the rest of this answer is never sent, the seq forgotten
                self._power_up()
                out.append((0.0, encode_frame(self.boot_lines()[0])))
                break
            if f.disconnect and self.sent % f.disconnect == 0:
                self._closing = True
        return out


class _Transport:
    """Common loop: read host bytes, answer, apply delays and disconnects."""

    def __init__(self, firmware: VirtualArne):
        self.fw = firmware
        self.running = True

    def _serve_chunk(self, data: bytes) -> bool:
        """Handle host bytes; False if the link was closed by a disconnect fault."""
        out, close = self.fw.receive(data)
        for delay, frame in out:
            if delay:
                time.sleep(delay)
            if frame:
                self._send(frame)
        if close:
            self._disconnect()
            return False
        return True


class PtyServer(_Transport):
    """The virtual robot on a pseudo-terminal, reached through a stable symlink."""

    def __init__(self, firmware: VirtualArne, link_path: str | Path | None = None):
        super().__init__(firmware)
        if link_path is None:
            self._dir = tempfile.mkdtemp(prefix="virtual-arne-")
            link_path = Path(self._dir) / "tty"
        else:
            self._dir = None
        self.path = Path(link_path)
        self.master = self.slave = None
        self._new_pty()

    @property
    def url(self) -> str:
        return str(self.path)

    def _new_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing, before any host opens it
        os.set_blocking(master, False)
        tmp = self.path.with_name(self.path.name + ".new")
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.path)
        old = (self.master, self.slave)
        self.master, self.slave = master, slave  # the slave stays open: no EIO when a host leaves
        for fd in old:
            if fd is not None:
                os.close(fd)
        self.fw.lines.clear()

    def _disconnect(self) -> None:
        self._new_pty()

    def _send(self, frame: bytes) -> None:
        try:
            os.write(self.master, frame)
        except BlockingIOError:
            pass  # nobody reading and the buffer is full: the bytes are lost, as on a wire

    def serve_forever(self) -> None:
        while self.running:
            r, _, _ = select.select([self.master], [], [], 0.2)
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EIO):
                    time.sleep(0.01)
                    continue
                raise
            if data:
                self._serve_chunk(data)

    def close(self) -> None:
        self.running = False
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None
        if self.path.is_symlink():
            self.path.unlink()
        if self._dir is not None:
            os.rmdir(self._dir)


class TcpServer(_Transport):
    """The virtual robot on a loopback TCP port (``socket://127.0.0.1:PORT``)."""

    def __init__(self, firmware: VirtualArne, host: str = "127.0.0.1", port: int = 0):
        super().__init__(firmware)
        if host not in LOOPBACK:
            raise InputError(f"the virtual robot listens only on loopback, not {host!r}",
                             field="--listen")
        fam = socket.AF_INET6 if host == "::1" else socket.AF_INET
        self.sock = socket.socket(fam, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.sock.listen(2)
        self.host, self.port = host, self.sock.getsockname()[1]
        self.conn: socket.socket | None = None

    @property
    def url(self) -> str:
        return f"socket://{self.host}:{self.port}"

    def _send(self, frame: bytes) -> None:
        if self.conn is None:
            return
        try:
            self.conn.sendall(frame)
        except OSError:
            self._drop_conn()

    def _drop_conn(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
        self.conn = None
        self.fw.lines.clear()

    def _disconnect(self) -> None:
        if self.conn is not None:
            try:
                self.conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self._drop_conn()

    def serve_forever(self) -> None:
        while self.running:
            socks = [self.sock] + ([self.conn] if self.conn is not None else [])
            r, _, _ = select.select(socks, [], [], 0.2)
            if self.sock in r:
                conn, _ = self.sock.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._drop_conn()  # one host at a time: the newest wins
                self.conn = conn
                continue
            if self.conn is not None and self.conn in r:
                try:
                    data = self.conn.recv(4096)
                except OSError:
                    data = b""
                if not data:
                    self._drop_conn()
                    continue
                self._serve_chunk(data)

    def close(self) -> None:
        self.running = False
        self._drop_conn()
        self.sock.close()


def make_server(listen: str, firmware: VirtualArne):
    """``pty`` or ``tcp://127.0.0.1:PORT`` (PORT 0: any free port) -> a server."""
    if listen == "pty":
        return PtyServer(firmware)
    if listen.startswith("pty:"):
        return PtyServer(firmware, listen[4:])
    if listen.startswith("tcp://"):
        host, _, port = listen[6:].rpartition(":")
        host = host.strip("[]")
        if not port.isdigit() or int(port) > 65535:
            raise InputError(f"expected tcp://127.0.0.1:PORT, got {listen!r}", field="--listen")
        return TcpServer(firmware, host or "127.0.0.1", int(port))
    raise InputError(f"expected 'pty' or 'tcp://127.0.0.1:PORT', got {listen!r}",
                     field="--listen")


__all__ = ["Faults", "parse_faults", "VirtualArne", "PtyServer", "TcpServer", "make_server",
           "MAX_SEQ"]
