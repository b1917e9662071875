"""The failure failsafes (docs/faults.md §4): COM_ACT_FAIL_ACT for a failed motor / servo, COM_NAV_FAIL_ACT for a
failed navigation sensor the domain uses."""

from __future__ import annotations

from autopilot.estimation.base import DVL, GPS, MOTOR, Failure
from autopilot.modes.failsafe import (
    FailsafeAction,
    FailsafeInputs,
    FailsafeKind,
    FailsafeMonitor,
    FailsafeSettings,
    failed_parts,
)
from autopilot.modes.navigation import Domain


def test_defaults_warn_on_actuators_land_on_navigation_sensors():
    monitor, settings = FailsafeMonitor(), FailsafeSettings()
    motor, gps = Failure(MOTOR, 3, 5.0, "speed 0 of 900 rad/s"), Failure(GPS, 1, 6.0, "no data for 0.50 s")
    events = monitor.update(FailsafeInputs(5.0, True, None, False, None, 1.0, *failed_parts((motor,), Domain.FLY)),
                            settings)
    assert [(e.kind, e.action) for e in events] == [(FailsafeKind.ACTUATOR_FAILURE, FailsafeAction.WARN)]
    assert "motor 3" in events[0].text
    events = monitor.update(FailsafeInputs(6.0, True, None, False, None, 1.0,
                                           *failed_parts((motor, gps), Domain.FLY)), settings)
    assert [(e.kind, e.action) for e in events] == [(FailsafeKind.NAV_SENSOR_FAILURE, FailsafeAction.LAND)]


def test_only_the_sensors_the_domain_uses_count():
    gps, dvl = Failure(GPS, 1, 1.0, ""), Failure(DVL, 1, 1.0, "")
    assert failed_parts((gps, dvl), Domain.FLY) == ((), ("gps",))
    assert failed_parts((gps, dvl), Domain.SWIM) == ((), ("dvl",))
    assert failed_parts((), Domain.DRIVE) == ((), ())
