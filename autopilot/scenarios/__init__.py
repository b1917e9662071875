"""Scenarios: scripted runs of the real processes over the real links, with reports (one file each)."""
