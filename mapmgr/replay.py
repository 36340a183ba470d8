"""``replay(logs, workspace, ...)``: the Map Manager end to end over recorded logs.

The loop pulls one time-ordered record stream (``readers.open.open_log``; a manual commands
file is merged into it by log time) and dispatches each record by type to the stages that want
it (``mapmgr.replay_engine``): the environment detector (point cloud, or scan), the
configuration chooser, the per-map SLAM (laser scans and odometry), the place check (front
camera) and the global tracker. Their events drive the state machine, whose actions change the
topology and the workspace: one store transaction per event. Time is log time only.

Before any work the log is checked for the topics the chosen mode needs (a front camera for the
automated matcher, a point cloud while ``record_imgs_and_pc`` is on, laser data and odometry);
a missing one is a ``ReplayInputError`` naming the topic and the option. ``--resume`` replays the
same log again without writing until it has passed the workspace's last committed event (every
event must come out identical, else the resume is refused), then continues writing.
"""
from __future__ import annotations

import dataclasses
import heapq
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from mapmgr import config as mmconfig
from mapmgr.config import load_config
from mapmgr.store import OptimisationRow
from readers.core.errors import MapmgrError
from readers.records import Record

class ReplayError(MapmgrError):
    """The replay cannot run as asked (resume mismatch, unknown map, ...)."""


class ReplayInputError(ReplayError):
    """The log lacks what the chosen mode needs; raised before any work."""


# --- topics ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Topics:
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


@dataclass(frozen=True)
class TopicChoice:
    scan: str | None = None
    cloud: str | None = None
    odom: str | None = None
    front: str | None = None
    rear: str | None = None
    depth: str | None = None


def _by_type(infos) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for t in infos:
        out.setdefault(t.record_type or "", []).append(t.name)
    return out


def _pick(names: list[str], explicit: str | None, kind: str, option: str, prefer=()) -> str | None:
    if explicit is not None:
        if explicit not in names:
            raise ReplayInputError(f"topic {explicit!r} is not a {kind} topic of the log; {kind} topics "
                                   f"present: {', '.join(names) or 'none'} — pass {option}")
        return explicit
    for word in prefer:
        hit = [n for n in names if word in n]
        if len(hit) == 1:
            return hit[0]
    return names[0] if len(names) == 1 else None


def select_topics(infos, cfg: mmconfig.EffectiveConfig, mode: str, choice: TopicChoice = TopicChoice()) -> Topics:
    """The topics to replay; ReplayInputError (naming topic and option) when a need is unmet."""
    by = _by_type(infos)
    present = ", ".join(sorted(t.name for t in infos)) or "none"
    scans, clouds = by.get("LaserScan", []), by.get("PointCloud", [])
    odoms = [n for n in by.get("Odometry", []) if "ground_truth" not in n and "truth" not in n]
    images = by.get("Image", [])
    scan = _pick(scans, choice.scan, "LaserScan", "--scan-topic")
    cloud = _pick(clouds, choice.cloud, "PointCloud", "--cloud-topic")
    odom = _pick(odoms, choice.odom, "Odometry", "--odom-topic", prefer=("/odom",))
    front = _pick(images, choice.front, "Image", "--front-camera-topic", prefer=("front",))
    rear = _pick([n for n in images if n != front], choice.rear, "Image", "--rear-camera-topic",
                 prefer=("rear", "back"))
    depth = _pick(by.get("DepthImage", []), choice.depth, "DepthImage", "--depth-topic")
    tf_static = "/tf_static" if "/tf_static" in {t.name for t in infos} else None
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
    if mm.config_criterion in ("psnr", "ssim") and depth is None:
        raise ReplayInputError(f"no depth image topic in the log (topics: {present}); config_criterion "
                               f"{mm.config_criterion} measures depth-image noise: pass --depth-topic, or "
                               f"set config_criterion: range in --config")
    if odom is None:
        raise ReplayInputError(f"no odometry topic in the log (topics: {present}); the SLAM and the "
                               f"tracker need it: pass --odom-topic")
    return Topics(scan, cloud, odom, front, rear, depth if mm.config_criterion in ("psnr", "ssim") else None,
                  tf_static)


# --- options and result ---------------------------------------------------------------------
@dataclass(frozen=True)
class ReplayOptions:
    mode: str = "automated"  # or "manual" (with commands_file)
    commands_file: Path | None = None
    on_map: int | None = None
    resume: bool = False
    force: bool = False
    topics: TopicChoice = TopicChoice()


@dataclass
class ReplayResult:
    workspace: Path
    logs: list[str]
    mode: str
    run_id: int
    n_records: int
    log_duration_s: float
    maps: list[dict]  # map_id, profile
    link_points: int
    candidates_open: int
    loop_closures: int
    configurations: list[dict]  # per ConfigChosen: map_id, profile, criterion, value, threshold
    optimisations: list[OptimisationRow]
    events_written: int
    events_skipped: int  # already committed (resume)
    stage_s: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    ignored_triggers: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["workspace"] = str(self.workspace)
        return d


def iter_with_commands(records, commands: Sequence[Record]):
    """The log's records and the commands file's, merged by log time (log first on ties)."""
    if not commands:
        return iter(records)
    return heapq.merge(records, commands, key=lambda r: r.log_time_ns)


def replay(logs: Sequence[str | Path], workspace: str | Path, *, config: mmconfig.EffectiveConfig | None = None,
           options: ReplayOptions = ReplayOptions(),
           progress: Callable[[Record], None] | None = None) -> ReplayResult:
    """Replay ``logs`` into ``workspace``; see the module docstring."""
    from mapmgr.replay_engine import run
    cfg = config if config is not None else load_config()
    if options.mode not in ("automated", "manual"):
        raise ReplayError(f"mode must be automated or manual, got {options.mode!r}")
    if options.mode == "manual" and options.commands_file is None:
        raise ReplayError("manual mapping (mode: manual) needs a commands file with the service calls: "
                          "pass --manual FILE")
    return run([str(p) for p in logs], Path(workspace), cfg, options, progress)
