"""Prometheus metrics (prometheus-client), with the registry injected.

Names follow the Prometheus conventions: a ``tfdaemon_`` prefix, base units in
the name (``_seconds``, ``_radians_per_second``), ``_total`` on counters.
The HTTP server binds 127.0.0.1 by default: a telematics box has a cellular
modem, and ``start_http_server`` would otherwise listen on every interface.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Enum,
    Gauge,
    Histogram,
    Info,
    start_http_server,
)
from prometheus_client.core import CounterMetricFamily

from tfdaemon import __version__
from tfdaemon._pure import build_status
from tfdaemon.core.types import WHEELS, Rule, WheelState

#: Loop-latency buckets [s]: sub-millisecond resolution where the daemon lives.
LATENCY_BUCKETS_S = (
    10e-6,
    25e-6,
    50e-6,
    100e-6,
    250e-6,
    500e-6,
    1e-3,
    2.5e-3,
    5e-3,
    10e-3,
    25e-3,
    100e-3,
)


class Metrics:
    """Every metric tfdaemon exports. ``registry`` defaults to a private one."""

    def __init__(self, registry: CollectorRegistry | None = None) -> None:
        self.registry = registry if registry is not None else CollectorRegistry()
        r = self.registry
        self.theta_hat = Gauge(
            "tfdaemon_theta_hat",
            "Estimated tire/road parameter theta per wheel.",
            ["wheel"],
            registry=r,
        )
        self.residual = Gauge(
            "tfdaemon_residual_radians_per_second",
            "Output residual y - y_hat (omega - omega_hat) per wheel.",
            ["wheel"],
            registry=r,
        )
        self.state = Enum(
            "tfdaemon_wheel_state",
            "Per-wheel state (OK, UNOBSERVABLE, STALE, JUMP_FAULT, SHIFT_FAULT, SENSOR_FAULT,"
            " INIT).",
            ["wheel"],
            states=[s.name for s in WheelState],
            registry=r,
        )
        self.state_code = Gauge(
            "tfdaemon_wheel_state_code",
            "Per-wheel state as its alarm-frame code (0 INIT .. 5 SHIFT_FAULT, 6 SENSOR_FAULT).",
            ["wheel"],
            registry=r,
        )
        self.slip = Gauge(
            "tfdaemon_slip_meters_per_second",
            "Observer relative velocity vr_hat = v_hat - r omega per wheel.",
            ["wheel"],
            registry=r,
        )
        self.bristle_friction = Gauge(
            "tfdaemon_bristle_friction",
            "Bristle friction sigma0 z measured through the wheel equation (mu through the"
            " sigma1/sigma0 lag; negative brakes); it bounds theta by mu_s/|x1|.",
            ["wheel"],
            registry=r,
        )
        self.grip_bounds = Counter(
            "tfdaemon_grip_bounds_total",
            "Times the rolling-grip bound lowered theta_hat (a rolling wheel proved more grip).",
            ["wheel"],
            registry=r,
        )
        self.breakaway_theta = Gauge(
            "tfdaemon_breakaway_theta",
            "The theta the wheel's last slip broke away at, mu_s/max|x1|, lone or in a"
            " vehicle event (breakaway test; NaN before the first).",
            ["wheel"],
            registry=r,
        )
        self.grip_consistent = Counter(
            "tfdaemon_grip_consistent_slips_total",
            "Lone slips rule 1 did not judge: the wheel broke away at the grip theta_hat"
            " promised (breakaway test).",
            ["wheel"],
            registry=r,
        )
        self.step_alarms = Counter(
            "tfdaemon_breakaway_step_alarms_total",
            "Jump alarms raised by the breakaway step (rules.breakaway_step_readings), not"
            " by rule 1's residual; they are counted in tfdaemon_alarms_total{rule=\"jump\"}"
            " too.",
            ["wheel"],
            registry=r,
        )
        self.road_readings = Counter(
            "tfdaemon_road_readings_total",
            "A rear wheel's grip readings not counted as a step or out of the band: the front"
            " wheel of its side read that grip at the same spot a wheelbase ahead (a patch,"
            " a split road).",
            ["wheel"],
            registry=r,
        )
        self.rolling_radius = Gauge(
            "tfdaemon_rolling_radius_ratio",
            "The wheel's rolling radius over the four's geometric mean, learnt while"
            " cruising (1 until learnt; a tire 1 % small reads 0.99).",
            ["wheel"],
            registry=r,
        )
        self.curvature = Gauge(
            "tfdaemon_curvature_per_m",
            "The curvature of the car's path the wheel speeds show [1/m] (> 0: left;"
            " held while they cannot tell).",
            registry=r,
        )
        self.torque_fit_slope = Gauge(
            "tfdaemon_torque_fit_slope",
            "The torque check: slope of the wheels' mean measured friction against the"
            " car's acceleration in g, over 0.5 s windows of at least 0.1 g with every wheel"
            " rolling (1: the torque mapping is right; -1: wrong sign; k: k times too"
            " large; near 0: not mapped); NaN before the first window.",
            ["direction"],
            registry=r,
        )
        self.torque_fit_windows = Counter(
            "tfdaemon_torque_fit_windows_total",
            "The torque check's windows behind tfdaemon_torque_fit_slope.",
            ["direction"],
            registry=r,
        )
        self.torque_implausible = Counter(
            "tfdaemon_torque_implausible_samples_total",
            "Samples in which a rolling wheel's torque implied more than 1.5 of friction"
            " (no tire carries 1.5 g): the torque mapping's scale is wrong.",
            ["wheel"],
            registry=r,
        )
        self.judged = Counter(
            "tfdaemon_judged_seconds_total",
            "Seconds rules 1 and 2 could judge the wheel (slipping alone above"
            " rules.min_speed_m_s, or within rules.excitation_hold_s after); a wheel that"
            " stays at 0 was never looked at, which is not healthy.",
            ["wheel"],
            registry=r,
        )
        self.sensor_faults = Counter(
            "tfdaemon_sensor_faults_total",
            "Times the wheel's speed signal entered SENSOR_FAULT: it read 0, froze, or was"
            " 50 % off the other wheels with no torque to explain it, for"
            " rules.sensor_fault_s (not a tire fault; the wheel is not judged meanwhile).",
            ["wheel"],
            registry=r,
        )
        self.band_alarms = Counter(
            "tfdaemon_breakaway_band_alarms_total",
            "Shift alarms raised by the breakaway band (rules.breakaway_band_readings), not"
            " by rule 2's theta_hat; they are counted in tfdaemon_alarms_total{rule=\"shift\"}"
            " too.",
            ["wheel"],
            registry=r,
        )
        self.alarms = Counter(
            "tfdaemon_alarms_total",
            "Alarms raised, by wheel and rule.",
            ["wheel", "rule"],
            registry=r,
        )
        self.samples = Counter(
            "tfdaemon_wheel_samples_total",
            "Wheel-speed samples used, by wheel.",
            ["wheel"],
            registry=r,
        )
        self.frames_received = Counter(
            "tfdaemon_frames_received_total", "CAN frames read from the bus.", registry=r
        )
        self.frames_used = Counter(
            "tfdaemon_frames_used_total", "CAN frames decoded into engine inputs.", registry=r
        )
        self.frames_rejected = Counter(
            "tfdaemon_frames_rejected_total",
            "CAN frames rejected, by reason.",
            ["reason"],
            registry=r,
        )
        self.values_rejected = Counter(
            "tfdaemon_values_rejected_total",
            "Signal values rejected (sna, out_of_range, decode_error), in frames used for "
            "their other values and in frames rejected whole alike.",
            ["reason"],
            registry=r,
        )
        self.frames_dropped = Counter(
            "tfdaemon_frames_dropped_total",
            "CAN frames lost to a full engine queue (overruns).",
            registry=r,
        )
        self.socket_frames_dropped = Counter(
            "tfdaemon_socket_frames_dropped_total",
            "CAN frames the kernel dropped because the daemon's socket receive queue was "
            "full (SO_RXQ_OVFL; SocketCAN only).",
            registry=r,
        )
        self.frames_unmapped = Counter(
            "tfdaemon_frames_unmapped_total",
            "CAN frames for IDs the mapping does not use (normally dropped by kernel filters).",
            registry=r,
        )
        self.frames_held = Counter(
            "tfdaemon_frames_held_total",
            "CAN frames accepted whose only content, a part of a torque summed over several "
            "messages, waits for the other parts (used when they arrive).",
            registry=r,
        )
        self.bus_errors = Counter(
            "tfdaemon_bus_error_frames_total",
            "CAN error frames, by class (bus_off, error_passive, error_warning, other).",
            ["kind"],
            registry=r,
        )
        self.bus_up = Gauge("tfdaemon_bus_up", "1 while the CAN bus is open.", registry=r)
        self.bus_reconnects = Counter(
            "tfdaemon_bus_reconnects_total", "Times the CAN bus was reopened.", registry=r
        )
        self.alarm_frames_sent = Counter(
            "tfdaemon_alarm_frames_sent_total", "Alarm/status frames sent.", registry=r
        )
        self.alarm_send_failures = Counter(
            "tfdaemon_alarm_send_failures_total",
            "Alarm frames that could not be sent (ENOBUFS, queue full, bus down).",
            registry=r,
        )
        self.loop_latency = Histogram(
            "tfdaemon_loop_latency_seconds",
            "Time from a frame's kernel timestamp to engine updated and metrics set.",
            buckets=LATENCY_BUCKETS_S,
            registry=r,
        )
        self.residual_threshold = Gauge(
            "tfdaemon_residual_threshold_radians_per_second",
            "Rule-1 threshold on |y - y_hat|.",
            registry=r,
        )
        self.theta_band_low = Gauge(
            "tfdaemon_theta_band_low", "Rule-2 band: theta_bar - dtheta_max.", registry=r
        )
        self.theta_band_high = Gauge(
            "tfdaemon_theta_band_high", "Rule-2 band: theta_bar + dtheta_max.", registry=r
        )
        self.build_info = Info(
            "tfdaemon_build",
            "tfdaemon version; build: compiled (mypyc), interpreted or mixed.",
            registry=r,
        )
        self.config_info = Info("tfdaemon_config", "The configuration in use.", registry=r)
        self.build_info.info({"version": __version__, "build": build_status()})
        # Pre-create labelled children so every series exists from the first scrape.
        for w in WHEELS:
            self.theta_hat.labels(w)
            self.residual.labels(w)
            self.state.labels(w).state(WheelState.INIT.name)
            self.state_code.labels(w).set(int(WheelState.INIT))
            self.slip.labels(w)
            self.bristle_friction.labels(w)
            self.grip_bounds.labels(w)
            self.breakaway_theta.labels(w).set(math.nan)
            self.rolling_radius.labels(w).set(1.0)
            self.grip_consistent.labels(w)
            self.step_alarms.labels(w)
            self.road_readings.labels(w)
            self.band_alarms.labels(w)
            self.judged.labels(w)
            self.sensor_faults.labels(w)
            self.torque_implausible.labels(w)
            self.samples.labels(w)
            for rule in (Rule.JUMP, Rule.SHIFT):
                self.alarms.labels(w, rule.name.lower())
        from tfdaemon.canio.codec import REJECTION_REASONS

        # Every reason exists from the first scrape, so rate() sees the first rejection.
        for reason in REJECTION_REASONS:
            self.frames_rejected.labels(reason)
        for reason in ("sna", "out_of_range", "decode_error"):
            self.values_rejected.labels(reason)
        for kind in ("bus_off", "error_passive", "error_warning", "other"):
            self.bus_errors.labels(kind)
        for direction in ("drive", "brake"):
            self.torque_fit_slope.labels(direction).set(math.nan)
            self.torque_fit_windows.labels(direction)
        self._children: dict[str, tuple[Any, ...]] = {
            w: (
                self.theta_hat.labels(w),
                self.residual.labels(w),
                self.slip.labels(w),
                self.state.labels(w),
                self.state_code.labels(w),
            )
            for w in WHEELS
        }
        self._rejected_seen: dict[str, int] = {}
        self._sample_children = [self.samples.labels(w) for w in WHEELS]
        self._friction_children = [self.bristle_friction.labels(w) for w in WHEELS]
        self._grip_children = [self.grip_bounds.labels(w) for w in WHEELS]
        self._consistent_children = [self.grip_consistent.labels(w) for w in WHEELS]
        self._step_children = [self.step_alarms.labels(w) for w in WHEELS]
        self._road_children = [self.road_readings.labels(w) for w in WHEELS]
        self._band_children = [self.band_alarms.labels(w) for w in WHEELS]
        self._judged_children = [self.judged.labels(w) for w in WHEELS]
        self._sensor_children = [self.sensor_faults.labels(w) for w in WHEELS]
        self._breakaway_children = [self.breakaway_theta.labels(w) for w in WHEELS]
        self._radius_children = [self.rolling_radius.labels(w) for w in WHEELS]
        self._torque_slope_children = [self.torque_fit_slope.labels(d) for d in ("drive", "brake")]
        self._torque_window_children = [self.torque_fit_windows.labels(d)
                                        for d in ("drive", "brake")]
        self._implausible_children = [self.torque_implausible.labels(w) for w in WHEELS]

    def sample_counter(self, wheel: int) -> Any:
        return self._sample_children[wheel]

    def grip_counter(self, wheel: int) -> Any:
        return self._grip_children[wheel]

    def consistent_counter(self, wheel: int) -> Any:
        return self._consistent_children[wheel]

    def step_counter(self, wheel: int) -> Any:
        return self._step_children[wheel]

    def road_counter(self, wheel: int) -> Any:
        return self._road_children[wheel]

    def band_counter(self, wheel: int) -> Any:
        return self._band_children[wheel]

    def judged_counter(self, wheel: int) -> Any:
        return self._judged_children[wheel]

    def sensor_counter(self, wheel: int) -> Any:
        return self._sensor_children[wheel]

    def set_breakaway(self, wheel: int, theta: float) -> None:
        self._breakaway_children[wheel].set(theta)

    def set_kinematics(self, radius_scale: list[float], curvature_per_m: float) -> None:
        for k, child in enumerate(self._radius_children):
            child.set(radius_scale[k])
        self.curvature.set(curvature_per_m)

    def torque_windows_counter(self, direction: int) -> Any:
        """The torque check's window counter; 0 drive, 1 brake (``Engine.torque_fit``)."""
        return self._torque_window_children[direction]

    def set_torque_slope(self, direction: int, slope: float) -> None:
        self._torque_slope_children[direction].set(slope)

    def torque_implausible_counter(self, wheel: int) -> Any:
        return self._implausible_children[wheel]

    def set_friction(self, wheel: int, x1_meas: float) -> None:
        self._friction_children[wheel].set(x1_meas)

    def set_config(
        self, info: Mapping[str, str], threshold: float, low: float, high: float
    ) -> None:
        self.config_info.info(dict(info))
        self.residual_threshold.set(threshold)
        self.theta_band_low.set(low)
        self.theta_band_high.set(high)

    def set_wheel(
        self, wheel: int, theta_hat: float, residual: float, slip: float, state: WheelState
    ) -> None:
        th, res, sl, st, code = self._children[WHEELS[wheel]]
        th.set(theta_hat)
        res.set(residual)
        sl.set(slip)
        st.state(state.name)
        code.set(int(state))

    def sync_rejections(
        self, counts: Mapping[str, int], values: Mapping[str, int] | None = None
    ) -> None:
        """Advance the rejection counters to the codec's running totals."""
        for reason, n in counts.items():
            seen = self._rejected_seen.get(reason, 0)
            if n > seen:
                self.frames_rejected.labels(reason).inc(n - seen)
                self._rejected_seen[reason] = n
        for reason, n in (values or {}).items():
            key = "value:" + reason
            seen = self._rejected_seen.get(key, 0)
            if n > seen:
                self.values_rejected.labels(reason).inc(n - seen)
                self._rejected_seen[key] = n


#: The kernel's counters of a network interface (``/sys/class/net/<if>/statistics``)
#: exported per CAN interface, with what each counts for CAN.
INTERFACE_COUNTERS: tuple[tuple[str, str], ...] = (
    ("rx_packets", "Frames the kernel received on the CAN interface (all IDs)."),
    ("rx_dropped", "Frames the kernel dropped on receive, before any socket read them."),
    ("rx_over_errors", "Controller receive overruns: frames lost in the CAN controller."),
    ("rx_fifo_errors", "Receive FIFO overruns reported by the CAN driver."),
    ("rx_errors", "Receive errors (bus errors, corrupted frames) the driver counted."),
    ("tx_dropped", "Frames the kernel dropped on transmit (full queue, bus off)."),
)


class InterfaceCounters:
    """A collector of the kernel's own counters of a CAN interface, read from sysfs at
    each scrape (``tfdaemon_can_<counter>_total{interface=...}``).

    They count what the daemon cannot see: frames lost in the controller or the
    kernel before any socket read them. Reading sysfs needs no netlink socket (the unit
    allows none). While the interface is absent its series are absent too (a counter
    that restarts with a re-created interface is a counter reset to Prometheus).
    """

    def __init__(self, interface: str, sys_class_net: Path = Path("/sys/class/net")) -> None:
        self.interface = interface
        self.stats_dir = sys_class_net / interface / "statistics"

    def collect(self) -> Iterator[CounterMetricFamily]:
        for name, doc in INTERFACE_COUNTERS:
            try:
                value = int((self.stats_dir / name).read_text().strip())
            except (OSError, ValueError):
                continue
            fam = CounterMetricFamily(f"tfdaemon_can_{name}", doc, labels=["interface"])
            fam.add_metric([self.interface], value)
            yield fam


def serve(metrics: Metrics, address: str = "127.0.0.1", port: int = 9712) -> Any:
    """Start the HTTP endpoint on ``address:port`` (loopback by default).

    Returns the server object (``shutdown()`` stops it). Raises OSError if the
    port cannot be bound.
    """
    server, _thread = start_http_server(port, addr=address, registry=metrics.registry)
    return server
