"""`avvms.fuzz` on a CI budget (docs/fuzzing.md): 5 000 hostile frames to each port of a real vehicle (plant,
autopilot, bridge processes on free 127.0.0.1 ports) and to a plant of the fuzzer's own, a 1 000 COMMAND_LONG/s
flood, with the full run's pass criteria: no crash, no hang, the hold kept, RSS bounded, every kind of drop
counted. The 100 000-frame run is `python -m avvms.fuzz` (docs/fuzzing.md §4)."""

from __future__ import annotations

from avvms.fuzz.run import FuzzConfig, run


def test_every_port_survives_hostile_frames(tmp_path):
    # the vehicle free-runs (--speed 0) and its time rate is not bounded (min_rate 0): on this shared machine the
    # wall-clock rate measures the other tests' load (1.3-3.3 vehicle s per wall s measured at load 16); the hang
    # criteria are the autopilot's CPU s per vehicle s against its own before the fuzz (measured 0.09 -> 0.13 under
    # 2 000 GCS frames/s) and the longest gap between two LOCAL_POSITION_NED (measured <= 0.6 s)
    report = run(FuzzConfig(seed=12, frames=5000, rate_hz=2000.0, flood_seconds=1.0, speed=0.0, min_rate=0.0,
                            max_gap_s=3.0, run_dir=tmp_path))
    summary = report.summary()
    assert report.passed, summary
    by_name = {p.name: p for p in report.phases}
    assert {name: p.sent.frames >= 5000 for name, p in by_name.items() if name != "flood"} == dict.fromkeys(
        ("hil-client", "hil-second", "gcs", "api", "bridge"), True), summary
    assert by_name["flood"].sent.frames >= 500, summary  # 1 000/s for 1 s (measured 877-1 001, fewer under load)
    # every kind of drop shows in the counts the processes log when they stop (measured for 5 000 frames: gcs
    # link bad data ~2 100, truncated ~780, unknown id ~330; the fuzzer's HIL connection ~2 500 bad prefixes)
    for link in ("gcs", "api"):
        counts = report.logs.links[link]
        assert {"bad data", "truncated frame", "unknown message id"} <= set(counts), summary
    assert any(c.get("bad:Bad prefix", 0) > 100 and "controls:non-finite" in c for c in report.logs.hil_connections), \
        summary
    assert report.logs.hil_refused >= 20, summary  # each second client refused (measured 58)
    # the bridge binds to its vehicle's source: every hostile datagram from the fuzzer's socket is dropped unread
    assert report.logs.bridge.get("foreign_source", 0) == by_name["bridge"].sent.writes, summary
