"""``tfdaemon check-config [-c FILE] [--set KEY=VALUE ...]``: validate a configuration.

Reports every problem at once, one per line as ``FILE: key.path (line N): message``, and
exits with :attr:`ConfigError.exit_code` (2), never with a traceback. A valid file prints
``config OK`` and a summary (bus, DBC, mapped IDs, wheels and their sources, alarm IDs,
metrics endpoint) and exits 0; warnings go to stderr either way.

Default ``-c`` (as for every subcommand, :func:`tfdaemon.cli._common.default_config_path`):
``config/tfdaemon.yaml`` of the source checkout this module runs from, else
``/etc/tfdaemon/tfdaemon.yaml`` (the box's own), else the copy an install carries under
``<prefix>/share/tfdaemon/config/``.

``--log LOG`` (repeatable) also replays each log through the valid configuration and
checks the mapping against it: a log none of whose frames gives a wheel speed fails as
``tfdaemon replay`` does, and the torque check (``torque_check`` of the replay summary,
docs/replay.md) prints what it measured; a finding (a torque implying more friction than
a tire carries, or a fit against the car's acceleration with the wrong sign or a scale
off by more than 2) exits 1, with the factor to scale the torques by.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from tfdaemon.cli._common import SYSTEM_CONFIG, default_config_path
from tfdaemon.errors import ConfigError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "check-config",
        help="validate a configuration file, reporting every problem at once",
        description=(
            "Validate a configuration file and the DBC files it names. Every problem is "
            "reported with its key path and line. Default file: config/tfdaemon.yaml of "
            f"the source checkout, else {SYSTEM_CONFIG}, else the installed "
            "<prefix>/share/tfdaemon/config/tfdaemon.yaml."
        ),
    )
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key before validation (dotted path; the value is YAML), "
        "e.g. --set dbc=/path/car.dbc; repeatable",
    )
    p.add_argument(
        "--log",
        dest="logs",
        action="append",
        type=Path,
        default=[],
        metavar="LOG",
        help="also replay this log and check the mapping against it (frames decoded, "
        "the torque check); repeatable",
    )
    p.set_defaults(func=run)


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    problems = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            problems.append(f"--set {item!r}: expected KEY=VALUE")
            continue
        try:
            out[key.strip()] = yaml.safe_load(value) if value.strip() else None
        except yaml.YAMLError as err:
            problems.append(f"--set {item!r}: value is not YAML: {err}")
    if problems:
        raise ConfigError(problems)
    return out


def run(args: argparse.Namespace) -> int:
    from tfdaemon.config import load_config

    path: Path = args.config or default_config_path()
    try:
        cfg = load_config(path, overrides=_parse_overrides(args.overrides))
    except ConfigError as err:
        n = len(err.problems)
        for problem in err.problems:
            print(f"{path}: {problem}", file=sys.stderr)
        print(f"{path}: {n} problem{'s' if n != 1 else ''}", file=sys.stderr)
        return err.exit_code
    for w in cfg.warnings:
        print(f"{path}: warning: {w}", file=sys.stderr)
    print(f"config OK: {path}")
    for line in summary(cfg):
        print(f"  {line}")
    return check_logs(cfg, list(getattr(args, "logs", []) or []))


def check_logs(cfg: Any, logs: list[Path]) -> int:
    """Replay each log through ``cfg`` and report the torque check; 0, or 1 when a
    torque finding contradicts the mapping (a log that decodes nothing raises as
    ``tfdaemon replay``)."""
    if not logs:
        return 0
    from tfdaemon.app import resolve_gains, user_cache_dir
    from tfdaemon.cli.replay import nothing_replayed, replay_task
    from tfdaemon.errors import TfdError

    gains = resolve_gains(cfg, user_cache_dir())
    findings = 0
    for log in logs:
        if not log.is_file():
            raise TfdError(f"{log}: no such log file")
        res = replay_task((cfg, gains, cfg.bus.channel, False), str(log))
        err = nothing_replayed(res, cfg.bus.channel)
        if err is not None:
            raise err
        s = res.summary
        tc = s["torque_check"]

        def fit(name: str, tc: dict[str, Any] = tc) -> str:
            f = tc[name]
            slope = "-" if f["slope"] is None else f"{f['slope']:.2f}"
            return f"{name} slope {slope} ({f['windows']} windows)"

        print(f"log {log}: {s['frames_used']} of {s['frames_read']} frames used; torque "
              f"check: {sum(tc['rolling_samples'].values())} rolling samples, largest "
              f"implied friction {max(tc['mu_max'].values()):.2f}, {fit('drive')}, "
              f"{fit('brake')}")
        for line in tc["findings"]:
            print(f"{log}: torque: {line}", file=sys.stderr)
        findings += len(tc["findings"])
    if findings:
        print(f"{findings} torque finding{'s' if findings != 1 else ''}: the torque mapping "
              "disagrees with the logs", file=sys.stderr)
        return 1
    return 0


def summary(cfg: Any) -> list[str]:
    """Human-readable lines describing a valid configuration."""

    def fid(name: str, db: Any = cfg.db) -> str:
        m = {mm.name: mm for mm in db.messages}[name]
        return f"0x{m.frame_id:X}"

    sig = cfg.signals
    lines = [
        f"bus: {cfg.bus.interface} {cfg.bus.channel}" + (" (CAN FD)" if cfg.bus.fd else ""),
        f"dbc: {cfg.dbc} ({len(cfg.db.messages)} messages"
        + (", strict)" if cfg.dbc_strict else ", not strict)"),
        "mapped IDs: " + ", ".join(f"{n} {fid(n)}" for n in sig.messages),
    ]
    for s in sig.speed:
        lines.append(f"speed  {s.wheel}: {s.message}.{s.signal} [{s.unit}]")
    if sig.torque_none or not sig.torque:
        lines.append("torque: none (0 N m)")
    for t in sig.torque:
        lines.append(
            f"torque {','.join(t.wheels)}: {t.gain:g} * {t.message}.{t.signal} [N m, +brakes]"
        )
    for i in sig.integrity:
        parts = []
        if i.counter:
            parts.append(f"counter {i.counter}")
        if i.checksum:
            parts.append(f"checksum {i.checksum.signal} ({i.checksum.algorithm})")
        if i.timeout_s is not None:
            parts.append(f"timeout {i.timeout_s * 1000:g} ms")
        lines.append(f"integrity {i.message}: " + (", ".join(parts) or "none"))
    if cfg.alarm.enabled and cfg.alarm_db is not None:
        names = [cfg.alarm.status_message, *(n for _, n in cfg.alarm.wheel_messages)]
        lines.append(
            "alarm: "
            + ", ".join(f"{n} {fid(n, cfg.alarm_db)}" for n in names)
            + f" every {cfg.alarm.cycle_s:g} s"
            + (" and on change" if cfg.alarm.send_on_change else "")
        )
    else:
        lines.append("alarm: disabled")
    m = cfg.metrics
    lines.append(f"metrics: http://{m.address}:{m.port}/" if m.enabled else "metrics: disabled")
    thr = cfg.rules.residual_threshold_rad_s
    lines.append(
        f"observer: gains {'designed at start-up' if cfg.observer.gains == 'design' else 'given'}"
        f", rule-1 threshold {thr if thr == 'theory' else f'{thr:g} rad/s'}"
    )
    return lines
