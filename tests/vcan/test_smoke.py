"""Smoke tests of the real-SocketCAN tier: the kernel, python-can and can-utils together.

These prove that the tier runs on a real vcan (not python-can's virtual bus), and pin the
python-can 4.6.1 socketcan behaviour that the daemon's reconnect logic relies on when an
interface goes down or disappears (see the conftest docstring for the summary).
"""

from __future__ import annotations

import errno
import socket
import struct
import subprocess
import time

import can
import pytest

CAN_EFF_FLAG = 0x80000000

# Absence checks ("nothing more arrives") use short timeouts: vcan delivers a frame to every
# socket's receive queue before the sender's send()/cansend returns, so a frame that was
# going to arrive is already queued.


def _drain(bus: can.BusABC) -> None:
    while bus.recv(timeout=0) is not None:
        pass


def _recv_op_error(bus: can.BusABC, timeout_s: float) -> can.CanOperationError | None:
    """recv once; return the CanOperationError it raised, or None if it returned."""
    try:
        bus.recv(timeout=timeout_s)
    except can.CanOperationError as error:
        return error
    return None


def _assert_wraps_oserror(error: BaseException, expected_errno: int) -> None:
    assert isinstance(error, can.CanOperationError)
    assert not isinstance(error, OSError)  # python-can wraps, it does not re-raise
    assert error.error_code == expected_errno, (error, errno.errorcode.get(error.error_code))
    assert isinstance(error.__cause__, OSError)
    assert error.__cause__.errno == expected_errno


def test_python_can_roundtrip_with_kernel_timestamp_and_kernel_filters(
    socketcan_bus, cansend, scaled
):
    filters = [{"can_id": 0x123, "can_mask": 0x7FF, "extended": False}]
    bus = socketcan_bus(receive_own_messages=True, can_filters=filters)

    # the filter lives in the kernel (CAN_RAW_FILTER), not in python-can's software path
    assert bus._is_filtered is True
    raw = bus.socket.getsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, 64)
    assert struct.unpack("=II", raw) == (0x123, 0x7FF | CAN_EFF_FLAG)
    assert bus.protocol == can.CanProtocol.CAN_20

    t_before = time.time()
    bus.send(can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False))
    t_after = time.time()
    # Received later than it arrived: a kernel (SO_TIMESTAMPNS) timestamp stays at arrival,
    # a user-space one would be after the sleep.
    time.sleep(0.3)
    rx = bus.recv(timeout=scaled(2.0))
    assert rx is not None, "own frame not received back (receive_own_messages)"
    assert (rx.arbitration_id, bytes(rx.data), rx.is_extended_id) == (0x123, b"\x01\x02\x03", False)
    # python-can derives is_rx from MSG_DONTROUTE, which the kernel sets on every frame
    # created on this host: on vcan *all* frames have is_rx False, not only our own
    assert rx.is_rx is False
    assert rx.channel == bus.channel
    assert t_before - 0.001 <= rx.timestamp <= t_after + 0.001, (t_before, rx.timestamp, t_after)

    # 0x456 is dropped by the kernel filter: the next frame recv sees is the second 0x123
    cansend("456#AA")
    bus.send(can.Message(arbitration_id=0x456, data=b"\xbb", is_extended_id=False))
    cansend("123#CC")
    rx = bus.recv(timeout=scaled(2.0))
    assert rx is not None and rx.arbitration_id == 0x123 and bytes(rx.data) == b"\xcc"
    assert rx.is_rx is False  # from cansend's socket, but still local: see above
    assert bus.recv(timeout=scaled(0.02)) is None


def test_cansend_frames_reach_python_can(socketcan_bus, cansend, scaled):
    bus = socketcan_bus()
    sent = [
        (
            "123#DEADBEEF",
            dict(arbitration_id=0x123, is_extended_id=False, data=b"\xde\xad\xbe\xef"),
        ),
        ("1ABCDEF0#0102", dict(arbitration_id=0x1ABCDEF0, is_extended_id=True, data=b"\x01\x02")),
        ("7FF#", dict(arbitration_id=0x7FF, is_extended_id=False, data=b"")),
        ("321#R", dict(arbitration_id=0x321, is_extended_id=False, data=b"")),
        (
            "000#1122334455667788",
            dict(arbitration_id=0, is_extended_id=False, data=bytes.fromhex("1122334455667788")),
        ),
    ]
    for frame, _ in sent:
        cansend(frame)
    for frame, want in sent:
        rx = bus.recv(timeout=scaled(2.0))
        assert rx is not None, f"{frame} not received"
        got = dict(
            arbitration_id=rx.arbitration_id, is_extended_id=rx.is_extended_id, data=bytes(rx.data)
        )
        assert got == want, frame
        assert rx.is_remote_frame is frame.endswith("#R")
        assert rx.is_error_frame is False
        assert rx.is_rx is False  # every frame on vcan is "locally created"
    assert bus.recv(timeout=scaled(0.02)) is None


def test_canplayer_replay_is_captured_by_candump(vcan_iface, candump, tmp_path, slowdown):
    # a small candump log recorded on "can0", replayed onto the tier interface
    logged = [
        (0.000, "0B4", "0000000000000000"),
        (0.005, "0AA", "1A6F1A6F1A6F1A6F"),
        (0.010, "18FEF100", "FFFF0000"),
        (0.015, "7DF", "0201"),
        (0.020, "123", ""),
    ]
    log = tmp_path / "drive.log"
    log.write_text("".join(f"({1700000000 + t:.6f}) can0 {i}#{d}\n" for t, i, d in logged))

    with candump() as cap:
        result = subprocess.run(
            ["canplayer", "-I", str(log), f"{vcan_iface}=can0"],
            capture_output=True,
            text=True,
            timeout=30 * slowdown,
            stdin=subprocess.DEVNULL,
        )
        assert result.returncode == 0, result.stderr
        frames = cap.wait_for(len(logged))
    assert [(f.iface, f.can_id, f.is_extended, f.data) for f in frames] == [
        (vcan_iface, int(i, 16), len(i) == 8, bytes.fromhex(d)) for _, i, d in logged
    ]
    # candump -L prints wall-clock receive times, not the log's
    assert all(f.timestamp_s > 1700000000 + 3600 for f in frames)


def test_interface_down_gives_enetdown_then_recovers(socketcan_bus, vcan_link, scaled):
    bus = socketcan_bus(receive_own_messages=True)
    msg = can.Message(arbitration_id=0x10, data=b"\x01", is_extended_id=False)

    vcan_link.down()
    # recv: the socket's pending error is reported once, then recv just times out
    error = _recv_op_error(bus, scaled(0.5))
    assert error is not None, "recv after link down did not raise"
    _assert_wraps_oserror(error, errno.ENETDOWN)
    assert _recv_op_error(bus, scaled(0.02)) is None
    # send: ENETDOWN every time while down
    for _ in range(2):
        with pytest.raises(can.CanOperationError) as excinfo:
            bus.send(msg)
        _assert_wraps_oserror(excinfo.value, errno.ENETDOWN)

    vcan_link.up()
    _drain(bus)
    bus.send(msg)  # the same bus works again: no reopen needed after down/up
    rx = bus.recv(timeout=scaled(2.0))
    assert rx is not None and rx.arbitration_id == 0x10


def test_bus_opened_while_down_works_after_up(socketcan_bus, vcan_link, scaled):
    vcan_link.down()
    bus = socketcan_bus(receive_own_messages=True)  # bind succeeds on a down interface
    with pytest.raises(can.CanOperationError) as excinfo:
        bus.send(can.Message(arbitration_id=0x11, data=b"", is_extended_id=False))
    _assert_wraps_oserror(excinfo.value, errno.ENETDOWN)
    vcan_link.up()
    bus.send(can.Message(arbitration_id=0x11, data=b"", is_extended_id=False))
    rx = bus.recv(timeout=scaled(2.0))
    assert rx is not None and rx.arbitration_id == 0x11


def test_interface_deleted_gives_enodev_then_enxio_and_needs_reopen(
    socketcan_bus, vcan_link, vcan_iface, cansend, scaled
):
    old = socketcan_bus()
    msg = can.Message(arbitration_id=0x20, data=b"\x02", is_extended_id=False)

    vcan_link.delete()
    error = _recv_op_error(old, scaled(0.5))
    assert error is not None, "recv after link delete did not raise"
    _assert_wraps_oserror(error, errno.ENODEV)
    assert _recv_op_error(old, scaled(0.02)) is None  # then silent
    with pytest.raises(can.CanOperationError) as excinfo:
        old.send(msg)
    _assert_wraps_oserror(excinfo.value, errno.ENXIO)  # the socket is unbound now

    # opening on a missing interface: a bare OSError, not a CanError
    with pytest.raises(OSError) as opened:
        socketcan_bus()
    assert opened.value.errno == errno.ENODEV
    assert not isinstance(opened.value, can.CanError)

    vcan_link.create()
    # the old bus stays dead after the interface comes back ...
    with pytest.raises(can.CanOperationError) as excinfo:
        old.send(msg)
    _assert_wraps_oserror(excinfo.value, errno.ENXIO)
    cansend("020#02")
    assert old.recv(timeout=scaled(0.02)) is None
    # ... a reopened one works
    new = socketcan_bus()
    cansend("021#03")
    rx = new.recv(timeout=scaled(2.0))
    assert rx is not None and (rx.arbitration_id, bytes(rx.data)) == (0x21, b"\x03")
    assert rx.channel == vcan_iface


def test_candump_sees_python_can_frames(socketcan_bus, candump):
    bus = socketcan_bus()
    with candump() as cap:
        for i in range(3):
            bus.send(
                can.Message(arbitration_id=0x700 + i, data=bytes([i] * i), is_extended_id=False)
            )
        frames = cap.wait_for(3)
    assert [(f.can_id, f.data) for f in frames] == [(0x700 + i, bytes([i] * i)) for i in range(3)]


def test_candump_exits_on_link_down_unless_D(candump, vcan_link, cansend, scaled):
    plain = candump(None, name="plain.log").start()
    keep = candump(None, "-D", name="keep.log").start()
    vcan_link.down()
    deadline = time.monotonic() + scaled(2.0)
    while plain.proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert plain.proc.poll() is not None, "candump without -D kept running on a down link"
    assert keep.proc.poll() is None, "candump -D exited on a down link"
    vcan_link.up()
    cansend("0C0#01")
    frames = keep.wait_for(1)
    assert [(f.can_id, f.data) for f in frames] == [(0x0C0, b"\x01")]


def test_kernel_reports_socket_queue_drops_through_python_can(socketcan_bus):
    """SO_RXQ_OVFL on a python-can socket (tfdaemon.canio.bus.count_socket_drops).

    A reader with a small receive buffer that does not read while N frames arrive: the
    kernel queues what fits and drops the rest, and the next frame queued afterwards
    carries the drop count. Every frame is accounted for (received + dropped = sent),
    and python-can still parses the frames (kernel timestamps included) through the
    wrapper that takes the extra control message off.
    """
    from tfdaemon.canio.bus import count_socket_drops, socket_drops

    rx = socketcan_bus(can_filters=[{"can_id": 0x321, "can_mask": 0x7FF, "extended": False}])
    assert count_socket_drops(rx) is not None
    assert count_socket_drops(rx) is rx.socket  # idempotent
    rx.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # the kernel's minimum
    tx = socketcan_bus()
    n = 2000
    for k in range(n):
        for _attempt in range(100):
            try:
                tx.send(can.Message(arbitration_id=0x321, data=k.to_bytes(2, "big"),
                                    is_extended_id=False))
                break
            except can.CanOperationError:  # ENOBUFS: the TX queue, not the reader
                time.sleep(0.001)
        else:
            pytest.fail("cannot send")
    got = []
    while (m := rx.recv(timeout=0)) is not None:
        got.append(m)
    assert 0 < len(got) < n, "the small queue should have overflowed"
    assert socket_drops(rx) == 0  # the queued frames came before any drop
    tx.send(can.Message(arbitration_id=0x321, data=b"\xff\xff", is_extended_id=False))
    last = rx.recv(timeout=2.0)
    assert last is not None and last.data == b"\xff\xff"
    assert last.timestamp > 1e9  # python-can parsed the kernel timestamp
    drops = socket_drops(rx)
    assert drops is not None and drops > 0
    assert len(got) + drops == n, (len(got), drops)
    # the frames that made it are the first ones, in order
    assert [int.from_bytes(m.data, "big") for m in got] == list(range(len(got)))
