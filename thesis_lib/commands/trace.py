"""``thesis trace check TRACE [--json]``."""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "trace", "robot run traces", "thesis trace check run.jsonl")
    s = p.add_subparsers(dest="trace_command", metavar="SUBCOMMAND")
    ck = subparser(s, "check", "validate a trace and summarise it",
                   "thesis trace check data/raw/runs/walls/run-00.jsonl --json")
    ck.add_argument("trace", metavar="TRACE")
    add_common(ck)
    ck.set_defaults(func=_check)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _check(args) -> int:
    from thesis_lib import trace
    tr = trace.read_trace(args.trace)
    s = tr.summary()
    if args.json:
        print_json(s)
        return 0
    if args.quiet:
        return 0
    end = tr.end or {}
    state = {"complete": "complete",
             "interrupted": "interrupted (the run was stopped; its end record says "
                            "'interrupted')",
             "error": "ended by an error" + (f": {end['message']}" if end.get("message")
                                             else ""),
             "cut off": "cut off (no end record)"}[tr.state]
    if tr.partial_line:
        state += f"; a partial last line {tr.lines} was dropped"
    print(f"{args.trace}: valid trace, {state}")
    print(f"  source: {s['source']}" + (f" (environment {s['environment']}, seed {s['seed']})"
                                        if s["environment"] else ""))
    print(f"  steps: {s['steps']}  scans: {s['scans']}  moves: {s['moves']}  "
          f"readings: {s['readings']} ({s['echoes']} echoes, {s['no_echo']} no echo)")
    return 0
