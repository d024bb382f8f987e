"""Real-SocketCAN test tier: fixtures for tests that need a kernel vcan interface.

Run this tier with ``scripts/vcan-tier [pytest args]`` (see tests/vcan/README.md). The
script provides a real vcan interface, on the host when its kernel can, else inside a
Debian kernel under qemu, and sets:

* ``TFD_VCAN=1``: without it nothing in tests/vcan is collected, so a plain
  ``pytest tests/`` on a machine without CAN neither fails nor skips here;
* ``TFD_VCAN_IFACE``: the interface (default ``vcan0``);
* ``TFD_VCAN_SLOWDOWN``: how much slower than the host this Python runs (1 on the host,
  15 under qemu without KVM); scale every timeout and timing bound by it.

With ``TFD_VCAN=1`` an unusable interface is an error when ``CI=true`` (a tier that could
not run is a failure, not a skip) and a skip otherwise.

Fixtures for reuse: ``vcan_iface``, ``slowdown``, ``scaled``, ``socketcan_bus``,
``candump``, ``cansend``, ``vcan_link``.

Observed python-can 4.6.1 socketcan behaviour (Linux 6.1, asserted in test_smoke.py):

* interface set down: ``send`` raises ``can.CanOperationError`` with ``error_code ==
  errno.ENETDOWN`` (100), ``__cause__`` an ``OSError`` with the same errno, on every send
  while down; ``recv`` raises the same once (the socket's pending error), then returns
  ``None`` on timeout. After ``ip link set up`` the same bus works again.
* interface deleted: ``recv`` raises ``CanOperationError`` ``ENODEV`` (19) once, then
  returns ``None`` forever; ``send`` raises ``CanOperationError`` ``ENXIO`` (6, the socket
  was unbound). Re-creating the interface does not revive the old bus: it must be shut down
  and reopened. Opening a bus on a missing interface raises a bare ``OSError`` ``ENODEV``
  (not a ``CanError``). Opening on an interface that is down works; its sends raise
  ``ENETDOWN`` until it is up.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

_HERE = Path(__file__).resolve().parent
VCAN_ENABLED = os.environ.get("TFD_VCAN") == "1"

if not VCAN_ENABLED:
    # Collect nothing below this directory unless the tier runner asked for it; pytest
    # joins these globs to this conftest's directory. A file named explicitly on the
    # command line is still collected, and then skipped by _vcan_required below.
    collect_ignore_glob = ["*"]


def _env_iface() -> str:
    return os.environ.get("TFD_VCAN_IFACE", "vcan0")


def _env_slowdown() -> float:
    raw = os.environ.get("TFD_VCAN_SLOWDOWN", "1")
    try:
        value = float(raw)
    except ValueError:
        raise pytest.UsageError(f"TFD_VCAN_SLOWDOWN must be a number, got {raw!r}") from None
    return max(value, 1.0)


def _is_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


def vcan_problem(iface: str) -> str | None:
    """Why ``iface`` cannot be used for raw CAN, or None when a bound socket works."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as error:
        return f"socket(AF_CAN, SOCK_RAW, CAN_RAW) failed: {error} (kernel without CAN)"
    with sock:
        try:
            sock.bind((iface,))
        except OSError as error:
            return f"bind to {iface} failed: {error}"
    try:
        flags = int(Path(f"/sys/class/net/{iface}/flags").read_text(), 16)
    except (OSError, ValueError):
        return None
    if not flags & 0x1:  # IFF_UP
        return f"{iface} is down (ip link set up dev {iface})"
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # this hook sees the whole session: mark only the items below this directory
    for item in items:
        if _HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.vcan)


@pytest.fixture(scope="session", autouse=True)
def _vcan_required() -> None:
    """Every test here needs a usable vcan; CI=true turns a missing one into an error."""
    iface = _env_iface()
    if not VCAN_ENABLED:
        pytest.skip("real-SocketCAN tier: run scripts/vcan-tier (TFD_VCAN=1 is not set)")
    problem = vcan_problem(iface)
    if problem is None:
        return
    message = f"real-SocketCAN tier cannot run: {problem}; run scripts/vcan-tier"
    if _is_ci():
        pytest.fail(f"{message} [CI=true: a tier that could not run is a failure]", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="session")
def vcan_iface() -> str:
    """Name of the vcan interface under test (TFD_VCAN_IFACE, default vcan0)."""
    return _env_iface()


@pytest.fixture(scope="session")
def slowdown() -> float:
    """How many times slower than the host this run is (TFD_VCAN_SLOWDOWN, >= 1)."""
    return _env_slowdown()


@pytest.fixture(scope="session")
def scaled(slowdown: float) -> Callable[[float], float]:
    """``scaled(0.5)``: a host-calibrated duration in seconds, scaled for this run."""
    return lambda seconds: seconds * slowdown


# --------------------------------------------------------------------------- python-can


@pytest.fixture
def socketcan_bus(vcan_iface: str) -> Iterator[Callable[..., object]]:
    """Factory ``socketcan_bus(**kwargs) -> can.BusABC`` on the tier interface.

    Every bus it opens is shut down at teardown (shutdown is idempotent).
    """
    import can

    buses: list[can.BusABC] = []

    def open_bus(**kwargs: object) -> can.BusABC:
        kwargs.setdefault("channel", vcan_iface)
        bus = can.Bus(interface="socketcan", **kwargs)
        buses.append(bus)
        return bus

    yield open_bus
    for bus in buses:
        bus.shutdown()


# --------------------------------------------------------------------------- can-utils


@dataclass(frozen=True)
class CandumpFrame:
    """One line of ``candump -L`` / a canplayer log: ``(ts) iface ID#DATA``."""

    timestamp_s: float
    iface: str
    can_id: int
    is_extended: bool
    is_remote: bool
    is_fd: bool
    data: bytes

    @classmethod
    def parse(cls, line: str) -> CandumpFrame:
        match = _CANDUMP_LINE.match(line.strip())
        if not match:
            raise ValueError(f"not a candump -L line: {line!r}")
        ts, iface, can_id, sep, payload = match.groups()
        is_fd = sep == "##"
        is_remote = False
        if is_fd:
            payload = payload[1:]  # the flags nibble
        elif payload.upper().startswith("R"):
            is_remote, payload = True, ""
        return cls(
            timestamp_s=float(ts),
            iface=iface,
            can_id=int(can_id, 16),
            is_extended=len(can_id) == 8,
            is_remote=is_remote,
            is_fd=is_fd,
            data=bytes.fromhex(payload),
        )


_CANDUMP_LINE = re.compile(r"^\((\d+\.\d+)\)\s+(\S+)\s+([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})(##?)(\S*)")


class Candump:
    """``candump -L <iface>`` running in the background, writing to ``path``.

    Use as a context manager (or call start/stop). Output is line-buffered (stdbuf), so
    ``wait_for`` can poll while it runs. candump exits by itself when the interface goes
    down unless ``-D`` is among ``args``.
    """

    def __init__(self, iface: str, path: Path, slowdown: float, args: tuple[str, ...] = ()):
        self.iface = iface
        self.path = path
        self.slowdown = slowdown
        self.args = args
        self.proc: subprocess.Popen[bytes] | None = None
        self._stderr_path = path.with_suffix(path.suffix + ".stderr")

    def start(self) -> Candump:
        cmd = ["candump", "-L", *self.args, self.iface]
        if shutil.which("stdbuf"):
            cmd = ["stdbuf", "-oL", *cmd]
        with open(self.path, "wb") as out, open(self._stderr_path, "wb") as err:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL)
        self._wait_ready(timeout_s=5.0 * self.slowdown)
        return self

    def _wait_ready(self, timeout_s: float) -> None:
        """Wait until candump has its CAN socket and sleeps in select(): then it receives."""
        assert self.proc is not None
        deadline = time.monotonic() + timeout_s
        proc_dir = Path(f"/proc/{self.proc.pid}")
        have_socket_since: float | None = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"candump exited with {self.proc.returncode}: {self.stderr()}")
            try:
                fds = [os.readlink(fd) for fd in (proc_dir / "fd").iterdir()]
                wchan = (proc_dir / "wchan").read_text().strip()
            except OSError:
                fds, wchan = [], ""
            if any(fd.startswith("socket:") for fd in fds):
                if "select" in wchan or "poll" in wchan:
                    return
                if have_socket_since is None:
                    have_socket_since = time.monotonic()
                # no usable wchan (e.g. hidden): a socket and a short grace period
                elif (
                    wchan in ("", "0")
                    and time.monotonic() - have_socket_since > 0.2 * self.slowdown
                ):
                    return
            time.sleep(0.01)
        raise TimeoutError(f"candump on {self.iface} not ready after {timeout_s:.1f} s")

    def stop(self) -> None:
        """Stop candump (SIGINT, then SIGKILL); safe to call twice or after it exited."""
        if self.proc is None or self.proc.returncode is not None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=5.0 * self.slowdown)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> Candump:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def lines(self) -> list[str]:
        try:
            text = self.path.read_text()
        except FileNotFoundError:
            return []
        return [line for line in text.splitlines() if line.strip()]

    def frames(self) -> list[CandumpFrame]:
        return [CandumpFrame.parse(line) for line in self.lines()]

    def stderr(self) -> str:
        try:
            return self._stderr_path.read_text()
        except FileNotFoundError:
            return ""

    def wait_for(self, count: int, timeout_s: float = 2.0) -> list[CandumpFrame]:
        """Poll until at least ``count`` frames are captured; ``timeout_s`` is host time
        and is multiplied by the slowdown. Returns the frames so far (maybe fewer)."""
        deadline = time.monotonic() + timeout_s * self.slowdown
        while True:
            frames = self.frames()
            if len(frames) >= count or time.monotonic() >= deadline:
                return frames
            if self.proc is not None and self.proc.poll() is not None:
                return frames
            time.sleep(0.01)


@pytest.fixture
def candump(vcan_iface: str, slowdown: float, tmp_path: Path) -> Iterator[Callable[..., Candump]]:
    """Factory ``candump(iface=None, *args, name="candump.log") -> Candump`` (not started).

    ``with candump() as cap: ...; cap.wait_for(3)``; every capture is stopped at teardown.
    """
    started: list[Candump] = []

    def make(iface: str | None = None, *args: str, name: str = "candump.log") -> Candump:
        cap = Candump(iface or vcan_iface, tmp_path / name, slowdown, tuple(args))
        started.append(cap)
        return cap

    yield make
    for cap in started:
        cap.stop()


@pytest.fixture
def cansend(vcan_iface: str, slowdown: float) -> Callable[..., None]:
    """``cansend("123#DEADBEEF", iface=None)``: run can-utils' cansend, fail on error."""

    def send(frame: str, iface: str | None = None) -> None:
        result = subprocess.run(
            ["cansend", iface or vcan_iface, frame],
            capture_output=True,
            text=True,
            stdin=subprocess.DEVNULL,
            timeout=10.0 * slowdown,
            check=False,
        )
        if result.returncode != 0:
            raise RuntimeError(f"cansend {frame} failed ({result.returncode}): {result.stderr}")

    return send


# --------------------------------------------------------------------------- ip link


def _run(cmd: list[str], slowdown: float, check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=10.0 * slowdown
    )
    if check and result.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({result.returncode}): {result.stderr.strip()}")
    return result


class VcanLink:
    """``ip link`` operations on the tier interface (needs root / CAP_NET_ADMIN)."""

    def __init__(self, iface: str, slowdown: float):
        self.iface = iface
        self.slowdown = slowdown

    def exists(self) -> bool:
        return Path(f"/sys/class/net/{self.iface}").exists()

    def is_up(self) -> bool:
        try:
            return bool(int(Path(f"/sys/class/net/{self.iface}/flags").read_text(), 16) & 0x1)
        except (OSError, ValueError):
            return False

    def down(self) -> None:
        _run(["ip", "link", "set", "dev", self.iface, "down"], self.slowdown)

    def up(self) -> None:
        _run(["ip", "link", "set", "dev", self.iface, "up"], self.slowdown)

    def delete(self) -> None:
        _run(["ip", "link", "delete", "dev", self.iface], self.slowdown)

    def create(self, up: bool = True) -> None:
        _run(["modprobe", "vcan"], self.slowdown, check=False)
        _run(["ip", "link", "add", "dev", self.iface, "type", "vcan"], self.slowdown)
        if up:
            self.up()

    def restore(self) -> None:
        """Make sure the interface exists and is up again."""
        if not self.exists():
            self.create()
        elif not self.is_up():
            self.up()


@pytest.fixture
def vcan_link(vcan_iface: str, slowdown: float) -> Iterator[VcanLink]:
    """Set the tier interface down/up, delete and re-create it; restored at teardown."""
    if os.geteuid() != 0:
        pytest.skip("changing links needs root (CAP_NET_ADMIN); scripts/vcan-tier in a VM is root")
    link = VcanLink(vcan_iface, slowdown)
    yield link
    link.restore()
