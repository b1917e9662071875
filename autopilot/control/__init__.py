"""Dynamic control: reference + estimate -> body wrench and joint torques (MATH.md §6, §8; land §4.3)."""
