"""The composition root: every command line, the launcher, scenarios and benchmarks (DESIGN.md §2)."""
