"""Dispatcher: udpin links (the GCS talks first), handler routing and held datagrams over real UDP sockets."""

from __future__ import annotations

import socket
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


def test_held_frames_leave_in_datagrams_of_at_most_max_datagram_bytes():
    """Between `hold` and `release` a link's frames join datagrams (each under MAX_DATAGRAM_BYTES, frames whole)
    that pymavlink parses into the same messages, in order; after `release` each send is its own datagram."""
    from autopilot.gcs.dispatcher import MAX_DATAGRAM_BYTES, mavlink

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.2)
    dispatcher = Dispatcher([LinkSpec("gcs", f"udpout://127.0.0.1:{rx.getsockname()[1]}")])
    try:
        def datagrams():
            out = []
            try:
                while True:
                    out.append(rx.recv(65536))
            except TimeoutError:
                return out

        dispatcher.hold()
        link = dispatcher.links[0]
        sent = [link.send(mavlink.MAVLink_statustext_message(6, f"message {k}".encode(), 0, 0)) for k in range(3)]
        assert datagrams() == []  # held
        sent += [link.send(mavlink.MAVLink_statustext_message(6, f"message {k}".encode(), 0, 0))
                 for k in range(3, 100)]
        dispatcher.release()
        got = datagrams()
        assert 1 < len(got) < 100 and all(len(d) <= MAX_DATAGRAM_BYTES for d in got)
        assert b"".join(got) == b"".join(sent)
        parser = mavlink.MAVLink(None)
        texts = [m.text for d in got for m in parser.parse_buffer(d)]
        assert texts == [f"message {k}" for k in range(100)]
        link.send(mavlink.MAVLink_statustext_message(6, b"at once", 0, 0))
        assert [m.text for m in parser.parse_buffer(datagrams()[0])] == ["at once"]
    finally:
        dispatcher.close()
        rx.close()


def test_a_second_thread_sending_during_a_held_step_loses_nothing_and_keeps_the_sequence_order():
    """The loop steps the server in one thread; a frame another thread sends meanwhile joins the held datagrams,
    and the sequence numbers arrive in order (a GCS counts gaps as loss)."""
    import threading

    from autopilot.gcs.dispatcher import mavlink

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.2)
    dispatcher = Dispatcher([LinkSpec("gcs", f"udpout://127.0.0.1:{rx.getsockname()[1]}")])
    link = dispatcher.links[0]
    try:
        dispatcher.hold()
        other = threading.Thread(target=lambda: [link.send(mavlink.MAVLink_statustext_message(6, b"other", 0, 0))
                                                 for _ in range(200)])
        other.start()
        for _ in range(200):
            link.send(mavlink.MAVLink_statustext_message(6, b"stepper", 0, 0))
        other.join()
        dispatcher.release()
        parser, got = mavlink.MAVLink(None), []
        try:
            while True:
                got += parser.parse_buffer(rx.recv(65536)) or []
        except TimeoutError:
            pass
        assert sorted(m.text for m in got) == ["other"] * 200 + ["stepper"] * 200
        assert [m.get_seq() for m in got] == [k % 256 for k in range(400)]
    finally:
        dispatcher.close()
        rx.close()
