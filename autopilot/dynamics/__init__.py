"""The autopilot's nominal dynamic model (docs/models.md §3, docs/control.md (2.5))."""
