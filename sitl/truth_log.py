"""The plant's truth log: `DIR/truth.csv` under `avvms sitl --log-dir DIR`, one row per step taken (and one for
the initial state), read by the scenario reports to score tracking and estimation against plant truth.

Columns (SI units; docs/hil.md §8):

    t_s                      vehicle time of the step, time_usec / 1e6 (repr-exact: the float's shortest repr)
    x, y, z                  base (body origin) position, world NED (m)
    qx, qy, qz, qw           base attitude, quaternion body FRD -> NED (pinocchio order x, y, z, w)
    vx, vy, vz, wx, wy, wz   base twist in body FRD (pinocchio LOCAL, data.v[0:6]; m/s, rad/s)
    q0 ... q5                arm joint angles (rad)
    ee_x, ee_y, ee_z         end-effector frame position, world NED (m), from the plant's true (perturbed) model
    ee_qx, ee_qy, ee_qz, ee_qw   end-effector attitude (frame -> NED, x, y, z, w), as
                             autopilot.vehicle.rigid_body.end_effector_pose computes it
    contact_mask             ground-contact bit mask, bit i = drive unit i touching
    submerged_fraction       submerged fraction of the hull (0..1)
    beta0 ... beta5          true bevel angles of the drive units (rad, wrapped to [-pi, pi))
    power_w                  electrical power the battery delivers over the step, terminal voltage x current (W;
                             the actuators' power of sitl.power plus the avionics' base load, docs/power.md)
    energy_j                 electrical energy the battery has delivered since the plant started (J)

The last eight columns came with issue 13, after the others (a reader of the older 29 columns finds them in
place); without a battery model power_w and energy_j are nan.

Rows are kept in memory and written as whole lines, one write and flush per FLUSH_PERIOD_US of vehicle time (and by
`close`, which the CLI calls on exit, also after SIGTERM / SIGINT): a SIGKILLed plant leaves a file readable up to
its last flush, every line whole (docs/hil.md §8). The failure injections applied go to `faults.csv` beside it
(`sitl.faults`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from autopilot.vehicle.rigid_body import end_effector_pose
from sitl.sensors import contact_state

MOTION_COLUMNS = ("t_s", "x", "y", "z", "qx", "qy", "qz", "qw", "vx", "vy", "vz", "wx", "wy", "wz",
                  "q0", "q1", "q2", "q3", "q4", "q5", "ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy", "ee_qz", "ee_qw",
                  "contact_mask", "submerged_fraction")  # the columns of the truth logs before issue 13
BEVEL_COLUMNS = tuple(f"beta{i}" for i in range(6))
ENERGY_COLUMNS = ("power_w", "energy_j")
COLUMNS = MOTION_COLUMNS + BEVEL_COLUMNS + ENERGY_COLUMNS
FLUSH_PERIOD_US = 1_000_000  # vehicle time between writes of the rows kept (us): 1 s, 125 rows at 125 Hz


class TruthLog:
    """Writes the truth rows of one plant (its true pinocchio model `pin_model`) to a CSV file at `path`: the header
    at once, then the rows kept since the last write whenever a row is FLUSH_PERIOD_US past it (the first row too)."""

    def __init__(self, path: str | Path, pin_model: pin.Model):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._model, self._data = pin_model, pin_model.createData()
        self._file = self.path.open("w", newline="")
        self._file.write(",".join(COLUMNS) + "\n")
        self._file.flush()
        self._kept: list[str] = []  # whole lines not yet written
        self._flush_at_usec = 0  # write the kept rows once a row is at or past this vehicle time
        self.rows = 0

    def write(self, time_usec: int, data: Any, battery: Any = None) -> None:
        """One row for the plant snapshot `data` (PlantData) at vehicle time `time_usec` (us) with the battery's
        state `battery` after the step (`sitl.battery.BatteryData`; None: no battery, power and energy nan)."""
        q = np.asarray(data.q, dtype=float)
        ee = end_effector_pose(self._model, self._data, q)
        contact = contact_state(data)
        values = [time_usec / 1e6, *q[0:7].tolist(), *np.asarray(data.v[0:6], dtype=float).tolist(),
                  *q[7:13].tolist(), *ee.tolist()]
        power, energy = (battery.voltage_v * battery.current_a, battery.energy_j) if battery is not None \
            else (math.nan, math.nan)
        tail = [*np.asarray(data.beta, dtype=float).tolist(), power, energy]
        self._kept.append(",".join(map(repr, values)) + f",{contact.contact_mask},{contact.submerged_fraction!r},"
                          + ",".join(map(repr, tail)) + "\n")
        self.rows += 1
        if time_usec >= self._flush_at_usec:
            self._flush_at_usec = time_usec + FLUSH_PERIOD_US
            self.flush()

    def flush(self) -> None:
        """Write the kept rows, whole lines in one write, and flush them to the operating system."""
        if self._kept and not self._file.closed:
            self._file.write("".join(self._kept))
            self._file.flush()
            self._kept.clear()

    def close(self) -> None:
        """Write what is kept and close the file (idempotent)."""
        if not self._file.closed:
            self.flush()
            self._file.close()
