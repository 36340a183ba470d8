"""The ground floor every package stands on (readers, mapmgr, eapd, exporters, cli).

It imports nothing of the project above it and only numpy/PyYAML from outside (and OpenCV,
for the grid's polygon fill):

- ``errors``   the ``MapmgrError`` root and its per-area subclasses;
- ``geometry`` quaternions, yaw, SE(2)/SE(3) over values, covariance rotation, plane geometry
  (point-segment distance, segment crossings, ring area);
- ``config``   the typed-config overlay (frozen dataclasses, YAML, ``suggest``);
- ``poses``    ``PoseSeries``: the one pose-at-time interpolation, with an explicit ``GapPolicy``
  (``bracket`` and ``StampedRows`` for other interpolants, the TF buffer's SE(3) edges);
- ``scan``     the one classification of laser beams (hit / no return / invalid) and their ends;
- ``grid``     the one log-odds occupancy grid (SLAM's maps, EAPD's grid baseline and measures).
"""
