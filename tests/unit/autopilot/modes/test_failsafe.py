"""Failsafe monitor: vehicle-time timers, edge triggering, actions from settings."""

from __future__ import annotations

import math

from autopilot.modes.failsafe import FailsafeAction, FailsafeInputs, FailsafeKind, FailsafeMonitor, FailsafeSettings

S = FailsafeSettings(gcs_loss_timeout_s=5.0, gcs_loss_action=FailsafeAction.LAND, offboard_loss_timeout_s=1.0)


def inputs(t, gcs=0.0, off_active=False, off=None, battery=1.0, armed=True):
    return FailsafeInputs(t, armed, gcs, off_active, off, battery)


def test_gcs_loss_fires_once_after_timeout_and_clears():
    m = FailsafeMonitor()
    assert m.update(inputs(4.9), S) == []
    ev = m.update(inputs(5.01), S)
    assert [(e.kind, e.action, e.cleared) for e in ev] == [(FailsafeKind.GCS_LOSS, FailsafeAction.LAND, False)]
    assert "5 s" in ev[0].text and "LAND" in ev[0].text
    assert m.update(inputs(9.0), S) == []
    ev = m.update(inputs(9.1, gcs=9.0), S)
    assert ev[0].cleared and m.active == frozenset()


def test_no_gcs_ever_heard_or_disarmed_no_failsafe():
    m = FailsafeMonitor()
    assert m.update(inputs(100.0, gcs=None), S) == []
    assert m.update(inputs(100.0, armed=False), S) == []


def test_offboard_loss_only_in_offboard():
    m = FailsafeMonitor()
    assert m.update(inputs(3.0, gcs=3.0, off=1.0), S) == []
    ev = m.update(inputs(3.0, gcs=3.0, off_active=True, off=1.0), S)
    assert ev[0].kind == FailsafeKind.OFFBOARD_LOSS and ev[0].action == FailsafeAction.HOLD


def test_battery_low_then_critical():
    m = FailsafeMonitor()
    ev = m.update(inputs(1.0, gcs=1.0, battery=0.12), S)
    assert [e.kind for e in ev] == [FailsafeKind.BATTERY_LOW] and ev[0].action == FailsafeAction.WARN
    ev = m.update(inputs(2.0, gcs=2.0, battery=0.05), S)
    assert {(e.kind, e.cleared) for e in ev} == {(FailsafeKind.BATTERY_CRITICAL, False),
                                                 (FailsafeKind.BATTERY_LOW, True)}
    assert m.update(inputs(3.0, gcs=3.0, battery=math.nan), S)[0].cleared
