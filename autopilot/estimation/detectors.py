"""Land and water detectors from sensors, not truth (docs/detectors.md).

`LandDetector` decides "rests on the ground" from the vertical speed, the commanded collective thrust, the
specific force and the body rates with PX4-style hysteresis (docs/detectors.md §1); `WaterDetector` decides "in
the water" from a pressure step and the DVL's bottom lock, and the hull's submerged fraction from the depth
(docs/detectors.md §2). Both take one `DetectorInput` per estimator step; inputs are the estimator's (NED / FRD,
SI). Bad input (non-finite, time going back) is counted by reason in `rejected`, logged, and holds the last
decision.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass
from enum import Enum

import numpy as np

from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.domains import Domain, DriveRole
from autopilot.vehicle.hydrodynamics import submerged_fraction

log = logging.getLogger(__name__)

_THRUST_ROLES = (DriveRole.ROTOR, DriveRole.THRUSTER)
_TIME_EPS_S = 1e-6  # hold times are met to 1 us (sensor stamps are whole microseconds)


@dataclass(slots=True)
class DetectorInput:
    """What both detectors read at one estimator step (vehicle time t_s in s); built every step, so a slotted
    plain dataclass (a frozen one costs ~3 µs more to build), treated as read-only.

    vel_ned_m_s: EKF velocity (NED, m/s); specific_force_frd: bias-corrected accelerometer (FRD, m/s^2);
    rates_frd: bias-corrected gyro (FRD, rad/s); pressure_pa: raw absolute pressure at the body origin;
    surface_pressure_pa: the EKF's predicted pressure at the water surface (nan: no water in the world);
    depth_m: EKF body-origin depth below the surface (+ = below; nan: no water); dvl_valid: the DVL has bottom
    lock (this ping or held since the last one); collective_up_n: last commanded thrust along body -z (N), 0
    before the first command; bevel_rad, role: measured bevel angles and drive roles, from which the estimator
    computes `domain` and `collective_up_n` (the detectors' rules read those two).
    """

    t_s: float
    domain: Domain
    vel_ned_m_s: np.ndarray
    specific_force_frd: np.ndarray
    rates_frd: np.ndarray
    pressure_pa: float
    surface_pressure_pa: float
    depth_m: float
    dvl_valid: bool
    collective_up_n: float
    bevel_rad: np.ndarray
    role: tuple[int, ...]


def collective_up_n(desc: VehicleDescription, bevel_rad: np.ndarray, role: tuple[int, ...],
                    thrust_n: np.ndarray) -> float:
    """Body-up (-z FRD) sum (N) of the commanded per-unit thrusts `thrust_n` along the units' axes at the bevels
    `bevel_rad`; units in wheel or transition role give no thrust (docs/detectors.md §1).

    The axis' up component is the third row of docs/drives.md (1.1), cos b + (1 - cos b) cos^2 g, whatever the
    bevel azimuth (`geometry.bevel_axis_frd`)."""
    cos_g2 = math.cos(desc.drives.bevel_inclination_rad) ** 2
    total = 0.0
    for thrust, bevel, r in zip(np.asarray(thrust_n, dtype=float).tolist(), np.asarray(bevel_rad, dtype=float).tolist(),
                                role):
        if r in _THRUST_ROLES:
            cos_b = math.cos(bevel)
            total += thrust * (cos_b + (1.0 - cos_b) * cos_g2)
    return total


class Hysteresis:
    """A boolean that turns true after its condition held `to_true_s` and false after it failed `to_false_s`
    (PX4's systemlib::Hysteresis). A fresh one takes its first condition at once."""

    def __init__(self, to_true_s: float, to_false_s: float = 0.0):
        self.to_true_s, self.to_false_s = to_true_s, to_false_s
        self.state: bool | None = None
        self._differs_since_s = math.nan  # when the condition began to differ from the state (nan: it agrees)

    def update(self, condition: bool, t_s: float) -> bool:
        if self.state is None:
            self.state = condition
        if condition == self.state:
            self._differs_since_s = math.nan
            return self.state
        if math.isnan(self._differs_since_s):
            self._differs_since_s = t_s
        if t_s - self._differs_since_s >= (self.to_true_s if condition else self.to_false_s) - _TIME_EPS_S:
            self.state, self._differs_since_s = condition, math.nan
        return self.state

    def reset(self, state: bool | None = None) -> None:
        """Forget the history; with `state`, hold it (a differing condition is timed from the next update)."""
        self.state, self._differs_since_s = state, math.nan


class _InputGate:
    """Rejects non-finite or out-of-order inputs with a counted, logged reason."""

    def __init__(self, name: str):
        self.name = name
        self.rejected: Counter[str] = Counter()
        self.last_t_s = -math.inf

    def accept(self, t_s: float, values: tuple[float, ...]) -> bool:
        """True for a finite, in-order time and finite `values` (the inputs a detector uses)."""
        reason = ""
        if not math.isfinite(t_s) or t_s < self.last_t_s:
            reason = "time not finite or going back"
        elif not all(map(math.isfinite, values)):
            reason = "non-finite input"
        if reason:
            self.rejected[reason] += 1
            if self.rejected[reason] == 1 or self.rejected[reason] % 1000 == 0:
                log.warning("%s: input at t=%s rejected (%s, %d so far); holding the last decision", self.name,
                            t_s, reason, self.rejected[reason])
            return False
        self.last_t_s = t_s
        return True

    def reset(self) -> None:
        self.rejected.clear()
        self.last_t_s = -math.inf


def pressure_excess_pa(inp: DetectorInput) -> float:
    """Measured pressure above the predicted surface pressure (Pa); nan without water in the world."""
    return inp.pressure_pa - inp.surface_pressure_pa


def hull_fraction(desc: VehicleDescription, depth_m: float) -> float:
    """Submerged fraction (0..1) of the level hull box whose body origin is `depth_m` below the surface
    (docs/detectors.md §2; the plant's `hydrodynamics.submerged_fraction` of the hull); 0 for nan."""
    if not math.isfinite(depth_m):
        return 0.0
    centre_m = depth_m + desc.body.centre_of_buoyancy_m[2]  # FRD z of the hull centre: level, depth = origin's + it
    if abs(centre_m) >= 0.5 * desc.body.height_m:  # clear of the surface: dry or fully under (no array maths)
        return 0.0 if centre_m < 0.0 else 1.0
    return float(submerged_fraction(centre_m, desc.body.height_m, False))


# ------------------------------------------------------------------------------------------------ land
class LandState(Enum):
    """The FLY stages of the land detector (PX4's ground contact and landed; maybe-landed is merged into landed)."""

    AIRBORNE = 0
    GROUND_CONTACT = 1
    LANDED = 2


@dataclass(frozen=True)
class LandDetectorParams:
    """Thresholds and hysteresis times (docs/detectors.md §1: PX4 MulticopterLandDetector defaults, scaled)."""

    vz_max_m_s: float = 0.25  # |vz| bound of ground contact (PX4 LNDMC_Z_VEL_MAX)
    landed_widening: float = 2.5  # factor on vz_max and rot_max once on the ground (PX4)
    low_collective: float = 0.6  # ground contact: collective below this fraction of hover (PX4 with a hover estimate)
    accel_tol_m_s2: float = 1.5  # ground contact: | |f| - g | below it (no vertical acceleration)
    rot_max_rad_s: float = math.radians(20.0)  # landed: roll / pitch rate below it (PX4 LNDMC_ROT_MAX)
    t_contact_s: float = 0.15  # hold time of ground contact (PX4 LNDMC_TRIG_TIME / 3 = 0.33 s, scaled 0.45)
    t_landed_s: float = 0.15  # hold time of landed after ground contact (idem)
    climb_vz_m_s: float = 0.1  # take-off: collective above hover and climbing faster than this
    freefall_m_s2: float = 2.0  # free fall: |f| below it (PX4 LNDMC_FFALL_THR) ...
    t_freefall_s: float = 0.2  # ... held this long (PX4 0.3 s, scaled); also DRIVE's hold time either way
    wet_pa: float = 50.0  # FLY: pressure this far above the surface pressure means the water carries it
    drive_vz_max_m_s: float = math.nan  # DRIVE: |vz| bound (nan: r w_max sin(atan mu), the wheels' best climb)
    drive_load: float = 0.5  # DRIVE: body-up specific force above this fraction of g (wheels loaded)


class LandDetector:
    """Ground contact and landed from sensors (docs/detectors.md §1). `update` returns True when landed (FLY) or
    on its wheels (DRIVE); never in SWIM. `state` is the FLY stage."""

    def __init__(self, desc: VehicleDescription, params: LandDetectorParams = LandDetectorParams()):
        self.params = params
        d = desc.drives
        self._hull_in_water_depth_m = -0.5 * desc.body.height_m - desc.body.centre_of_buoyancy_m[2]  # fraction 0
        self.g = desc.environment.gravity_m_s2
        self.hover_n = desc.total_mass_kg * self.g
        climb = d.wheel_radius_m * d.wheel_max_speed_rad_s * math.sin(math.atan(d.longitudinal_friction))
        self.drive_vz_max_m_s = params.drive_vz_max_m_s if math.isfinite(params.drive_vz_max_m_s) else climb
        self._gate = _InputGate("land detector")
        self.rejected = self._gate.rejected  # by reason (cleared, not replaced, by reset)
        self._contact = Hysteresis(params.t_contact_s)
        self._landed = Hysteresis(params.t_landed_s)
        self._freefall = Hysteresis(params.t_freefall_s)
        self._wheels = Hysteresis(params.t_freefall_s, params.t_freefall_s)
        self.state = LandState.AIRBORNE
        self._domain: Domain | None = None
        self._result = False

    def reset(self) -> None:
        self._gate.reset()
        for h in (self._contact, self._landed, self._freefall, self._wheels):
            h.reset()
        self.state, self._domain, self._result = LandState.AIRBORNE, None, False

    def update(self, inp: DetectorInput) -> bool:
        """True when the vehicle rests on the ground (docs/detectors.md §1)."""
        f, w = inp.specific_force_frd, inp.rates_frd
        vz, f_norm, f_up = float(inp.vel_ned_m_s[2]), math.hypot(f[0], f[1], f[2]), -float(f[2])
        rate_xy = math.hypot(w[0], w[1])
        if not self._gate.accept(inp.t_s, (vz, f_norm, rate_xy, inp.collective_up_n)):
            return self._result
        if inp.domain != self._domain:
            self._carry_over(inp.domain)
        freefall = self._freefall.update(f_norm < self.params.freefall_m_s2, inp.t_s)
        if inp.domain == Domain.SWIM:
            self._result = False
        elif inp.domain == Domain.DRIVE:
            self._result = self._drive(inp.t_s, vz, f_up)
        else:
            self._result = self._fly(inp, vz, f_norm, rate_xy, freefall) == LandState.LANDED
        return self._result

    def _carry_over(self, domain: Domain) -> None:
        """A domain change keeps what is known: on the ground stays on the ground, out of SWIM is airborne; a
        fresh detector takes its first sample's verdict at once (PX4 starts landed)."""
        fresh = self._domain is None
        on_ground = None if fresh else self._result and self._domain in (Domain.DRIVE, Domain.FLY)
        self._domain = domain
        self.state = LandState.LANDED if on_ground and domain == Domain.FLY else LandState.AIRBORNE
        self._contact.reset(on_ground)
        self._landed.reset(on_ground)
        self._wheels.reset(on_ground)

    def _drive(self, t_s: float, vz: float, f_up: float) -> bool:
        """Wheels loaded (body-up specific force above drive_load g; free fall fails it) and |vz| within what
        the wheels can climb, held t_freefall_s either way."""
        return self._wheels.update(f_up > self.params.drive_load * self.g and abs(vz) < self.drive_vz_max_m_s, t_s)

    def _fly(self, inp: DetectorInput, vz: float, f_norm: float, rate_xy: float, freefall: bool) -> LandState:
        """Two stages with hysteresis: ground contact (t_contact_s), then landed (t_landed_s)."""
        p = self.params
        on_ground = self.state != LandState.AIRBORNE
        widen = p.landed_widening if on_ground else 1.0
        # in the water: the sensor wet, or the hull reaching the water at the EKF depth (its fraction > 0); nan: dry
        wet = pressure_excess_pa(inp) > p.wet_pa or inp.depth_m > self._hull_in_water_depth_m
        if on_ground:
            took_off = inp.collective_up_n > self.hover_n and vz < -p.climb_vz_m_s
            contact_now = not (took_off or abs(vz) > widen * p.vz_max_m_s or freefall or wet)
        else:
            contact_now = (abs(vz) < p.vz_max_m_s and inp.collective_up_n < p.low_collective * self.hover_n
                           and abs(f_norm - self.g) < p.accel_tol_m_s2 and not freefall and not wet)
        contact = self._contact.update(contact_now, inp.t_s)
        still = rate_xy < widen * p.rot_max_rad_s
        landed = self._landed.update(contact and still, inp.t_s)
        self.state = LandState.LANDED if landed else LandState.GROUND_CONTACT if contact else LandState.AIRBORNE
        return self.state


# ------------------------------------------------------------------------------------------------ water
@dataclass(frozen=True)
class WaterDetectorParams:
    """Thresholds (docs/detectors.md §2). wet_pa / dry_pa: the pressure sensor is wetted above wet_pa over the
    surface pressure (5 mm of water) and dry again below dry_pa (2 mm), each held t_wet_s / t_dry_s;
    carried_collective: with the sensor dry, the EKF's depth gives a fraction only while the collective is below
    this fraction of the hover collective (the thrust response: the water carries part of the weight)."""

    wet_pa: float = 50.0
    dry_pa: float = 20.0
    t_wet_s: float = 0.02
    t_dry_s: float = 0.2
    carried_collective: float = 0.8


class WaterDetector:
    """In the water (pressure step or DVL bottom lock) and the hull's submerged fraction (docs/detectors.md §2).
    `update` returns (in_water, submerged fraction 0..1)."""

    def __init__(self, desc: VehicleDescription, params: WaterDetectorParams = WaterDetectorParams()):
        self.params, self.desc = params, desc
        env = desc.environment
        self.rho_g = env.water_density_kg_m3 * env.gravity_m_s2
        self.hover_n = desc.total_mass_kg * env.gravity_m_s2
        self._gate = _InputGate("water detector")
        self.rejected = self._gate.rejected  # by reason (cleared, not replaced, by reset)
        self._wetted = Hysteresis(params.t_wet_s, params.t_dry_s)
        self._result = (False, 0.0)

    def reset(self) -> None:
        self._gate.reset()
        self._wetted.reset()
        self._result = (False, 0.0)

    def update(self, inp: DetectorInput) -> tuple[bool, float]:
        """(in the water, hull submerged fraction) of this step (docs/detectors.md §2)."""
        if not math.isfinite(inp.surface_pressure_pa) or not math.isfinite(inp.depth_m):
            self._result = (False, 0.0) if self._gate.accept(inp.t_s, ()) else self._result
            return self._result  # no water in the world
        if not self._gate.accept(inp.t_s, (inp.pressure_pa, inp.collective_up_n)):
            return self._result
        p = self.params
        excess = pressure_excess_pa(inp)
        wetted = self._wetted.update(excess > (p.dry_pa if self._wetted.state else p.wet_pa), inp.t_s)
        if wetted:
            fraction = hull_fraction(self.desc, excess / self.rho_g)
        elif inp.collective_up_n < p.carried_collective * self.hover_n:
            fraction = hull_fraction(self.desc, min(inp.depth_m, p.wet_pa / self.rho_g))
        else:
            fraction = 0.0  # the rotors carry the weight: a hull "in" at the EKF's depth is the filter's error
        self._result = (wetted or bool(inp.dvl_valid), fraction)
        return self._result
