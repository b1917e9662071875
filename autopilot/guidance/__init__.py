"""Guidance: the active task turns vehicle time into a `Reference` for the controller."""
