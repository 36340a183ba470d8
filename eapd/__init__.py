"""EAPD: polygonal maps, C-space, frontiers, visibility-graph planning and exploration.

Modules (data flow order): ``clipper`` (the pyclipper adapter; all integer scaling),
``polygons`` (float geometry, Douglas-Peucker), ``scan_polygon`` (scan -> free polygon with
obstacle/frontier edges), ``merge_tree`` (flat-cost union), ``polymap`` (the map and its
snapshots, C-space), ``poses`` / ``builder`` (records -> map), ``buildlog`` (an open log and
a named pose source -> map: ``eapd build``), ``visgraph`` (planner), ``frontiers`` (goal
selection), ``explore`` / ``grid_explore`` / ``sim_world`` (closed loop and the grid baseline),
``explore_world`` (both strategies in one simulated world: ``eapd explore``), ``grid``
(log-odds grid and rasteriser for comparisons).
"""
