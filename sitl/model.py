"""The plant's constants (`PlantModel`: true, seeded-perturbed parameters) and per-step state (`PlantData`).

The true parameters differ from the description the autopilot uses (docs/parameters.md §5): rigid masses and
inertias by a factor 1 + δ, δ ~ U[-0.2, 0.2] (one δ per body mass, one per body inertia), added mass and
damping by δ ~ U[-0.3, 0.3] (one per hull coefficient, one per link for its added mass and one for its
drag), centre of buoyancy of the hull shifted by U[-5, 5] mm per axis. The volumes stay nominal, so the
true vehicle is not exactly neutrally buoyant. Drawn after those, in this order: per drive unit its thrust
coefficients and moment constants (air, water: ±10 %), motor time constant (±20 %) and servo rate (±10 %); the
body's centre of mass (U[-5, 5] mm per axis from the body frame's origin); the tyre and ground (friction,
rolling resistance, contact stiffness and damping: ±20 %); the sensor biases (`SensorBiases`); the direction and
the fraction of `--wind-steady-max` of the steady wind (`sitl.disturbance`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from autopilot.vehicle.description import VehicleDescription
from autopilot.vehicle.hydrodynamics import N_BODIES, HydroBodies, build_hydro_bodies
from autopilot.vehicle.rigid_body import BASE_JOINT, build_model
from sitl.drives.unit import UnitCoefficients

RIGID_SPREAD = 0.2
HYDRO_SPREAD = 0.3
BUOYANCY_CENTRE_SPREAD_M = 0.005
UNIT_SPREADS = {"rotor_thrust_coefficient": 0.1, "water_thrust_coefficient": 0.1, "rotor_moment_constant_m": 0.1,
                "water_moment_constant_m": 0.1, "motor_time_constant_s": 0.2, "servo_rate_rad_s": 0.1}  # per unit
CENTRE_OF_MASS_SPREAD_M = 0.005
GROUND_SPREAD = 0.2  # tyre friction, rolling resistance, contact stiffness and damping
MAG_HARD_IRON_SPREAD_GAUSS = 0.005  # residual after calibration, ~1 % of the 0.48 G field (docs/parameters.md §5)
DVL_SCALE_SPREAD = 0.01  # DVL velocity scale factor (docs/parameters.md §5)
JOINT_ENCODER_OFFSET_SPREAD_RAD = float(np.deg2rad(0.03))  # zero offset after calibration (docs/parameters.md §5)
# how much of the draw a perturbed plant applies (docs/parameters.md §5): "paper", the parametric uncertainty of
# the paper's robustness claim (masses, inertias, added mass, damping, centre of buoyancy); "full", also the drive
# units, the centre of mass, tyre and ground, sensor biases and the steady wind's draw
UNCERTAINTY_LEVELS = ("paper", "full")
DRAW_LOG_NAME = "plant_draw.json"  # `avvms sitl --log-dir DIR` writes `draw_record` to DIR/plant_draw.json


@dataclass(frozen=True)
class PhysicsSwitches:
    """Which effects the plant simulates (all on in normal runs; tests switch some off)."""

    gravity: bool = True
    buoyancy: bool = True
    damping: bool = True  # fluid damping and drag, joint viscous friction
    added_mass: bool = True
    contact: bool = True
    joint_limits: bool = True  # spring-damper end stops at the joint limits


@dataclass(frozen=True)
class ContactParameters:
    """Ground contact at each unit's contact point (docs/drives.md §4, docs/parameters.md §4); [assume] values."""

    stiffness_n_m: float = 2000.0  # normal spring per contact (static deflection ~4 mm at m g / 6)
    damping_n_s_m: float = 60.0  # normal damper per contact (~0.7 of critical per unit share)
    slip_velocity_m_s: float = 0.05  # longitudinal tanh slip scale of a wheel
    lateral_velocity_m_s: float = 0.03  # lateral tanh scale (0.01 is too stiff at 500 Hz: docs/drives.md (4.2))
    foot_velocity_m_s: float = 0.03  # isotropic smooth Coulomb scale of a non-wheel contact
    limit_stiffness_n_m_rad: float = 20.0  # joint end stop
    limit_damping_n_m_s_rad: float = 0.5


@dataclass(frozen=True)
class SensorBiases:
    """Calibration residuals of the plant's sensors, drawn per seed (docs/parameters.md §5); zero / unit scale in
    an unperturbed plant. The autopilot knows none of them."""

    mag_hard_iron_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)  # added to the body-frame field
    dvl_velocity_scale: float = 1.0  # multiplies the measured velocity
    joint_encoder_offset_rad: tuple[float, ...] = (0.0,) * 6  # added to the measured joint angles


@dataclass(frozen=True)
class PlantModel:
    """True vehicle parameters (frozen), the pinocchio model built from them and the switches."""

    description: VehicleDescription  # true (perturbed) parameters
    nominal: VehicleDescription  # what the autopilot believes
    pin_model: pin.Model
    hydro: HydroBodies
    switches: PhysicsSwitches
    contact: ContactParameters
    units: UnitCoefficients  # true per-unit drive coefficients
    sensor_biases: SensorBiases = SensorBiases()
    wind_draw: tuple[float, float] | None = None  # steady wind: (direction rad from north, fraction of the max speed)
    perturbation: dict[str, np.ndarray] = field(default_factory=dict)  # the drawn factors, for logs/tests
    uncertainty: str | None = None  # the level drawn (`UNCERTAINTY_LEVELS`); None: not perturbed

    @classmethod
    def from_description(cls, desc: VehicleDescription, rng: np.random.Generator | None = None, perturb: bool = True,
                         switches: PhysicsSwitches | None = None,
                         contact: ContactParameters | None = None, uncertainty: str = "full") -> PlantModel:
        """Draw the true parameters from `rng` (docs/parameters.md §5) unless `perturb` is False; `uncertainty`
        (`UNCERTAINTY_LEVELS`) says how much of the draw: "paper" draws only the parameters the paper's claim
        covers (the first draws of "full", so a seed gives them the same values at both levels)."""
        if uncertainty not in UNCERTAINTY_LEVELS:
            raise ValueError(f"uncertainty must be one of {UNCERTAINTY_LEVELS}, got {uncertainty!r}")
        switches, contact = switches or PhysicsSwitches(), contact or ContactParameters()
        ones = np.ones(N_BODIES)
        if not perturb:
            return cls(desc, desc, _pin_model(desc, np.zeros(3), switches), build_hydro_bodies(desc).scaled(
                ones, ones, ones), switches, contact, UnitCoefficients.scaled(desc.drives))
        if rng is None:
            raise ValueError("a perturbed plant needs an explicit numpy Generator")
        true_desc, hydro_factors, f = _perturb(desc, rng)
        units, biases, wind_draw, com_offset_m = UnitCoefficients.scaled(true_desc.drives), SensorBiases(), None, 0.0
        if uncertainty == "full":
            f |= _draw_after_the_parameters(desc, rng)
            contact = dataclasses.replace(contact, stiffness_n_m=contact.stiffness_n_m * f["contact_stiffness"],
                                          damping_n_s_m=contact.damping_n_s_m * f["contact_damping"])
            drives = true_desc.drives
            true_desc = dataclasses.replace(true_desc, drives=dataclasses.replace(
                drives, longitudinal_friction=drives.longitudinal_friction * f["tyre_longitudinal_friction"],
                lateral_friction=drives.lateral_friction * f["tyre_lateral_friction"],
                rolling_resistance=drives.rolling_resistance * f["tyre_rolling_resistance"]))
            units = UnitCoefficients.scaled(drives, {name: f["unit_" + name] for name in UNIT_SPREADS})
            biases = SensorBiases(tuple(map(float, f["mag_hard_iron_gauss"])), float(f["dvl_velocity_scale"]),
                                  tuple(map(float, f["joint_encoder_offset_rad"])))
            wind_draw = (float(f["wind_steady_direction_rad"]), float(f["wind_steady_speed_fraction"]))
            com_offset_m = f["body_com_offset_m"]
        factors = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in f.items()}
        return cls(true_desc, desc, _pin_model(true_desc, np.broadcast_to(com_offset_m, (3,)), switches),
                   build_hydro_bodies(true_desc).scaled(*hydro_factors), switches, contact, units, biases, wind_draw,
                   factors, uncertainty)


def _pin_model(desc: VehicleDescription, com_offset_m: np.ndarray, switches: PhysicsSwitches) -> pin.Model:
    """The pinocchio model of `desc` with the body's centre of mass at `com_offset_m` (FRD, m) from the body frame's
    origin (its inertia about the centre of mass unchanged: pinocchio adds the lever)."""
    model = build_model(desc)
    if np.any(com_offset_m):
        body = desc.body
        model.inertias[model.getJointId(BASE_JOINT)] = pin.Inertia(
            body.mass_kg, np.asarray(com_offset_m, dtype=float), np.diag(body.inertia_kg_m2))
    if not switches.gravity:
        model.gravity = pin.Motion.Zero()
    return model


def draw_record(model: PlantModel, seed: int, current_ned_m_s, wind_ned_m_s, disturbance: dict | None = None) -> dict:
    """What the plant drew and the disturbances it applies, for report.json (`drawn_factors`): the seed, whether the
    parameters were perturbed and at which `uncertainty` level, the spreads (docs/parameters.md §5), every drawn
    factor as a list (multiplicative,
    except the offsets and biases in m, gauss and rad and the steady wind's direction (rad) and speed fraction), the
    water current and the wind set (m/s, world NED) and the disturbance's settings and derived values
    (`sitl.disturbance.Disturbance.record`; None: no disturbance)."""
    return {"seed": seed, "perturbed": bool(model.perturbation), "uncertainty": model.uncertainty,
            "spreads": {"rigid": RIGID_SPREAD, "hydro": HYDRO_SPREAD, "buoyancy_centre_m": BUOYANCY_CENTRE_SPREAD_M,
                        "units": UNIT_SPREADS, "centre_of_mass_m": CENTRE_OF_MASS_SPREAD_M, "ground": GROUND_SPREAD,
                        "mag_hard_iron_gauss": MAG_HARD_IRON_SPREAD_GAUSS, "dvl_velocity_scale": DVL_SCALE_SPREAD,
                        "joint_encoder_offset_rad": JOINT_ENCODER_OFFSET_SPREAD_RAD},
            "factors": {k: [float(x) for x in v] for k, v in model.perturbation.items()},
            "current_ned_m_s": [float(x) for x in current_ned_m_s], "wind_ned_m_s": [float(x) for x in wind_ned_m_s],
            "disturbance": disturbance}


def _perturb(desc: VehicleDescription, rng: np.random.Generator):
    """Perturbed description + per-body hydro factors; the draw order is fixed (reproducible per seed)."""
    body, arm = desc.body, desc.arm
    n = len(arm.links)
    f = {
        "body_mass": 1 + rng.uniform(-RIGID_SPREAD, RIGID_SPREAD),
        "body_inertia": 1 + rng.uniform(-RIGID_SPREAD, RIGID_SPREAD),
        "link_mass": 1 + rng.uniform(-RIGID_SPREAD, RIGID_SPREAD, n),
        "link_inertia": 1 + rng.uniform(-RIGID_SPREAD, RIGID_SPREAD, n),
        "hull_added_mass": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, 6),
        "hull_linear_damping": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, 6),
        "hull_quadratic_damping": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, 6),
        "hull_air_drag": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, 6),
        "link_added_mass": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, n),
        "link_damping": 1 + rng.uniform(-HYDRO_SPREAD, HYDRO_SPREAD, n),
        "buoyancy_centre_offset_m": rng.uniform(-BUOYANCY_CENTRE_SPREAD_M, BUOYANCY_CENTRE_SPREAD_M, 3),
    }

    def scale(values, factors):
        return tuple(float(v * k) for v, k in zip(values, np.broadcast_to(factors, (len(values),))))

    new_body = dataclasses.replace(
        body,
        mass_kg=body.mass_kg * f["body_mass"],
        inertia_kg_m2=scale(body.inertia_kg_m2, f["body_inertia"]),
        added_mass=scale(body.added_mass, f["hull_added_mass"]),
        linear_damping=scale(body.linear_damping, f["hull_linear_damping"]),
        quadratic_damping=scale(body.quadratic_damping, f["hull_quadratic_damping"]),
        air_drag=scale(body.air_drag, f["hull_air_drag"]),
        centre_of_buoyancy_m=tuple(float(c) for c in np.add(body.centre_of_buoyancy_m, f["buoyancy_centre_offset_m"])),
    )
    links = tuple(
        dataclasses.replace(lk, mass_kg=lk.mass_kg * f["link_mass"][i],
                            inertia_kg_m2=scale(lk.inertia_kg_m2, f["link_inertia"][i]))
        for i, lk in enumerate(arm.links)
    )
    true_desc = dataclasses.replace(desc, body=new_body, arm=dataclasses.replace(arm, links=links))
    ones = np.ones(1)
    hydro = (np.r_[ones, f["link_added_mass"]], np.r_[ones, f["link_damping"]], np.r_[ones, f["link_damping"]])
    return true_desc, hydro, f


def _draw_after_the_parameters(desc: VehicleDescription, rng: np.random.Generator) -> dict[str, np.ndarray | float]:
    """The draws after `_perturb`'s (fixed order, docs/parameters.md §5): per-unit drive factors, the body's
    centre of mass offset (m), tyre and ground factors, sensor biases (G, scale, rad) and the steady wind's
    direction (rad from north) and fraction of its maximum speed."""
    n_units = len(desc.drives.units)
    f: dict[str, np.ndarray | float] = {
        "unit_" + name: 1 + rng.uniform(-spread, spread, n_units) for name, spread in UNIT_SPREADS.items()}
    f["body_com_offset_m"] = rng.uniform(-CENTRE_OF_MASS_SPREAD_M, CENTRE_OF_MASS_SPREAD_M, 3)
    for name in ("tyre_longitudinal_friction", "tyre_lateral_friction", "tyre_rolling_resistance",
                 "contact_stiffness", "contact_damping"):
        f[name] = 1 + rng.uniform(-GROUND_SPREAD, GROUND_SPREAD)
    f["mag_hard_iron_gauss"] = rng.uniform(-MAG_HARD_IRON_SPREAD_GAUSS, MAG_HARD_IRON_SPREAD_GAUSS, 3)
    f["dvl_velocity_scale"] = 1 + rng.uniform(-DVL_SCALE_SPREAD, DVL_SCALE_SPREAD)
    f["joint_encoder_offset_rad"] = rng.uniform(-JOINT_ENCODER_OFFSET_SPREAD_RAD, JOINT_ENCODER_OFFSET_SPREAD_RAD,
                                                len(desc.arm.links))
    f["wind_steady_direction_rad"] = rng.uniform(0.0, 2.0 * np.pi)
    f["wind_steady_speed_fraction"] = rng.uniform(0.0, 1.0)
    return f


@dataclass
class ActuatorCommand:
    """One control period's command (validated and clamped by the caller; the plant clamps again).

    motor: (6,) normalized in [-1, 1]; by unit role: rotor w = clip(u, 0, 1) * rotor_max_speed, thruster
    w = u * water_max_speed, wheel: forward rolling speed setpoint u * wheel_max_speed (speed-controlled,
    torque limited by wheel_max_torque; positive = rolling towards body +x); transition: motor stopped.
    bevel_rad: (6,) commanded bevel angles (rad, any real value, wrapped). joint_torque: (6,) N m.
    """

    motor: np.ndarray = field(default_factory=lambda: np.zeros(6))
    bevel_rad: np.ndarray = field(default_factory=lambda: np.zeros(6))
    joint_torque: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class PlantData:
    """Per-step state and outputs of the plant (world NED, body FRD, SI)."""

    t_s: float = 0.0
    q: np.ndarray = field(default_factory=lambda: np.zeros(13))  # [p_ned, quat x y z w, q_arm]
    v: np.ndarray = field(default_factory=lambda: np.zeros(12))  # [v_body, w_body, qdot]
    v_dot: np.ndarray = field(default_factory=lambda: np.zeros(12))  # last generalized acceleration
    beta: np.ndarray = field(default_factory=lambda: np.zeros(6))  # bevel angles (rad, wrapped to [-pi, pi))
    beta_cmd: np.ndarray = field(default_factory=lambda: np.zeros(6))
    motor_cmd: np.ndarray = field(default_factory=lambda: np.zeros(6))  # normalized command in force
    motor_speed: np.ndarray = field(default_factory=lambda: np.zeros(6))  # rad/s (wheel role: wheel speed)
    thrust: np.ndarray = field(default_factory=lambda: np.zeros(6))  # N along the unit axis
    role: np.ndarray = field(default_factory=lambda: np.zeros(6, dtype=np.int64))
    unit_submerged_fraction: np.ndarray = field(default_factory=lambda: np.zeros(6))
    normal_force: np.ndarray = field(default_factory=lambda: np.zeros(6))  # N
    wheel_torque: np.ndarray = field(default_factory=lambda: np.zeros(6))  # N m, forward rolling sense (wheel role)
    contact_mask: int = 0  # bit i: unit i touches the ground
    submerged_fraction: float = 0.0  # hull, 0..1
    body_submerged_fraction: np.ndarray = field(default_factory=lambda: np.zeros(N_BODIES))
    joint_effort: np.ndarray = field(default_factory=lambda: np.zeros(6))  # applied motor torques (N m)
    accel_body: np.ndarray = field(default_factory=lambda: np.zeros(3))  # base-origin acceleration, FRD (m/s²)
    motor_power_w: float = 0.0
    step_count: int = 0
