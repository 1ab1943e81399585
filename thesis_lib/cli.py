"""The ``thesis`` command line (``docs/cli.md``).

Each subcommand lives in its own module under :mod:`thesis_lib.commands` and registers
itself with ``register(subparsers)``; this module only finds them, parses, and turns
errors into exit codes: 0 success, 2 bad usage or bad input (one line on stderr naming the
file and field), 1 any other failure.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

from thesis_lib import SOFTWARE, commands
from thesis_lib.errors import InputError


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit 2 with one line, like every other error."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message} (try '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="thesis",
        description="Reproduce K. D. Harris's thesis 'Spatial Function in Animals and "
                    "Robots': simulate, capture, fit, map and score.",
        epilog="example: thesis env list",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=SOFTWARE)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        importlib.import_module(f"{commands.__name__}.{mod.name}").register(sub)
    return parser


def add_common(p: argparse.ArgumentParser, *, json_flag: bool = True,
               quiet: bool = True) -> None:
    """The options every subcommand shares (``--json``, ``--quiet``)."""
    if json_flag:
        p.add_argument("--json", action="store_true",
                       help="print exactly one JSON object on stdout, nothing else")
    if quiet:
        p.add_argument("--quiet", action="store_true", help="no progress bar")


def subparser(sub, name: str, help: str, example: str, **kw) -> argparse.ArgumentParser:
    """A subcommand parser whose ``--help`` ends with an example (cli.md conventions)."""
    return sub.add_parser(name, help=help, description=help, epilog=f"example: {example}",
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kw)


def print_json(obj) -> None:
    """The one JSON object a ``--json`` command prints."""
    from thesis_lib.jsonio import dumps

    sys.stdout.write(dumps(obj, indent=None) + "\n")


def progress_enabled(args) -> bool:
    """Progress bars go to stderr, only when it is a terminal and not ``--quiet``."""
    return sys.stderr.isatty() and not getattr(args, "quiet", False)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        result = args.func(args)
    except InputError as exc:
        print(f"thesis: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("thesis: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as exc:  # noqa: BLE001 -- a bug, not a user's mistake: say so briefly
        if "THESIS_DEBUG" in __import__("os").environ:
            raise
        print(f"thesis: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    return int(result or 0)


__all__ = ["main", "build_parser", "add_common", "subparser", "print_json", "json"]
