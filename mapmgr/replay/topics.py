"""Which topics the replay reads, and the check that the log holds what the chosen mode needs.

Each sensor's topic is chosen by ``readers.open.choose_topic`` (the project's one rule: the
user's ``--...-topic`` if given, else a preferred name word, else the only topic of the type).
All are optional there; what is required depends on the mode and the configuration, and a
missing topic is a ``ReplayInputError`` naming it and the option, before any work:
laser data (a LaserScan, or a PointCloud projected to one) and odometry always, a front camera
for the automated link-point matcher and while ``record_imgs_and_pc`` stores images, a point
cloud while it stores clouds, depth images for the psnr/ssim configuration criteria.
"""
from __future__ import annotations

from dataclasses import dataclass

from mapmgr.config import EffectiveConfig
from mapmgr.replay.errors import ReplayInputError
from readers.open import choose_topic
from readers.records import DepthImage, Image, LaserScan, Odometry, PointCloud

DEPTH_CRITERIA = ("psnr", "ssim")


@dataclass(frozen=True)
class TopicChoice:
    """The user's explicit topics (None: chosen from the log)."""

    scan: str | None = None
    cloud: str | None = None
    odom: str | None = None
    front: str | None = None
    rear: str | None = None
    depth: str | None = None


@dataclass(frozen=True)
class Topics:
    """The topics replayed."""

    scan: str | None  # LaserScan for the SLAM (None: the projected cloud)
    cloud: str | None  # PointCloud for the detector, the config choice, candidates, ICP
    odom: str | None
    front: str | None
    rear: str | None
    depth: str | None
    tf_static: str | None

    def wanted(self) -> list[str]:
        return [t for t in (self.scan, self.cloud, self.odom, self.front, self.rear, self.depth,
                            self.tf_static) if t]


def select_topics(source, cfg: EffectiveConfig, mode: str, choice: TopicChoice = TopicChoice()) -> Topics:
    """The topics of ``source`` (an open log) to replay; ReplayInputError when a need is unmet."""
    scan = choose_topic(source, LaserScan, choice.scan, "--scan-topic", required=False)
    cloud = choose_topic(source, PointCloud, choice.cloud, "--cloud-topic", required=False)
    odom = choose_topic(source, Odometry, choice.odom, "--odom-topic", prefer=("odom",), exclude=("truth",),
                        required=False)
    front = choose_topic(source, Image, choice.front, "--front-camera-topic", prefer=("front",), required=False)
    rear = _rear_camera(source, front, choice.rear)
    depth = choose_topic(source, DepthImage, choice.depth, "--depth-topic", required=False)
    names = {t.name for t in source.topics()}
    tf_static = "/tf_static" if "/tf_static" in names else None
    _check_needs(", ".join(sorted(names)) or "none", cfg, mode, scan, cloud, odom, front, depth)
    depth_needed = cfg.map_manager.config_criterion in DEPTH_CRITERIA
    return Topics(scan, cloud, odom, front, rear, depth if depth_needed else None, tf_static)


def _rear_camera(source, front: str | None, explicit: str | None) -> str | None:
    """The rear camera: an Image topic other than the front one, "rear" or "back" preferred."""
    return choose_topic(source, Image, explicit, "--rear-camera-topic", prefer=("rear", "back"),
                        exclude=(front,) if front else (), required=False)


def _check_needs(present: str, cfg: EffectiveConfig, mode: str, scan, cloud, odom, front, depth) -> None:
    mm = cfg.map_manager
    if scan is None and cloud is None:
        raise ReplayInputError(f"no LaserScan or PointCloud topic for the SLAM and the door detector "
                               f"(topics: {present}); pass --scan-topic or --cloud-topic")
    if mode == "automated" and front is None:
        raise ReplayInputError(f"no front camera topic (Image) in the log (topics: {present}); the automated "
                               f"link-point matcher needs one: pass --front-camera-topic, or map with "
                               f"--manual FILE")
    if mm.record_imgs_and_pc and cloud is None:
        raise ReplayInputError(f"no point cloud topic (PointCloud) in the log (topics: {present}); "
                               f"record_imgs_and_pc stores a cloud at every candidate: pass --cloud-topic, "
                               f"or set record_imgs_and_pc: false in --config")
    if mm.record_imgs_and_pc and front is None:
        raise ReplayInputError(f"no front camera topic (Image) in the log (topics: {present}); "
                               f"record_imgs_and_pc stores camera images at link points: pass "
                               f"--front-camera-topic, or set record_imgs_and_pc: false in --config")
    if mm.config_criterion in DEPTH_CRITERIA and depth is None:
        raise ReplayInputError(f"no depth image topic in the log (topics: {present}); config_criterion "
                               f"{mm.config_criterion} measures depth-image noise: pass --depth-topic, or "
                               f"set config_criterion: range in --config")
    if odom is None:
        raise ReplayInputError(f"no odometry topic in the log (topics: {present}); the SLAM and the "
                               f"tracker need it: pass --odom-topic")
