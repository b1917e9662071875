"""Scenarios end to end: the real processes over the real links, scored into report.json, CSV and PNG plots."""
