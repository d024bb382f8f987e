"""The daemon end to end on a real vcan (issue "Real SocketCAN end to end").

``tfdaemon run`` runs as a real subprocess (``python -m tfdaemon run``, the tier's own
interpreter) on the tier interface with a config derived from config/tfdaemon.yaml
(daemon_helpers.write_config). Traffic comes from can-utils (``canplayer``, ``cansend``,
``cangen``), alarm frames are captured with ``candump -L`` and decoded with the DBC
(cantools) and :class:`tfdaemon.canio.alarm.AlarmDecoder`; metrics are scraped from the
daemon's /metrics and by a real Prometheus; sd_notify goes to a datagram socket the test
owns.

Daemon start-ups are expensive in the VM (imports take tens of seconds), so the module
runs two daemon processes in all, and the tests are phases of their lives:

* daemon A (``rules.latch: true``, ``bus.fd: true``, NOTIFY_SOCKET + WATCHDOG_USEC):
  the paper-jump drive (alarm frames, the offline replay's events, Prometheus), the link
  going down and up, deleted and re-created, bursts of malformed frames; then SIGKILL;
* daemon B on A's state directory (``bus.fd: false``): the latched alarm survives the
  kill; an overload; SIGTERM ends it cleanly.

Each phase runs once, on demand (``E2E.replayed()``, ``.restarted()``, ``.stopped()``), so
any single test can be selected with ``-k`` and still finds the state it needs.

The drive: ``tfdaemon simulate paper-jump``, once per module (Python is ~15x slower in the
VM). There the daemon cannot decode the 400 frames/s of the shipped scenario (4 messages
at 100 Hz): it falls behind, the kernel drops frames and it reports STALE and counter
errors; at 200 frames/s it keeps up only on a quiet machine. So in the VM (slowdown >= 2)
the same scenario is simulated with every sensor at 25 Hz (``FRAME_PERIOD_S``,
``TFD_E2E_FRAME_PERIOD_S``): the same physics and fault, sampled a quarter as often (FL
still goes JUMP_FAULT at 5.32 s; at 100 Hz at 5.30 s), paced in real time by canplayer
(100 frames/s), with the arrival knobs of the config (stale timeout, message periods)
scaled alike. Re-timing the 100 Hz log instead (daemon_helpers.stretch_log,
``TFD_E2E_STRETCH``) is *not* a slower replay of the same drive: the engine integrates
over the frames' timestamps, so every acceleration shrinks by the factor and the drive
becomes another one, in which the first FL brake pulse (1.05-1.7 s) already looks like a
jump fault, offline too. With a stretch the fault-window check is skipped; live and
offline must still agree.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest
from daemon_helpers import (
    CONFIG,
    FAULT_STATES,
    REPO,
    WHEELS,
    AlarmCapture,
    DaemonProc,
    NotifyListener,
    PrometheusServer,
    ValidFrames,
    copy_design_cache,
    decode_alarms,
    describe,
    env_float,
    free_port,
    intervals,
    log_times,
    metric,
    metric_by_label,
    metric_sum,
    python_env,
    quantile,
    stretch_log,
    tfdaemon_cmd,
    wait_until,
    write_config,
    write_scenario,
)

_SLOWDOWN = max(env_float("TFD_VCAN_SLOWDOWN", 1.0), 1.0)

SCENARIO = "paper-jump"
FAULT_AT_S = 5.0  # the scenario's FL jump (tfdaemon/sim/scenarios/paper-jump.yaml)
DBC_PERIOD_S = 0.01  # GenMsgCycleTime of the input messages (dbc/tfdaemon.dbc)
FRAME_PERIOD_S = env_float("TFD_E2E_FRAME_PERIOD_S", 0.01 if _SLOWDOWN < 2.0 else 0.04)
STRETCH = max(env_float("TFD_E2E_STRETCH", 1.0), 1.0)
TIME_SCALE = FRAME_PERIOD_S / DBC_PERIOD_S * STRETCH  # how much rarer frames arrive
ALARM_CYCLE_S = 0.1  # alarm.cycle_s of config/tfdaemon.yaml
WATCHDOG_USEC = int(env_float("TFD_E2E_WATCHDOG_USEC", 2_000_000))
FLOOD_S = 2.0 * WATCHDOG_USEC / 1e6  # the overload lasts two watchdog periods
HEARTBEAT_ID = 0x7F0  # unmapped: a cangen heartbeat during the flood

pytestmark = pytest.mark.timeout(int(max(300.0, 80.0 * _SLOWDOWN)))

MAPPED_IDS = frozenset({0x1A0, 0x1A1, 0x1A2, 0x1A3})  # the config's input messages
ALARM_IDS = frozenset({0x6E0, 0x6E1, 0x6E2, 0x6E3, 0x6E4})  # TFD_STATUS, TFD_WHEEL_*


# --------------------------------------------------------------------------- the module


@dataclass
class ReplayRun:
    canplayer_rc: int
    canplayer_stderr: str
    wall_s: float
    drive: list[Any]  # captured input frames, in order (CandumpFrame)
    capture: AlarmCapture
    before: dict
    after: dict
    t_first: float  # kernel time of the first drive frame
    t_last: float


@dataclass
class RestartRun:
    kill_rc: int
    state_before_kill: dict
    state_after_kill: dict
    capture: AlarmCapture
    ready_s: float


@dataclass
class StopRun:
    rc: int
    t_sigterm: float
    t_exit: float
    state_mtime_before: float
    state_mtime_after: float
    state: dict


@dataclass
class E2E:
    tmp: Path
    iface: str
    slowdown: float
    stretch: float
    time_scale: float
    log: Path
    log_t: list[float]
    cfg_a_path: Path
    cfg: Any  # tfdaemon Config of daemon A (the alarm DBC, the signal mapping)
    offline: list[dict]
    offline_summary: dict
    design_dir: Path
    state_dir: Path
    notify_a: NotifyListener
    daemon_a: DaemonProc
    valid: ValidFrames
    prometheus: PrometheusServer | None = None
    notify_b: NotifyListener | None = None
    daemon_b: DaemonProc | None = None
    replay: ReplayRun | None = None
    restart: RestartRun | None = None
    stop: StopRun | None = None
    flood: dict[str, Any] | None = None
    mtu_restore: int | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    def scaled(self, s: float) -> float:
        return s * self.slowdown

    # -- phases ------------------------------------------------------------------------

    def replayed(self, candump: Callable[..., Any]) -> ReplayRun:
        """Phase 1 (once): the paper-jump drive through canplayer onto A."""
        if self.replay is not None:
            return self.replay
        a = self.daemon_a
        assert a.alive(), f"daemon A is not running:\n{a.log_tail()}"
        before = a.metrics()
        cap = candump(None, name="paper-jump-capture.log").start()
        t0 = time.monotonic()
        res = subprocess.run(
            ["canplayer", "-I", str(self.log), f"{self.iface}=can0"],
            capture_output=True, text=True, stdin=subprocess.DEVNULL,
            timeout=(self.log_t[-1] - self.log_t[0]) * 2 + self.scaled(60),
        )
        wall = time.monotonic() - t0
        used0 = metric(before, "tfdaemon_frames_used_total") or 0.0
        n = len(self.log_t)

        # until the daemon has used every frame, or stops making progress
        last: list[float] = [-1.0, time.monotonic()]

        def done(m: dict) -> bool:
            used = (metric(m, "tfdaemon_frames_used_total") or 0.0) - used0
            if used >= n:
                return True
            if used != last[0]:
                last[:] = [used, time.monotonic()]
            return time.monotonic() - last[1] > self.scaled(1.0)

        after = a.wait_metric(done, self.scaled(30), "frames of the drive used", 0.5)
        time.sleep(self.scaled(0.1) + ALARM_CYCLE_S * 3)  # the last cyclic alarm frames
        cap.stop()
        # Prometheus only now: in the VM its Go runtime takes CPU the daemon needs
        if self.prometheus is not None and self.prometheus.proc is None:
            self.prometheus.start()
        frames = cap.frames()
        drive = [f for f in frames if f.can_id in MAPPED_IDS and not f.is_extended]
        self.replay = ReplayRun(
            canplayer_rc=res.returncode, canplayer_stderr=res.stderr, wall_s=wall,
            drive=drive, capture=decode_alarms(self.cfg, frames), before=before, after=after,
            t_first=drive[0].timestamp_s if drive else math.nan,
            t_last=drive[-1].timestamp_s if drive else math.nan,
        )
        return self.replay

    def restarted(self, candump: Callable[..., Any]) -> RestartRun:
        """Phase 2 (once): SIGKILL A after the latched fault, start B on its state dir."""
        if self.restart is not None:
            return self.restart
        self.replayed(candump)
        a = self.daemon_a
        state_path = self.state_dir / "state.json"
        state_before = json.loads(state_path.read_text())
        a.signal(signal.SIGKILL)
        kill_rc = a.wait(self.scaled(10))
        state_after = json.loads(state_path.read_text())

        port = free_port()
        cfg_b = self.tmp / "tfdaemon-b.yaml"
        write_config(cfg_b, iface=self.iface, port=port, time_scale=self.time_scale,
                     latch=True, fd=False)
        self.notify_b = NotifyListener(self.tmp / "notify-b.sock")
        cap = candump(None, name="restart-capture.log").start()
        b = DaemonProc(cfg_b, self.state_dir, port, self.tmp / "daemon-b.log",
                       notify=self.notify_b, watchdog_usec=WATCHDOG_USEC, name="daemon B")
        self.daemon_b = b.start()
        b.wait_ready(self.scaled(20))
        assert b.started_at is not None and b.ready_at is not None
        # the first alarm frames B sends (it sends them once the bus is open)
        cap.wait_for(10, timeout_s=5.0)
        time.sleep(ALARM_CYCLE_S * 3)
        cap.stop()
        self.restart = RestartRun(
            kill_rc=kill_rc, state_before_kill=state_before, state_after_kill=state_after,
            capture=decode_alarms(self.cfg, cap.frames()), ready_s=b.ready_at - b.started_at,
        )
        return self.restart

    def flooded(self, candump: Callable[..., Any]) -> dict[str, Any]:
        """Phase 2b (once): flood B with well-formed frames (CRC and counter right, low
        speed: no rule judges) as fast as canplayer sends, for FLOOD_S seconds."""
        if self.flood is not None:
            return self.flood
        self.restarted(candump)
        b = self.daemon_b
        assert b is not None and b.alive(), "daemon B is not running"
        gen = ValidFrames(self.cfg)
        log = self.tmp / "flood.log"
        log.write_text("".join(
            f"({i * 0.001:.6f}) can0 {gen.frame_id:03X}#{gen.next().hex().upper()}\n"
            for i in range(gen.mod)  # one counter cycle: the loop continues it seamlessly
        ))
        m0 = b.metrics()
        # the alarm frames, and a heartbeat on an unmapped ID from another process (cangen,
        # every 20 ms): a gap in both is the machine stalling, a gap only in the alarm
        # frames is the daemon
        cap = candump(f"{self.iface},6E0:7F8,{HEARTBEAT_ID:03X}:7FF",
                      name="flood-alarms.log").start()
        heartbeat = subprocess.Popen(
            ["cangen", self.iface, "-I", f"{HEARTBEAT_ID:03X}", "-L", "1", "-D", "i",
             "-g", "20"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        t0 = time.monotonic()
        proc = subprocess.Popen(
            ["canplayer", "-t", "-g", "0", "-l", "i", "-I", str(log), f"{self.iface}=can0"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )
        time.sleep(FLOOD_S)
        proc.terminate()
        err = proc.communicate(timeout=self.scaled(10))[1].decode(errors="replace")
        t1 = time.monotonic()
        last = [-1.0, time.monotonic()]

        def drained(m: dict) -> bool:
            used = metric(m, "tfdaemon_frames_used_total") or 0.0
            if used != last[0]:
                last[:] = [used, time.monotonic()]
            return time.monotonic() - last[1] > max(1.0, self.scaled(0.2))

        m1 = b.wait_metric(drained, self.scaled(60), "the flood's backlog decoded", 0.2)
        t2 = last[1]
        time.sleep(ALARM_CYCLE_S * 3)
        heartbeat.terminate()
        heartbeat.wait(timeout=self.scaled(10))
        cap.stop()
        frames = cap.frames()
        # the kernel (candump) time of the flood and its backlog
        mono_to_wall = time.time() - time.monotonic()
        self.flood = {
            "t0": t0, "t1": t1, "t2": t2, "m0": m0, "m1": m1, "canplayer_stderr": err,
            "capture": decode_alarms(self.cfg, frames),
            "heartbeat": [f.timestamp_s for f in frames if f.can_id == HEARTBEAT_ID],
            "wall": (t0 + mono_to_wall, t2 + mono_to_wall),
        }
        return self.flood

    def stopped(self, candump: Callable[..., Any]) -> StopRun:
        """Phase 3 (once): SIGTERM B."""
        if self.stop is not None:
            return self.stop
        self.restarted(candump)
        b = self.daemon_b
        assert b is not None and b.alive(), "daemon B is not running"
        state_path = self.state_dir / "state.json"
        mtime_before = state_path.stat().st_mtime
        t_sig = time.monotonic()
        b.signal(signal.SIGTERM)
        rc = b.wait(self.scaled(10))
        t_exit = time.monotonic()
        self.stop = StopRun(
            rc=rc, t_sigterm=t_sig, t_exit=t_exit, state_mtime_before=mtime_before,
            state_mtime_after=state_path.stat().st_mtime,
            state=json.loads(state_path.read_text()),
        )
        return self.stop


def _parse_replay_json(stdout: str) -> tuple[list[dict], dict]:
    events, summary = [], {}
    for line in stdout.splitlines():
        rec = json.loads(line)
        if "summary" in rec:
            summary = rec["summary"]
        else:
            events.append(rec)
    return events, summary


@pytest.fixture(scope="module")
def e2e(tmp_path_factory: pytest.TempPathFactory, vcan_iface: str, slowdown: float):
    """Drive, config, offline replay, a running daemon A and a Prometheus scraping it."""
    from tfdaemon.config import load_config

    tmp = tmp_path_factory.mktemp("e2e")
    scaled = lambda s: s * slowdown  # noqa: E731
    port = free_port()
    cfg_a_path = tmp / "tfdaemon-a.yaml"
    write_config(cfg_a_path, iface=vcan_iface, port=port, time_scale=TIME_SCALE, latch=True,
                 fd=True)
    design_dir = tmp / "design"
    design_dir.mkdir()
    raw = tmp / f"{SCENARIO}.log"
    scenario = (
        SCENARIO if FRAME_PERIOD_S == DBC_PERIOD_S
        else str(write_scenario(SCENARIO, tmp / f"{SCENARIO}.yaml", FRAME_PERIOD_S))
    )

    # once per module, in parallel: the drive and the gain design (cvxpy) for the cache
    sim = subprocess.Popen(
        tfdaemon_cmd("simulate", scenario, "-c", str(CONFIG), "-o", str(raw)),
        cwd=REPO, env=python_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    design = subprocess.Popen(
        [tfdaemon_cmd()[0], "-c",
         "import sys; from pathlib import Path; from tfdaemon.config import load_config; "
         "from tfdaemon.app import resolve_gains; "
         "print(resolve_gains(load_config(sys.argv[1]), Path(sys.argv[2])).source)",
         str(cfg_a_path), str(design_dir)],
        cwd=REPO, env=python_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    cfg = load_config(cfg_a_path)  # meanwhile: the test process's own imports
    valid = ValidFrames(cfg)
    sim_out = sim.communicate(timeout=scaled(60))[0].decode(errors="replace")
    assert sim.returncode == 0, f"tfdaemon simulate failed:\n{sim_out}"
    design_out = design.communicate(timeout=scaled(60))[0].decode(errors="replace")
    assert design.returncode == 0 and list(design_dir.glob("design-*.json")), design_out

    log = raw
    if STRETCH != 1.0:
        log = tmp / f"{SCENARIO}-x{STRETCH:g}.log"
        stretch_log(raw, log, STRETCH)
    log_t = log_times(log)

    state_dir = tmp / "state"
    copy_design_cache(design_dir, state_dir)
    notify_a = NotifyListener(tmp / "notify-a.sock")
    a = DaemonProc(cfg_a_path, state_dir, port, tmp / "daemon-a.log", notify=notify_a,
                   watchdog_usec=WATCHDOG_USEC, name="daemon A")
    # the offline replay of the same log with the same config, while A imports
    offline = subprocess.Popen(
        tfdaemon_cmd("replay", str(log), "--json", "--channel", "all", "-c", str(cfg_a_path)),
        cwd=REPO, env=python_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    a.start()
    prom_bin = shutil.which("prometheus")
    prom = PrometheusServer(prom_bin, tmp / "prometheus", f"127.0.0.1:{port}") if prom_bin else None
    ctx = E2E(
        tmp=tmp, iface=vcan_iface, slowdown=slowdown, stretch=STRETCH, time_scale=TIME_SCALE,
        log=log, log_t=log_t, cfg_a_path=cfg_a_path, cfg=cfg, offline=[],
        offline_summary={}, design_dir=design_dir, state_dir=state_dir, notify_a=notify_a,
        daemon_a=a, valid=valid, prometheus=prom,
    )
    try:
        out, err = offline.communicate(timeout=scaled(60))
        assert offline.returncode == 0, f"tfdaemon replay failed:\n{err.decode()[-3000:]}"
        ctx.offline, ctx.offline_summary = _parse_replay_json(out.decode())
        a.wait_ready(scaled(20))
        yield ctx
    finally:
        for d in (ctx.daemon_b, ctx.daemon_a):
            if d is not None:
                d.stop(timeout_s=scaled(5))
        if prom is not None:
            prom.stop()
        for n in (ctx.notify_b, ctx.notify_a):
            if n is not None:
                n.close()
        if ctx.mtu_restore is not None and os.geteuid() == 0:
            _set_mtu(vcan_iface, ctx.mtu_restore, slowdown)


# --------------------------------------------------------------------------- helpers


def _ip(*args: str, slowdown: float) -> None:
    res = subprocess.run(["ip", *args], capture_output=True, text=True,
                         stdin=subprocess.DEVNULL, timeout=10 * slowdown)
    if res.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)} failed: {res.stderr.strip()}")


def _mtu(iface: str) -> int:
    return int(Path(f"/sys/class/net/{iface}/mtu").read_text())


def _set_mtu(iface: str, mtu: int, slowdown: float) -> None:
    """vcan refuses an MTU change while up: down, mtu, up."""
    if _mtu(iface) == mtu:
        return
    _ip("link", "set", "dev", iface, "down", slowdown=slowdown)
    try:
        _ip("link", "set", "dev", iface, "mtu", str(mtu), slowdown=slowdown)
    finally:
        _ip("link", "set", "dev", iface, "up", slowdown=slowdown)


def _cangen(iface: str, *args: str, slowdown: float) -> None:
    res = subprocess.run(["cangen", iface, *args], capture_output=True, text=True,
                         stdin=subprocess.DEVNULL, timeout=60 * slowdown)
    assert res.returncode == 0, f"cangen {' '.join(args)}: {res.stderr}"


def _states(m: dict) -> dict[str, str]:
    """tfdaemon_wheel_state (Enum): the state each wheel is in."""
    out = {}
    for (name, labels), v in m.items():
        lb = dict(labels)
        if name == "tfdaemon_wheel_state" and v == 1.0:
            out[lb["wheel"]] = lb["tfdaemon_wheel_state"]
    return out


def _alarms(m: dict) -> dict[tuple[str, str], float]:
    return {
        (dict(lb)["wheel"], dict(lb)["rule"]): v
        for (name, lb), v in m.items()
        if name == "tfdaemon_alarms_total"
    }


def _offline_sequence(events: list[dict], wheel: str) -> list[tuple[str, str]]:
    """The offline state sequence of a wheel, from INIT, rules only on fault states."""
    seq = [("INIT", "-")]
    for ev in events:
        if ev["wheel"] == wheel:
            state = ev["state"]
            seq.append((state, ev.get("rule", "none").upper() if state in FAULT_STATES else "-"))
    return seq


def _live_frames(cap: AlarmCapture, wheel: str, t_drive_end: float) -> list[Any]:
    """The detail frames of a wheel, without the STALE the end of the drive brings (the
    wheels go STALE once frames stop: a replay never sees that)."""
    frames = cap.of(f"TFD_WHEEL_{wheel}")
    while frames and frames[-1].states[wheel] == "STALE" and frames[-1].t > t_drive_end:
        frames = frames[:-1]
    return frames


def _live_sequence(cap: AlarmCapture, wheel: str, t_drive_end: float) -> list[tuple[str, str]]:
    """The live state sequence of a wheel from its detail frames."""
    seq: list[tuple[str, str]] = []
    for f in _live_frames(cap, wheel, t_drive_end):
        state = f.states[wheel]
        item = (state, f.rules[wheel] if state in FAULT_STATES else "-")
        if not seq or seq[-1] != item:
            seq.append(item)
    return seq


def _first_fault(cap: AlarmCapture, wheel: str) -> Any:
    for f in cap.frames:
        if wheel in f.states and f.states[wheel] in FAULT_STATES:
            return f
    return None


def _wait_resumed(e2e: E2E, d: DaemonProc, cansend: Callable[..., None], t_up: float,
                  what: str) -> float:
    """Send well-formed frames until frames_used grows; seconds from ``t_up``."""
    used0 = metric(d.metrics(), "tfdaemon_frames_used_total") or 0.0
    deadline = t_up + e2e.scaled(2.0)
    while True:
        cansend(e2e.valid.cansend_arg())
        m = d.metrics()
        if (metric(m, "tfdaemon_frames_used_total") or 0.0) > used0:
            return time.monotonic() - t_up
        assert d.alive(), f"{d.name} died {what}:\n{d.log_tail()}"
        if time.monotonic() > deadline:
            raise AssertionError(
                f"{d.name}: no frame decoded within {e2e.scaled(2.0):.1f} s of {what} "
                f"(bus_up={metric(m, 'tfdaemon_bus_up')}):\n{d.log_tail()}"
            )
        time.sleep(0.05)


# --------------------------------------------------------------------------- 1. alarm frames


def test_paper_jump_alarm_frames_on_the_bus(e2e: E2E, candump):
    """The drive through canplayer: FL goes JUMP_FAULT (rule JUMP) after the fault and
    within a window; no other wheel ever faults; every alarm frame has a valid CRC and a
    counter one step on (mod 16); the cyclic rate is 100 ms."""
    run = e2e.replayed(candump)
    cap = run.capture
    k = e2e.stretch
    assert run.canplayer_rc == 0, run.canplayer_stderr
    assert len(run.drive) == len(e2e.log_t), "candump did not see every frame of the drive"

    # CRC and counters (AlarmDecoder validates both; cantools decodes the same values)
    assert cap.frames, "no alarm frames captured"
    assert cap.undecoded == 0 and not any(cap.rejections.values()), cap.rejections
    assert cap.lost == 0, f"{cap.lost} alarm frames missing (counter gaps)"
    for name in ("TFD_STATUS", *(f"TFD_WHEEL_{w}" for w in WHEELS)):
        fr = cap.of(name)
        assert len(fr) >= 10, name
        assert all((b.counter - a.counter) % 16 == 1 for a, b in pairwise(fr)), name
    for f in cap.frames:
        if f.message == "TFD_STATUS":
            assert {w: f.dbc[f"STATE_{w}"] for w in WHEELS} == f.states
            assert f.dbc["FAULT_ANY"] == int(any(s in FAULT_STATES for s in f.states.values()))
        else:
            (w,) = f.states
            assert (f.dbc["STATE"], f.dbc["RULE"]) == (f.states[w], f.rules[w])

    # FL: JUMP_FAULT with rule JUMP, at the frame the offline replay raised it on ...
    k = e2e.stretch
    period = FRAME_PERIOD_S * k  # between two frames of one message
    jump = [e for e in e2e.offline if e["wheel"] == "FL" and e["state"] == "JUMP_FAULT"]
    assert jump and jump[0].get("rule") == "jump", f"offline: no FL JUMP_FAULT: {e2e.offline}"
    live = next((f for f in cap.frames if f.states.get("FL") == "JUMP_FAULT"), None)
    assert live is not None, f"FL never JUMP_FAULT; FL sequence {cap.wheel_sequence('FL')}"
    assert live.rules["FL"] == "JUMP", live
    t_trig = run.drive[bisect.bisect_left(e2e.log_t, jump[0]["t"] - 1e-6)].timestamp_s
    e2e.notes["offline_frame_to_live_alarm_s"] = round(live.t - t_trig, 4)
    assert -3 * period <= live.t - t_trig <= 3 * period + e2e.scaled(0.1), (
        f"live alarm {live.t - t_trig:+.3f} s from the frame the offline replay raised it on"
    )
    # ... after the fault, within a window (the paper: about 0.3 s). A stretched log is
    # another drive (see the module docstring): there the window is not the scenario's.
    i_fault = bisect.bisect_left(e2e.log_t, e2e.log_t[0] + FAULT_AT_S * k)
    t_fault = run.drive[i_fault].timestamp_s
    first = _first_fault(cap, "FL")
    e2e.notes["fault_to_first_FL_fault_s"] = round(first.t - t_fault, 4)
    e2e.notes["fault_to_FL_JUMP_FAULT_s"] = round(live.t - t_fault, 4)
    if k == 1.0:
        window = 1.0 + e2e.scaled(0.1)  # 1 s of drive, and the daemon's latency
        assert 0.0 < first.t - t_fault, f"FL {first.states['FL']} before the fault"
        assert live.t - t_fault <= window, (
            f"FL JUMP_FAULT {live.t - t_fault:.3f} s after the fault (window {window:.2f} s)"
        )

    # no other wheel ever faults, in the status frame or in its own
    for f in cap.frames:
        for w, s in f.states.items():
            if w != "FL":
                assert s not in FAULT_STATES, f"{w} {s} in {f.message} at {f.t}"

    # cyclic rate: TFD_STATUS every cycle_s; frames sent on a change restart the cycle, so
    # the interval that ends in a changed frame is not a cyclic one
    status = [f for f in cap.of("TFD_STATUS") if run.t_first <= f.t <= run.t_last]
    cyclic = [
        b.t - a.t
        for a, b in pairwise(status)
        if (b.states, b.rules) == (a.states, a.rules)
    ]
    e2e.notes["status_cycle"] = describe(cyclic)
    assert len(cyclic) >= 0.5 * (run.t_last - run.t_first) / ALARM_CYCLE_S, describe(cyclic)
    assert min(cyclic) >= ALARM_CYCLE_S - 0.002 * e2e.slowdown, describe(cyclic)
    assert statistics.median(cyclic) <= ALARM_CYCLE_S + 0.005 * e2e.slowdown, describe(cyclic)
    assert quantile(cyclic, 0.95) <= ALARM_CYCLE_S + 0.02 * e2e.slowdown, describe(cyclic)
    # the count holds too: no long silences add up
    sent = len(status)
    expected = (run.t_last - run.t_first) / ALARM_CYCLE_S
    assert sent >= expected / (1.0 + 0.05 * e2e.slowdown), (sent, expected, describe(cyclic))


def test_live_events_match_the_offline_replay(e2e: E2E, candump):
    """Same frames, same config: the live daemon's per-wheel state/rule sequence (from its
    alarm frames) is the offline replay's; it used every frame, as the replay did."""
    run = e2e.replayed(candump)
    m0, m1 = run.before, run.after

    def delta(name: str, **labels: str) -> float:
        return (metric(m1, name, **labels) or 0.0) - (metric(m0, name, **labels) or 0.0)

    summ = e2e.offline_summary
    n = len(e2e.log_t)
    # it kept up: every frame received and used, nothing dropped or rejected
    assert delta("tfdaemon_frames_received_total") == n
    assert delta("tfdaemon_frames_dropped_total") == 0
    r0 = metric_by_label(m0, "tfdaemon_frames_rejected_total", "reason")
    r1 = metric_by_label(m1, "tfdaemon_frames_rejected_total", "reason")
    rejected = {k: v - r0.get(k, 0.0) for k, v in r1.items() if v - r0.get(k, 0.0)}
    # the four input messages may time out once each after the last frame of the drive
    assert rejected.pop("timeout", 0) <= 4
    assert rejected == {}, f"rejected during the drive: {rejected}"
    assert delta("tfdaemon_frames_used_total") == summ["frames_used"] == n
    # the kernel's own counters of vcan0 (sysfs, read at each scrape): it saw at least
    # the drive's frames (the daemon's alarm frames come on top) and dropped none
    iface = {"interface": e2e.iface}
    assert delta("tfdaemon_can_rx_packets_total", **iface) >= n
    assert metric(m1, "tfdaemon_can_rx_dropped_total", **iface) is not None
    assert delta("tfdaemon_can_rx_dropped_total", **iface) == 0
    for w in WHEELS:
        assert delta("tfdaemon_wheel_samples_total", wheel=w) == summ["wheel_samples"][w], w

    # the per-wheel sequences (the end of the drive cut off: afterwards the live wheels
    # go STALE, which a replay never sees). The leading INIT is compared only when the
    # capture saw it: the first alarm frames can leave before candump is reading (a
    # start-up race of the test, seen once in a loaded VM), not a daemon behaviour.
    for w in WHEELS:
        live = _live_sequence(run.capture, w, run.t_last)
        offline = _offline_sequence(e2e.offline, w)
        if live and live[0][0] != "INIT" and offline and offline[0][0] == "INIT":
            offline = offline[1:]
        assert live == offline, w

    # the alarms counted are the fault states entered, as the frames show them. (Not the
    # replay summary's counts nor its final theta_hat: after the jump FL slides under ABS
    # and its theta_hat wanders chaotically; live time steps are the kernel's, and even
    # the VM's and the host's floating point disagree there, offline.)
    entered: dict[tuple[str, str], float] = {}
    for w in WHEELS:
        for state, rule in _live_sequence(run.capture, w, run.t_last):
            if state in FAULT_STATES:
                entered[(w, rule.lower())] = entered.get((w, rule.lower()), 0.0) + 1.0
    # Every fault state entered is counted; the counter may hold more (a rule raised
    # under a fault already shown, e.g. SHIFT during JUMP_FAULT, counts too: see
    # test_alarm_metric_counts_every_alarm_the_engine_raised), but only on those wheels.
    counted = {wr: v for wr, v in _alarms(m1).items() if v}
    assert all(counted.get(wr, 0.0) >= n for wr, n in entered.items()), (counted, entered)
    assert {w for w, _r in counted} == {w for w, _r in entered}, (counted, entered)
    for w in WHEELS:
        last = _live_frames(run.capture, w, run.t_last)[-1]
        assert last.states[w] == summ["final_states"][w], w
        if w != "FL":
            # The healthy wheels never slip, so eq. (12) never moves their theta_hat; the
            # rolling-grip bound does (paper-jump brakes them at |mu| about 0.37 from 3 s, and
            # theta_hat starts at 2.5: 0.36 of grip). Its bristle friction comes from
            # omega_dot over the sample interval, the kernel's receive times live and the
            # log's offline, so the bounded values differ by that timing jitter: 0.13 %
            # measured in the emulated VM, 0.1 % offline with 2 ms of gaussian jitter on
            # the log's times, and 1.03 % (FR, 1.941 against 1.961) in a loaded VM at a
            # slowdown of 15. 3 % is far below what a wrong bound does: without it
            # theta_hat stays at theta_init, 2.5, 27 % away.
            assert last.theta_hat[w] == pytest.approx(summ["final_theta_hat"][w], rel=0.03)


# --------------------------------------------------------------------------- 3. faults


def test_alarm_metric_counts_every_alarm_the_engine_raised(e2e: E2E, candump):
    """tfdaemon_alarms_total ("Alarms raised, by wheel and rule") counts every rule the
    daemon's engine raised, also one raised under a fault already shown (a SHIFT while
    JUMP_FAULT is displayed makes no state change), and each raise is in state.json at
    once. The reference is the daemon's own state file, not the offline replay: after
    the jump FL slides under ABS, and the live and offline runs (kernel timestamps vs
    log timestamps) may raise a different number of rules there."""
    import json

    run = e2e.replayed(candump)
    live = {wr: v for wr, v in _alarms(run.after).items() if v}
    state = json.loads((e2e.daemon_a.state_dir / "state.json").read_text())
    written = {
        (w, rule): float(state["wheels"][w][f"alarms_{rule}"])
        for w in WHEELS
        for rule in ("jump", "shift")
        if state["wheels"][w][f"alarms_{rule}"]
    }
    assert ("FL", "jump") in live
    assert live == written, f"metric {live}, state.json {written}"


def test_prometheus_scrapes_the_daemon(e2e: E2E, candump):
    """A real Prometheus scraping daemon A every second (127.0.0.1) has the drive's
    outcome: FL's theta_hat as the daemon and its alarm frames have it, one FL jump
    alarm, FL in JUMP_FAULT and no other wheel ever in a fault state."""
    prom = e2e.prometheus
    if prom is None:
        msg = "prometheus not on PATH (Debian: apt-get install prometheus)"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(msg)
        pytest.skip(msg)
    run = e2e.replayed(candump)  # starts Prometheus after the drive
    prom.wait_ready(e2e.scaled(20))
    a = e2e.daemon_a
    m = a.metrics()
    theta = metric(m, "tfdaemon_theta_hat", wheel="FL")
    used = metric(m, "tfdaemon_frames_used_total")
    last = _live_frames(run.capture, "FL", run.t_last)[-1]
    assert theta == pytest.approx(last.theta_hat["FL"], abs=0.0006)  # 0.001 raw steps
    assert metric(m, "tfdaemon_alarms_total", wheel="FL", rule="jump") == 1.0
    job = prom.job

    def scraped() -> tuple[float | None, float | None] | None:
        if prom.value(f'up{{job="{job}"}}') != 1.0:
            return None
        if prom.value(f'tfdaemon_frames_used_total{{job="{job}"}}') != used:
            return None  # no scrape since the drive yet
        return (prom.value(f'tfdaemon_theta_hat{{job="{job}",wheel="FL"}}'),
                prom.value(f'tfdaemon_alarms_total{{job="{job}",wheel="FL",rule="jump"}}'))

    th, al = wait_until(scraped, e2e.scaled(5.0), 0.5, "a scrape after the drive")
    assert th == pytest.approx(theta, rel=1e-12)
    assert al == 1.0
    sel = f'job="{job}",tfdaemon_wheel_state=~"JUMP_FAULT|SHIFT_FAULT"'
    assert prom.value(f'max(max_over_time(tfdaemon_wheel_state{{{sel},wheel="FL"}}[1h]))') == 1
    assert prom.value(
        f'max(max_over_time(tfdaemon_wheel_state{{{sel},wheel=~"FR|RL|RR"}}[1h]))') == 0
    assert prom.value(f'tfdaemon_wheel_state_code{{job="{job}",wheel="FL"}}') == 4  # JUMP_FAULT


def test_link_down_and_up(e2e: E2E, vcan_link, cansend):
    """ip link set down/up: the daemon stays, reports the bus down (metric, STATUS=),
    reopens, and decodes again within 2 s (scaled) of up."""
    a = e2e.daemon_a
    m0 = a.metrics()
    assert metric(m0, "tfdaemon_bus_up") == 1.0
    n_status = len(e2e.notify_a.with_key("STATUS"))
    vcan_link.down()
    a.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 0.0, e2e.scaled(2.0), "bus_up 0")
    wait_until(
        lambda: any("bus DOWN" in n.fields["STATUS"]
                    for n in e2e.notify_a.with_key("STATUS")[n_status:]),
        e2e.scaled(2.0), what="STATUS= bus DOWN",
    )
    time.sleep(e2e.scaled(0.1))
    assert a.alive()
    vcan_link.up()
    t_up = time.monotonic()
    m = a.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 1.0, e2e.scaled(2.0), "bus_up 1")
    resumed = _wait_resumed(e2e, a, cansend, t_up, "link up")
    e2e.notes["resume_after_up_s"] = resumed
    m = a.metrics()
    assert metric(m, "tfdaemon_bus_reconnects_total") >= metric(
        m0, "tfdaemon_bus_reconnects_total") + 1
    assert any("bus up" in n.fields["STATUS"] for n in e2e.notify_a.with_key("STATUS")[n_status:])
    assert a.alive()


def test_link_deleted_and_recreated(e2e: E2E, vcan_link, cansend):
    """ip link delete / add: the old socket is dead (ENODEV); the daemon reopens a new one
    once the interface is back and decodes again within 2 s (scaled)."""
    a = e2e.daemon_a
    m0 = a.metrics()
    vcan_link.delete()
    a.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 0.0, e2e.scaled(2.0), "bus_up 0")
    time.sleep(e2e.scaled(0.2))  # a few reopen attempts on a missing interface
    assert a.alive()
    vcan_link.create()
    t_up = time.monotonic()
    a.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 1.0, e2e.scaled(2.0), "bus_up 1")
    e2e.notes["resume_after_create_s"] = _wait_resumed(e2e, a, cansend, t_up, "re-create")
    m = a.metrics()
    assert metric(m, "tfdaemon_bus_reconnects_total") >= metric(
        m0, "tfdaemon_bus_reconnects_total") + 1
    assert a.alive()


def test_malformed_frames_are_counted_never_alarmed(e2e: E2E, vcan_link, cansend, candump):
    """Wrong DLC, remote, CAN FD (A opens the bus in FD mode), bad CRC, repeated counter on
    mapped IDs: each rejected and counted by reason; random IDs never reach the daemon
    (kernel filters); no crash, no alarm."""
    a = e2e.daemon_a
    iface = e2e.iface
    if e2e.mtu_restore is None:
        e2e.mtu_restore = _mtu(iface)
    _set_mtu(iface, 72, e2e.slowdown)  # CAN FD frames need the FD MTU
    a.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 1.0, e2e.scaled(2.0), "bus_up 1")
    _wait_resumed(e2e, a, cansend, time.monotonic(), "the MTU change")
    m0 = a.metrics()

    def delta(m: dict, name: str, **labels: str) -> float:
        return (metric(m, name, **labels) or 0.0) - (metric(m0, name, **labels) or 0.0)

    # deterministic bursts on mapped IDs
    g = "1"
    _cangen(iface, "-I", "1A0", "-L", "2", "-D", "r", "-n", "20", "-g", g, slowdown=e2e.slowdown)
    _cangen(iface, "-I", "1A2", "-L", "5", "-D", "r", "-n", "20", "-g", g, slowdown=e2e.slowdown)
    cansend("1A0#0102")
    cansend("1A3#")
    _cangen(iface, "-I", "1A1", "-R", "-n", "10", "-g", g, slowdown=e2e.slowdown)
    cansend("1A0#R")
    _cangen(iface, "-f", "-I", "1A3", "-L", "8", "-n", "10", "-g", g, slowdown=e2e.slowdown)
    _cangen(iface, "-f", "-b", "-I", "1A0", "-L", "64", "-n", "10", "-g", g,
            slowdown=e2e.slowdown)
    cansend("1A1##1" + "00" * 16)
    # integrity: one canplayer burst (ms apart, so no timeout lies between): a valid frame,
    # its repeat (counter), the next with a wrong CRC (checksum), the next two valid
    v = e2e.valid
    c0 = v.next()
    c1 = v.next()
    bad = bytearray(c1)
    bad[v.crc_index] ^= 0xFF
    c2 = v.next()
    burst = [c0, c0, bytes(bad), c1, c2]
    blog = e2e.tmp / "integrity-burst.log"
    blog.write_text("".join(f"({100.0 + i * 0.001:.6f}) can0 {v.frame_id:03X}#{d.hex().upper()}\n"
                            for i, d in enumerate(burst)))
    res = subprocess.run(["canplayer", "-I", str(blog), f"{iface}=can0"], capture_output=True,
                         text=True, stdin=subprocess.DEVNULL, timeout=e2e.scaled(10))
    assert res.returncode == 0, res.stderr
    want = {"bad_dlc": 42, "remote_frame": 11, "fd_mismatch": 21, "counter": 1, "checksum": 1}
    n_sent = sum(want.values()) + 3

    m = a.wait_metric(lambda m: delta(m, "tfdaemon_frames_received_total") >= n_sent
                      and delta(m, "tfdaemon_frames_used_total") >= 3,
                      e2e.scaled(3.0), "the bursts received")
    time.sleep(e2e.scaled(0.2))
    m = a.metrics()
    assert delta(m, "tfdaemon_frames_received_total") == n_sent
    got = {r: delta(m, "tfdaemon_frames_rejected_total", reason=r) for r in want}
    assert got == want
    assert delta(m, "tfdaemon_frames_used_total") == 3

    # random IDs, extended IDs, a mix of everything: only mapped IDs pass the kernel filter
    m1 = m
    sentinel = (0x1FFFFFF0, bytes.fromhex("5E17E1"))
    with candump(None, name="random-bursts.log") as cap:
        _cangen(iface, "-I", "r", "-L", "r", "-D", "r", "-n", "300", "-g", "2",
                slowdown=e2e.slowdown)
        _cangen(iface, "-e", "-I", "r", "-n", "100", "-g", "2", slowdown=e2e.slowdown)
        _cangen(iface, "-m", "-I", "r", "-n", "100", "-g", "2", slowdown=e2e.slowdown)
        cansend(f"{sentinel[0]:08X}#{sentinel[1].hex()}")

        def upto_sentinel() -> list[Any] | None:
            fr = cap.frames()
            for i, f in enumerate(fr):
                if (f.can_id, f.is_extended, f.data) == (sentinel[0], True, sentinel[1]):
                    return fr[:i]
            return None

        frames = wait_until(upto_sentinel, e2e.scaled(5.0), what="candump saw the sentinel")
    assert len(frames) >= 500, f"candump saw {len(frames)} frames, 500 were generated"
    hits = sum(1 for f in frames if f.can_id in MAPPED_IDS and not f.is_extended)
    m2 = a.wait_metric(
        lambda m: (metric(m, "tfdaemon_frames_received_total") or 0)
        - (metric(m1, "tfdaemon_frames_received_total") or 0) >= hits,
        e2e.scaled(3.0), "random hits on mapped IDs received",
    )
    time.sleep(e2e.scaled(0.1))
    m2 = a.metrics()
    assert (metric(m2, "tfdaemon_frames_received_total") or 0) - (
        metric(m1, "tfdaemon_frames_received_total") or 0) == hits
    assert metric(m2, "tfdaemon_frames_unmapped_total") == metric(
        m0, "tfdaemon_frames_unmapped_total") == 0

    # no crash, no alarm: the alarm counts and the wheel states are what they were
    assert a.alive(), a.log_tail()
    assert _alarms(m2) == _alarms(m0)
    st = _states(m2)
    assert all(st[w] not in FAULT_STATES for w in WHEELS if w != "FL"), st
    with candump(None, name="after-bursts.log") as cap:
        frames = cap.wait_for(15, timeout_s=3.0)
    after = decode_alarms(e2e.cfg, frames)
    assert after.frames and not any(after.rejections.values())
    for f in after.frames:
        assert all(s not in FAULT_STATES for w, s in f.states.items() if w != "FL"), f


def test_a_dead_wheel_speed_sensor_is_one_sensor_fault_in_the_alarm_frames(
        e2e: E2E, candump):
    """Valid frames (CRC, counters) of a car at 72 km/h with no torque, RR's speed 0 for
    5 s and then back, through canplayer: the alarm frames carry RR SENSOR_FAULT (code
    6, rule NONE) from rules.sensor_fault_s after the break, in the status frame and in
    TFD_WHEEL_RR, and not after the signal is back; it is counted once in
    tfdaemon_sensor_faults_total; no tire alarm. (RR: FL carries the latched jump of
    the drive, which outranks it.)"""
    a = e2e.daemon_a
    cfg = e2e.cfg
    m0 = a.metrics()
    speeds = {"ABS_WHEEL_SPEEDS_F": ValidFrames(cfg, "ABS_WHEEL_SPEEDS_F", km_h=72.0),
              "ABS_WHEEL_SPEEDS_R": ValidFrames(cfg, "ABS_WHEEL_SPEEDS_R", km_h=72.0)}
    torques = [ValidFrames(cfg, m, km_h=0.0) for m in ("WHEEL_TORQUES_F", "WHEEL_TORQUES_R")]
    rear = speeds["ABS_WHEEL_SPEEDS_R"]
    period = FRAME_PERIOD_S
    dead_s, back_s = 5.0, 4.0
    lines = []
    t = 300.0
    for k in range(round((dead_s + back_s) / period)):
        rear.values["WHEEL_SPEED_RR"] = 0.0 if k * period < dead_s else 72.0
        for v in (*speeds.values(), *torques):
            lines.append(f"({t:.6f}) can0 {v.frame_id:03X}#{v.next().hex().upper()}\n")
            t += period / 4
    blog = e2e.tmp / "rr-dead.log"
    blog.write_text("".join(lines))
    with candump(None, name="rr-dead.log") as cap:
        res = subprocess.run(["canplayer", "-I", str(blog), f"{e2e.iface}=can0"],
                             capture_output=True, text=True, stdin=subprocess.DEVNULL,
                             timeout=e2e.scaled(60))
        assert res.returncode == 0, res.stderr
        time.sleep(e2e.scaled(0.5))
        frames = cap.frames()
    alarms = decode_alarms(cfg, frames)
    assert alarms.frames and not any(alarms.rejections.values()), alarms.rejections
    seq = alarms.wheel_sequence("RR")
    assert ("SENSOR_FAULT", "NONE") in seq, seq
    assert seq[-1][0] != "SENSOR_FAULT", seq  # back after the signal came back
    assert [s for s, _r in seq].count("SENSOR_FAULT") == 1, seq
    status = [f for f in alarms.of("TFD_STATUS") if f.states["RR"] == "SENSOR_FAULT"]
    assert status and all(f.dbc["STATE_RR"] == "SENSOR_FAULT" and f.rules["RR"] == "NONE"
                          for f in status), status[:1]
    # entered sensor_fault_s (2 s) after the break: the first frame is sent on the change
    t_break = next(f.timestamp_s for f in frames if f.can_id == rear.frame_id)
    first = status[0].t - t_break
    e2e.notes["rr_break_to_sensor_fault_s"] = round(first, 3)
    assert cfg.rules.sensor_fault_s - 0.1 <= first <= cfg.rules.sensor_fault_s + e2e.scaled(1.0)
    m = a.wait_metric(
        lambda m: (metric(m, "tfdaemon_sensor_faults_total", wheel="RR") or 0.0)
        - (metric(m0, "tfdaemon_sensor_faults_total", wheel="RR") or 0.0) >= 1.0,
        e2e.scaled(3.0), "tfdaemon_sensor_faults_total{wheel=RR} counted")
    assert (metric(m, "tfdaemon_sensor_faults_total", wheel="RR") or 0.0) - (
        metric(m0, "tfdaemon_sensor_faults_total", wheel="RR") or 0.0) == 1.0
    assert _alarms(m) == _alarms(m0)  # no tire alarm
    assert a.alive(), a.log_tail()


# --------------------------------------------------------------------------- restart


def test_sigkill_then_restart_keeps_the_latched_alarm(e2e: E2E, candump, cansend, vcan_link):
    """kill -9 after the latched FL fault: the state file is intact, and the restarted
    daemon sends FL JUMP_FAULT in its very first alarm frames."""
    run = e2e.replayed(candump)
    assert _first_fault(run.capture, "FL") is not None, "precondition: FL never faulted"
    rs = e2e.restarted(candump)
    assert rs.kill_rc == -signal.SIGKILL
    assert rs.state_after_kill == rs.state_before_kill  # no torn or lost state
    assert rs.state_after_kill["wheels"]["FL"]["jump_active"] is True
    assert not any(rs.state_after_kill["wheels"][w]["jump_active"] for w in WHEELS[1:])

    cap = rs.capture
    assert cap.frames and not any(cap.rejections.values()) and cap.lost == 0
    for name in ("TFD_STATUS", "TFD_WHEEL_FL"):
        fr = cap.of(name)
        assert fr, name
        assert fr[0].counter == 0, f"{name}: a new process starts its counter at 0"
        for f in fr:
            assert (f.states["FL"], f.rules["FL"]) == ("JUMP_FAULT", "JUMP"), (name, f)
    assert all(f.fault_any for f in cap.of("TFD_STATUS"))
    for f in cap.frames:
        assert all(s not in FAULT_STATES for w, s in f.states.items() if w != "FL")

    b = e2e.daemon_b
    assert b is not None
    m = b.metrics()
    assert _states(m)["FL"] == "JUMP_FAULT"
    assert "restored state" in b.log()
    # the grip readings came through the kill too: before B has received a frame it
    # shows FL's last slip reading (the jump's, about 2.4; the other wheels never slipped)
    grip = {w: rs.state_after_kill["wheels"][w]["grip"] for w in WHEELS}
    assert grip["FL"]["last_theta"] is not None, grip
    assert metric(m, "tfdaemon_breakaway_theta", wheel="FL") == pytest.approx(
        grip["FL"]["last_theta"]
    )
    assert all(grip[w]["last_theta"] is None for w in WHEELS[1:]), grip
    # B opened the bus without FD: the kernel does not deliver CAN FD frames to it
    if _mtu(e2e.iface) != 72:
        if e2e.mtu_restore is None:
            e2e.mtu_restore = _mtu(e2e.iface)
        _set_mtu(e2e.iface, 72, e2e.slowdown)
        b.wait_metric(lambda m: metric(m, "tfdaemon_bus_up") == 1.0, e2e.scaled(2.0), "bus up")
    m = b.metrics()
    assert (metric(m, "tfdaemon_frames_received_total") or 0) == 0
    cansend("1A0##0" + "00" * 8)
    cansend(e2e.valid.cansend_arg())
    m = b.wait_metric(lambda m: (metric(m, "tfdaemon_frames_received_total") or 0) >= 1,
                      e2e.scaled(2.0), "one frame received")
    time.sleep(e2e.scaled(0.1))
    m = b.metrics()
    assert metric(m, "tfdaemon_frames_received_total") == 1
    assert metric(m, "tfdaemon_frames_rejected_total", reason="fd_mismatch") in (None, 0.0)


def _flood_gaps(e2e: E2E, fl: dict[str, Any]) -> tuple[list[float], list[float], list[float]]:
    """Gaps of the watchdog pings, of TFD_STATUS and of the heartbeat, from just before the
    flood to just after its backlog."""
    assert e2e.notify_b is not None
    period = WATCHDOG_USEC / 1e6
    pings = [n.t for n in e2e.notify_b.messages() if n.fields.get("WATCHDOG") == "1"]
    around = [t for t in pings if t < fl["t0"]][-1:] + [
        t for t in pings if fl["t0"] <= t <= fl["t2"] + period
    ]
    w0, w2 = fl["wall"]

    def window(ts: list[float]) -> list[float]:
        return [t for t in ts if t < w0][-1:] + [t for t in ts if w0 <= t <= w2 + period]

    status = window([f.t for f in fl["capture"].of("TFD_STATUS")])
    return intervals(around), intervals(status), intervals(window(fl["heartbeat"]))


def test_flood_keeps_the_watchdog_and_the_alarm_cycle(e2e: E2E, candump, cansend):
    """Well-formed frames as fast as canplayer sends them (-t -g 0) for FLOOD_S seconds,
    far more than the daemon decodes: it stays up, keeps pinging the watchdog and sending
    valid alarm frames, and decodes normally afterwards. What it cannot read is dropped by
    the kernel's socket buffer, uncounted: tfdaemon_frames_dropped_total counts only its
    own queue's overflows."""
    fl = e2e.flooded(candump)
    b = e2e.daemon_b
    assert b is not None and b.alive(), b.log_tail() if b else ""
    m0, m1 = fl["m0"], fl["m1"]
    used = (metric(m1, "tfdaemon_frames_used_total") or 0) - (
        metric(m0, "tfdaemon_frames_used_total") or 0)
    assert used > 0
    e2e.notes["flood"] = (
        f"{FLOOD_S:g} s flood: {used:.0f} frames used, "
        f"{(metric(m1, 'tfdaemon_frames_dropped_total') or 0):.0f} dropped by the queue, "
        f"backlog decoded {fl['t2'] - fl['t1']:.1f} s after the flood"
    )
    gaps, status, beat = _flood_gaps(e2e, fl)
    e2e.notes["flood_watchdog"] = describe(gaps)
    e2e.notes["flood_status_gaps"] = describe(status)
    e2e.notes["flood_heartbeat_gaps"] = describe(beat)
    assert beat, "no cangen heartbeat captured during the flood"
    # During the flood the loop keeps its duties: no watchdog gap of a whole WATCHDOG_USEC
    # (systemd would kill it; the unit has WatchdogSec=10s) and no alarm frame gap of more
    # than two cycles. What the machine itself stalled (the heartbeat from another process
    # stopped too) is not the daemon's: it is added to the bounds, with a scaled margin.
    # (Daemon._drain() decodes until its queue is empty before any housekeeping, so if the
    # reader thread ever enqueued as fast as the loop decodes, both would stop for the
    # whole overload; not seen here: the reader gets too little of the GIL and the kernel
    # drops the excess instead.)
    margin = e2e.scaled(0.1) + max(beat)
    assert gaps and max(gaps) < WATCHDOG_USEC / 1e6 + margin, (
        f"watchdog {describe(gaps)}; heartbeat {describe(beat)}")
    assert status and max(status) < 2 * ALARM_CYCLE_S + margin, (
        f"TFD_STATUS {describe(status)}; heartbeat {describe(beat)}")
    # afterwards: valid alarm frames and watchdog pings again, decoding as before
    assert not any(fl["capture"].rejections.values()) and fl["capture"].lost == 0
    assert _wait_resumed(e2e, b, cansend, time.monotonic(), "the flood") < e2e.scaled(2.0)
    assert e2e.notify_b is not None
    wait_until(lambda: any(n.t > fl["t2"] and n.fields.get("WATCHDOG") == "1"
                           for n in e2e.notify_b.messages()),  # type: ignore[union-attr]
               WATCHDOG_USEC / 1e6 + e2e.scaled(0.5), what="a WATCHDOG=1 after the flood")
    with candump(None, name="after-flood.log") as cap:
        after = decode_alarms(e2e.cfg, cap.wait_for(10, timeout_s=3.0))
    assert len(after.of("TFD_STATUS")) >= 2 and not any(after.rejections.values())


def test_sigterm_exits_0_and_writes_the_state(e2e: E2E, candump):
    st = e2e.stopped(candump)
    assert st.rc == 0, e2e.daemon_b.log_tail() if e2e.daemon_b else ""
    assert st.state_mtime_after > st.state_mtime_before  # written at shutdown
    fl = st.state["wheels"]["FL"]
    assert fl["jump_active"] is True and fl["alarms_jump"] == 1
    assert st.state["version"] == 1
    assert e2e.daemon_b is not None and "stopped:" in e2e.daemon_b.log()


# --------------------------------------------------------------------------- sd_notify


def test_sd_notify_ready_watchdog_status_stopping(e2e: E2E, candump):
    """READY=1 once, WATCHDOG=1 every WATCHDOG_USEC/2 (never a gap of a whole period,
    also while the bus was gone), STATUS= lines, STOPPING=1 on SIGTERM only."""
    st = e2e.stopped(candump)
    period = WATCHDOG_USEC / 1e6
    max_gap = max(period, period / 2 + e2e.scaled(0.5))
    for name, listener, d in (("A", e2e.notify_a, e2e.daemon_a), ("B", e2e.notify_b, e2e.daemon_b)):
        assert listener is not None and d is not None
        msgs = listener.messages()
        ready = [n for n in msgs if n.fields.get("READY") == "1"]
        assert len(ready) == 1, (name, [n.raw for n in msgs[:5]])
        assert ready[0].fields.get("STATUS", "").startswith("bus up"), ready[0].raw
        status = [n.fields["STATUS"] for n in msgs if "STATUS" in n.fields]
        assert all(s.startswith(("bus up", "bus DOWN")) for s in status), status[:5]
        pings = [n.t for n in msgs if n.fields.get("WATCHDOG") == "1"]
        gaps = intervals([ready[0].t, *pings])
        if name == "B" and e2e.flood is not None:  # the flood has its own test and margin
            t0, t2 = e2e.flood["t0"], e2e.flood["t2"]
            gaps = intervals([t for t in [ready[0].t, *pings] if t < t0])
            gaps += intervals([t for t in pings if t > t2])
        e2e.notes[f"watchdog_{name}"] = describe(gaps)
        assert len(pings) >= 2, (name, describe(gaps))
        # half the period: not more often (a late ping makes the next gap shorter, so count
        # them), and the median at it
        span = pings[-1] - ready[0].t
        assert len(pings) <= span / (period / 2) + 2, (name, len(pings), span)
        med = statistics.median(gaps)
        assert period / 2 - 0.02 <= med <= period / 2 + 0.02 * e2e.slowdown, (name, describe(gaps))
        # systemd kills at a whole period without a ping; a noisy VM gets a scaled margin
        assert max(gaps) < max_gap, f"{name}: watchdog gap over {max_gap:.1f} s: {describe(gaps)}"

    a_msgs = e2e.notify_a.messages()
    assert not any("STOPPING" in n.fields for n in a_msgs), "A was SIGKILLed: no STOPPING"
    assert any("FL=JUMP_FAULT" in n.fields.get("STATUS", "") for n in a_msgs)
    b_msgs = e2e.notify_b.messages()  # type: ignore[union-attr]
    # B restored the latched fault before READY
    assert "FL=JUMP_FAULT" in next(n for n in b_msgs if "READY" in n.fields).fields["STATUS"]
    stopping = [n for n in b_msgs if n.fields.get("STOPPING") == "1"]
    assert len(stopping) == 1
    assert st.t_sigterm <= stopping[0].t <= st.t_exit
    # the last ping before STOPPING was not longer ago than a period
    last_ping = max(n.t for n in b_msgs if n.fields.get("WATCHDOG") == "1")
    assert stopping[0].t - last_ping < max_gap


def test_zz_report_measurements(e2e: E2E):
    """Not a check: prints what this run measured (pytest -s, or -rA)."""
    run = e2e.replay
    lines = [f"stretch {e2e.stretch:g}x, slowdown {e2e.slowdown:g}"]
    if run is not None:
        lines.append(f"canplayer {run.wall_s:.1f} s for {len(e2e.log_t)} frames")
        lat_sum = metric_sum(run.after, "tfdaemon_loop_latency_seconds_sum") - metric_sum(
            run.before, "tfdaemon_loop_latency_seconds_sum")
        lat_n = metric_sum(run.after, "tfdaemon_loop_latency_seconds_count") - metric_sum(
            run.before, "tfdaemon_loop_latency_seconds_count")
        if lat_n:
            lines.append(f"mean loop latency {lat_sum / lat_n * 1e3:.2f} ms over {lat_n:.0f}")
    if e2e.restart is not None:
        lines.append(f"daemon B start to READY {e2e.restart.ready_s:.1f} s")
    if e2e.offline_summary:
        al = {w: a for w, a in e2e.offline_summary.get("alarms", {}).items() if any(a.values())}
        lines.append(f"offline replay: alarms {al}, final theta_hat "
                     f"{e2e.offline_summary.get('final_theta_hat')}")
    for k, v in e2e.notes.items():
        lines.append(f"{k}: {v}")
    print("\n".join(lines))
