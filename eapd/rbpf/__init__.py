"""A GMapping-style Rao-Blackwellized particle filter (the EAPD seed's SLAM, thesis 2.1.1 and 3.3).

Modules (data flow order): ``config`` (GMapping's parameters by name), ``beams`` (which beams
count), ``motion`` (the odometry motion model), ``tiles`` (the particles' maps: one pool of
tiles shared by reference, copy on write), ``matcher`` (GMapping's score, likelihood and hill
climbing, vectorised over particles), ``weights`` (normalisation, Neff, systematic resampling),
``history`` (the genealogy and the best particle's path), ``render`` (its occupancy grid),
``filter`` (``Rbpf2D``, the stage: ``update(record) -> events``), ``events``.
"""
