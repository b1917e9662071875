"""Time-series recorder: one CSV row per control step (vehicle time), for scenario reports and plots.

Columns: t, phase, domain, armed; vehicle position NED and attitude (quaternion x, y, z, w) measured and
desired; arm joints measured and desired; end-effector position NED and attitude measured and desired;
commanded body wrench [F; M] FRD; joint torques; unit thrusts; the estimated body linear velocity (FRD, m/s).
The measured columns are the autopilot's estimate; scenario reports score them against the plant's truth log
(avvms/scenarios/report.py, docs/paper.md).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def _names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(n)]


COLUMNS = (["t", "phase", "domain", "armed"] + _names("p", 3) + _names("quat", 4) + _names("p_d", 3)
           + _names("quat_d", 4) + _names("q", 6) + _names("q_d", 6) + _names("ee", 3) + _names("ee_quat", 4)
           + _names("ee_d", 3) + _names("ee_quat_d", 4) + _names("wrench", 6) + _names("tau_q", 6)
           + _names("thrust", 6) + _names("vel_body", 3))


N_VALUES = len(COLUMNS) - 4  # the float columns after t, phase, domain, armed
_VALUES_FORMAT = ",".join(["%.9g"] * N_VALUES)  # as f"{x:.9g}" per value, in one formatting call per row
_CSV_SPECIAL = (",", '"', "\r", "\n")  # the excel dialect's delimiter, quote character and line terminator


def _csv_text(text: str) -> str:
    """`text` as one field of the csv module's excel dialect (QUOTE_MINIMAL: quoted only when it must be)."""
    if any(ch in text for ch in _CSV_SPECIAL):
        return '"' + text.replace('"', '""') + '"'
    return text


def _floats(values: np.ndarray | list[float] | tuple[float, ...]) -> list[float]:
    """`values` as a list of Python floats' values (one `tolist` for an array)."""
    return values.tolist() if isinstance(values, np.ndarray) else list(values)


class Recorder:
    """Appends rows to `path`: a block of `flush_every` rows (lists of Python floats), formatted and written (then
    flushed) when full and on close, so a step only collects its numbers."""

    def __init__(self, path: str | Path, flush_every: int = 250):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", newline="")  # noqa: SIM115 - closed in close()
        csv.writer(self._file).writerow(COLUMNS)
        self.flush_every = flush_every
        self._rows: list[list[float]] = []
        self._heads: list[str] = []  # per buffered row: "t,phase,domain,armed,"
        self._phase: str | None = None  # the last row's phase and its CSV field
        self._phase_field = ""

    def record(self, t: float, phase: str, domain: int, armed: bool, q: np.ndarray, q_d: np.ndarray,
               ee: np.ndarray, ee_d: np.ndarray, wrench: np.ndarray, tau_q: np.ndarray, thrust: np.ndarray,
               vel_body: np.ndarray) -> None:
        """q, q_d: pinocchio configurations (13); ee, ee_d: [p (3), quat x,y,z,w (4)]; vel_body: estimated body
        linear velocity (FRD, m/s). Arrays or sequences of floats."""
        ql, qdl = _floats(q), _floats(q_d)
        row = ql[:7]  # one list grown in place, in COLUMNS order
        row += qdl[:7]
        row += ql[7:]
        row += qdl[7:]
        for values in (ee, ee_d, wrench, tau_q, thrust, vel_body):
            row += values.tolist() if isinstance(values, np.ndarray) else values
        if len(row) != N_VALUES:
            raise ValueError(f"recorder row of {len(row)} values, expected {N_VALUES}")
        self._rows.append(row)
        if phase is not self._phase:  # the phase changes a few times per run: quoted once per change
            self._phase, self._phase_field = phase, _csv_text(phase)
        self._heads.append(f"{t:.6f},{self._phase_field},{int(domain)},{int(armed)},")
        if len(self._rows) == self.flush_every:
            self._write()

    def _write(self) -> None:
        """Format the buffered rows (CRLF, as the csv module ends them), write and flush them."""
        self._file.write("".join(f"{head}{_VALUES_FORMAT % tuple(values)}\r\n"
                                 for head, values in zip(self._heads, self._rows, strict=True)))
        self._file.flush()
        self._heads.clear()
        self._rows.clear()

    def close(self) -> None:
        self._write()
        self._file.close()
