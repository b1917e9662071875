"""The composition root: every command line, the launcher, scenarios and benchmarks (docs/interfaces.md §2)."""
