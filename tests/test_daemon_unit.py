"""The daemon loop with injected collaborators: bus loss and reopen, error frames,
own frames, the clock, alarm-frame retries, state on raise. In-process: a python-can
``virtual`` bus and small fakes where a kernel behaviour cannot be had here (said
per test); the real SocketCAN behaviour is tests/vcan."""

from __future__ import annotations

import errno
import json
import math
import time
from itertools import pairwise
from pathlib import Path

import can
import pytest

from tfdaemon.cli import main
from tfdaemon.cli.run import build_daemon
from tfdaemon.config import load_config
from tfdaemon.daemon import classify_error_frame

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cfg():
    return load_config(REPO / "config" / "tfdaemon.yaml")


class FlakyBus:
    """A bus whose recv fails like an interface going down (fake: no kernel here)."""

    def __init__(self, fail_after: int) -> None:
        self.n = 0
        self.fail_after = fail_after
        self.closed = False

    def recv(self, timeout: float) -> None:
        self.n += 1
        if self.n > self.fail_after:
            err = can.CanOperationError("Network is down", error_code=errno.ENETDOWN)
            raise err
        time.sleep(min(timeout, 0.005))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("No buffer space", error_code=errno.ENOBUFS)

    def shutdown(self) -> None:
        self.closed = True


def test_bus_lost_is_reopened_with_backoff_and_never_ends_the_daemon(cfg) -> None:
    opened: list[FlakyBus] = []
    fail_open = {"n": 2}

    def factory():
        if opened and fail_open["n"] > 0:
            fail_open["n"] -= 1
            raise OSError(errno.ENODEV, "No such device")
        b = FlakyBus(fail_after=3)
        opened.append(b)
        return b

    d, _ = build_daemon(cfg, None, bus_factory=factory, serve_metrics=False)
    d.start()
    deadline = time.monotonic() + 10
    while len(opened) < 3 and time.monotonic() < deadline:
        d.tick(0.02)
    d.shutdown()
    assert len(opened) >= 3, "the bus was not reopened"
    assert all(b.closed for b in opened)
    assert d.stats.reconnects >= 2
    assert d.metrics.bus_reconnects._value.get() >= 2
    # ENOBUFS on every alarm send: counted, retried, never raised
    assert d.metrics.alarm_send_failures._value.get() >= 1


def test_error_frames_are_classified_and_counted(cfg) -> None:
    assert classify_error_frame(0x40, bytes(8)) == "bus_off"
    assert classify_error_frame(0x04, bytes([0, 0x10, 0, 0, 0, 0, 0, 0])) == "error_passive"
    assert classify_error_frame(0x04, bytes([0, 0x08, 0, 0, 0, 0, 0, 0])) == "error_warning"
    assert classify_error_frame(0x02, bytes(8)) == "other"
    ch = f"t-{time.monotonic_ns()}"
    d, _ = build_daemon(cfg, None, serve_metrics=False,
                        bus_factory=lambda: can.Bus(interface="virtual", channel=ch))
    tx = can.Bus(interface="virtual", channel=ch)
    d.start()
    tx.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8),
                        is_extended_id=True))
    tx.send(can.Message(arbitration_id=0x6E1, data=bytes(8), is_extended_id=False))  # own ID
    deadline = time.monotonic() + 5
    while d.stats.frames < 2 and time.monotonic() < deadline:
        d.tick(0.02)
    tx.shutdown()
    d.shutdown()
    assert d.metrics.bus_errors.labels("bus_off")._value.get() == 1
    assert d.codec.rejections["error_frame"] == 1
    assert d.stats.used == 0  # the looped-back alarm ID is ignored, not decoded


def test_wall_clock_jump_does_not_reach_the_engine(cfg) -> None:
    """A step of the wall clock re-anchors the time base (fake clocks: no NTP here)."""
    mono = {"t": 100.0}
    wall = {"t": 1_700_000_000.0}
    d, _ = build_daemon(cfg, None, serve_metrics=False, bus_factory=lambda: None)
    d.clock = lambda: mono["t"]
    d.wall_clock = lambda: wall["t"]
    d._update_clock_offset()
    t1 = d._engine_time(1_700_000_000.5)
    wall["t"] += 3600.0  # the clock is set forward one hour
    d._update_clock_offset()
    t2 = d._engine_time(1_700_003_600.51)  # a frame 10 ms later, stamped on the new clock
    assert t2 - t1 == pytest.approx(0.01, abs=1e-6)
    assert d.stats.clock_jumps == 1


def test_design_for_the_config_satisfies_theorem1(capsys) -> None:
    pytest.importorskip("cvxpy")
    import numpy as np

    assert main(["design", "-c", str(REPO / "config" / "tfdaemon.yaml"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    P, B, C = np.array(rep["P"]), np.array(rep["B"]), np.array(rep["C"])
    A, L = np.array(rep["A"]), np.array(rep["L"])
    Q = -((A + np.outer(L, C)).T @ P + P @ (A + np.outer(L, C)))
    assert np.all(np.linalg.eigvalsh(P) > 0) and np.all(np.linalg.eigvalsh(Q) > 0)
    assert np.linalg.norm(P @ B - rep["gamma2"] * C) <= 1e-6 * np.linalg.norm(P @ B)
    for key in ("A", "B", "C", "L", "P", "gamma2", "eig_P", "eig_Q", "dbar",
                "residual_threshold"):
        assert key in rep


def test_every_raised_rule_is_counted_logged_and_written(cfg, tmp_path) -> None:
    """A SHIFT raised while the wheel already shows JUMP_FAULT makes no state change;
    it must still reach tfdaemon_alarms_total and the state file at once (regression
    test for a bug found on vcan)."""
    from tfdaemon.core.types import Rule

    d, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    d.engine.alarms[(0, Rule.JUMP)] += 1
    d._sync_alarms()
    d.engine.alarms[(0, Rule.SHIFT)] += 1  # raised under the JUMP_FAULT already shown
    d._sync_alarms()
    assert d.metrics.alarms.labels("FL", "jump")._value.get() == 1
    assert d.metrics.alarms.labels("FL", "shift")._value.get() == 1
    assert d._state_dirty
    d._write_state()
    state = json.loads((tmp_path / "state.json").read_text())
    assert state["wheels"]["FL"]["alarms_shift"] == 1
    # a restart carries the totals on without announcing them again
    d2, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    d2.start()
    assert d2.metrics.alarms.labels("FL", "shift")._value.get() == 1
    d2.shutdown()


def test_kernel_socket_drops_are_counted_once_per_socket(cfg) -> None:
    """The daemon counts the drop count the kernel reports for its socket (SO_RXQ_OVFL).

    The count is the socket's total since it opened, so a reopened socket starts again
    from 0 and only increases are counted. The kernel side (the option, the control
    message, python-can still parsing the frame) is tested on a real vcan in
    tests/vcan/test_smoke.py; here a bus that cannot run here stands in, with the
    wrapper the daemon's open_bus installs (no CAN sockets on this host kernel).
    """
    from tfdaemon.canio.bus import DropCountingSocket

    class CountingBus(FlakyBus):
        def __init__(self) -> None:
            super().__init__(fail_after=10**9)
            self.socket = DropCountingSocket(object())  # type: ignore[arg-type]

    buses: list[CountingBus] = []

    def factory():
        buses.append(CountingBus())
        return buses[-1]

    d, _ = build_daemon(cfg, None, bus_factory=factory, serve_metrics=False)
    d.start()
    counted = d.metrics.socket_frames_dropped._value.get
    buses[0].socket.kernel_drops = 7  # as if a frame came with the count 7
    d.tick(0.0)
    assert counted() == 7
    d.tick(0.0)
    assert counted() == 7  # the same total is not counted twice
    buses[0].socket.kernel_drops = 9
    d._bus_lost(OSError(errno.ENETDOWN, "down"))  # closing counts what is new first
    assert counted() == 9
    deadline = time.monotonic() + 5
    while len(buses) < 2 and time.monotonic() < deadline:
        d.tick(0.02)
    assert len(buses) == 2
    buses[1].socket.kernel_drops = 3  # the new socket's own total
    d.tick(0.0)
    d.shutdown()
    assert counted() == 12 and d.stats.socket_dropped == 12


def test_cyclic_alarm_frames_are_never_closer_on_the_bus_than_the_cycle(cfg) -> None:
    """The cycle is timed from when the frames went out, not from the tick that sent them.

    A process preempted between its tick and its send (seen on the qemu vcan tier: a
    cyclic TFD_STATUS 69 ms after the one before, at cycle 100 ms) would otherwise send
    the next one early by the delay. Fake clock and bus (no preemption on demand here):
    every third send is held up 30 ms, as if the scheduler ran something else first."""
    t = {"now": 1000.0}
    sent: dict[int, list[float]] = {}
    calls = {"n": 0}
    first_id: dict[str, int | None] = {"id": None}  # the first frame of each send

    class SlowBus(FlakyBus):
        def __init__(self) -> None:
            super().__init__(fail_after=10**9)

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            if msg.arbitration_id == first_id["id"] or first_id["id"] is None:
                first_id["id"] = msg.arbitration_id
                calls["n"] += 1
                if calls["n"] % 3 == 1:
                    t["now"] += 0.030  # preempted before the frame reached the kernel
            sent.setdefault(msg.arbitration_id, []).append(t["now"])

    d, _ = build_daemon(cfg, None, serve_metrics=False, bus_factory=SlowBus)
    d.clock = lambda: t["now"]
    d.bus = SlowBus()
    d._alarm_pending = False
    for _ in range(300):  # 3 s of 10 ms ticks
        d._send_alarms(t["now"])
        t["now"] += 0.010
    cycle = d.alarm_cycle_s
    assert len(sent) >= 2, sent.keys()  # the status frame and the wheel frames
    for arb, times in sent.items():
        gaps = [b - a for a, b in pairwise(times)]
        assert len(gaps) >= 15, (hex(arb), len(gaps))
        assert min(gaps) >= cycle - 1e-9, (hex(arb), min(gaps))
        # and the cycle is not stretched by more than the delay and one tick
        assert max(gaps) <= cycle + 0.030 + 0.010 + 1e-9, (hex(arb), max(gaps))


def test_the_grip_readings_are_kept_across_a_restart(cfg, tmp_path) -> None:
    """The daemon writes the grip readings in wall-clock time and the next process
    maps them onto its own time base (real clocks; the engine side, a reboot's new
    time base and a clock set back, is tests/core/test_engine_state.py)."""
    d, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    d.start()
    t_read = d.clock() - 0.5  # FL read 3.0 half a second ago, and one step in a row
    d.engine._grip_ref[0], d.engine._grip_ref_t[0] = 3.0, t_read
    d.engine.breakaway_theta[0], d.engine.breakaway_t_s[0] = 4.5, t_read
    d.engine._step_run[0] = 1
    d.shutdown()  # writes the state
    grip = json.loads((tmp_path / "state.json").read_text())["wheels"]["FL"]["grip"]
    assert grip["ref_theta"] == 3.0 and grip["step_run"] == 1
    assert abs(grip["ref_t_wall_s"] - (time.time() - 0.5)) < 1.0

    d2, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    d2.start()
    e = d2.engine
    assert e._grip_ref[0] == 3.0 and e._step_run[0] == 1 and e.breakaway_theta[0] == 4.5
    assert abs(e._grip_ref_t[0] - t_read) < 0.05  # same time base: the same instant
    assert e._grip_ref[1] == math.inf  # FR was never read
    assert d2.metrics.breakaway_theta.labels("FL")._value.get() == 4.5
    d2.shutdown()


def test_the_alarm_log_lines_name_what_raised_the_alarm(cfg, tmp_path, caplog) -> None:
    """Issue 18: an alarm logged with the residual of the moment (-0.30 against a
    5 rad/s threshold) said nothing of why it was raised: the lines name the raiser and
    the quantity it compared with its threshold."""
    from tfdaemon.core.engine import FaultEvent
    from tfdaemon.core.types import Rule, WheelState

    d, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    caplog.set_level("WARNING", logger="tfdaemon")
    d.engine._note_raise(0, Rule.JUMP, "residual", -7.3, 5.0)
    d.engine.alarms[(0, Rule.JUMP)] += 1
    d._sync_alarms()
    d._event(FaultEvent(1.0, 0, WheelState.OK, WheelState.JUMP_FAULT, Rule.JUMP, 1.85, -0.3,
                        raised_by="breakaway_step", value=1.25, threshold=1.1))
    text = caplog.text
    assert "ALARM FL rule jump raised by rule 1 (residual): |residual| 7.30 > 5.00 rad/s" in text
    assert ("ALARM FL JUMP_FAULT (rule jump) raised by breakaway step: theta read - reference "
            "1.25 >= 1.10; theta_hat=1.850") in text
    assert "residual=" not in text
