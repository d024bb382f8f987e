"""Offline replay: a logged drive through the daemon's own pipeline, in virtual time.

Time is the log's: each frame's timestamp is the engine time, and staleness is
checked at frame times (every ``tick_s`` of log time), so a replay runs as fast
as the machine allows and gives the events the live daemon gives for the same
frames. Every frame read is accounted for: used, rejected by the codec (by
reason), unmapped, or on another channel; every line that is not a frame is a
counted skip of the log reader (with its line number).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tfdaemon.canio.codec import Codec
from tfdaemon.core.engine import (
    TORQUE_FIT_MIN_WINDOWS,
    TORQUE_MU_MAX,
    TORQUE_SLOPE_OK,
    Engine,
    FaultEvent,
)
from tfdaemon.core.types import WHEELS, Rule, WheelState
from tfdaemon.logio import LogFrame, LogStats, open_log
from tfdaemon.pipeline import Pipeline


def event_record(ev: FaultEvent, t0: float) -> dict[str, Any]:
    """The ``--json`` line of one state change (the output contract)."""
    rec: dict[str, Any] = {
        "t": round(ev.t_s, 6),
        "t_rel": round(ev.t_s - t0, 6),
        "wheel": ev.wheel_name,
        "state": ev.new.name,
        "old": ev.old.name,
        "theta_hat": _finite(ev.theta_hat),
        "residual": _finite(ev.residual_rad_s),
    }
    if ev.rule != Rule.NONE:
        rec["rule"] = ev.rule.name.lower()
        # what raised it (a RAISERS name) and the quantity it compared with its threshold
        rec["raised_by"] = ev.raised_by
        rec["value"] = _finite(ev.value)
        rec["threshold"] = _finite(ev.threshold)
    return rec


TORQUE_SIGNAL_MIN_MU = 0.05
"""Below this largest implied friction on every wheel the log carries no torque signal
(``torque: none``, or only the wheels' inertia): nothing to check."""


def torque_findings(check: dict[str, Any]) -> list[str]:
    """What the torque check's counters say about the torque mapping, for a person: one
    line per finding, none when nothing is wrong (see ``Engine.torque_fit``)."""
    out: list[str] = []
    if all(check["mu_max"][w] < TORQUE_SIGNAL_MIN_MU for w in WHEELS):
        return out
    for w in WHEELS:
        n = check["rolling_samples"][w]
        bad = check["implausible_samples"][w]
        if n >= 100 and bad > 0.01 * n:
            out.append(f"{w}: its torque implies up to {check['mu_max'][w]:.2f} of friction "
                       f"while it rolls (above {TORQUE_MU_MAX:g} in {100.0 * bad / n:.0f} % of "
                       f"{n} rolling "
                       "samples): the torque mapping's scale is wrong")
    lo, hi = TORQUE_SLOPE_OK
    for name, what in (("drive", "driving"), ("brake", "braking")):
        fit = check[name]
        k, s = fit["windows"], fit["slope"]
        if k < TORQUE_FIT_MIN_WINDOWS or s is None:
            continue
        if s < 0.0:
            out.append(f"the {what} torques have the wrong sign: the friction they imply "
                       f"is {s:.2f} times the vehicle's acceleration ({k} windows); flip "
                       "their sign")
        elif s < 0.1:
            out.append(f"no {what} torque seems mapped: the friction the torques imply is "
                       f"{s:.2f} times the vehicle's acceleration ({k} windows)")
        elif not lo <= s <= hi:
            out.append(f"the {what} torques imply {s:.2f} times the friction the vehicle's "
                       f"acceleration shows ({k} windows): scale them by {1.0 / s:.3g}")
    return out


def _round(x: float | int | None) -> float | None:
    return None if x is None else round(float(x), 4)


def _finite(x: float) -> float | None:
    return round(x, 6) if math.isfinite(x) else None


@dataclass
class ReplayResult:
    """What one replay found."""

    path: str
    events: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    final_states: list[WheelState] = field(default_factory=list)
    trace: dict[str, list[float]] | None = None


class Replayer:
    """Replays frames through a :class:`Pipeline` in virtual time."""

    def __init__(
        self,
        codec: Codec,
        engine: Engine,
        *,
        channel: str | None,
        tick_s: float = 0.01,
        on_event: Callable[[FaultEvent], None] | None = None,
        trace_every_s: float | None = None,
    ) -> None:
        self.pipeline = Pipeline(codec, engine)
        self.engine = engine
        self.channel = channel
        self.tick_s = tick_s
        self.on_event = on_event
        self.events: list[FaultEvent] = []
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.other_channel = 0
        self._channels: dict[str, int] = {}
        self._ch_last = ""
        self._ch_run = 0
        self._next_tick = -math.inf
        self._trace_every = trace_every_s
        self._next_trace = -math.inf
        self.trace: dict[str, list[float]] = {"t": []}
        if trace_every_s:
            for w in WHEELS:
                self.trace[f"theta_{w}"] = []
                self.trace[f"residual_{w}"] = []
                self.trace[f"state_{w}"] = []

    @property
    def channels_seen(self) -> dict[str, int]:
        """Frames read per channel."""
        return self._add_run(dict(self._channels))

    def _add_run(self, counts: dict[str, int]) -> dict[str, int]:
        """``counts`` with the current run of frames on one channel added to it."""
        if self._ch_run:
            counts[self._ch_last] = counts.get(self._ch_last, 0) + self._ch_run
        return counts

    def feed(self, f: LogFrame) -> None:
        ch = f.channel
        # per-channel counts by runs (a log is mostly one channel): no dict per frame
        if ch == self._ch_last:
            self._ch_run += 1
        else:
            self._add_run(self._channels)
            self._ch_last = ch
            self._ch_run = 1
        if self.channel is not None and ch != self.channel:
            self.other_channel += 1
            return
        t = f.t_s
        if self.t_first is None:
            self.t_first = t
        self.t_last = t
        _inp, events = self.pipeline.feed(
            t,
            f.arbitration_id,
            f.data,
            is_extended=f.is_extended,
            is_fd=f.is_fd,
            is_remote=f.is_remote,
            is_error=f.is_error,
        )
        if t >= self._next_tick or t < self._next_tick - 2 * self.tick_s:
            # (the second case: the log's time base went backwards; tick from there)
            self._next_tick = t + self.tick_s
            events = events + self.engine.tick(t)
        for ev in events:
            self.events.append(ev)
            if self.on_event is not None:
                self.on_event(ev)
        if self._trace_every and t >= self._next_trace:
            self._next_trace = t + self._trace_every
            self.trace["t"].append(t)
            for i, w in enumerate(WHEELS):
                s = self.engine.snapshot(i)
                self.trace[f"theta_{w}"].append(s.theta_hat)
                self.trace[f"residual_{w}"].append(s.residual_rad_s)
                self.trace[f"state_{w}"].append(float(int(s.state)))

    def torque_check(self) -> dict[str, Any]:
        """The engine's torque-check counters and what they say (``torque_findings``)."""
        e = self.engine
        fit = e.torque_fit()
        check: dict[str, Any] = {
            "rolling_samples": {w: e.torque_rolling[i] for i, w in enumerate(WHEELS)},
            "implausible_samples": {w: e.torque_implausible[i] for i, w in enumerate(WHEELS)},
            "mu_max": {w: round(e.torque_mu_max[i], 3) for i, w in enumerate(WHEELS)},
            "drive": {"windows": fit["drive"]["windows"], "slope": _round(fit["drive"]["slope"])},
            "brake": {"windows": fit["brake"]["windows"], "slope": _round(fit["brake"]["slope"])},
        }
        check["findings"] = torque_findings(check)
        return check

    def summary(self, stats: LogStats | None, wall_s: float) -> dict[str, Any]:
        c = self.pipeline.counts
        codec = self.pipeline.codec
        rejected = self.pipeline.rejections()
        t0 = self.t_first if self.t_first is not None else 0.0
        t1 = self.t_last if self.t_last is not None else t0
        alarms = {
            w: {
                "jump": self.engine.alarms[(i, Rule.JUMP)],
                "shift": self.engine.alarms[(i, Rule.SHIFT)],
            }
            for i, w in enumerate(WHEELS)
        }
        read = stats.frames if stats is not None else c.frames + self.other_channel
        out: dict[str, Any] = {
            "frames_read": read,
            "frames_used": c.used,
            "frames_rejected": rejected,
            "frames_unmapped": int(getattr(codec, "unmapped", 0)),
            "frames_held": int(getattr(codec, "held", 0)),
            # torque contributions set to 0 N m: their measured drive ratio was no gear
            "torque_ratio_dropped": int(getattr(codec, "ratio_dropped", 0)),
            "values_rejected": {
                k: v for k, v in getattr(codec, "value_rejections", {}).items() if v
            },
            # classic frames decoded of messages the DBC flags CAN FD, per message
            "frames_fd_as_classic": dict(getattr(codec, "fd_as_classic", {})),
            "frames_other_channel": self.other_channel,
            "wheel_samples": {w: self.engine.samples[i] for i, w in enumerate(WHEELS)},
            "time_anomalies": dict(self.engine.anomalies),
            # lone-slip episodes: confirmed (judged by rule 1 unless also counted as
            # grip_consistent by the breakaway test) or a vehicle event (vetoed)
            "lone_slips": {k: self.engine.lone_slips[k]
                           for k in ("confirmed", "vetoed", "grip_consistent")},
            # coverage: seconds each wheel slipped (excited), and seconds the rules could
            # judge it (slipping alone, or within rule 2's hold after): a wheel with no
            # judged time was never looked at, which is not "healthy"
            "excited_s": {w: round(self.engine.excited_s[i], 3)
                          for i, w in enumerate(WHEELS)},
            "judged_s": {w: round(self.engine.judged_s[i], 3) for i, w in enumerate(WHEELS)},
            # wheel-speed plausibility: times each wheel entered SENSOR_FAULT, seconds in it
            "sensor_faults": {w: self.engine.sensor_faults[i] for i, w in enumerate(WHEELS)},
            "sensor_fault_s": {w: round(self.engine.sensor_fault_time_s[i], 3)
                               for i, w in enumerate(WHEELS)},
            # ... and its samples held as implausible (neither adapted nor judged)
            "sensor_held_samples": {w: self.engine.sensor_held_samples[i]
                                    for i, w in enumerate(WHEELS)},
            # speed samples whose torque was older than 1.5 of its periods (torque frames
            # lost): the friction of those intervals was not measured
            "torque_stale_samples": {w: self.engine.torque_stale_samples[i]
                                     for i, w in enumerate(WHEELS)},
            # the largest lateral acceleration of the curves read from the wheel speeds
            # (v^2 |kappa|): above 1.2 g on a road car, track_m or the mapping is wrong
            "lateral_max_m_s2": round(self.engine.lateral_max_m_s2, 3),
            # each wheel's rolling radius over the four's geometric mean, as learnt by
            # the end, and the seconds of cruising it was learnt from
            "rolling_radius": {w: round(self.engine.radius_scale[i], 6)
                               for i, w in enumerate(WHEELS)},
            "radius_learned_s": round(self.engine.radius_learned_s, 3),
            "duration_s": round(t1 - t0, 6),
            "alarms": alarms,
            # of the jump alarms, those the breakaway step raised (not rule 1's residual)
            "breakaway_step_alarms": {w: self.engine.step_alarms[i]
                                      for i, w in enumerate(WHEELS)},
            # of the shift alarms, those the breakaway band raised (not rule 2's theta_hat)
            "breakaway_band_alarms": {w: self.engine.band_alarms[i]
                                      for i, w in enumerate(WHEELS)},
            # a rear wheel's readings (steps of less grip, readings above the band)
            # read as the road: the front wheel of the side read the same grip at the
            # same spot (a patch, a split; not counted)
            "road_readings": {w: self.engine.road_readings[i] for i, w in enumerate(WHEELS)},
            # of the jump alarms, those the slide test raised at a lone slip
            "slide_alarms": {w: self.engine.slide_alarms[i] for i, w in enumerate(WHEELS)},
            # the largest sliding reading over the rolling bound outside vehicle events
            "slide_ratio_max": {w: round(self.engine.slide_ratio_max[i], 4)
                                for i, w in enumerate(WHEELS)},
            # the torque mapping against the wheel equation and the vehicle's acceleration
            "torque_check": self.torque_check(),
            "final_states": {w: s.name for w, s in zip(WHEELS, self.engine.states, strict=False)},
            "final_theta_hat": {
                w: _finite(self.engine.snapshot(i).theta_hat) for i, w in enumerate(WHEELS)
            },
            "wall_s": round(wall_s, 4),
            "speed_x_realtime": round((t1 - t0) / wall_s, 1) if wall_s > 0 else None,
            "channels_seen": dict(self.channels_seen),
        }
        if stats is not None:
            out["lines"] = stats.lines
            out["lines_skipped"] = dict(stats.skipped)
            # per reason, its first skipped line: "file:line: what is wrong" (in the order
            # the reasons first occurred)
            out["lines_skipped_first"] = dict(stats.first_skip)
            if stats.dropped_frames:
                out["recorder_dropped_frames"] = stats.dropped_frames
        # Every frame is accounted for: read = used + rejected + unmapped + held + other
        # channel (held: a torque part waiting for the wheel's other torque messages).
        return out


def replay_log(
    path: str | Path,
    codec: Codec,
    engine: Engine,
    *,
    channel: str | None,
    on_event: Callable[[FaultEvent], None] | None = None,
    progress: bool = False,
    trace_every_s: float | None = None,
    frames: Iterable[LogFrame] | None = None,
    after_frame: Callable[[float], None] | None = None,
) -> ReplayResult:
    """Replay one log (streamed: constant memory). Raises LogFormatError for bad files.

    ``frames``: replay these instead of reading ``path`` (``path`` then only names it).
    ``after_frame(t_s)``: called after every frame is fed (tfdaemon calibrate's probe).
    """
    rp = Replayer(codec, engine, channel=channel, on_event=on_event, trace_every_s=trace_every_s)
    wall0 = time.perf_counter()
    stats: LogStats | None = None
    size = 0
    if frames is None:
        stream = open_log(path)
        stats = stream.stats
        try:
            size = Path(path).stat().st_size
        except OSError:
            size = 0
        src: Iterable[LogFrame] = stream
    else:
        stream = None
        src = frames
    bar = (
        _Progress(str(path), size)
        if progress and size > 5_000_000 and sys.stderr.isatty()
        else None
    )
    try:
        n = 0
        for f in src:
            rp.feed(f)
            if after_frame is not None:
                after_frame(f.t_s)
            n += 1
            if bar is not None and n % 50000 == 0:
                bar.update(f.line)
    finally:
        if stream is not None:
            stream.close()
        if bar is not None:
            bar.done()
    wall = time.perf_counter() - wall0
    t0 = rp.t_first if rp.t_first is not None else 0.0
    res = ReplayResult(
        path=str(path),
        events=[event_record(ev, t0) for ev in rp.events],
        summary=rp.summary(stats, wall),
        final_states=engine.states,
        trace=rp.trace if trace_every_s else None,
    )
    if stats is not None and rp.pipeline.counts.frames == 0 and rp.channels_seen:
        res.summary["warning"] = (
            f"no frame on channel {channel!r}; channels in the log: "
            + ", ".join(sorted(rp.channels_seen))
        )
    return res


class _Progress:
    """A minimal stderr progress bar by lines read (a terminal only)."""

    def __init__(self, name: str, size: int) -> None:
        self.name = name
        self.size = size
        self.t0 = time.perf_counter()

    def update(self, line: int) -> None:
        # lines are ~40 bytes in candump logs: an estimate is enough for a bar
        frac = min(line * 41 / self.size, 1.0) if self.size else 0.0
        n = int(frac * 30)
        sys.stderr.write(f"\r{self.name}: [{'#' * n}{'.' * (30 - n)}] {frac * 100:5.1f}%")
        sys.stderr.flush()

    def done(self) -> None:
        sys.stderr.write("\r" + " " * (len(self.name) + 45) + "\r")
        sys.stderr.flush()
