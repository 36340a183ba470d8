"""Global localisation of a new log in a workspace's stored maps (the seed's "mapping on old map"
for a log that does not start at a map's origin): ``search`` (whole-map branch and bound),
``mapindex`` (stored maps made searchable), ``query`` (the log's first seconds as one point set),
``localise`` (the decision, with its scores)."""
