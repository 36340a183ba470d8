"""The simulator as the robot for exploration: sensor, clearance and ground-truth free space.

Wraps a ``readers.sim`` world through the simulator's public API (``load_world``, ``World``,
``scan_at``, ``LaserConfig``): ``sensor(pose, t_s)`` is the simulated 2D laser (the laser pose
is taken as the robot pose; the world file's ``sensors.laser`` settings, always enabled),
``clearance(xy)`` the distance to the nearest wall, box or pillar (the simulated robot's
bumper), ``truth`` the union of the world's areas minus its obstacles (what 100 % coverage
means). People are left out of the clearance check (they walk away).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from eapd.clipper import Region
from readers.core.grid import GridGeometry
from readers.sim import LaserConfig, World, load_world, scan_at


_ROBOT_HEIGHT_M = 0.5


@dataclass(frozen=True)
class SimRobot:
    world: World
    laser_config: LaserConfig

    @staticmethod
    def load(path, laser_overrides: dict | None = None) -> "SimRobot":
        world = load_world(path)
        cfg = replace(replace(world.sensors.laser, enabled=True), **(laser_overrides or {}))
        return SimRobot(world, cfg)

    @property
    def start_xyyaw(self) -> np.ndarray:
        r = self.world.spec.route
        return np.array([r.start[0], r.start[1], np.deg2rad(r.start_yaw_deg)])

    def sensor(self, pose_xyyaw, t_s: float):
        return scan_at(self.world, pose_xyyaw, t_s, self.laser_config)

    def clearance(self, xy) -> float:
        p = np.asarray(xy, dtype=float)
        seg = self.world.segments
        low = seg.z_min_m < _ROBOT_HEIGHT_M  # door lintels hang above the robot
        a, b = seg.p0[low], seg.p1[low]
        ab = b - a
        t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
        d = np.hypot(*(a + t[:, None] * ab - p).T).min() if len(a) else np.inf
        c = self.world.static_circles
        if len(c.radius_m):
            d = min(d, float((np.hypot(*(c.center - p).T) - c.radius_m).min()))
        return float(d)

    def reachable_area_ids(self, min_door_width_m: float = 0.0) -> set:
        """Areas connected to the start's area through open doors at least this wide."""
        start = self.start_xyyaw[:2]
        first = next(a.id for a in self.world.spec.areas
                     if Region.from_rings([np.asarray(a.vertices, dtype=float)]).contains_xy(*start))
        seen, todo = {first}, [first]
        while todo:
            cur = todo.pop()
            for d in self.world.doors:
                a, b = d.between
                if d.is_passable and d.width_m >= min_door_width_m and cur in (a, b):
                    other = b if cur == a else a
                    if other not in seen:
                        seen.add(other)
                        todo.append(other)
        return seen

    def truth(self, min_door_width_m: float = 0.0) -> Region:
        """Free space of the areas the robot can reach (closed doors, and doors narrower than
        ``min_door_width_m``, keep rooms out)."""
        ids = self.reachable_area_ids(min_door_width_m)
        areas = Region.from_rings([np.asarray(a.vertices, dtype=float) for a in self.world.spec.areas
                                   if a.id in ids])
        holes = [np.asarray(o.polygon[:-1], dtype=float) for o in self.world.spec.obstacles
                 if o.kind == "box" and o.polygon]
        for o in self.world.spec.obstacles:
            if o.kind != "box" and o.center is not None:
                ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
                holes.append(np.column_stack([o.center[0] + o.radius_m * np.cos(ang),
                                              o.center[1] + o.radius_m * np.sin(ang)]))
        return areas.difference(Region.from_rings(holes)) if holes else areas

    def grid_geometry(self, resolution_m: float, margin_m: float = 6.0) -> GridGeometry:
        pts = np.vstack([np.asarray(a.vertices, dtype=float) for a in self.world.spec.areas])
        return GridGeometry.covering(pts.min(axis=0), pts.max(axis=0), resolution_m, margin_m)
