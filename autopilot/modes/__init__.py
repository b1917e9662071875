"""Vehicle modes: domain (bevel configuration) × navigation mode, their MAVLink encoding and the failsafes."""
