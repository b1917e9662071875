"""Inverse kinematics of the vehicle + arm (MATH.md §7): WPI stage, exact stage, QP variant."""
