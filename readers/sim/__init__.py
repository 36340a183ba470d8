"""The campus simulator: a world file read like a log (``readers/sim/``).

The world file format is documented in ``readers/sim/parse.py`` (areas, doors, obstacles,
people, route, sensors) and shown by ``sample_logs/campus.yaml`` and ``corridor.yaml``;
``readers.sim.examples`` builds small parametrised worlds for tests.

Stable API (what other packages build on, imported from ``readers.sim`` itself; keep it):

``sniff(path) -> bool``
    True for a world file (a YAML mapping with ``areas`` and ``route``); ``readers.open``
    dispatches such files to ``SimReader``.
``SimReader(path, seed=None)``
    ``readers.base.LogReader``: a context manager with ``topics()`` and
    ``iter_records(topics=None)`` yielding the project's records in log-time order, exactly the
    records that reading a log written from it (``mapmgr simulate``) yields, and
    ``record_count()``. Camera images are ``readers.records.JpegImage`` records (an ``Image``
    that also keeps its JPEG bytes, so a log writer stores them unchanged).
``load_world(path) -> World``
    Parse and validate a world file (``WorldError``, a ``MapmgrError``, names the bad element).
``World``
    ``areas`` (ids, kinds), ``area_outlines()`` (id → CCW outline float64[N,2]),
    ``free_space_polygons()`` (per area: outline and obstacle holes), ``area_at(points)``,
    ``doors`` / ``door_pose(id)``, ``bounds_xy``, ``route.pose_at(t_s)`` (true pose),
    ``duration_s``, ``start_ns``, ``circles_at(t_s)`` (obstacles and people), ``sensors``
    (the typed ``SensorsConfig`` of the world file, e.g. ``world.sensors.laser``).
    EAPD's closed loop (``eapd.sim_world.SimRobot``) also reads the parsed file as ``spec``
    (``spec.areas`` with ``id`` and ``vertices``, ``spec.obstacles``, ``spec.route.start`` and
    ``start_yaw_deg``), the wall ``segments`` (``p0``, ``p1``, ``z_min_m``), the
    ``static_circles`` (``center``, ``radius_m``) and each door's ``between``, ``width_m`` and
    ``is_passable``.
``LaserConfig``
    The 2D laser's settings (topic, field of view, noise, mount); ``world.sensors.laser`` is
    the world file's.
``scan_at(world, pose_xyyaw, t_s, config=LaserConfig(), rng=None) -> LaserScan``
    A 2D laser scan from the laser pose (x, y, yaw) in the world frame at time ``t_s`` (s since
    the start, for the people), with the noise model of ``LaserConfig``.
``truth(world)`` / ``truth_path(log)`` / ``write_truth(path, doc)``
    The ground-truth sidecar (``campus.mcap`` → ``campus.truth.json``).

Topics of a simulated log (defaults; see ``readers.sim.config``): ``/velodyne_points``
(PointCloud2: x, y, z, intensity float32, ring uint16), ``/scan`` (LaserScan, optional),
``/front_camera/image_raw/compressed`` and ``/rear_camera/image_raw/compressed`` (JPEG),
``/depth_camera/depth/image_raw`` (16UC1 mm), ``/odom``, ``/tf`` (odom → base_link),
``/tf_static`` (sensor mounts), ``/ground_truth/odom`` (frame ``map`` = the world frame).
"""
from readers.sim.config import LaserConfig, LidarConfig, SensorsConfig
from readers.sim.errors import WorldError
from readers.sim.laser import scan_at
from readers.sim.reader import SimReader, sniff
from readers.sim.truth import truth, truth_path, write_truth
from readers.sim.world import World, load_world

__all__ = ["LaserConfig", "LidarConfig", "SensorsConfig", "SimReader", "World", "WorldError",
           "load_world", "scan_at", "sniff", "truth", "truth_path", "write_truth"]
