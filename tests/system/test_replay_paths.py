"""One drive, every path: frames through the DBC, logs in three formats, the live loop.

* simulate -> candump .log / .asc / .blf -> replay: identical events for all three;
* offline replay and the daemon's real loop on a python-can ``virtual`` bus (its
  reader thread, bounded queue and tick()) give the same events and final states;
* every frame read is accounted for.
"""

from __future__ import annotations

import time
from pathlib import Path

import can
import pytest

from tfdaemon.app import build_engine
from tfdaemon.canio.codec import Codec
from tfdaemon.logio import open_log
from tfdaemon.replay import replay_log
from tfdaemon.sim.drive import drive_frames, write_drive


def _key(events):
    return [(e["wheel"], e["state"], e.get("rule")) for e in events]


@pytest.fixture(scope="module")
def jump_logs(tmp_path_factory, drive, cfg) -> dict[str, Path]:
    _sc, d = drive("paper-jump")
    out = tmp_path_factory.mktemp("logs")
    paths = {}
    for ext in (".log", ".asc", ".blf", ".log.gz"):
        p = out / f"paper-jump{ext}"
        write_drive(d, cfg, p)
        paths[ext] = p
    return paths


def test_formats_replay_to_identical_events(jump_logs, cfg, gains) -> None:
    results = {}
    for ext, p in jump_logs.items():
        eng, _ = build_engine(cfg, gains=gains)
        results[ext] = replay_log(p, Codec.from_config(cfg), eng, channel=cfg.bus.channel)
    ref = results[".log"]
    assert any(e["wheel"] == "FL" and e["state"] == "JUMP_FAULT" for e in ref.events)
    for ext, res in results.items():
        assert res.events == ref.events, ext
        assert res.final_states == ref.final_states, ext


def test_every_frame_is_accounted_for(jump_logs, cfg, gains) -> None:
    eng, _ = build_engine(cfg, gains=gains)
    res = replay_log(jump_logs[".log"], Codec.from_config(cfg), eng, channel=cfg.bus.channel)
    s = res.summary
    rejected = sum(s["frames_rejected"].values())
    assert s["frames_read"] == (
        s["frames_used"] + rejected + s["frames_unmapped"] + s["frames_held"]
        + s["frames_other_channel"]
    )
    assert s["frames_used"] > 0.99 * s["frames_read"]
    # the drop-free sensor frames all decode (the scenario drops 0.1 % of speed frames
    # at the sensor, which the log never contains)
    assert s["wheel_samples"]["FL"] > 900


LIBRARY = ["paper-jump", "paper-shift", "brake-accel", "dry-wet-snow", "demo", "sensor-fl-dead",
           "launch-snow", "city-junctions", pytest.param("highway-1h", marks=pytest.mark.slow)]
#: highway-1h on the virtual bus: its first 10 minutes (240,000 frames). The whole hour
#: takes about 4 min through python-can's virtual bus on these machines; the whole hour
#: is replayed offline by benchmarks/bench_replay.py.
PREFIX_FRAMES = {"highway-1h": 240_000}


@pytest.mark.parametrize("name", LIBRARY)
def test_offline_replay_equals_the_live_loop_on_a_virtual_bus(drive, cfg, gains, name) -> None:
    """The daemon's own loop (reader thread -> queue -> tick) on a virtual bus, for
    every scenario in the library: the same events and the same final states."""
    from tfdaemon.cli.run import build_daemon
    from tfdaemon.sim.scenario import list_scenarios

    assert set(list_scenarios()) == {p if isinstance(p, str) else p.values[0] for p in LIBRARY}
    _sc, d = drive(name)
    frames = list(drive_frames(d, cfg))[: PREFIX_FRAMES.get(name)]
    eng, _ = build_engine(cfg, gains=gains)
    offline = replay_log("<frames>", Codec.from_config(cfg), eng, channel=cfg.bus.channel,
                         frames=frames)
    channel = f"tfd-test-{time.monotonic_ns()}"
    live, _server = build_daemon(
        cfg, None, bus_factory=lambda: can.Bus(interface="virtual", channel=channel),
        serve_metrics=False,
    )
    live.engine, _ = build_engine(cfg, gains=gains)
    live.pipeline.engine = live.engine
    # The sender keeps the log's timestamps (as a kernel would stamp them), shifted to
    # now so the engine's monotonic time base sees a drive happening in the present.
    tx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    live.start()
    try:
        shift = time.time() - frames[0].t_s
        for k, f in enumerate(frames):
            tx.send(can.Message(arbitration_id=f.arbitration_id, data=f.data,
                                is_extended_id=f.is_extended, timestamp=f.t_s + shift))
            if k % 200 == 0:
                # drain as we go, and let the loop catch up (the queue is bounded: this
                # test is about equal answers, the drop-free rate is benchmarked)
                stall = time.monotonic() + 30
                while live.stats.frames < k - 1000 and time.monotonic() < stall:
                    live.tick(0.01)
        deadline = time.monotonic() + 60
        while live.stats.frames < len(frames) and time.monotonic() < deadline:
            live.tick(0.05)
    finally:
        tx.shutdown()
        live.shutdown()
    assert live.stats.frames == len(frames) and live.stats.dropped == 0
    live_events = [(e.wheel_name, e.new.name, e.rule.name.lower() if e.rule.value else None)
                   for e in live.stats.events if e.new.name != "STALE" and e.old.name != "STALE"]
    assert live_events == _key(offline.events)
    assert live.engine.states == offline.final_states


def test_offline_replay_is_streamed(jump_logs) -> None:
    """open_log is an iterator over the file: nothing is loaded whole."""
    with open_log(jump_logs[".log"]) as frames:
        first = next(iter(frames))
        assert first.channel == "can0"


@pytest.mark.parametrize("name", ["paper-jump", "paper-shift"])
def test_compiled_build_replays_like_the_interpreted_source(
    tmp_path: Path, drive, cfg, name: str
) -> None:
    """setup.py compiles the hot path with mypyc; the source is the specification.

    The same log through ``tfdaemon replay --json`` twice, built and with
    TFDAEMON_PURE=1 (every module from its .py source), must give the same events,
    theta_hat and residual included (rounded to 6 digits by the output contract),
    and the same summary except the wall time.
    """
    import json
    import os
    import subprocess
    import sys

    _sc, d = drive(name)
    log = tmp_path / f"{name}.log"
    write_drive(d, cfg, log)
    cfg_path = str(Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml")

    def run(pure: bool) -> list[dict]:
        env = dict(os.environ)
        env.pop("TFDAEMON_PURE", None)
        if pure:
            env["TFDAEMON_PURE"] = "1"
        out = subprocess.run(
            [sys.executable, "-m", "tfdaemon", "replay", str(log), "-c", cfg_path, "--json"],
            capture_output=True, text=True, env=env, timeout=240, check=True,
        ).stdout
        recs = [json.loads(line) for line in out.splitlines() if line.strip()]
        for r in recs:
            if "summary" in r:
                r["summary"].pop("wall_s", None)
                r["summary"].pop("speed_x_realtime", None)
        return recs

    built, pure = run(False), run(True)
    assert any("rule" in r for r in built), "the scenario raised no alarm: the test is blind"
    assert built == pure
