"""`python -m avvms.fuzz`: the fuzzer's command line (docs/fuzzing.md §4); exit code 0 when every criterion passed."""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from pathlib import Path

from avvms.fuzz.run import PHASES, FuzzConfig, run


def parse_args(argv: list[str] | None = None) -> FuzzConfig:
    d = FuzzConfig()
    p = argparse.ArgumentParser(prog="python -m avvms.fuzz", description=__doc__)
    p.add_argument("--seed", type=int, default=d.seed, help="seed of every generator (default %(default)s)")
    p.add_argument("--frames", type=int, default=d.frames, help="hostile frames per port (default %(default)s)")
    p.add_argument("--seconds", type=float, default=d.seconds, help="wall-time cap per port (default %(default)s s)")
    p.add_argument("--rate", type=float, default=d.rate_hz, help="frames per second per port, 0 = as fast as it "
                   "goes (default %(default)s)")
    p.add_argument("--flood-rate", type=float, default=d.flood_rate_hz, help="COMMAND_LONG per second of the "
                   "flood phase (default %(default)s)")
    p.add_argument("--flood-seconds", type=float, default=d.flood_seconds, help="flood length (default %(default)s s)")
    p.add_argument("--phases", default=",".join(d.phases), help=f"comma-separated subset of {','.join(PHASES)}")
    p.add_argument("--speed", type=float, default=d.speed, help="vehicle pacing, x real time (default %(default)s)")
    p.add_argument("--min-rate", type=float, default=d.min_rate, help="vehicle s per wall s under fuzz, as a "
                   "fraction of --speed (of real time when free-running; 0: not checked; default %(default)s)")
    p.add_argument("--max-cpu-factor", type=float, default=d.max_cpu_factor, help="the autopilot's CPU s per "
                   "vehicle s under fuzz over the same before it (default %(default)s)")
    p.add_argument("--max-gap-s", type=float, default=d.max_gap_s, help="wall s without a LOCAL_POSITION_NED "
                   "(default %(default)s)")
    p.add_argument("--hold-m", type=float, default=d.hold_m, help="hold drift bound (default %(default)s m)")
    p.add_argument("--rss-mb", type=float, default=d.rss_mb, help="RSS growth bound per process "
                   "(default %(default)s MB)")
    p.add_argument("--run-dir", type=Path, default=None, help="logs of the processes (default: a temporary dir)")
    a = p.parse_args(argv)
    phases = tuple(x for x in a.phases.split(",") if x)
    unknown = set(phases) - set(PHASES)
    if unknown:
        p.error(f"unknown phase(s) {', '.join(sorted(unknown))}: expected {', '.join(PHASES)}")
    run_dir = a.run_dir or Path(tempfile.mkdtemp(prefix="avvms-fuzz-"))
    return FuzzConfig(seed=a.seed, frames=a.frames, seconds=a.seconds, rate_hz=a.rate, flood_rate_hz=a.flood_rate,
                      flood_seconds=a.flood_seconds, phases=phases, speed=a.speed, min_rate=a.min_rate,
                      max_cpu_factor=a.max_cpu_factor, max_gap_s=a.max_gap_s, hold_m=a.hold_m,
                      rss_mb=a.rss_mb, run_dir=run_dir)


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    config = parse_args(argv)
    print(f"avvms fuzz: logs in {config.run_dir}", flush=True)
    report = run(config)
    print(report.summary(), flush=True)
    return 0 if report.passed else 1


if __name__ == "__main__":
    sys.exit(main())
