"""Capturing a run from a robot over the ARNE link (``thesis capture``).

The wall follower of :mod:`thesis_lib.robot.explore` drives the robot through
:class:`~thesis_lib.robot.link.LinkRobot`; each record is written, flushed and fsynced as
soon as it is complete, so a crash, a pulled cable or Ctrl-C leaves a valid trace. Ctrl-C
or SIGTERM ends it with an ``end`` record ``interrupted``, a link that cannot be kept up
with ``error``; a SIGKILL leaves it cut off (no ``end``).

Every record carries the optional key ``link_seq``, the seq of the command that produced
it. ``resume`` replays the trace through the wall follower, which restores its state, and
carries on the seq numbering: a command that was cut off before its record was written is
sent again with its own seq, so the robot replays its stored answer instead of moving
twice.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

from thesis_lib import trace
from thesis_lib.errors import InputError
from thesis_lib.robot.explore import Explorer, WallFollowParams
from thesis_lib.robot.link import (
    MAX_SEQ,
    ArneLink,
    Interrupted,
    LinkError,
    LinkParams,
    LinkRobot,
    RobotError,
    next_seq,
)


def list_ports() -> list[dict]:
    """The serial ports pyserial can see: device, description, hardware id."""
    from serial.tools import list_ports as lp

    return [{"device": p.device, "description": p.description, "hwid": p.hwid}
            for p in sorted(lp.comports(), key=lambda p: p.device)]


def _prepare_resume(out: Path) -> tuple[dict, dict, int, Explorer]:
    """Check and trim a trace to continue it; (header, old link stats, last seq, explorer)."""
    tr = trace.read_trace(out)
    if tr.header.get("source") != "serial":
        raise InputError("only a captured (source 'serial') trace can be resumed",
                         path=out, line=1, field="source")
    if tr.end is not None and tr.end.get("reason") == "completed":
        raise InputError("the run is already complete", path=out, line=tr.lines,
                         field="reason")
    cut = trace.complete_prefix_length(out)
    old = {}
    if tr.end is not None:  # drop the end record (interrupted or error)
        data = out.read_bytes()[:cut]
        cut = data.rstrip(b"\n").rfind(b"\n") + 1
        old = tr.end.get("link", {}) or {}
    with open(out, "r+b") as f:
        f.truncate(cut)
        f.flush()
        os.fsync(f.fileno())
    header = tr.header
    explorer = Explorer(header.get("start_odometry") or [0.0, 0.0, 0.0],
                        WallFollowParams(**header.get("wall_follower", {})))
    explorer.replay(out)
    last = 0
    for _, rec in trace.iter_records(out):
        if rec is not None and "link_seq" in rec:
            last = int(rec["link_seq"])
    if not last:
        last = int(header.get("link_seq", 1))
    return header, old, last, explorer


def capture(url: str, out: str | Path, steps: int = 100, *, params: LinkParams | None = None,
            resume: bool = False, odometry=(0.0, 0.0, 0.0), environment: str | None = None,
            follow: WallFollowParams | None = None, stop: threading.Event | None = None,
            on_step=None, on_event=None, notes: str = "") -> dict:
    """Drive the robot at ``url`` through a wall-following run of ``steps`` scans.

    ``on_step(scans, link_stats)`` is called after every scan. Returns a summary:
    ``reason`` (completed, interrupted or error), ``steps``, ``link`` stats, ``message``
    (for an error). The trace at ``out`` always ends on a complete line.
    """
    out = Path(out)
    params = params or LinkParams()
    stop = stop or threading.Event()
    if steps < 1:
        raise InputError("must be at least 1", field="--steps")
    old_stats: dict = {}
    if resume:
        if not out.exists():
            raise InputError("no trace to resume", path=out)
        header, old_stats, last_seq, explorer = _prepare_resume(out)
        link = ArneLink(url, params, first_seq=next_seq(last_seq), stop=stop,
                        on_event=on_event)
    else:
        follow = follow or WallFollowParams()
        explorer = Explorer(odometry, follow)
        link = ArneLink(url, params, stop=stop, on_event=on_event)
    writer = None
    reason, message = "completed", None
    n = explorer.next_step
    try:
        if resume:
            link.connect(hello=False)  # a HELLO would take the cut-off command's seq
            writer = trace.TraceWriter(out, fsync=True, append=True)
        else:
            firmware = link.connect()
            header = trace.make_header(
                "serial", environment=environment, notes=notes, port=url,
                baudrate=params.baudrate, firmware=firmware,
                start_odometry=[float(v) for v in odometry], link_seq=link.seq,
                wall_follower=_follow_dict(follow))
            writer = trace.TraceWriter(out, header, fsync=True)
        robot = LinkRobot(link, t0=explorer.t)
        n = explorer.run(robot, steps, writer.write, extra=lambda: {"link_seq": link.seq},
                         on_step=(lambda k: on_step(k, link.stats.as_dict())) if on_step
                         else None)
    except (Interrupted, KeyboardInterrupt):
        reason = "interrupted"
    except (LinkError, RobotError) as exc:
        reason, message = "error", str(exc)
    finally:
        link.close()
    stats = link.stats.as_dict()
    for k, v in old_stats.items():
        if isinstance(v, int) and k in stats:
            stats[k] += v
    n = explorer.next_step
    if writer is None:  # never got as far as the header
        if resume:
            writer = trace.TraceWriter(out, fsync=True, append=True)
        else:
            return {"reason": reason, "steps": 0, "link": stats, "message": message,
                    "out": str(out)}
    extra = {"link": stats}
    if message:
        extra["message"] = message
    writer.end(n, reason, **extra)
    writer.close()
    return {"reason": reason, "steps": n, "link": stats, "message": message, "out": str(out)}


def _follow_dict(follow: WallFollowParams) -> dict:
    """The wall follower's settings that differ from the defaults (for ``--resume``)."""
    base = WallFollowParams()
    return {k: getattr(follow, k) for k in follow.__dataclass_fields__
            if getattr(follow, k) != getattr(base, k)}


__all__ = ["capture", "list_ports", "MAX_SEQ"]
