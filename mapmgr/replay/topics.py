"""Which sensors the log has, what the replay reads from each, and what replaces a missing one.

``select_topics`` decides once, before any work, from the log's topic list: each sensor's topic
is chosen by ``readers.open.choose_topic`` (the project's one rule: the user's ``--...-topic``
if given, else a preferred name word, else the only topic of the type). What is missing is
replaced where the Map Manager can do without it, and said so in the ``SensorPlan`` (one
summary, printed by the CLI before the replay starts):

- laser: a LaserScan, or a PointCloud projected to one. Nothing replaces both: an error.
- odometry: the log's own poses on its laser lines (``Pose2D``: a CARMEN log's ``robot_pose``,
  one per scan on the scans' clock; a CARMEN ODOM line's clock may disagree), else an
  ``Odometry`` topic, else ``/tf`` (the odom -> base transform), else none: the SLAM runs
  scan-only (constant-velocity prediction, correlative search at every keyframe).
- front camera: places (candidates, link points) are recognised by the laser instead
  (``laserplaces``: the scan and local submap against the ones stored with the place).
- point cloud: the scan is the cloud (candidates store the scan and local submap).
- depth images (config criteria psnr/ssim) and a front camera (cnn): the configuration
  criterion falls back to ``range``.

What cannot be replaced (no laser; a ``--...-topic`` not in the log; several topics of a type
and no way to choose) is collected, and all of it is one ``ReplayInputError``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mapmgr.config import EffectiveConfig
from mapmgr.replay.errors import ReplayInputError
from readers.core.errors import TopicError
from readers.open import choose_topic
from readers.records import DepthImage, Image, LaserScan, Odometry, PointCloud, Pose2D

DEPTH_CRITERIA = ("psnr", "ssim")
ODOMETRY_SOURCES = ("auto", "odometry", "pose2d", "tf", "none")


@dataclass(frozen=True)
class TopicChoice:
    """The user's explicit topics (None: chosen from the log) and odometry source."""

    scan: str | None = None
    cloud: str | None = None
    odom: str | None = None
    front: str | None = None
    rear: str | None = None
    depth: str | None = None
    odom_source: str = "auto"  # one of ODOMETRY_SOURCES


@dataclass(frozen=True)
class OdometrySource:
    """Where the robot's motion comes from: ``odometry`` (an Odometry topic), ``pose2d`` (a
    Pose2D topic: the log's own poses), ``tf`` (the odom -> base transforms of ``/tf``) or
    ``none`` (the SLAM scan-only)."""

    kind: str
    topic: str | None = None

    @property
    def scan_only(self) -> bool:
        return self.kind == "none"


@dataclass(frozen=True)
class SensorLine:
    """One sensor of the summary: its topic (None: missing) and what the replay does about it."""

    sensor: str
    topic: str | None
    use: str

    def render(self) -> str:
        return f"  {self.sensor:<13} {self.topic or 'missing':<32} {self.use}"


@dataclass(frozen=True)
class SensorPlan:
    """The summary of the sensors: present, missing, and what replaces each missing one."""

    lines: list[SensorLine] = field(default_factory=list)
    criterion: str = "range"  # the configuration criterion that will run
    criterion_fallback: str | None = None  # why the configured one does not (None: it does)

    def render(self) -> str:
        out = ["sensors:"] + [ln.render() for ln in self.lines]
        if self.criterion_fallback:
            out.append(f"  configuration criterion: {self.criterion} ({self.criterion_fallback})")
        return "\n".join(out)

    def to_dict(self) -> dict:
        return {"sensors": [dataclasses.asdict(ln) for ln in self.lines], "criterion": self.criterion,
                "criterion_fallback": self.criterion_fallback}


@dataclass(frozen=True)
class Topics:
    """The topics replayed, and the sensor plan they came from."""

    scan: str | None  # LaserScan for the SLAM (None: the projected cloud)
    cloud: str | None  # PointCloud for the detector, the config choice, candidates, ICP
    odometry: OdometrySource
    front: str | None
    rear: str | None
    depth: str | None
    tf_static: str | None
    plan: SensorPlan = field(default_factory=SensorPlan)

    @property
    def places_by_laser(self) -> bool:
        """No front camera: places are recognised by the laser (scan + local submap)."""
        return self.front is None

    def wanted(self) -> list[str]:
        return list(dict.fromkeys(t for t in (self.scan, self.cloud, self.odometry.topic, self.front, self.rear,
                                              self.depth, self.tf_static) if t))


class _Problems:
    """The unmet requirements, collected so that all of them are named in one message."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    def choose(self, source, record_type, explicit: str | None, option: str, **kw) -> str | None:
        """``choose_topic``, optional: a topic not in the log or an ambiguity is noted, not raised."""
        try:
            return choose_topic(source, record_type, explicit, option, required=True, **kw)
        except TopicError as e:
            if explicit is not None or not str(e).startswith("no "):
                self.messages.append(str(e))
            return None


def select_topics(source, cfg: EffectiveConfig, mode: str, choice: TopicChoice = TopicChoice()) -> Topics:
    """The topics of ``source`` (an open log) to replay and the sensor plan; one ReplayInputError
    naming every unmet requirement."""
    p = _Problems()
    scan = p.choose(source, LaserScan, choice.scan, "--scan-topic")
    cloud = p.choose(source, PointCloud, choice.cloud, "--cloud-topic")
    odometry = _odometry_source(source, choice, p)
    front = p.choose(source, Image, choice.front, "--front-camera-topic", prefer=("front",))
    rear = p.choose(source, Image, choice.rear, "--rear-camera-topic", prefer=("rear", "back"),
                    exclude=(front,) if front else ())
    if rear is not None and rear == front:
        rear = None
    depth = p.choose(source, DepthImage, choice.depth, "--depth-topic")
    names = {t.name for t in source.topics()}
    tf_static = "/tf_static" if "/tf_static" in names else None
    if scan is None and cloud is None:
        p.messages.append(f"no LaserScan or PointCloud topic for the SLAM and the door detector (topics: "
                          f"{', '.join(sorted(names)) or 'none'}): pass --scan-topic or --cloud-topic")
    if p.messages:
        raise ReplayInputError("the log cannot be replayed as asked:\n  - " + "\n  - ".join(p.messages))
    criterion, why = _criterion(cfg.map_manager.config_criterion, front, depth)
    plan = SensorPlan(_lines(cfg, mode, scan, cloud, odometry, front, rear, depth), criterion, why)
    return Topics(scan, cloud, odometry, front, rear, depth if criterion in DEPTH_CRITERIA else None,
                  tf_static, plan)


def _odometry_source(source, choice: TopicChoice, p: _Problems) -> OdometrySource:
    """The first the log has of: Pose2D (robot_pose preferred), Odometry, /tf, none."""
    want = choice.odom_source
    if want not in ODOMETRY_SOURCES:
        p.messages.append(f"--odom-source {want!r}: expected one of {', '.join(ODOMETRY_SOURCES)}")
        return OdometrySource("none")
    if want == "none":
        return OdometrySource("none")
    if choice.odom is not None and _type_of(source, choice.odom) is None:
        p.messages.append(f"--odom-topic {choice.odom!r} is not in the log (topics: "
                          f"{', '.join(sorted(t.name for t in source.topics()))})")
        return OdometrySource("none")
    if want in ("auto", "pose2d"):  # the poses on the laser lines: one per scan, on the scans' clock
        explicit = choice.odom if want == "pose2d" or _type_of(source, choice.odom) == "Pose2D" else None
        t = p.choose(source, Pose2D, explicit, "--odom-topic", prefer=("robot", "odom", "laser"),
                     exclude=("truth", "true"))
        if t is not None:
            return OdometrySource("pose2d", t)
    if want in ("auto", "odometry"):
        explicit = choice.odom if want == "odometry" or _type_of(source, choice.odom) == "Odometry" else None
        t = p.choose(source, Odometry, explicit, "--odom-topic", prefer=("odom",), exclude=("truth",))
        if t is not None:
            return OdometrySource("odometry", t)
    if want in ("auto", "tf"):
        if any(t.name == "/tf" and t.record_type == "Transform" for t in source.topics()):
            return OdometrySource("tf", "/tf")
        if want == "tf":
            p.messages.append("--odom-source tf: the log has no /tf topic")
    if want != "auto" and not p.messages:
        p.messages.append(f"--odom-source {want}: the log has no such odometry (pass --odom-topic, or "
                          f"--odom-source none for the SLAM scan-only)")
    return OdometrySource("none")


def _type_of(source, topic: str | None) -> str | None:
    return next((t.record_type for t in source.topics() if t.name == topic), None) if topic else None


def _criterion(configured: str, front: str | None, depth: str | None) -> tuple[str, str | None]:
    if configured in DEPTH_CRITERIA and depth is None:
        return "range", f"config_criterion {configured} measures depth images and the log has none"
    if configured == "cnn" and front is None:
        return "range", "config_criterion cnn classifies front-camera images and the log has none"
    return configured, None


def _lines(cfg: EffectiveConfig, mode: str, scan, cloud, odo: OdometrySource, front, rear,
           depth) -> list[SensorLine]:
    mm = cfg.map_manager
    laser = ("SLAM, door detector, configuration choice" + ("" if cloud else ", place checks")
             if scan else "the point cloud projected to a scan stands in")
    odo_use = {"odometry": "odometry (Odometry)", "pose2d": "the log's poses (Pose2D) as odometry",
               "tf": "odometry from /tf (odom -> base)",
               "none": "the SLAM runs scan-only (no prediction from odometry)"}[odo.kind]
    cloud_use = ("door detector, candidates, ICP of candidates" if cloud
                 else "the laser scan and local submap are the cloud")
    front_use = ("place recognition by images (then the laser's geometric check)" if front
                 else "places are recognised by the laser (scan + local submap, ICP)")
    if mode == "manual" and not mm.record_imgs_and_pc:
        front_use = "not used (record_imgs_and_pc: false)" if front else "not needed (record_imgs_and_pc: false)"
    rear_use = "rear image of link points" if rear else "link points store no rear image"
    needs_depth = mm.config_criterion in DEPTH_CRITERIA
    depth_use = (("configuration criterion " + mm.config_criterion) if needs_depth else "not used") if depth else (
        "configuration criterion range instead" if needs_depth else "not needed")
    return [SensorLine("laser", scan, laser), SensorLine("odometry", odo.topic, odo_use),
            SensorLine("point cloud", cloud, cloud_use), SensorLine("front camera", front, front_use),
            SensorLine("rear camera", rear, rear_use), SensorLine("depth images", depth, depth_use)]
