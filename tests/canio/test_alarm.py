"""Alarm frames: TX transcript, counters, CRC, saturation/SNA, scheduling, and a
receiver that detects lost, stale and corrupted alarms."""

from __future__ import annotations

import math
from dataclasses import replace

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tfdaemon.canio.alarm import AlarmDecoder, AlarmEncoder, WheelAlarm
from tfdaemon.canio.checksums import crc8_sae_j1850_bytes
from tfdaemon.config import Config, layout_problems
from tfdaemon.core.types import Rule, WheelState

S = WheelState
NAN = math.nan

WHEELS_IN = [
    WheelAlarm(S.OK, Rule.NONE, 2.5, 0.0123),
    WheelAlarm(S.JUMP_FAULT, Rule.JUMP, 2.431, -1.5),
    WheelAlarm(S.SHIFT_FAULT, Rule.SHIFT, 5.25, 0.0),
    WheelAlarm(S.UNOBSERVABLE, Rule.NONE, NAN, math.inf),
]

# TX transcript of the first encode(): (id, bytes). Byte 6 low nibble = counter 0; byte 7 =
# CRC-8 SAE J1850 over (id low, id high, bytes 0..6).
TX = [
    (0x6E0, "41 25 24 01 00 00 00 16"),  # states FL=OK FR=JUMP RL=SHIFT RR=UNOBS; FAULT_ANY
    (0x6E1, "01 C4 09 0C 00 00 00 15"),  # OK/NONE, theta 2.500, residual 0.012 rad/s
    (0x6E2, "14 7F 09 24 FA 00 00 3A"),  # JUMP_FAULT/JUMP, theta 2.431, residual -1.500
    (0x6E3, "25 82 14 00 00 00 00 94"),  # SHIFT_FAULT/SHIFT, theta 5.250, residual 0
    (0x6E4, "02 FF FF 00 80 00 00 02"),  # NaN theta and inf residual: SNA patterns
]


@pytest.fixture
def encoder(ref_cfg: Config) -> AlarmEncoder:
    return AlarmEncoder.from_config(ref_cfg)


@pytest.fixture
def decoder(ref_cfg: Config) -> AlarmDecoder:
    return AlarmDecoder(ref_cfg.alarm_db, ref_cfg.alarm)


def test_tx_transcript(encoder: AlarmEncoder) -> None:
    frames = encoder.encode(WHEELS_IN)
    assert [(fid, data.hex(" ").upper()) for fid, data in frames] == TX
    for fid, data in frames:
        assert crc8_sae_j1850_bytes(bytes((fid & 0xFF, fid >> 8)) + data[:7]) == data[7]


def test_cantools_reads_what_we_send(encoder: AlarmEncoder, ref_db) -> None:
    frames = dict(encoder.encode(WHEELS_IN))
    st_ = ref_db.decode_message(0x6E0, frames[0x6E0])
    assert st_["STATE_FR"] == "JUMP_FAULT" and st_["RULE_RL"] == "SHIFT" and st_["FAULT_ANY"] == 1
    fr = ref_db.decode_message(0x6E2, frames[0x6E2])
    assert fr["THETA_HAT"] == pytest.approx(2.431) and fr["RESIDUAL"] == pytest.approx(-1.5)
    rr = ref_db.decode_message(0x6E4, frames[0x6E4])
    assert rr["THETA_HAT"] == "SNA" and rr["RESIDUAL"] == "SNA"


def test_counters_advance_and_wrap(encoder: AlarmEncoder, decoder: AlarmDecoder) -> None:
    for k in range(40):
        for fid, data in encoder.encode(WHEELS_IN):
            assert data[6] & 0x0F == k % 16
            out = decoder.decode(fid, data)
            assert out is not None and out.lost == 0
    assert decoder.lost == 0 and sum(decoder.rejections.values()) == 0


def test_receiver_detects_lost_stale_and_corrupt(encoder, decoder) -> None:
    f0 = dict(encoder.encode(WHEELS_IN))[0x6E0]
    encoder.encode(WHEELS_IN)  # lost on the bus
    encoder.encode(WHEELS_IN)  # lost on the bus
    f3 = dict(encoder.encode(WHEELS_IN))[0x6E0]
    assert decoder.decode(0x6E0, f0) is not None
    out = decoder.decode(0x6E0, f3)
    assert out is not None and out.lost == 2 and decoder.lost == 2
    assert decoder.decode(0x6E0, f3) is None  # repeated: stale
    bad = bytearray(dict(encoder.encode(WHEELS_IN))[0x6E0])
    bad[0] ^= 0x10
    assert decoder.decode(0x6E0, bytes(bad)) is None
    assert decoder.decode(0x6E0, f3[:5]) is None
    assert decoder.decode(0x123, f3) is None
    assert dict(decoder.rejections) == {"bad_dlc": 1, "crc": 1, "counter": 1, "out_of_range": 0}
    assert decoder.unmapped == 1


def test_saturation_and_sna(encoder: AlarmEncoder, decoder: AlarmDecoder) -> None:
    wheels = [
        WheelAlarm(S.OK, Rule.NONE, 1e9, 1e9),
        WheelAlarm(S.OK, Rule.NONE, -3.0, -1e9),
        WheelAlarm(S.OK, Rule.NONE, -math.inf, NAN),
        WheelAlarm(S.OK, Rule.NONE, 65.5344, 32.7674),
    ]
    got = {}
    for fid, data in encoder.encode(wheels):
        out = decoder.decode(fid, data)
        assert out is not None
        got.update({w: (out.theta_hat[w], out.residual_rad_s[w]) for w in out.theta_hat})
    assert got["FL"] == pytest.approx((65.534, 32.767))
    assert got["FR"] == pytest.approx((0.0, -32.767))
    assert got["RL"] == (None, None)
    assert got["RR"] == pytest.approx((65.534, 32.767))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(list(WheelState)),
            st.sampled_from(list(Rule)),
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(allow_nan=True, allow_infinity=True),
        ),
        min_size=4,
        max_size=4,
    )
)
def test_encode_never_raises_and_round_trips(ref_cfg: Config, wheels) -> None:
    enc = AlarmEncoder.from_config(ref_cfg)
    dec = AlarmDecoder(ref_cfg.alarm_db, ref_cfg.alarm)
    alarms = [WheelAlarm(*w) for w in wheels]
    for fid, data in enc.encode(alarms):
        assert len(data) == 8
        out = dec.decode(fid, data)
        assert out is not None
        for w, th in out.theta_hat.items():
            src = alarms[("FL", "FR", "RL", "RR").index(w)]
            assert out.states[w] == src.state and out.rules[w] == src.rule
            if not math.isfinite(src.theta_hat):
                assert th is None
            else:
                assert th is not None and 0.0 <= th <= 65.534
                assert th == pytest.approx(min(max(src.theta_hat, 0.0), 65.534), abs=5e-4)
            r = out.residual_rad_s[w]
            if not math.isfinite(src.residual_rad_s):
                assert r is None
            else:
                assert r is not None and -32.767 <= r <= 32.767


def test_poll_cyclic_and_on_change(ref_cfg: Config) -> None:
    enc = AlarmEncoder.from_config(ref_cfg)
    ok = [WheelAlarm(S.OK, Rule.NONE, 2.5, 0.0)] * 4
    assert len(enc.poll(ok, 0.0)) == 5  # first call sends
    assert enc.poll(ok, 0.05) == []
    assert len(enc.poll(ok, 0.1)) == 5  # 10 Hz
    fault = [*ok[:3], WheelAlarm(S.JUMP_FAULT, Rule.JUMP, 2.5, 3.0)]
    assert len(enc.poll(fault, 0.13)) == 5  # at once on change
    assert enc.poll(fault, 0.2) == []
    assert len(enc.poll(fault, 0.23)) == 5
    quiet = AlarmEncoder(ref_cfg.alarm_db, replace(ref_cfg.alarm, send_on_change=False))
    assert len(quiet.poll(ok, 0.0)) == 5
    assert quiet.poll(fault, 0.05) == []


def test_status_only_and_layout_problems(ref_cfg: Config, ref_db) -> None:
    enc = AlarmEncoder(ref_db, replace(ref_cfg.alarm, wheel_messages=()))
    assert [fid for fid, _ in enc.encode(WHEELS_IN)] == [0x6E0]
    assert layout_problems(ref_db, "TFD_STATUS", {"FL": "TFD_WHEEL_FL"}) == []
    probs = layout_problems(ref_db, "ABS_WHEEL_SPEEDS_F", {"FL": "TFD_WHEL_FL"})
    assert probs[0][0] == "status" and "lacks signal" in probs[0][1]
    assert probs[1][0] == "FL"
    assert probs[1][1].startswith(
        "no message 'TFD_WHEL_FL' in the alarm DBC; did you mean TFD_WHEEL_FL"
    )
    with pytest.raises(ValueError):
        AlarmEncoder(ref_db, replace(ref_cfg.alarm, status_message="NOPE"))


def test_alarm_dbc_loads_strictly() -> None:
    from canio_helpers import REF_DBC

    db = cantools.database.load_file(str(REF_DBC), strict=True)
    for m in db.messages:
        assert m.cycle_time in (10, 100), m.name
