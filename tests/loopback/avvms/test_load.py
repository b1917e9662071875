"""Fleet load (issue 12 item 8, docs/crash_safety.md §5): `avvms.bench.load` runs the real `avvms sim --instances N
--speed 1` and watches every vehicle's heartbeat, Zenoh pose and status, and processes. The short budget (CI) is 2
vehicles for 10 s; `--full-budget` runs the documented 10 vehicles for 5 minutes."""

from __future__ import annotations

import socket

import pytest

from avvms.bench import load
from avvms.bench.load import CHILDREN, format_report, run_load
from avvms.ports import LOOPBACK


@pytest.mark.slow
def test_a_paced_fleet_streams_at_rate_without_loss(budget):
    instances, seconds = budget.pick((2, 10.0), (10, 300.0))
    report = run_load(instances, seconds)
    print(format_report(report))
    assert report.sim_exit_code == 0  # SIGTERM at the end: every child stopped cleanly
    assert [v.sysid for v in report.vehicles] == list(range(1, instances + 1))
    for v in report.vehicles:
        assert all(v.alive.get(name) for name in CHILDREN), v
        assert v.pose_lost == 0 and v.status_lost == 0, v  # no Zenoh sample lost (seq contiguous)
        assert 0.8 <= v.heartbeat_hz <= 1.2, v  # 1 Hz; measured 1.00 (3 vehicles, 15 s; 2 vehicles, 10 s)
        assert v.pose_hz >= 0.9 * v.pose_expected_hz, v  # the control rate at real time; measured 125.0 of 125
        assert 1.0 <= v.status_hz <= 5.0, v  # docs/interfaces.md §5; measured 1.9
        assert v.real_time_factor >= 0.9, v  # paced at 1; measured 1.00


def test_a_lost_bridge_port_is_a_new_start_on_new_ports(monkeypatch, capfd):
    """The bridge's MAVLink input is the UDP port the autopilot sends to (`--bridge-out`), picked free by the bench
    and bound only by the bridge, the last child of a vehicle to start: a port another process takes in between is
    a start on new ports, not a failed run (a CI run lost one this way: `[Errno 98] Address already in use`)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind((LOOPBACK, 0))
        busy = taken.getsockname()[1]
        real, picks = load.free_port_block, []

        def pick(kind: int, n: int) -> int:  # hil, gcs, api, bridge, zenoh: the first start's bridge port is taken
            picks.append(busy if len(picks) == 3 else real(kind, n))
            return picks[-1]

        monkeypatch.setattr(load, "free_port_block", pick)
        report = run_load(1, 1.0)
    assert len(picks) == 10 and picks.count(busy) == 1  # two starts of five port blocks; the second on free ones
    assert "lost a free port (start 1 of 3)" in capfd.readouterr().err
    assert report.sim_exit_code == 0 and all(report.vehicles[0].alive.values()), format_report(report)
    assert report.vehicles[0].pose_lost == 0 and report.vehicles[0].pose_hz > 0, format_report(report)
