"""Dynamic control: reference + estimate -> body wrench and joint torques (docs/control.md §2, §4; land §5)."""
