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

import json
import os
import threading
from pathlib import Path

from thesis_lib import trace
from thesis_lib.errors import InputError
from thesis_lib.outputs import check_file
from thesis_lib.robot.explore import Explorer, WallFollowParams
from thesis_lib.robot.link import (
    MAX_SEQ,
    ArneLink,
    Interrupted,
    LinkError,
    LinkParams,
    LinkRobot,
    RebootError,
    RobotError,
    next_seq,
)


def list_ports() -> list[dict]:
    """The serial ports pyserial can see: device, description, hardware id."""
    from serial.tools import list_ports as lp

    return [{"device": p.device, "description": p.description, "hwid": p.hwid}
            for p in sorted(lp.comports(), key=lambda p: p.device)]


def _prepare_resume(out: Path) -> tuple[dict, dict, int, int | None, Explorer]:
    """Check and trim a trace to continue it.

    Returns (header, old link stats, last seq, the robot's EXECUTED counter after the last
    recorded command or None, explorer). A torn last line (a write cut off) is dropped:
    its command is the one the resumed capture sends again under its own seq.
    """
    tr = trace.read_trace(out)
    if tr.header.get("source") != "serial":
        raise InputError("only a captured (source 'serial') trace can be resumed",
                         path=out, line=1, field="source")
    if tr.end is not None and tr.end.get("reason") == "completed":
        raise InputError("the run is already complete", path=out, line=tr.lines,
                         field="reason")
    if tr.end is not None and tr.end.get("cause") == "reboot":
        raise InputError("the run stopped because the robot rebooted or another device "
                         "answered mid-command: where the robot is no longer follows from "
                         "the trace, so it cannot be continued (start a new capture)",
                         path=out, line=tr.lines, field="cause")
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
    last, executed = 0, header.get("robot_executed")
    for _, rec in trace.iter_records(out):
        if rec is not None and "link_seq" in rec:
            last = int(rec["link_seq"])
            executed = rec.get("robot_executed", executed)
    if not last:
        last = int(header.get("link_seq", 1))
    return header, old, last, executed, explorer


def _end_without_last(writer: trace.TraceWriter, steps: int, reason: str, extra: dict) -> None:
    """Replace the trace by itself without its last record, plus an ``end`` record.

    Atomic (a temporary file renamed into place), so no crash leaves the unverified
    record in the trace without the ``end`` record that explains it.
    """
    path, keep = writer.path, writer.last_start
    writer.close()
    end = {"record": "end", "steps": int(steps), "reason": reason, **extra}
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        with open(path, "rb") as src:
            f.write(src.read(keep))
        f.write((json.dumps(end, allow_nan=False, ensure_ascii=True) + "\n").encode())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def capture(url: str, out: str | Path, steps: int = 100, *, params: LinkParams | None = None,
            resume: bool = False, force: bool = False, odometry=None,
            environment: str | None = None, follow: WallFollowParams | None = None,
            stop: threading.Event | None = None, on_step=None, on_event=None,
            notes: str = "") -> dict:
    """Drive the robot at ``url`` through a wall-following run of ``steps`` scans.

    ``odometry`` is the start pose the caller vouches for (``--start``/``--start-pose``);
    it is refused (InputError) unless the robot shows it has just booted and not moved
    (its power-up ``BOOT`` on this connect, or ``STATUS`` counters at HELLO + STATUS) and
    is not busy. None: dead reckoning starts at 0, 0, 0 and the header's ``start_pose``
    is null. An existing ``out`` is refused unless ``resume`` (continue it) or ``force``
    (replace it).

    ``on_step(scans, link_stats)`` is called after every scan. Returns a summary:
    ``reason`` (completed, interrupted or error), ``steps``, ``link`` stats, ``message``
    (for an error). The trace at ``out`` always ends on a complete line.
    """
    out = Path(out)
    params = params or LinkParams()
    stop = stop or threading.Event()
    if steps < 1:
        raise InputError("must be at least 1", field="--steps")
    if resume and force:
        raise InputError("give --resume or --force, not both", field="--force")
    old_stats: dict = {}
    if resume:
        if not out.exists():
            raise InputError("no trace to resume", path=out, field="--out")
        check_file(out)
        header, old_stats, last_seq, executed, explorer = _prepare_resume(out)
        link = ArneLink(url, params, first_seq=next_seq(last_seq), stop=stop,
                        on_event=on_event, fresh=False, expected=executed)
    else:
        if (out.exists() or out.is_symlink()) and not force:
            raise InputError("exists: give --resume to continue it or --force to replace it",
                             path=out, field="--out")
        check_file(out)
        follow = follow or WallFollowParams()
        start = None if odometry is None else [float(v) for v in odometry]
        explorer = Explorer(start or [0.0, 0.0, 0.0], follow)
        link = ArneLink(url, params, stop=stop, on_event=on_event)
    writer = None
    reason, message, cause, unverified = "completed", None, None, False
    n = explorer.next_step

    def extra() -> dict:
        more = {"link_seq": link.seq}
        if link.expected is not None:
            more["robot_executed"] = link.expected
        return more

    def emit(rec: dict) -> None:
        writer.write(rec)
        if rec["record"] == "move" and link.verify_needed:
            link.verify()  # after the record: a crash now leaves seqs a resume can follow

    try:
        if resume:
            link.connect(hello=False)  # a HELLO would take the cut-off command's seq
            writer = trace.TraceWriter(out, fsync=True, append=True)
        else:
            firmware = link.connect()
            st = link.verify()  # the robot's state at the start (and the counters' base)
            fresh = link.boot_seen or st.executed == 2  # our HELLO and STATUS only
            if st.busy or (start is not None and not fresh):
                why = ("it is busy (still moving)" if st.busy else
                       f"it has executed {st.executed} commands since it booted, so it "
                       "may have moved" if st.executed is not None else
                       "it sent no BOOT when the port opened and reports no counters")
                raise InputError(f"cannot vouch for the start pose: {why}; power-cycle "
                                 "the robot where it stands at the start pose, or give no "
                                 "--start/--start-pose (dead reckoning then starts at 0, 0, "
                                 "0 and the trace says the start is unknown)",
                                 field="--start-pose")
            header = trace.make_header(
                "serial", environment=environment, notes=notes, port=url,
                baudrate=params.baudrate, firmware=firmware,
                start_odometry=start or [0.0, 0.0, 0.0], start_pose=start,
                robot_fresh=bool(fresh), status_counters=st.executed is not None,
                link_seq=link.seq, robot_executed=link.expected,
                wall_follower=_follow_dict(follow))
            writer = trace.TraceWriter(out, header, fsync=True)
        robot = LinkRobot(link, t0=explorer.t)
        n = explorer.run(robot, steps, emit, extra=extra,
                         on_step=(lambda k: on_step(k, link.stats.as_dict())) if on_step
                         else None)
    except (Interrupted, KeyboardInterrupt):
        reason = "interrupted"
    except RebootError as exc:
        reason, message, cause, unverified = "error", str(exc), "reboot", exc.unverified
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
    end_extra: dict = {"link": stats}
    if message:
        end_extra["message"] = message
    if cause:
        end_extra["cause"] = cause
    if unverified and writer.last_start > 0:
        _end_without_last(writer, n, reason, end_extra)
    else:
        writer.end(n, reason, **end_extra)
        writer.close()
    return {"reason": reason, "steps": n, "link": stats, "message": message, "out": str(out),
            "cause": cause}


def _follow_dict(follow: WallFollowParams) -> dict:
    """The wall follower's settings that differ from the defaults (for ``--resume``)."""
    base = WallFollowParams()
    return {k: getattr(follow, k) for k in follow.__dataclass_fields__
            if getattr(follow, k) != getattr(base, k)}


__all__ = ["capture", "list_ports", "MAX_SEQ"]
