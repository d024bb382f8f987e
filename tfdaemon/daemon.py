"""The real-time loop: a reader thread that only enqueues, and ``run()`` = loop of ``tick()``.

Data flow::

    bus.recv(timeout) --(reader thread)--> bounded queue --(tick)--> codec --> engine
                                                                       |--> metrics
                                                                       '--> alarm frames

* The reader thread only calls ``bus.recv`` and ``queue.put_nowait``; a full
  queue drops the frame and counts it (``tfdaemon_frames_dropped_total``). When
  the reader itself falls behind, the kernel drops frames at the socket; on
  SocketCAN their count comes with the next frame (``SO_RXQ_OVFL``, see
  :mod:`tfdaemon.canio.bus`) and goes to ``tfdaemon_socket_frames_dropped_total``.
* Kernel filters (``can_filters``) keep unmapped traffic out of user space.
* Time: frames carry kernel (wall-clock) timestamps. The engine runs on a
  monotonic time base: ``t_engine = t_kernel - offset``, where the offset is
  re-anchored whenever the wall clock is seen to jump (NTP step, RTC set), so
  the observer never sees a jump of the wall clock as hours of driving.
* Bus loss (ENETDOWN, ENODEV, any OSError or CanError from recv/send): the bus
  is closed, reported down (metric, STATUS=), and reopened with backoff from
  0.1 s up to ``max_backoff_s``. The daemon never exits because the bus went away.
* Alarm frames go out on every state change and every ``alarm_cycle_s``; the cycle is
  timed from the moment the last frame was handed to the kernel, so two cyclic frames
  are never closer on the bus than ``alarm_cycle_s``.
  ENOBUFS and a full transmit queue are caught, counted and retried on the next
  tick, at most every ``alarm_retry_s``.
* Learned state is written atomically on every raised or cleared alarm, every
  ``state_interval_s`` and at shutdown, by the one process that holds the state
  directory's lock (:class:`tfdaemon.statefile.StateLock`).
"""

from __future__ import annotations

import errno
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from tfdaemon.canio.bus import socket_drops
from tfdaemon.core.engine import Engine, FaultEvent
from tfdaemon.core.raisers import describe_raise
from tfdaemon.core.types import WHEELS, WheelInputs, WheelState
from tfdaemon.errors import StateInUseError
from tfdaemon.metrics import Metrics
from tfdaemon.pipeline import Pipeline
from tfdaemon.sdnotify import Notifier
from tfdaemon.statefile import StateLock, read_state, write_state

log = logging.getLogger("tfdaemon")

# SocketCAN error-frame classes (linux/can/error.h).
CAN_ERR_CRTL = 0x00000004
CAN_ERR_BUSOFF = 0x00000040
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20

CLOCK_JUMP_S = 0.5
"""A kernel timestamp this far off the monotonic clock means the wall clock jumped."""


class Decoder(Protocol):
    def decode(
        self,
        arbitration_id: int,
        data: bytes,
        timestamp: float,
        *,
        is_extended: bool = ...,
        is_fd: bool = ...,
        is_remote: bool = ...,
        is_error: bool = ...,
    ) -> WheelInputs | None: ...


class AlarmSource(Protocol):
    def encode(self, wheels: list[Any]) -> list[tuple[int, bytes]]: ...


def classify_error_frame(arbitration_id: int, data: bytes) -> str:
    """bus_off, error_passive, error_warning or other, from a SocketCAN error frame."""
    if arbitration_id & CAN_ERR_BUSOFF:
        return "bus_off"
    if arbitration_id & CAN_ERR_CRTL and len(data) > 1:
        if data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
            return "error_passive"
        if data[1] & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING):
            return "error_warning"
    return "other"


@dataclass
class DaemonStats:
    frames: int = 0
    used: int = 0
    dropped: int = 0
    socket_dropped: int = 0
    clock_jumps: int = 0
    reconnects: int = 0
    events: list[FaultEvent] = field(default_factory=list)


def _count_up(child: Any, published: list[Any], i: int, total: float) -> None:
    """Advance a Prometheus counter to the engine's running ``total`` of wheel ``i``:
    increment by what was counted since ``published[i]``, the last value published."""
    if total > published[i]:
        child.inc(total - published[i])
        published[i] = total


class Daemon:
    """The tfdaemon main loop. All collaborators are injected.

    Args:
        engine: the observers and rules.
        codec: turns frames into :class:`WheelInputs` (and counts rejections).
        bus_factory: opens the bus (python-can ``BusABC``); raises OSError or
            ``can.CanError`` when it cannot.
        metrics: the Prometheus metrics.
        notifier: sd_notify.
        alarm: encodes alarm frames, or None to send none.
        state_dir: where learned state lives, or None to keep none.
        clock: monotonic clock [s].
        on_event: called with every FaultEvent (the demo prints them).
    """

    def __init__(
        self,
        *,
        engine: Engine,
        codec: Any,
        bus_factory: Callable[[], Any],
        metrics: Metrics,
        notifier: Notifier | None = None,
        alarm: Any | None = None,
        state_dir: Path | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
        queue_size: int = 4096,
        alarm_cycle_s: float = 0.1,
        alarm_retry_s: float = 0.01,
        state_interval_s: float = 60.0,
        max_backoff_s: float = 1.0,
        recv_timeout_s: float = 0.05,
        on_event: Callable[[FaultEvent], None] | None = None,
        link_up: Callable[[], bool | None] | None = None,
        link_check_s: float = 0.2,
    ) -> None:
        self.engine = engine
        self.codec = codec
        self.pipeline = Pipeline(codec, engine)
        self.bus_factory = bus_factory
        self.metrics = metrics
        self.notifier = notifier or Notifier({})
        self.alarm = alarm
        self.state_dir = state_dir
        self._state_lock: StateLock | None = None
        self._state_refused = False  # another process owns state_dir: never write it
        self.clock = clock
        self.wall_clock = wall_clock
        self.queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self.alarm_cycle_s = alarm_cycle_s
        self.alarm_retry_s = alarm_retry_s
        self.state_interval_s = state_interval_s
        self.max_backoff_s = max_backoff_s
        self.recv_timeout_s = recv_timeout_s
        self.on_event = on_event
        self.link_up = link_up or (lambda: None)
        self.link_check_s = link_check_s
        self._last_link_check = -1e9
        self.stats = DaemonStats()
        self.bus: Any = None
        self.bus_up = False
        self._reader: threading.Thread | None = None
        self._reader_stop = threading.Event()
        self._reader_error: BaseException | None = None
        self._next_open = 0.0
        self._backoff = 0.1
        self._offset: float | None = None
        self._last_alarm_tx = -1e9
        self._alarm_pending = True
        self._last_state_write = clock()
        self._state_dirty = False
        self._shut = False
        self._ready_sent = False
        self._last_status = ""
        self._lock = threading.Lock()
        self._samples_published = [0] * len(WHEELS)
        self._grip_published = [0] * len(WHEELS)
        self._consistent_published = [0] * len(WHEELS)
        self._steps_published = [0] * len(WHEELS)
        self._road_published = [0] * len(WHEELS)
        self._bands_published = [0] * len(WHEELS)
        self._judged_published = [0.0] * len(WHEELS)
        self._sensor_published = [0] * len(WHEELS)
        self._dirty = [False] * len(WHEELS)
        self._synced = [0, 0, 0, 0]  # frames, used, unmapped, held already in the counters
        # the torque check's windows (drive, brake) and implausible samples (per wheel)
        # already in the counters
        self._torque_windows_published = [0, 0]
        self._implausible_published = [0] * len(WHEELS)
        self._socket_drops_seen = 0  # the open socket's kernel drop count, counted
        self._drops_unlogged = 0  # socket drops counted but not yet logged
        self._drops_log_at = -math.inf  # the next time a socket-drop warning may go out
        self._alarms_seen: dict[tuple[int, Any], int] = {}
        self._own_ids = frozenset(getattr(alarm, "frame_ids", ()) or ())
        self._link_warned = False
        self._ever_opened = False

    # -- life cycle ----------------------------------------------------------------

    def start(self) -> None:
        """Lock the state directory and restore learned state, then try to open the bus
        (never raises for the bus). Raises StateInUseError if another process holds
        the state directory: two owners would overwrite each other's state."""
        self._update_clock_offset()  # the grip readings are kept in wall-clock time
        if self.state_dir is not None:
            lock = StateLock(self.state_dir)
            try:
                lock.acquire()
                self._state_lock = lock
            except StateInUseError:
                self._state_refused = True
                raise
            except OSError as err:  # read-only or missing directory: run, say so
                log.error("cannot lock state directory %s: %s; running without the lock",
                          self.state_dir, err.strerror or err)
            data, problem = read_state(self.state_dir)
            if problem:
                log.warning("%s", problem)
            if data is not None:
                for p in self.engine.restore_state(
                    data, wall_offset_s=self._offset, now_s=self.clock()
                ):
                    log.warning("restoring state: %s", p)
                log.info("restored state from %s", self.state_dir)
                # restored alarm totals carry on in the counter, without re-announcing them
                for (i, rule), n in self.engine.alarms.items():
                    if n:
                        self.metrics.alarms.labels(WHEELS[i], rule.name.lower()).inc(n)
                        self._alarms_seen[(i, rule)] = n
        for i in range(len(WHEELS)):
            self._publish_wheel(i)
        self._try_open()
        # READY once initialised: a missing can0 at boot must not hold the unit in
        # "activating" until its start timeout; the bus state goes in STATUS=.
        self.notifier.ready(self._status_line())
        self._ready_sent = True

    def _try_open(self) -> bool:
        now = self.clock()
        if now < self._next_open:
            return False
        if self.link_up() is False:  # interface absent or down: opening would only fail later
            self._next_open = now + self._backoff
            self._backoff = min(self._backoff * 2.0, self.max_backoff_s)
            if self.bus_up or not self._link_warned:
                log.warning("CAN interface absent or down; waiting for it")
                self._link_warned = True
            self._set_bus_up(False)
            return False
        self._link_warned = False
        try:
            self.bus = self.bus_factory()
        except Exception as err:  # OSError, can.CanError, ValueError from a bad channel
            self._next_open = now + self._backoff
            self._backoff = min(self._backoff * 2.0, self.max_backoff_s)
            if self.bus_up or self.stats.reconnects == 0:
                log.warning("CAN bus not available: %s (retrying)", err)
            self._set_bus_up(False)
            return False
        self._socket_drops_seen = 0  # a new socket counts from 0
        if self._ever_opened:
            self.stats.reconnects += 1
            self.metrics.bus_reconnects.inc()
        self._ever_opened = True
        self._backoff = 0.1
        self._set_bus_up(True)
        self._reader_stop.clear()
        self._reader_error = None
        self._reader = threading.Thread(target=self._read_loop, name="can-reader", daemon=True)
        self._reader.start()
        log.info("CAN bus open")
        return True

    def _set_bus_up(self, up: bool) -> None:
        if up != self.bus_up:
            self.bus_up = up
            self.metrics.bus_up.set(1 if up else 0)
            self.notifier.status(self._status_line())
        self.metrics.bus_up.set(1 if up else 0)

    def _read_loop(self) -> None:
        bus = self.bus
        q = self.queue
        timeout = self.recv_timeout_s
        stop = self._reader_stop
        try:
            while not stop.is_set():
                msg = bus.recv(timeout)
                if msg is None:
                    continue
                try:
                    q.put_nowait(msg)
                except queue.Full:
                    with self._lock:
                        self.stats.dropped += 1
                    self.metrics.frames_dropped.inc()
        except BaseException as err:  # surfaces on the next tick (canopen Network.check())
            self._reader_error = err

    def _bus_lost(self, err: BaseException) -> None:
        code = getattr(err, "errno", None) or getattr(
            getattr(err, "__cause__", None), "errno", None
        )
        name = errno.errorcode.get(code, "") if isinstance(code, int) else ""
        log.warning("CAN bus lost (%s%s); reopening with backoff", name + ": " if name else "", err)
        self._close_bus()
        self._set_bus_up(False)
        self._next_open = self.clock() + 0.1
        self._backoff = 0.1

    def _close_bus(self) -> None:
        self._reader_stop.set()
        reader, self._reader = self._reader, None
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=1.0)
        self._sync_socket_drops()  # what the closing socket dropped, before it goes
        bus, self.bus = self.bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception as err:  # a dead interface may fail to close; nothing to do
                log.debug("bus shutdown: %s", err)

    def shutdown(self) -> None:
        """Idempotent: STOPPING=1, the last state written, the bus closed."""
        if self._shut:
            return
        self._shut = True
        self.notifier.stopping()
        self._drain()
        self._publish_dirty()
        self._write_state()
        if self._state_lock is not None:
            self._state_lock.release()
        self._close_bus()
        self._set_bus_up(False)
        self.notifier.close()

    # -- the loop --------------------------------------------------------------------

    def run(self, stop: threading.Event, tick_s: float = 0.01) -> None:
        """Loop over :meth:`tick` until ``stop`` is set, then shut down."""
        self.start()
        try:
            while not stop.is_set():
                self.tick(tick_s)
        finally:
            self.shutdown()

    def tick(self, wait_s: float = 0.0) -> int:
        """Process queued frames (waiting up to ``wait_s`` for the first); housekeeping.

        Returns the number of frames processed.
        """
        self._update_clock_offset()
        n = self._drain(wait_s)
        self._publish_dirty()
        now = self.clock()
        if self._reader_error is not None:
            err, self._reader_error = self._reader_error, None
            self._bus_lost(err)
        if self.bus is not None and now - self._last_link_check >= self.link_check_s:
            self._last_link_check = now
            if self.link_up() is False:
                self._bus_lost(OSError(errno.ENETDOWN, "interface down or gone"))
        if self.bus is None:
            self._try_open()
        for ev in self.engine.tick(now):
            self._event(ev)
        if hasattr(self.codec, "check_timeouts"):
            self.codec.check_timeouts(now)
        self._send_alarms(now)
        if self.notifier.watchdog_due(now):
            self.notifier.watchdog(now)
            line = self._status_line()
            if line != self._last_status:
                self.notifier.status(line)
                self._last_status = line
        if self._state_dirty or now - self._last_state_write >= self.state_interval_s:
            self._write_state()
        rej = getattr(self.codec, "rejections", None)
        if rej:
            self.metrics.sync_rejections(rej, getattr(self.codec, "value_rejections", None))
        return n

    def _drain(self, wait_s: float = 0.0) -> int:
        n = 0
        q = self.queue
        try:
            msg = q.get(timeout=wait_s) if wait_s > 0 else q.get_nowait()
        except queue.Empty:
            return 0
        while True:
            self._frame(msg)
            n += 1
            try:
                msg = q.get_nowait()
            except queue.Empty:
                return n

    def _update_clock_offset(self) -> None:
        """Track wall - monotonic; a step of more than CLOCK_JUMP_S is a clock jump."""
        off = self.wall_clock() - self.clock()
        if self._offset is None:
            self._offset = off
        elif abs(off - self._offset) > CLOCK_JUMP_S:
            self.stats.clock_jumps += 1
            log.warning("wall clock jumped by %.3f s; re-anchoring time base", off - self._offset)
            self._offset = off

    def _engine_time(self, kernel_ts: float) -> float:
        """Map a kernel (wall-clock) timestamp onto the monotonic time base."""
        if self._offset is None:
            self._update_clock_offset()
        assert self._offset is not None
        return kernel_ts - self._offset

    def _frame(self, msg: Any) -> None:
        m = self.metrics
        self.stats.frames += 1  # the Prometheus counters follow once per tick
        if getattr(msg, "is_error_frame", False):
            m.bus_errors.labels(classify_error_frame(msg.arbitration_id, bytes(msg.data))).inc()
            self.codec.rejections["error_frame"] += 1  # counted like replay counts it
            return
        if msg.arbitration_id in self._own_ids:
            return  # our own alarm frames, looped back by another socket (is_rx is no
            # help: on vcan the kernel marks every host-made frame alike)
        t = self._engine_time(msg.timestamp)
        inp, events = self.pipeline.feed(
            t,
            msg.arbitration_id,
            bytes(msg.data),
            is_extended=msg.is_extended_id,
            is_fd=msg.is_fd,
            is_remote=msg.is_remote_frame,
        )
        if inp is None:
            return
        self.stats.used += 1
        for ev in events:
            self._event(ev)
        if self.engine.alarms != self._alarms_seen:
            self._sync_alarms()
        for i, om in enumerate(inp.omega_rad_s):
            if om is not None:
                self._dirty[i] = True  # gauges are set once per tick, not per frame
        m.loop_latency.observe(max(self.clock() - t, 0.0))

    def _sync_socket_drops(self) -> None:
        """Count what the kernel dropped for the bus's socket (a full receive queue)."""
        n = socket_drops(self.bus) if self.bus is not None else None
        if n is not None and n > self._socket_drops_seen:
            d = n - self._socket_drops_seen
            self._socket_drops_seen = n
            self.stats.socket_dropped += d
            self.metrics.socket_frames_dropped.inc(d)
            # sustained overload drops frames at every tick: the metric counts each,
            # the log says so at most once a minute (the journal of a box is small)
            self._drops_unlogged += d
            now = self.clock()
            if now >= self._drops_log_at:
                log.warning(
                    "the kernel dropped %d CAN frames: the socket queue was full",
                    self._drops_unlogged,
                )
                self._drops_unlogged = 0
                self._drops_log_at = now + 60.0

    def _publish_dirty(self) -> None:
        self._sync_socket_drops()
        st = self.stats
        synced = self._synced
        if st.frames != synced[0]:
            self.metrics.frames_received.inc(st.frames - synced[0])
            synced[0] = st.frames
        if st.used != synced[1]:
            self.metrics.frames_used.inc(st.used - synced[1])
            synced[1] = st.used
        unmapped = int(getattr(self.codec, "unmapped", 0))
        if unmapped != synced[2]:
            self.metrics.frames_unmapped.inc(unmapped - synced[2])
            synced[2] = unmapped
        held = int(getattr(self.codec, "held", 0))
        if held != synced[3]:
            self.metrics.frames_held.inc(held - synced[3])
            synced[3] = held
        e = self.engine
        m = self.metrics
        m.set_kinematics(e.radius_scale, e.curvature_per_m)
        if e.torque_fit_n != self._torque_windows_published:
            for k, f in enumerate(e.torque_fit().values()):
                _count_up(m.torque_windows_counter(k), self._torque_windows_published, k,
                          e.torque_fit_n[k])
                if f["slope"] is not None:
                    m.set_torque_slope(k, float(f["slope"]))
        for i in range(len(WHEELS)):
            _count_up(m.torque_implausible_counter(i), self._implausible_published, i,
                      e.torque_implausible[i])
        for i, dirty in enumerate(self._dirty):
            if dirty:
                self._dirty[i] = False
                self._publish_wheel(i)

    def _publish_wheel(self, i: int) -> None:
        s = self.engine.snapshot(i)
        self.metrics.set_wheel(i, s.theta_hat, s.residual_rad_s, s.slip_m_s, s.state)
        _count_up(self.metrics.sample_counter(i), self._samples_published, i, s.samples)
        self.metrics.set_friction(i, s.x1_meas)
        _count_up(self.metrics.grip_counter(i), self._grip_published, i, s.grip_bounds)
        _count_up(self.metrics.consistent_counter(i), self._consistent_published, i,
                  s.grip_consistent)
        _count_up(self.metrics.step_counter(i), self._steps_published, i, s.step_alarms)
        _count_up(self.metrics.road_counter(i), self._road_published, i, s.road_readings)
        _count_up(self.metrics.band_counter(i), self._bands_published, i, s.band_alarms)
        _count_up(self.metrics.judged_counter(i), self._judged_published, i, s.judged_s)
        _count_up(self.metrics.sensor_counter(i), self._sensor_published, i, s.sensor_faults)
        if math.isfinite(s.breakaway_theta):
            self.metrics.set_breakaway(i, s.breakaway_theta)

    def _sync_alarms(self) -> None:
        """Count every rule the engine raised, also one raised under a fault already
        shown (a SHIFT while JUMP_FAULT is displayed gives no state change), log it, and
        write the state at once: an alarm is never lost."""
        for (i, rule), n in self.engine.alarms.items():
            seen = self._alarms_seen.get((i, rule), 0)
            if n > seen:
                self.metrics.alarms.labels(WHEELS[i], rule.name.lower()).inc(n - seen)
                self._alarms_seen[(i, rule)] = n
                s = self.engine.snapshot(i)
                log.warning("ALARM %s rule %s raised by %s (state %s, theta_hat=%.3f)",
                            WHEELS[i], rule.name.lower(),
                            describe_raise(*self.engine.raised_by(i, rule)),
                            s.state.name, s.theta_hat)
                self._state_dirty = True
                self._alarm_pending = True

    def _event(self, ev: FaultEvent) -> None:
        self.stats.events.append(ev)
        if ev.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT):
            log.warning(
                "ALARM %s %s (rule %s) raised by %s; theta_hat=%.3f",
                ev.wheel_name,
                ev.new.name,
                ev.rule.name.lower(),
                describe_raise(ev.raised_by, ev.value, ev.threshold),
                ev.theta_hat,
            )
        elif ev.new == WheelState.SENSOR_FAULT:
            log.warning("SENSOR %s: the wheel-speed signal is implausible (0, frozen, or far"
                        " off the other wheels for rules.sensor_fault_s); the wheel is not"
                        " judged until it reads plausibly again (not a tire fault)",
                        ev.wheel_name)
        else:
            log.info("%s %s -> %s", ev.wheel_name, ev.old.name, ev.new.name)
        if ev.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT) or ev.old in (
            WheelState.JUMP_FAULT,
            WheelState.SHIFT_FAULT,
        ):
            self._state_dirty = True  # an alarm raised or cleared is never lost
        self._publish_wheel(ev.wheel)
        self._alarm_pending = True
        if self.on_event is not None:
            self.on_event(ev)

    # -- alarm frames ------------------------------------------------------------------

    def _send_alarms(self, now: float) -> None:
        if self.alarm is None or self.bus is None:
            return
        due = now - self._last_alarm_tx >= self.alarm_cycle_s
        if not (due or self._alarm_pending):
            return
        if self._alarm_pending and not due and now - self._last_alarm_tx < self.alarm_retry_s:
            return
        snaps = [self.engine.snapshot(i) for i in range(len(WHEELS))]
        try:
            frames = self.alarm.encode(snaps)
            import can  # the edge: only here and in the bus factory

            for arb, data in frames:
                self.bus.send(
                    can.Message(arbitration_id=arb, data=data, is_extended_id=arb > 0x7FF),
                    timeout=0.0,
                )
                self.metrics.alarm_frames_sent.inc()
        except Exception as err:  # ENOBUFS, full TX queue, bus down: retry next tick
            self.metrics.alarm_send_failures.inc()
            self._alarm_pending = True
            self._last_alarm_tx = now - self.alarm_cycle_s + self.alarm_retry_s
            log.debug("alarm frame not sent: %s", err)
            return
        self._alarm_pending = False
        # Stamped after the last frame went out, not with the tick's ``now``: if the
        # process is preempted between the tick and the send, a stamp taken before it
        # would make the next interval on the bus shorter than ``alarm_cycle_s`` by the
        # delay. Stamped here, the bus never sees two cyclic frames closer than it.
        self._last_alarm_tx = self.clock()

    # -- state and status ----------------------------------------------------------------

    def _write_state(self) -> None:
        self._last_state_write = self.clock()
        self._state_dirty = False
        if self.state_dir is None or self._state_refused:
            return
        try:
            write_state(self.state_dir, self.engine.export_state(wall_offset_s=self._offset))
        except (OSError, ValueError) as err:
            log.error("cannot write state to %s: %s", self.state_dir, err)

    def _status_line(self) -> str:
        states = self.engine.states
        parts = " ".join(f"{w}={s.name}" for w, s in zip(WHEELS, states, strict=False))
        return f"bus {'up' if self.bus_up else 'DOWN'}; {parts}; frames {self.stats.frames}"
