"""Drive units of the plant: bevel servo, motor lag and the unit's role/medium-scaled forces."""

from sitl.drives.motor import JointMotors, MotorLag
from sitl.drives.servo import BevelServo
from sitl.drives.unit import DriveUnits, UnitCoefficients, UnitLoads

__all__ = ["BevelServo", "DriveUnits", "JointMotors", "MotorLag", "UnitCoefficients", "UnitLoads"]
