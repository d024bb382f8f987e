"""Opening the CAN bus (python-can) and watching the link, for the daemon.

Raises from :func:`open_bus` are what python-can raises: ``OSError`` (for
socketcan a missing interface is a bare ``OSError`` ENODEV) or ``can.CanError``;
the daemon catches both and retries with backoff.
"""

from __future__ import annotations

import logging
import socket
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from tfdaemon.config import Config

IFF_UP = 0x1

log = logging.getLogger("tfdaemon")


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
    """Open the configured bus with kernel filters for the mapped IDs; on SocketCAN
    also with the kernel's count of frames its receive queue dropped (see
    :func:`count_socket_drops`)."""
    bus = can.Bus(**bus_kwargs(cfg, can_filters))
    count_socket_drops(bus)
    return bus


#: ``SO_RXQ_OVFL`` (include/uapi/asm-generic/socket.h); Python's socket module lacks it.
SO_RXQ_OVFL = 40
_U32 = struct.Struct("=I")
_OVFL_CMSG_SPACE = socket.CMSG_SPACE(_U32.size)


class DropCountingSocket:
    """A SocketCAN socket with ``SO_RXQ_OVFL`` on, the drop count taken off each message.

    With the option set the kernel attaches to a received frame the number of frames
    this socket's receive queue has dropped so far (a full queue: the reader fell
    behind). python-can 4.6.1's ``capture_message`` accepts exactly one control
    message (the timestamp), so this wrapper, put in place of the bus's socket,
    receives with room for both, keeps the count in :attr:`kernel_drops` and hands
    python-can the rest. Everything else is the socket's own (``__getattr__``).
    """

    def __init__(self, sock: socket.socket) -> None:
        self._sock = sock
        #: frames the kernel dropped for this socket since it was opened (as of the
        #: last frame received: the count arrives with the next frame after a drop)
        self.kernel_drops = 0

    def recvmsg(
        self, bufsize: int, ancbufsize: int = 0, flags: int = 0
    ) -> tuple[bytes, list[tuple[int, int, bytes]], int, Any]:
        data, anc, msg_flags, addr = self._sock.recvmsg(
            bufsize, ancbufsize + _OVFL_CMSG_SPACE, flags
        )
        rest = []
        for level, kind, payload in anc:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(payload) >= 4:
                self.kernel_drops = _U32.unpack_from(payload)[0]
            else:
                rest.append((level, kind, payload))
        return data, rest, msg_flags, addr

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sock, name)


def count_socket_drops(bus: can.BusABC) -> DropCountingSocket | None:
    """Turn on the kernel's receive-queue drop count for a python-can SocketCAN bus.

    Returns the wrapper now in ``bus.socket`` (its ``kernel_drops`` is the count), or
    None for other interfaces or when the kernel refuses the option.
    """
    sock = getattr(bus, "socket", None)
    if isinstance(sock, DropCountingSocket):
        return sock
    if not isinstance(sock, socket.socket) or sock.family != getattr(socket, "AF_CAN", -1):
        return None
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
    except OSError as err:
        log.info("no kernel drop count on %s: %s", getattr(bus, "channel_info", "bus"), err)
        return None
    wrapper = DropCountingSocket(sock)
    bus.socket = wrapper  # type: ignore[attr-defined]
    return wrapper


def socket_drops(bus: Any) -> int | None:
    """The kernel's count of frames dropped for ``bus``'s socket, or None if not counted."""
    sock = getattr(bus, "socket", None)
    return sock.kernel_drops if isinstance(sock, DropCountingSocket) else None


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
