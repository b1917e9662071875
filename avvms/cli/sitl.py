"""`avvms sitl`: the plant alone, serving the HIL lockstep link (TCP server, clock master).

Prints one line `sitl: listening on tcp://HOST:PORT` on stdout when ready; logs go to stderr and, with
`--log-dir DIR`, to DIR/sitl.log, and the plant's truth log to DIR/truth.csv (`sitl.truth_log`). The link
carries sensor readings only; `--truth-link` adds the plant's ground truth (docs/hil.md §6). The flags become
a `sitl.stepper.PlantConfig`; the plant and the HIL server (`sitl.hil_server`) are built from plain values.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
from pathlib import Path
from typing import Any

from avvms.cli.flags import add_flags
from avvms.launcher import SITL_READY
from sitl.disturbance import GUST_LEVELS
from sitl.model import UNCERTAINTY_LEVELS
from sitl.stepper import PlantConfig

log = logging.getLogger(__name__)
TRUTH_LOG_NAME = "truth.csv"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number > 0")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number >= 0")
    return value


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (0.0 <= value <= 1.0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number in 0..1")
    return value


def _vector3(text: str) -> tuple[float, float, float]:
    """`N,E,D` (m/s, world NED): three finite numbers separated by commas."""
    parts = text.split(",")
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected N,E,D (three numbers, m/s)") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected N,E,D (three finite numbers, m/s)")
    return values  # type: ignore[return-value]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "hil", "seed", "speed", "domain", "world", "vehicle", "home", "instance", "log-dir")
    parser.add_argument("--control-rate", type=_positive, default=PlantConfig.control_rate_hz, metavar="HZ",
                        help="lockstep control rate: one HIL step per control period (default 125 Hz = 8 ms)")
    parser.add_argument("--physics-rate", type=_positive, default=PlantConfig.physics_rate_hz, metavar="HZ",
                        help="fixed physics integration rate, a multiple of the control rate (default 500 Hz)")
    parser.add_argument("--gps-rate", type=_positive, default=PlantConfig.gps_rate_hz, metavar="HZ",
                        help="HIL_GPS rate, every round(control/gps)-th step (default 10 Hz, RTK receiver)")
    parser.add_argument("--truth-link", action="store_true",
                        help="also send ground truth (HIL_STATE_QUATERNION, ODOMETRY, AVVMS_CONTACT_STATE, thrust): "
                             "for controller-only experiments with `avvms autopilot --estimator truth`")
    parser.add_argument("--battery-capacity-mah", type=_positive, default=PlantConfig.battery_capacity_mah,
                        metavar="MAH", help="capacity of the plant's 4S LiPo pack (default 10000 mAh)")
    parser.add_argument("--battery-start", type=_fraction, default=PlantConfig.battery_start, metavar="SOC",
                        help="state of charge of the pack at start, 0..1 (default 1.0 = full)")
    parser.add_argument("--battery-rate", type=_positive, default=PlantConfig.battery_rate_hz, metavar="HZ",
                        help="BATTERY_STATUS rate, every round(control/battery)-th step (default 5 Hz)")
    parser.add_argument("--current", type=_vector3, default=PlantConfig.current_ned_m_s, metavar="N,E,D",
                        help="uniform water current (m/s, world NED; default 0,0,0; =-0.2,0,0 for a leading minus)")
    parser.add_argument("--wind", type=_vector3, default=PlantConfig.wind_ned_m_s, metavar="N,E,D",
                        help="uniform wind (m/s, world NED; default 0,0,0; =-2,0,0 for a leading minus)")
    parser.add_argument("--wind-gusts", choices=GUST_LEVELS, default=PlantConfig.wind_gusts,
                        help="Dryden gusts on the wind (MIL-HDBK-1797 low altitude, docs/models.md §6): mean-wind = "
                             "the intensity of the steady wind's own speed (σ_w = 0.1 |wind|), light / moderate = the "
                             f"handbook's (15 / 30 kt at 20 ft); default {PlantConfig.wind_gusts}")
    parser.add_argument("--wind-steady-max", type=_non_negative, default=PlantConfig.wind_steady_max_m_s,
                        metavar="M_S", help="the seeded steady wind's speed is U[0, M_S] in a drawn direction, added "
                                            f"to --wind (default {PlantConfig.wind_steady_max_m_s:g} m/s)")
    parser.add_argument("--current-variation", type=_non_negative, default=PlantConfig.current_variation,
                        metavar="SIGMA", help="σ of the current's slow Gauss-Markov variation per horizontal axis, as "
                                              "a fraction of the steady current's speed "
                                              f"(default {PlantConfig.current_variation:g})")
    parser.add_argument("--uncertainty", choices=UNCERTAINTY_LEVELS, default=PlantConfig.uncertainty,
                        help="how much the seeded perturbation draws (docs/parameters.md §5): paper = masses, "
                             "inertias, added mass, damping, centre of buoyancy (the paper's claim); full = also "
                             "per-unit drive "
                             "constants, centre of mass, tyre and ground, sensor biases and the steady wind's draw "
                             "(the gust and current-variation flags act only then; default %(default)s)")
    parser.add_argument("--no-perturb", action="store_true",
                        help="true parameters = the description, no sensor biases, no drawn wind, gusts or current "
                             "variation (no seeded perturbation)")
    parser.add_argument("--lockstep-spin-us", type=_non_negative, default=0.0, metavar="US",
                        help="once a frame is sent, poll for the autopilot's answer without blocking for up to US "
                             "microseconds before blocking (a bounded busy wait: for a plant with a CPU of its own; "
                             "the same bytes and behaviour; default 0 = block at once)")
    parser.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))


def plant_config(args: argparse.Namespace) -> PlantConfig:
    """The plant's configuration from the parsed flags."""
    return PlantConfig(home=tuple(args.home), seed=args.seed, domain=args.domain, world=args.world,
                       vehicle_path=args.vehicle, control_rate_hz=args.control_rate,
                       physics_rate_hz=args.physics_rate, gps_rate_hz=args.gps_rate,
                       battery_rate_hz=args.battery_rate, battery_capacity_mah=args.battery_capacity_mah,
                       battery_start=args.battery_start, current_ned_m_s=tuple(args.current),
                       wind_ned_m_s=tuple(args.wind), perturb=not args.no_perturb, uncertainty=args.uncertainty,
                       wind_gusts=args.wind_gusts,
                       wind_steady_max_m_s=args.wind_steady_max, current_variation=args.current_variation,
                       truth_link=args.truth_link,
                       truth_log_path=str(Path(args.log_dir) / TRUTH_LOG_NAME) if args.log_dir else None)


def _setup_logging(level: str, log_dir: str | None) -> None:
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(Path(log_dir) / "sitl.log"))
    logging.basicConfig(level=getattr(logging, level.upper()), handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def main(args: argparse.Namespace) -> int:
    from mav_bridge.links import instance_url
    from sitl.hil_server import HilServer, ServerConfig
    from sitl.model import DRAW_LOG_NAME, draw_record
    from sitl.stepper import build_stepper

    _setup_logging(args.log_level, args.log_dir)
    config = plant_config(args)
    try:
        url = instance_url(args.hil, args.instance)
        if url.scheme not in ("tcp", "tcpin"):
            raise ValueError(f"--hil {args.hil}: the plant is a TCP server (tcp://HOST:PORT)")
        stepper, desc = build_stepper(config)
        if args.log_dir:
            disturbance = stepper.disturbance.record() if stepper.disturbance is not None else None
            record = draw_record(stepper.plant.model, config.seed, config.current_ned_m_s, config.wind_ned_m_s,
                                 disturbance)
            (Path(args.log_dir) / DRAW_LOG_NAME).write_text(json.dumps(record, indent=1))
    except (ValueError, KeyError, OSError) as exc:
        log.error("cannot start: %s", exc.args[0] if isinstance(exc, KeyError) else exc)
        return 2
    server = HilServer(stepper, ServerConfig(host=url.host, port=url.port, speed=args.speed,
                                             torque_limits_n_m=tuple(desc.arm.torque_limits()),
                                             spin_s=args.lockstep_spin_us * 1e-6))

    def _stop(signum: int, _frame: Any) -> None:
        log.info("signal %d: stopping", signum)
        server.stopping = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        listening = server.listen()
    except OSError as exc:
        log.error("cannot listen on %s: %s", url, exc)
        stepper.close()
        return 2
    log.info("plant ready: domain %s, world %s, seed %d, control %.1f Hz, physics %.1f Hz, speed %s, perturb %s (%s), "
             "current %s m/s, wind %s m/s NED, battery %.0f mAh at %.0f %%, truth link %s, truth log %s, "
             "lockstep spin %g us",
             config.domain, config.world, config.seed, config.control_rate_hz, config.physics_rate_hz, args.speed,
             config.perturb, config.uncertainty, list(config.current_ned_m_s), list(config.wind_ned_m_s),
             config.battery_capacity_mah,
             100.0 * config.battery_start, config.truth_link, config.truth_log_path or "off", args.lockstep_spin_us)
    print(SITL_READY + listening, flush=True)
    try:
        server.serve_forever()
    finally:
        server.close()
        stepper.close()
        log.info("stopped at t=%.3f s after %d steps", stepper.time_usec / 1e6, stepper.step_index)
    return 0
