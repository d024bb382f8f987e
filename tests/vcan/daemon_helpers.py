"""Helpers for the daemon end-to-end tests (test_daemon_e2e.py): the real ``tfdaemon run``
as a subprocess on the tier's vcan, its sd_notify socket, its /metrics, its alarm frames.

Nothing here imports tfdaemon at module level: the tests import it lazily (each import
costs seconds in the VM).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "tfdaemon.yaml"
DBC = REPO / "dbc" / "tfdaemon.dbc"
WHEELS = ("FL", "FR", "RL", "RR")
FAULT_STATES = ("JUMP_FAULT", "SHIFT_FAULT")


def env_float(name: str, default: float) -> float:
    raw = os.environ.get(name, "")
    try:
        return float(raw) if raw.strip() else default
    except ValueError:
        raise ValueError(f"{name} must be a number, got {raw!r}") from None


def python_env(**extra: str) -> dict[str, str]:
    """The environment for ``python -m tfdaemon``: the repo first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    env.pop("NOTIFY_SOCKET", None)
    env.pop("WATCHDOG_USEC", None)
    env.pop("WATCHDOG_PID", None)
    env.update(extra)
    return env


def tfdaemon_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "tfdaemon", *args]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(
    pred: Callable[[], Any], timeout_s: float, interval_s: float = 0.05, what: str = ""
) -> Any:
    """Poll ``pred`` until it returns something truthy; return it, or raise TimeoutError."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"not within {timeout_s:.1f} s: {what or pred}")
        time.sleep(interval_s)


# --------------------------------------------------------------------------- logs


_LOG_LINE = re.compile(r"^\((\d+\.\d+)\)(\s.*)$")


def log_times(path: Path) -> list[float]:
    """Timestamps of every frame of a candump -L log, in file order."""
    out = []
    with open(path) as f:
        for line in f:
            m = _LOG_LINE.match(line.strip())
            if m:
                out.append(float(m.group(1)))
    return out


def stretch_log(src: Path, dst: Path, factor: float) -> int:
    """Write ``src`` (candump -L) to ``dst`` with time stretched by ``factor`` about the
    first frame (``factor`` 2: half the frame rate, the drive takes twice as long). Frames
    and their order are unchanged. Returns the number of frames."""
    if not factor >= 1.0:
        raise ValueError(f"stretch factor must be >= 1, got {factor}")
    n = 0
    t0: float | None = None
    with open(src) as fin, open(dst, "w") as fout:
        for line in fin:
            m = _LOG_LINE.match(line.strip())
            if not m:
                continue
            t = float(m.group(1))
            if t0 is None:
                t0 = t
            fout.write(f"({t0 + (t - t0) * factor:017.6f}){m.group(2)}\n")
            n += 1
    return n


# --------------------------------------------------------------------------- config


def dbc_cycle_times_s(dbc: Path = DBC) -> dict[str, float]:
    """GenMsgCycleTime of every message of a DBC, by name [s] (a regex, no cantools)."""
    text = dbc.read_text()
    names = {int(i): n for i, n in re.findall(r"^BO_ (\d+) (\w+)\s*:", text, re.M)}
    cycles = re.findall(r'^BA_ "GenMsgCycleTime" BO_ (\d+) (\d+)\s*;', text, re.M)
    return {names[int(i)]: int(ms) / 1000.0 for i, ms in cycles if int(i) in names}


def write_config(
    path: Path,
    *,
    iface: str,
    port: int,
    time_scale: float = 1.0,
    latch: bool = True,
    fd: bool = False,
) -> dict[str, Any]:
    """A config derived from config/tfdaemon.yaml for the tier: ``bus.channel`` the vcan,
    ``dbc`` absolute, metrics on 127.0.0.1:``port``, alarms on, ``rules.latch``.

    ``time_scale`` > 1: frames arrive that many times less often than the DBC's
    GenMsgCycleTime (a drive simulated with a longer sensor period, or a log replayed
    slower), so the knobs that judge *arrival* are scaled alike: ``rules.stale_timeout_s``
    and each integrity ``period_s`` (a message times out after ``timeout_periods``
    periods). Everything else (observer, rules, alarms) is the shipped config's.
    """
    import yaml

    cfg = yaml.safe_load(CONFIG.read_text())
    cfg.setdefault("bus", {})
    cfg["bus"]["interface"] = "socketcan"
    cfg["bus"]["channel"] = iface
    cfg["bus"]["fd"] = fd
    cfg["bus"]["receive_own_messages"] = False
    cfg["dbc"] = str(DBC)
    cfg.setdefault("metrics", {}).update(enabled=True, address="127.0.0.1", port=port)
    cfg.setdefault("alarm", {})["enabled"] = True
    cfg.setdefault("rules", {})["latch"] = latch
    cfg.pop("state_dir", None)
    if time_scale != 1.0:
        rules = cfg["rules"]
        rules["stale_timeout_s"] = float(rules.get("stale_timeout_s", 0.1)) * time_scale
        cycles = dbc_cycle_times_s()
        for name, integ in (cfg.get("signals", {}).get("integrity") or {}).items():
            period = integ.get("period_s") or cycles.get(name)
            if period:
                integ["period_s"] = float(period) * time_scale
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return cfg


def write_scenario(name: str, path: Path, sensor_period_s: float | None = None) -> Path:
    """A shipped scenario (tfdaemon/sim/scenarios/NAME.yaml), optionally with every sensor's
    period changed (the drive's physics, fault and excitation unchanged; only sampled
    less often). Returns the file to give ``tfdaemon simulate``."""
    import yaml

    sc = yaml.safe_load((REPO / "tfdaemon" / "sim" / "scenarios" / f"{name}.yaml").read_text())
    if sensor_period_s is not None:
        for sensor in (sc.get("sensor") or {}).values():
            sensor["period_s"] = sensor_period_s
        sc["name"] = f"{name}-{1.0 / sensor_period_s:g}hz"
    path.write_text(yaml.safe_dump(sc, sort_keys=False))
    return path


# --------------------------------------------------------------------------- sd_notify


@dataclass(frozen=True)
class Notification:
    t: float  # time.monotonic() at arrival
    fields: dict[str, str]
    raw: str


class NotifyListener:
    """An AF_UNIX datagram socket standing in for systemd's NOTIFY_SOCKET; a thread
    records every datagram with its arrival time (monotonic)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        if path.exists():
            path.unlink()
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.1)
        self._msgs: list[Notification] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="notify", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            t = time.monotonic()
            text = data.decode(errors="replace")
            fields = {}
            for line in text.split("\n"):
                key, sep, value = line.partition("=")
                if sep:
                    fields[key] = value
            with self._lock:
                self._msgs.append(Notification(t, fields, text))

    def messages(self) -> list[Notification]:
        with self._lock:
            return list(self._msgs)

    def with_key(self, key: str, value: str | None = None) -> list[Notification]:
        return [
            m for m in self.messages()
            if key in m.fields and (value is None or m.fields[key] == value)
        ]

    def wait_for(self, key: str, value: str | None, timeout_s: float) -> Notification:
        found = wait_until(lambda: self.with_key(key, value), timeout_s, 0.02,
                           f"sd_notify {key}={value}")
        return found[0]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()
        try:
            self.path.unlink()
        except OSError:
            pass


# --------------------------------------------------------------------------- metrics


Metrics = dict[tuple[str, tuple[tuple[str, str], ...]], float]


def parse_metrics(text: str) -> Metrics:
    """Prometheus text exposition -> {(sample name, sorted labels): value}."""
    from prometheus_client.parser import text_string_to_metric_families

    out: Metrics = {}
    for fam in text_string_to_metric_families(text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = float(s.value)
    return out


def metric(m: Metrics, name: str, **labels: str) -> float | None:
    return m.get((name, tuple(sorted(labels.items()))))


def metric_sum(m: Metrics, name: str) -> float:
    return sum(v for (n, _), v in m.items() if n == name)


def metric_by_label(m: Metrics, name: str, label: str) -> dict[str, float]:
    return {dict(lb)[label]: v for (n, lb), v in m.items() if n == name and label in dict(lb)}


# --------------------------------------------------------------------------- the daemon


class DaemonProc:
    """``python -m tfdaemon run -c CONFIG --state-dir DIR`` as a subprocess."""

    def __init__(
        self,
        config: Path,
        state_dir: Path,
        port: int,
        log_path: Path,
        *,
        notify: NotifyListener | None = None,
        watchdog_usec: int | None = None,
        name: str = "daemon",
    ) -> None:
        self.config = config
        self.state_dir = state_dir
        self.port = port
        self.log_path = log_path
        self.notify = notify
        self.watchdog_usec = watchdog_usec
        self.name = name
        self.proc: subprocess.Popen[bytes] | None = None
        self.started_at: float | None = None
        self.ready_at: float | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/metrics"

    def start(self) -> DaemonProc:
        extra: dict[str, str] = {}
        if self.notify is not None:
            extra["NOTIFY_SOCKET"] = str(self.notify.path)
        if self.watchdog_usec is not None:
            extra["WATCHDOG_USEC"] = str(self.watchdog_usec)
        cmd = tfdaemon_cmd(
            "run", "-c", str(self.config), "--state-dir", str(self.state_dir),
            "--log-level", "info",
        )
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                cmd, cwd=REPO, env=python_env(**extra), stdin=subprocess.DEVNULL,
                stdout=log, stderr=subprocess.STDOUT,
            )
        self.started_at = time.monotonic()
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log().splitlines()[-n:])

    def scrape_text(self, timeout_s: float = 5.0) -> str | None:
        try:
            with urllib.request.urlopen(self.url, timeout=timeout_s) as r:
                return r.read().decode()
        except (urllib.error.URLError, OSError):
            return None

    def metrics(self, timeout_s: float = 5.0) -> Metrics:
        text = self.scrape_text(timeout_s)
        if text is None:
            raise AssertionError(
                f"{self.name}: no /metrics at {self.url} (alive={self.alive()})\n{self.log_tail()}"
            )
        return parse_metrics(text)

    def wait_ready(self, timeout_s: float) -> None:
        """READY=1 on the notify socket (when there is one) and /metrics answering."""
        deadline = time.monotonic() + timeout_s

        def ready() -> bool:
            if not self.alive():
                raise AssertionError(
                    f"{self.name} exited with {self.proc.returncode if self.proc else None} "
                    f"while starting:\n{self.log_tail()}"
                )
            if self.notify is not None and not self.notify.with_key("READY", "1"):
                return False
            return self.scrape_text(2.0) is not None

        wait_until(ready, max(deadline - time.monotonic(), 0.1), 0.1, f"{self.name} ready")
        self.ready_at = time.monotonic()

    def wait_metric(
        self, pred: Callable[[Metrics], bool], timeout_s: float, what: str, interval_s: float = 0.1
    ) -> Metrics:
        last: list[Metrics] = []

        def check() -> Metrics | None:
            if not self.alive():
                raise AssertionError(f"{self.name} died ({what}):\n{self.log_tail()}")
            m = self.metrics()
            last[:] = [m]
            return m if pred(m) else None

        try:
            return wait_until(check, timeout_s, interval_s, what)  # type: ignore[no-any-return]
        except TimeoutError as err:
            raise AssertionError(f"{self.name}: {err}\n{self.log_tail()}") from None

    def signal(self, sig: int) -> None:
        assert self.proc is not None
        self.proc.send_signal(sig)

    def wait(self, timeout_s: float) -> int:
        assert self.proc is not None
        return self.proc.wait(timeout=timeout_s)

    def stop(self, timeout_s: float = 30.0) -> None:
        """Teardown: SIGTERM, then SIGKILL; safe to call at any time."""
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def copy_design_cache(src_dir: Path, state_dir: Path) -> list[Path]:
    """Copy the gain design cache (``design-*.json``) into a daemon's state directory,
    so the daemon does not import cvxpy and solve the LMI at start-up (about a minute in
    the VM); the daemon uses it exactly as it would on a box's second start."""
    state_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for f in sorted(src_dir.glob("design-*.json")):
        out.append(Path(shutil.copy(f, state_dir / f.name)))
    return out


# --------------------------------------------------------------------------- frames


@dataclass(frozen=True)
class DecodedAlarm:
    t: float  # candump (kernel receive) timestamp
    can_id: int
    message: str
    counter: int
    lost: int
    states: dict[str, str]
    rules: dict[str, str]
    theta_hat: dict[str, float | None]
    fault_any: bool | None
    dbc: dict[str, Any]  # the same frame decoded by cantools with the DBC


@dataclass
class AlarmCapture:
    """Alarm frames of a capture decoded and validated by AlarmDecoder (and cantools)."""

    frames: list[DecodedAlarm] = field(default_factory=list)
    rejections: dict[str, int] = field(default_factory=dict)
    lost: int = 0
    undecoded: int = 0

    def of(self, message: str) -> list[DecodedAlarm]:
        return [f for f in self.frames if f.message == message]

    def wheel_sequence(self, wheel: str, message: str | None = None) -> list[tuple[str, str]]:
        """(state, rule) of ``wheel`` along the capture with repeats collapsed."""
        msg = message or f"TFD_WHEEL_{wheel}"
        seq: list[tuple[str, str]] = []
        for f in self.of(msg):
            item = (f.states[wheel], f.rules[wheel])
            if not seq or seq[-1] != item:
                seq.append(item)
        return seq


def decode_alarms(cfg: Any, frames: Iterable[Any]) -> AlarmCapture:
    """Decode every alarm frame (the alarm IDs of ``cfg``) of candump frames with
    :class:`tfdaemon.canio.alarm.AlarmDecoder` and, independently, cantools."""
    from tfdaemon.canio.alarm import AlarmDecoder

    db = cfg.alarm_db
    decoder = AlarmDecoder(db, cfg.alarm)
    ids = {db.get_message_by_name(cfg.alarm.status_message).frame_id}
    ids |= {db.get_message_by_name(n).frame_id for _w, n in cfg.alarm.wheel_messages}
    cap = AlarmCapture()
    for fr in frames:
        if fr.can_id not in ids or fr.is_extended:
            continue
        a = decoder.decode(fr.can_id, fr.data, is_extended=fr.is_extended)
        if a is None:
            cap.undecoded += 1
            continue
        dbc = {k: (str(v) if not isinstance(v, (int, float)) else v)
               for k, v in db.decode_message(fr.can_id, fr.data, decode_choices=True).items()}
        cap.frames.append(
            DecodedAlarm(
                t=fr.timestamp_s, can_id=fr.can_id, message=a.message, counter=a.counter,
                lost=a.lost, states={w: s.name for w, s in a.states.items()},
                rules={w: r.name for w, r in a.rules.items()}, theta_hat=dict(a.theta_hat),
                fault_any=a.fault_any, dbc=dbc,
            )
        )
    cap.rejections = dict(decoder.rejections)
    cap.lost = decoder.lost
    return cap


class ValidFrames:
    """Well-formed ABS_WHEEL_SPEEDS_F frames (CRC and rolling counter right) at a low
    speed, for traffic the daemon must *use* (below rules.min_speed_m_s no rule judges)."""

    def __init__(self, cfg: Any, message: str = "ABS_WHEEL_SPEEDS_F", km_h: float = 1.0):
        from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

        self._crc = crc8_sae_j1850_data_id
        self.msg = cfg.db.get_message_by_name(message)
        integ = next(i for i in cfg.signals.integrity if i.message == message)
        self.counter_signal = integ.counter
        self.crc_signal = integ.checksum.signal
        crc_sig = self.msg.get_signal_by_name(self.crc_signal)
        self.crc_index = crc_sig.start // 8
        cnt = self.msg.get_signal_by_name(self.counter_signal)
        self.mod = int(cnt.maximum) + 1 if cnt.maximum is not None else 1 << cnt.length
        self.values = {
            s.name: km_h
            for s in self.msg.signals
            if s.name not in (self.counter_signal, self.crc_signal)
        }
        self.counter = 0

    @property
    def frame_id(self) -> int:
        return int(self.msg.frame_id)

    def next(self) -> bytes:
        data = bytearray(
            self.msg.encode({**self.values, self.counter_signal: self.counter, self.crc_signal: 0})
        )
        data[self.crc_index] = self._crc(self.msg.frame_id, bytes(data), self.crc_index)
        self.counter = (self.counter + 1) % self.mod
        return bytes(data)

    def cansend_arg(self) -> str:
        return f"{self.frame_id:03X}#{self.next().hex().upper()}"


# --------------------------------------------------------------------------- statistics


def intervals(times: Sequence[float]) -> list[float]:
    return [b - a for a, b in pairwise(times)]


def quantile(xs: Sequence[float], q: float) -> float:
    if not xs:
        return math.nan
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


def describe(xs: Sequence[float]) -> str:
    if not xs:
        return "none"
    return (
        f"n={len(xs)} min={min(xs):.4f} median={statistics.median(xs):.4f} "
        f"p95={quantile(xs, 0.95):.4f} max={max(xs):.4f}"
    )


# --------------------------------------------------------------------------- prometheus


class PrometheusServer:
    """A real Prometheus (``prometheus`` on PATH) scraping one target every second."""

    def __init__(self, binary: str, workdir: Path, target: str, job: str = "tfdaemon") -> None:
        import yaml

        self.binary = binary
        self.workdir = workdir
        self.port = free_port()
        self.job = job
        workdir.mkdir(parents=True, exist_ok=True)
        self.config = workdir / "prometheus.yml"
        self.config.write_text(yaml.safe_dump({
            "global": {"scrape_interval": "1s", "scrape_timeout": "900ms",
                       "evaluation_interval": "1s"},
            "scrape_configs": [{"job_name": job, "static_configs": [{"targets": [target]}]}],
        }))
        self.log_path = workdir / "prometheus.log"
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> PrometheusServer:
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(
                [self.binary, f"--config.file={self.config}",
                 f"--storage.tsdb.path={self.workdir / 'tsdb'}",
                 f"--web.listen-address=127.0.0.1:{self.port}"],
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            )
        return self

    def ready(self) -> bool:
        try:
            with urllib.request.urlopen(f"{self.base}/-/ready", timeout=2) as r:
                return r.status == 200
        except (urllib.error.URLError, OSError):
            return False

    def wait_ready(self, timeout_s: float) -> None:
        def check() -> bool:
            assert self.proc is not None
            if self.proc.poll() is not None:
                raise AssertionError(f"prometheus exited {self.proc.returncode}:\n{self.log()}")
            return self.ready()

        wait_until(check, timeout_s, 0.2, "prometheus ready")

    def query(self, promql: str) -> list[dict[str, Any]]:
        import json
        import urllib.parse

        url = f"{self.base}/api/v1/query?" + urllib.parse.urlencode({"query": promql})
        with urllib.request.urlopen(url, timeout=10) as r:
            body = json.loads(r.read().decode())
        assert body["status"] == "success", body
        return list(body["data"]["result"])

    def value(self, promql: str) -> float | None:
        """The single instant value of ``promql``, or None when it has no result."""
        res = self.query(promql)
        if not res:
            return None
        assert len(res) == 1, res
        return float(res[0]["value"][1])

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-3000:]
        except FileNotFoundError:
            return ""

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
