"""The plant's power model (sitl/power.py, docs/power.md) against hand-computed values, and the truth log's power and
energy columns against the battery (in process)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from autopilot.vehicle.domains import DriveRole
from autopilot.vehicle.loader import load_description
from mav_bridge.defaults import DEFAULT_HOME
from sitl.battery import BatteryModel
from sitl.drives import UnitCoefficients
from sitl.power import PowerConstants, PowerModel
from sitl.stepper import PlantConfig, build_stepper
from sitl.truth_log import COLUMNS, MOTION_COLUMNS

ROTOR, WHEEL, THRUSTER = int(DriveRole.ROTOR), int(DriveRole.WHEEL), int(DriveRole.THRUSTER)
# docs/power.md §2, written out by hand (not read from PowerConstants): 11-inch and 76 mm discs, FM 0.55 / 0.47,
# motor 0.80 x ESC 0.95; the description's k_f, k_w and densities (autopilot/vehicle/avvms.toml)
ROTOR_AREA_M2 = math.pi * (11 * 0.0254 / 2) ** 2
THRUSTER_AREA_M2 = math.pi * (0.076 / 2) ** 2
CHAIN = 0.80 * 0.95
K_F, K_W, RHO_AIR, RHO_WATER = 1.269e-5, 3.04e-4, 1.225, 1000.0


@pytest.fixture(scope="module")
def desc():
    return load_description()


def _model(desc, factors=None) -> PowerModel:
    return PowerModel.build(desc.drives, desc.environment, UnitCoefficients.scaled(desc.drives, factors))


def _hover(desc, bevel_deg: float) -> tuple[float, float]:
    """Per-unit rotor thrust (N) and speed (rad/s) holding the vehicle's weight with all six bevels at `bevel_deg`
    (docs/drives.md (1.1): the axis' vertical share cos b + (1 - cos b) cos^2 45 deg)."""
    c = math.cos(math.radians(bevel_deg))
    thrust = desc.total_mass_kg * desc.environment.gravity_m_s2 / (6 * (c + (1 - c) * 0.5))
    return thrust, math.sqrt(thrust / K_F)


def _propulsion(model: PowerModel, roles, speed, submerged) -> float:
    return model.propulsion.electrical_w(roles, speed, submerged)


def _unit0(model: PowerModel, role: int, omega: float, submerged: float) -> float:
    """Propeller power of unit 0 alone (the others wheels at rest)."""
    return _propulsion(model, [role] + [WHEEL] * 5, [omega] + [0.0] * 5, [submerged] + [0.0] * 5)


@pytest.mark.parametrize("bevel_deg, total_w", [(70.0, 1406.0), (0.0, 772.0)])
def test_hover_power_is_momentum_theory_over_the_figure_of_merit_and_the_drive_chain(desc, bevel_deg, total_w):
    """Six rotors in air at hover: P = T^1.5 / (FM sqrt(2 rho A)) / (eta_m eta_esc) per unit (docs/power.md
    (1.1)-(1.3)); measured 1406 W with today's fixed 70 deg bevels (11.30 N per rotor), 772 W with vertical axes
    (7.58 N)."""
    thrust, omega = _hover(desc, bevel_deg)
    by_hand = 6 * thrust ** 1.5 / (0.55 * math.sqrt(2 * RHO_AIR * ROTOR_AREA_M2)) / CHAIN
    got = _propulsion(_model(desc), [ROTOR] * 6, [omega] * 6, [0.0] * 6)
    assert got == pytest.approx(by_hand, rel=1e-12)
    assert got == pytest.approx(total_w, abs=1.0)


def test_the_air_figure_of_merit_agrees_with_the_rotor_reaction_torque(desc):
    """Cross-check (docs/power.md (3.1)): the shaft power Q w = kappa_r k_f w^3 the plant's drag torque implies is
    the momentum-theory shaft power with FM 0.549, 0.2 % below the documented 0.55's."""
    thrust, omega = _hover(desc, 70.0)
    shaft_by_torque = desc.drives.rotor_moment_constant_m * thrust * omega
    shaft_by_momentum = _unit0(_model(desc), ROTOR, omega, 0.0) * CHAIN
    assert shaft_by_momentum / shaft_by_torque == pytest.approx(0.998, abs=0.001)


def test_a_thruster_in_water_and_a_half_submerged_unit_blend_the_two_media(desc):
    """Full water: the T200-sized disc in water with FM 0.47 (155.4 W electrical at the maximum speed's 30.36 N); half
    submerged: half the air rotor's power plus half the thruster's at the same speed (docs/power.md (1.4), as
    docs/drives.md (3.1) blends thrust)."""
    model = _model(desc)
    omega = 316.0
    water = (K_W * omega ** 2) ** 1.5 / (0.47 * math.sqrt(2 * RHO_WATER * THRUSTER_AREA_M2)) / CHAIN
    air = (K_F * omega ** 2) ** 1.5 / (0.55 * math.sqrt(2 * RHO_AIR * ROTOR_AREA_M2)) / CHAIN
    assert _unit0(model, THRUSTER, -omega, 1.0) == pytest.approx(water, rel=1e-12)  # reverse: |T|
    assert water == pytest.approx(155.4, abs=0.1)
    assert _unit0(model, THRUSTER, omega, 0.5) == pytest.approx(0.5 * air + 0.5 * water, rel=1e-12)


def test_a_unit_with_a_stronger_or_draggier_prop_draws_as_its_reaction_torque_says(desc):
    """Per-unit coefficients (docs/power.md (1.2)): at one speed, k_f x 1.1 draws 1.1 x (as kappa k w^3 does), kappa
    x 1.2 draws 1.2 x; the nominal units draw alike."""
    factors = {"rotor_thrust_coefficient": np.array([1.1, 1, 1, 1, 1, 1]),
               "rotor_moment_constant_m": np.array([1, 1.2, 1, 1, 1, 1])}
    model = _model(desc, factors)
    per_unit = [_propulsion(model, [ROTOR if j == i else WHEEL for j in range(6)], [900.0] * 6, [0.0] * 6)
                for i in range(6)]
    assert per_unit[0] / per_unit[2] == pytest.approx(1.1, rel=1e-12)
    assert per_unit[1] / per_unit[2] == pytest.approx(1.2, rel=1e-12)
    assert per_unit[2:] == pytest.approx([per_unit[2]] * 4, rel=1e-15)


def test_wheels_joints_and_servos(desc):
    """A wheel at 1.5 N m and 10 rad/s: 15 W / 0.76 = 19.7 W (its unit makes no propeller power); a joint at 2 N m and
    0.5 rad/s: 1 W / 0.70; servos: 8 W each moving, 1 W each holding (docs/power.md (1.5)-(1.7))."""
    model = _model(desc)
    zeros = [0.0] * 6
    speeds = [10.0] + [0.0] * 5
    wheel = model.electrical_w([WHEEL] * 6, speeds, zeros, [1.5] + [0.0] * 5, zeros, zeros, zeros, zeros)
    assert wheel == pytest.approx(15.0 / CHAIN + 6 * 1.0, rel=1e-12)
    joints = model.electrical_w([WHEEL] * 6, zeros, zeros, zeros, [2.0] + [0.0] * 5, [-0.5] + [0.0] * 5, zeros, zeros)
    assert joints == pytest.approx(1.0 / 0.70 + 6 * 1.0, rel=1e-12)
    moving = model.electrical_w([WHEEL] * 6, zeros, zeros, zeros, zeros, zeros, zeros, [0.01, 0.0, 0.02, 0, 0, 0])
    assert moving == pytest.approx(2 * 8.0 + 4 * 1.0, rel=1e-12)


@pytest.mark.parametrize("bad", [{"rotor_figure_of_merit": 0.0}, {"esc_efficiency": 1.5},
                                 {"thruster_prop_diameter_m": math.nan}, {"servo_hold_w": -1.0}])
def test_bad_constants_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        PowerConstants(**bad)


def test_a_plant_at_rest_draws_the_servos_holding_and_the_battery_adds_the_avionics(tmp_path):
    """On its wheels, motors off: the plant's actuator power is the six servos holding (6 W), and the truth log's pack
    power is that plus the avionics' base load (8 W, `BatteryModel.idle_power_w`) over the pack's current; every row's
    energy step is its power over the 8 ms step, and the last energy is the battery's."""
    path = tmp_path / "truth.csv"
    stepper, desc = build_stepper(PlantConfig(home=DEFAULT_HOME, domain="drive", truth_log_path=str(path)))
    drive = desc.drives.bevel_for_domain("drive")
    for _ in range(5):
        assert stepper.advance(np.zeros(6), drive, np.zeros(6))
    stepper.close()
    assert stepper.plant.data.motor_power_w == pytest.approx(6.0, abs=1e-3)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0][:len(MOTION_COLUMNS)]) == MOTION_COLUMNS and tuple(rows[0]) == COLUMNS  # old columns first
    table = {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(COLUMNS)}
    assert table["power_w"][1:] == pytest.approx(6.0 + BatteryModel().idle_power_w, abs=1e-3)
    np.testing.assert_allclose(np.diff(table["energy_j"]), table["power_w"][1:] * 0.008, rtol=1e-12)
    assert table["energy_j"][-1] == stepper.battery_data.energy_j
    np.testing.assert_array_equal(table["beta0"], stepper.plant.data.beta[0])  # the plant's wrapped true bevel
