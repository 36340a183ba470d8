"""The ground floor every package stands on (readers, mapmgr, eapd, exporters, cli).

It imports nothing of the project above it and only numpy/PyYAML from outside:

- ``errors``   the ``MapmgrError`` root and its per-area subclasses;
- ``geometry`` quaternions, yaw, SE(2)/SE(3) over values, covariance rotation;
- ``config``   the typed-config overlay (frozen dataclasses, YAML, ``suggest``);
- ``poses``    ``PoseSeries``: the one pose-at-time interpolation, with an explicit ``GapPolicy``.
"""
