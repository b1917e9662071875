"""The dynamic controllers' names (CTRL_TYPE = index), importable without the control laws (for the CLIs)."""

from __future__ import annotations

CONTROLLER_KINDS = ("smc", "pid", "pid-plain")  # CTRL_TYPE 0, 1, 2 (docs/control.md §3, §4)
CONTROLLER_HELP = {
    "smc": "sliding-mode controller",
    "pid": "fair PID baseline (model feed-forward, gains matched to the SMC's loop)",
    "pid-plain": "the paper's plain PID (reproduction: no feed-forward)",
}
CONTROLLER_TITLES = {"smc": "SMC", "pid": "fair PID", "pid-plain": "plain PID (the paper's)"}  # plot titles
