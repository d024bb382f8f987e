"""sd_notify written by hand to ``$NOTIFY_SOCKET``, after systemd's self-contained example.

The protocol is one datagram of ``KEY=VALUE`` lines to an AF_UNIX socket; an
address starting with ``@`` is in the abstract namespace. Without
``$NOTIFY_SOCKET`` every call is a no-op, so the daemon runs the same way by
hand and under systemd. Send errors are swallowed and counted: a notification
must never take the daemon down.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


class Notifier:
    """Sends READY, WATCHDOG, STATUS and STOPPING to systemd.

    Args:
        env: the environment to read NOTIFY_SOCKET and WATCHDOG_USEC from.
    """

    def __init__(self, env: Mapping[str, str] | None = None) -> None:
        env = os.environ if env is None else env
        addr = env.get("NOTIFY_SOCKET", "")
        self.address: str | None = None
        if addr.startswith("@"):
            self.address = "\0" + addr[1:]
        elif addr.startswith("/"):
            self.address = addr
        self.watchdog_interval_s: float | None = None
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        if usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
            # Ping at half the watchdog period, as sd_watchdog_enabled(3) advises.
            self.watchdog_interval_s = int(usec) / 1e6 / 2.0
        self.failures = 0
        self._sock: socket.socket | None = None
        self._last_watchdog: float | None = None

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def send(self, **fields: str | int) -> bool:
        """Send ``KEY=VALUE`` fields in one datagram; returns False if it failed."""
        if self.address is None:
            return False
        msg = "\n".join(f"{k}={v}" for k, v in fields.items()).encode()
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto(msg, self.address)
            return True
        except OSError:
            self.failures += 1
            return False

    def ready(self, status: str = "") -> bool:
        return self.send(READY=1, STATUS=status) if status else self.send(READY=1)

    def status(self, status: str) -> bool:
        return self.send(STATUS=status.replace("\n", " "))

    def stopping(self) -> bool:
        return self.send(STOPPING=1)

    def watchdog_due(self, now_s: float) -> bool:
        """Whether a WATCHDOG ping is due at monotonic time ``now_s``."""
        if self.watchdog_interval_s is None or self.address is None:
            return False
        return (
            self._last_watchdog is None or now_s - self._last_watchdog >= self.watchdog_interval_s
        )

    def watchdog(self, now_s: float) -> bool:
        self._last_watchdog = now_s
        return self.send(WATCHDOG=1)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
