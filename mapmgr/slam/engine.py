"""``Slam2D``: the SLAM stage. ``update(record) -> events`` for LaserScan and odometry records
(``Odometry``, or ``Pose2D`` when the log's own poses are the odometry), ``finish()`` at the end.

Front end: every scan is matched against the older active submap, from the odometry
prediction (Gauss-Newton only), or with a correlative search first at keyframes, when there
is no trustworthy odometry, and when the odometry's turn disagrees with the constant-velocity
prediction (odometry lagging the laser in turns; the yaw window then covers both). Keyframes
(motion thresholds) become graph nodes joined by the front end's relative poses; loop closures
come from ``LoopCloser``. Non-keyframe scans hang from their keyframe by the front-end relative
pose, so the optimised pose of every scan is ``T_keyframe ⊕ rel``; ``finish()`` then smooths
every scan's pose with the scan-to-scan chain (``ScanChain``) and reports the result as
``ScanRefined`` events (same keyframe, new ``rel``).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mapmgr.slam.config import SlamConfig
from mapmgr.slam.degeneracy import keep_prediction_along, probe
from mapmgr.slam.errors import SlamError
from mapmgr.slam.events import InputWarning, KeyframeAdded, ScanPosed, ScanRefined
from mapmgr.slam.graph import Constraint, PoseGraph, odometry_cov
from mapmgr.slam.loop_closure import LoopCloser
from mapmgr.slam.motion_filter import interpolate_poses, is_filtered
from mapmgr.slam.scan_matcher import SearchLevels, correlative_search, refine
from mapmgr.slam.odometry import OdometryBuffer, OdometryCalibration
from mapmgr.slam.scan_points import densify_polyline, deskew_xy, voxel_downsample
from mapmgr.slam.smoothing import ScanChain
from mapmgr.slam.submaps import SubmapSet
from readers.core.geometry import se2_between, se2_compose, se2_transform_points
from readers.core.scan import hits_xy
from readers.records import LaserScan, Odometry, Pose2D

MIN_POINTS = 10


def _subsample(pts: np.ndarray, n: int) -> np.ndarray:
    return pts if len(pts) <= n else pts[np.linspace(0, len(pts) - 1, n).astype(int)]


@dataclass
class Keyframe:
    node_id: int
    stamp_ns: int
    scan_index: int
    local_pose: np.ndarray
    pts_xy: np.ndarray  # downsampled hits, scan frame


class Slam2D:
    def __init__(self, cfg: SlamConfig, odometry_type: type | None = Odometry,
                 first_node_id: int = 0, initial_global=None):
        self.cfg = cfg
        self.odometry_type = odometry_type
        self.odom = OdometryBuffer(cfg.odometry)
        self.graph = PoseGraph(cfg.graph, cfg.loop_closure)
        self.submaps = SubmapSet(cfg.submaps, cfg.matcher)
        self.loops = LoopCloser(cfg, self.graph, self.submaps)
        self.keyframes: list[Keyframe] = []
        self._next_node = first_node_id
        self._initial_global = None if initial_global is None else np.asarray(initial_global, dtype=np.float64)
        self._pending: deque[tuple[int, LaserScan]] = deque()
        self._n_scans = 0
        self._last_stamp_ns: int | None = None
        self._last_local: np.ndarray | None = None
        self._last_velocity = np.zeros(3)  # per second, scan-only mode
        self._last_scan_ns: int | None = None
        self._front_levels: tuple[int, int, SearchLevels] | None = None
        self._odom_rel: np.ndarray | None = None
        self._jump_alternative = np.zeros(3)
        self._kf_motion = np.zeros(3)  # predicted motion since the last keyframe (window growth)
        self.calibration = OdometryCalibration(cfg.odometry)
        self.chain = ScanChain(cfg.smoothing)
        self._posed: list[ScanPosed] = []  # every posed scan, for the final smoothing
        self._tail: tuple[int, LaserScan] | None = None  # the last scan the motion filter left out
        self.n_degenerate = 0  # matches whose position along a direction came from the odometry
        # scan index -> its global pose as the SLAM had it when the scan was posed (a keyframe's
        # before its own loop closures): what a map built live places it at (eapd --refine auto)
        self.online_poses: dict[int, np.ndarray] = {}
        self._kf_pose_before_closure: np.ndarray | None = None

    # -- stream -------------------------------------------------------------------------
    def update(self, record) -> list:
        events: list = []
        if isinstance(record, LaserScan):
            if self._last_stamp_ns is not None and record.stamp_ns <= self._last_stamp_ns:
                events.append(InputWarning(record.log_time_ns, "scan_out_of_order",
                                           f"scan at {record.stamp_ns} ns is not after the previous "
                                           f"one ({self._last_stamp_ns} ns); dropped"))
            else:
                self._last_stamp_ns = record.stamp_ns
                self._pending.append((self._n_scans, record))
                self._n_scans += 1
        elif self.odometry_type is not None and isinstance(record, self.odometry_type):
            self.odom.series.append(record.stamp_ns, record.pose2d() if isinstance(record, Odometry)
                                    else record.as_array())
        events += self._drain(record.stamp_ns)
        return events

    def finish(self) -> list:
        events = self._drain(None)
        events += self._match_unmatched_tail()
        if self.cfg.graph.final_batch and self.graph.n_nodes > 1:
            self.graph.optimize_batch()
        return events + self._smoothed()

    def _match_unmatched_tail(self) -> list:
        """The last scan matched after all when the motion filter left it out: the scans after
        the last matched one would otherwise keep their prediction. It hangs from the keyframe
        its ``ScanPosed`` named (no keyframe is added), and ``_smoothed`` reports its pose."""
        if not self._posed or self._posed[-1].matched or self._tail is None:
            return []
        idx, scan = self._tail
        old = self._posed.pop()
        events = self._process(idx, scan, final=True)
        if not self._posed or self._posed[-1].scan_index != idx:
            self._posed.append(old)  # it could not be matched (too few beams): keep the prediction
        return [e for e in events if not isinstance(e, ScanPosed)]

    def _smoothed(self) -> list:
        """``ScanRefined`` for every posed scan after the scan-chain batch, with the scans the
        motion filter left unmatched between their matched neighbours (none when neither)."""
        matched = np.array([p.matched for p in self._posed], dtype=bool)
        smooth = self.cfg.smoothing.enabled and bool(self.chain.edges)
        if not smooth and matched.all():
            return []
        kf = self.graph.poses()
        base = np.array([kf[p.keyframe] for p in self._posed])
        poses = se2_compose(base, np.array([p.rel for p in self._posed]))
        if smooth:
            poses[matched] = self.chain.smooth(poses[matched])
        if not matched.all():
            poses = interpolate_poses(np.array([p.stamp_ns for p in self._posed]), poses, matched)
        rel = se2_between(base, poses)
        return [ScanRefined(p.log_time_ns, p.scan_index, p.stamp_ns, p.keyframe, r)
                for p, r in zip(self._posed, rel)]

    def _drain(self, now_ns: int | None) -> list:
        events: list = []
        wait_ns = int(self.cfg.odometry.max_gap_s * 1e9)
        while self._pending:
            idx, scan = self._pending[0]
            latest = self.odom.series.last_ns
            ready = (now_ns is None or self.odometry_type is None
                     or (latest is not None and latest >= scan.stamp_ns)
                     or now_ns > scan.stamp_ns + wait_ns)
            if not ready:
                break
            self._pending.popleft()
            events += self._process(idx, scan)
        return events

    # -- one scan -----------------------------------------------------------------------
    def _predict(self, scan: LaserScan, events: list) -> tuple[np.ndarray, str]:
        """Predicted local pose and how far to trust it: "odom", "jump" or "none"."""
        if self._last_local is None:  # the map frame starts at the first odometry pose
            if self._initial_global is not None:
                return self._initial_global.copy(), "none"
            first = self.odom.series.get(scan.stamp_ns) if self.odometry_type is not None else None
            return (np.zeros(3) if first is None else first), "odom"
        rel, why = (None, None)
        if self.odometry_type is not None:
            rel, why = self.odom.motion(self._last_scan_ns, scan.stamp_ns)
            if why is not None and len(self.odom.series):
                events.append(InputWarning(scan.log_time_ns, why,
                                           f"{why.replace('_', ' ')} before scan at {scan.stamp_ns} ns; "
                                           "searching a wider window"))
        if rel is None:
            dt = (scan.stamp_ns - self._last_scan_ns) * 1e-9
            self._odom_rel = None
            return se2_compose(self._last_local, self._last_velocity * min(dt, 1.0)), "none"
        self._odom_rel = rel if why is None else None
        if why is not None:  # a stall caught up at once, or a jump of the odometry frame
            dt = (scan.stamp_ns - self._last_scan_ns) * 1e-9
            self._jump_alternative = se2_compose(self._last_local, self._last_velocity * min(dt, 1.0))
        return se2_compose(self._last_local, self.calibration.apply(rel)), "odom" if why is None else "jump"

    def _process(self, idx: int, scan: LaserScan, final: bool = False) -> list:
        """Match ``scan`` (unless the motion filter leaves it out) and pose it; ``final``: the
        unmatched last scan, matched at ``finish()`` without becoming a keyframe."""
        unmatched = None if final else self._unmatched(idx, scan)
        if unmatched is not None:
            self._tail = (idx, scan)
            return unmatched
        events: list = []
        hits = hits_xy(scan, self.cfg.scan_filter.min_range_m, self.cfg.scan_filter.max_range_m)
        sweep_s = self.cfg.scan_filter.deskew_sweep_s
        if sweep_s and self._last_local is not None:  # motion during the sweep: constant velocity
            a1 = scan.angle_min_rad + scan.angle_increment_rad * (scan.n_beams - 1)
            hits = deskew_xy(hits, self._last_velocity, sweep_s, scan.angle_min_rad, a1)
        pts = voxel_downsample(hits, self.cfg.scan_filter.voxel_m)
        if len(pts) < MIN_POINTS:
            events.append(InputWarning(scan.log_time_ns, "scan_empty",
                                       f"scan at {scan.stamp_ns} ns has {len(pts)} usable beams "
                                       f"(need {MIN_POINTS}); skipped"))
            return events
        guess, trust = self._predict(scan, events)
        local, score = self._match(scan, pts, guess, trust, events)
        if trust == "jump":  # odometry jumped: also try the constant-velocity prediction
            alt, alt_score = self._match(scan, pts, self._jump_alternative, "none", [])
            if alt_score > score:
                local, score = alt, alt_score
        if self._odom_rel is not None and self._last_local is not None and score >= self.cfg.matcher.min_score:
            self.calibration.observe(self._odom_rel, se2_between(self._last_local, local))
        step = None if self._last_local is None else se2_between(self._last_local, local)
        if step is not None and self._last_scan_ns is not None:
            dt = max((scan.stamp_ns - self._last_scan_ns) * 1e-9, 1e-3)
            self._last_velocity = step / dt
        self.chain.add(scan.stamp_ns, hits, pts, step)
        self._last_local, self._last_scan_ns = local, scan.stamp_ns
        self.odom.series.drop_before(scan.stamp_ns)
        self._kf_pose_before_closure = None
        if not final and self._is_keyframe(scan, local):
            events += self._add_keyframe(idx, scan, local, pts, hits)
        kf = self.keyframes[-1]
        posed = ScanPosed(scan.log_time_ns, idx, scan.stamp_ns, kf.node_id, se2_between(kf.local_pose, local),
                          score)
        base = self._kf_pose_before_closure
        self.online_poses[idx] = se2_compose(self.graph.pose(kf.node_id) if base is None else base, posed.rel)
        self._posed.append(posed)
        events.append(posed)
        return events

    def _unmatched(self, idx: int, scan: LaserScan) -> list | None:
        """The events of ``scan`` posed by its prediction, when the motion filter leaves it
        unmatched (``mapmgr.slam.motion_filter``); None when it is to be matched."""
        mf = self.cfg.motion_filter
        if self._last_local is None or not self.keyframes:
            return None
        dt_s = (scan.stamp_ns - self._last_scan_ns) * 1e-9
        if not (dt_s < mf.min_interval_s or (mf.max_distance_m > 0.0 and dt_s < mf.max_time_s)):
            return None
        events: list = []
        guess, trust = self._predict(scan, events)
        if trust == "jump" or not is_filtered(mf, dt_s, se2_between(self._last_local, guess)):
            return None  # matched: _process predicts again, its warnings are its own
        kf = self.keyframes[-1]
        posed = ScanPosed(scan.log_time_ns, idx, scan.stamp_ns, kf.node_id, se2_between(kf.local_pose, guess),
                          float("nan"), matched=False)
        self.online_poses[idx] = se2_compose(self.graph.pose(kf.node_id), posed.rel)
        self._posed.append(posed)
        return events + [posed]

    def _is_keyframe(self, scan: LaserScan, local: np.ndarray) -> bool:
        if not self.keyframes:
            return True
        kc = self.cfg.keyframes
        kf = self.keyframes[-1]
        rel = se2_between(kf.local_pose, local)
        return (np.hypot(rel[0], rel[1]) >= kc.min_translation_m
                or abs(rel[2]) >= np.deg2rad(kc.min_rotation_deg)
                or (scan.stamp_ns - kf.stamp_ns) * 1e-9 >= kc.max_interval_s)

    def _match(self, scan, pts, guess, trust, events) -> tuple[np.ndarray, float]:
        target = self.submaps.matching_target()
        if target is None:
            return guess, 1.0
        disagree = self._velocity_disagreement(scan, guess, trust)
        searched = (trust != "odom" or self._would_be_keyframe(guess)
                    or disagree > np.deg2rad(self.cfg.matcher.velocity_disagreement_deg))
        age_s = np.inf if self._last_scan_ns is None else (scan.stamp_ns - self._last_scan_ns) * 1e-9
        pre = self._search(pts, guess, trust, target, disagree, age_s) if searched else guess
        res = self._refine(target, pts, pre, trust)
        if not searched and self._moved_far(guess, res.pose):
            # refinement alone moved far from the prediction: check with a correlative search
            res = self._refine(target, pts, self._search(pts, guess, trust, target, disagree, age_s), trust)
        if res.score < self.cfg.matcher.min_score:
            events.append(InputWarning(scan.log_time_ns, "low_match_score",
                                       f"scan at {scan.stamp_ns} ns matched with score {res.score:.2f} "
                                       f"< {self.cfg.matcher.min_score}; keeping the prediction"))
            return guess, res.score
        return self._undegenerate(target, pts, res.pose, guess, trust), res.score

    def _undegenerate(self, target, pts, pose, guess, trust) -> np.ndarray:
        """``pose``, with the odometry prediction's position along a direction the scan does
        not fix (``mapmgr.slam.degeneracy``: a corridor's axis)."""
        mc = self.cfg.matcher
        if trust != "odom" or mc.degenerate_window_m <= 0.0:
            return pose
        d = probe(target.field, pts, pose, mc.degenerate_window_m, mc.resolution_m, mc.degenerate_score_drop)
        if not d.degenerate:
            return pose
        # a weak match that agrees with the odometry still corrects its drift (scale error along
        # a corridor); one that contradicts it by more than the odometry's error is not used
        step_m = float(np.hypot(*se2_between(self._last_local, guess)[:2])) if self._last_local is not None else 0.0
        along_m = abs(float(d.direction_xy @ (np.asarray(guess[:2]) - pose[:2])))
        if along_m <= mc.degenerate_gate_m + mc.degenerate_gate_per_m * step_m:
            return pose
        self.n_degenerate += 1
        return keep_prediction_along(pose, guess, d.direction_xy)

    def _velocity_disagreement(self, scan, guess, trust) -> float:
        """|yaw| between the odometry prediction and the constant-velocity one (matched motion of
        the previous step): odometry that lags or leads the laser in turns (CSAIL) shows here."""
        if trust != "odom" or self._last_scan_ns is None:
            return 0.0
        dt = min((scan.stamp_ns - self._last_scan_ns) * 1e-9, 1.0)
        cv = se2_compose(self._last_local, self._last_velocity * dt)
        return abs(float(se2_between(guess, cv)[2]))

    def _search(self, pts, guess, trust, target, disagree: float, age_s: float) -> np.ndarray:
        """The correlative search around ``guess``; without odometry its window grows with the
        age of the constant-velocity prediction (``no_odometry_full_window_s``)."""
        mc = self.cfg.matcher
        step = se2_between(self._last_local, guess)
        wxy = mc.search_xy_m + mc.search_xy_per_m * float(np.hypot(step[0], step[1]))
        wyaw = (np.deg2rad(mc.search_yaw_deg) + mc.search_yaw_per_rad * abs(float(step[2]))
                + mc.search_yaw_per_disagreement * disagree)
        if trust != "odom":
            part = min(1.0, age_s / mc.no_odometry_full_window_s) if mc.no_odometry_full_window_s > 0 else 1.0
            wxy = max(wxy, mc.no_odometry_search_xy_m * part)
            wyaw = max(wyaw, np.deg2rad(mc.no_odometry_search_yaw_deg) * part)
        lv = self._front_search_levels(target, wxy)
        sp = ((mc.search_prior_forward_m, mc.search_prior_lateral_m, mc.search_prior_yaw_rad)
              if mc.use_prior and trust == "odom" else None)
        pre, _ = correlative_search(lv, _subsample(pts, mc.max_search_points), guess, wxy, wyaw,
                                    np.deg2rad(mc.yaw_step_deg), prior_sigmas=sp)
        return pre

    def _refine(self, target, pts, start, trust):
        mc = self.cfg.matcher
        prior = (mc.prior_forward_m, mc.prior_lateral_m, mc.prior_yaw_rad) if mc.use_prior and trust == "odom" else None
        return refine(target.field, pts, start, mc.refine_iterations, prior_sigmas=prior)

    def _moved_far(self, a, b) -> bool:
        mc = self.cfg.matcher
        d = se2_between(a, b)
        return bool(np.hypot(d[0], d[1]) > mc.refine_max_shift_m or abs(d[2]) > np.deg2rad(mc.refine_max_turn_deg))

    def _would_be_keyframe(self, guess) -> bool:
        if not self.keyframes:
            return True
        kc = self.cfg.keyframes
        rel = se2_between(self.keyframes[-1].local_pose, guess)
        return np.hypot(rel[0], rel[1]) >= kc.min_translation_m or abs(rel[2]) >= np.deg2rad(kc.min_rotation_deg)

    def _front_search_levels(self, target, window_m: float) -> SearchLevels:
        """The max-filtered levels of the target, padded for at least the no-odometry window:
        windows that shrink and grow with the prediction's age reuse one build per target."""
        mc = self.cfg.matcher
        pad = int(np.ceil(max(window_m, mc.no_odometry_search_xy_m) / mc.resolution_m)) + 1
        key = (target.submap_id, target.n_keyframes, pad)
        if self._front_levels is None or self._front_levels[:3] != key:
            self._front_levels = (*key, SearchLevels(target.field, self.cfg.matcher.bnb_levels, pad))
        return self._front_levels[3]

    def _add_keyframe(self, idx, scan, local, pts, hits) -> list:
        node = self._next_node
        self._next_node += 1
        events: list = [KeyframeAdded(scan.log_time_ns, node, scan.stamp_ns, idx)]
        if self.keyframes:
            prev = self.keyframes[-1]
            rel = se2_between(prev.local_pose, local)
            self.graph.add_node(node, se2_compose(self.graph.pose(prev.node_id), rel))
            self.graph.add_constraint(Constraint(prev.node_id, node, "odometry", rel,
                                                 odometry_cov(rel, self.cfg.graph)))
        else:
            self.graph.add_node(node, local if self._initial_global is None else self._initial_global)
            if getattr(self, "_seed_prior", None) is not None:
                self.graph.add_constraint(Constraint(node, node, "prior", self._seed_start, self._seed_prior))
        self.graph.update()
        kf = Keyframe(node, scan.stamp_ns, idx, local.copy(), pts)
        self.keyframes.append(kf)
        sc = self.cfg.submaps
        near = hits[np.hypot(hits[:, 0], hits[:, 1]) <= sc.insert_max_range_m]
        dense = densify_polyline(near, sc.densify_step_m, sc.densify_max_gap_m)
        self.submaps.insert(node, local, se2_transform_points(local, dense))
        self._kf_pose_before_closure = self.graph.pose(node)
        events += self.loops.maybe_close(kf, scan.log_time_ns)
        return events

    # -- an old map to extend ---------------------------------------------------------------
    def seed_from_map(self, stored, start_pose=None, start_sigmas=(1.0, 1.0, 0.2)) -> dict[int, int]:
        """Load a stored map's keyframes, scans and constraints before the first record, so the
        new run extends it ("mapping on an old map"): its submaps become loop-closure targets,
        and the new trajectory starts at ``start_pose`` (default: the map's last pose), tied to
        the old graph by a weak prior until a loop closure connects them. Returns the mapping
        from stored node ids to graph node ids."""
        if self.keyframes or self._n_scans:
            raise SlamError("seed_from_map must be called before the first record")
        ids = {}
        kf_idx = np.flatnonzero(stored.is_keyframe)
        for k in kf_idx:
            node = self._next_node
            self._next_node += 1
            ids[int(stored.node_ids[k])] = node
            pose = stored.poses[k]
            self.graph.add_node(node, pose)
            hits = hits_xy(stored.scans[k], self.cfg.scan_filter.min_range_m, self.cfg.scan_filter.max_range_m)
            pts = voxel_downsample(hits, self.cfg.scan_filter.voxel_m)
            self.keyframes.append(Keyframe(node, int(stored.stamps_ns[k]), -1, pose.copy(), pts))
            sc = self.cfg.submaps
            near = hits[np.hypot(hits[:, 0], hits[:, 1]) <= sc.insert_max_range_m]
            dense = densify_polyline(near, sc.densify_step_m, sc.densify_max_gap_m)
            self.submaps.insert(node, pose, se2_transform_points(pose, dense))
        for c in stored.constraints:
            if c.kind != "prior" and c.accepted and c.i in ids and c.j in ids:
                self.graph.add_constraint(Constraint(ids[c.i], ids[c.j], c.kind, c.rel, c.cov, True, c.score))
        self.graph.update()
        for sm in self.submaps.active():
            sm.finished = True
            sm.field.compact()
        self._seed_keyframes = len(self.keyframes)
        start = stored.poses[-1] if start_pose is None else np.asarray(start_pose, dtype=np.float64)
        self._initial_global = start
        self._seed_prior = np.diag(np.square(start_sigmas))
        self._seed_start = start
        self.keyframes_seeded = list(self.keyframes)
        self.keyframes = []
        return ids

    # -- results ------------------------------------------------------------------------
    def keyframe_poses(self) -> dict[int, np.ndarray]:
        return self.graph.poses()
