"""Timestamps that repeat, go backwards or jump by hours, through the real replay path.

Documented behaviour (tfdaemon/core/engine.py, README "Replay workflows"): a repeated
timestamp is counted as ``time_repeat`` and ignored, a step backwards shorter than
``resync_gap_s`` as ``time_backwards`` and ignored, a gap (either way) longer than
``resync_gap_s`` as ``time_resync``: x_hat restarts from the measurement, theta_hat and
the alarms are kept.
"""

from __future__ import annotations

import pytest

from tfdaemon.canio.codec import Codec
from tfdaemon.core.types import WheelInputs, WheelState
from tfdaemon.logio import LogFrame, write_log
from tfdaemon.replay import Replayer, event_record, replay_log
from tfdaemon.sim.drive import drive_frames


@pytest.fixture(scope="module")
def frames(drive, cfg) -> list[LogFrame]:
    return list(drive_frames(drive("paper-jump"), cfg))


def _replay(fr, cfg, engine) -> Replayer:
    rp = Replayer(Codec.from_config(cfg), engine, channel="can0")
    for f in fr:
        rp.feed(f)
    return rp


def _retime(fr: list[LogFrame], fid: int, every: int, how) -> tuple[list[LogFrame], int]:
    out = list(fr)
    prev_t = None
    n = seen = 0
    for k, f in enumerate(out):
        if f.arbitration_id != fid:
            continue
        seen += 1
        if prev_t is not None and seen % every == 0:
            out[k] = f._replace(t_s=how(prev_t))
            n += 1
        prev_t = f.t_s
    return out, n


def test_repeated_and_backwards_timestamps_are_counted_and_ignored(frames, cfg,
                                                                  new_engine) -> None:
    fr, n_rep = _retime(frames, 0x1A0, 50, lambda t: t)  # FL, FR: same time as before
    fr, n_back = _retime(fr, 0x1A1, 40, lambda t: t - 0.003)  # RL, RR: 3 ms backwards
    clean = _replay(frames, cfg, new_engine())
    rp = _replay(fr, cfg, new_engine())
    an = rp.engine.anomalies
    assert an["time_repeat"] == 2 * n_rep and n_rep > 10
    assert an["time_backwards"] == 2 * n_back and n_back > 10
    assert an["time_resync"] == 0
    samples = clean.engine.samples
    assert rp.engine.samples == [samples[0] - n_rep, samples[1] - n_rep,
                                 samples[2] - n_back, samples[3] - n_back]
    faults = [(e.wheel_name, e.new) for e in rp.events if e.new == WheelState.JUMP_FAULT]
    assert faults == [("FL", WheelState.JUMP_FAULT)]


@pytest.mark.parametrize("gap_s", [3600.0, 7 * 3600.0, -2 * 3600.0, 0.6])
def test_gap_of_hours_resyncs_each_wheel_once_and_keeps_theta(frames, cfg, new_engine,
                                                              gap_s) -> None:
    """All frames from 8 s on shifted by ``gap_s``: each wheel resyncs once, theta_hat is
    kept across the gap, FL's latched JUMP_FAULT stays, the events before the gap are
    those of the clean drive."""
    k0 = next(k for k, f in enumerate(frames) if f.t_s >= 8.0)
    fr = frames[:k0] + [f._replace(t_s=round(f.t_s + gap_s, 6)) for f in frames[k0:]]
    clean = _replay(frames[:k0], cfg, new_engine())
    eng = new_engine()
    rp = Replayer(Codec.from_config(cfg), eng, channel="can0")
    for f in fr[:k0]:
        rp.feed(f)
    theta_before = [eng.snapshot(i).theta_hat for i in range(4)]
    first_after = {}
    for f in fr[k0:]:
        rp.feed(f)
        if eng.anomalies["time_resync"] == 4 and not first_after:
            first_after = {i: eng.snapshot(i).theta_hat for i in range(4)}
    assert eng.anomalies["time_resync"] == 4
    assert eng.anomalies["time_backwards"] == 0 and eng.anomalies["time_repeat"] == 0
    # theta_hat kept by the resync (the first sample after the gap is not adapted on
    # FR, RL, RR; FL keeps learning after its own resync, so only near)
    for i in range(1, 4):
        assert first_after[i] == pytest.approx(theta_before[i], abs=1e-9)
    t0 = rp.t_first
    n = len(clean.events)
    assert [event_record(e, t0) for e in rp.events[:n]] == [
        event_record(e, t0) for e in clean.events]
    assert eng.states[0] == WheelState.JUMP_FAULT  # latched across the gap


def test_hours_gap_in_a_log_through_replay_log(frames, cfg, new_engine, tmp_path) -> None:
    k0 = len(frames) // 2
    fr = frames[:k0] + [f._replace(t_s=round(f.t_s + 3 * 3600.0, 6)) for f in frames[k0:]]
    p = tmp_path / "gap.log"
    write_log(p, fr)
    res = replay_log(p, Codec.from_config(cfg), new_engine(), channel="can0")
    s = res.summary
    assert s["time_anomalies"] == {"time_resync": 4}
    assert s["duration_s"] == pytest.approx(10.0 + 3 * 3600.0, abs=0.01)
    assert s["frames_used"] == len(fr)


def test_staleness_still_checked_after_time_jumps_backwards(cfg, new_engine) -> None:
    """Regression (fixed in 56cbb55): Replayer ticked only when t >= _next_tick, so after
    the time base jumped back no wheel was ever reported STALE until log time caught up."""
    from .conftest import ref_payload

    fr = []
    t = 100.0
    for k in range(300):
        if k == 100:
            t -= 7200.0  # the time base jumps back by 2 h
        for fid in (0x1A0, 0x1A1):
            if fid == 0x1A1 and k >= 200:
                continue  # the rear wheels stop sending
            fr.append(LogFrame(round(t, 6), "can0", fid, ref_payload(fid, 7200, 7200, k % 16),
                               False, False, False, False, 0))
            t += 0.005
    rp = _replay(fr, cfg, new_engine())
    assert rp.engine.anomalies["time_resync"] == 4
    assert rp.engine.states[2] == WheelState.STALE  # RL silent for 0.5 s of log time


def test_engine_resync_keeps_theta_and_does_not_judge(new_engine) -> None:
    eng = new_engine()
    om = (66.0, 66.0, 66.0, 66.0)
    for k in range(50):
        eng.on_inputs(WheelInputs(0.01 * k, om, (0.0,) * 4))
    th = [eng.snapshot(i).theta_hat for i in range(4)]
    ev = eng.on_inputs(WheelInputs(0.49 + 3600.0, (10.0, 66.0, 66.0, 66.0), (0.0,) * 4))
    assert eng.anomalies["time_resync"] == 4
    assert [eng.snapshot(i).theta_hat for i in range(4)] == th
    assert [eng.snapshot(i).residual_rad_s for i in range(4)] == [0.0] * 4
    assert all(e.new not in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT) for e in ev)
