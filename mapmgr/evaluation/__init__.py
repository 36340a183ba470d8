"""Trajectory evaluation: the Kuemmerle relations metric (two variants) and ATE after SE(2)
alignment."""
