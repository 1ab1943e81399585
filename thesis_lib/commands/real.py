"""``thesis real run --trace TRACE --env ENV --out DIR [--headings SOURCE] [--methods ...]``.

The real-data experiment (issue 20, :mod:`thesis_lib.experiments.real`): headings, the
sensor model learned from the trace and its room (9.7.2), leave-one-scan-out scores and
maps, every method's map with its wall accuracy, the wide-beam sensitivity table and the
claims, written under ``DIR``.
"""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.mapping import METHODS

HEADINGS = ("map", "scans", "trace")  # experiments.real.HEADING_SOURCES, without numpy


def register(sub) -> None:
    p = subparser(sub, "real", "the real-data experiment (the Imperial NXT arena): learn the "
                  "sensor, score it out of sample, map with every method",
                  "thesis real run --trace data/raw/real/imperial-nxt/scans-360.jsonl --env "
                  "data/raw/real/imperial-nxt/imperial-nxt.json --out "
                  "data/derived/real/imperial-nxt")
    s = p.add_subparsers(dest="real_command", metavar="SUBCOMMAND")
    r = subparser(s, "run", "learn the sensor model from a trace of a known room (9.7.2), "
                  "score it by leave-one-scan-out, map the scans with every method and "
                  "write tables, maps, claims and the model",
                  "thesis real run --trace data/raw/real/imperial-nxt/scans-360.jsonl --env "
                  "data/raw/real/imperial-nxt/imperial-nxt.json --out "
                  "data/derived/real/imperial-nxt")
    r.add_argument("--trace", required=True, metavar="TRACE",
                   help="the scans (a trace; positions known, headings may be unknown)")
    r.add_argument("--env", required=True, metavar="ENV", help="the room's environment file")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder")
    r.add_argument("--headings", choices=HEADINGS, default="map", metavar="SOURCE",
                   help="where each scan's heading comes from: map (fitted to the room's "
                        "walls, one scan at a time; default), scans (the map-free joint "
                        "search), trace (the trace's poses)")
    r.add_argument("--methods", nargs="+", choices=METHODS[:4], default=list(METHODS[:4]),
                   metavar="METHOD", help=f"mappers to compare (default {' '.join(METHODS[:4])})")
    add_common(r)
    r.set_defaults(func=_run)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _run(args) -> int:
    from thesis_lib import paths
    from thesis_lib.experiments import real
    from thesis_lib.experiments.runs import summary_line
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    summary = real.run(args.trace, args.env, args.out, methods=tuple(args.methods),
                       headings=args.headings, progress=progress_enabled(args))
    if args.json:
        print_json(summary)
    elif not args.quiet:
        tw, mw = summary["bayes_true_within"], summary["bayes_mapped_within"]
        acc = ("" if tw is None else f"; bayes (learned): {tw:.0%} of true walls, "
               f"{'-' if mw is None else f'{mw:.0%}'} of mapped walls within 5 cm")
        print(summary_line("real", [f"{summary['scans']} scans",
                                    f"{summary['readings']} corresponded readings",
                                    f"{summary['holds']} of {summary['claims']} claims hold"
                                    f"{acc}"], summary["seconds"], paths.relative(args.out)))
    return 0
