"""Scenario scripts: the targets the autopilot flies with `--script NAME` (one file each); no processes, no sitl.

They are started and scored by `avvms.scenarios`."""
