"""The autopilot's nominal dynamic model (MATH.md §3, §6 C5)."""
