"""``tfdaemon demo``: the built-in demo vehicle, no CAN hardware needed.

The plant simulator drives a python-can ``virtual`` bus through the reference DBC
in real time (or faster); the daemon's real loop (reader thread, queue, codec,
engine, alarm frames, metrics) sits on the same bus. A live per-wheel view is
printed every second, alarm events as they happen, and a summary at the end.
The default scenario injects a tire fault at t = 20 s, so an alarm comes within
the first half minute; the demo ends after the drive (about 30 s) unless
``--forever`` repeats it with new seeds.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from tfdaemon.cli._common import default_config_path, setup_logging
from tfdaemon.core.raisers import describe_raise
from tfdaemon.core.types import WHEELS, WheelState

DEMO_CHANNEL = "tfdaemon-demo"


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("demo", help="run the daemon on a simulated vehicle (no CAN needed)")
    p.add_argument("--scenario", default="demo", help="scenario name or file (default: demo)")
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice real time)")
    p.add_argument("--forever", action="store_true", help="repeat the drive with new seeds")
    p.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds of wall time"
    )
    p.add_argument("--port", type=int, default=None, help="metrics port (default: config's)")
    p.add_argument("--no-metrics", action="store_true", help="do not serve metrics")
    p.add_argument("--quiet", action="store_true", help="no live view, events and summary only")
    p.set_defaults(func=run)


class _Sender(threading.Thread):
    """Paces the scenario's frames onto the virtual bus by their timestamps."""

    def __init__(self, frames: list[Any], speed: float, stop: threading.Event) -> None:
        super().__init__(name="demo-vehicle", daemon=True)
        import can

        # Frames carry the drive's own time (mapped onto the wall clock at the start), as
        # a kernel would stamp them in real time: at --speed 5 they arrive 5x faster but
        # the observer still integrates the drive's 10 ms periods.
        self.bus = can.Bus(interface="virtual", channel=DEMO_CHANNEL, preserve_timestamps=True)
        self.frames = frames
        self.speed = speed
        self.stop_ev = stop
        self.sent = 0
        self.sim_t = 0.0
        #: the monotonic clock when the drive's first frame was stamped: the daemon's
        #: engine time of the drive's start (it maps the wall-clock stamps onto the
        #: monotonic clock), so an event at engine time t is at t - start_mono of the drive
        self.start_mono: float | None = None

    def run(self) -> None:
        import can

        try:
            if not self.frames:
                return
            t0 = self.frames[0].t_s
            wall0 = time.monotonic()
            stamp0 = time.time()
            self.start_mono = wall0
            for f in self.frames:
                if self.stop_ev.is_set():
                    return
                due = wall0 + (f.t_s - t0) / self.speed
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                self.bus.send(
                    can.Message(
                        arbitration_id=f.arbitration_id,
                        data=f.data,
                        is_extended_id=f.is_extended,
                        timestamp=stamp0 + (f.t_s - t0),
                    )
                )
                self.sent += 1
                self.sim_t = f.t_s - t0
        finally:
            self.bus.shutdown()


def _view(daemon: Any, sim_t: float) -> str:
    eng = daemon.engine
    cells = []
    for i, w in enumerate(WHEELS):
        s = eng.snapshot(i)
        mark = ("!" if s.state in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)
                else "?" if s.state == WheelState.SENSOR_FAULT else " ")
        cells.append(
            f"{w} theta={s.theta_hat:4.2f} res={s.residual_rad_s:+6.2f} {s.state.name:12}{mark}"
        )
    return f"t={sim_t:5.1f}s | " + " | ".join(cells)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.cli.run import build_daemon
    from tfdaemon.config import load_config
    from tfdaemon.errors import TfdError
    from tfdaemon.sim.drive import drive_frames
    from tfdaemon.sim.scenario import load_scenario, wrap_text

    setup_logging("error")  # alarms are printed by the view; keep the log quiet
    if not args.speed > 0:
        raise TfdError("--speed must be > 0")
    overrides: dict[str, Any] = {"bus.interface": "virtual", "bus.channel": DEMO_CHANNEL}
    if args.port is not None:
        overrides["metrics.port"] = args.port
    if args.no_metrics:
        overrides["metrics.enabled"] = False
    cfg = load_config(args.config or default_config_path(), overrides=overrides)
    scenario = load_scenario(args.scenario)
    out = sys.stdout
    out.write(
        f"tfdaemon demo: scenario {scenario.name!r}, {scenario.duration_s:.0f} s at "
        f"{args.speed:g}x real time on a python-can virtual bus\n"
    )
    out.write(wrap_text(scenario.description, "  ") + "\n")
    out.flush()

    import can

    def on_event(ev: Any) -> None:
        if ev.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT):
            start = sender.start_mono if sender is not None else None
            at = f"at t={ev.t_s - start:.2f} s " if start is not None else ""  # drive time
            out.write(
                f"\n*** ALARM {at}{ev.wheel_name}: {ev.new.name} raised by "
                f"{describe_raise(ev.raised_by, ev.value, ev.threshold)}; "
                f"theta_hat={ev.theta_hat:.2f}\n"
            )
            out.flush()

    with tempfile.TemporaryDirectory(prefix="tfdaemon-demo-") as state_dir:
        try:
            daemon, server = build_daemon(
                cfg,
                Path(state_dir),
                bus_factory=lambda: can.Bus(interface="virtual", channel=DEMO_CHANNEL),
                on_event=on_event,
            )
        except TfdError as err:
            if "metrics" not in str(err):
                raise
            out.write(f"warning: {err}; running without metrics\n")
            cfg = load_config(
                args.config or default_config_path(),
                overrides={**overrides, "metrics.enabled": False},
            )
            daemon, server = build_daemon(
                cfg,
                Path(state_dir),
                bus_factory=lambda: can.Bus(interface="virtual", channel=DEMO_CHANNEL),
                on_event=on_event,
            )
        if server is not None:
            out.write(f"metrics: http://{cfg.metrics.address}:{server.server_port}/metrics\n")
        stop = threading.Event()
        daemon.start()
        wall0 = time.monotonic()
        seed = scenario.seed
        sender: _Sender | None = None
        alarms_seen = 0
        try:
            while True:
                sc = scenario.with_seed(seed)
                frames = list(drive_frames(sc.simulate(), cfg))
                sender = _Sender(frames, args.speed, stop)
                sender.start()
                next_view = time.monotonic()
                while sender.is_alive() or not daemon.queue.empty():
                    daemon.tick(0.02)
                    now = time.monotonic()
                    if not args.quiet and now >= next_view:
                        next_view = now + 1.0
                        out.write(_view(daemon, sender.sim_t) + "\n")
                        out.flush()
                    if args.duration is not None and now - wall0 >= args.duration:
                        stop.set()
                        break
                if stop.is_set() or not args.forever:
                    break
                seed += 1
        except KeyboardInterrupt:
            stop.set()
        finally:
            stop.set()
            if sender is not None:
                sender.join(timeout=2.0)
            daemon.shutdown()
            if server is not None:
                server.shutdown()
                server.server_close()
        st = daemon.stats
        eng = daemon.engine
        out.write("\nsummary\n")
        out.write(
            f"  frames received {st.frames}, used {st.used}, dropped {st.dropped}, "
            f"rejected {sum(daemon.codec.rejections.values())}\n"
        )
        for i, w in enumerate(WHEELS):
            s = eng.snapshot(i)
            a = sum(n for (k, _r), n in eng.alarms.items() if k == i)
            alarms_seen += a
            out.write(
                f"  {w}: {s.state.name:12} theta_hat {s.theta_hat:4.2f}  alarms {a}  "
                f"samples {s.samples}\n"
            )
        out.write(f"  alarm frames sent {int(daemon.metrics.alarm_frames_sent._value.get())}\n")
        faults = ", ".join(f"{f.wheel} {f.type} at {f.onset_s:g} s" for f in scenario.expect.faults)
        out.write(f"  injected: {faults or 'none'}\n")
    return 0
