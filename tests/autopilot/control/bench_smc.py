"""Benchmark (not a test): µs per SMC / PID / land evaluation, median and p99.

Run: cd /work/main && /tmp/venv/bin/python -m tests.autopilot.control.bench_smc
"""

from __future__ import annotations

import time

import numpy as np

from autopilot.control.base import StateEstimate
from autopilot.control.land import LandController
from autopilot.control.pid import PidController
from autopilot.control.smc import SmcController, smc_params_for
from autopilot.dynamics.nominal import build_nominal_model
from autopilot.vehicle.loader import load_description
from autopilot.vehicle.rigid_body import neutral_configuration
from tests.autopilot.control.closed_loop import smooth_reference


def _time_us(controller, n: int = 3000) -> tuple[float, float]:
    arm = np.array([0.0, 0.8, -1.2, 0.3, 0.6, 0.2])
    refs = [smooth_reference(0.008 * k, np.zeros(3), arm) for k in range(64)]
    rng = np.random.default_rng(0)
    states = [StateEstimate(r.q + np.r_[rng.normal(0, 0.01, 3), 0, 0, 0, 0, rng.normal(0, 0.01, 6)],
                            r.v + rng.normal(0, 0.01, 12)) for r in refs]
    for s in states:
        s.q[3:7] /= np.linalg.norm(s.q[3:7])
    samples = np.empty(n)
    for k in range(n):
        ref, est = refs[k % 64], states[k % 64]
        t0 = time.perf_counter()
        controller.compute(ref, est)
        samples[k] = time.perf_counter() - t0
    return float(np.median(samples) * 1e6), float(np.percentile(samples, 99) * 1e6)


def main() -> None:
    desc = load_description()
    for medium, mode in (("water", "full"), ("air", "vehicle"), ("land", None)):
        nm = build_nominal_model(desc, medium)
        q0 = neutral_configuration(nm.pin_model, np.zeros(3), np.array(desc.arm.stow_rad))
        if mode is None:
            cases = [("land", LandController(nm, desc.drives, q0))]
        else:
            cases = [(f"smc {mode}", SmcController(nm, q0, smc_params_for(medium), mode=mode)),
                     ("pid", PidController(nm, q0))]
        for name, ctrl in cases:
            med, p99 = _time_us(ctrl)
            print(f"{medium:5s} {name:12s} median {med:6.1f} us  p99 {p99:6.1f} us")


if __name__ == "__main__":
    main()
