# (.yml, not .yaml: tests/test_perception_detector_sim.py takes every sample_logs/*.yaml for a world.)
# The project's own CI suite: SLAM over the two committed sample logs, measured against the
# simulator's /ground_truth/odom.  Run: mapmgr eval suite sample_logs/suite.yml --workers 2
name: sample-logs
cases:
  - name: corridor-slam
    log: corridor.mcap
    pipeline: slam
    truth: {topic: /ground_truth/odom}
    metrics:
      ape: {alignment: se2, max: {translation_m.rmse: 0.4}}
      rpe: {delta: 1, delta_unit: m, max: {translation_m.rmse: 0.25, rotation_rad.rmse: 0.1}}
      slam: {min: {posed: 500}}
  - name: campus-slam
    log: campus.mcap
    pipeline: slam
    truth: {topic: /ground_truth/odom}
    metrics:
      ape: {alignment: se2, max: {translation_m.rmse: 0.4}}
      rpe: {delta: 1, delta_unit: m, max: {translation_m.rmse: 0.25, rotation_rad.rmse: 0.1}}
      slam: {min: {posed: 500}}
  - name: corridor-replay
    log: corridor.mcap
    pipeline: replay
    truth: {simulator: corridor.truth.json}
    metrics:
      replay_truth: {min: {maps_ok: 1, link_points_ok: 1, lp_error_ok: 1, tracker_inside_3sigma: 0.9}}
