"""``thesis import FORMAT SRC --out DIR``: another robot's recordings as traces and a room.

The formats are listed in :data:`thesis_lib.importers.IMPORTERS`; each is one module.
"""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser
from thesis_lib.importers import IMPORTERS, importer


def register(sub) -> None:
    p = subparser(sub, "import", "convert another robot's recordings (FORMAT) into traces "
                  "and an environment file",
                  "thesis import imperial-nxt data/external/imperial-nxt "
                  "--out data/raw/real/imperial-nxt")
    p.add_argument("format", choices=sorted(IMPORTERS), metavar="FORMAT",
                   help=f"one of {', '.join(sorted(IMPORTERS))}")
    p.add_argument("src", metavar="SRC", help="the folder of the recordings")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write into")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    summary = importer(args.format).convert(args.src, args.out)
    if args.json:
        print_json(summary)
        return 0
    if args.quiet:
        return 0
    print(f"{args.format}: {len(summary['scans'])} scans -> {summary['trace']}, "
          f"room -> {summary['environment']}")
    for s in summary["scans"]:
        print(f"  {s['file']}: {s['readings']} readings = {s['echoes']} echoes + "
              f"{s['no_echo']} no echo + {s['dropouts']} dropouts")
    return 0
