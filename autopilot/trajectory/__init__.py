"""Trajectory planning: pure functions of time giving position, velocity, acceleration and attitude
(docs/trajectory.md)."""
