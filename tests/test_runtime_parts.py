"""sd_notify over a real datagram socket, atomic state files, a real HTTP scrape."""

from __future__ import annotations

import json
import os
import socket
import urllib.request
from pathlib import Path

import pytest

from tfdaemon.core.types import WheelState
from tfdaemon.metrics import Metrics, serve
from tfdaemon.sdnotify import Notifier
from tfdaemon.statefile import read_state, write_state


@pytest.fixture
def notify_socket(tmp_path: Path):
    path = str(tmp_path / "notify.sock")
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(path)
    s.settimeout(2.0)
    yield path, s
    s.close()


def test_sd_notify_protocol_on_a_real_socket(notify_socket) -> None:
    path, s = notify_socket
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert n.enabled and n.watchdog_interval_s == pytest.approx(1.0)
    assert n.ready("bus up")
    assert s.recv(4096) == b"READY=1\nSTATUS=bus up"
    assert n.watchdog_due(0.0)
    n.watchdog(0.0)
    assert s.recv(4096) == b"WATCHDOG=1"
    assert not n.watchdog_due(0.9) and n.watchdog_due(1.0)
    n.status("a\nb")
    assert s.recv(4096) == b"STATUS=a b"
    n.stopping()
    assert s.recv(4096) == b"STOPPING=1"
    n.close()


def test_sd_notify_absent_or_dead_socket_is_harmless(tmp_path: Path) -> None:
    assert not Notifier({}).ready()
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody-listens")})
    assert not n.ready() and n.failures == 1
    # WATCHDOG_PID naming another process: the watchdog is not ours.
    assert Notifier({"NOTIFY_SOCKET": "/x", "WATCHDOG_USEC": "10", "WATCHDOG_PID": "1"}
                    ).watchdog_interval_s is None or os.getpid() == 1


def test_state_file_atomic_round_trip_and_corruption(tmp_path: Path) -> None:
    data = {"version": 1, "wheels": {"FL": {"theta_hat": 1.25}}}
    write_state(tmp_path, data)
    assert read_state(tmp_path) == (data, None)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".state.")]
    (tmp_path / "state.json").write_text('{"version": 1, "wheels": {"FL"')  # torn write
    got, problem = read_state(tmp_path)
    assert got is None and "corrupt" in problem
    assert (tmp_path / "state.json.corrupt").exists()
    assert read_state(tmp_path) == (None, None)
    with pytest.raises(ValueError):
        write_state(tmp_path, {"x": float("nan")})  # never writes invalid JSON
    assert read_state(tmp_path) == (None, None)


def test_metrics_real_scrape_on_loopback() -> None:
    m = Metrics()
    m.set_wheel(0, 2.75, -0.125, 0.3, WheelState.JUMP_FAULT)
    m.alarms.labels("FL", "jump").inc()
    m.loop_latency.observe(40e-6)
    server = serve(m, "127.0.0.1", 0)
    try:
        port = server.server_port
        body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    finally:
        server.shutdown()
        server.server_close()
    assert 'tfdaemon_theta_hat{wheel="FL"} 2.75' in body
    assert 'tfdaemon_residual_radians_per_second{wheel="FL"} -0.125' in body
    assert 'tfdaemon_wheel_state{tfdaemon_wheel_state="JUMP_FAULT",wheel="FL"} 1.0' in body
    assert 'tfdaemon_alarms_total{rule="jump",wheel="FL"} 1.0' in body
    assert 'tfdaemon_loop_latency_seconds_bucket{le="5e-05"} 1.0' in body
    from tfdaemon import __version__
    from tfdaemon._pure import build_status

    assert (
        f'tfdaemon_build_info{{build="{build_status()}",version="{__version__}"}} 1.0' in body
    )
    json.dumps(body)  # text exposition, nothing binary


def test_interface_counters_come_from_the_kernel_at_each_scrape(tmp_path: Path) -> None:
    """tfdaemon_can_*_total: read from sysfs when scraped, absent while the interface is.

    The kernel's own files for ``lo`` (present on every Linux host) give the real
    sysfs path; a directory laid out like /sys/class/net then checks the values and
    that they follow the files between two scrapes.
    """
    import prometheus_client as pc

    from tfdaemon.metrics import INTERFACE_COUNTERS, InterfaceCounters

    real = Path("/sys/class/net/lo/statistics/rx_packets")
    if real.is_file():
        m = Metrics()
        m.registry.register(InterfaceCounters("lo"))
        body = pc.generate_latest(m.registry).decode()
        kernel = int(real.read_text())
        line = next(x for x in body.splitlines()
                    if x.startswith('tfdaemon_can_rx_packets_total{interface="lo"}'))
        assert float(line.split()[-1]) >= kernel  # the counter only grows

    net = tmp_path / "net"
    stats = net / "can7" / "statistics"
    stats.mkdir(parents=True)
    for k, (name, _) in enumerate(INTERFACE_COUNTERS):
        (stats / name).write_text(f"{100 + k}\n")
    m = Metrics()
    m.registry.register(InterfaceCounters("can7", sys_class_net=net))
    scrape = m.registry.get_sample_value
    assert scrape("tfdaemon_can_rx_over_errors_total", {"interface": "can7"}) == 102.0
    (stats / "rx_over_errors").write_text("150\n")
    assert scrape("tfdaemon_can_rx_over_errors_total", {"interface": "can7"}) == 150.0
    (stats / "rx_dropped").write_text("garbage\n")  # unreadable: that series left out
    assert scrape("tfdaemon_can_rx_dropped_total", {"interface": "can7"}) is None
    assert scrape("tfdaemon_can_rx_packets_total", {"interface": "can7"}) == 100.0
    for p in stats.iterdir():  # the interface went away
        p.unlink()
    stats.rmdir()
    assert scrape("tfdaemon_can_rx_packets_total", {"interface": "can7"}) is None
    pc.generate_latest(m.registry)  # and a scrape still works
