"""sitl.battery: the 4S LiPo pack against its equivalent circuit (P = V I, V = OCV - R I, dQ = I dt)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from mav_bridge.defaults import DEFAULT_CONTROL_PERIOD_S
from sitl.battery import CHARGE_CRITICAL, CHARGE_EMERGENCY, CHARGE_LOW, CHARGE_OK, OCV_SOC, BatteryData, BatteryModel

DT = DEFAULT_CONTROL_PERIOD_S


def run(model: BatteryModel, data: BatteryData, power_w: float, seconds: float) -> BatteryData:
    for _ in range(int(round(seconds / DT))):
        data = model.step(data, power_w, DT)
    return data


def test_open_circuit_voltage_spans_a_4s_lipo_and_falls_with_charge():
    model = BatteryModel()
    assert model.open_circuit_voltage_v(1.0) == pytest.approx(16.8) == model.full_voltage_v
    assert model.open_circuit_voltage_v(0.0) == pytest.approx(14.0) == model.empty_voltage_v
    socs = np.linspace(0.0, 1.0, 201)
    assert np.all(np.diff([model.open_circuit_voltage_v(s) for s in socs]) > 0)
    assert model.open_circuit_voltage_v(-0.5) == pytest.approx(14.0)  # clipped outside 0..1
    assert model.initial(0.5).voltage_v == pytest.approx(model.open_circuit_voltage_v(0.5))  # at rest: OCV
    assert OCV_SOC[0] == 0.0 and OCV_SOC[-1] == 1.0


def test_current_delivers_the_power_at_the_terminals():
    """I solves P = (OCV - R I) I; the terminal voltage of the next state is OCV(s') - R I."""
    model = BatteryModel(idle_power_w=0.0)
    for soc, power in ((1.0, 500.0), (0.4, 1500.0), (0.05, 50.0)):
        current = model.current_a(soc, power)
        terminal = model.open_circuit_voltage_v(soc) - model.internal_resistance_ohm * current
        assert terminal * current == pytest.approx(power, rel=1e-9)
        assert current < model.open_circuit_voltage_v(soc) / (2 * model.internal_resistance_ohm)  # smaller root
    after = model.step(model.initial(0.4), 1500.0, DT)
    assert after.voltage_v == pytest.approx(model.open_circuit_voltage_v(after.soc)
                                            - model.internal_resistance_ohm * after.current_a)
    assert after.voltage_v < model.open_circuit_voltage_v(0.4)  # sag under load


def test_charge_and_energy_bookkeeping_at_constant_power():
    model = BatteryModel(capacity_mah=5000.0, idle_power_w=8.0)
    first = model.step(model.initial(1.0), 592.0, DT)
    data = run(model, first, 592.0, 60.0 - DT)  # 600 W in total for a minute
    assert data.energy_j == pytest.approx(600.0 * 60.0, rel=1e-3)  # what the motors and avionics got
    mean_current = 0.5 * (first.current_a + data.current_a)  # the voltage falls almost linearly here
    assert data.consumed_mah == pytest.approx(mean_current * 60.0 / 3.6, rel=0.01)
    assert data.soc == pytest.approx(1.0 - data.consumed_mah / 5000.0, rel=1e-12)
    assert data.mean_current_a == pytest.approx(data.current_a, rel=0.02)  # steady load: the mean follows


def test_motors_drain_faster_than_idle():
    model = BatteryModel()
    idle = run(model, model.initial(0.8), 0.0, 30.0)
    hover = run(model, model.initial(0.8), 700.0, 30.0)
    assert idle.current_a == pytest.approx(model.current_a(idle.soc, model.idle_power_w), rel=1e-6)
    assert hover.consumed_mah > 50.0 * idle.consumed_mah > 0.0
    assert hover.soc < idle.soc < 0.8
    assert hover.voltage_v < idle.voltage_v


def test_full_discharge_remaining_monotonic_charge_states_and_clamped_at_empty():
    model = BatteryModel(capacity_mah=100.0)  # a small pack: empty within ~40 s at 700 W
    data, remaining, states, voltages = model.initial(1.0), [], [], []
    for _ in range(6000):
        data = model.step(data, 700.0, DT)
        status = model.status(data)
        remaining.append(status.remaining)
        states.append(status.charge_state)
        voltages.append(model.open_circuit_voltage_v(data.soc))
    assert np.all(np.diff(remaining) <= 0) and np.all(np.diff(voltages) <= 0)
    assert remaining[-1] == 0.0 and data.soc == 0.0  # never negative
    assert data.consumed_mah > 100.0  # the load keeps drawing after empty; the count goes on
    assert [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]] == [
        CHARGE_OK, CHARGE_LOW, CHARGE_CRITICAL, CHARGE_EMERGENCY]
    first_low = states.index(CHARGE_LOW)
    assert remaining[first_low] <= model.low_fraction < remaining[first_low - 1]


def test_time_remaining_from_the_mean_current():
    model = BatteryModel(capacity_mah=10000.0)
    data = run(model, model.initial(0.5), 700.0, 20.0)
    status = model.status(data)
    assert status.time_remaining_s == pytest.approx(data.soc * 10000.0 * 3.6 / data.mean_current_a)
    assert data.soc * 36000 / 52 < status.time_remaining_s < data.soc * 36000 / 44  # ~48 A at 700 W, 14.5 V
    assert math.isnan(BatteryModel(idle_power_w=0.0).status(BatteryModel().initial()).time_remaining_s)
    assert status.cell_voltages_v == pytest.approx((data.voltage_v / 4,) * 4)


def test_bad_power_keeps_the_last_current_and_is_logged_once(caplog):
    model = BatteryModel()
    data = run(model, model.initial(0.9), 300.0, 1.0)
    with caplog.at_level(logging.WARNING, logger="sitl.battery"):
        for bad in (math.nan, math.inf, -math.inf, math.nan):
            after = model.step(data, bad, DT)
            assert after.current_a == data.current_a and after.soc < data.soc
            assert all(math.isfinite(getattr(after, f)) for f in ("soc", "voltage_v", "consumed_mah", "energy_j"))
            data = after
    assert data.bad_inputs == 4
    assert sum("non-finite motor power" in r.message for r in caplog.records) == 1
    negative = model.step(model.initial(0.9), -200.0, DT)  # no regeneration: counts as zero motor power
    assert negative.current_a == pytest.approx(model.current_a(0.9, model.idle_power_w))


def test_overload_is_capped_at_the_maximum_power(caplog):
    model = BatteryModel()
    with caplog.at_level(logging.WARNING, logger="sitl.battery"):
        data = model.step(model.initial(1.0), 1e6, DT)
        data = model.step(data, 1e6, DT)
    assert data.current_a == pytest.approx(model.open_circuit_voltage_v(1.0) / (2 * model.internal_resistance_ohm),
                                           rel=1e-3)
    assert data.overloads == 2 and sum("overload" in r.message for r in caplog.records) == 1


def test_invalid_parameters_are_refused():
    for kwargs in ({"capacity_mah": 0.0}, {"capacity_mah": math.nan}, {"cells": 0}, {"cells": 11},
                   {"internal_resistance_ohm": -1.0}, {"idle_power_w": math.inf}):
        with pytest.raises(ValueError, match="battery"):
            BatteryModel(**kwargs)
    for soc in (-0.1, 1.1, math.nan):
        with pytest.raises(ValueError, match="0..1"):
            BatteryModel().initial(soc)
