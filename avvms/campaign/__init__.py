"""Robustness campaigns: one scenario flown for many (seed, controller) runs, each the real processes over the real
links as `avvms scenario run`, on a local pool of worker processes or as Ray tasks; results per run (written
atomically as each ends), `campaign.json` with per-controller statistics against the paper's bounds, a CSV and
plots (docs/campaign.md)."""
