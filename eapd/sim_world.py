"""The simulator as the robot for exploration: sensor, clearance and ground-truth free space.

Wraps a ``readers.sim`` world through the simulator's public API (``load_world``, ``World``,
``scan_at``, ``LaserConfig``): ``sensor(pose, t_s)`` is the simulated 2D laser (the laser pose
is taken as the robot pose; the world file's ``sensors.laser`` settings, always enabled),
``clearance(xy)`` the distance to the nearest wall, box or pillar (the simulated robot's
bumper), ``truth`` the free space a robot of a given radius can reach from the start through
open doors (what 100 % coverage means), ``bounds`` the world's extent (frontiers beyond it
are not goals). People are left out of the clearance check (they walk away).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from eapd.clipper import Region, buffer_polylines
from eapd.errors import EapdError
from readers.core.grid import GridGeometry
from readers.sim import LaserConfig, World, load_world, scan_at


_ROBOT_HEIGHT_M = 0.5
_WALL_HALF_M = 0.01  # walls are lines in the simulator: as free space they are 2 cm thick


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
        return self.contact(xy)[0]

    def contact(self, xy) -> tuple[float, np.ndarray]:
        """(distance, nearest point) of the walls, boxes and pillars: where a bumper touches."""
        p = np.asarray(xy, dtype=float)
        seg = self.world.segments
        low = seg.z_min_m < _ROBOT_HEIGHT_M  # door lintels hang above the robot
        a, b = seg.p0[low], seg.p1[low]
        ab = b - a
        t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
        near = a + t[:, None] * ab
        dist = np.hypot(*(near - p).T)
        k = int(np.argmin(dist)) if len(a) else -1
        d, at = (float(dist[k]), near[k]) if k >= 0 else (np.inf, p)
        c = self.world.static_circles
        if len(c.radius_m):
            dc = np.hypot(*(c.center - p).T) - c.radius_m
            j = int(np.argmin(dc))
            if dc[j] < d:
                u = (p - c.center[j]) / max(float(np.hypot(*(p - c.center[j]))), 1e-12)
                d, at = float(dc[j]), c.center[j] + u * c.radius_m[j]
        return d, at

    def free_space(self) -> Region:
        """The world's free space: its areas minus every wall, closed door, glass pane, box and
        pillar low enough to stop the robot (door openings stay open, people are left out)."""
        areas = Region.from_rings([np.asarray(a.vertices, dtype=float) for a in self.world.spec.areas])
        seg = self.world.segments
        low = (seg.z_min_m < _ROBOT_HEIGHT_M) & np.array(["person" not in o for o in seg.owner])
        walls = buffer_polylines([np.vstack([a, b]) for a, b in zip(seg.p0[low], seg.p1[low])], _WALL_HALF_M)
        c = self.world.static_circles
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        rings = [np.column_stack([x + (r + 0.01) * np.cos(ang), y + (r + 0.01) * np.sin(ang)])
                 for (x, y), r in zip(c.center, c.radius_m)]
        return areas.difference(walls.union(Region.from_rings(rings)) if rings else walls)

    def truth(self, robot_radius_m: float) -> Region:
        """What 100 % coverage means: the free space a robot of ``robot_radius_m`` can reach
        from the start through open doors, i.e. every point its body can cover (the free space
        eroded by the radius, the start's piece of it, grown back by the radius)."""
        free = self.free_space()
        start = self.start_xyyaw[:2]
        pieces = free.offset(-robot_radius_m).components()
        own = [p for p in pieces if p.contains_xy(*start)]
        if not own:
            raise EapdError(f"the world's start ({start[0]:.2f}, {start[1]:.2f}) is closer than "
                            f"robot_radius={robot_radius_m} m to a wall: move the route's start")
        return own[0].offset(robot_radius_m).intersection(free)

    def bounds(self, margin_m: float = 0.25) -> Region:
        """The area to explore: the world's areas, grown by ``margin_m`` (frontiers wholly
        outside it are beyond the world)."""
        return Region.from_rings([np.asarray(a.vertices, dtype=float) for a in self.world.spec.areas]
                                 ).offset(margin_m, round_joins=False)

    def grid_geometry(self, resolution_m: float, margin_m: float = 6.0) -> GridGeometry:
        pts = np.vstack([np.asarray(a.vertices, dtype=float) for a in self.world.spec.areas])
        return GridGeometry.covering(pts.min(axis=0), pts.max(axis=0), resolution_m, margin_m)
