"""The small simulated world of the replay tests: one room, one door, one yard.

``tests/conftest.py`` simulates it once per session (fixture ``small_log``) and replays it once
(fixture ``replayed_small``); ``ROOM_WALLS`` is the room as the world file draws it, for tests that
compare a map's walls with the truth."""
from __future__ import annotations

from pathlib import Path

from exporters.simlog import write_simulated_log
from mapmgr.replay import replay

SMALL_WORLD = """\
name: small
seed: 5
start_time_s: 1700000000.0
areas:
  - {id: room, kind: indoor, wall_height_m: 3.0, polygon: [[0, 0], [7, 0], [7, 6], [0, 6], [0, 0]]}
  - {id: yard, kind: outdoor, wall_height_m: 10.0, open_edges: [0],
     polygon: [[-12, -20], [20, -20], [20, 0], [-12, 0], [-12, -20]]}
doors:
  - {id: d_ry, between: [room, yard], center: [4, 0], width_m: 1.0}
obstacles:
  - {id: tree_1, kind: tree, center: [8.0, -7.0], radius_m: 0.25, height_m: 7}
  - {id: desk, kind: box, height_m: 0.75, polygon: [[1.0, 4.0], [2.5, 4.0], [2.5, 5.0], [1.0, 5.0], [1.0, 4.0]]}
route:
  start: [2.0, 3.0]
  start_yaw_deg: 0
  speed_mps: 1.0
  door_speed_mps: 0.4
  turn_rate_radps: 0.9
  approach_m: 1.2
  waypoints:
    - {door: d_ry, stand_s: 2.5}
    - [9.0, -5.0]
sensors:
  lidar: {rate_hz: 2.0, columns: 240}
  laser: {enabled: true, rate_hz: 10.0, intensities: false}
  front_camera: {rate_hz: 2.0, jpeg_quality: 75}
  rear_camera: {rate_hz: 2.0, jpeg_quality: 75}
  depth_camera: {rate_hz: 1.0}
  odometry: {rate_hz: 20.0}
  ground_truth: {rate_hz: 20.0}
"""
ROOM_WALLS = [((0, 0), (7, 0)), ((7, 0), (7, 6)), ((7, 6), (0, 6)), ((0, 6), (0, 0))]


def write_small_log(folder: Path) -> Path:
    """Simulate the small world into ``folder`` (world.yaml, small.mcap, small.truth.json); the
    log gets its name only when complete, so a test never sees half a file."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "world.yaml").write_text(SMALL_WORLD)
    tmp = folder / "small.partial.mcap"
    write_simulated_log(folder / "world.yaml", tmp, "mcap")
    (folder / "small.partial.truth.json").rename(folder / "small.truth.json")
    log = folder / "small.mcap"
    tmp.rename(log)
    return log


def replay_small(log: Path, ws: Path) -> Path:
    """Replay ``log`` into the workspace ``ws`` with the default configuration (named when complete)."""
    partial = ws.with_name(ws.name + "_partial")
    replay([log], partial)
    partial.rename(ws)
    return ws
