"""Dispatcher: link specs from the CLI flags."""

from __future__ import annotations

from autopilot.gcs.dispatcher import bridge_rates, default_link_specs


def test_default_link_specs_with_instance_offset():
    specs = default_link_specs(extra=("udpout://127.0.0.1:15000",), instance=2)
    assert [(s.name, s.url) for s in specs] == [
        ("gcs", "udpout://127.0.0.1:14552"), ("api", "udpout://127.0.0.1:14542"),
        ("bridge", "udpout://127.0.0.1:14562"), ("out0", "udpout://127.0.0.1:15002")]
    assert specs[2].stream_rates_hz == bridge_rates(125.0)
    assert specs[2].stream_rates_hz["ATTITUDE_QUATERNION"] == 125.0
