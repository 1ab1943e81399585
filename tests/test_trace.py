"""The trace format (formats.md): writing, reading, cut-off runs and every kind of bad line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import sample_records, trace_text

from thesis_lib import trace
from thesis_lib.errors import InputError


def _write(path, records, end=True):
    with trace.TraceWriter(path, records[0]) as w:
        for r in records[1:]:
            if r["record"] == "end":
                w.end(r["steps"], r["reason"])
            else:
                w.write(r)
    return path


# ---- writing and reading ------------------------------------------------------------------
def test_writer_reader_round_trip(tmp_path):
    recs = sample_records(3)
    path = _write(tmp_path / "run.jsonl", recs)
    assert path.read_text() == trace_text(recs)
    tr = trace.read_trace(path)
    assert tr.header == recs[0]
    assert tr.complete and tr.end == {"record": "end", "steps": 3, "reason": "completed"}
    assert not tr.partial_line and tr.lines == 8
    assert [s.step for s in tr.scans] == [0, 1, 2] and len(tr.moves) == 3
    s = tr.scans[1]
    assert s.line == 4 and s.t == 2.0
    np.testing.assert_allclose(s.odometry, [0.897, 0.6, 0.0])
    np.testing.assert_allclose(s.true_pose, s.odometry)
    assert s.pose is None
    np.testing.assert_allclose(s.best_pose, s.odometry)  # not localised: odometry
    np.testing.assert_allclose(s.angles, [0.0, 1.5708, 3.1416, -1.5708])
    np.testing.assert_allclose(s.ranges[:3], [1.45, 1.45, 0.85])
    assert np.isnan(s.ranges[3])
    summary = tr.summary()
    assert summary == {"path": str(path), "source": "simulated", "environment": "square",
                       "seed": 7, "steps": 3, "scans": 3, "moves": 3, "readings": 12,
                       "echoes": 9, "no_echo": 3, "goals": 0, "complete": True,
                       "state": "complete", "end_reason": "completed", "cut_off": False,
                       "partial_line": False, "localised": False}


def test_no_echo_is_written_as_null(tmp_path):
    rec = trace.scan_record(0, 0.0, [0, 0, 0], [0.0, 0.5, 1.0], [1.234567, np.nan, None])
    assert rec["ranges"] == [1.235, None, None]
    assert rec["pose"] is None and rec["true_pose"] is None
    line = trace_text([rec])
    assert '"ranges": [1.235, null, null]' in line and "NaN" not in line


def test_records_round_numbers_and_drop_negative_zero():
    rec = trace.scan_record(np.int64(2), 1.23456, np.array([-0.0, 1 / 3, -1e-9]), [0.0],
                            [2.0], pose=[1, 2, 3])
    assert rec["step"] == 2 and type(rec["step"]) is int
    assert rec["t"] == 1.235
    assert rec["odometry"] == [0.0, 0.333333, 0.0]
    assert str(rec["odometry"][0]) == "0.0" and str(rec["odometry"][2]) == "0.0"
    assert rec["pose"] == [1.0, 2.0, 3.0]
    mv = trace.move_record(0, 1.0, "turn", np.pi / 2, 1.5707, [0, 0, 1.5707])
    assert mv["command"] == {"kind": "turn", "value": 1.570796}


def test_localised_trace_places_scans_at_pose(tmp_trace_file):
    recs = sample_records(2)
    for r in recs:
        if r["record"] == "scan":
            r["pose"] = [9.0, 9.0, 0.5]
    tr = trace.read_trace(tmp_trace_file(recs))
    assert tr.summary()["localised"]
    np.testing.assert_allclose(tr.scans[0].best_pose, [9.0, 9.0, 0.5])


def test_created_comes_from_source_date_epoch(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")
    assert trace.make_header("simulated", environment="e", seed=1)["created"] == \
        "1970-01-02T00:00:00Z"
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    assert trace.created_timestamp() == "1970-01-01T00:00:00Z"
    h = trace.make_header("simulated", environment="walls", seed=3)
    assert h["source"] == "simulated" and h["sensor"]["max_range"] == 2.53
    assert h["robot"] == {"name": "ARNE", "diameter": 0.25}


def test_make_header_refuses_unknown_source():
    with pytest.raises(ValueError, match="source"):
        trace.make_header("dreamt")


def test_identical_input_gives_identical_bytes(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    a = _write(tmp_path / "a.jsonl", sample_records(4))
    b = _write(tmp_path / "b.jsonl", sample_records(4))
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes().count(b"\n") == 10


def test_writer_append_continues_a_trace(tmp_path):
    recs = sample_records(2, end=False)
    path = _write(tmp_path / "run.jsonl", recs)
    with trace.TraceWriter(path, append=True) as w:
        w.end(2, "interrupted")
    tr = trace.read_trace(path)
    assert tr.complete and tr.end["reason"] == "interrupted" and len(tr.scans) == 2
    with pytest.raises(ValueError, match="header"):
        trace.TraceWriter(tmp_path / "new.jsonl")
    with trace.TraceWriter(tmp_path / "x.jsonl", recs[0]) as w, pytest.raises(ValueError):
        w.end(0, "bored")


# ---- cut-off runs ----------------------------------------------------------------------------
def test_no_end_record_is_cut_off(tmp_trace_file):
    tr = trace.read_trace(tmp_trace_file(sample_records(3, end=False)))
    assert not tr.complete and not tr.partial_line
    assert tr.summary()["cut_off"] and tr.summary()["end_reason"] is None
    assert len(tr.scans) == 3


def test_a_cut_in_the_middle_of_a_line_is_accepted(tmp_trace_file):
    text = trace_text(sample_records(3))
    cut = text.index('"ranges"', text.index('"step": 2'))  # in the middle of the last scan
    tr = trace.read_trace(tmp_trace_file(text=text[:cut]))
    assert tr.partial_line and not tr.complete
    assert len(tr.scans) == 2 and tr.lines == 6  # the partial line 6 was dropped
    assert tr.summary()["partial_line"]


def test_every_cut_point_gives_the_complete_lines_before_it(tmp_trace_file):
    """A run cut off at any byte is a valid trace up to its last complete line."""
    data = trace_text(sample_records(2)).encode()
    header_end = data.index(b"\n")
    for k in range(header_end, len(data) + 1):
        tr = trace.read_trace(tmp_trace_file(text=data[:k]))
        lines = data[:k].split(b"\n")
        whole = lines[:-1] + ([lines[-1]] if _is_json(lines[-1]) else [])
        kinds = [json.loads(x)["record"] for x in whole]
        assert len(tr.scans) == kinds.count("scan"), k
        assert len(tr.moves) == kinds.count("move"), k
        assert tr.complete == (kinds[-1] == "end"), k
        assert tr.partial_line == (bool(lines[-1]) and not _is_json(lines[-1])), k


def _is_json(b: bytes) -> bool:
    try:
        json.loads(b)
    except ValueError:
        return False
    return True


def test_a_cut_in_a_multibyte_character_is_a_partial_line(tmp_trace_file):
    recs = sample_records(1, end=False)
    recs.append({"record": "goal", "step": 0, "t": 1.0, "note": "é"})
    data = "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in recs).encode()
    cut = data.index("é".encode()) + 1
    tr = trace.read_trace(tmp_trace_file(text=data[:cut]))
    assert tr.partial_line and len(tr.scans) == 1 and tr.goals == []


def test_only_part_of_the_header_is_an_error(tmp_trace_file):
    text = trace_text(sample_records(1))
    path = tmp_trace_file(text=text[:40])
    with pytest.raises(InputError, match="no complete header") as exc:
        trace.read_trace(path)
    assert exc.value.path == str(path) and exc.value.line == 1


def test_empty_file_is_an_error(tmp_trace_file):
    with pytest.raises(InputError, match="empty file") as exc:
        trace.read_trace(tmp_trace_file(text=""))
    assert exc.value.line == 1


def test_complete_prefix_length(tmp_trace_file):
    text = trace_text(sample_records(1))
    path = tmp_trace_file(text=text + '{"record": "sc')
    assert trace.complete_prefix_length(path) == len(text.encode())


# ---- bad traces: each names file, line and field ------------------------------------------
def _lines(records):
    return [json.dumps(r) for r in records]


def _bad(change):
    """A trace of 2 scans (lines 2 and 4) and an end (line 6), changed by ``change``."""
    lines = _lines(sample_records(2))
    change(lines)
    return "\n".join(lines) + "\n"


def _edit(lineno, **changes):
    """Change keys of the record on line ``lineno`` (``None`` deletes the key)."""
    def change(lines):
        rec = json.loads(lines[lineno - 1])
        for key, value in changes.items():
            if value is None:
                rec.pop(key, None)
            else:
                rec[key] = value
        lines[lineno - 1] = json.dumps(rec)
    return change


BAD_TRACES = {
    "malformed JSON in the middle": (lambda ls: ls.__setitem__(2, ls[2][:-5]), 3, None,
                                     "malformed JSON"),
    "empty line in the middle": (lambda ls: ls.insert(2, ""), 3, None, "empty line"),
    "not an object": (lambda ls: ls.insert(2, "[1, 2]"), 3, None, "JSON object"),
    "unknown record kind": (_edit(3, record="teleport"), 3, "record",
                            "unknown record kind 'teleport'"),
    "record kind missing": (_edit(3, record=None), 3, "record", "missing"),
    "missing header": (lambda ls: ls.pop(0), 1, "record", "line 1 must be the header"),
    "a second header": (lambda ls: ls.insert(3, ls[0]), 4, "record", "second header"),
    "wrong format": (_edit(1, format="arne-log"), 1, "format", "arne-trace"),
    "wrong version": (_edit(1, version=2), 1, "version", "unsupported version 2"),
    "version a string": (_edit(1, version="1"), 1, "version", "expected an integer"),
    "unknown source": (_edit(1, source="dream"), 1, "source", "simulated, serial, converted"),
    "missing created": (_edit(1, created=None), 1, "created", "missing"),
    "simulated without seed": (_edit(1, seed=None), 1, "seed", "missing"),
    "simulated seed a string": (_edit(1, seed="3"), 1, "seed", "expected an integer"),
    "simulated without environment": (_edit(1, environment=None), 1, "environment",
                                      "missing"),
    "negative max range": (_edit(1, sensor={"max_range": -1}), 1, "sensor.max_range",
                           "positive"),
    "record after end": (lambda ls: ls.append(ls[1]), 7, "record", "after the 'end'"),
    "ranges length mismatch": (_edit(4, ranges=[1.0, 2.0]), 4, "ranges",
                               "expected 4 numbers, got 2"),
    "a range a string": (_edit(4, ranges=[1.0, "far", None, 2.0]), 4, "ranges[1]",
                         "expected a number"),
    "negative range": (_edit(4, ranges=[1.0, -0.5, None, 2.0]), 4, "ranges[1]",
                       "negative range"),
    "a range of 1e300 m": (_edit(4, ranges=[1.0, 1e300, None, 2.0]), 4, "ranges[1]",
                           "above the sensor's maximum 2.53 m (the header's"),
    "a range just above 2.53 m": (_edit(4, ranges=[1.0, 2.0, None, 2.54]), 4, "ranges[3]",
                                  "above the sensor's maximum 2.53 m"),
    "a range above the header's own maximum": (
        lambda ls: (_edit(1, sensor={"max_range": 1.5})(ls),
                    _edit(4, ranges=[1.0, 1.6, None, 1.2])(ls)), 4, "ranges[1]",
        "above the sensor's maximum 1.5 m"),
    "no sensor in the header: the ARNE sonar's maximum": (
        lambda ls: (_edit(1, sensor=None)(ls), _edit(4, ranges=[1.0, 2.6, None, 1.2])(ls)),
        4, "ranges[1]", "the ARNE sonar's; the header gives no sensor.max_range"),
    "null angle": (_edit(4, angles=[0.0, None, 1.0, 2.0]), 4, "angles[1]", "got null"),
    "odometry 1e300 m away": (_edit(2, odometry=[1e300, 0.0, 0.0]), 2, "odometry[0]",
                              "more than 10000 m from the origin"),
    "a move's odometry beyond 10 km": (_edit(3, odometry=[0.0, -2e4, 0.0]), 3,
                                       "odometry[1]", "more than 10000 m"),
    "missing odometry": (_edit(2, odometry=None), 2, "odometry", "missing"),
    "odometry of 2 numbers": (_edit(2, odometry=[0.0, 1.0]), 2, "odometry",
                              "expected 3 numbers"),
    "pose not a list": (_edit(2, pose="here"), 2, "pose", "list of numbers"),
    "negative step": (_edit(2, step=-1), 2, "step", "negative"),
    "step a float": (_edit(2, step=1.5), 2, "step", "expected an integer"),
    "t missing": (_edit(2, t=None), 2, "t", "missing"),
    "move kind unknown": (_edit(3, command={"kind": "jump", "value": 1}), 3, "command.kind",
                          "forward or turn"),
    "move without value": (_edit(3, command={"kind": "turn"}), 3, "command.value",
                           "missing"),
    "move measured a string": (_edit(3, measured="0.3"), 3, "measured", "expected a number"),
    "end without reason": (_edit(6, reason=None), 6, "reason", "missing"),
    "end with unknown reason": (_edit(6, reason="tired"), 6, "reason",
                                "completed, interrupted, error"),
}


@pytest.mark.parametrize("case", BAD_TRACES)
def test_bad_trace_names_file_line_and_field(case, tmp_trace_file):
    change, line, field, message = BAD_TRACES[case]
    path = tmp_trace_file(text=_bad(change))
    with pytest.raises(InputError) as exc:
        trace.read_trace(path)
    err = exc.value
    assert (err.path, err.line, err.field) == (str(path), line, field)
    assert message in err.message
    text = str(err)
    assert text.startswith(f"{path}:{line}: ") and "\n" not in text


def test_not_utf8_in_the_middle_names_the_line(tmp_trace_file):
    data = trace_text(sample_records(1)).encode()
    first = data.index(b"\n") + 1
    path = tmp_trace_file(text=data[:first] + b'{"record": "\xff"}\n' + data[first:])
    with pytest.raises(InputError, match="not UTF-8") as exc:
        trace.read_trace(path)
    assert exc.value.line == 2


def test_infinite_time_is_rejected(tmp_trace_file):
    text = _bad(lambda ls: ls.__setitem__(1, ls[1].replace('"t": 0.0', '"t": Infinity')))
    with pytest.raises(InputError) as exc:
        trace.read_trace(tmp_trace_file(text=text))
    assert (exc.value.line, exc.value.field) == (2, "t")


def test_ranges_up_to_the_headers_maximum_are_accepted(tmp_trace_file):
    """The bound is the header's sensor (an NXT trace's 2.67 m), else the ARNE sonar's."""
    recs = sample_records(1)
    recs[0]["sensor"] = {"max_range": 2.67, "resolution": 0.01}
    recs[1]["ranges"] = [2.67, 2.6, None, 0.0]
    assert trace.read_trace(tmp_trace_file(recs)).scans[0].ranges[0] == 2.67
    recs[0].pop("sensor")
    recs[1]["ranges"] = [2.53, 2.5, None, 0.0]
    assert trace.read_trace(tmp_trace_file(recs)).scans[0].ranges[0] == 2.53


@pytest.mark.parametrize("end, state", [({"reason": "completed"}, "complete"),
                                        ({"reason": "interrupted"}, "interrupted"),
                                        ({"reason": "error", "message": "lost"}, "error"),
                                        (None, "cut off")])
def test_trace_check_tells_the_state_truthfully(end, state, tmp_trace_file, capsys):
    from thesis_lib.cli import main

    recs = sample_records(2, end=False)
    if end is not None:
        recs.append({"record": "end", "steps": 2, **end})
    path = tmp_trace_file(recs)
    tr = trace.read_trace(path)
    assert tr.state == state and tr.summary()["complete"] == (state == "complete")
    assert main(["trace", "check", str(path)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    words = {"complete": "complete", "interrupted": "interrupted",
             "error": "ended by an error: lost", "cut off": "cut off"}
    assert first.startswith(f"{path}: valid trace, {words[state]}")
    if state != "complete":
        assert "complete" not in first
    assert main(["trace", "check", str(path), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_unknown_keys_are_ignored(tmp_trace_file):
    recs = sample_records(2)
    recs[0]["operator"] = "KDH"
    recs[1]["battery_mv"] = 11900
    recs[2]["command"]["speed"] = "slow"
    recs[-1]["wall_clock"] = 12.5
    tr = trace.read_trace(tmp_trace_file(recs))
    assert tr.complete and len(tr.scans) == 2 and tr.header["operator"] == "KDH"


def test_real_captures_need_no_seed(tmp_trace_file):
    recs = sample_records(1)
    recs[0] = trace.make_header("serial", created="2026-12-13T10:00:00Z")
    assert recs[0]["seed"] is None and recs[0]["environment"] is None
    tr = trace.read_trace(tmp_trace_file(recs))
    assert tr.header["source"] == "serial" and tr.complete


def test_iter_records_streams_line_numbers(tmp_trace_file):
    pairs = list(trace.iter_records(tmp_trace_file()))
    assert [n for n, _ in pairs] == list(range(1, 9))
    assert [r["record"] for _, r in pairs] == ["header", "scan", "move", "scan", "move", "scan",
                                               "move", "end"]


def test_missing_trace_file_is_named(tmp_path):
    with pytest.raises(InputError, match="no such file") as exc:
        trace.read_trace(tmp_path / "none.jsonl")
    assert exc.value.path == str(tmp_path / "none.jsonl")


@pytest.mark.parametrize("text", ["", '{"record": "header", "format": "arne-tr'])
def test_iter_scans_refuses_a_trace_with_no_complete_header_line(tmp_path, text):
    path = tmp_path / "cut.jsonl"
    path.write_text(text)
    scans = trace.iter_scans(path)
    with pytest.raises(InputError) as info:
        next(scans)
    assert info.value.line == 1 and "header" in str(info.value)
