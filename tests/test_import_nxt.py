"""The Imperial NXT importer: valid traces, every reading accounted for, the arena as a room."""

import numpy as np
import pytest

from thesis_lib import cli, paths, trace, world
from thesis_lib.errors import InputError
from thesis_lib.importers import IMPORTERS, imperial_nxt

SRC = paths.IMPERIAL_NXT


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("nxt")
    summary = imperial_nxt.convert(SRC, out)
    return out, summary


def test_trace_passes_trace_check(imported, capsys):
    out, _ = imported
    assert cli.main(["trace", "check", str(out / imperial_nxt.TRACE_NAME), "--json"]) == 0
    assert '"source": "converted"' in capsys.readouterr().out


def test_every_reading_is_accounted_for(imported):
    out, _ = imported
    tr = trace.read_trace(out / imperial_nxt.TRACE_NAME)
    assert tr.complete and len(tr.scans) == 5
    records = [r for _, r in trace.iter_records(out / imperial_nxt.TRACE_NAME)
               if r["record"] == "scan"]
    for k, (scan, rec) in enumerate(zip(tr.scans, records, strict=True)):
        raw = np.loadtxt(SRC / "scans-360" / f"loc_{k:02d}.dat").astype(int)
        assert len(scan.angles) + len(rec["dropouts"]) == 360
        assert rec["dropouts"] == np.flatnonzero(raw == 0).tolist()
        kept = raw[raw != 0]
        assert np.isnan(scan.ranges).sum() == (raw == 267).sum()
        echo = kept != 267
        np.testing.assert_allclose(scan.ranges[echo], kept[echo] / 100.0)
        np.testing.assert_allclose(np.degrees(scan.angles), np.flatnonzero(raw != 0),
                                   atol=1e-4)


def test_poses_and_unknown_heading(imported):
    out, _ = imported
    tr = trace.read_trace(out / imperial_nxt.TRACE_NAME)
    assert tr.header["heading_known"] is False
    assert tr.header["sensor"]["max_range"] == pytest.approx(2.67)
    positions = [[0.84, 0.30], [1.80, 0.30], [1.80, 0.54], [1.38, 0.54], [1.38, 1.68]]
    for s, p in zip(tr.scans, positions, strict=True):
        np.testing.assert_allclose(s.pose, p + [0.0])
        assert s.true_pose is None


def test_environment_is_the_arena_with_unknown_surfaces(imported):
    out, _ = imported
    env = world.load_environment(out / imperial_nxt.ENV_FILE)
    assert env.name == "imperial-nxt" and len(env.walls) == 8
    assert all(w.surface == "unknown" for w in env.walls)
    assert sum(w.length for w in env.walls) == pytest.approx(8.82)
    assert len(env.starts) == 5


def test_conversion_is_byte_identical(imported, tmp_path):
    out, _ = imported
    imperial_nxt.convert(SRC, tmp_path)
    for name in (imperial_nxt.TRACE_NAME, imperial_nxt.ENV_FILE):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes()


def test_bad_scan_file_names_the_line(tmp_path):
    bad = tmp_path / "loc_00.dat"
    bad.write_text("12\nx\n" + "30\n" * 358)
    with pytest.raises(InputError, match=r"loc_00.dat:2"):
        imperial_nxt.read_scan(bad)


def test_cli_bad_source_exits_2(tmp_path, capsys):
    assert cli.main(["import", "imperial-nxt", str(tmp_path / "nope"), "--out",
                     str(tmp_path / "o")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert "imperial-nxt" in IMPORTERS


def test_any_number_of_scans_and_positions(tmp_path):
    # the importer is not tied to five scans: two scan files and two positions
    src = tmp_path / "src"
    (src / "scans-360").mkdir(parents=True)
    import json

    arena = json.loads((SRC / "arena.json").read_text())
    arena["scan_positions"] = arena["scan_positions"][:2]
    (src / "arena.json").write_text(json.dumps(arena))
    for k in (0, 3):
        (src / "scans-360" / f"loc_{k:02d}.dat").write_bytes(
            (SRC / "scans-360" / f"loc_{k:02d}.dat").read_bytes())
    summary = imperial_nxt.convert(src, tmp_path / "out")
    tr = trace.read_trace(tmp_path / "out" / imperial_nxt.TRACE_NAME)
    assert len(tr.scans) == len(summary["scans"]) == 2
    np.testing.assert_allclose(tr.scans[1].odometry[:2], np.array(arena["scan_positions"][1]) / 100)
    arena["scan_positions"] = arena["scan_positions"][:1]
    (src / "arena.json").write_text(json.dumps(arena))
    with pytest.raises(InputError, match="2 scan files but 1 scan positions"):
        imperial_nxt.convert(src, tmp_path / "out")
