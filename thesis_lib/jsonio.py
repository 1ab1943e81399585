"""Small helpers for reading and writing the project's JSON files deterministically."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from thesis_lib.errors import InputError
from thesis_lib.precision import significant


def load_json(path: str | Path) -> Any:
    """Parse a JSON file, turning every failure into an :class:`InputError` naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not UTF-8 text ({exc.reason})", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON: {exc.msg} (column {exc.colno})", path=path,
                         line=exc.lineno) from None


WRITTEN_DIGITS = 10  # significant digits of every float a JSON file is given


def dumps(obj: Any, indent: int | None = 1) -> str:
    """Canonical JSON text: keys in insertion order, no NaN (they become ``null``), floats
    at :data:`WRITTEN_DIGITS` significant digits, so the last-digit noise of BLAS and SIMD
    kernels (a mean summed in another order on another CPU) never reaches a file."""
    return json.dumps(_clean(obj), indent=indent, allow_nan=False, ensure_ascii=True)


def write_json(path: str | Path, obj: Any, indent: int | None = 1) -> None:
    """Write ``obj`` as JSON atomically (a temporary file renamed into place)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dumps(obj, indent) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy scalars and arrays
        return _clean(obj.tolist())
    if isinstance(obj, float):
        return significant(obj, WRITTEN_DIGITS) if math.isfinite(obj) else None
    return obj


def require(obj: dict, key: str, kind, *, path, field: str, line: int | None = None):
    """``obj[key]``, checked to be of type ``kind``; else an InputError naming ``field``."""
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object", path=path, line=line, field=field)
    if key not in obj:
        raise InputError("missing", path=path, line=line, field=_join(field, key))
    value = obj[key]
    if not is_kind(value, kind):
        raise InputError(f"expected {_kind_name(kind)}, got {describe(value)}", path=path,
                         line=line, field=_join(field, key))
    return value


def number_list(value, n: int | None, *, path, field: str, line: int | None = None,
                allow_null: bool = False) -> list:
    """Check ``value`` is a list of (``n``) finite numbers (or nulls where allowed)."""
    if not isinstance(value, list):
        raise InputError(f"expected a list of numbers, got {describe(value)}", path=path,
                         line=line, field=field)
    if n is not None and len(value) != n:
        raise InputError(f"expected {n} numbers, got {len(value)}", path=path, line=line,
                         field=field)
    for i, v in enumerate(value):
        if v is None and allow_null:
            continue
        if not is_kind(v, float):
            raise InputError(f"expected a number, got {describe(v)}", path=path, line=line,
                             field=f"{field}[{i}]")
    return value


def _join(field: str, key: str) -> str:
    return f"{field}.{key}" if field else key


def is_kind(value, kind) -> bool:
    """Whether a parsed JSON ``value`` is of ``kind`` (``float``: a finite number, not a
    boolean; ``int``: an integer, not a boolean; otherwise ``isinstance``)."""
    if kind is float:  # JSON has no NaN or Infinity, though Python's parser accepts them
        return (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value))
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def _kind_name(kind) -> str:
    return {float: "a number", int: "an integer", str: "a string", list: "a list",
            dict: "an object", bool: "true or false"}.get(kind, getattr(kind, "__name__", "?"))


def describe(value) -> str:
    """What a parsed JSON ``value`` is, for an error message ("null", "the number 3", ...)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:30]!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__
