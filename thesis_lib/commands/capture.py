"""``thesis capture``: drive a robot over the ARNE link and record the run as a trace."""

from __future__ import annotations

import signal
import sys
import threading

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import InputError


def register(sub) -> None:
    p = subparser(sub, "capture",
                  "drive a robot over the ARNE link (any pyserial URL) with wall-following "
                  "exploration and record the run; without --port, list the serial ports",
                  "thesis capture --port /dev/ttyUSB0 --out run.jsonl --steps 100")
    p.add_argument("--port", metavar="URL", help="device, pty, socket://HOST:PORT, loop://...")
    p.add_argument("--out", metavar="TRACE")
    p.add_argument("--steps", type=int, default=100, metavar="N", help="scans (default 100)")
    p.add_argument("--baud", type=int, default=115200, metavar="B")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted or cut-off trace at --out")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out (without --resume or --force an existing "
                        "file is refused and left untouched)")
    p.add_argument("--env", metavar="ENV",
                   help="the room (recorded in the header; with --start, odometry starts "
                        "at that start pose)")
    p.add_argument("--start", type=int, metavar="K", help="start pose K of --env")
    p.add_argument("--start-pose", metavar="X,Y,THETA",
                   help="where the robot was put down (m, m, rad); refused unless the robot "
                        "has just booted there; default: unknown (dead reckoning from 0,0,0)")
    p.add_argument("--timeout", type=float, default=1.0, metavar="S",
                   help="seconds to wait for an answer before sending again (default 1)")
    p.add_argument("--work-allowance", type=float, default=1.0, metavar="F",
                   help="scale of the extra wait for the robot's motion and scanning "
                        "(ARNE speeds; 0 for a robot that answers at once, e.g. virtual-arne)")
    add_common(p)
    p.set_defaults(func=_capture)


def _start(args):
    from thesis_lib import world
    if args.start_pose is not None and args.start is not None:
        raise InputError("give --start or --start-pose, not both", field="--start-pose")
    if args.start_pose is not None:
        try:
            v = [float(x) for x in args.start_pose.split(",")]
        except ValueError:
            v = []
        if len(v) != 3:
            raise InputError("expected X,Y,THETA", field="--start-pose")
        return v, args.env
    if args.start is not None:
        if args.env is None:
            raise InputError("--start needs --env", field="--start")
        from thesis_lib.robot.runs import start_pose

        env = world.load_environment(args.env)
        return list(start_pose(env, args.start)), env.name
    env = world.load_environment(args.env).name if args.env else None
    return None, env


def _capture(args) -> int:
    from thesis_lib.robot import capture as cap
    from thesis_lib.robot.link import LinkParams

    if args.port is None:
        ports = cap.list_ports()
        if args.json:
            print_json({"ports": ports})
        elif not ports:
            print("no serial ports found (give --port URL, e.g. socket://127.0.0.1:PORT)")
        else:
            for p in ports:
                print(f"{p['device']}  {p['description']}")
        return 0
    if args.out is None:
        raise InputError("--out TRACE is required with --port", field="--out")
    if args.timeout <= 0 or args.work_allowance < 0:
        raise InputError("must be positive", field="--timeout")
    odometry, env_name = _start(args)
    params = LinkParams(baudrate=args.baud, timeout=args.timeout,
                        work_allowance=args.work_allowance)
    stop = threading.Event()
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=args.steps, desc="capture", unit="scan", file=sys.stderr)

    def on_step(n, s):
        if bar is not None:
            bar.n = n
            bar.set_postfix(readings=n * 20, errors=s["errors"], retries=s["retries"],
                            reconnects=s["reconnects"], refresh=True)

    def on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        summary = cap.capture(args.port, args.out, args.steps, params=params,
                              resume=args.resume, force=args.force, odometry=odometry,
                              environment=env_name, stop=stop, on_step=on_step)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if bar is not None:
            bar.close()
    if args.json:
        print_json(summary)
    elif not args.quiet:
        ln = summary["link"]
        print(f"{args.out}: {summary['reason']} after {summary['steps']} scans; link: "
              f"{ln['errors']} errors, {ln['retries']} retries, {ln['reconnects']} reconnects")
    if summary["reason"] == "interrupted":
        print("thesis: capture interrupted (resume with --resume)", file=sys.stderr)
        return 130
    if summary["reason"] == "error":
        print(f"thesis: capture failed: {summary['message']}"
              + ("" if summary.get("cause") == "reboot" else " (resume with --resume)"),
              file=sys.stderr)
        return 1
    return 0
