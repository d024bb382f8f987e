"""Nothing invented, nothing lost: junk frames interleaved with a real drive.

The paper-jump drive (simulate -> drive_frames with the reference config) is replayed
through :class:`~tfdaemon.replay.Replayer` alone, and again with 100,000 junk frames
interleaved at random times strictly between its first and last frame. Junk is every
kind of frame the bus or a log can carry that must never become a sample:

* unmapped standard IDs, extended IDs (0x1A0..0x1A3 as 29-bit IDs included);
* mapped IDs with too few data bytes (bad_dlc), or more than 8 with a wrong CRC;
* CAN FD frames on the (classic) mapped IDs, even with a correct CRC (fd_mismatch);
* remote frames and error frames on any ID;
* mapped IDs with a wrong CRC, carrying plausible values, SNA (0xFFFF speed / 0x8000
  torque) or out-of-range values (checksum);
* mapped IDs with a correct CRC but a *repeated* counter (the counter of the last real
  frame of that ID): a stale frame, with SNA, out-of-range or plausible values (counter);
* any frame on another channel (other_channel).

Asserted: the same list of event records, the same samples, final states and theta_hat,
and every junk frame counted exactly once, by the reason predicted for it.

Tested apart: correct-CRC frames with a skipped counter between the real ones lose no
real frame (regression: the codec used to resynchronise on the stray frame and reject
the next genuine one; fixed in 56cbb55); a correct-CRC, correct-counter SNA frame is
rejected as sna (and, being indistinguishable from the sender's own next frame, consumes
that counter value); frames with SNA values are counted once per frame in the summary
(regression: sna/out_of_range used to be counted per value in frames_rejected).
"""

from __future__ import annotations

import bisect
import random
from collections import Counter

import pytest

from tfdaemon.canio.checksums import crc8_sae_j1850_data_id
from tfdaemon.canio.codec import Codec
from tfdaemon.logio import LogFrame
from tfdaemon.replay import Replayer, event_record
from tfdaemon.sim.drive import drive_frames

from .conftest import MAPPED_IDS, SPEED_IDS, counter_of, crc_ok, ref_payload

N_JUNK = 100_000


def _replay(frames, cfg, engine):
    rp = Replayer(Codec.from_config(cfg), engine, channel=cfg.bus.channel)
    for f in frames:
        rp.feed(f)
    return rp


def _result(rp):
    t0 = rp.t_first
    eng = rp.engine
    return {
        "events": [event_record(e, t0) for e in rp.events],
        "samples": list(eng.samples),
        "states": [s.name for s in eng.states],
        "theta": [eng.snapshot(i).theta_hat for i in range(4)],
        "used": rp.pipeline.counts.used,
        "anomalies": dict(eng.anomalies),
    }


def _bad_crc(frame_id: int, d: bytearray) -> bytes:
    """``d`` (8 bytes) with a CRC byte that is certainly wrong."""
    crc = crc8_sae_j1850_data_id(frame_id, bytes(d[:8]), 7)
    if d[7] == crc:
        d[7] ^= 0x5A
    return bytes(d)


def _values(rng: random.Random, fid: int, kind: str) -> tuple[int, int]:
    """Raw values of the two 16-bit signals: plausible, SNA or out of range."""
    speed = fid in SPEED_IDS
    if kind == "plausible":
        return (rng.randint(0, 50000), rng.randint(0, 50000)) if speed else (
            rng.randint(-20000, 20000), rng.randint(-20000, 20000))
    if kind == "sna":
        return (0xFFFF, 0xFFFF) if speed else (-0x8000, -0x8000)
    if speed:
        return rng.randint(50001, 65534), rng.randint(50001, 65534)
    return rng.choice((rng.randint(-32767, -20001), rng.randint(20001, 32767))), rng.choice(
        (rng.randint(-32767, -20001), rng.randint(20001, 32767)))


def make_junk(real: list[LogFrame], n: int, seed: int, channel: str,
              kinds: tuple[str, ...] | None = None) -> tuple[list[tuple[float, int, LogFrame]],
                                                             Counter[str]]:
    """``n`` junk frames at random times in (t_first, t_last) of ``real``, each with the
    reason it must be counted under; returns ((t, order, frame), ...) and the reasons."""
    rng = random.Random(seed)
    t_lo, t_hi = real[0].t_s, real[-1].t_s
    # last real counter per mapped ID, as a function of time (for stale-counter junk)
    times = {fid: [] for fid in MAPPED_IDS}
    for f in real:
        times[f.arbitration_id].append((f.t_s, counter_of(f.data)))
    t_index = {fid: [t for t, _ in v] for fid, v in times.items()}
    all_kinds = ("unmapped_std", "unmapped_ext", "short_dlc", "long_bad_crc", "fd", "remote",
                 "error", "bad_crc", "stale_counter", "other_channel")
    kinds = kinds or all_kinds
    out = []
    reasons: Counter[str] = Counter()
    for k in range(n):
        t = rng.uniform(t_lo, t_hi)
        if t <= t_lo:
            t = t_lo + 1e-7
        kind = rng.choice(kinds)
        fid = rng.choice(MAPPED_IDS)
        ext = fd = remote = err = False
        ch = channel
        data: bytes
        if kind == "unmapped_std":
            fid = rng.randint(0, 0x7FF)
            while fid in MAPPED_IDS:
                fid = rng.randint(0, 0x7FF)
            data = rng.randbytes(rng.randint(0, 8))
            reason = "unmapped"
        elif kind == "unmapped_ext":
            fid = rng.choice((rng.randint(0, 0x1FFFFFFF), rng.choice(MAPPED_IDS)))
            ext = True
            data = rng.randbytes(rng.randint(0, 8))
            reason = "unmapped"
        elif kind == "short_dlc":
            data = rng.randbytes(rng.randint(0, 7))
            reason = "bad_dlc"
        elif kind == "long_bad_crc":
            d = bytearray(rng.randbytes(rng.randint(9, 64)))
            data = _bad_crc(fid, d[:8]) + bytes(d[8:])
            reason = "checksum"
        elif kind == "fd":
            fd = True
            a, b = _values(rng, fid, "plausible")
            data = ref_payload(fid, a, b, rng.randint(0, 15)) + rng.randbytes(
                rng.choice((0, 4, 8, 12, 16, 24, 40, 56)))
            reason = "fd_mismatch"
        elif kind == "remote":
            remote = True
            ext = rng.random() < 0.3
            fid = rng.choice((fid, rng.randint(0, 0x7FF)))
            data = b""
            reason = "remote_frame"
        elif kind == "error":
            err = True
            fid = rng.randint(0, 0x1FFFFFFF)
            data = rng.randbytes(8)
            reason = "error_frame"
        elif kind == "bad_crc":
            a, b = _values(rng, fid, rng.choice(("plausible", "sna", "range")))
            d = bytearray(ref_payload(fid, a, b, rng.randint(0, 15)))
            data = _bad_crc(fid, d)
            reason = "checksum"
        elif kind == "stale_counter":
            ts = t_index[fid]
            j = bisect.bisect_right(ts, t) - 1
            if j < 0:  # before the first real frame of this ID: a different ID's junk
                t = ts[0] + 1e-7
                j = 0
            cnt = times[fid][j][1]
            a, b = _values(rng, fid, rng.choice(("plausible", "sna", "range")))
            data = ref_payload(fid, a, b, cnt)
            reason = "counter"
        else:  # other channel: anything, even a perfectly valid frame
            ch = "can1"
            a, b = _values(rng, fid, "plausible")
            data = ref_payload(fid, a, b, rng.randint(0, 15))
            reason = "other_channel"
        if kind in ("bad_crc", "long_bad_crc"):
            assert not crc_ok(fid, data)
        reasons[reason] += 1
        out.append((t, k, LogFrame(round(t, 7), ch, fid, data, ext, fd, remote, err, 0)))
    return out, reasons


def interleave(real: list[LogFrame], junk: list[tuple[float, int, LogFrame]]) -> list[LogFrame]:
    """Junk at its time; a junk frame at the same time as a real one comes after it."""
    keyed = [(f.t_s, 0, i, f) for i, f in enumerate(real)]
    keyed += [(t, 1, k, f) for t, k, f in junk]
    keyed.sort(key=lambda x: (x[0], x[1], x[2]))
    return [f for *_, f in keyed]


@pytest.fixture(scope="module")
def real_frames(drive, cfg) -> list[LogFrame]:
    return list(drive_frames(drive("paper-jump"), cfg))


@pytest.fixture(scope="module")
def clean(real_frames, cfg, gains):
    from tfdaemon.app import build_engine

    rp = _replay(real_frames, cfg, build_engine(cfg, gains=gains)[0])
    assert sum(rp.pipeline.codec.rejections.values()) == 0
    assert rp.pipeline.codec.unmapped == 0
    return _result(rp)


def test_clean_drive_raises_the_jump_on_fl_only(clean) -> None:
    faults = [e for e in clean["events"] if e["state"].endswith("_FAULT")]
    assert [(e["wheel"], e["state"]) for e in faults] == [("FL", "JUMP_FAULT")]
    assert 5.0 < faults[0]["t"] < 6.0


def test_100k_junk_frames_change_nothing_and_are_all_counted(real_frames, clean, cfg,
                                                             new_engine) -> None:
    junk, reasons = make_junk(real_frames, N_JUNK, seed=20240601, channel=cfg.bus.channel)
    assert sum(reasons.values()) == N_JUNK
    # every kind present (std+ext share 'unmapped', bad CRC and long+bad CRC 'checksum')
    assert len(reasons) == 8
    rp = _replay(interleave(real_frames, junk), cfg, new_engine())
    got = _result(rp)
    assert got["events"] == clean["events"]
    assert got["samples"] == clean["samples"]
    assert got["states"] == clean["states"]
    assert got["theta"] == clean["theta"]
    assert got["used"] == clean["used"]
    assert got["anomalies"] == clean["anomalies"]
    codec = rp.pipeline.codec
    counted = Counter({k: v for k, v in codec.rejections.items() if v})
    counted["unmapped"] = codec.unmapped
    counted["other_channel"] = rp.other_channel
    assert counted == reasons
    assert sum(codec.rejections.values()) + codec.unmapped + rp.other_channel == N_JUNK
    s = rp.summary(None, 1.0)
    assert s["frames_read"] == s["frames_used"] + sum(s["frames_rejected"].values()) + s[
        "frames_unmapped"] + s["frames_other_channel"]


def test_skipped_counter_junk_loses_no_real_frame(real_frames, clean, cfg, new_engine) -> None:
    rng = random.Random(7)
    junk = []
    last: dict[int, int] = {}
    for k, f in enumerate(real_frames[:-1]):
        last[f.arbitration_id] = counter_of(f.data)
        if k % 50 == 0 and f.arbitration_id in SPEED_IDS:
            fid = f.arbitration_id
            a, b = _values(rng, fid, "plausible")
            bad = ref_payload(fid, a, b, (last[fid] + 2) % 16)  # skips one: detectably wrong
            t = (f.t_s + real_frames[k + 1].t_s) / 2
            junk.append((t, k, LogFrame(t, f.channel, fid, bad, False, False, False, False, 0)))
    rp = _replay(interleave(real_frames, junk), cfg, new_engine())
    got = _result(rp)
    assert got["used"] == clean["used"]  # no real frame rejected
    assert got["samples"] == clean["samples"]
    assert rp.pipeline.codec.rejections["counter"] == len(junk)


def test_sna_frame_with_valid_crc_and_counter_is_rejected_as_sna(cfg) -> None:
    """A correct-CRC, next-counter frame whose speeds are SNA: rejected, each SNA value
    counted (per value in ``codec.value_rejections`` where the codec has it, else in
    ``rejections``), and it consumes the counter: the real frame sent with that counter
    value afterwards is a repeat (counter)."""
    codec = Codec.from_config(cfg)
    per_value = getattr(codec, "value_rejections", codec.rejections)
    fid = 0x1A0
    assert codec.decode(fid, ref_payload(fid, 3000, 3000, 4), 0.00) is not None
    assert codec.decode(fid, ref_payload(fid, 0xFFFF, 0xFFFF, 5), 0.005) is None
    assert codec.rejections["sna"] >= 1
    assert per_value["sna"] == 2
    # one SNA value: the other wheel is still a sample
    inp = codec.decode(fid, ref_payload(fid, 0xFFFF, 3000, 6), 0.010)
    assert inp is not None and inp.omega_rad_s[0] is None and inp.omega_rad_s[1] is not None
    assert per_value["sna"] == 3
    # the genuine frame with counter 6 now repeats the junk's counter
    assert codec.decode(fid, ref_payload(fid, 3000, 3000, 6), 0.011) is None
    assert codec.rejections["counter"] == 1
    assert codec.decode(fid, ref_payload(fid, 3000, 3000, 7), 0.020) is not None


def test_summary_accounts_for_frames_with_sna_values(cfg, new_engine) -> None:
    frames = []
    t = 1.0
    for k in range(20):
        for fid in SPEED_IDS:
            raw = (0xFFFF, 0xFFFF) if k == 10 else (0xFFFF, 3000) if k == 12 else (3000, 3000)
            frames.append(LogFrame(t, "can0", fid, ref_payload(fid, *raw, k % 16), False,
                                   False, False, False, 0))
            t += 0.005
    rp = _replay(frames, cfg, new_engine())
    s = rp.summary(None, 1.0)
    assert s["frames_read"] == len(frames)
    assert s["frames_read"] == s["frames_used"] + sum(s["frames_rejected"].values()) + s[
        "frames_unmapped"] + s["frames_other_channel"]
