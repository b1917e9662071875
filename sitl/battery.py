"""The plant's battery: a 4S LiPo pack drained by the electrical power of the motors, in vehicle time.

Model (an equivalent circuit with one series resistance, no RC branches; [assume] values):

- open-circuit voltage per cell vs state of charge s: a piecewise-linear typical LiPo discharge curve,
  4.20 V full, 3.50 V empty (4S: 16.8 V ... 14.0 V), flat around 3.7-3.9 V in the middle;
- terminal voltage V = OCV(s) - R I, with the current I drawn for the electrical power P = V I:
  R I^2 - OCV I + P = 0, I = (OCV - sqrt(OCV^2 - 4 R P)) / (2 R) (the smaller root; P above the pack's
  maximum OCV^2 / (4 R) is capped there);
- P = PlantData.motor_power_w (the actuators' electrical power: propellers, wheels, arm joints and bevel servos,
  `sitl.power`, docs/power.md (1.9)) + the avionics' constant base load `idle_power_w` (docs/power.md (1.8), its one
  definition);
- charge: ds/dt = -I / capacity (explicit Euler over the control period); s stays in [0, 1].

`BatteryModel` holds the constants, `BatteryData` the state (an immutable snapshot: `step` returns a new one,
so a plant step that is not taken leaves the battery as it was). No randomness.
"""

from __future__ import annotations

import bisect
import logging
import math
from dataclasses import dataclass

from mav_bridge.hil import BatteryStatus

log = logging.getLogger(__name__)

# Typical LiPo open-circuit voltage per cell (V) vs state of charge, rescaled to 3.50 V at empty [assume].
OCV_SOC = (0.0, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00)
OCV_CELL_V = (3.50, 3.62, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.08, 4.20)

_OCV_SLOPES = tuple((v1 - v0) / (s1 - s0) for s0, s1, v0, v1 in zip(OCV_SOC, OCV_SOC[1:], OCV_CELL_V, OCV_CELL_V[1:]))

CHARGE_OK, CHARGE_LOW, CHARGE_CRITICAL, CHARGE_EMERGENCY = 1, 2, 3, 4  # MAV_BATTERY_CHARGE_STATE


@dataclass(frozen=True)
class BatteryModel:
    """Pack constants: capacity (mAh), cells in series, series resistance of the pack (ohm), idle draw (W),
    the time constant of the current average behind `time_remaining` (s; a plain mean over the first
    `current_average_s`) and the charge-state thresholds (state-of-charge fractions)."""

    capacity_mah: float = 10000.0
    cells: int = 4
    internal_resistance_ohm: float = 0.016  # 4 mOhm per cell [assume]
    idle_power_w: float = 8.0  # avionics base load: flight computer, radios, sensors [assume, docs/power.md (1.8)]
    current_average_s: float = 10.0
    low_fraction: float = 0.15
    critical_fraction: float = 0.07

    def __post_init__(self) -> None:
        for name in ("capacity_mah", "internal_resistance_ohm", "current_average_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"battery {name} must be a finite number > 0, got {value}")
        if not (1 <= self.cells <= 10):
            raise ValueError(f"battery cells must be 1..10 (BATTERY_STATUS carries 10), got {self.cells}")
        if not (math.isfinite(self.idle_power_w) and self.idle_power_w >= 0):
            raise ValueError(f"battery idle_power_w must be finite and >= 0, got {self.idle_power_w}")

    @property
    def full_voltage_v(self) -> float:
        return self.cells * OCV_CELL_V[-1]

    @property
    def empty_voltage_v(self) -> float:
        return self.cells * OCV_CELL_V[0]

    def open_circuit_voltage_v(self, soc: float) -> float:
        """Pack OCV (V) at state of charge `soc` (clipped to 0..1): the curve interpolated linearly (np.interp's
        arithmetic, for one float)."""
        if not soc > OCV_SOC[0]:
            cell = OCV_CELL_V[0] if soc == soc else soc  # NaN stays NaN
        elif soc >= OCV_SOC[-1]:
            cell = OCV_CELL_V[-1]
        else:
            j = bisect.bisect_right(OCV_SOC, soc) - 1
            cell = OCV_CELL_V[j] if OCV_SOC[j] == soc else _OCV_SLOPES[j] * (soc - OCV_SOC[j]) + OCV_CELL_V[j]
        return self.cells * cell

    def initial(self, soc: float = 1.0) -> BatteryData:
        """A pack at rest charged to `soc` (0..1)."""
        if not (math.isfinite(soc) and 0.0 <= soc <= 1.0):
            raise ValueError(f"battery start charge must be in 0..1, got {soc}")
        ocv = self.open_circuit_voltage_v(soc)
        return BatteryData(soc=soc, voltage_v=ocv, current_a=0.0, mean_current_a=0.0, consumed_mah=0.0,
                           energy_j=0.0)

    def current_a(self, soc: float, power_w: float) -> float:
        """Current (A) that delivers `power_w` at the terminals (the smaller root; capped at maximum power)."""
        return self._current(self.open_circuit_voltage_v(soc), power_w)

    def _current(self, ocv: float, power_w: float) -> float:
        """`current_a` for the open-circuit voltage `ocv` (V)."""
        r = self.internal_resistance_ohm
        discriminant = ocv * ocv - 4.0 * r * power_w
        return (ocv - math.sqrt(max(discriminant, 0.0))) / (2.0 * r)

    def step(self, data: BatteryData, motor_power_w: float, dt_s: float) -> BatteryData:
        """The pack after `dt_s` seconds supplying `motor_power_w` (W electrical) + the idle draw.

        Non-finite power keeps the last current (logged once per run); negative power counts as zero."""
        bad = not math.isfinite(motor_power_w)
        overload = False
        if bad:
            if data.bad_inputs == 0:
                log.warning("non-finite motor power %r: battery keeps the last current (logged once)", motor_power_w)
            current = data.current_a
        else:
            power = max(motor_power_w, 0.0) + self.idle_power_w
            ocv = self.open_circuit_voltage_v(data.soc)
            max_power = self._max_power(ocv)
            overload = power > max_power
            if overload and data.overloads == 0:
                log.warning("battery overload: %.0f W asked, %.0f W at most (current capped; logged once)", power,
                            max_power)
            current = self._current(ocv, power)
        charge_mah = current * dt_s / 3.6
        soc = max(data.soc - charge_mah / self.capacity_mah, 0.0)
        terminal = self.open_circuit_voltage_v(soc) - self.internal_resistance_ohm * current
        alpha = max(min(dt_s / self.current_average_s, 1.0), 1.0 / (data.steps + 1))  # plain mean at first
        return BatteryData(soc=soc, voltage_v=terminal, current_a=current,
                           mean_current_a=data.mean_current_a + alpha * (current - data.mean_current_a),
                           consumed_mah=data.consumed_mah + charge_mah,
                           energy_j=data.energy_j + terminal * current * dt_s, steps=data.steps + 1,
                           bad_inputs=data.bad_inputs + int(bad), overloads=data.overloads + int(overload))

    def max_power_w(self, soc: float) -> float:
        """Largest terminal power (W) of the pack at `soc`: OCV^2 / (4 R)."""
        return self._max_power(self.open_circuit_voltage_v(soc))

    def _max_power(self, ocv: float) -> float:
        """`max_power_w` for the open-circuit voltage `ocv` (V)."""
        return ocv ** 2 / (4.0 * self.internal_resistance_ohm)

    def status(self, data: BatteryData) -> BatteryStatus:
        """What the pack's monitor reports (BATTERY_STATUS content)."""
        if data.soc <= 0.0:
            charge = CHARGE_EMERGENCY
        elif data.soc <= self.critical_fraction:
            charge = CHARGE_CRITICAL
        elif data.soc <= self.low_fraction:
            charge = CHARGE_LOW
        else:
            charge = CHARGE_OK
        left_mah = data.soc * self.capacity_mah
        time_left = left_mah * 3.6 / data.mean_current_a if data.mean_current_a > 1e-6 else math.nan
        return BatteryStatus(voltage_v=data.voltage_v, cell_voltages_v=(data.voltage_v / self.cells,) * self.cells,
                             current_a=data.current_a, consumed_mah=data.consumed_mah, energy_consumed_j=data.energy_j,
                             remaining=data.soc, time_remaining_s=time_left, charge_state=charge)


@dataclass(frozen=True)
class BatteryData:
    """Pack state: state of charge (0..1), terminal voltage (V), current (A) and its running mean (A),
    charge (mAh) and energy (J) drawn since the start; steps taken, counts of rejected inputs and overloads."""

    soc: float
    voltage_v: float
    current_a: float
    mean_current_a: float
    consumed_mah: float
    energy_j: float
    steps: int = 0
    bad_inputs: int = 0
    overloads: int = 0
