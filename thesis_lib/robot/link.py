"""The ARNE link (``docs/arne-link.md``): framing, checksums, units, and the host's client.

Pure parts first (frames, bodies, protocol units), then :class:`ArneLink`, the host side:
sequence numbers, timeouts and resending the same frame (safe: the robot replays its
stored answer for a repeated seq and never executes a command twice), ports opened only
with :func:`serial.serial_for_url` (a device, a pty, ``socket://``, ``loop://``,
``spy://``), waiting for a robot that resets when its port opens, and surviving a pulled
cable: after a :class:`serial.SerialException` it closes the port, backs off, reopens, and
sends the pending frame again with the same seq. :class:`LinkRobot` puts the robot
interface of :mod:`thesis_lib.robot.arne` on top, in metres and radians.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import serial

try:  # POSIX: pyserial lets termios.error (EIO from a vanished pty) through flush()
    import termios

    _PORT_ERRORS: tuple = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover -- Windows
    _PORT_ERRORS = (serial.SerialException, OSError)

from thesis_lib.robot.arne import MoveResult, ScanResult
from thesis_lib.robot.units import (  # noqa: F401 -- re-exported: the protocol's units
    NO_ECHO_CM,
    cdeg_to_rad,
    cm_to_range,
    m_to_mm,
    mm_to_m,
    rad_to_cdeg,
    range_to_cm,
)

# ---- protocol constants (docs/arne-link.md) ----------------------------------------------
PROTOCOL_VERSION = 1
MAX_FRAME = 200  # bytes, a whole frame with its line ending
MAX_SEQ = 65535
DEFAULT_BAUD = 115200
HOST_VERBS = ("HELLO", "MOVE", "TURN", "SCAN", "STATUS")
ROBOT_VERBS = ("ARNE", "MOVED", "TURNED", "R", "SCANEND", "STATUS", "BOOT", "BUMP", "ERR")
ERROR_CODES = ("CHK", "BUSY", "RANGE", "VERB", "ARGS", "BLOCKED")
_BODY_CHARS = frozenset(range(0x20, 0x7F)) - {ord("*")}


class FrameError(ValueError):
    """A frame that must be discarded whole (bad checksum, not ASCII, too long, malformed)."""


class LinkError(RuntimeError):
    """The link could not be kept up (the robot stopped answering, or the port is gone)."""


class RobotError(RuntimeError):
    """The robot refused a command (``ERR RANGE``, ``ERR VERB``, ``ERR ARGS``)."""


class RebootError(LinkError):
    """The robot rebooted, or another device answers under its name, at a moment when the
    host cannot prove what it did (docs/arne-link.md, "After a BOOT").

    ``unverified`` is True when the last record written (a motion's) may be false: it must
    be removed from the trace before the ``end`` record is written.
    """

    def __init__(self, message: str, *, unverified: bool = False):
        super().__init__(message)
        self.unverified = unverified


class _Reseq(Exception):  # noqa: N818
    """The robot answered our seq with another command's stored answer: use a new seq."""


class Interrupted(Exception):  # noqa: N818 -- a request, not a failure
    """The user asked to stop (Ctrl-C, SIGTERM) while the link was waiting."""


# ---- framing -----------------------------------------------------------------------------
def checksum(body: str) -> str:
    """Two upper-case hex digits: the XOR of every byte of ``body``.

    >>> checksum("1 HELLO")
    '53'
    """
    x = 0
    for b in body.encode("ascii"):
        x ^= b
    return f"{x:02X}"


def encode_frame(body: str) -> bytes:
    """``BODY*HH\\r\\n`` as bytes; refuses a body that could not travel."""
    raw = body.encode("ascii")
    if any(b not in _BODY_CHARS for b in raw):
        raise ValueError(f"a body must be printable ASCII without '*': {body!r}")
    frame = raw + b"*" + checksum(body).encode() + b"\r\n"
    if len(frame) > MAX_FRAME:
        raise ValueError(f"frame longer than {MAX_FRAME} bytes")
    return frame


def decode_frame(line: bytes) -> str:
    """The body of one received line (with or without its line ending).

    Raises :class:`FrameError` for anything that must be discarded whole: longer than
    200 bytes, not printable ASCII, no ``*HH``, or a checksum that does not match.
    """
    if len(line) > MAX_FRAME:
        raise FrameError("longer than 200 bytes")
    if line.endswith(b"\n"):
        line = line[:-1]
    if line.endswith(b"\r"):
        line = line[:-1]
    star = line.rfind(b"*")
    if star < 0 or len(line) - star != 3:
        raise FrameError("no *HH checksum")
    raw, hh = line[:star], line[star + 1:]
    if any(b not in _BODY_CHARS for b in raw):
        raise FrameError("not printable ASCII")
    body = raw.decode("ascii")
    try:
        want = hh.decode("ascii")
    except UnicodeDecodeError:
        raise FrameError("not ASCII") from None
    if want != checksum(body):
        raise FrameError("bad checksum")
    return body


@dataclass(frozen=True)
class Message:
    """A parsed body: ``SEQ VERB [ARG ...]``."""

    seq: int
    verb: str
    args: tuple[str, ...] = ()

    def ints(self, n: int) -> tuple[int, ...]:
        """The first ``n`` arguments as integers (FrameError if they are not)."""
        if len(self.args) < n:
            raise FrameError(f"{self.verb}: expected {n} arguments")
        try:
            return tuple(int(a) for a in self.args[:n])
        except ValueError:
            raise FrameError(f"{self.verb}: arguments must be integers") from None


def parse_body(body: str) -> Message:
    """Split a body into seq, verb and arguments; FrameError if it is not well formed."""
    parts = body.split(" ")
    if len(parts) < 2 or any(p == "" for p in parts):
        raise FrameError("expected 'SEQ VERB [ARG ...]' separated by single spaces")
    if not parts[0].isdigit():
        raise FrameError("seq is not a number")
    seq = int(parts[0])
    if seq > MAX_SEQ:
        raise FrameError("seq out of range")
    return Message(seq, parts[1], tuple(parts[2:]))


def next_seq(seq: int) -> int:
    """The seq after ``seq``: 1..65535, wrapping to 1."""
    return 1 if seq >= MAX_SEQ else seq + 1


class LineBuffer:
    """Split a byte stream into lines, discarding over-long ones whole.

    ``feed(data)`` returns the complete lines it finished (each with its ``\\n``) and
    counts discarded over-long lines in ``overlong``.
    """

    def __init__(self, limit: int = MAX_FRAME):
        self.limit = limit
        self._buf = bytearray()
        self._skipping = False
        self.overlong = 0

    def feed(self, data: bytes) -> list[bytes]:
        out = []
        start = 0
        while True:
            nl = data.find(b"\n", start)
            if nl < 0:
                rest = data[start:]
                if not self._skipping:
                    self._buf += rest
                    if len(self._buf) > self.limit:
                        self._buf.clear()
                        self._skipping = True
                        self.overlong += 1
                return out
            piece = data[start:nl + 1]
            start = nl + 1
            if self._skipping:
                self._skipping = False
                continue
            self._buf += piece
            line = bytes(self._buf)
            self._buf.clear()
            if len(line) > self.limit:
                self.overlong += 1
                continue
            out.append(line)

    def clear(self) -> None:
        self._buf.clear()
        self._skipping = False


# ---- the host's client -------------------------------------------------------------------
@dataclass(frozen=True)
class LinkParams:
    """How the host waits for and retries an ARNE-class robot (not in the thesis).

    ``timeout`` is the wait for the quickest answer; the robot works before it answers, so
    each command gets an allowance for the work too (ARNE-class speeds: 0.1 m/s, about
    30 deg/s, 0.3 s a sonar reading), scaled by ``work_allowance`` (0 for a robot that
    answers at once, like the virtual one).
    """

    baudrate: int = DEFAULT_BAUD  # docs/arne-link.md: 115200 8N1
    timeout: float = 1.0  # s before a frame is sent again
    work_allowance: float = 1.0  # scale of the per-command allowances below
    move_time: float = 10.0  # s per metre driven (0.1 m/s)
    turn_time: float = 2.0  # s per radian turned (about 30 deg/s)
    reading_time: float = 0.3  # s per sonar reading (pivot step and ping)
    attempts: int = 30  # sends of one frame before the link counts as lost
    boot_timeout: float = 5.0  # s to wait for a robot that resets when its port opens
    backoff: tuple[float, ...] = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)  # s between reopen attempts
    reconnect_timeout: float = 30.0  # s of failed reopening before the link counts as lost
    poll: float = 0.02  # s: the port's read timeout, how often waits check for Ctrl-C


@dataclass
class LinkStats:
    """What the link survived: bad frames, resends, reopened ports, robot resets."""

    errors: int = 0  # discarded frames (checksum, garbage, over-long, unknown verb, stale)
    retries: int = 0  # frames sent again (timeout, ERR CHK, reset)
    reconnects: int = 0  # ports closed and reopened after a SerialException
    resets: int = 0  # reboots seen ('0 BOOT' after the first answer, counters gone back)
    bumps: int = 0  # '0 BUMP' lines
    checks: int = 0  # STATUS checks of the robot's counters (after a retried motion etc.)

    def as_dict(self) -> dict:
        return {"errors": self.errors, "retries": self.retries,
                "reconnects": self.reconnects, "resets": self.resets, "bumps": self.bumps,
                "checks": self.checks}


@dataclass(frozen=True)
class Status:
    """A ``STATUS`` answer; ``executed`` and ``uptime_ms`` are the optional counters."""

    battery_mv: int
    busy: bool
    executed: int | None = None  # commands executed since the robot booted (this one too)
    uptime_ms: int | None = None  # milliseconds since the robot booted


def parse_status(args: tuple[str, ...]) -> Status:
    """``BATTERY_MV BUSY [EXECUTED UPTIME_MS]`` (FrameError if malformed)."""
    m = Message(0, "STATUS", args)
    mv, busy = m.ints(2)
    if busy not in (0, 1):
        raise FrameError("STATUS: BUSY must be 0 or 1")
    if len(args) >= 4:
        executed, uptime = m.ints(4)[2:]
        if executed < 0 or uptime < 0:
            raise FrameError("STATUS: counters must not be negative")
        return Status(mv, bool(busy), executed, uptime)
    return Status(mv, bool(busy))


@dataclass
class Answer:
    """The answer to one command: its verb and arguments, or its R lines for a scan."""

    seq: int
    verb: str
    args: tuple[str, ...] = ()
    readings: dict[int, tuple[int, int]] = field(default_factory=dict)  # I -> (CDEG, CM)


MOTION_VERBS = ("MOVE", "TURN")


class _Boot(Exception):  # noqa: N818 -- a signal inside the client, not a failure
    """A ``0 BOOT`` line that is not the power-up of a freshly opened capture."""


class ArneLink:
    """The host end of the ARNE link.

    Parameters
    ----------
    url : str
        Any pyserial URL: ``/dev/ttyUSB0``, a pty path, ``socket://127.0.0.1:PORT``,
        ``loop://``, ``spy://...``.
    params : LinkParams
    first_seq : int
        The seq of the first command (a resumed capture continues the old numbering, so
        a command cut off by a crash is sent again with its own seq and not repeated).
    stop : threading.Event, optional
        Set it (from a signal handler) to make any wait raise :class:`Interrupted`.
    fresh : bool
        True for a new capture: a ``0 BOOT`` before the first answer is the robot's
        power-up (or its reset when the port opened). False for ``--resume``: any
        ``BOOT`` is a reboot.
    expected : int, optional
        (``--resume``) the robot's ``EXECUTED`` counter after the last recorded command;
        the first check accepts up to two more (commands cut off by the crash).

    Reboots (docs/arne-link.md, "After a BOOT"): a ``BOOT`` while a motion is unanswered
    is never answered by sending the motion again; a motion answered only after resends
    or a reconnect, any reconnect, and a resume are checked with ``STATUS`` counters
    (:meth:`verify`) before the capture goes on.
    """

    def __init__(self, url: str, params: LinkParams | None = None, *, first_seq: int = 1,
                 stop: threading.Event | None = None, on_event=None, fresh: bool = True,
                 expected: int | None = None):
        self.url = url
        self.params = params or LinkParams()
        self.seq = (first_seq - 1) if first_seq > 1 else MAX_SEQ  # the last seq used
        self.stop = stop or threading.Event()
        self.stats = LinkStats()
        self.firmware: str | None = None
        self._port = None
        self._lines = LineBuffer()
        self._answered = False
        self._opened_at: float | None = None
        self._on_event = on_event or (lambda kind: None)
        self._expect_boot = fresh  # a BOOT now is the power-up, not a reboot
        self.boot_seen = False  # the power-up BOOT came on this capture's first connect
        self.expected = expected  # the robot's EXECUTED counter as the host expects it
        self._slack = 2 if expected is not None else 0
        self.verify_needed = not fresh  # a resumed capture checks the robot first
        self._unverified_motion = False  # a motion answered after resends or a reconnect
        self.counters: bool | None = None  # does the robot report STATUS counters?
        # a resumed capture's first command may have been sent before the crash: its first
        # send here counts as a second one (a reboot meanwhile could make it run twice)
        self._sent_before = not fresh
        self.last_status: Status | None = None

    # ---- the port ------------------------------------------------------------------------
    def open(self) -> None:
        """Open the port (raises :class:`serial.SerialException` if it cannot)."""
        self._port = serial.serial_for_url(self.url, baudrate=self.params.baudrate,
                                           timeout=self.params.poll, write_timeout=2.0)
        self._lines.clear()
        self._opened_at = time.monotonic()

    def close(self) -> None:
        if self._port is not None:
            # pyserial's socket:// skips closing its socket when shutdown() fails on a
            # connection the peer already dropped: close it here too
            sock = getattr(self._port, "_socket", None)
            try:
                self._port.close()
            except Exception:  # noqa: BLE001 -- a dead port may fail to close; it is gone anyway
                pass
            if sock is not None:
                sock.close()
            self._port = None

    def __enter__(self) -> ArneLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _reopen(self) -> None:
        """Close, back off, reopen, until it works or ``reconnect_timeout`` runs out."""
        self.close()
        self.stats.reconnects += 1
        self._on_event("reconnect")
        self.verify_needed = True  # the device behind the name may be another one now
        t_end = time.monotonic() + self.params.reconnect_timeout
        k = 0
        while True:
            self._sleep(self.params.backoff[min(k, len(self.params.backoff) - 1)])
            k += 1
            try:
                self.open()
                return
            except serial.SerialException as exc:
                if time.monotonic() > t_end:
                    raise LinkError(f"cannot reopen {self.url}: {exc}") from None

    def _sleep(self, s: float) -> None:
        if self.stop.wait(s):
            raise Interrupted

    # ---- commands ------------------------------------------------------------------------
    def connect(self, *, hello: bool = True) -> str | None:
        """Open the port and, with ``hello``, check the robot speaks version 1.

        Returns the robot's firmware token (None without ``hello``). A resumed capture
        connects without HELLO: a HELLO would take the seq of the command that may have
        been cut off, and the robot remembers only its last command.
        """
        if self._port is None:
            t_end = time.monotonic() + self.params.reconnect_timeout
            while True:
                try:
                    self.open()
                    break
                except serial.SerialException as exc:
                    if time.monotonic() > t_end:
                        raise LinkError(f"cannot open {self.url}: {exc}") from None
                    self._sleep(self.params.backoff[-1])
        if not hello:
            return None
        a = self.command("HELLO")
        if len(a.args) < 2 or a.args[0] != str(PROTOCOL_VERSION):
            raise LinkError(f"not an ARNE version {PROTOCOL_VERSION} robot: "
                            f"{' '.join((a.verb,) + a.args)}")
        self.firmware = a.args[1]
        return self.firmware

    def status(self) -> Status:
        """One ``STATUS`` command."""
        return parse_status(self.command("STATUS").args)

    def verify(self) -> Status:
        """Check with ``STATUS`` that the robot did not reboot and is the same device.

        Its ``EXECUTED`` counter must equal the host's count of the commands it executed
        (every new seq answered, ``ERR BUSY`` excepted; after a resume up to two more, the
        commands a crash cut off), and ``UPTIME_MS`` must not go back. The first check
        (or the first after a seen reboot) takes the counters as they are, unless a motion
        waits to be verified: then it cannot be proved and this raises. Raises
        :class:`RebootError` (``unverified`` when the last motion may be false). A robot
        that reports no counters cannot be checked (``counters`` is then False).
        """
        self.verify_needed = False
        motion, self._unverified_motion = self._unverified_motion, False
        st = self.status()
        self.stats.checks += 1
        if st.executed is None:
            self.counters = False
            return st
        self.counters = True
        if self.expected is None:
            if motion:
                raise RebootError("the robot rebooted while a motion was being sent again: "
                                  "it may have executed it twice; the trace ends before it",
                                  unverified=True)
        else:
            lo, hi = self.expected, self.expected + self._slack
            back = (self.last_status is not None and self.last_status.uptime_ms is not None
                    and st.uptime_ms < self.last_status.uptime_ms)
            if not lo <= st.executed <= hi or back:
                self.stats.resets += 1
                want = f"{lo}" if lo == hi else f"{lo}..{hi}"
                raise RebootError(
                    f"the robot at {self.url} reports {st.executed} commands executed and "
                    f"{st.uptime_ms} ms up, where {want} commands"
                    + (f" and at least {self.last_status.uptime_ms} ms" if back else "")
                    + " were expected: it rebooted, or another device answers under its "
                    "name" + ("; the last motion may have executed twice, so the trace ends "
                              "before it" if motion else ""), unverified=motion)
        self.expected, self._slack, self.last_status = st.executed, 0, st
        return st

    def _allowance(self, verb: str, args: tuple) -> float:
        p = self.params
        if verb == "MOVE":
            work = abs(args[0]) / 1000.0 * p.move_time
        elif verb == "TURN":
            work = abs(math.radians(args[0] / 100.0)) * p.turn_time
        elif verb == "SCAN":
            work = args[0] * p.reading_time
        else:
            work = 0.0
        return p.timeout + p.work_allowance * work

    def command(self, verb: str, *args: int) -> Answer:
        """Send one command and return its answer, resending the same frame as needed.

        The first command after the port opens waits up to ``boot_timeout`` for a robot
        that resets when its port opens (the frame is resent every ``timeout`` meanwhile).
        Raises :class:`RobotError` on ``ERR RANGE/VERB/ARGS``, :class:`LinkError` when
        the robot stops answering, :class:`RebootError` when it rebooted while a motion
        was unanswered, :class:`Interrupted` when ``stop`` is set.
        """
        while True:
            if self._drain():  # a reboot between commands: nothing was pending
                self._note_reboot()
            self.seq = next_seq(self.seq)
            try:
                answer = self._exchange(self.seq, verb, args)
            except _Reseq:
                # the robot remembers a *different* command under this seq (a host that
                # restarted without the trace's numbering): this one was not executed
                self.stats.errors += 1
                continue
            if answer.verb == "ERR" and answer.args[:1] == ("BUSY",):
                # refused, not executed: wait, then send it as a new command
                self._sleep(self.params.timeout)
                continue
            if self.expected is not None:
                self.expected += 1  # the robot executed it once (checked by verify())
            if answer.verb == "ERR" and answer.args[:1] != ("BLOCKED",):
                raise RobotError(f"robot refused '{verb} {' '.join(map(str, args))}': "
                                 f"{' '.join(answer.args)}")
            return answer

    def _note_reboot(self) -> None:
        self.stats.resets += 1
        self.expected = None  # the counters started again: the next check re-baselines
        self.last_status = None
        self.verify_needed = True
        self._on_event("reboot")

    def _drain(self) -> bool:
        """Read what has arrived unasked (between commands); True if it held a BOOT."""
        if self._port is None:
            return False
        boot = False
        try:
            while self._port.in_waiting:
                data = self._port.read(self._port.in_waiting)
                if not data:
                    break
                for line in self._lines.feed(data):
                    try:
                        msg = parse_body(decode_frame(line))
                    except FrameError:
                        self.stats.errors += 1
                        continue
                    if msg.seq == 0 and msg.verb == "BOOT" and not self._expect_boot:
                        boot = True
                    elif msg.seq == 0 and msg.verb == "BUMP":
                        self.stats.bumps += 1
                    else:
                        self.stats.errors += 1  # a late answer to an old seq
        except _PORT_ERRORS:
            pass  # found again by the next write, which reconnects
        return boot

    def _exchange(self, seq: int, verb: str, args: tuple) -> Answer:
        frame = encode_frame(" ".join([str(seq), verb, *map(str, args)]))
        what = f"'{verb} {' '.join(map(str, args))}'".replace(" '", "'")
        wait = self._allowance(verb, args)
        partial = Answer(seq, "")
        motion = verb in MOTION_VERBS
        sends = 0
        reconnected = self._sent_before  # counts as a resend, like one after a reconnect
        self._sent_before = False

        def twice() -> RebootError:
            return RebootError(f"the robot rebooted while {what} (seq {seq}) was being sent "
                               "again: it may have executed it twice, once or not at all; "
                               "the trace ends before it")

        def other() -> RebootError:
            return RebootError(f"a robot announced its boot after {self.url} was reopened "
                               f"(during {what}, seq {seq}): the robot restarted, or another "
                               "device answers under its name, so where it stands no longer "
                               "follows from the trace; the trace ends before it")

        while True:
            if self.stop.is_set():
                raise Interrupted
            # until the robot first answers, give it time to boot (it may reset on open)
            booting = not self._answered and self._opened_at is not None and (
                time.monotonic() < self._opened_at + self.params.boot_timeout)
            if sends >= self.params.attempts and not booting:
                raise LinkError(f"no answer to '{verb}' after {sends} sends")
            try:
                if self._port is None:
                    self._reopen()
                    reconnected = True
                    if self._drain():
                        raise _Boot
                if sends:
                    self.stats.retries += 1
                    self._on_event("retry")
                sends += 1
                self._port.write(frame)
                self._port.flush()
                got = self._await(partial, verb, wait)
            except _PORT_ERRORS:  # a pulled cable: close, back off, reopen, resend
                self._reopen()
                reconnected = True
                if self._drain():
                    self._note_reboot()
                    raise (twice() if motion else other()) from None
                continue
            except _Boot:
                self._note_reboot()
                if reconnected:  # a BOOT behind a reopened port: maybe another device
                    raise (twice() if motion and sends else other()) from None
                if not motion or sends == 0:
                    partial.readings.clear()  # a rebooted robot has forgotten its answers
                    continue  # and may have lost our frame: send it again
                if sends > 1 or reconnected:
                    raise twice() from None
                # sent once: never again. If its answer still comes, it ran exactly once.
                try:
                    got = self._await(partial, verb, wait)
                except (_Boot, *_PORT_ERRORS):
                    got = None
                if got is None:
                    raise RebootError(f"the robot rebooted while {what} (seq {seq}) was "
                                      "unanswered: it may or may not have moved; the trace "
                                      "ends before it") from None
            if got is not None:
                self._opened_at = None
                if motion and (sends > 1 or reconnected):
                    self._unverified_motion = True  # a silent reboot could have run it twice
                    self.verify_needed = True
                return got

    def _await(self, partial: Answer, verb: str, wait: float) -> Answer | None:
        """Read until the answer to ``partial.seq`` is complete (or a reason to resend)."""
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            if self.stop.is_set():
                raise Interrupted
            n = self._port.in_waiting
            data = self._port.read(max(1, n))
            if not data:
                continue
            before = self._lines.overlong
            lines = self._lines.feed(data)
            self.stats.errors += self._lines.overlong - before
            for line in lines:
                try:
                    msg = parse_body(decode_frame(line))
                except FrameError:
                    self.stats.errors += 1
                    self._on_event("error")
                    continue
                result = self._take(msg, partial, verb)
                if result == "resend":
                    return None
                if result == "done":
                    return partial
                if result == "progress":
                    deadline = max(deadline, time.monotonic() + self.params.timeout)
        return None

    def _take(self, msg: Message, partial: Answer, verb: str) -> str:
        """Fold one message into the pending answer: 'done', 'progress', 'resend' or ''.

        Raises :class:`_Boot` for a ``BOOT`` that is a reboot.
        """
        if msg.seq == 0:
            if msg.verb == "BOOT":
                if not self._expect_boot:
                    raise _Boot
                self.boot_seen = True  # the power-up of a robot we just opened
                partial.readings.clear()
                return "resend"  # a robot that just booted may have lost our frame
            if msg.verb == "BUMP":
                self.stats.bumps += 1
                return ""
            if msg.verb == "ERR" and msg.args[:1] == ("CHK",):
                self.stats.errors += 1  # our frame arrived damaged
                return "resend"
            self.stats.errors += 1
            return ""
        if msg.seq != partial.seq or msg.verb not in ROBOT_VERBS:
            self.stats.errors += 1  # stale (an old seq's answer, arriving late) or unknown
            return ""
        try:
            ok = self._fold(msg, partial, verb)
        except FrameError:
            self.stats.errors += 1
            return ""
        if ok == "done":
            self._answered = True
            self._expect_boot = False
        return ok

    def _fold(self, msg: Message, partial: Answer, verb: str) -> str:
        expect = {"HELLO": "ARNE", "MOVE": "MOVED", "TURN": "TURNED", "SCAN": "SCANEND",
                  "STATUS": "STATUS"}[verb]
        if msg.verb == "ERR":
            if not msg.args or msg.args[0] not in ERROR_CODES:
                raise FrameError("unknown error code")
            if msg.args[0] == "BLOCKED":
                if verb != "MOVE":
                    raise _Reseq
                Message(0, "x", msg.args[1:]).ints(1)
            partial.verb, partial.args = "ERR", msg.args
            return "done"
        if verb == "SCAN" and msg.verb == "R":
            i, cdeg, cm = msg.ints(3)
            if not 0 <= cm <= NO_ECHO_CM or i < 0:
                raise FrameError("reading out of range")
            partial.readings[i] = (cdeg, cm)
            return "progress"
        if verb != "SCAN" and msg.verb == "R":
            raise _Reseq
        if msg.verb != expect:
            if msg.verb in ("ARNE", "MOVED", "TURNED", "R", "SCANEND", "STATUS"):
                raise _Reseq
            raise FrameError(f"{msg.verb} does not answer {verb}")
        if verb in ("MOVE", "TURN"):
            msg.ints(1)
        if verb == "STATUS":
            parse_status(msg.args)
        if verb == "SCAN":
            (n,) = msg.ints(1)
            if set(partial.readings) != set(range(n)):
                return "resend"  # some R lines were lost: the robot replays them all
        if verb == "HELLO" and len(msg.args) < 2:
            raise FrameError("HELLO answer needs version and firmware")
        partial.verb, partial.args = msg.verb, msg.args
        return "done"


class LinkRobot:
    """The robot interface of :class:`thesis_lib.robot.arne.SimulatedArne`, over the link.

    Metres and radians in and out, converted to the protocol's integers exactly as the
    simulated robot converts them, so both give the same numbers.
    """

    true_pose = None  # a real robot does not know where it is

    def __init__(self, link: ArneLink, t0: float = 0.0):
        self.link = link
        self._t_start = time.monotonic() - t0

    def clock(self) -> float:
        """Seconds since the run began (wall time; a resumed run carries on its ``t``)."""
        return time.monotonic() - self._t_start

    def move(self, distance: float) -> MoveResult:
        a = self.link.command("MOVE", m_to_mm(distance))
        if a.verb == "ERR":
            return MoveResult(mm_to_m(int(a.args[1])), True)
        return MoveResult(mm_to_m(int(a.args[0])), False)

    def turn(self, angle: float) -> float:
        a = self.link.command("TURN", rad_to_cdeg(angle))
        return cdeg_to_rad(int(a.args[0]))

    def scan(self, n: int, step: float, start: float) -> ScanResult:
        a = self.link.command("SCAN", int(n), rad_to_cdeg(step), rad_to_cdeg(start))
        if self.link.verify_needed:  # before the scan is recorded: the same robot, no reboot
            self.link.verify()
        cdeg = [a.readings[i][0] for i in range(n)]
        cm = [a.readings[i][1] for i in range(n)]
        return ScanResult(np.array([cdeg_to_rad(c) for c in cdeg]),
                          np.array([cm_to_range(c) for c in cm]))
