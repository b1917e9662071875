"""Inverse kinematics of the vehicle + arm (docs/ik.md): WPI stage, exact stage, QP variant."""
