"""Chapter 7's neural-network grid mapper (section 7.3): receptive fields, walls, shifts."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib import geometry
from thesis_lib.mapping import neural
from thesis_lib.mapping.certainty import range_confidence_factor
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED
from thesis_lib.sonar.simulate import Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import parse_environment

P = neural.NeuralParams()
ANGLES = np.radians(np.arange(20) * 18.0)  # ARNE's scan: 20 readings 18 degrees apart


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


def _wall_run(n_steps=14, step=0.15):
    env = parse_environment({
        "format": "thesis-environment", "version": 1, "name": "one-wall",
        "features": [{"id": "w", "kind": "wall", "surface": "specular",
                      "a": [-1.0, 2.0], "b": [6.0, 2.0]}]})
    sonar = Sonar(env)
    rng = np.random.default_rng(3)
    scans = []
    for k in range(n_steps):
        pose = np.array([1.0 + step * k, 1.2, 0.0])
        s = np.column_stack([np.full(20, pose[0]), np.full(20, pose[1]), ANGLES])
        scans.append(Scan(k, float(k), pose, None, pose, ANGLES, sonar.ping(s, rng)))
    return scans


def test_specular_wall_fires_line_neurons_along_it():
    scans = _wall_run()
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
    # with the wall's orientation (0 in this frame), within one channel
    dtheta = np.abs((theta[near] + np.pi / 2) % np.pi - np.pi / 2)
    assert np.mean(dtheta <= np.pi / 16 + 1e-9) > 0.9
    # and the map: occupied cells on the wall, free space between robot and wall
    m = mapper.to_map(last)
    i, j, ok = m.grid.cell_of(np.array([[x, 2.05] for x in np.arange(1.5, 3.0, 0.1)]))
    assert ok.all() and (m.grid.marks[i, j] == OCCUPIED).mean() > 0.5
    i, j, ok = m.grid.cell_of(np.array([[x, 1.75] for x in np.arange(1.5, 2.15, 0.1)]))
    assert ok.all() and np.isin(m.grid.marks[i, j], [FREE, DANGEROUS]).all()
    ys = m.grid.origin[1] + (np.nonzero(m.grid.marks == OCCUPIED)[0] + 0.5) * 0.1
    assert ys.min() > 1.8  # nothing occupied more than a cell in front of the wall


def _smooth_pattern():
    cells = neural.cell_positions(P)
    blob = np.exp(-np.sum((cells - [1.0, 0.5]) ** 2, axis=-1) / (2 * 0.4 ** 2))
    k = np.arange(P.orientations)
    prof = np.exp(np.cos(2 * (k * np.pi / P.orientations - 0.6)))
    return prof[:, None, None] * blob[None], blob


@pytest.mark.parametrize("delta", [[0.23, 0.0, 0.4], [0.17, -0.08, -0.9], [0.3, 0.0, 0.0]])
def test_move_then_inverse_move_restores_the_pattern(delta):
    line, fs = _smooth_pattern()
    moved = geometry.compose([0.0, 0.0, 0.0], delta)
    l2, f2 = neural.shift_pattern(line, fs, delta)
    l3, f3 = neural.shift_pattern(l2, f2, neural.motion(moved, [0.0, 0.0, 0.0]))
    # a smooth pattern comes back within 5 % (bilinear and channel interpolation, twice)
    assert np.abs(l3 - line).sum() / np.abs(line).sum() < 0.05
    assert np.abs(f3 - fs).sum() / np.abs(fs).sum() < 0.05


def test_real_input_survives_a_round_trip():
    # the network's own input (sub-cell sharp across walls): mass and place are kept
    r = np.full(20, np.nan)
    r[:6] = [1.0, 1.05, 1.2, 1.5, 1.9, 2.3]
    zl, zf = neural.feedforward_input(ANGLES, r)
    l2, f2 = neural.shift_pattern(zl, zf, [0.23, 0.0, 0.4])
    l3, f3 = neural.shift_pattern(l2, f2, neural.motion([0.23, 0.0, 0.4], [0, 0, 0]))
    assert l3.sum() == pytest.approx(zl.sum(), rel=0.01)
    cells = neural.cell_positions(P)
    m0 = (zl.sum(0)[..., None] * cells).sum((0, 1)) / zl.sum()
    m3 = (l3.sum(0)[..., None] * cells).sum((0, 1)) / l3.sum()
    assert np.hypot(*(m3 - m0)) < 0.02


def test_shift_direction_and_orientation_reindexing():
    n, c = P.size, P.size // 2
    line = np.zeros((P.orientations, n, n))
    line[0, c, c + 10] = 1.0  # an east-west line 1 m ahead
    fs = np.zeros((n, n))
    l2, _ = neural.shift_pattern(line, fs, [0.3, 0.0, 0.0])
    assert l2[0, c, c + 7] == pytest.approx(1.0)  # 0.3 m forward: now 0.7 m ahead
    l3, _ = neural.shift_pattern(line, fs, [0.0, 0.0, np.pi / 2])
    # a quarter turn left: the line is now on the right, oriented across the new x axis
    assert l3[8, c - 10, c] == pytest.approx(1.0)


def test_build_map_is_deterministic_and_in_map_format():
    scans = _wall_run(4)
    a = neural.build_map(scans).to_json()
    b = neural.build_map(scans).to_json()
    assert a == b
    assert a["method"] == "neural" and a["scans"] == 4
    assert a["grid"]["resolution"] == 0.1
    assert all(abs(v / 0.1 - round(v / 0.1)) < 1e-9 for v in a["grid"]["origin"])
    assert neural.build_map([]).grid.shape == (0, 0)
