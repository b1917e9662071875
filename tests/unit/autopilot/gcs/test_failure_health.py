"""SYS_STATUS health of detected failures (docs/faults.md §3): the failed part's bit present and not healthy, the
others untouched."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.estimation.base import DVL, GPS, GYRO, MAG, MOTOR, SERVO, Failure
from autopilot.gcs import telemetry
from autopilot.modes.navigation import Domain
from tests.unit.autopilot.gcs.test_estimator_messages import CONVERGED, health_bits, snapshot_of
from tests.unit.autopilot.navigation.harness import PointVehicle


@pytest.mark.parametrize("part, bit", [(MOTOR, telemetry.MOTORS), (SERVO, telemetry.MOTORS), (GPS, telemetry.GPS),
                                       (GYRO, telemetry.GYRO), (MAG, telemetry.MAG), (DVL, telemetry.VISION)])
def test_a_failure_clears_its_bit_only(part, bit):
    vehicle = PointVehicle(Domain.DRIVE)
    present0, health0 = health_bits(snapshot_of(vehicle, CONVERGED))
    failed = dataclasses.replace(CONVERGED, failures=(Failure(part, 2, 1.0, "test"),))
    present, health = health_bits(snapshot_of(vehicle, failed))
    assert present & bit and not health & bit
    assert health | bit == health0 | bit and present | bit == present0 | bit
