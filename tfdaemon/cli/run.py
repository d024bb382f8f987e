"""``tfdaemon run -c FILE``: the real-time daemon on a CAN bus.

SIGTERM and SIGINT stop it cleanly (STOPPING=1, the last state written, the bus
closed, exit 0). A bad config exits 2 with every problem listed; a bus that is
missing or goes away never ends the daemon (it reopens with backoff).
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path
from typing import Any

from tfdaemon._pure import build_status
from tfdaemon.cli._common import default_config_path, setup_logging
from tfdaemon.errors import TfdError

log = logging.getLogger("tfdaemon")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("run", help="run the daemon on the configured CAN bus")
    p.add_argument(
        "-c",
        "--config",
        type=Path,
        default=None,
        help="configuration file (default: config/tfdaemon.yaml of a checkout, "
        "else /etc/tfdaemon/tfdaemon.yaml)",
    )
    p.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="state directory (default: config state_dir, $STATE_DIRECTORY, /var/lib/tfdaemon)",
    )
    p.add_argument("--channel", default=None, help="override bus.channel")
    p.add_argument("--interface", default=None, help="override bus.interface")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
    p.set_defaults(func=run)


def build_daemon(
    cfg: Any,
    state_dir: Path | None,
    *,
    bus_factory: Any = None,
    serve_metrics: bool = True,
    on_event: Any = None,
    notifier: Any = None,
) -> tuple[Any, Any]:
    """The daemon for a config; returns (daemon, metrics HTTP server or None)."""
    from tfdaemon.app import build_engine, config_info
    from tfdaemon.canio.alarm import AlarmEncoder
    from tfdaemon.canio.bus import link_watch, open_bus
    from tfdaemon.canio.codec import Codec
    from tfdaemon.daemon import Daemon
    from tfdaemon.metrics import InterfaceCounters, Metrics, serve
    from tfdaemon.sdnotify import Notifier

    engine, gains = build_engine(cfg, cache_dir=state_dir)
    codec = Codec.from_config(cfg)
    alarm = AlarmEncoder.from_config(cfg) if cfg.alarm.enabled else None
    metrics = Metrics()
    if cfg.bus.interface == "socketcan":
        metrics.registry.register(InterfaceCounters(cfg.bus.channel))
    metrics.set_config(
        config_info(cfg, gains),
        engine.rule_params.residual_threshold_rad_s,
        cfg.band.low,
        cfg.band.high,
    )
    server = None
    if serve_metrics and cfg.metrics.enabled:
        try:
            server = serve(metrics, cfg.metrics.address, cfg.metrics.port)
        except OSError as err:
            raise TfdError(
                f"metrics: cannot listen on {cfg.metrics.address}:{cfg.metrics.port}: "
                f"{err.strerror or err}"
            ) from err
    filters = codec.can_filters()
    daemon = Daemon(
        engine=engine,
        codec=codec,
        bus_factory=bus_factory or (lambda: open_bus(cfg, filters)),
        metrics=metrics,
        notifier=notifier or Notifier(),
        alarm=alarm,
        state_dir=state_dir,
        queue_size=cfg.queue_size,
        alarm_cycle_s=cfg.alarm.cycle_s,
        on_event=on_event,
        link_up=link_watch(cfg) if bus_factory is None else None,
    )
    build = build_status()
    if build != "compiled":
        log.warning(
            "the hot path runs %s (no complete mypyc build): expect several times the CPU "
            "(see README, 'The compiled hot path')",
            build,
        )
    log.info(
        "tfdaemon on %s:%s, gains %s (theory threshold %.3f rad/s, in use %.3f rad/s), metrics %s",
        cfg.bus.interface,
        cfg.bus.channel,
        gains.source,
        gains.theory_threshold_rad_s,
        engine.rule_params.residual_threshold_rad_s,
        f"http://{cfg.metrics.address}:{cfg.metrics.port}/metrics" if server else "off",
    )
    return daemon, server


def run(args: argparse.Namespace) -> int:
    from tfdaemon.config import load_config

    setup_logging(args.log_level)
    overrides = {}
    if args.channel:
        overrides["bus.channel"] = args.channel
    if args.interface:
        overrides["bus.interface"] = args.interface
    cfg = load_config(args.config or default_config_path(), overrides=overrides or None)
    for w in cfg.warnings:
        log.warning("config: %s", w)
    state_dir = args.state_dir or cfg.resolve_state_dir()
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        log.info("%s: stopping", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    daemon, server = build_daemon(cfg, state_dir)
    try:
        daemon.run(stop)
    finally:
        if server is not None:
            server.shutdown()
            server.server_close()
    log.info(
        "stopped: %d frames, %d used, %d dropped",
        daemon.stats.frames,
        daemon.stats.used,
        daemon.stats.dropped,
    )
    return 0
