# The suite over the real data beside the checkout (../shared/data, not part of the repository:
# see its README.md for what each file is). Paths are relative to this file, so the suite runs from
# any working folder of a checkout that has ../shared/data beside it; without it, `mapmgr eval suite`
# lists every missing file and exits 2 (tests/test_eval_suite_real.py skips then).
# Run: mapmgr eval suite sample_logs/suite-real.yml --workers 2 --json real.json --junit real.xml
name: real-data
cases:
  # MIT CSAIL, raw odometry: mapmgr's 2D SLAM against the 1172 Kuemmerle relations
  # (issue 4's targets: 0.030 m, 0.35 deg; Cartographer published 0.0319 m, 0.369 deg).
  - name: csail-slam-relations
    log: ../../shared/data/carmen/mit-csail.clf
    pipeline: slam
    metrics:
      relations:
        file: ../../shared/data/carmen/mit-csail.relations
        min: {n_used: 1172}
        max: {cartographer.trans_mean_m: 0.030, cartographer.rot_mean_deg: 0.35,
              metric_evaluator.trans_mean_m: 0.030}
  # ACES: the log's GMapping-corrected poses against the ACES relations (time offset 70.18 s)
  - name: aces-log-poses-relations
    log: ../../shared/data/carmen/aces-corrected.log.gz
    pipeline: slam
    pose_source: log
    metrics:
      relations:
        file: ../../shared/data/carmen/aces.relations
        offset_s: 70.18
        max: {cartographer.trans_mean_m: 0.1}
  # FR079: door passages against the hand-labelled crossings (26 clear, 11 ambiguous = don't care).
  # The bounds are a regression floor, not the aim (issue 11's aim: precision and recall 0.9,
  # median time error 0.5 s). The detector with the see_through rule (an opaque wall beyond each
  # jamb) finds 22 of the 26 crossings with 3 false passages (recall 0.846, precision 0.880,
  # median time error 0.091 s; before it, 0.885 / 0.697); the floor sits just under that.
  # Raise it as the detector improves.
  - name: fr079-doors
    log: ../../shared/data/carmen/freiburg-079-corrected.log.gz
    pipeline: detect
    truth: {doors: ../../shared/data/carmen/freiburg-079.doors.yaml}
    metrics:
      doors: {min: {recall: 0.84, precision: 0.86, n_clear: 26}, max: {median_time_error_s: 0.5}}
  # EAPD polygon maps from the corrected poses: the compact binary at least 20x smaller than an
  # 8-bit grid of the same extent, and its free space agreeing with the grid of the same scans
  - name: aces-polygon-map
    log: ../../shared/data/carmen/aces-corrected.log.gz
    pipeline: eapd build
    pose_source: log
    metrics:
      polygon_map: {min: {size_ratio: 20, grid_iou: 0.9, scans_integrated: 440}}
  - name: fr079-polygon-map
    log: ../../shared/data/carmen/freiburg-079-corrected.log.gz
    pipeline: eapd build
    pose_source: log
    metrics:
    # size_ratio 18 (was 20): the map keeps its walls (eapd/walls.py), and compact binary format 3;
    # measured 21.1 (14.8 before the scan opening and the shared edge runs)
      polygon_map: {min: {size_ratio: 18, grid_iou: 0.85, scans_integrated: 4791}}
