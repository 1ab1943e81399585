"""The map file (formats.md): what every mapping method writes and ``thesis quality`` reads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from thesis_lib.errors import InputError
from thesis_lib.mapping.grid import OCCUPIED, Grid
from thesis_lib.mapping.mapfile import SonarMap, edge, load_map, wall


def _map() -> SonarMap:
    grid = Grid.from_json({"origin": [-0.5, -0.5], "resolution": 0.1,
                           "rows": ["??..##", "?...d#"]})
    feats = [wall([0.1, 3.18], [3.9, 3.2], "specular"), edge([2.01, 0.99]),
             wall([0, 0], [1 / 3, 2.0])]
    return SonarMap("bayes", 40, feats, grid, {"score": -12.5})


def test_the_example_of_the_format_reads(tmp_path):
    text = """{"format": "sonar-map", "version": 1, "method": "bayes", "scans": 40,
 "features": [
   {"kind": "wall", "surface": "specular", "a": [0.1, 3.18], "b": [3.9, 3.2]},
   {"kind": "edge", "position": [2.01, 0.99]}],
 "grid": {"origin": [-0.5, -0.5], "resolution": 0.1,
          "rows": ["??..##", "?...d#"]}}"""
    (tmp_path / "map.json").write_text(text)
    m = load_map(tmp_path / "map.json")
    assert m.method == "bayes" and m.scans == 40
    assert m.walls == [wall([0.1, 3.18], [3.9, 3.2], "specular")]
    assert m.edges == [edge([2.01, 0.99])]
    assert m.grid.marks[0, 5] == OCCUPIED and m.grid.shape == (2, 6)


def test_save_load_round_trip(tmp_path):
    m = _map()
    m.save(tmp_path / "map.json")
    back = load_map(tmp_path / "map.json")
    assert back.method == "bayes" and back.scans == 40 and back.extra == {"score": -12.5}
    assert back.features[0] == m.features[0] and back.features[1] == m.features[1]
    assert back.features[2]["a"] == [0.0, 0.0]
    assert back.features[2]["b"] == [0.33333, 2.0]  # written to 10 micrometres
    assert back.features[2]["surface"] == "unknown"
    np.testing.assert_array_equal(back.grid.marks, m.grid.marks)
    a, b = back.wall_arrays()
    assert a.shape == (2, 2) and back.edge_array().tolist() == [[2.01, 0.99]]
    # and writing it again gives the same bytes
    back.save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == (tmp_path / "map.json").read_bytes()


def test_a_pure_feature_map_has_no_grid(tmp_path):
    m = SonarMap("leerecce", 3, [edge([1, 1])])
    m.save(tmp_path / "m.json")
    assert "grid" not in json.loads((tmp_path / "m.json").read_text())
    assert load_map(tmp_path / "m.json").grid is None
    empty = SonarMap("elfes", 0, [], Grid.empty([0, 0], (1, 2)))
    empty.save(tmp_path / "e.json")
    back = load_map(tmp_path / "e.json")
    assert back.features == [] and back.grid.to_json()["rows"] == ["??"]


def _good() -> dict:
    return _map().to_json()


BAD_MAPS = {
    "wrong format": (lambda o: o.update(format="thesis-environment"), "format", "sonar-map"),
    "wrong version": (lambda o: o.update(version=3), "version", "unsupported version 3"),
    "no method": (lambda o: o.pop("method"), "method", "missing"),
    "scans negative": (lambda o: o.update(scans=-1), "scans", "non-negative"),
    "features missing": (lambda o: o.pop("features"), "features", "missing"),
    "feature not an object": (lambda o: o["features"].append(3), "features[3]", "object"),
    "unknown feature kind": (lambda o: o["features"][1].update(kind="cylinder"),
                             "features[1].kind", "unknown kind 'cylinder'"),
    "wall without b": (lambda o: o["features"][0].pop("b"), "features[0].b", "missing"),
    "wall a of 3": (lambda o: o["features"][0].update(a=[1, 2, 3]), "features[0].a",
                    "expected 2 numbers"),
    "bad surface": (lambda o: o["features"][0].update(surface="velvet"),
                    "features[0].surface", "specular, rough, unknown"),
    "edge position text": (lambda o: o["features"][1].update(position="here"),
                           "features[1].position", "expected a list"),
    "bad mark": (lambda o: o["grid"].update(rows=["??..##", "?..*d#"]), "grid.rows[1]",
                 "unknown mark '*'"),
    "ragged grid": (lambda o: o["grid"].update(rows=["??..##", "?..."]), "grid.rows[1]",
                    "row has 4 cells"),
    "grid not an object": (lambda o: o.update(grid=[1]), "grid", "object"),
    "a wall 1e300 m away": (lambda o: o["features"][0].update(a=[1e300, 0.0]),
                            "features[0].a[0]", "more than 10000 m from the origin"),
    "an edge beyond 10 km": (lambda o: o["features"][1].update(position=[0.0, -1.5e4]),
                             "features[1].position[1]", "more than 10000 m"),
    "grid origin far away": (lambda o: o["grid"].update(origin=[0.0, 2e4]),
                             "grid.origin[1]", "more than 10000 m"),
    "grid cells of 1 km": (lambda o: o["grid"].update(resolution=1000.0), "grid.resolution",
                           "outside 0.001..10 m"),
}


@pytest.mark.parametrize("case", BAD_MAPS)
def test_bad_map_names_file_and_field(case, tmp_path):
    change, field, message = BAD_MAPS[case]
    obj = _good()
    change(obj)
    path = tmp_path / "map.json"
    path.write_text(json.dumps(obj))
    with pytest.raises(InputError) as exc:
        load_map(path)
    assert exc.value.path == str(path) and exc.value.field == field
    assert message in exc.value.message
    assert str(exc.value).startswith(f"{path}: field '{field}': ")


def test_malformed_map_names_the_line(tmp_path):
    path = tmp_path / "map.json"
    path.write_text('{"format": "sonar-map",\n"version": 1\n"method": "bayes"}')
    with pytest.raises(InputError, match="malformed JSON") as exc:
        load_map(path)
    assert exc.value.line == 3


def test_map_top_level_must_be_an_object(tmp_path):
    path = tmp_path / "map.json"
    path.write_text("[]")
    with pytest.raises(InputError, match="JSON object"):
        load_map(path)
