"""Perception stages of the Map Manager: laser projection, environment (door) detector,
SLAM-configuration choice, link-point feature matcher and ICP verification."""
