"""Opening the CAN bus (python-can) and watching the link, for the daemon.

Raises from :func:`open_bus` are what python-can raises: ``OSError`` (for
socketcan a missing interface is a bare ``OSError`` ENODEV) or ``can.CanError``;
the daemon catches both and retries with backoff.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from tfdaemon.config import Config

IFF_UP = 0x1


def bus_kwargs(cfg: Config, can_filters: list[dict[str, Any]] | None) -> dict[str, Any]:
    kw: dict[str, Any] = {
        "interface": cfg.bus.interface,
        "channel": cfg.bus.channel,
        "receive_own_messages": cfg.bus.receive_own_messages,
        "fd": cfg.bus.fd,
    }
    if can_filters:
        kw["can_filters"] = can_filters
    if cfg.bus.bitrate is not None and cfg.bus.interface != "socketcan":
        kw["bitrate"] = cfg.bus.bitrate
    return kw


def open_bus(cfg: Config, can_filters: list[dict[str, Any]] | None = None) -> can.BusABC:
    """Open the configured bus with kernel filters for the mapped IDs."""
    return can.Bus(**bus_kwargs(cfg, can_filters))


def link_watch(
    cfg: Config, sys_class_net: Path = Path("/sys/class/net")
) -> Callable[[], bool | None]:
    """A callable telling whether a socketcan interface is present and up.

    Returns None (unknown) for other interfaces. Reads ``/sys/class/net/<if>/flags``,
    which needs no netlink socket (the systemd unit allows none).
    """
    if cfg.bus.interface != "socketcan":
        return lambda: None
    flags = sys_class_net / cfg.bus.channel / "flags"

    def up() -> bool | None:
        try:
            return bool(int(flags.read_text().strip(), 16) & IFF_UP)
        except FileNotFoundError:
            return False
        except (OSError, ValueError):
            return None

    return up
