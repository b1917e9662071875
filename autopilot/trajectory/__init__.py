"""Trajectory planning: pure functions of time giving position, velocity, acceleration and attitude (MATH.md §9)."""
