"""``thesis virtual-arne``: the simulated ARNE behind the ARNE link, on a pty or TCP."""

from __future__ import annotations

import signal
import sys

from thesis_lib.cli import subparser


def register(sub) -> None:
    p = subparser(sub, "virtual-arne",
                  "serve the ARNE link protocol as a simulated robot in ENV; the first "
                  "stdout line is the URL to open; runs until SIGINT/SIGTERM",
                  "thesis virtual-arne --env walls --start 0 --seed 0 --listen pty "
                  "--faults drop=0.05,corrupt=0.05")
    p.add_argument("--env", required=True, metavar="ENV")
    p.add_argument("--start", type=int, default=0, metavar="K")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="the robot's seed")
    p.add_argument("--listen", default="pty", metavar="pty|tcp://127.0.0.1:PORT",
                   help="a pseudo-terminal (default; the URL is a stable symlink to it) "
                        "or a loopback TCP port (0: any free port)")
    p.add_argument("--faults", default="", metavar="SPEC",
                   help="drop=P,corrupt=P,delay=S,disconnect=N,reset=N (cli.md)")
    p.add_argument("--fault-seed", type=int, default=0, metavar="S",
                   help="seed of the faults (separate from the robot's)")
    p.add_argument("--model", metavar="MODEL", default=None,
                   help="the model world's true sensor model file (needs --world model; "
                        "default: the thesis's values)")
    from thesis_lib.commands.simulate import world_options

    world_options(p)
    p.add_argument("--quiet", action="store_true", help="no log on stderr")
    p.set_defaults(func=_serve)


def _serve(args) -> int:
    from thesis_lib import world
    from thesis_lib.commands.simulate import world_of
    from thesis_lib.robot.arne import SimulatedArne
    from thesis_lib.robot.runs import start_pose
    from thesis_lib.robot.virtual import VirtualArne, make_server, parse_faults

    faults = parse_faults(args.faults)
    w = world_of(args)
    env = world.load_environment(args.env)
    robot = SimulatedArne(env, start_pose(env, args.start), args.seed, sonar=w.sonar(env))
    fw = VirtualArne(robot, faults, args.fault_seed)
    server = make_server(args.listen, fw)

    def stop(signum, frame):
        server.running = False

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        sys.stdout.write(server.url + "\n")
        sys.stdout.flush()
        if not args.quiet:
            print(f"virtual ARNE in {env.name}, {w.label()} (start {args.start}, seed "
                  f"{args.seed}) at {server.url}; faults: {args.faults or 'none'}",
                  file=sys.stderr)
        server.serve_forever()
    finally:
        server.close()
        for s, h in old.items():
            signal.signal(s, h)
    if not args.quiet:
        print(f"virtual ARNE: {fw.executed} commands executed, {fw.replayed} replayed, "
              f"{fw.rejected} bad frames, {fw.sent} frames sent", file=sys.stderr)
    return 0
