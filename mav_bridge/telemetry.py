"""The subscriber behind `avvms telemetry`: per-key rate, age and latest value; JSON lines; recording.

Reads Zenoh only (not MAVLink). Latched streams (status, statustext) arrive for late joiners through an advanced
subscriber with history; vehicle presence comes from the `alive` liveliness tokens.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, TextIO

import zenoh
from zenoh import ext

RATE_WINDOW_S = 2.0


@dataclass
class StreamStats:
    """What the table shows for one key; times are monotonic s."""

    count: int = 0
    last_rx: float = 0.0
    latest: Any = None
    arrivals: deque = field(default_factory=deque)

    def add(self, value: Any, now: float) -> None:
        self.count += 1
        self.last_rx = now
        self.latest = value
        self.arrivals.append(now)
        while self.arrivals and now - self.arrivals[0] > RATE_WINDOW_S:
            self.arrivals.popleft()

    def rate_hz(self, now: float) -> float:
        recent = [a for a in self.arrivals if now - a <= RATE_WINDOW_S]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-6)


def summarize(value: Any, width: int) -> str:
    """Compact one-line text of a payload (floats to 4 significant digits, `seq` dropped), cut to `width`."""
    def compact(v: Any) -> Any:
        if isinstance(v, float):
            return float(f"{v:.4g}")
        if isinstance(v, list):
            return [compact(x) for x in v]
        if isinstance(v, dict):
            return {k: compact(x) for k, x in v.items() if k != "seq"}
        return v
    text = json.dumps(compact(value), separators=(",", ":")) if not isinstance(value, str) else value
    return text if len(text) <= width else text[: max(0, width - 1)] + "…"


class TelemetryTable:
    """Per-key statistics and vehicle presence, rendered as a text table."""

    def __init__(self) -> None:
        self.streams: dict[str, StreamStats] = {}
        self.alive: dict[str, bool] = {}

    def on_sample(self, key: str, value: Any, now: float) -> None:
        self.streams.setdefault(key, StreamStats()).add(value, now)

    def on_liveliness(self, key: str, alive: bool) -> None:
        self.alive[key] = alive

    def render(self, now: float, width: int = 140) -> str:
        key_w = max([len(k) for k in self.streams] + [24])
        lines = [f"{'KEY':<{key_w}} {'RATE/Hz':>8} {'AGE/s':>7} {'N':>8}  LATEST"]
        for key in sorted(self.streams):
            s = self.streams[key]
            head = f"{key:<{key_w}} {s.rate_hz(now):8.1f} {now - s.last_rx:7.2f} {s.count:8d}  "
            lines.append(head + summarize(s.latest, width - len(head)))
        for key in sorted(self.alive):
            lines.append(f"{key:<{key_w}} {'ALIVE' if self.alive[key] else 'GONE':>8}")
        if len(lines) == 1:
            lines.append("(no samples yet)")
        return "\n".join(lines)


def decode_payload(sample: zenoh.Sample) -> Any:
    data = sample.payload.to_bytes()
    try:
        return json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return {"payload_hex": data.hex()[:256], "encoding": str(sample.encoding)}


def run(session: zenoh.Session, key_expr: str, alive_expr: str, *, json_out: TextIO | None, record: TextIO | None,
        table_out: TextIO | None, stop: threading.Event, duration_s: float | None = None,
        table_period_s: float = 0.5, clear_screen: bool = False) -> int:
    """Subscribe until `stop` (or `duration_s`); returns the number of samples received."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    table = TelemetryTable()
    sub = ext.declare_advanced_subscriber(
        session, key_expr, lambda s: inbox.put(("sample", str(s.key_expr), decode_payload(s), time.time())),
        history=ext.HistoryConfig(detect_late_publishers=True, max_samples=1), recovery=None,
        subscriber_detection=False)
    live = session.liveliness().declare_subscriber(
        alive_expr, lambda s: inbox.put(("alive", str(s.key_expr), s.kind == zenoh.SampleKind.PUT, time.time())),
        history=True)
    start = time.monotonic()
    next_render = start + table_period_s
    received = 0
    try:
        while not stop.is_set() and (duration_s is None or time.monotonic() - start < duration_s):
            try:
                kind, key, value, rx = inbox.get(timeout=0.05)
            except queue.Empty:
                kind = None
            now = time.monotonic()
            if kind == "sample":
                received += 1
                table.on_sample(key, value, now)
                line = json.dumps({"key": key, "rx": rx, "value": value}, separators=(",", ":"))
                for out in (json_out, record):
                    if out is not None:
                        out.write(line + "\n")
            elif kind == "alive":
                table.on_liveliness(key, value)
                if json_out is not None:
                    json_out.write(json.dumps({"key": key, "rx": rx, "alive": value}) + "\n")
            if now >= next_render:
                next_render = now + table_period_s
                for out in (json_out, record):
                    if out is not None:
                        out.flush()
                if table_out is not None:
                    table_out.write(("\x1b[H\x1b[2J" if clear_screen else "\n") + table.render(now) + "\n")
                    table_out.flush()
    finally:
        for out in (json_out, record):
            if out is not None:
                out.flush()
        live.undeclare()
        sub.undeclare()
    return received
