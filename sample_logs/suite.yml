# (.yml, not .yaml: tests/test_perception_detector_sim.py takes every sample_logs/*.yaml for a world.)
# The project's own CI suite: SLAM over the two committed sample logs, measured against the
# simulator's /ground_truth/odom; the Map Manager's replay, the door detector and EAPD's polygon map
# against the simulator's truth.  Run: mapmgr eval suite sample_logs/suite.yml --workers 2
name: sample-logs
cases:
  - name: corridor-slam
    log: corridor.mcap
    pipeline: slam
    truth: {topic: /ground_truth/odom}
    metrics:
      # 0.15 m measured (the odometry alone: 0.25 m). It was 0.61 m while the scan matcher followed
      # walker_1 along the corridor's axis; a degenerate match now keeps the odometry along it
      ape: {alignment: se2, max: {translation_m.rmse: 0.2}}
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
  # the door detector against the simulator's crossings (6 in this log)
  - name: corridor-doors
    log: corridor.mcap
    pipeline: detect
    truth: {simulator: corridor.truth.json}
    metrics:
      doors: {min: {precision: 0.9, recall: 0.9}, max: {median_time_error_s: 0.5}}
  # EAPD's polygon map from the true poses, against the world's floor plan
  - name: corridor-polygon-map
    log: corridor.mcap
    pipeline: eapd build
    pose_source: odom
    pose_topic: /ground_truth/odom
    truth: {floorplan: corridor.yaml}
    metrics:
      polygon_map: {min: {size_ratio: 20, grid_iou: 0.85}}
      floorplan: {min: {polygon_iou: 0.85}}
