"""The fuzz run's pass criteria (docs/fuzzing.md §3): processes alive, RSS growth, the vehicle's time rate and hold
while a port is under fuzz, and the rejection counts the processes log when they stop.

psutil is not a dependency: RSS is VmRSS of /proc/PID/status.
"""

from __future__ import annotations

import ast
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from avvms.fuzz.targets import Sample, drift_m

_LINK_REJECTED = re.compile(r"link (\w+): rejected frames (\{.*\})")
_HIL_COUNTS = re.compile(r"disconnected \((.*?)\) at t=.*?\[counts: (.*)\]")
_BRIDGE_STOPPED = re.compile(r"stopped: (.*)$", re.MULTILINE)
CRASH_MARKS = ("Traceback (most recent call last)", "handler for", "could not bridge", "parser error")
"""Log text of an exception caught on a path a frame took: a handler that raised is a bug even if caught."""


def rss_kb(pid: int) -> int:
    """Resident set size (kB) of process `pid` (VmRSS of /proc/PID/status); 0 if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def cpu_s(pid: int) -> float:
    """CPU time (s, user + system) process `pid` has used (/proc/PID/stat utime, stime); 0 if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class VehicleWindow:
    """The vehicle seen on its GCS link while one port was fuzzed: vehicle-time rate (vehicle s per wall s), the
    autopilot's CPU cost (its CPU s per vehicle s: what the fuzz costs it, whatever else loads the machine), the
    longest wall-time gap between two LOCAL_POSITION_NED (s), the position drift (m) and the samples used."""

    rate: float
    cpu_per_vehicle_s: float
    max_gap_s: float
    drift_m: float
    samples: int


def vehicle_window(samples: Sequence[Sample], autopilot_cpu_s: float) -> VehicleWindow:
    """Rate, CPU cost, longest gap and drift over `samples` (wall-time order), the autopilot having used
    `autopilot_cpu_s` of CPU meanwhile."""
    if len(samples) < 2:
        return VehicleWindow(0.0, math.inf, math.inf, 0.0, len(samples))
    wall = samples[-1].wall_s - samples[0].wall_s
    vehicle = samples[-1].vehicle_s - samples[0].vehicle_s
    rate = vehicle / wall if wall > 0 else 0.0
    cost = autopilot_cpu_s / vehicle if vehicle > 0 else math.inf
    gap = max(b.wall_s - a.wall_s for a, b in zip(samples, samples[1:], strict=False))
    return VehicleWindow(rate, cost, gap, drift_m([s.ned for s in samples]), len(samples))


@dataclass
class LogFindings:
    """What the processes logged: rejection counts per link / connection / bridge and the crash marks found."""

    links: dict[str, dict[str, int]] = field(default_factory=dict)
    hil_connections: list[dict[str, int]] = field(default_factory=list)
    hil_refused: int = 0
    bridge: dict[str, int] = field(default_factory=dict)
    crashes: list[str] = field(default_factory=list)


def read_logs(autopilot: Path | None, plants: Sequence[Path], bridge: Path | None) -> LogFindings:
    """Parse the children's logs after they stopped (the counts are logged at close)."""
    found = LogFindings()
    for path in (autopilot, *plants, bridge):
        if path is None or not path.exists():
            continue
        text = path.read_text(errors="replace")
        for line in text.splitlines():
            if any(mark in line for mark in CRASH_MARKS):
                found.crashes.append(f"{path.name}: {line.strip()[:200]}")
        if path == autopilot:
            for name, counts in _LINK_REJECTED.findall(text):
                found.links[name] = ast.literal_eval(counts)
        elif path == bridge:
            for match in _BRIDGE_STOPPED.findall(text):  # "stopped: <published counts>; dropped: <drops>"
                published, _, dropped = match.partition("; dropped: ")
                found.bridge = {**_counts(published, " "), **_counts(dropped, " ")}
        else:
            found.hil_refused += text.count("refused a second client")
            for _reason, counts in _HIL_COUNTS.findall(text):
                found.hil_connections.append(_counts(counts, ": "))
    return found


def _counts(text: str, separator: str) -> dict[str, int]:
    """"name<separator>count, ..." as a dict (items without a count are skipped)."""
    out = {}
    for item in text.split(", "):
        name, _, count = item.rpartition(separator)
        if name and count.isdigit():
            out[name] = int(count)
    return out
