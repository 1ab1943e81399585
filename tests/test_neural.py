"""Chapter 7's neural-network grid mapper (section 7.3): receptive fields, walls, shifts."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.mapping import neural
from thesis_lib.mapping.certainty import range_confidence_factor as certainty_rcf
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED
from thesis_lib.sonar.simulate import Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import parse_environment

P = neural.NeuralParams()
ANGLES = np.radians(np.arange(20) * 18.0)  # ARNE's scan: 20 readings 18 degrees apart


def range_confidence_factor(r):
    """The RCF at the neural grid's settings (7.3.4)."""
    p = neural.NeuralParams()
    return certainty_rcf(r, p.max_range, p.range_weight, p.rcf_exponent)


def mesh(centre, half=0.6, step=0.005):
    v = np.arange(-half, half + step / 2, step)
    x, y = np.meshgrid(centre[0] + v, centre[1] + v)
    return np.stack([x, y], axis=-1)


def peak(field, pts):
    k = np.unravel_index(np.argmax(field), field.shape)
    return float(field[k]), pts[k]


def half_max_extent(field, pts, axis):
    """Extent (m) along ``axis`` (0 x, 1 y) of the region above half the peak."""
    inside = field >= 0.5 * field.max()
    return float(np.ptp(pts[..., axis][inside]))


def test_rcf_matches_its_formula():
    r = np.array([0.0, 0.5, 1.0, 1.5, 2.53, 2.9])
    expected = np.clip(1 - r / (2.53 * 1.1), 0, None) ** 0.8
    np.testing.assert_allclose(range_confidence_factor(r), expected)
    assert range_confidence_factor(0.0) == 1.0
    assert range_confidence_factor(3.0) == 0.0  # beyond max_range * range_weight


def test_figure_7_2a_line_field_peaks_at_the_neuron_and_is_elongated():
    # A: the line neuron 1 m east of the robot with north-south orientation
    pts = mesh((1.0, 0.0))
    z = neural.line_receptive_field(pts, [1.0, 0.0], np.pi / 2)
    value, where = peak(z, pts)
    assert value == pytest.approx(0.5 * range_confidence_factor(1.0), rel=0.01)  # 0.350
    assert np.hypot(*(where - [1.0, 0.0])) <= 0.01
    # oblong along the orientation (north-south), narrow across (east-west)
    assert half_max_extent(z, pts, 1) > 4 * half_max_extent(z, pts, 0)


def test_figure_7_2b_weaker_farther_away():
    pts_a, pts_b = mesh((1.0, 0.0)), mesh((1.5, 0.0))
    za = neural.line_receptive_field(pts_a, [1.0, 0.0], np.pi / 2)
    zb = neural.line_receptive_field(pts_b, [1.5, 0.0], np.pi / 2)
    assert zb.max() == pytest.approx(0.5 * range_confidence_factor(1.5), rel=0.01)  # 0.269
    assert zb.max() < za.max()


def test_figure_7_2c_oblique_orientation_is_weaker():
    # C: same cell as A, oriented northwest-southeast: the angular factor lowers it
    pts = mesh((1.0, 0.0), half=1.0)
    za = neural.line_receptive_field(pts, [1.0, 0.0], np.pi / 2)
    zc = neural.line_receptive_field(pts, [1.0, 0.0], 3 * np.pi / 4)
    assert zc.max() < 0.5 * za.max()
    # at the neuron itself the beam is 45 degrees off its normal: exp(-45^2 / (2 15^2))
    at = neural.line_receptive_field(np.array([1.0, 0.0]), [1.0, 0.0], 3 * np.pi / 4)
    assert at == pytest.approx(0.5 * range_confidence_factor(1.0) * np.exp(-4.5))
    # the field stays elongated along the neuron's orientation (d_perp small at the peak)
    _, where = peak(zc, pts)
    d = where - [1.0, 0.0]
    n = geometry.unit(3 * np.pi / 4 + np.pi / 2)
    assert abs(d @ n) < 0.03


def test_figure_7_2d_free_space_field():
    neuron = np.array([1.0, 0.0])
    w = P.beam_half_width
    rcf = range_confidence_factor
    # behind the neuron, on its bearing: C_fs * F_RCF; zero in front of it
    z = neural.free_space_receptive_field(np.array([[1.2, 0.0], [0.8, 0.0]]), neuron)
    assert z[0] == pytest.approx(0.2 * rcf(1.2))
    assert z[1] == 0.0
    # half a beam-width off the bearing: (1 - 1/4); outside the beam: 0
    q = 1.5 * geometry.unit(np.array([w / 2, 1.01 * w]))
    z = neural.free_space_receptive_field(q, neuron)
    assert z[0] == pytest.approx(0.2 * 0.75 * rcf(1.5))
    assert z[1] == 0.0


def test_connection_boxes_have_the_receptive_field_size():
    k0 = neural.connection_box(0.0)  # 2 sigma_par x 2 sigma_perp = 60 cm x 8 cm
    assert k0.sum() == 7 and k0[k0.shape[0] // 2].all()
    k8 = neural.connection_box(np.pi / 2)
    np.testing.assert_array_equal(k8, k0.T)
    k4 = neural.connection_box(np.pi / 4)  # the diagonal cells within 30 cm
    assert k4.sum() == 5 and np.diag(k4)[1:-1].all()


def test_recurrent_weights_of_7_3_5():
    n, c = P.size, P.size // 2
    y_line = np.zeros((P.orientations, n, n), bool)
    y_fs = np.zeros((n, n), bool)
    y_line[0, c, c] = True  # one east-west line neuron firing at the robot's cell
    y_fs[c + 5, c] = True  # one free-space neuron, far from it
    dl, df = neural.recurrent_input(y_line, y_fs, neural.connection_kernels(), P)
    assert dl[0, c, c] == 0.0  # no self-connection
    assert dl[0, c, c + 3] == pytest.approx(0.01)  # same orientation, in the box
    assert dl[0, c, c + 4] == 0.0  # beyond sigma_par
    assert dl[5, c, c + 2] == pytest.approx(-0.02)  # other orientation, in the box
    assert dl[0, c + 1, c] == 0.0  # across the box
    assert df[c, c - 3] == pytest.approx(-0.3) and df[c + 1, c] == 0.0
    assert dl[8, c + 5 + 3, c] == pytest.approx(-0.2)  # north-south line, fs in its box


def _wall_run(n_steps=14, step=0.15, turn=0.0, approach=0.0):
    """A run beside one specular wall (y = 2 m): ``step`` m along it per scan, ``approach``
    m towards it, and the heading turned by ``turn`` rad before each scan."""
    env = parse_environment({
        "format": "thesis-environment", "version": 1, "name": "one-wall",
        "features": [{"id": "w", "kind": "wall", "surface": "specular",
                      "a": [-1.0, 2.0], "b": [6.0, 2.0]}]})
    sonar = Sonar(env)
    rng = np.random.default_rng(3)
    scans = []
    for k in range(n_steps):
        pose = np.array([1.0 + step * k, 1.0 + approach * k, turn * k])
        s = np.column_stack([np.full(20, pose[0]), np.full(20, pose[1]), pose[2] + ANGLES])
        scans.append(Scan(k, float(k), pose, None, pose, ANGLES, sonar.ping(s, rng)))
    return scans


@pytest.mark.parametrize("turn, approach", [(0.0, 0.0), (0.45, 0.0), (-0.8, 0.03)],
                         ids=["along", "turning", "turning-approaching"])
def test_specular_wall_fires_line_neurons_along_it(turn, approach):
    scans = _wall_run(turn=turn, approach=approach)
    mapper = neural.NeuralMapper()
    last = mapper.run(scans)
    centres, theta = mapper.segments()
    world = geometry.to_world(last, centres)
    assert len(world) >= 10
    near = np.abs(world[:, 1] - 2.0) <= 0.1 + 1e-6
    assert near.mean() > 0.9  # they lie on the wall
    span_along = np.ptp(world[near, 0])
    span_across = np.ptp(world[near, 1])
    assert span_along > 1.5 and span_across <= 0.2
    # with the wall's orientation (0 in the world, -heading as the robot sees it)
    dtheta = np.abs((theta[near] + last[2] + np.pi / 2) % np.pi - np.pi / 2)
    assert np.mean(dtheta <= np.pi / 16 + 1e-9) > 0.9
    # and the map: occupied cells on the wall, free space between robot and wall
    m = mapper.to_map()
    # the wall runs along a cell edge (y = 2 m): one of the two rows touching it
    rows = []
    for y in (1.95, 2.05):
        i, j, ok = m.grid.cell_of(np.array([[x, y] for x in np.arange(1.55, 3.0, 0.1)]))
        assert ok.all()
        rows.append(m.grid.marks[i, j] == OCCUPIED)
    assert (rows[0] | rows[1]).mean() > 0.5
    if turn == 0.0:  # beams sweeping one way pass the same cells often enough to mark them
        i, j, ok = m.grid.cell_of(np.array([[x, 1.75] for x in np.arange(1.5, 2.15, 0.1)]))
        assert ok.all() and np.isin(m.grid.marks[i, j], [FREE, DANGEROUS]).all()
    ys = m.grid.origin[1] + (np.nonzero(m.grid.marks == OCCUPIED)[0] + 0.5) * 0.1
    assert ys.min() > 1.8  # nothing occupied more than a cell in front of the wall


def test_walls_seen_early_are_kept_while_the_robot_turns_away():
    # the first cells of the wall stay mapped after the robot has moved on and turned
    scans = _wall_run(n_steps=20, turn=0.45)
    mapper = neural.NeuralMapper()
    mapper.run(scans[:10])
    early = mapper.to_map().grid
    mapper2 = neural.NeuralMapper()
    mapper2.run(scans)
    late = mapper2.to_map().grid
    pts = early.centres()[(early.marks == OCCUPIED).ravel()]
    i, j, ok = late.cell_of(pts)
    assert len(pts) >= 10 and ok.all()
    assert (late.marks[i, j] == OCCUPIED).mean() > 0.9


# ---- the shift after a move loses nothing (7.3.6) ---------------------------------------
def _ridge_mapper():
    """A mapper at the origin holding three real one-cell ridges above threshold (1.0-1.6):
    an east-west wall 1 m ahead, a north-south one 1.2 m behind, a diagonal one to the right."""
    mapper = neural.NeuralMapper()
    c = P.size // 2
    v = np.linspace(1.0, 1.6, 13)
    for k, val in enumerate(v):
        mapper.line[0, c + 10, c - 6 + k] = val  # 0 degrees, y = 1 m
        mapper.line[8, c - 6 + k, c - 12] = val  # 90 degrees, x = -1.2 m
    for k in range(8):
        mapper.line[4, c - 14 + k, c + 4 + k] = 1.2 + 0.05 * k  # 45 degrees
    mapper.fs[c + 3, c - 2: c + 3] = 1.1  # free space in front of the first wall
    mapper.line[0, c + 12, c] = 0.7  # and a sub-threshold potential
    return mapper


def _retained(before, after, delta):
    """Fraction of the neurons firing ``before`` a move (robot-frame centres and
    orientations, as :meth:`NeuralMapper.segments` gives) that fire ``after`` it within one
    cell and one orientation channel of where the move takes them."""
    (p0, t0), (p1, t1) = before, after
    dx, dy, dth = delta
    want = (p0 - [dx, dy]) @ geometry.rotation(dth)  # R(-dth) (p - d)
    want_t = (t0 - dth) % np.pi
    hit = 0
    for q, t in zip(want, want_t, strict=True):
        near = np.hypot(*(p1 - q).T) <= P.resolution + 1e-9
        dt = np.abs((t1[near] - t + np.pi / 2) % np.pi - np.pi / 2)
        hit += bool(np.any(dt <= np.pi / P.orientations + 1e-9))
    return hit / len(p0)


MOVES = {"across": [0.0, 0.23, 0.0], "along": [0.23, 0.0, 0.0], "backwards": [-0.37, 0.0, 0.0],
         "turn": [0.0, 0.0, 0.4], "quarter-turn": [0.0, 0.0, np.pi / 2],
         "small-turn": [0.0, 0.0, -0.07], "mix": [0.17, -0.08, -0.9],
         "mix-2": [0.31, 0.05, 2.3]}


@pytest.mark.parametrize("delta", MOVES.values(), ids=MOVES.keys())
def test_one_move_keeps_every_firing_neuron(delta):
    mapper = _ridge_mapper()
    before = mapper.segments()
    n_fire = int(mapper.firing()[0].sum())
    mapper.move(delta)
    after = mapper.segments()
    assert _retained(before, after, delta) == 1.0
    assert int(mapper.firing()[0].sum()) == n_fire  # and none appears
    # nothing drifts: every neuron is where the move takes it, to rounding
    dx, dy, dth = delta
    want = (before[0] - [dx, dy]) @ geometry.rotation(dth)
    got = np.sort(np.round(after[0], 6), axis=0)
    np.testing.assert_allclose(got, np.sort(np.round(want, 6), axis=0), atol=1e-5)


def test_chained_moves_and_their_inverses_restore_the_pattern():
    mapper = _ridge_mapper()
    before = mapper.segments()
    pot = np.sort(mapper.line.ravel())
    fs = np.sort(mapper.fs.ravel())
    rng = np.random.default_rng(7)
    moves = [np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1), rng.uniform(-1, 1)])
             for _ in range(10)]
    poses = [np.zeros(3)]
    for d in moves:
        poses.append(geometry.compose(poses[-1], d))
    for d in moves:
        mapper.move(d)
    # after ten chained moves every neuron is where the moves took it
    total = neural.motion(poses[0], poses[-1])
    assert _retained(before, mapper.segments(), total) == 1.0
    for a, b in zip(poses[:0:-1], poses[-2::-1], strict=True):  # the inverses, last first
        mapper.move(neural.motion(a, b))
    assert _retained(before, mapper.segments(), [0.0, 0.0, 0.0]) == 1.0
    np.testing.assert_array_equal(np.sort(mapper.line.ravel()), pot)  # every potential kept
    np.testing.assert_array_equal(np.sort(mapper.fs.ravel()), fs)


def test_shift_cells_moves_whole_cells_and_drops_only_what_leaves_the_grid():
    a = np.arange(2 * 5 * 5, dtype=float).reshape(2, 5, 5)
    b = neural.shift_cells(a, 1, -2)
    np.testing.assert_array_equal(b[:, :4, 2:], a[:, 1:, :3])
    assert (b[:, 4] == 0).all() and (b[:, :, :2] == 0).all()
    np.testing.assert_array_equal(neural.shift_cells(a, 0, 0), a)
    assert (neural.shift_cells(a, 5, 0) == 0).all()


def test_the_grid_follows_the_robot_by_whole_cells():
    mapper = neural.NeuralMapper()
    mapper.go_to([1.234, -0.56, 0.3])
    assert np.all(np.abs(mapper.offset) <= 0.05 + 1e-12)
    np.testing.assert_allclose(mapper.centre_position(), [1.25, -0.55])
    mapper.line[3, 50, 60] = 1.5
    where = mapper._cells_world([50 * P.size + 60])[0]
    mapper.go_to([1.934, -0.16, -2.0])
    i, j = np.argwhere(mapper.line[3] == 1.5)[0]
    np.testing.assert_allclose(mapper._cells_world([i * P.size + j])[0], where, atol=1e-12)


def test_input_is_computed_from_the_pose():
    # a quarter turn of the robot turns its input a quarter turn in the grid, and the
    # orientation channels by 8 of 16: the input depends on the pose, not on the frame
    r = np.full(20, np.nan)
    r[:6] = [1.0, 1.05, 1.2, 1.5, 1.9, 2.3]
    ze, fe = neural.feedforward_input(ANGLES, r)
    za, fa = neural.feedforward_input(ANGLES, r, heading=np.pi / 2)
    want = np.stack([np.rot90(ze[(k - 8) % P.orientations], -1) for k in range(P.orientations)])
    np.testing.assert_allclose(za, want, atol=1e-12)
    np.testing.assert_allclose(fa, np.rot90(fe, -1), atol=1e-12)
    # a robot a whole cell east of the centre: the same input one column east
    zo, fo = neural.feedforward_input(ANGLES, r, robot=(0.1, 0.0))
    np.testing.assert_allclose(zo[:, :, 1:], ze[:, :, :-1], atol=1e-12)
    np.testing.assert_allclose(fo[:, 1:], fe[:, :-1], atol=1e-12)
    # a return 1 m ahead feeds most the north-south neurons 1 m ahead of the robot
    one = np.full(20, np.nan)
    one[0] = 1.0
    z, _ = neural.feedforward_input(ANGLES, one, robot=(0.03, -0.02), heading=0.0)
    k, i, j = np.unravel_index(np.argmax(z), z.shape)
    c = P.size // 2
    assert (k, i, j) == (8, c, c + 10)


def test_build_map_is_deterministic_and_in_map_format():
    scans = _wall_run(4)
    a = neural.build_map(scans).to_json()
    assert neural.build_map(scans).to_json() == neural.build_map(list(scans)).to_json()
    b = neural.build_map(scans).to_json()
    assert a == b
    assert a["method"] == "neural" and a["scans"] == 4
    assert a["grid"]["resolution"] == 0.1
    assert all(abs(v / 0.1 - round(v / 0.1)) < 1e-9 for v in a["grid"]["origin"])
    assert neural.build_map([]).grid.shape == (0, 0)


def test_to_map_at_another_pose_moves_the_map_rigidly():
    mapper = neural.NeuralMapper()
    last = mapper.run(_wall_run(6, turn=0.3))
    here = mapper.to_map()
    moved = mapper.to_map(geometry.compose([1.0, 0.5, 0.0], last))  # 1 m east, 0.5 m north
    wa, wb = here.wall_arrays()
    ma, mb = moved.wall_arrays()
    assert len(wa) > 5
    np.testing.assert_allclose(ma, wa + [1.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(mb, wb + [1.0, 0.5], atol=1e-9)
    assert mapper.to_map(last).to_json() == here.to_json()  # its own pose: the same map
