"""Dispatcher: udpin links (the GCS talks first) and handler routing over real UDP sockets."""

from __future__ import annotations

import time

from pymavlink import mavutil

from autopilot.gcs.dispatcher import Dispatcher, LinkSpec
from avvms.ports import free_udp_port
from mav_bridge import dialect


def test_udpin_link_receives_routes_and_replies_to_sender():
    dialect.use_in_mavutil()
    port = free_udp_port()
    disp = Dispatcher([LinkSpec("in", f"udpin://127.0.0.1:{port}")])
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=245, source_component=190)
    got, peers = [], []
    disp.register("HEARTBEAT", lambda m, link: got.append((m.get_srcSystem(), link.name)))
    disp.on_new_peer(lambda link, sysid, compid: peers.append((link.name, sysid, compid)))
    try:
        gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
        deadline = time.monotonic() + 2.0
        while not got and time.monotonic() < deadline:
            disp.poll()
            time.sleep(0.01)
        assert got == [(245, "in")] and peers == [("in", 245, 190)]
        disp.broadcast(dialect.load().MAVLink_statustext_message(6, b"hello", 0, 0))
        m = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=2.0)
        assert m is not None and m.text == "hello" and m.get_srcSystem() == 1
    finally:
        disp.close()
        gcs.close()


def test_handler_exception_does_not_stop_dispatch():
    dialect.use_in_mavutil()
    port = free_udp_port()
    disp = Dispatcher([LinkSpec("in", f"udpin://127.0.0.1:{port}")])
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=245, source_component=190)
    seen = []
    disp.register("HEARTBEAT", lambda m, link: 1 / 0)
    disp.register("HEARTBEAT", lambda m, link: seen.append(m))
    try:
        gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
        deadline = time.monotonic() + 2.0
        while not seen and time.monotonic() < deadline:
            disp.poll()
            time.sleep(0.01)
        assert len(seen) == 1
    finally:
        disp.close()
        gcs.close()
