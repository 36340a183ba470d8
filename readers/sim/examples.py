"""Small parametrised worlds for tests and experiments (as world-file mappings).

    d = two_rooms(door_width_m=0.9, door_kind="glass", approach_angle_deg=20, speed_mps=0.6)
    path = write_world(d, tmp_path / "w.yaml")      # then SimReader(path) or load_world(path)

``two_rooms``: an indoor room and a second area (indoor or outdoor) sharing one wall with one
door; the robot drives from the first through the door into the second, crossing the door
line at ``approach_angle_deg`` from the door normal (0 = straight), and stops.
``box_room``: one closed rectangular room with the robot standing still (sensor checks).
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml

FAST_SENSORS = {
    "lidar": {"rate_hz": 5.0, "columns": 360},
    "laser": {"enabled": True, "rate_hz": 10.0},
    "front_camera": {"rate_hz": 1.0},
    "rear_camera": {"rate_hz": 1.0},
    "depth_camera": {"rate_hz": 1.0},
    "odometry": {"rate_hz": 20.0},
    "ground_truth": {"rate_hz": 20.0},
}


def two_rooms(*, door_width_m: float = 1.0, door_kind: str = "ordinary", second_kind: str = "indoor",
              approach_angle_deg: float = 0.0, speed_mps: float = 0.5, room_m=(8.0, 6.0),
              seed: int = 1, sensors: dict | None = None, people: list | None = None) -> dict:
    w, h = room_m
    far = 25.0 if second_kind == "outdoor" else h
    second = {"id": "b", "kind": second_kind, "wall_height_m": 10.0 if second_kind == "outdoor" else 3.0,
              "polygon": [[-far if second_kind == "outdoor" else 0, h],
                          [w + (far if second_kind == "outdoor" else 0), h],
                          [w + (far if second_kind == "outdoor" else 0), h + far],
                          [-far if second_kind == "outdoor" else 0, h + far],
                          [-far if second_kind == "outdoor" else 0, h]]}
    if second_kind == "outdoor":
        second["open_edges"] = [2]
    cx = w / 2
    if door_kind == "perpendicular_wall":
        cx = door_width_m / 2  # the room's west wall meets the door's jamb
    a = np.deg2rad(approach_angle_deg)
    # driving direction, through the door centre; at a corner door come from inside the room
    u = np.array([-np.sin(a) if door_kind == "perpendicular_wall" else np.sin(a), np.cos(a)])
    start = np.array([cx, h]) - (h - 1.0) / np.cos(a) * u
    beyond = 2.0 / np.cos(a)
    if door_kind == "perpendicular_wall" and a > 0:  # stop before the wall that meets the jamb
        beyond = min(beyond, (cx - 0.3) / np.sin(a))
    end = np.array([cx, h]) + beyond * u
    return {
        "name": "two_rooms", "seed": seed,
        "areas": [{"id": "a", "kind": "indoor", "wall_height_m": 3.0,
                   "polygon": [[0, 0], [w, 0], [w, h], [0, h], [0, 0]]}, second],
        "doors": [{"id": "d", "between": ["a", "b"], "center": [cx, h], "width_m": door_width_m,
                   "kind": door_kind}],
        "people": copy.deepcopy(people or []),
        "route": {"start": [float(start[0]), float(start[1])],
                  "start_yaw_deg": float(np.rad2deg(np.arctan2(end[1] - start[1], end[0] - start[0]))),
                  "speed_mps": speed_mps, "waypoints": [[float(end[0]), float(end[1])]],
                  "end_stand_s": 0.5},
        "sensors": copy.deepcopy(sensors if sensors is not None else FAST_SENSORS),
    }


def box_room(*, size_m=(10.0, 6.0), kind: str = "indoor", pose=(3.0, 2.0, 0.3), stand_s: float = 1.0,
             seed: int = 1, sensors: dict | None = None) -> dict:
    w, h = size_m
    x, y, yaw = pose
    return {
        "name": "box_room", "seed": seed,
        "areas": [{"id": "room", "kind": kind, "wall_height_m": 3.0,
                   "polygon": [[0, 0], [w, 0], [w, h], [0, h], [0, 0]]}],
        "route": {"start": [x, y], "start_yaw_deg": float(np.rad2deg(yaw)),
                  "waypoints": [{"point": [x, y], "stand_s": stand_s}], "end_stand_s": 0.0},
        "sensors": copy.deepcopy(sensors if sensors is not None else FAST_SENSORS),
    }


def write_world(d: dict, path: str | Path) -> Path:
    p = Path(path)
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p
