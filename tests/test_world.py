"""Environment files (formats.md), their validation, edge reflectors and the ideal map (4.5.4)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import square_room

from thesis_lib import world
from thesis_lib.errors import InputError
from thesis_lib.mapping.grid import DANGEROUS, FREE, OCCUPIED, UNKNOWN


def _env(walls, starts=(), cylinders=(), name="t") -> world.Environment:
    feats = [{"id": f"w{k}", "kind": "wall", "surface": "rough", "a": list(a), "b": list(b)}
             for k, (a, b) in enumerate(walls)]
    feats += [{"id": f"c{k}", "kind": "cylinder", "center": list(c), "radius": r}
              for k, (c, r) in enumerate(cylinders)]
    obj = {"format": "thesis-environment", "version": 1, "name": name, "features": feats,
           "starts": [list(s) for s in starts]}
    return world.parse_environment(obj, path="test.json")


def _derived(env) -> dict:
    """Derived edge reflectors as ``{(x, y): source}``."""
    return {e.position: e.source for e in env.edge_reflectors() if e.source != "listed"}


# ---- loading ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", world.bundled_names())
def test_every_bundled_room_loads_and_round_trips(name, tmp_path):
    env = world.load_environment(name)
    assert env.name == name
    assert env.walls and env.description
    assert env.path == world.resolve(name)
    # saving and loading again gives the same room
    env.save(tmp_path / "copy.json")
    again = world.load_environment(tmp_path / "copy.json")
    assert again.to_json() == env.to_json()
    assert json.loads((tmp_path / "copy.json").read_text()) == env.to_json()


def test_bundled_names_are_the_seven_rooms():
    assert world.bundled_names() == ["columns", "empty", "mixed", "room-a", "room-b", "walls",
                                     "watermaze"]


def test_load_by_path_and_by_name(tmp_env_file):
    path = tmp_env_file()
    env = world.load_environment(path)
    assert env.name == "square" and len(env.walls) == 4 and len(env.cylinders) == 1
    assert env.wall_specular.tolist() == [False, True, True, False]
    assert env.starts == [(0.6, 0.6, 0.0), (1.0, 1.6, 1.5708)]
    assert world.load_environment(str(path)).to_json() == env.to_json()


def test_a_bundled_name_wins_over_a_folder_of_that_name(tmp_path, monkeypatch):
    (tmp_path / "walls").mkdir()  # e.g. a folder of runs in the room
    monkeypatch.chdir(tmp_path)
    assert world.load_environment("walls").name == "walls"


def test_unknown_bundled_name_lists_the_rooms():
    with pytest.raises(InputError, match="no bundled environment 'nowhere'") as exc:
        world.load_environment("nowhere")
    assert "walls" in str(exc.value) and "nowhere.json" in str(exc.value)


def test_missing_file_is_named():
    with pytest.raises(InputError, match="no such file") as exc:
        world.load_environment("no/such/room.json")
    assert exc.value.path == "no/such/room.json"


def test_unknown_keys_are_ignored(tmp_env_file):
    obj = square_room()
    obj["lighting"] = "dim"
    obj["features"][0]["colour"] = "red"
    assert world.load_environment(tmp_env_file(obj)).to_json() == \
        world.load_environment(tmp_env_file(square_room(), name="b.json")).to_json()


def test_edges_and_goal_are_read(tmp_env_file):
    obj = square_room()
    obj["features"].append({"id": "rule", "kind": "edge", "position": [1.0, 1.0]})
    obj["goal"], obj["goal_radius"] = [1.5, 0.5], 0.2
    env = world.load_environment(tmp_env_file(obj))
    assert env.edges[0].position == (1.0, 1.0) and env.edges[0].source == "listed"
    assert env.goal == (1.5, 0.5) and env.goal_radius == 0.2


def test_malformed_json_names_file_and_line(tmp_env_file):
    text = '{\n "format": "thesis-environment",\n "version": 1,,\n "name": "x"\n}\n'
    path = tmp_env_file(text=text)
    with pytest.raises(InputError, match="malformed JSON") as exc:
        world.load_environment(path)
    assert exc.value.path == str(path) and exc.value.line == 3
    assert str(exc.value).startswith(f"{path}:3: ")


def test_not_utf8_is_an_input_error(tmp_path):
    path = tmp_path / "bad.json"
    path.write_bytes(b'{"name": "\xff"}')
    with pytest.raises(InputError, match="not UTF-8"):
        world.load_environment(path)


def _set(*keys, value):
    def change(obj):
        target = obj
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value
    return change


def _delete(*keys):
    def change(obj):
        target = obj
        for k in keys[:-1]:
            target = target[k]
        del target[keys[-1]]
    return change


def _append(feature):
    return lambda obj: obj["features"].append(feature)


BAD_ENVIRONMENTS = {
    "top level is a list": (lambda obj: obj.clear(), None, "JSON object"),
    "missing format": (_delete("format"), "format", "missing"),
    "wrong format": (_set("format", value="thesis-map"), "format", "thesis-environment"),
    "wrong version": (_set("version", value=2), "version", "unsupported version 2"),
    "version a string": (_set("version", value="1"), "version", "expected an integer"),
    "missing name": (_delete("name"), "name", "missing"),
    "empty name": (_set("name", value=""), "name", "empty"),
    "description a number": (_set("description", value=3), "description", "string"),
    "missing features": (_delete("features"), "features", "missing"),
    "features an object": (_set("features", value={}), "features", "expected a list"),
    "no features": (_set("features", value=[]), "features", "at least one feature"),
    "feature not an object": (_set("features", 1, value=[1, 2]), "features[1]", "object"),
    "missing kind": (_delete("features", 2, "kind"), "features[2].kind", "missing"),
    "unknown kind": (_set("features", 2, "kind", value="door"), "features[2].kind",
                     "unknown kind 'door'"),
    "missing b": (_delete("features", 2, "b"), "features[2].b", "missing"),
    "a is a string": (_set("features", 2, "a", value="x"), "features[2].a",
                      "expected a list, got the string 'x'"),
    "a has 3 numbers": (_set("features", 2, "a", value=[1, 2, 3]), "features[2].a",
                        "expected 2 numbers, got 3"),
    "b has a string": (_set("features", 2, "b", value=[1, "2"]), "features[2].b[1]",
                       "expected a number"),
    "b has a boolean": (_set("features", 2, "b", value=[True, 2]), "features[2].b[0]",
                        "expected a number, got a boolean"),
    "zero-length wall": (_set("features", 2, "b", value=[2.05, 2.05]), "features[2].b",
                         "zero length"),
    "missing surface": (_delete("features", 0, "surface"), "features[0].surface", "missing"),
    "unknown surface": (_set("features", 0, "surface", value="glass"), "features[0].surface",
                        "specular, rough, unknown"),
    "negative radius": (_set("features", 4, "radius", value=-0.05), "features[4].radius",
                        "positive"),
    "zero radius": (_set("features", 4, "radius", value=0), "features[4].radius", "positive"),
    "radius a string": (_set("features", 4, "radius", value="5cm"), "features[4].radius",
                        "expected a number"),
    "missing center": (_delete("features", 4, "center"), "features[4].center", "missing"),
    "edge without position": (_append({"kind": "edge"}), "features[5].position", "missing"),
    "duplicate id": (_set("features", 3, "id", value="south"), "features[3].id",
                     "duplicate id 'south'"),
    "id a number": (_set("features", 3, "id", value=4), "features[3].id", "string"),
    "starts not a list": (_set("starts", value="corner"), "starts", "list of poses"),
    "start of two numbers": (_set("starts", 1, value=[1.0, 1.0]), "starts[1]",
                             "expected 3 numbers, got 2"),
    "start with null": (_set("starts", 0, value=[1.0, None, 0.0]), "starts[0][1]",
                        "got null"),
    "start not a list": (_set("starts", 0, value=1.0), "starts[0]", "list of numbers"),
    "goal of one number": (_set("goal", value=[1.0]), "goal", "expected 2 numbers"),
    "negative goal radius": (_set("goal_radius", value=-1), "goal_radius", "positive"),
}


@pytest.mark.parametrize("case", BAD_ENVIRONMENTS)
def test_bad_environment_names_file_and_field(case, tmp_env_file):
    change, field, message = BAD_ENVIRONMENTS[case]
    obj = square_room()
    obj["goal"] = [1.0, 1.0]
    change(obj)
    path = tmp_env_file([] if case == "top level is a list" else obj)
    with pytest.raises(InputError) as exc:
        world.load_environment(path)
    err = exc.value
    assert err.path == str(path)
    assert err.field == field
    assert message in err.message
    text = str(err)
    assert text.startswith(f"{path}: ") and "\n" not in text
    if field is not None:
        assert f"field '{field}'" in text


def test_infinite_radius_is_rejected(tmp_env_file):
    # Python's JSON parser accepts Infinity and NaN; the format has no such numbers
    text = json.dumps(square_room()).replace("\"radius\": 0.03", "\"radius\": Infinity")
    with pytest.raises(InputError, match="expected a number, got the number inf") as exc:
        world.load_environment(tmp_env_file(text=text))
    assert exc.value.field == "features[4].radius"


def test_nan_coordinate_is_rejected(tmp_env_file):
    text = json.dumps(square_room()).replace('"a": [0.05, 0.05]', '"a": [NaN, 0.05]', 1)
    with pytest.raises(InputError) as exc:
        world.load_environment(tmp_env_file(text=text))
    assert exc.value.field == "features[0].a[0]"


# ---- edge reflectors --------------------------------------------------------------------
def test_listed_edges_are_reflectors():
    env = world.parse_environment({
        "format": "thesis-environment", "version": 1, "name": "e",
        "features": [{"id": "rule", "kind": "edge", "position": [2.0, 1.0]}]})
    assert [(e.id, e.position, e.source) for e in env.edge_reflectors()] == \
        [("rule", (2.0, 1.0), "listed")]


def test_a_free_wall_gives_an_edge_at_each_end():
    env = _env([((0, 0), (1, 0))], starts=[(0.5, 0.5, 0)])
    refl = [e for e in env.edge_reflectors()]
    assert {e.position: e.source for e in refl} == {(0.0, 0.0): "free-end",
                                                   (1.0, 0.0): "free-end"}
    assert {e.id for e in refl} == {"w0:a", "w0:b"}
    # a free end is visible from all round it but along the wall
    assert all(e.sector[1] == pytest.approx(2 * np.pi) for e in refl)


def test_an_l_of_two_walls_is_convex_on_its_open_side():
    env = _env([((0, 0), (1, 0)), ((0, 0), (0, 1))], starts=[(0.5, 0.5, 0)])
    d = _derived(env)
    assert d == {(0.0, 0.0): "convex-corner", (1.0, 0.0): "free-end", (0.0, 1.0): "free-end"}
    corner = next(e for e in env.edge_reflectors() if e.source == "convex-corner")
    # visible from the reflex side: from +y (pi/2) round through pi to 0 (2 pi), 270 degrees
    start, width = corner.sector
    assert width == pytest.approx(1.5 * np.pi)
    assert start == pytest.approx(np.pi / 2)
    assert corner.walls == (0, 1)


def test_corners_of_a_rectangular_room_are_not_edges():
    env = _env([((0, 0), (3, 0)), ((3, 0), (3, 2)), ((3, 2), (0, 2)), ((0, 2), (0, 0))],
               starts=[(1, 1, 0)])
    assert env.edge_reflectors() == []


def test_a_t_junction_gives_no_edge():
    env = _env([((0, 0), (2, 0)), ((1, 0), (1, 1))], starts=[(0.5, 0.5, 0)])
    d = _derived(env)
    assert (1.0, 0.0) not in d
    assert d == {(0.0, 0.0): "free-end", (2.0, 0.0): "free-end", (1.0, 1.0): "free-end"}
    # inside a closed room, a divider from a wall has only its free end
    room = _env([((0, 0), (3, 0)), ((3, 0), (3, 2)), ((3, 2), (0, 2)), ((0, 2), (0, 0)),
                 ((1.5, 2), (1.5, 1))], starts=[(0.5, 0.5, 0)])
    assert _derived(room) == {(1.5, 1.0): "free-end"}


def test_empty_rooms_alcove_corner_is_its_one_convex_corner():
    env = world.load_environment("empty")
    refl = env.edge_reflectors()
    assert [(e.position, e.source) for e in refl] == [((4.0, 1.4), "convex-corner")]
    start, width = refl[0].sector
    assert width == pytest.approx(1.5 * np.pi)
    # seen from inside the room (north-west of it), not from inside the wall (south-east)
    assert float(np.mod(3 * np.pi / 4 - start, 2 * np.pi)) < width
    assert float(np.mod(-np.pi / 4 - start, 2 * np.pi)) > width


def test_closed_box_in_the_open_has_four_convex_corners():
    env = world.load_environment("mixed")
    assert _derived(env) == {(2.3, 1.3): "convex-corner", (2.75, 1.3): "convex-corner",
                             (2.75, 1.65): "convex-corner", (2.3, 1.65): "convex-corner"}


# ---- the ideal free-space map (4.5.4) -----------------------------------------------------
def _expected_marks(grid):
    """The marks of the square test room, computed independently from its geometry."""
    c = grid.centres()
    x, y = c[:, 0], c[:, 1]
    res = grid.resolution
    lo, hi = 0.05, 2.05  # the walls' lines, inside cells (not on their edges)
    inside = (x > lo) & (x < hi) & (y > lo) & (y < hi)
    wall_cell = ((np.abs(x - lo) < res / 2) | (np.abs(x - hi) < res / 2)) & \
        (y > lo - res / 2) & (y < hi + res / 2)
    wall_cell |= ((np.abs(y - lo) < res / 2) | (np.abs(y - hi) < res / 2)) & \
        (x > lo - res / 2) & (x < hi + res / 2)
    can = (np.abs(x - 1.45) < res / 2) & (np.abs(y - 1.45) < res / 2)
    dist = np.minimum.reduce([x - lo, hi - x, y - lo, hi - y,
                              np.abs(np.hypot(x - 1.45, y - 1.45) - 0.03)])
    marks = np.full(len(c), UNKNOWN)
    marks[inside] = np.where(dist[inside] < 0.25, DANGEROUS, FREE)
    marks[wall_cell | can] = OCCUPIED
    return marks.reshape(grid.shape)


def test_ideal_grid_of_a_square_room(tmp_env_file):
    env = world.load_environment(tmp_env_file())
    grid = env.ideal_grid()
    assert grid.resolution == 0.1
    np.testing.assert_array_equal(grid.marks, _expected_marks(grid))
    # spot checks: the centre is free, next to a wall dangerous, outside unknown
    i, j, ok = grid.cell_of([[1.0, 1.0], [0.2, 1.0], [1.0, -0.3], [0.05, 1.0], [1.45, 1.45]])
    assert ok.all()
    assert grid.marks[i, j].tolist() == [FREE, DANGEROUS, UNKNOWN, OCCUPIED, OCCUPIED]


def test_ideal_grid_without_starts_uses_the_room_centre(tmp_env_file):
    obj = square_room()
    del obj["starts"]
    grid = world.load_environment(tmp_env_file(obj)).ideal_grid()
    np.testing.assert_array_equal(grid.marks, _expected_marks(grid))


def test_dangerous_is_within_one_robot_width_of_every_feature():
    env = world.load_environment("walls")
    grid = env.ideal_grid()
    d = env.distance_to_features(grid.centres()).reshape(grid.shape)
    assert world.ROBOT_DIAMETER == 0.25
    assert np.all(d[grid.marks == FREE] >= 0.25)
    assert np.all(d[grid.marks == DANGEROUS] < 0.25)
    assert (grid.marks == DANGEROUS).any() and (grid.marks == FREE).any()
    # around each can: its own cell occupied, its neighbours dangerous
    for c in env.cylinders:
        i, j, _ = grid.cell_of([c.center])
        assert grid.marks[i[0], j[0]] == OCCUPIED
        assert grid.marks[i[0], j[0] + 2] == DANGEROUS


def test_distance_to_features():
    env = _env([((0, 0), (2, 0))], cylinders=[((1, 1), 0.1)])
    d = env.distance_to_features([[1, -0.5], [1, 1], [1, 0.6], [3, 0]])
    np.testing.assert_allclose(d, [0.5, 0.1, 0.3, 1.0])


def test_summary_of_empty_room():
    s = world.load_environment("empty").summary()
    assert s["walls"] == 7 and s["cylinders"] == 0 and s["starts"] == 10
    assert s["specular_walls"] + s["rough_walls"] == 7
    assert s["edge_reflectors"] == 1
    assert s["width_m"] == 4.6 and s["height_m"] == 3.4
    # the room's area is 4.0 x 3.4 + 0.6 x 2.0 minus the chamfer, 14.4 m^2: free space is
    # what lies more than 0.25 m from the walls
    assert 8.0 < s["free_area_m2"] < 11.0
