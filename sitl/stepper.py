"""The plant as the HIL server steps it: `PlantConfig` (plain values) -> `build_stepper` -> `PlantStepper`.

`PlantStepper` joins plant, battery, sensors, codec and the truth log: one control period per `advance`, and
the encoded sensor set of the current step in `frame_bytes`. No argparse here: `avvms sitl` turns its flags into a
`PlantConfig`; benchmarks and tests build one directly.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mav_bridge.defaults import DEFAULT_CONTROL_RATE_HZ

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlantConfig:
    """What the plant is built from. Units: Hz, mAh, m/s (world NED); `home` is (lat deg, lon deg, alt m AMSL),
    the geodetic origin of the world's NED frame; `vehicle_path` None = the packaged description."""

    home: tuple[float, float, float]
    seed: int = 1
    domain: str = "drive"
    world: str = "amphibious"
    vehicle_path: str | None = None
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    physics_rate_hz: float = 500.0
    gps_rate_hz: float = 10.0
    dvl_rate_hz: float = 10.0
    acoustic_rate_hz: float = 1.0
    esc_rate_hz: float = 25.0
    battery_rate_hz: float = 5.0
    battery_capacity_mah: float = 10000.0
    battery_start: float = 1.0  # state of charge at start, 0..1
    current_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    perturb: bool = True  # seeded perturbation of the true parameters and disturbance (False: none of it)
    uncertainty: str = "paper"  # how much is drawn (sitl.model.UNCERTAINTY_LEVELS; "full" for robustness campaigns)
    wind_gusts: str = "none"  # Dryden gust level (sitl.disturbance.GUST_LEVELS)
    wind_steady_max_m_s: float = 0.0  # the drawn steady wind's speed is U[0, max] (added to wind_ned_m_s)
    current_variation: float = 0.0  # σ of the current's Gauss-Markov variation / the steady current's speed
    truth_link: bool = False  # also send ground truth (HIL_STATE_QUATERNION, ODOMETRY, AVVMS_CONTACT_STATE)
    truth_log_path: str | None = None  # the plant's truth log (sitl.truth_log); the fault log (sitl.faults) beside it


class PlantStepper:
    """Plant + battery + sensors + codec (+ truth log): one control period per `advance`, and the encoded sensor
    set of the step. The battery (`sitl.battery`, optional) drains by the plant's motor power of each step taken.
    Failure injections (`inject`, `sitl.faults.PlantFaults`) act from the next step taken on.
    What the frame does not need (the truth-log row, the battery on steps whose frame does not report it) waits
    for `finish_step`, so that a server can send the frame first."""

    def __init__(self, plant: Any, suite: Any, codec: Any, period_us: int, battery: Any = None,
                 battery_start: float = 1.0, truth_log: Any = None, disturbance: Any = None, faults: Any = None):
        from sitl.model import ActuatorCommand  # here, not at import: `PlantConfig` users need no plant

        self.plant, self.suite, self.codec, self.period_us = plant, suite, codec, period_us
        self._command = ActuatorCommand
        self.battery = battery  # BatteryModel | None
        self.battery_data = battery.initial(battery_start) if battery is not None else None
        self.truth_log = truth_log  # sitl.truth_log.TruthLog | None: a row per step taken and the initial state
        self.disturbance = disturbance  # sitl.disturbance.Disturbance | None: the world's wind and current per step
        self._world = plant.world if disturbance is not None else None  # the world it sets (the plant's, at start)
        if disturbance is not None:
            disturbance.apply(self._world)  # the steady fields; then a new sample per step if they vary
        self._varying = disturbance if disturbance is not None and disturbance.varies else None
        self.faults = faults  # sitl.faults.PlantFaults | None: the failure injections queued and in effect
        self.step_index = 0
        self.failures = 0  # plant steps that raised or diverged (not taken)
        self._battery_due = False  # the last step's battery integration is still to run (`finish_step`)
        self._row_due = truth_log is not None  # the current step's truth-log row is still to be written
        self.frame_bytes = self._frame()

    @property
    def time_usec(self) -> int:
        """Sim time of the current step (us): step index x control period, exact."""
        return self.step_index * self.period_us

    def advance(self, motor: np.ndarray, bevel_rad: np.ndarray, joint_torque: np.ndarray) -> bool:
        """One control period; False (state restored, nothing stepped) if the physics raised or diverged.

        `Plant.step` checks the state itself: on a non-finite state it restores the start of the step and raises
        `PhysicsError`; it writes its results into fresh arrays, never into the arrays of the state it started
        from. So a shallow snapshot of `PlantData` (its attribute dict) restores everything else (applied command,
        outputs) for any exception. The work of the previous step that its frame did not need (`finish_step`)
        runs first if the caller has not run it."""
        self.finish_step()
        data = self.plant.data
        faults = self.faults
        if faults is not None and faults.engaged:  # a fault queued or in effect (a flag: nothing to do otherwise)
            motor, bevel_rad = self._faulty_commands(faults, data, motor, bevel_rad)
        before = data.__dict__.copy()
        try:
            self.plant.step(self._command(motor=motor, bevel_rad=bevel_rad, joint_torque=joint_torque))
        except Exception as exc:  # PhysicsError or a bug: never crash the plant, never take the step
            self._failed(f"plant step at t={self.time_usec / 1e6:.3f} s with motor {np.asarray(motor).tolist()} "
                         f"bevel {np.asarray(bevel_rad).tolist()} torque {np.asarray(joint_torque).tolist()} "
                         f"failed ({exc!r})", data, before)
            return False
        self.step_index += 1
        if self._varying is not None:
            self._varying.advance(self._world)
        self._battery_due = self.battery is not None
        if self._battery_due and self.suite.uses_battery(self.step_index):
            self._step_battery()  # this frame reports the battery: integrate it first
        self._row_due = self.truth_log is not None
        self.frame_bytes = self._frame()
        return True

    def inject(self, fault: Any) -> None:
        """Queue a failure injection (a `mav_bridge.hil.FaultInjection` that `fault_refusal` accepts) for the next
        step taken (docs/hil.md §7); a plant built without faults logs and ignores it."""
        if self.faults is None:
            log.warning("fault injection %s ignored: this plant has no fault model", fault)
            return
        self.faults.queue(fault)

    def _faulty_commands(self, faults: Any, data: Any, motor: Any, bevel_rad: Any) -> tuple[Any, Any]:
        """Apply the queued injections at the start of this step, then the commands the faulty drives follow."""
        if faults.queued:
            faults.apply_queued(self.time_usec, data.beta.tolist())
        if not faults.actuating:
            return motor, bevel_rad
        return faults.commands(list(motor), list(bevel_rad), data.v[:6].tolist(),
                               self.plant.units.axes_frd(data.beta), data.role.tolist())

    def finish_step(self) -> None:
        """The work of the step taken that its frame does not need: the battery integration (unless the frame
        reported the battery) and the truth-log row. The HIL server calls it once the frame is sent; `advance` and
        `close` run it if it is still due. Idempotent: each step's work runs once, in step order."""
        if self._battery_due:
            self._step_battery()
        if self._row_due:
            self._row_due = False
            self.truth_log.write(self.time_usec, self.plant.data, self.battery_data)

    def close(self) -> None:
        """Finish the current step (`finish_step`), then flush and close the truth log, if any."""
        self.finish_step()
        if self.truth_log is not None:
            self.truth_log.close()
        if self.faults is not None and self.faults.log_file is not None:
            self.faults.log_file.close()

    def _step_battery(self) -> None:
        """Drain the battery by the plant's motor power of the last step taken (over one control period)."""
        self._battery_due = False
        self.battery_data = self.battery.step(self.battery_data, self.plant.data.motor_power_w, self.period_us / 1e6)

    def _failed(self, what: str, data: Any, before: dict[str, Any]) -> None:
        """Restore the state from before the step (a `PlantData` with the attributes `before` of `data`); log the
        first failure with its traceback, later ones briefly."""
        restored = object.__new__(type(data))  # copy.copy of the dataclass without copy's generic protocol
        restored.__dict__.update(before)
        self.plant.data = restored
        self.failures += 1
        if self.failures == 1:
            log.error("%s: state restored, step not taken", what, exc_info=True)
        else:
            log.debug("%s: state restored, step not taken (failure %d)", what, self.failures)

    def _frame(self) -> bytes:
        """The current step's encoded sensor frame."""
        battery = None
        if self.battery is not None and self.suite.uses_battery(self.step_index):
            battery = self.battery.status(self.battery_data)
        frame = self.suite.read(self.plant.data, self.step_index, self.time_usec, self.period_us / 1e6, battery)
        if self.faults is not None and self.faults.sensing:
            frame = self.faults.sensor_frame(frame)
        return self.codec.pack_sensor_frame(frame)


def build_stepper(config: PlantConfig) -> tuple[PlantStepper, Any]:
    """Description, true model, world, plant, sensors and codec from `config`; returns (stepper, description).
    Raises ValueError / KeyError / OSError for a bad world, vehicle file or rate."""
    from autopilot.vehicle.loader import load_description
    from mav_bridge.hil import GeodeticOrigin, HilCodec
    from sitl.battery import BatteryModel
    from sitl.disturbance import Disturbance, DisturbanceSettings
    from sitl.faults import FAULT_LOG_NAME, FaultLog, PlantFaults, WheelGeometry
    from sitl.model import PlantModel
    from sitl.plant import Plant
    from sitl.sensors import SensorParams, SensorSuite
    from sitl.truth_log import TruthLog
    from sitl.world import make_world

    desc = load_description(config.vehicle_path)
    # one child stream per part; the fault stream is the last child, so the others draw what they drew before it
    plant_rng, sensor_rng, disturbance_rng, fault_rng = np.random.default_rng(config.seed).spawn(4)
    model = PlantModel.from_description(desc, plant_rng, perturb=config.perturb, uncertainty=config.uncertainty)
    settings = DisturbanceSettings(config.wind_gusts, config.wind_steady_max_m_s, config.current_variation)
    world = make_world(config.world)
    world.set_current(np.array(config.current_ned_m_s, dtype=float))
    world.set_wind(np.array(config.wind_ned_m_s, dtype=float))
    period_us = int(round(1e6 / config.control_rate_hz))
    plant = Plant(model, world, domain=config.domain, control_period_s=period_us / 1e6,
                  physics_rate_hz=config.physics_rate_hz)
    origin = GeodeticOrigin(*config.home)
    env = model.description.environment

    def period_steps(rate_hz: float) -> int:
        return max(1, round(config.control_rate_hz / rate_hz))

    params = SensorParams.for_world(origin, world.water_surface_z, env.gravity_m_s2, env.water_density_kg_m3,
                                    gps_antenna_m=desc.sensors.gps_antenna_m, dvl_m=desc.sensors.dvl_m,
                                    gps_period_steps=period_steps(config.gps_rate_hz),
                                    dvl_period_steps=period_steps(config.dvl_rate_hz),
                                    acoustic_period_steps=period_steps(config.acoustic_rate_hz),
                                    esc_period_steps=period_steps(config.esc_rate_hz),
                                    battery_period_steps=period_steps(config.battery_rate_hz),
                                    truth_link=config.truth_link).with_biases(model.sensor_biases)
    suite = SensorSuite(params, world, sensor_rng)
    disturbance = None
    if model.wind_draw is not None:  # a perturbed plant: its steady wind drawn, the gusts and current variation on
        direction_rad, fraction = model.wind_draw
        speed = fraction * settings.wind_steady_max_m_s
        steady_wind = np.array(config.wind_ned_m_s) + speed * np.array([np.cos(direction_rad), np.sin(direction_rad),
                                                                        0.0])
        disturbance = Disturbance(settings, steady_wind, np.array(config.current_ned_m_s), period_us / 1e6,
                                  disturbance_rng)
    battery = BatteryModel(capacity_mah=config.battery_capacity_mah)
    truth_log = TruthLog(config.truth_log_path, model.pin_model) if config.truth_log_path else None
    fault_log = FaultLog(Path(config.truth_log_path).with_name(FAULT_LOG_NAME)) if config.truth_log_path else None
    faults = PlantFaults(fault_rng, WheelGeometry(plant.units.positions_m, desc.drives.wheel_radius_m,
                                                  desc.drives.wheel_max_speed_rad_s), fault_log)
    return PlantStepper(plant, suite, HilCodec(), period_us, battery, config.battery_start, truth_log,
                        disturbance, faults), desc
