"""The free-space grid (4.5.4) and its ``grid`` object in the map file (formats.md)."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_lib.errors import InputError
from thesis_lib.mapping.grid import DANGEROUS, FREE, MARKS, OCCUPIED, UNKNOWN, Grid


def test_marks_are_the_four_of_the_format():
    assert MARKS == "?.d#"
    assert [MARKS[c] for c in (UNKNOWN, FREE, DANGEROUS, OCCUPIED)] == ["?", ".", "d", "#"]


def test_row_and_column_convention_of_the_map_file():
    """rows[0] is the lowest row; character j is the cell at origin[0] + j * resolution."""
    g = Grid.from_json({"origin": [-0.5, 0.2], "resolution": 0.1,
                        "rows": ["#...", "?.d."]})
    assert g.shape == (2, 4)
    # the cell with lower-left corner (-0.5, 0.2) is occupied; its upper neighbour unknown
    i, j, ok = g.cell_of([[-0.45, 0.25], [-0.45, 0.35], [-0.25, 0.35], [-0.15, 0.25]])
    assert ok.all()
    assert g.marks[i, j].tolist() == [OCCUPIED, UNKNOWN, DANGEROUS, FREE]
    # centres run along rows first, from the lowest row
    np.testing.assert_allclose(g.centres()[:5], [[-0.45, 0.25], [-0.35, 0.25], [-0.25, 0.25],
                                                [-0.15, 0.25], [-0.45, 0.35]])
    assert g.to_json()["rows"] == ["#...", "?.d."]


def test_to_json_from_json_round_trip():
    rng = np.random.default_rng(4)
    g = Grid(np.array([-1.2, 0.3]), 0.1, rng.integers(0, 4, size=(7, 11)))
    obj = g.to_json()
    assert obj["origin"] == [-1.2, 0.3] and obj["resolution"] == 0.1
    assert len(obj["rows"]) == 7 and {len(r) for r in obj["rows"]} == {11}
    back = Grid.from_json(obj)
    np.testing.assert_array_equal(back.marks, g.marks)
    np.testing.assert_array_equal(back.origin, g.origin)
    assert back.resolution == g.resolution and back.confirmed.all()


def test_cell_of_outside_the_grid():
    g = Grid.empty([0.0, 0.0], (3, 4), 0.5)
    i, j, ok = g.cell_of([[0.1, 0.1], [-0.1, 0.1], [1.9, 1.4], [2.0, 0.1], [0.1, 1.5]])
    assert ok.tolist() == [True, False, True, False, False]
    assert (i[2], j[2]) == (2, 3)


def test_covering_snaps_the_origin_so_grids_line_up():
    a = Grid.covering([0.03, 0.07], [4.6, 3.4], 0.1, margin=0.5)
    b = Grid.covering([0.0, -0.12], [4.0, 3.0], 0.1, margin=0.5)
    np.testing.assert_allclose(a.origin, [-0.5, -0.5])
    np.testing.assert_allclose(b.origin, [-0.5, -0.7])
    for g in (a, b):
        np.testing.assert_allclose(g.origin / g.resolution, np.round(g.origin / g.resolution))
    # the box plus margin is covered: upper-right corner (5.1, 3.9) inside the last cell
    assert a.shape == (44, 56)
    i, j, ok = a.cell_of([[5.09, 3.89]])
    assert ok[0] and (i[0], j[0]) == (43, 55)
    assert (a.marks == UNKNOWN).all() and a.like().shape == a.shape


def test_mark_points():
    g = Grid.empty([0, 0], (2, 2), 1.0)
    g.mark_points([[0.5, 0.5], [1.5, 1.5], [9, 9]], OCCUPIED)
    g.mark_points([[0.5, 0.5], [1.5, 0.5]], FREE, only_unknown=True)
    assert g.to_json()["rows"] == ["#.", "?#"]


BAD_GRIDS = {
    "not an object": ([], "grid", "expected an object"),
    "missing rows": ({"origin": [0, 0], "resolution": 0.1}, "grid.rows", "missing"),
    "missing origin": ({"resolution": 0.1, "rows": []}, "grid.origin", "missing"),
    "origin of 3": ({"origin": [0, 0, 0], "resolution": 0.1, "rows": []}, "grid.origin",
                    "two numbers"),
    "origin with text": ({"origin": [0, "0"], "resolution": 0.1, "rows": []}, "grid.origin",
                         "two numbers"),
    "infinite origin": ({"origin": [0, float("inf")], "resolution": 0.1, "rows": []},
                        "grid.origin", "two numbers"),
    "zero resolution": ({"origin": [0, 0], "resolution": 0, "rows": []}, "grid.resolution",
                        "positive"),
    "resolution true": ({"origin": [0, 0], "resolution": True, "rows": []},
                        "grid.resolution", "positive"),
    "rows a string": ({"origin": [0, 0], "resolution": 0.1, "rows": "..##"}, "grid.rows",
                      "list of strings"),
    "a row a list": ({"origin": [0, 0], "resolution": 0.1, "rows": ["..", [1, 2]]},
                     "grid.rows", "list of strings"),
    "ragged rows": ({"origin": [0, 0], "resolution": 0.1, "rows": ["...", "..", "..."]},
                    "grid.rows[1]", "row has 2 cells, row 0 has 3"),
    "bad mark": ({"origin": [0, 0], "resolution": 0.1, "rows": ["..", ".x"]}, "grid.rows[1]",
                 "unknown mark 'x'"),
}


@pytest.mark.parametrize("case", BAD_GRIDS)
def test_bad_grid_names_the_field(case):
    obj, field, message = BAD_GRIDS[case]
    with pytest.raises(InputError) as exc:
        Grid.from_json(obj, path="m.json")
    assert exc.value.field == field and exc.value.path == "m.json"
    assert message in exc.value.message
