"""Importer for the Imperial College Lego NXT arena scans (``data/external/imperial-nxt``).

The source (its ``README.md``): ``arena.json`` gives the arena's wall segments and the
five hand-placed scan positions in cm; ``scans-360/loc_0N.dat`` holds scan N, 360 integer
lines in cm, line k taken after the robot turned k degrees counter-clockwise in place
from its unlogged starting heading. The recording code added the sensor's 12 cm offset
to every value, so 267 (255 + 12) means no echo, and 0 means a dropout (no reading fell
into that 1-degree bin).

How each reading is converted (the decisions, also in ``docs/decisions.md``):

- Range: kept *centre-referenced*, ``value / 100`` m, as the recording code intended.
  The sensor sits 12 cm from the rotation centre and points radially outward along the
  bearing, so the point ``value`` cm from the centre along the bearing is exactly the
  point the sensor ranged along its axis; the project's mappers, which put the sensor at
  the robot's centre, then see the right geometry on the beam axis. (The perpendicular
  distance to a wall at incidence theta differs by ``0.12 (1 - cos theta)`` m, under
  0.5 cm within 16 degrees of the normal.) The header says so (``range_reference``).
- 267 becomes ``null`` (no echo); the header's ``max_range`` is 2.55 + 0.12 = 2.67 m.
- 0 (dropout) is left out of ``angles`` / ``ranges``; its index is listed in the scan's
  optional ``dropouts``, so ``len(angles) + len(dropouts) == 360`` for every scan.
- Pose: ``pose`` and ``odometry`` are ``[x, y, 0]``, the scan position with the nominal
  heading 0 (facing +x); the heading is unknown: header ``heading_known: false`` and
  ``heading_range`` (rad, the README's +-20 degrees), scan ``heading_unknown: true``.
  ``true_pose`` is null: the positions were set by hand, the headings not measured.
- ``t`` is the scan's index (no times were recorded), there are no ``move`` records (the
  robot was carried between positions), and the last record is ``end``.

The arena becomes an environment file with every wall's surface ``unknown`` (nobody
recorded the materials), ``starts`` = the scan positions with heading 0.

Nothing is written until everything has been read and checked: the source's
``SHA256SUMS`` manifest (when it has one, every file read must be listed and match), the
arena's numbers (finite, walls of non-zero length), every scan file (size, text, one
integer a line within the sensor's values) and the output folder (a folder, writable).
Then each output is written to a temporary file beside it and renamed into place, so a
failure leaves existing outputs exactly as they were.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from thesis_lib import trace
from thesis_lib.errors import InputError
from thesis_lib.jsonio import dumps, load_json, number_list
from thesis_lib.outputs import check_dir, check_file
from thesis_lib.world import Environment, Wall

FORMAT = "imperial-nxt"
DESCRIPTION = "Imperial College robotics arena, Lego NXT ultrasonic sensor: 5 x 360 readings"
ENV_NAME = "imperial-nxt"
TRACE_NAME = "scans-360.jsonl"
ENV_FILE = f"{ENV_NAME}.json"
MANIFEST = "SHA256SUMS"
MAX_SCAN_BYTES = 64 * 1024  # a 360-line scan is about 1.3 kB; larger is not a scan file
SOURCE = ("FilWisher/py-robot @ 5ee4aa3168179b439199a5ceed6f560c9c2d81ac (Imperial College "
          "robotics coursework, March 2016)")


@dataclass(frozen=True)
class NxtFormat:
    """The recording's conventions (the data's README) and the sensor's properties."""

    readings: int = 360  # lines per scan, one per degree turned
    step: float = float(np.radians(1.0))  # rad between consecutive lines
    unit: float = 0.01  # m per recorded unit (cm)
    offset: float = 0.12  # m, sensor to rotation centre, already added to every value
    no_echo: int = 267  # 255 + 12: the sensor's "no echo"
    dropout: int = 0  # no reading in that 1-degree bin
    max_range: float = 2.67  # m, 2.55 + 0.12: the no-echo value, centre-referenced
    resolution: float = 0.01  # m, 1 cm
    reliable_range: float = 2.22  # m, 2.10 m (calibration notes) + the 12 cm offset
    heading_range: float = float(np.radians(20.0))  # rad, heading unknown to +-20 deg


NXT = NxtFormat()
ROBOT = {"name": "Lego NXT (Imperial College robotics course)"}  # size not recorded


def read_arena(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The arena file: wall segments ``(K, 4)`` ``[x1, y1, x2, y2]`` and scan positions
    ``(N, 2)``, both converted from cm to metres. Every number must be finite (JSON has
    no NaN or Infinity) and every wall must have two distinct ends."""
    obj = load_json(path)
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object", path=path)
    if obj.get("units") != "cm":
        raise InputError(f"expected 'cm', got {obj.get('units')!r}", path=path, field="units")
    out = []
    for key, width in (("walls", 4), ("scan_positions", 2)):
        v = obj.get(key)
        if not isinstance(v, list) or not v:
            raise InputError("missing or not a non-empty list", path=path, field=key)
        for k, row in enumerate(v):
            number_list(row, width, path=path, field=f"{key}[{k}]")
        out.append(np.asarray(v, dtype=float) * NXT.unit)
    walls = out[0]
    for k, w in enumerate(walls):
        if w[0] == w[2] and w[1] == w[3]:
            raise InputError("a wall needs two distinct ends", path=path, field=f"walls[{k}]")
    return walls, out[1]


def read_scan(path: str | Path, fmt: NxtFormat = NXT) -> np.ndarray:
    """One ``loc_0N.dat``: ``fmt.readings`` integers (cm), one a line, checked."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_SCAN_BYTES:
            raise InputError(f"{size} bytes: too large for a scan of {fmt.readings} lines "
                             f"(at most {MAX_SCAN_BYTES})", path=path)
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path=path) from None
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    for k, raw in enumerate(lines):
        if any(b > 126 or (b < 32 and b not in (9, 13)) for b in raw):
            raise InputError("not a text file of integers (binary data)", path=path,
                             line=k + 1)
    if len(lines) != fmt.readings:
        raise InputError(f"expected {fmt.readings} lines, got {len(lines)}", path=path)
    values = np.empty(fmt.readings, dtype=int)
    for k, raw in enumerate(lines):
        text = raw.decode("ascii").strip()
        if not text.isdigit():  # no sign, no decimal point, no NaN or Infinity
            raise InputError(f"expected a whole number of cm, got {text[:20]!r}", path=path,
                             line=k + 1)
        v = int(text)
        if not 0 <= v <= fmt.no_echo:
            raise InputError(f"value {v} outside 0..{fmt.no_echo}", path=path, line=k + 1)
        values[k] = v
    return values


def read_manifest(src: str | Path) -> dict[str, str] | None:
    """The source's ``SHA256SUMS`` (``sha256  relative/path`` a line), or None without one."""
    path = Path(src) / MANIFEST
    if not path.exists():
        return None
    sums = {}
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the checksums ({exc})", path=path) from None
    for k, line in enumerate(text.splitlines()):
        parts = line.split()
        if len(parts) != 2 or len(parts[0]) != 64 or not all(
                c in "0123456789abcdef" for c in parts[0]):
            raise InputError("expected 'SHA256  PATH'", path=path, line=k + 1)
        sums[parts[1]] = parts[0]
    return sums


def verify(src: str | Path, files: list[Path], sums: dict[str, str] | None) -> None:
    """Check every file the import reads against the manifest (nothing to check without one)."""
    if sums is None:
        return
    src = Path(src)
    for f in files:
        name = f.relative_to(src).as_posix()
        if name not in sums:
            raise InputError(f"{name} is not listed", path=src / MANIFEST)
        digest = hashlib.sha256(f.read_bytes()).hexdigest()
        if digest != sums[name]:
            raise InputError(f"sha256 {digest[:12]}... differs from the manifest's "
                             f"{sums[name][:12]}...: the source file changed", path=f)


def convert_scan(values, fmt: NxtFormat = NXT) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Bearings (rad), ranges (m, NaN = no echo) and dropout indices of one scan's values.

    >>> a, r, drop = convert_scan(np.array([126, 267, 0, 30]), NxtFormat(readings=4))
    >>> np.degrees(a).round().tolist(), r.tolist(), drop
    ([0.0, 1.0, 3.0], [1.26, nan, 0.3], [2])
    """
    values = np.asarray(values, dtype=int)
    k = np.arange(len(values))
    keep = values != fmt.dropout
    ranges = np.where(values == fmt.no_echo, np.nan, values * fmt.unit)
    return k[keep] * fmt.step, ranges[keep], k[~keep].tolist()


def scan_files(src: str | Path) -> list[Path]:
    """The scan files ``scans-360/loc_*.dat`` of the source folder, in order."""
    files = sorted((Path(src) / "scans-360").glob("loc_*.dat"))
    if not files:
        raise InputError("no scans-360/loc_*.dat files", path=src)
    return files


def environment(walls: np.ndarray, positions: np.ndarray) -> Environment:
    """The arena as an environment: surfaces ``unknown``, starts at the scan positions."""
    ws = [Wall(f"w{k}", (float(w[0]), float(w[1])), (float(w[2]), float(w[3])), "unknown")
          for k, w in enumerate(walls)]
    return Environment(ENV_NAME, f"Imperial College robotics arena, real Lego NXT sonar "
                       f"scans from {SOURCE}; wall materials not recorded", ws,
                       starts=[(float(x), float(y), 0.0) for x, y in positions])


def check_output_folder(out: Path) -> None:
    """``out`` is (or can be made) a writable folder and its two files can be replaced:
    :mod:`thesis_lib.outputs`' checks, run before anything is read."""
    check_dir(out)
    for name in (ENV_FILE, TRACE_NAME):
        check_file(out / name)


def convert(src: str | Path, out: str | Path, fmt: NxtFormat = NXT) -> dict:
    """Convert the source folder into ``out/imperial-nxt.json`` and ``out/scans-360.jsonl``.

    Everything is read and checked first; the outputs are then replaced atomically, so a
    bad source never touches existing outputs. Returns a summary: files written, and per
    scan the readings, echoes, no-echo readings and dropouts (which add up to
    ``fmt.readings``).
    """
    src, out = Path(src), Path(out)
    check_output_folder(out)  # before anything is read (cli.md: outputs are checked first)
    if not src.is_dir():
        raise InputError("not a folder", path=src)
    sums = read_manifest(src)
    files = scan_files(src)
    verify(src, [src / "arena.json", *files], sums)
    walls, positions = read_arena(src / "arena.json")
    if len(files) != len(positions):
        raise InputError(f"{len(files)} scan files but {len(positions)} scan positions",
                         path=src / "arena.json", field="scan_positions")
    scans = [read_scan(path, fmt) for path in files]

    env = environment(walls, positions)
    header = trace.make_header(
        "converted", environment=ENV_NAME, created=trace.created_timestamp(), robot=ROBOT,
        sensor={"max_range": fmt.max_range, "resolution": fmt.resolution},
        notes=f"converted from {SOURCE}; ranges centre-referenced (the recording code "
              f"added the {fmt.offset:g} m sensor offset); headings unknown",
        heading_known=False, heading_range=round(fmt.heading_range, 6),
        range_reference="centre", sensor_offset=fmt.offset,
        readings_per_scan=fmt.readings, reliable_range=fmt.reliable_range)
    summary = {"format": FORMAT, "environment": str(out / ENV_FILE),
               "trace": str(out / TRACE_NAME), "scans": []}
    records = [header]
    for k, (path, pos, values) in enumerate(zip(files, positions, scans, strict=True)):
        angles, ranges, drops = convert_scan(values, fmt)
        pose = [pos[0], pos[1], 0.0]
        records.append(trace.scan_record(k, float(k), pose, angles, ranges, pose=pose,
                                         heading_unknown=True, dropouts=drops,
                                         source_file=f"scans-360/{path.name}"))
        echoes = int(np.isfinite(ranges).sum())
        summary["scans"].append({"file": path.name, "readings": len(values),
                                 "echoes": echoes, "no_echo": len(ranges) - echoes,
                                 "dropouts": len(drops)})
    records.append({"record": "end", "steps": len(files), "reason": "completed"})
    trace_text = "".join(dumps(r, indent=None) + "\n" for r in records)
    env_text = dumps(env.to_json()) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    _replace_all(out, {ENV_FILE: env_text, TRACE_NAME: trace_text})
    return summary


def _replace_all(out: Path, texts: dict[str, str]) -> None:
    """Write every file to a temporary beside it, force it to disk, then rename each into
    place: an existing output is replaced whole or not at all."""
    tmps = []
    try:
        for name, text in texts.items():
            tmp = out / f".{name}.importing"
            with open(tmp, "w", encoding="utf-8", newline="\n") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            tmps.append((tmp, out / name))
        for tmp, target in tmps:
            os.replace(tmp, target)
    finally:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)


__all__ = ["FORMAT", "DESCRIPTION", "NxtFormat", "NXT", "read_arena", "read_scan",
           "read_manifest", "verify", "convert_scan", "environment", "convert"]
