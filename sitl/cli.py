"""`avvms sitl`: the plant alone, serving the HIL lockstep link (TCP server, clock master).

Prints one line `sitl: listening on tcp://HOST:PORT` on stdout when ready; logs go to stderr and, with
`--log-dir DIR`, to DIR/sitl.log.
"""

from __future__ import annotations

import argparse
import copy
import logging
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np

from avvms.flags import add_flags

log = logging.getLogger(__name__)

READY_PREFIX = "sitl: listening on "


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and np.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number > 0")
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
    if len(values) != 3 or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected N,E,D (three finite numbers, m/s)")
    return values  # type: ignore[return-value]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_flags(parser, "hil", "seed", "speed", "domain", "world", "vehicle", "home", "instance", "log-dir")
    parser.add_argument("--control-rate", type=_positive, default=125.0, metavar="HZ",
                        help="lockstep control rate: one HIL step per control period (default 125 Hz = 8 ms)")
    parser.add_argument("--physics-rate", type=_positive, default=500.0, metavar="HZ",
                        help="fixed physics integration rate, a multiple of the control rate (default 500 Hz)")
    parser.add_argument("--gps-rate", type=_positive, default=25.0, metavar="HZ",
                        help="HIL_GPS rate, every round(control/gps)-th step (default 25 Hz)")
    parser.add_argument("--battery-capacity-mah", type=_positive, default=10000.0, metavar="MAH",
                        help="capacity of the plant's 4S LiPo pack (default 10000 mAh)")
    parser.add_argument("--battery-start", type=_fraction, default=1.0, metavar="SOC",
                        help="state of charge of the pack at start, 0..1 (default 1.0 = full)")
    parser.add_argument("--battery-rate", type=_positive, default=5.0, metavar="HZ",
                        help="BATTERY_STATUS rate, every round(control/battery)-th step (default 5 Hz)")
    parser.add_argument("--current", type=_vector3, default=(0.0, 0.0, 0.0), metavar="N,E,D",
                        help="uniform water current (m/s, world NED; default 0,0,0; =-0.2,0,0 for a leading minus)")
    parser.add_argument("--wind", type=_vector3, default=(0.0, 0.0, 0.0), metavar="N,E,D",
                        help="uniform wind (m/s, world NED; default 0,0,0; =-2,0,0 for a leading minus)")
    parser.add_argument("--no-perturb", action="store_true",
                        help="true parameters = the description (no seeded perturbation)")
    parser.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))


class PlantStepper:
    """Plant + battery + sensors + codec: one control period per `advance`, and the encoded sensor set of the
    step. The battery (`sitl.battery`, optional) drains by the plant's motor power of each step taken."""

    def __init__(self, plant: Any, suite: Any, codec: Any, period_us: int, battery: Any = None,
                 battery_start: float = 1.0):
        self.plant, self.suite, self.codec, self.period_us = plant, suite, codec, period_us
        self.battery = battery  # BatteryModel | None
        self.battery_data = battery.initial(battery_start) if battery is not None else None
        self.step_index = 0
        self.failures = 0  # plant steps that raised or diverged (not taken)
        self.frame_bytes = self._encode()

    @property
    def time_usec(self) -> int:
        """Sim time of the current step (us): step index x control period, exact."""
        return self.step_index * self.period_us

    def advance(self, motor: np.ndarray, bevel_rad: np.ndarray, joint_torque: np.ndarray) -> bool:
        """One control period; False (state restored, nothing stepped) if the physics raised or diverged."""
        from sitl.model import ActuatorCommand

        before = copy.deepcopy(self.plant.data)
        try:
            self.plant.step(ActuatorCommand(motor=np.array(motor, dtype=float),
                                            bevel_rad=np.array(bevel_rad, dtype=float),
                                            joint_torque=np.array(joint_torque, dtype=float)))
            finite = bool(np.all(np.isfinite(self.plant.data.q)) and np.all(np.isfinite(self.plant.data.v)))
        except Exception as exc:  # PhysicsError or a bug: never crash the plant, never take the step
            self._failed(f"plant step at t={self.time_usec / 1e6:.3f} s failed ({exc!r})", before, traceback=True)
            return False
        if not finite:
            self._failed(f"plant state diverged (non-finite) at t={self.time_usec / 1e6:.3f} s with motor "
                         f"{motor.tolist()} bevel {bevel_rad.tolist()} torque {joint_torque.tolist()}", before, False)
            return False
        if self.battery is not None:
            self.battery_data = self.battery.step(self.battery_data, self.plant.data.motor_power_w,
                                                  self.period_us / 1e6)
        self.step_index += 1
        self.frame_bytes = self._encode()
        return True

    def _failed(self, what: str, before: Any, traceback: bool) -> None:
        """Restore the state from before the step; log the first failure with its traceback, later ones briefly."""
        self.plant.data = before
        self.failures += 1
        if self.failures == 1:
            log.error("%s: state restored, step not taken", what, exc_info=traceback)
        else:
            log.debug("%s: state restored, step not taken (failure %d)", what, self.failures)

    def _encode(self) -> bytes:
        battery = self.battery.status(self.battery_data) if self.battery is not None else None
        frame = self.suite.read(self.plant.data, self.step_index, self.time_usec, self.period_us / 1e6, battery)
        return self.codec.pack_sensor_frame(frame)


def _setup_logging(level: str, log_dir: str | None) -> None:
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(Path(log_dir) / "sitl.log"))
    logging.basicConfig(level=getattr(logging, level.upper()), handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def build_stepper(args: argparse.Namespace) -> tuple[PlantStepper, Any]:
    """Description, true model, world, plant, sensors and codec from the flags; returns (stepper, description)."""
    from autopilot.vehicle.loader import load_description
    from mav_bridge.hil import GeodeticOrigin, HilCodec
    from sitl.battery import BatteryModel
    from sitl.model import PlantModel
    from sitl.plant import Plant
    from sitl.sensors import SensorParams, SensorSuite
    from sitl.world import make_world

    desc = load_description(args.vehicle)
    plant_rng, sensor_rng = np.random.default_rng(args.seed).spawn(2)
    model = PlantModel.from_description(desc, plant_rng, perturb=not args.no_perturb)
    world = make_world(args.world)
    world.set_current(np.array(args.current, dtype=float))
    world.set_wind(np.array(args.wind, dtype=float))
    period_us = int(round(1e6 / args.control_rate))
    plant = Plant(model, world, domain=args.domain, control_period_s=period_us / 1e6, physics_rate_hz=args.physics_rate)
    origin = GeodeticOrigin(*args.home)
    env = model.description.environment
    params = SensorParams.for_world(origin, world.water_surface_z, env.gravity_m_s2, env.water_density_kg_m3,
                                    gps_period_steps=max(1, round(args.control_rate / args.gps_rate)),
                                    battery_period_steps=max(1, round(args.control_rate / args.battery_rate)))
    suite = SensorSuite(params, world, sensor_rng)
    battery = BatteryModel(capacity_mah=args.battery_capacity_mah)
    return PlantStepper(plant, suite, HilCodec(), period_us, battery, args.battery_start), desc


def main(args: argparse.Namespace) -> int:
    from mav_bridge.links import instance_url
    from sitl.hil_server import HilServer, ServerConfig

    _setup_logging(args.log_level, args.log_dir)
    try:
        url = instance_url(args.hil, args.instance)
        if url.scheme not in ("tcp", "tcpin"):
            raise ValueError(f"--hil {args.hil}: the plant is a TCP server (tcp://HOST:PORT)")
        stepper, desc = build_stepper(args)
    except (ValueError, KeyError, OSError) as exc:
        log.error("cannot start: %s", exc.args[0] if isinstance(exc, KeyError) else exc)
        return 2
    server = HilServer(stepper, ServerConfig(host=url.host, port=url.port, speed=args.speed,
                                             torque_limits_n_m=tuple(desc.arm.torque_limits())))

    def _stop(signum: int, _frame: Any) -> None:
        log.info("signal %d: stopping", signum)
        server.stopping = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        listening = server.listen()
    except OSError as exc:
        log.error("cannot listen on %s: %s", url, exc)
        return 2
    log.info("plant ready: domain %s, world %s, seed %d, control %.1f Hz, physics %.1f Hz, speed %s, perturb %s, "
             "current %s m/s, wind %s m/s NED, battery %.0f mAh at %.0f %%", args.domain, args.world, args.seed,
             args.control_rate, args.physics_rate, args.speed, not args.no_perturb, list(args.current),
             list(args.wind), args.battery_capacity_mah, 100.0 * args.battery_start)
    print(READY_PREFIX + listening, flush=True)
    try:
        server.serve_forever()
    finally:
        server.close()
        log.info("stopped at t=%.3f s after %d steps", stepper.time_usec / 1e6, stepper.step_index)
    return 0
