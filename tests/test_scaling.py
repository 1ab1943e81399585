"""The faster grid mappers and trace reader (issue 21) give the same maps, bit for bit.

Three kinds of check:

- whole maps: ``thesis map``'s build of 30 scans of two committed traces, for elfes,
  limcho and neural, hashes to the bytes the code wrote before it was made faster (the
  SHA-256 of each map file, made from that code and frozen here);
- the updates, scan by scan: the beam-restricted Elfes and Lim and Cho updates and the
  blockwise neural network equal reference implementations that evaluate every
  (reading, cell) pair and every neuron, the formulas as first written (below), exactly;
- the reader holds a long trace compactly: bytes per scan stay level as the trace grows.
"""

from __future__ import annotations

import hashlib
import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.special import logit

from thesis_lib import geometry, trace
from thesis_lib.commands.map import build, select_scans
from thesis_lib.mapping import certainty, neural
from thesis_lib.mapping.grid import Grid

ROOT = Path(__file__).resolve().parent.parent

# SHA-256 of the map files the code wrote before issue 21 (30 scans, default model), of two
# traces the physical world (issue 18) left byte-identical as model-world files. The walls
# run's first 30 scans are kept in tests/fixtures as they were then: the pipeline's run
# changed with the wall follower's circling check (issue 17, docs/decisions.md, the robot)
WALLS = "tests/fixtures/walls-run-00-model-world-30-scans.jsonl"
FROZEN = {
    (WALLS, "elfes"):
        "7900003ca5e414b1cfd793e9cc3c1459f95be596debea8511d0cee55a062ae2c",
    (WALLS, "limcho"):
        "f09c373f4fcc7fa9c3a8a597f579f0f4ff313c17f6e74a9024d1c5c77847f332",
    (WALLS, "neural"):
        "5ef1c09eb064708206a19e8f9995ca6f221bf3571d3de4f64deca4ce9a6f70b4",
    ("data/raw/runs-model-world/mixed/run-01.jsonl", "elfes"):
        "ebf9c7470e723db07dfff715741a17d0d6bb7260623be20343d03b6ce6336488",
    ("data/raw/runs-model-world/mixed/run-01.jsonl", "limcho"):
        "92340804d9ccba879f10982707fb729baa00e1e5c723b55f3822218c79ea3cad",
    ("data/raw/runs-model-world/mixed/run-01.jsonl", "neural"):
        "7f896016086049143186515900bf100b14d9bb2877c17d8d8c32d4f8d575e727",
}


@pytest.mark.parametrize(("path", "method"), sorted(FROZEN))
def test_map_file_is_byte_identical_to_the_frozen_one(path, method, tmp_path):
    src = ROOT / path
    if not src.exists():
        pytest.skip(f"{path} not built (pipeline output)")
    scans = select_scans(trace.read_trace(src).scans, 30, 1)
    result, _ = build(method, scans, None)
    out = tmp_path / "map.json"
    result.save(out)
    assert hashlib.sha256(out.read_bytes()).hexdigest() == FROZEN[(path, method)]


# ---- the dense references: every (reading, cell) pair, as first written -------------------
def dense_geometry(win, heading, angles, ranges, max_range):
    a = np.asarray(angles, dtype=float).ravel()
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < max_range - 1e-9)
    rr = np.where(echo, r, max_range)
    dphi = geometry.wrap_angle(win.bearing[None, :] - (heading + a)[:, None])
    return win.dist[None, :], dphi, rr[:, None], echo[:, None]


def dense_elfes(logodds, grid, pose, angles, ranges, p):
    win = certainty._Window(grid, pose[:2], p.max_range + p.arc_half_width + grid.resolution)
    d, dphi, r, echo = dense_geometry(win, float(pose[2]), angles, ranges, p.max_range)
    e, o = certainty.beam_profiles(d, dphi, r, echo, p)
    dl = (logit(0.5 - (0.5 - p.p_empty) * e) + logit(0.5 + (p.p_occupied - 0.5) * o)).sum(0)
    logodds[win.flat] += dl


def dense_limcho(logodds, orient, grid, pose, angles, ranges, p):
    win = certainty._Window(grid, pose[:2], p.max_range + p.arc_half_width + grid.resolution)
    d, dphi, r, echo = dense_geometry(win, float(pose[2]), angles, ranges, p.max_range)
    e, o = certainty.beam_profiles(d, dphi, r, echo, p)
    rho = certainty.range_confidence_factor(r, p.max_range, p.range_weight, p.rcf_exponent)
    n = certainty.normal_bin(win.bearing, p.orientations)
    cols = np.arange(len(n))
    gain = np.prod(1.0 + rho * o / p.c, axis=0)
    q = orient[:, win.flat]
    q[n, cols] *= gain
    q /= q.sum(axis=0, keepdims=True)
    np.maximum(q, p.q_floor, out=q)
    q /= q.sum(axis=0, keepdims=True)
    orient[:, win.flat] = q
    h = np.minimum(1.0, p.orientations * q[n, cols])[None, :]
    dl = (logit(0.5 - (0.5 - p.p_empty) * rho * e * h)
          + logit(0.5 + (p.p_occupied - 0.5) * rho * o * h)).sum(0)
    logodds[win.flat] += dl


def random_scans(n, seed, size=4.0):
    """Scans at random poses with ranges from 0 to beyond the maximum, and no echoes."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = np.array([*rng.uniform(0.0, size, 2), rng.uniform(-np.pi, np.pi)])
        angles = np.radians(np.arange(20) * 18.0)
        ranges = rng.uniform(0.0, 2.7, 20)
        ranges[rng.random(20) < 0.15] = np.nan
        ranges[rng.random(20) < 0.05] = rng.uniform(0.0, 0.1)  # inside the arc's depth
        out.append((pose, angles, ranges))
    # a sensor exactly on a cell centre, and beams along the -pi / pi seam
    out.append((np.array([1.05, 2.05, np.pi]), np.array([0.0, 1e-12, -1e-12, np.pi]),
                np.array([1.0, 0.5, np.nan, 2.0])))
    return out


def test_elfes_and_limcho_updates_equal_the_dense_formulas_bit_for_bit():
    scans = random_scans(25, seed=3)
    grid = Grid.covering([-3.0, -3.0], [7.0, 7.0], 0.1, margin=0.1)
    for method in ("elfes", "limcho"):
        p = certainty.LimChoParams()
        fast, slow = np.zeros(grid.marks.size), np.zeros(grid.marks.size)
        of = np.full((p.orientations, grid.marks.size), 1.0 / p.orientations)
        os_ = of.copy()
        for pose, a, r in scans:
            if method == "elfes":
                certainty.elfes_update(fast, grid, pose, a, r, p)
                dense_elfes(slow, grid, pose, a, r, p)
            else:
                certainty.limcho_update(fast, of, grid, pose, a, r, p)
                dense_limcho(slow, os_, grid, pose, a, r, p)
        assert np.count_nonzero(fast) > 1000
        assert np.array_equal(fast, slow), method  # bit for bit, not approximately
        assert np.array_equal(of, os_), method


def dense_feedforward_line(angles, ranges, p, robot, heading):
    n, kk, res = p.size, p.orientations, p.resolution
    c = n // 2
    o = np.asarray(robot, dtype=float).reshape(2)
    a = np.asarray(angles, dtype=float).ravel() + float(heading)
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < p.max_range - 1e-9)
    z_line = np.zeros(kk * n * n)
    if echo.any():
        ra, rr = a[echo], r[echo]
        q = rr[:, None] * geometry.unit(ra)
        w = int(np.ceil(p.field_cutoff * p.sigma_par / res))
        off = np.arange(-w, w + 1)
        qg = q + o
        ci = np.rint(qg[:, 1] / res).astype(int) + c
        cj = np.rint(qg[:, 0] / res).astype(int) + c
        ii, jj = np.broadcast_arrays(ci[:, None, None] + off[None, :, None],
                                     cj[:, None, None] + off[None, None, :])
        centre = np.stack([(jj - c) * res - o[0], (ii - c) * res - o[1]], axis=-1)
        theta = p.orientation_angles
        z = neural.line_receptive_field(q[:, None, None, None, :], centre[:, None],
                                        theta[None, :, None, None], p)
        ok = (ii >= 0) & (ii < n) & (jj >= 0) & (jj < n)
        flat = (np.arange(kk)[None, :, None, None] * n * n + (ii * n + jj)[:, None])
        okk = np.broadcast_to(ok[:, None], z.shape)
        z_line = np.bincount(flat[okk], weights=z[okk], minlength=kk * n * n)
    return z_line.reshape(kk, n, n)


def dense_feedforward_fs(angles, ranges, p, robot, heading):
    n, res = p.size, p.resolution
    c = n // 2
    o = np.asarray(robot, dtype=float).reshape(2)
    a = np.asarray(angles, dtype=float).ravel() + float(heading)
    r = np.asarray(ranges, dtype=float).ravel()
    echo = np.isfinite(r) & (r < p.max_range - 1e-9)
    fs_r = np.where(echo, r, p.max_range)
    q = fs_r[:, None] * geometry.unit(a)
    reach = int(np.ceil(p.max_range / res)) + 2
    lo, hi = max(c - reach, 0), min(c + reach + 1, n)
    cells = neural.cell_positions(p)[lo:hi, lo:hi] - o
    z_fs = np.zeros((n, n))
    z_fs[lo:hi, lo:hi] = neural.free_space_receptive_field(q[:, None, None, :], cells[None],
                                                           p).sum(axis=0)
    return z_fs


def dense_recurrent(y_line, y_fs, kernels, p):
    yl, yf = np.asarray(y_line, float), np.asarray(y_fs, float)
    boxed = np.stack([ndimage.correlate(yl[m], kernels[m], mode="constant", cval=0.0)
                      for m in range(len(kernels))])
    total = boxed.sum(axis=0)
    line_in = p.w_same * (boxed - yl) + p.w_other * (total - boxed)
    if yf.any():
        line_in += p.w_fs_to_line * np.stack(
            [ndimage.correlate(yf, kernels[m], mode="constant", cval=0.0)
             for m in range(len(kernels))])
    return line_in, p.w_line_to_fs * total


def test_neural_network_equals_the_dense_formulas_bit_for_bit():
    p = neural.NeuralParams()
    fast = neural.NeuralMapper(p)
    line, fs = np.zeros_like(fast.line), np.zeros_like(fast.fs)
    rng = np.random.default_rng(5)
    scans = random_scans(12, seed=4, size=1.0)
    scans.append((np.array([0.3, 0.2, 0.1]), np.zeros(3), np.full(3, np.nan)))  # no echo
    centre = fast.centre.copy()
    for pose, a, r in scans:
        fast.go_to(pose)
        off, head = fast.offset, float(fast.pose[2])
        z_line, z_fs = neural.feedforward_input(a, r, p, off, head)
        assert np.array_equal(z_line, dense_feedforward_line(a, r, p, off, head))
        assert np.array_equal(z_fs, dense_feedforward_fs(a, r, p, off, head))
        # the mapper's own step (blocks) against the whole-grid formulas, the reference
        # pattern shifted by the whole cells the mapper's grid moved
        di, dj = (int(v) for v in fast.centre - centre)
        centre = fast.centre.copy()
        line, fs = neural.shift_cells(line, di, dj), neural.shift_cells(fs, di, dj)
        line += z_line
        fs += z_fs
        dl, df = dense_recurrent(line >= p.threshold, fs >= p.threshold, fast.kernels, p)
        line += dl
        fs += df
        fast.step(a, r)
        assert np.array_equal(fast.line, line) and np.array_equal(fast.fs, fs)
    assert (fast.line >= p.threshold).any() and (fast.fs >= p.threshold).any()
    # recurrent_input (public) on random firing patterns, with and without free space
    for frac in (0.002, 0.05):
        y_line = rng.random(fast.line.shape) < frac
        y_fs = rng.random(fast.fs.shape) < frac
        for yf in (y_fs, np.zeros_like(y_fs)):
            got = neural.recurrent_input(y_line, yf, fast.kernels, p)
            want = dense_recurrent(y_line, yf, fast.kernels, p)
            assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))


# ---- the reader holds a long trace compactly -----------------------------------------------
def write_run(path: Path, steps: int) -> None:
    rng = np.random.default_rng(0)
    angles = np.radians(np.arange(20) * 18.0)
    header = trace.make_header("simulated", environment="walls", seed=0)
    with trace.TraceWriter(path, header) as w:
        for k in range(steps):
            pose = [0.01 * k, 0.5, 0.1]
            w.write(trace.scan_record(k, float(k), pose, angles, rng.uniform(0.2, 2.5, 20),
                                      true_pose=pose))
            w.write(trace.move_record(k, k + 0.5, "turn", 0.3, 0.31, pose))
            w.write(trace.move_record(k, k + 0.7, "forward", 0.1, 0.098, pose))
        w.end(steps)


def held_bytes(path: Path) -> tuple[int, trace.Trace]:
    tracemalloc.start()
    try:
        tr = trace.read_trace(path)
        return tracemalloc.get_traced_memory()[0], tr
    finally:
        tracemalloc.stop()


def test_reader_holds_a_long_trace_compactly(tmp_path):
    small, big = tmp_path / "small.jsonl", tmp_path / "big.jsonl"
    write_run(small, 500)
    write_run(big, 2000)
    b_small, _ = held_bytes(small)
    b_big, tr = held_bytes(big)
    per_scan = (b_big - b_small) / 1500  # what each further step (a scan, two moves) costs
    # parsed records took about 3.5 kB a step (a scan of five arrays, two move dicts)
    assert per_scan < 1500, per_scan
    # the scans share one read-only bearings array; the moves read back as their records
    assert all(sc.angles is tr.scans[0].angles for sc in tr.scans)
    assert not tr.scans[0].angles.flags.writeable
    moves = [rec for _, rec in trace.iter_records(big) if rec and rec["record"] == "move"]
    assert tr.moves == moves and tr.summary()["moves"] == 4000
    assert json.loads(tr.move_texts[0]) == moves[0]


def test_iter_scans_streams_the_scans_read_trace_holds(tmp_path):
    path = tmp_path / "run.jsonl"
    write_run(path, 2000)
    held = trace.read_trace(path).scans
    tracemalloc.start()
    try:
        n = 0
        for got, want in zip(trace.iter_scans(path), held, strict=True):
            assert (got.step, got.line) == (want.step, want.line)
            assert np.array_equal(got.ranges, want.ranges)
            assert np.array_equal(got.odometry, want.odometry)
            n += 1
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert n == 2000
    assert peak < 300_000, peak  # a few records at a time, not 2000 scans (~2.4 MB)


def write_loop(path: Path, steps: int) -> None:
    """A run of ``steps`` scans round one 1 m loop (the room a long run stays in), each lap
    reading the same ranges at the same places (as a static room would)."""
    rng = np.random.default_rng(1)
    lap = rng.uniform(0.2, 2.5, (40, 20))
    angles = np.radians(np.arange(20) * 18.0)
    header = trace.make_header("simulated", environment="walls", seed=0)
    with trace.TraceWriter(path, header) as w:
        for k in range(steps):
            a = 2 * np.pi * (k % 40) / 40
            pose = [1.5 + 0.5 * np.cos(a), 1.2 + 0.5 * np.sin(a), a + np.pi / 2]
            w.write(trace.scan_record(k, float(k), pose, angles, lap[k % 40], true_pose=pose))
            w.write(trace.move_record(k, k + 0.5, "forward", 0.08, 0.078, pose))
        w.end(steps)


@pytest.mark.parametrize("method", ["leerecce", "neural", "limcho", "elfes"])
def test_map_command_streams_the_map_the_whole_trace_gives(tmp_path, run_cli, method):
    """`thesis map` feeds the grid mappers and Lee and Recce's one scan at a time as it
    reads them (issue 21 item 6): the same map file, byte for byte, as building from the
    whole trace read at once, with --scans and --every applied as before."""
    from thesis_lib.mapping import registry

    path = tmp_path / "run.jsonl"
    write_loop(path, 90)
    out, want = tmp_path / "streamed.json", tmp_path / "whole.json"
    code, _, err = run_cli(["map", method, path, "--out", out, "--scans", 70, "--every", 2,
                            "--quiet"])
    assert code == 0, err
    registry.build_map(method, select_scans(trace.read_trace(path).scans, 70, 2)).save(want)
    assert out.read_bytes() == want.read_bytes()


@pytest.mark.parametrize("method", [
    "elfes",
    "leerecce"])
def test_streamed_map_memory_does_not_grow_with_the_trace(tmp_path, method):
    """Three times the scans round the same loop (a map that stops growing): the streamed
    map's peak memory grows by far less than holding the extra 2,000 scans would take
    (about 2.4 MB at 1.2 kB a scan). The slack, 600 kB, covers the interpreter's free
    list of parsed bearings tuples (at most 2,000 of about 216 bytes)."""
    from thesis_lib.commands.map import stream

    peaks = []
    for steps in (1000, 3000):
        path = tmp_path / f"run-{steps}.jsonl"
        write_loop(path, steps)
        tracemalloc.start()
        try:
            _, _, used = stream(method, path, None, 1)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert used == steps
    assert peaks[1] - peaks[0] < 600_000, peaks


def test_localise_memory_does_not_grow_with_the_trace(tmp_path):
    """`thesis localise` streams the trace through the EKF (issue 21 item 6): three times
    the scans round the same loop grow its peak memory by far less than holding the extra
    1,200 scans would (about 1.4 MB); what it keeps of a scan (line, pose, odometry, true pose: 80
    bytes) is within the slack of the test above. The localised trace is the one the whole
    trace gives."""
    from thesis_lib.commands.localise import localise_trace
    from thesis_lib.mapping.ekf import localise

    peaks = []
    for steps in (600, 1800):
        path, out = tmp_path / f"run-{steps}.jsonl", tmp_path / f"loc-{steps}.jsonl"
        write_loop(path, steps)
        tracemalloc.start()
        try:
            summary = localise_trace(path, out)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert summary["scans"] == steps
    assert peaks[1] - peaks[0] < 600_000, peaks
    path, out = tmp_path / "run-600.jsonl", tmp_path / "loc-600.jsonl"
    want = localise(trace.read_trace(path).scans).poses
    got = [list(sc.pose) for sc in trace.read_trace(out).scans]
    assert got == [trace.rounded(list(p)) for p in want]  # as the file writes them


def test_streamed_map_of_a_cut_off_header_is_an_error(tmp_path, run_cli):
    path = tmp_path / "cut.jsonl"
    path.write_text('{"record": "header", "format": "thes')
    code, _, err = run_cli(["map", "leerecce", path, "--out", tmp_path / "m.json"])
    assert code != 0 and f"{path}:1: no complete header line" in err
    assert not (tmp_path / "m.json").exists()
