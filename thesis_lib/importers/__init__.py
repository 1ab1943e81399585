"""Importers: other robots' recordings converted into the project's formats.

Each importer is one module here exposing ``FORMAT`` (its name on the command line),
``DESCRIPTION`` (one line) and ``convert(src, out) -> dict`` (writes traces and an
environment file into ``out``, returns a summary). ``thesis import FORMAT SRC --out DIR``
looks the format up in :data:`IMPORTERS`; adding a data set is one module and one line.
"""

from __future__ import annotations

import importlib
from types import ModuleType

# FORMAT -> module under thesis_lib.importers
IMPORTERS = {"imperial-nxt": "imperial_nxt"}


def importer(fmt: str) -> ModuleType:
    """The importer module of ``fmt`` (one of :data:`IMPORTERS`)."""
    return importlib.import_module(f"{__name__}.{IMPORTERS[fmt]}")


__all__ = ["IMPORTERS", "importer"]
