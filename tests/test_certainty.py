"""Section 7.4's certainty grids: Lim and Cho (1992) and Elfes / Moravec."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from thesis_lib.mapping import certainty
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, UNKNOWN
from thesis_lib.sonar.simulate import Sonar
from thesis_lib.trace import Scan
from thesis_lib.world import load_environment

ANGLES = np.radians(np.arange(20) * 18.0)


def loop_scans(env, corners, step=0.3, seed=0):
    """Scans of a robot driving round ``corners`` in ``step`` moves, 20 readings each."""
    rng = np.random.default_rng(seed)
    sonar = Sonar(env)
    poses = []
    for a, b in zip(corners, corners[1:], strict=False):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = int(round(np.linalg.norm(b - a) / step))
        h = float(np.arctan2(b[1] - a[1], b[0] - a[0]))
        poses += [[*(a + (b - a) * k / n), h] for k in range(n)]
    scans = []
    for k, pose in enumerate(np.array(poses)):
        s = np.column_stack([np.full(20, pose[0]), np.full(20, pose[1]), pose[2] + ANGLES])
        scans.append(Scan(k, float(k), pose, None, pose, ANGLES, sonar.ping(s, rng)))
    return scans


@pytest.fixture(scope="module")
def mixed_run():
    env = load_environment("mixed")  # the room of figure 7.4
    corners = [(0.5, 0.5), (3.5, 0.5), (3.5, 2.7), (0.5, 2.7), (0.5, 0.5)]
    return env, loop_scans(env, corners, seed=0)


def wall_cover(m, env, surface):
    """Fraction of points along ``env``'s walls of ``surface`` within a cell of an occupied cell."""
    g = m.grid
    occ = ndimage.binary_dilation(g.marks == OCCUPIED)
    hits = []
    for w in env.walls:
        if w.surface != surface:
            continue
        t = np.linspace(0.0, 1.0, 200)[:, None]
        i, j, ok = g.cell_of(np.asarray(w.a) + t * (np.asarray(w.b) - np.asarray(w.a)))
        h = np.zeros(len(t), bool)
        h[ok] = occ[i[ok], j[ok]]
        hits.append(h)
    return np.concatenate(hits)


def test_rcf_of_lim_and_cho():
    p = certainty.LimChoParams()
    assert (p.max_range, p.range_weight, p.rcf_exponent) == (2.53, 1.1, 0.8)  # 7.3.4
    r = np.linspace(0.0, 2.53, 12)
    np.testing.assert_allclose(certainty.range_confidence_factor(r, p.max_range, p.range_weight,
                                                                 p.rcf_exponent),
                               (1.0 - r / (2.53 * 1.1)) ** 0.8)


def test_elfes_profiles():
    p = certainty.ElfesParams()
    d = np.array([[0.0, 0.5, 0.9, 1.0, 1.05, 1.2]])
    e, o = certainty.beam_profiles(d, np.zeros_like(d), np.array([[1.0]]),
                                   np.array([[True]]), p)
    np.testing.assert_allclose(e[0], [1.0, 1 - (0.5 / 0.9) ** 2, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(o[0], [0, 0, 0, 1.0, 0.75, 0], atol=1e-12)
    # half the beam's half-width off the axis: the angular factor 3/4; outside: 0
    e, _ = certainty.beam_profiles(np.array([[0.5, 0.5]]), np.array([[p.beam_half_width / 2,
                                   1.1 * p.beam_half_width]]), np.array([[1.0]]),
                                   np.array([[True]]), p)
    assert e[0, 0] == pytest.approx(0.75 * (1 - (0.5 / 0.9) ** 2)) and e[0, 1] == 0.0


def test_normal_bin():
    # a ray going east meets a normal wall running north-south (orientation 90 degrees)
    assert certainty.normal_bin(0.0, certainty.LimChoParams().orientations) == 8
    assert certainty.normal_bin(np.pi / 2, certainty.LimChoParams().orientations) == 0
    assert certainty.normal_bin(-np.pi / 4, certainty.LimChoParams().orientations) == 4


def test_lim_cho_learns_the_wall_orientation_and_keeps_it():
    # one scan straight at a wall 1 m north sets its cell's orientation to east-west
    from thesis_lib.mapping.grid import Grid

    p = certainty.LimChoParams()
    g = Grid.covering([-3.0, -3.0], [3.0, 3.0], 0.1, margin=0.0)
    lo = np.zeros(g.marks.size)
    q = np.full((16, g.marks.size), 1 / 16)
    certainty.limcho_update(lo, q, g, [0.05, 0.05, np.pi / 2], [0.0], [1.0], p)
    i, j, _ = g.cell_of([[0.05, 1.05]])
    cell = int(i[0] * g.shape[1] + j[0])
    assert np.argmax(q[:, cell]) == 0 and q[0, cell] > 0.95
    assert lo[cell] > 0
    before = lo[cell]
    # a beam passing through it obliquely (from the south-west, no echo) barely clears it
    certainty.limcho_update(lo, q, g, [-0.55, 0.05, np.arctan2(1.0, 0.6)], [0.0], [np.nan], p)
    el = np.zeros(g.marks.size)
    certainty.elfes_update(el, g, [0.05, 0.05, np.pi / 2], [0.0], [1.0])
    el_before = el[cell]
    certainty.elfes_update(el, g, [-0.55, 0.05, np.arctan2(1.0, 0.6)], [0.0], [np.nan])
    assert before - lo[cell] < 0.05 * (el_before - el[cell])


def test_lim_cho_marks_the_specular_walls_that_elfes_misses(mixed_run):
    env, scans = mixed_run
    lc = certainty.build_map(scans, method="limcho")
    el = certainty.build_map(scans, method="elfes")
    lc_spec, el_spec = wall_cover(lc, env, "specular"), wall_cover(el, env, "specular")
    assert lc_spec.mean() > el_spec.mean() + 0.08
    assert (lc_spec & ~el_spec).sum() > 3 * (el_spec & ~lc_spec).sum()
    # both see the rough walls
    assert wall_cover(lc, env, "rough").mean() > 0.9
    assert wall_cover(el, env, "rough").mean() > 0.9


def test_output_follows_the_thresholds_and_the_map_format(mixed_run):
    env, scans = mixed_run
    m = certainty.build_map(scans[:10], method="limcho")
    marks = m.grid.marks
    assert set(np.unique(marks)) <= {UNKNOWN, FREE, DANGEROUS, OCCUPIED}
    assert len(m.features) == int((marks == OCCUPIED).sum())  # one segment per cell
    lengths = [np.hypot(*(np.subtract(f["b"], f["a"]))) for f in m.features]
    np.testing.assert_allclose(lengths, 0.1)
    assert m.to_json()["method"] == "limcho"
    e = certainty.build_map(scans[:10], method="elfes")
    assert e.features == [] and e.scans == 10
    # dangerous cells are exactly the would-be-free cells within 0.25 m of an occupied one
    occ = marks == OCCUPIED
    dist = ndimage.distance_transform_edt(~occ, sampling=0.1)
    assert (dist[marks == DANGEROUS] < 0.25).all()
    assert (dist[marks == FREE] >= 0.25).all()
    # the same scans give the same bytes
    assert certainty.build_map(scans[:10], method="limcho").to_json() == m.to_json()


def test_build_map_rejects_unknown_method():
    with pytest.raises(ValueError):
        certainty.build_map([], method="moravec")
    assert certainty.build_map([], method="elfes").grid.shape == (0, 0)
