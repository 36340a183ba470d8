"""``Rbpf2D``: a GMapping-style Rao-Blackwellized particle filter as a stage.
``update(record) -> events`` takes ``LaserScan`` and odometry records (``Odometry``, or ``Pose2D``
when the log's own poses are the odometry, as in CARMEN logs); ``finish()`` ends the stream.

Per scan, as GMapping's ``processScan``: every particle moves by a sample of the motion model;
once the odometry has moved ``linearUpdate`` / turned ``angularUpdate`` since the last processed
scan (or ``temporalUpdate`` passed), the scan is processed: each particle's pose is improved by
hill climbing against its own map (the proposal), its log-weight gains the scan's likelihood
there, the weights are normalised, the particles are resampled when ``Neff`` drops below
``resampleThreshold * N``, and the scan is registered in every particle's map. The best
particle is the one with the highest log-likelihood summed over its whole ancestry (GMapping's
``weightSum``; right after resampling all current weights are equal, the sums are not).

Every processed scan yields a ``ParticleSet`` (the seed's ``prtcl.msg``: poses, parent indexes
``p_index``, the scan, ``best_index``) and a ``FilterStep`` with the weights and Neff;
``finish()`` yields the best particle's ``BestTrajectory`` and ``BestGrid``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from eapd.rbpf.beams import usable_beams
from eapd.rbpf.config import RbpfConfig
from eapd.rbpf.events import BestGrid, BestTrajectory, FilterStep, FilterWarning
from eapd.rbpf.history import ParticleHistory
from eapd.rbpf.matcher import Scratch, match_particles
from eapd.rbpf.motion import sample_motion
from eapd.rbpf.render import render_grid
from eapd.rbpf.tiles import TiledMaps
from eapd.rbpf.weights import effective_sample_size, normalized_weights, systematic_resample
from readers.core.geometry import wrap_angle
from readers.core.poses import GapPolicy, PoseSeries
from readers.records import LaserScan, Odometry, ParticleSet

ODOM_WAIT_NS = 1_000_000_000  # a scan waits this long (log time) for odometry covering it
ODOM_MAX_GAP_NS = 1_000_000_000  # odometry samples further apart do not bracket a scan
ODOM_SNAP_NS = 1_000_000  # an odometry sample this close to a scan is its pose
MIN_BEAMS = 10


class Rbpf2D:
    def __init__(self, cfg: RbpfConfig = RbpfConfig(), odometry_type: type = Odometry,
                 odometry_topic: str | None = None, topic: str = "/gmapping_particles",
                 frame_id: str = "map") -> None:
        self.cfg = cfg
        self.odometry_type, self.odometry_topic = odometry_type, odometry_topic
        self.topic, self.frame_id = topic, frame_id
        self.rng = np.random.default_rng(cfg.seed)
        self.odom = PoseSeries(GapPolicy(max_gap_ns=ODOM_MAX_GAP_NS, snap_ns=ODOM_SNAP_NS), name="odometry")
        self.history = ParticleHistory()
        self.maps: TiledMaps | None = None
        self.poses: np.ndarray | None = None  # float64[N, 3]
        n = cfg.particles
        self.log_weights = np.zeros(n)  # since the last resampling (GMapping's weight)
        self.weight_sums = np.zeros(n)  # over the whole ancestry (weightSum)
        self.ranges_m: tuple[float, float] | None = None  # (maxRange, maxUrange)
        self._scratch = Scratch()
        self._pending: deque[LaserScan] = deque()
        self._odo_last: np.ndarray | None = None
        self._linear_m = self._angular_rad = 0.0
        self._last_update_ns: int | None = None
        self._last_scan_ns: int | None = None
        self._laser_count = 0
        self._n_accepted = 0

    # -- stream -----------------------------------------------------------------------------
    def update(self, record) -> list:
        events: list = []
        if isinstance(record, LaserScan):
            events += self._accept(record)
        elif isinstance(record, self.odometry_type) and self.odometry_topic in (None, record.topic):
            pose = record.pose2d() if isinstance(record, Odometry) else record.as_array()
            self.odom.append(record.stamp_ns, pose)
        return events + self._drain(record.stamp_ns)

    def finish(self) -> list:
        events = self._drain(None)
        if self.history.n_generations == 0:
            return events
        best = int(np.argmax(self.weight_sums))
        stamps, poses = self.history.scan_path(best)
        nodes = self.history.node_path(best)
        traj = BestTrajectory(stamps, poses, np.array(self.history.node_stamps_ns, dtype=np.int64), nodes, best)
        return events + [traj, BestGrid(int(traj.node_stamps_ns[-1]), self.best_grid(nodes))]

    def best_grid(self, node_poses: np.ndarray | None = None):
        """The best particle's occupancy grid (or the grid of the given node poses)."""
        if node_poses is None:
            node_poses = self.history.node_path(int(np.argmax(self.weight_sums)))
        max_range, usable = self.ranges_m
        return render_grid(self.history.node_scans, node_poses, self.cfg.delta, max_range, usable,
                           self.cfg.occ_thresh)

    def _accept(self, scan: LaserScan) -> list:
        if self._last_scan_ns is not None and scan.stamp_ns <= self._last_scan_ns:
            return [FilterWarning(scan.stamp_ns, "scan_out_of_order",
                                  f"scan at {scan.stamp_ns} ns is not after the previous one "
                                  f"({self._last_scan_ns} ns); dropped")]
        self._last_scan_ns = scan.stamp_ns
        self._laser_count += 1
        if (self._laser_count - 1) % self.cfg.throttle_scans == 0:
            self._pending.append(scan)
        return []

    def _drain(self, now_ns: int | None) -> list:
        events: list = []
        while self._pending:
            scan = self._pending[0]
            covered = self.odom.covers(scan.stamp_ns)
            if not covered and now_ns is not None and now_ns <= scan.stamp_ns + ODOM_WAIT_NS:
                break
            self._pending.popleft()
            pose = self.odom.get(scan.stamp_ns)
            if pose is None:
                events.append(FilterWarning(scan.stamp_ns, "no_odometry",
                                            f"no odometry at the scan at {scan.stamp_ns} ns "
                                            f"({self.odometry_type.__name__} records cover "
                                            f"{self.odom.first_ns}..{self.odom.last_ns} ns); scan dropped"))
                continue
            events += self._process(scan, pose)
            self.odom.drop_before(scan.stamp_ns)
        return events

    # -- one scan ---------------------------------------------------------------------------
    def _process(self, scan: LaserScan, odom: np.ndarray) -> list:
        first = self.poses is None
        if first:
            self._start(scan, odom)
        else:
            self.poses = sample_motion(self.poses, self._odo_last, odom, self.cfg, self.rng)
            move = odom - self._odo_last
            self._linear_m += float(np.hypot(move[0], move[1]))
            self._angular_rad += abs(float(wrap_angle(move[2])))
        self._odo_last = odom
        if not (first or self._due(scan.stamp_ns)):
            self._add_scan(scan, odom)
            return []
        beams = usable_beams(scan, self.ranges_m[1], self.cfg.lskip)
        if len(beams.match_xy_m) < MIN_BEAMS:
            self._add_scan(scan, odom)
            return [FilterWarning(scan.stamp_ns, "scan_empty",
                                  f"scan at {scan.stamp_ns} ns has {len(beams.match_xy_m)} usable beams "
                                  f"(need {MIN_BEAMS}); not processed")]
        step = self._first_step(scan, beams) if first else self._step(scan, beams)
        self.history.add_generation(scan.stamp_ns, self.poses, step.parents, odom, scan)
        self._add_scan(scan, odom)
        self._linear_m = self._angular_rad = 0.0
        self._last_update_ns = scan.stamp_ns
        best = int(np.argmax(self.weight_sums))
        particles = ParticleSet(self.topic, scan.stamp_ns, scan.log_time_ns, self.frame_id,
                                self.poses.copy(), step.parents.astype(np.int32), scan, best)
        diag = FilterStep(scan.stamp_ns, self._n_accepted - 1, self.history.n_generations - 1, step.weights,
                          step.likelihood, step.score, step.neff, step.resampled, self.weight_sums.copy(), best,
                          self.maps.live_tiles(), self.maps.tile_refs())
        return [particles, diag]

    def _add_scan(self, scan: LaserScan, odom: np.ndarray) -> None:
        self.history.add_scan(scan.stamp_ns, odom)
        self._n_accepted += 1

    def _start(self, scan: LaserScan, odom: np.ndarray) -> None:
        cfg = self.cfg
        self.ranges_m = cfg.ranges_for(scan.range_max_m)
        self.poses = np.tile(odom, (cfg.particles, 1))
        self.maps = TiledMaps(cfg.particles, cfg.delta, odom[:2] + [cfg.xmin, cfg.ymin],
                              odom[:2] + [cfg.xmax, cfg.ymax])

    def _due(self, stamp_ns: int) -> bool:
        cfg = self.cfg
        timer = (cfg.temporalUpdate >= 0 and self._last_update_ns is not None
                 and (stamp_ns - self._last_update_ns) * 1e-9 > cfg.temporalUpdate)
        return self._linear_m >= cfg.linearUpdate or self._angular_rad >= cfg.angularUpdate or timer

    def _first_step(self, scan, beams) -> _Step:
        """All particles start at one pose with one map: register the scan once and share it."""
        n = self.cfg.particles
        valid = np.zeros((n, len(beams.hits_xy_m)), bool)
        valid[0] = True
        self.maps.add_hits(self._world_points(beams.hits_xy_m), valid)
        self.maps.resample(np.zeros(n, np.int64))
        return _Step(np.arange(n), np.full(n, 1.0 / n), np.zeros(n), np.zeros(n), float(n), False)

    def _step(self, scan, beams) -> _Step:
        cfg = self.cfg
        n = cfg.particles
        self.poses, score, lik = match_particles(self.maps, self.poses, beams.match_xy_m, cfg, self._scratch)
        self.log_weights += lik
        self.weight_sums += lik
        w = normalized_weights(self.log_weights, cfg.ogain)
        neff = effective_sample_size(w)
        parents = np.arange(n)
        resampled = neff < cfg.resampleThreshold * n
        if resampled:
            parents = systematic_resample(w, self.rng)
            self.poses = self.poses[parents]
            self.log_weights = np.zeros(n)
            self.weight_sums = self.weight_sums[parents]
            self.maps.resample(parents)
        self.maps.add_hits(self._world_points(beams.hits_xy_m), np.ones((n, len(beams.hits_xy_m)), bool))
        return _Step(parents, w, lik, score, neff, bool(resampled))

    def _world_points(self, xy: np.ndarray) -> np.ndarray:
        """float64[N, M, 2]: the laser-frame points placed at every particle's pose."""
        c, s = np.cos(self.poses[:, 2:3]), np.sin(self.poses[:, 2:3])
        x = self.poses[:, 0:1] + c * xy[:, 0] - s * xy[:, 1]
        y = self.poses[:, 1:2] + s * xy[:, 0] + c * xy[:, 1]
        return np.stack((x, y), axis=-1)

    # -- results ----------------------------------------------------------------------------
    @property
    def best_index(self) -> int:
        return int(np.argmax(self.weight_sums))


@dataclass(frozen=True)
class _Step:
    parents: np.ndarray
    weights: np.ndarray
    likelihood: np.ndarray
    score: np.ndarray
    neff: float
    resampled: bool
