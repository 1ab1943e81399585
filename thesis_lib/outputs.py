"""Output paths, checked before any work is done (cli.md: bad input, exit 2).

A command calls :func:`check_file` or :func:`check_dir` on every path it will write,
before it reads its inputs or computes anything, so an unwritable output (a read-only
folder, a file where a folder should be, a folder where the file should be) is reported
at once as an :class:`~thesis_lib.errors.InputError` naming the option, instead of
failing after the whole computation. Nothing is created: the first folder that exists on
the way up is probed with a temporary file that is removed at once.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from thesis_lib.errors import InputError


def _existing_ancestor(path: Path, field: str) -> Path:
    """The nearest folder above ``path`` that exists; an InputError if a file is in the way."""
    p = path.parent
    while True:
        if p.exists() or p.is_symlink():
            if not p.is_dir():
                raise InputError(f"cannot write here: {p} is a file, not a folder",
                                 path=path, field=field)
            return p
        if p == p.parent:
            return p
        p = p.parent


def _probe(folder: Path, path: Path, field: str) -> None:
    """Create and remove a temporary file in ``folder`` (the only honest writability test)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".thesis-probe-", dir=folder)
    except OSError as exc:
        raise InputError(f"cannot write into {folder} ({exc.strerror})", path=path,
                         field=field) from None
    os.close(fd)
    os.unlink(tmp)


def check_file(path: str | Path | None, field: str = "--out") -> None:
    """Check that the file ``path`` can be written (created or replaced); None is skipped."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder, not a file", path=path, field=field)
    if path.exists():
        if not os.access(path, os.W_OK):
            raise InputError("exists and is not writable", path=path, field=field)
        _probe(path.parent, path, field)  # written atomically: a temporary file beside it
        return
    _probe(_existing_ancestor(path, field), path, field)


def check_dir(path: str | Path | None, field: str = "--out") -> None:
    """Check that files can be written into the folder ``path`` (created if missing)."""
    if path is None:
        return
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise InputError("exists and is not a folder", path=path, field=field)
        _probe(path, path, field)
        return
    _probe(_existing_ancestor(path, field), path, field)


__all__ = ["check_file", "check_dir"]
