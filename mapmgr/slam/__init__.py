"""Per-map 2D laser SLAM: correlative + likelihood-field scan matching, submaps, a gtsam
pose graph with robust loop closures, log-odds occupancy grids and a per-map SQLite database.

Entry points: ``SlamConfig`` / ``profile_config`` (config), ``Slam2D`` (the stage),
``run_slam`` (a whole record stream to a ``SlamResult``), ``SlamDatabase`` (storage).
"""
