"""World files: parsing, validation errors naming the element, and the World API."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from cli.main import main
from readers.core.errors import MapmgrError
from readers.sim import World, WorldError, load_world, sniff
from readers.sim.examples import box_room, two_rooms, write_world


def _world(d):
    return World.from_dict(copy.deepcopy(d))


def _err(d) -> str:
    with pytest.raises(WorldError) as e:
        _world(d)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_world_error_is_a_mapmgr_error():
    assert issubclass(WorldError, MapmgrError)


def test_unclosed_wall_polygon_names_the_area():
    d = two_rooms()
    d["areas"][0]["polygon"] = d["areas"][0]["polygon"][:-1]
    msg = _err(d)
    assert "area 'a'" in msg and "not closed" in msg


def test_self_intersecting_polygon():
    d = two_rooms()
    d["areas"][0]["polygon"] = [[0, 0], [8, 6], [8, 0], [0, 6], [0, 0]]
    assert "intersects itself" in _err(d)


def test_door_not_on_a_shared_wall():
    d = two_rooms()
    d["doors"][0]["center"] = [4.0, 3.0]  # the middle of room a
    msg = _err(d)
    assert "door 'd'" in msg and "not on a wall shared by areas 'a' and 'b'" in msg


def test_door_between_unknown_area():
    d = two_rooms()
    d["doors"][0]["between"] = ["a", "nowhere"]
    msg = _err(d)
    assert "door 'd'" in msg and "unknown area 'nowhere'" in msg


def test_door_on_an_open_edge():
    d = two_rooms(second_kind="outdoor")
    d["areas"][0]["open_edges"] = [2]  # the wall y = 6 of room a, where the door is
    assert "open edge 2 of area 'a'" in _err(d)


def test_perpendicular_wall_door_needs_the_wall():
    d = two_rooms(door_kind="perpendicular_wall")
    _world(d)  # the example puts the door at the room's corner: valid
    d["doors"][0]["center"] = [4.0, 6.0]
    msg = _err(d)
    assert "door 'd'" in msg and "perpendicular_wall" in msg


def test_route_through_a_wall_names_the_leg_and_wall():
    d = two_rooms()
    d["route"]["waypoints"] = [[7.0, 9.0]]  # into b, but through a's north wall beside the door
    msg = _err(d)
    assert "route waypoint 0" in msg and "wall of area 'a' edge 2" in msg


def test_route_through_a_closed_door():
    d = two_rooms()
    d["doors"][0]["state"] = "closed"
    msg = _err(d)
    assert "closed door 'd'" in msg
    d["route"]["waypoints"] = [{"door": "d"}]
    msg = _err(d)
    assert "route waypoint 0" in msg and "door 'd' is closed" in msg


def test_route_into_a_tree():
    d = two_rooms()
    d["obstacles"] = [{"id": "t", "kind": "pillar", "center": [4.0, 3.5], "radius_m": 0.3}]
    assert "obstacle 't'" in _err(d)


@pytest.mark.parametrize("where,key,expect", [
    (None, "aeras", "did you mean 'areas'"),
    ("area", "colour", "area 'a': unknown key 'colour'"),
    ("door", "widht_m", "did you mean 'width_m'"),
    ("route", "sped_mps", "did you mean 'speed_mps'"),
    ("sensors", "lidarr", "sensors: unknown key 'lidarr'"),
])
def test_unknown_keys(where, key, expect):
    d = two_rooms()
    target = {None: d, "area": d["areas"][0], "door": d["doors"][0], "route": d["route"],
              "sensors": d["sensors"]}[where]
    target[key] = 1
    assert expect in _err(d)


def test_unknown_nested_sensor_key_and_bad_value():
    d = two_rooms()
    d["sensors"]["lidar"]["colums"] = 100
    assert "sensors.lidar: unknown key 'colums'" in _err(d)
    d = two_rooms()
    d["sensors"]["lidar"]["rate_hz"] = 0
    assert "sensors.lidar.rate_hz" in _err(d)


def test_cli_bad_world_one_line_exit_2(tmp_path, capsys):
    d = two_rooms()
    d["areas"][0]["polygon"] = d["areas"][0]["polygon"][:-1]
    p = write_world(d, tmp_path / "bad.yaml")
    with pytest.raises(SystemExit) as e:
        main(["simulate", str(p), "-o", str(tmp_path / "out.mcap")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "area 'a'" in err[0] and "not closed" in err[0]
    assert not (tmp_path / "out.mcap").exists()


def test_load_world_bad_yaml_and_missing_file(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("areas: [\n")
    with pytest.raises(WorldError, match="not valid YAML"):
        load_world(p)
    with pytest.raises(WorldError, match="cannot read"):
        load_world(tmp_path / "missing.yaml")


def test_sniff_looks_at_content_not_name(tmp_path, sample_logs):
    w = write_world(two_rooms(), tmp_path / "world.txt")
    assert sniff(w)
    other = tmp_path / "config.yaml"
    other.write_text(yaml.safe_dump({"range_thr": 5.0}))
    assert not sniff(other)
    binary = tmp_path / "x.yaml"
    binary.write_bytes(b"\x00\x01areas route")
    assert not sniff(binary)
    assert sniff(sample_logs / "campus.yaml")


def test_world_api_areas_doors_outlines():
    w = _world(two_rooms(second_kind="outdoor"))
    assert [a.id for a in w.areas] == ["a", "b"]
    assert list(w.area_at(np.array([[4.0, 3.0], [4.0, 10.0], [-100.0, 0.0]]))) == [0, 1, -1]
    outline = w.area_outlines()["a"]
    area2 = np.sum(outline[:, 0] * np.roll(outline[:, 1], -1) - np.roll(outline[:, 0], -1) * outline[:, 1])
    assert area2 / 2 == pytest.approx(48.0)  # 8 x 6, counter-clockwise
    x, y, yaw = w.door_pose("d")
    assert (x, y) == (4.0, 6.0) and yaw == pytest.approx(np.pi / 2)  # from a (south) into b (north)


def test_free_space_polygons_hold_obstacles_as_holes():
    d = box_room()
    d["obstacles"] = [{"id": "p", "kind": "pillar", "center": [7.0, 4.0], "radius_m": 0.5},
                      {"id": "b", "kind": "box", "polygon": [[1, 4], [2, 4], [2, 5], [1, 5], [1, 4]]}]
    w = _world(d)
    [(aid, outline, holes)] = w.free_space_polygons()
    assert aid == "room" and len(holes) == 2
    centres = sorted(tuple(np.round(h.mean(axis=0), 3)) for h in holes)
    assert centres == [(1.5, 4.5), (7.0, 4.0)]


def test_campus_sample_world_has_the_fig1_structure(sample_logs):
    w = load_world(sample_logs / "campus.yaml")
    kinds = sorted(a.kind for a in w.areas)
    assert kinds == ["indoor", "indoor", "outdoor", "outdoor"]
    assert len(w.doors) == 4
    for door in w.doors:
        assert {w.areas[w.area_index[a]].kind for a in door.between} == {"indoor", "outdoor"}


def test_person_walking_through_a_wall_is_an_error():
    d = two_rooms()
    d["people"] = [{"id": "ghost", "path": [[4.0, 3.0], [12.0, 3.0]]}]
    msg = _err(d)
    assert "person 'ghost'" in msg and "area 'a' edge 1" in msg


@pytest.mark.parametrize("kind", ["ordinary", "glass", "perpendicular_wall"])
@pytest.mark.parametrize("second", ["indoor", "outdoor"])
@pytest.mark.parametrize("angle", [0.0, 25.0])
def test_example_worlds_cross_their_door_once_at_the_given_angle(kind, second, angle):
    from readers.sim import truth

    w = _world(two_rooms(door_kind=kind, second_kind=second, approach_angle_deg=angle,
                         door_width_m=1.2))
    [c] = truth(w)["door_crossings"]
    assert (c["door"], c["from_area"], c["to_area"], c["door_kind"]) == ("d", "a", "b", kind)
    assert c["approach_angle_deg"] == pytest.approx(angle, abs=1e-6)
    assert c["speed_mps"] == pytest.approx(0.5)


def test_overlapping_areas_and_waypoints_outside_are_errors():
    d = two_rooms()
    d["areas"][1]["polygon"] = [[2, 2], [10, 2], [10, 9], [2, 9], [2, 2]]  # reaches into a
    d["doors"] = []
    d["route"]["waypoints"] = [[4.0, 1.5]]
    assert "overlap" in _err(d)
    d = two_rooms(second_kind="outdoor")
    d["route"]["waypoints"] = [{"door": "d"}, [4.0, 40.0]]  # beyond the yard's open edge
    msg = _err(d)
    assert "route waypoint 1" in msg and "not inside any area" in msg
