"""``register_cloud_files``: the link-point ICP check over two clouds named on the command line.

A cloud is a PCD/PLY file or ``LOG@SECONDS``: the first cloud of a log at or after that many
seconds of log time from the log's first record (``mapmgr icp``). The stored cloud (A) is the
ICP target, the current one (B) the source, as the Map Manager verifies a link point.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mapmgr.perception.icp import IcpConfig, IcpResult, register_clouds
from readers.core.errors import LogFormatError, TopicError
from readers.open import open_log, topics_of
from readers.pcd import read_cloud
from readers.records import PointCloud


@dataclass(frozen=True)
class CloudRegistration:
    result: IcpResult
    config: IcpConfig

    def to_dict(self) -> dict:
        r = self.result
        return {"T_target_source": r.T_target_source.tolist(),
                "translation_m": r.translation_m().tolist(), "rotation_deg": r.rotation_deg(),
                "fitness_score_m2": r.fitness_score_m2, "inlier_rmse_m": r.inlier_rmse_m,
                "overlap": r.overlap, "prealigned": r.prealigned,
                "icp_fitness_score_thr": self.config.icp_fitness_score_thr, "accepted": r.accepted}


def load_cloud(spec: str, cloud_topic: str | None = None) -> PointCloud:
    """A PCD/PLY file, or ``LOG@SECONDS`` (``cloud_topic``: needed when the log has several)."""
    p = Path(spec)
    if p.exists():
        return read_cloud(p)
    if "@" not in spec:
        raise LogFormatError(f"{spec}: no such file (give a PCD/PLY file or LOG@SECONDS)")
    log_path, _, t = spec.rpartition("@")
    try:
        t_s = float(t)
    except ValueError:
        raise LogFormatError(f"{spec}: '{t}' is not a time in seconds (LOG@SECONDS)") from None
    with open_log(log_path) as log:
        clouds = topics_of(log, PointCloud)
        if cloud_topic is None:
            if len(clouds) != 1:
                raise TopicError(f"{log_path}: {len(clouds)} point-cloud topics "
                                 f"({', '.join(c.name for c in clouds) or 'none'}); pass --cloud-topic")
            cloud_topic = clouds[0].name
        t0 = None
        for rec in log.iter_records([cloud_topic]):
            t0 = rec.log_time_ns if t0 is None else t0
            if rec.log_time_ns - t0 >= t_s * 1e9:
                return rec
    raise LogFormatError(f"{log_path}: no cloud on {cloud_topic} at or after {t_s} s")


def register_cloud_files(stored: str, current: str, cfg: IcpConfig = IcpConfig(), *,
                         cloud_topic: str | None = None) -> CloudRegistration:
    """Register the current cloud to the stored one (both ``load_cloud`` specs)."""
    target = load_cloud(stored, cloud_topic)
    return CloudRegistration(register_clouds(load_cloud(current, cloud_topic), target, cfg), cfg)
