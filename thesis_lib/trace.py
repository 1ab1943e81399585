"""The trace format (``docs/formats.md``): one robot run as JSON Lines.

A :class:`TraceWriter` appends and flushes record by record (optionally fsyncing), so a
run cut off at any point is a valid trace up to its last complete line. :func:`iter_records`
streams and validates a trace, naming file, line and field on any problem;
:func:`read_trace` collects it into a :class:`Trace`, accepting a cut-off trace and saying so.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from thesis_lib import SOFTWARE
from thesis_lib.errors import InputError
from thesis_lib.jsonio import describe, is_kind, number_list, require

FORMAT, VERSION = "arne-trace", 1
SOURCES = ("simulated", "serial", "converted")
END_REASONS = ("completed", "interrupted", "error")
RECORDS = ("header", "scan", "move", "goal", "end")
MOVE_KINDS = ("forward", "turn")

ROBOT = {"name": "ARNE", "diameter": 0.25}  # 4.5.1
MAX_EXTENT = 1.0e4  # m: no room is 10 km from its origin (a bound on every coordinate)
SENSOR = {"max_range": 2.53, "resolution": 0.01, "beam_half_width": 0.2618}  # 4.5.1, 8.2


def created_timestamp() -> str:
    """ISO time from ``SOURCE_DATE_EPOCH`` (else the Unix epoch): reproducible headers."""
    epoch = int(os.environ.get("SOURCE_DATE_EPOCH", "0") or 0)
    t = _dt.datetime.fromtimestamp(epoch, tz=_dt.UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%SZ")


def make_header(source: str, *, environment: str | None = None, seed: int | None = None,
                created: str | None = None, notes: str = "", robot: dict | None = None,
                sensor: dict | None = None, **extra) -> dict:
    """A header record. Simulated traces get a reproducible ``created`` time."""
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    if created is None:
        if source == "simulated":
            created = created_timestamp()
        else:
            created = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    header = {"record": "header", "format": FORMAT, "version": VERSION, "created": created,
              "source": source, "robot": dict(robot or ROBOT), "sensor": dict(sensor or SENSOR),
              "environment": environment, "seed": seed, "software": SOFTWARE, "notes": notes}
    header.update(extra)
    return header


def rounded(x, nd: int = 6):
    """Round a float (or list of floats) for the file; ``None`` and NaN become ``null``."""
    if x is None:
        return None
    if isinstance(x, (list, tuple, np.ndarray)):
        return [rounded(v, nd) for v in x]
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, nd) + 0.0  # + 0.0 turns -0.0 into 0.0


def scan_record(step: int, t: float, odometry, angles, ranges, *, pose=None,
                true_pose=None, **extra) -> dict:
    """A ``scan`` record; ``ranges`` use NaN or None for no echo."""
    rec = {"record": "scan", "step": int(step), "t": rounded(t, 3), "odometry": rounded(odometry),
           "pose": rounded(pose), "true_pose": rounded(true_pose), "angles": rounded(angles),
           "ranges": rounded(ranges, 3)}
    rec.update(extra)
    return rec


def move_record(step: int, t: float, kind: str, value: float, measured: float, odometry,
                **extra) -> dict:
    """A ``move`` record: commanded ``forward`` metres or ``turn`` radians, and the measurement."""
    rec = {"record": "move", "step": int(step), "t": rounded(t, 3),
           "command": {"kind": kind, "value": rounded(value)}, "measured": rounded(measured),
           "odometry": rounded(odometry)}
    rec.update(extra)
    return rec


class TraceWriter:
    """Append records to a trace, one complete line at a time.

    Every record is written and flushed as soon as it is complete; with ``fsync=True``
    it is also forced to disk, so a crash never leaves half a line.
    """

    def __init__(self, path: str | Path, header: dict | None = None, *, fsync: bool = False,
                 append: bool = False):
        self.path = Path(path)
        self.fsync = fsync
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.size = 0  # bytes in the file (records are ASCII: ensure_ascii)
        self.last_start = 0  # where the last record written begins
        if append:
            self._f = open(self.path, "a", encoding="utf-8", newline="\n")  # noqa: SIM115
            self.size = self._f.tell()
        else:
            if header is None:
                raise ValueError("a new trace needs a header")
            self._f = open(self.path, "w", encoding="utf-8", newline="\n")  # noqa: SIM115
            self.write(header)
        self.closed = False

    def write(self, record: dict) -> None:
        line = json.dumps(record, allow_nan=False, ensure_ascii=True)
        self._f.write(line + "\n")
        self.last_start, self.size = self.size, self.size + len(line) + 1
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())

    def end(self, steps: int, reason: str = "completed", **extra) -> None:
        if reason not in END_REASONS:
            raise ValueError(f"reason must be one of {END_REASONS}")
        rec = {"record": "end", "steps": int(steps), "reason": reason}
        rec.update(extra)
        self.write(rec)

    def close(self) -> None:
        if not self.closed:
            self._f.close()
            self.closed = True

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(slots=True)
class Scan:
    """One sonar scan: bearings (rad, robot frame) and ranges (m, NaN = no echo)."""

    step: int
    t: float
    odometry: np.ndarray
    pose: np.ndarray | None
    true_pose: np.ndarray | None
    angles: np.ndarray
    ranges: np.ndarray
    line: int = 0

    @property
    def best_pose(self) -> np.ndarray:
        """The pose a mapper places this scan at: ``pose`` when localised, else odometry."""
        return self.pose if self.pose is not None else self.odometry


@dataclass
class Trace:
    """A whole trace in memory.

    Scans are held as :class:`Scan` arrays; ``move`` and ``goal`` records, which no mapper
    reads and which outnumber the scans in a long run, are held as their line's JSON
    text (about 230 bytes where a parsed record takes about 1.3 kB) and parsed when
    :attr:`moves` or :attr:`goals` is read.
    """

    path: Path | None
    header: dict
    scans: list[Scan] = field(default_factory=list)
    move_texts: list[str] = field(default_factory=list)
    goal_texts: list[str] = field(default_factory=list)
    end: dict | None = None
    lines: int = 0
    partial_line: bool = False  # the file ended in the middle of a line (dropped)

    @property
    def moves(self) -> list[dict]:
        """The ``move`` records, in order (parsed afresh on each access)."""
        return [json.loads(t) for t in self.move_texts]

    @property
    def goals(self) -> list[dict]:
        """The ``goal`` records, in order (parsed afresh on each access)."""
        return [json.loads(t) for t in self.goal_texts]

    @property
    def complete(self) -> bool:
        """The trace has its ``end`` record (whatever its reason); see :attr:`state`."""
        return self.end is not None

    @property
    def state(self) -> str:
        """``complete`` (ended ``completed``), ``interrupted``, ``error`` or ``cut off``."""
        if self.end is None:
            return "cut off"
        return {"completed": "complete"}.get(self.end.get("reason"), self.end.get("reason"))

    @property
    def readings(self) -> int:
        return sum(len(s.ranges) for s in self.scans)

    @property
    def steps(self) -> int:
        return (max(s.step for s in self.scans) + 1) if self.scans else 0

    def summary(self) -> dict:
        h = self.header
        echoes = sum(int(np.isfinite(s.ranges).sum()) for s in self.scans)
        return {"path": None if self.path is None else str(self.path),
                "source": h.get("source"), "environment": h.get("environment"),
                "seed": h.get("seed"), "steps": self.steps, "scans": len(self.scans),
                "moves": len(self.move_texts), "readings": self.readings, "echoes": echoes,
                "no_echo": self.readings - echoes, "goals": len(self.goal_texts),
                "complete": self.state == "complete", "state": self.state,
                "end_reason": None if self.end is None else self.end.get("reason"),
                "cut_off": not self.complete, "partial_line": self.partial_line,
                "localised": bool(self.scans) and all(s.pose is not None for s in self.scans)}


# ---- reading ------------------------------------------------------------------------------
def iter_records(path: str | Path) -> Iterator[tuple[int, dict]]:
    """Stream ``(line_number, record)`` pairs of a trace, validating each record.

    A last line with no newline that is not valid JSON is a run cut off mid-write: it is
    dropped, and ``("partial", None)`` is yielded in its place as ``(line, None)``.
    """
    for lineno, rec, _ in _iter_lines(path):
        yield lineno, rec


def _iter_lines(path: str | Path) -> Iterator[tuple[int, dict | None, str | None]]:
    """:func:`iter_records`, each record with its line's text."""
    path = Path(path)
    try:
        f = open(path, "rb")  # noqa: SIM115
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    with f:
        seen_header = seen_end = False
        max_range = None  # the header's sensor.max_range, else the Polaroid sensor's
        lineno = 0
        for raw in f:
            lineno += 1
            last = not raw.endswith(b"\n")
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError:
                if last:
                    yield lineno, None, None
                    return
                raise InputError("not UTF-8 text", path=path, line=lineno) from None
            if not text.strip():
                if last:
                    return
                raise InputError("empty line", path=path, line=lineno)
            try:
                rec = json.loads(text)
            except json.JSONDecodeError as exc:
                if last:
                    yield lineno, None, None
                    return
                raise InputError(f"malformed JSON: {exc.msg} (column {exc.colno})",
                                 path=path, line=lineno) from None
            if seen_end:
                raise InputError("record after the 'end' record", path=path, line=lineno,
                                 field="record")
            kind = _record_kind(rec, path, lineno)
            if lineno == 1 and kind != "header":
                raise InputError(f"line 1 must be the header, got a {kind!r} record",
                                 path=path, line=lineno, field="record")
            if kind == "header":
                if seen_header:
                    raise InputError("a second header", path=path, line=lineno,
                                     field="record")
                seen_header = True
            _VALIDATORS[kind](rec, path, lineno)
            if kind == "header":
                sensor = rec.get("sensor") or {}
                max_range = sensor.get("max_range")
            elif kind == "scan":
                _check_ranges(rec, path, lineno, max_range)
            seen_end = kind == "end"
            yield lineno, rec, text
        if lineno == 0:
            raise InputError("empty file: no header", path=path, line=1)


def read_trace(path: str | Path) -> Trace:
    """Read and validate a whole trace (a cut-off one included)."""
    path = Path(path)
    tr: Trace | None = None
    shared: dict = {}  # bearings -> one read-only angles array (the scans share it)
    for lineno, rec, text in _iter_lines(path):
        if rec is None:  # a partial last line; if it was line 1, no header: below
            if tr is not None:
                tr.partial_line = True
                tr.lines = lineno
            break
        kind = rec["record"]
        if kind == "header":
            tr = Trace(path, rec)
        elif kind == "scan":
            assert tr is not None
            tr.scans.append(_scan(rec, lineno, shared))
        elif kind == "move":
            tr.move_texts.append(text.strip())
        elif kind == "goal":
            tr.goal_texts.append(text.strip())
        elif kind == "end":
            tr.end = rec
        tr.lines = lineno
    if tr is None:  # only a partial first line
        raise InputError("no complete header line", path=path, line=1)
    return tr


def iter_scans(path: str | Path) -> Iterator[Scan]:
    """Stream the scans of a trace, validated as :func:`read_trace` validates them, in
    memory bounded by one record (a cut-off last line is dropped). For a mapper that
    needs the scans once, in order, over a trace of any length.

    Raises
    ------
    InputError
        As :func:`read_trace`: for a bad record, and for a trace with no complete header
        line (line 1), raised at the first ``next()``, before any scan is yielded.
    """
    shared: dict = {}
    header = False
    for lineno, rec in iter_records(path):
        if rec is None:
            break
        header = True
        if rec["record"] == "scan":
            yield _scan(rec, lineno, shared)
    if not header:  # as read_trace: only a partial first line (an empty file: above)
        raise InputError("no complete header line", path=path, line=1)


def complete_prefix_length(path: str | Path) -> int:
    """Bytes of ``path`` up to the end of its last complete line (for resuming)."""
    data = Path(path).read_bytes()
    cut = data.rfind(b"\n")
    return 0 if cut < 0 else cut + 1


def _scan(rec: dict, line: int, shared: dict | None = None) -> Scan:
    """A :class:`Scan` from a validated record. With ``shared`` (a dict kept across one
    trace's scans), scans with the same bearings share one read-only ``angles`` array."""
    def arr(v):
        return None if v is None else np.asarray(v, dtype=float)

    ranges = np.array([np.nan if r is None else r for r in rec["ranges"]], dtype=float)
    if shared is None:
        angles = np.asarray(rec["angles"], dtype=float)
    else:
        key = tuple(rec["angles"])
        angles = shared.get(key)
        if angles is None:
            angles = np.asarray(rec["angles"], dtype=float)
            angles.flags.writeable = False
            if len(shared) < 64:  # a trace has a few sonar layouts, not one per scan
                shared[key] = angles
    return Scan(rec["step"], float(rec["t"]), arr(rec["odometry"]), arr(rec.get("pose")),
                arr(rec.get("true_pose")), angles, ranges, line)


def _record_kind(rec, path, line) -> str:
    if not isinstance(rec, dict):
        raise InputError("expected a JSON object", path=path, line=line)
    kind = rec.get("record")
    if kind is None:
        raise InputError("missing", path=path, line=line, field="record")
    if kind not in RECORDS:
        raise InputError(f"unknown record kind {kind!r} (expected one of {', '.join(RECORDS)})",
                         path=path, line=line, field="record")
    return kind


def _v_header(rec, path, line):
    fmt = require(rec, "format", str, path=path, line=line, field="")
    if fmt != FORMAT:
        raise InputError(f"expected {FORMAT!r}, got {fmt!r}", path=path, line=line,
                         field="format")
    ver = require(rec, "version", int, path=path, line=line, field="")
    if ver != VERSION:
        raise InputError(f"unsupported version {ver} (this reader knows {VERSION})",
                         path=path, line=line, field="version")
    src = require(rec, "source", str, path=path, line=line, field="")
    if src not in SOURCES:
        raise InputError(f"expected one of {', '.join(SOURCES)}, got {src!r}", path=path,
                         line=line, field="source")
    require(rec, "created", str, path=path, line=line, field="")
    sensor = rec.get("sensor")
    if sensor is not None:
        if not isinstance(sensor, dict):
            raise InputError("expected an object", path=path, line=line, field="sensor")
        for key in ("max_range", "resolution", "beam_half_width"):
            if key in sensor:
                v = require(sensor, key, float, path=path, line=line, field="sensor")
                if not v > 0:
                    raise InputError("must be positive", path=path, line=line,
                                     field=f"sensor.{key}")
    if src == "simulated":
        require(rec, "environment", str, path=path, line=line, field="")
        require(rec, "seed", int, path=path, line=line, field="")


def _pose(rec, key, path, line, *, nullable: bool):
    if key not in rec:
        if nullable:
            return
        raise InputError("missing", path=path, line=line, field=key)
    v = rec[key]
    if v is None and nullable:
        return
    number_list(v, 3, path=path, line=line, field=key)
    for i in (0, 1):
        if abs(v[i]) > MAX_EXTENT:
            raise InputError(f"{v[i]!r} m is more than {MAX_EXTENT:g} m from the origin",
                             path=path, line=line, field=f"{key}[{i}]")


def _v_scan(rec, path, line):
    step = require(rec, "step", int, path=path, line=line, field="")
    if step < 0:
        raise InputError("must not be negative", path=path, line=line, field="step")
    require(rec, "t", float, path=path, line=line, field="")
    _pose(rec, "odometry", path, line, nullable=False)
    _pose(rec, "pose", path, line, nullable=True)
    _pose(rec, "true_pose", path, line, nullable=True)
    angles = require(rec, "angles", list, path=path, line=line, field="")
    if not _finite_numbers(angles, False):
        number_list(angles, None, path=path, line=line, field="angles")
    ranges = require(rec, "ranges", list, path=path, line=line, field="")
    if len(ranges) != len(angles) or not _finite_numbers(ranges, True):
        number_list(ranges, len(angles), path=path, line=line, field="ranges", allow_null=True)
    for i, r in enumerate(ranges):
        if r is not None and r < 0:
            raise InputError(f"negative range {r}", path=path, line=line,
                             field=f"ranges[{i}]")


_NUMBER_TYPES = frozenset((float, int))
_NUMBER_OR_NULL_TYPES = frozenset((float, int, type(None)))


def _finite_numbers(values: list, allow_null: bool) -> bool:
    """A quick check that ``values`` are finite numbers (or nulls where allowed), as
    :func:`~thesis_lib.jsonio.number_list` checks them; False means "ask number_list",
    which names the first bad entry."""
    kinds = _NUMBER_OR_NULL_TYPES if allow_null else _NUMBER_TYPES
    if not set(map(type, values)) <= kinds:
        return False
    try:
        return all(map(math.isfinite, [v for v in values if v is not None]
                                       if allow_null else values))
    except OverflowError:  # an integer beyond float
        return False


def _check_ranges(rec, path, line, max_range: float | None) -> None:
    """Physical bounds: no range above the sensor's maximum (formats.md)."""
    limit = SENSOR["max_range"] if max_range is None else float(max_range)
    for i, r in enumerate(rec["ranges"]):
        if r is not None and r > limit * (1.0 + 1e-9):
            whose = ("the header's sensor.max_range" if max_range is not None else
                     "the ARNE sonar's; the header gives no sensor.max_range")
            raise InputError(f"range {r!r} m is above the sensor's maximum {limit:g} m "
                             f"({whose})", path=path, line=line, field=f"ranges[{i}]")


def _v_move(rec, path, line):
    require(rec, "step", int, path=path, line=line, field="")
    require(rec, "t", float, path=path, line=line, field="")
    cmd = require(rec, "command", dict, path=path, line=line, field="")
    kind = require(cmd, "kind", str, path=path, line=line, field="command")
    if kind not in MOVE_KINDS:
        raise InputError(f"expected forward or turn, got {kind!r}", path=path, line=line,
                         field="command.kind")
    require(cmd, "value", float, path=path, line=line, field="command")
    m = rec.get("measured", 0.0)
    if m is not None and not is_kind(m, float):
        raise InputError(f"expected a number, got {describe(m)}", path=path, line=line,
                         field="measured")
    _pose(rec, "odometry", path, line, nullable=False)


def _v_goal(rec, path, line):
    require(rec, "step", int, path=path, line=line, field="")
    require(rec, "t", float, path=path, line=line, field="")


def _v_end(rec, path, line):
    require(rec, "steps", int, path=path, line=line, field="")
    reason = require(rec, "reason", str, path=path, line=line, field="")
    if reason not in END_REASONS:
        raise InputError(f"expected one of {', '.join(END_REASONS)}, got {reason!r}",
                         path=path, line=line, field="reason")


_VALIDATORS = {"header": _v_header, "scan": _v_scan, "move": _v_move, "goal": _v_goal,
               "end": _v_end}


def write_with_poses(src, out, poses_by_line: dict, localised: dict) -> None:
    """Write trace ``src`` again to ``out`` with each scan's ``pose`` set from
    ``poses_by_line`` (the scan's line number -> ``[x, y, theta]``, m and rad; a scan not
    in it gets a null ``pose``) and the header's ``localised`` set to ``localised``. A partial
    last line is dropped, as every reader does. Written to ``out``'s temporary sibling and
    moved into place, so a failure leaves no half trace."""
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp")
    writer = None
    try:
        for lineno, rec in iter_records(src):
            if rec is None:
                break
            rec = dict(rec)
            if rec["record"] == "header":
                rec["localised"] = localised
                writer = TraceWriter(tmp, rec)
                continue
            if rec["record"] == "scan":
                p = poses_by_line.get(lineno)
                rec["pose"] = None if p is None else rounded(p)
            writer.write(rec)
    finally:
        if writer is not None:
            writer.close()
    tmp.replace(out)
