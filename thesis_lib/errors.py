"""The project's one kind of user-facing error: bad input, named by file, line and field."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input: a file, a field or an argument that a user can fix.

    The command line turns it into one line on stderr and exit status 2, never a traceback.

    >>> str(InputError("bad number", path="run.jsonl", line=3, field="ranges[2]"))
    "run.jsonl:3: field 'ranges[2]': bad number"
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        field: str | None = None,
    ):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.field = field
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        if self.field is not None:
            where += f"field '{self.field}': "
        return where + self.message


class UsageError(InputError):
    """A command-line argument that does not make sense (exit status 2)."""
