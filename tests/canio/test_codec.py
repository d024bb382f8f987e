"""Codec: RX transcripts for the reference DBC, every rejection reason, filters, torque
summation, and the property that any payload either decodes within range or is rejected."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import cantools
import pytest
from canio_helpers import RAV4_DBC, REF_DBC, WRX_DBC, need, ref_frame
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tfdaemon.canio.codec import (
    REJECTION_REASONS,
    Codec,
    MessageLayout,
    speed_factor_m_s,
    speed_factor_rad_s,
)
from tfdaemon.config import Config, parse_config
from tfdaemon.core.types import WheelInputs
from tfdaemon.errors import ConfigError

R = 0.3  # wheel radius of the reference config [m]
KMH = 1 / (3.6 * R)  # km/h -> rad/s


def rejected(codec: Codec) -> dict[str, int]:
    return {k: v for k, v in codec.rejections.items() if v}


# --------------------------------------------------------------------------
# RX transcripts (reference DBC): bytes on the wire -> WheelInputs
# --------------------------------------------------------------------------

TRANSCRIPT = [
    # (t, id, bytes, omega FL..RR [rad/s] or None, torque FL..RR [N m] or None)
    (0.000, 0x1A0, "10 27 42 27 00 00 03 63", (100.0 * KMH, 100.5 * KMH, None, None), None),
    (0.001, 0x1A1, "F7 26 00 00 00 00 0F B7", (None, None, 99.75 * KMH, 0.0), None),
    (0.002, 0x1A2, "0B FE 60 09 00 00 00 00", None, (-250.5, 1200.0, None, None)),
    (0.003, 0x1A3, "00 00 FF FF 00 00 07 5A", None, (None, None, 0.0, -0.5)),
]


def _bitwise_crc8_j1850(data: bytes) -> int:
    """Independent bit-by-bit CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


@pytest.mark.parametrize("t, fid, hexdata, omega, torque", TRANSCRIPT)
def test_rx_transcript(ref_cfg: Config, t, fid, hexdata, omega, torque) -> None:
    data = bytes.fromhex(hexdata)
    # the frames are E2E-protected: CRC over data ID (low, high) + bytes 0..6
    assert _bitwise_crc8_j1850(bytes((fid & 0xFF, fid >> 8)) + data[:7]) == data[7]
    codec = Codec.from_config(ref_cfg)
    out = codec.decode(fid, data, t)
    assert isinstance(out, WheelInputs)
    assert out.t_s == t
    assert out.omega_rad_s == pytest.approx(omega or (None,) * 4, rel=1e-15)
    assert out.torque_nm == (torque or (None,) * 4)
    assert rejected(codec) == {}


def test_transcript_matches_cantools_encoding(ref_db: cantools.database.Database) -> None:
    """The transcript bytes are what the DBC encodes (TX side of the same transcript)."""
    assert ref_frame(
        ref_db, "ABS_WHEEL_SPEEDS_F", WHEEL_SPEED_FL=100.0, WHEEL_SPEED_FR=100.5, ABS_F_COUNTER=3
    ) == bytes.fromhex(TRANSCRIPT[0][2])
    assert ref_frame(
        ref_db, "WHEEL_TORQUES_F", WHEEL_TORQUE_FL=-250.5, WHEEL_TORQUE_FR=1200.0
    ) == bytes.fromhex(TRANSCRIPT[2][2])


def test_mapped_ids_and_filters(ref_cfg: Config) -> None:
    codec = Codec.from_config(ref_cfg)
    assert codec.mapped_ids == {0x1A0, 0x1A1, 0x1A2, 0x1A3}
    assert codec.can_filters() == [
        {"can_id": i, "can_mask": 0x7FF, "extended": False} for i in (0x1A0, 0x1A1, 0x1A2, 0x1A3)
    ]


def test_unit_factors() -> None:
    assert speed_factor_rad_s("rad/s", 0.3) == 1.0
    assert speed_factor_rad_s("rpm", 0.3) == pytest.approx(2 * math.pi / 60)
    assert speed_factor_rad_s("km/h", 0.3) == pytest.approx(1 / 1.08)
    assert speed_factor_rad_s("m/s", 0.25) == 4.0
    assert speed_factor_m_s("km/h", 0.3) == 1 / 3.6
    assert speed_factor_m_s("rad/s", 0.3) == 0.3
    with pytest.raises(ValueError):
        speed_factor_rad_s("mph", 0.3)


# --------------------------------------------------------------------------
# Every rejection reason, from a crafted frame
# --------------------------------------------------------------------------


def _speeds_f(db: cantools.database.Database, counter: int, fl: float = 50.0, **kw) -> bytes:
    return ref_frame(
        db,
        "ABS_WHEEL_SPEEDS_F",
        WHEEL_SPEED_FL=fl,
        WHEEL_SPEED_FR=50.0,
        ABS_F_COUNTER=counter,
        **kw,
    )


@pytest.fixture
def codec(ref_cfg: Config) -> Codec:
    return Codec.from_config(ref_cfg)


def test_all_reasons_present_at_zero(codec: Codec) -> None:
    assert set(codec.rejections) == set(REJECTION_REASONS)
    assert sum(codec.rejections.values()) == 0


def test_error_and_remote_frames(codec: Codec, ref_db) -> None:
    good = _speeds_f(ref_db, 0)
    assert codec.decode(0x1A0, good, 0.0, is_error=True) is None
    assert codec.decode(0x1A0, b"", 0.0, is_remote=True) is None
    assert rejected(codec) == {"error_frame": 1, "remote_frame": 1}


def test_fd_mismatch(codec: Codec, ref_db) -> None:
    assert codec.decode(0x1A0, _speeds_f(ref_db, 0), 0.0, is_fd=True) is None
    assert rejected(codec) == {"fd_mismatch": 1}


def test_bad_dlc_short_frame(codec: Codec, ref_db) -> None:
    assert codec.decode(0x1A0, _speeds_f(ref_db, 0)[:7], 0.0) is None
    assert rejected(codec) == {"bad_dlc": 1}
    # longer than the DBC length is fine (the excess is ignored)
    assert codec.decode(0x1A0, _speeds_f(ref_db, 1) + b"\x00", 0.01) is not None


def test_decode_error_on_undecodable_data(codec: Codec) -> None:
    assert codec.decode(0x1A0, [300] * 8, 0.0) is None  # type: ignore[arg-type]
    assert rejected(codec) == {"decode_error": 1}


def test_checksum(codec: Codec, ref_db) -> None:
    bad = bytearray(_speeds_f(ref_db, 0))
    bad[0] ^= 0x01  # one bit flipped on the wire
    assert codec.decode(0x1A0, bytes(bad), 0.0) is None
    assert rejected(codec) == {"checksum": 1}
    # a rejected frame does not consume the counter: counter 0 is still the first frame
    assert codec.decode(0x1A0, _speeds_f(ref_db, 0), 0.01) is not None


def test_counter_repeated_and_skipped(codec: Codec, ref_db) -> None:
    assert codec.decode(0x1A0, _speeds_f(ref_db, 14), 0.00) is not None  # first: accepted
    assert codec.decode(0x1A0, _speeds_f(ref_db, 15), 0.01) is not None
    assert codec.decode(0x1A0, _speeds_f(ref_db, 0), 0.02) is not None  # wraps 15 -> 0
    assert codec.decode(0x1A0, _speeds_f(ref_db, 0), 0.03) is None  # repeated (stale)
    assert codec.decode(0x1A0, _speeds_f(ref_db, 2), 0.04) is None  # skipped 1 (lost)
    assert codec.decode(0x1A0, _speeds_f(ref_db, 3), 0.05) is not None  # resynchronised
    assert rejected(codec) == {"counter": 2}


def test_sna_rejects_only_that_wheel(codec: Codec, ref_db) -> None:
    msg = ref_db.get_message_by_name("ABS_WHEEL_SPEEDS_F")
    data = bytearray(
        msg.encode(
            {"WHEEL_SPEED_FL": 0, "WHEEL_SPEED_FR": 36.0, "ABS_F_COUNTER": 0, "ABS_F_CRC": 0}
        )
    )
    data[0:2] = b"\xff\xff"  # FL = SNA
    from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

    data[7] = crc8_sae_j1850_data_id(0x1A0, bytes(data), 7)
    out = codec.decode(0x1A0, bytes(data), 0.0)
    assert out is not None
    assert out.omega_rad_s[0] is None
    assert out.omega_rad_s[1] == pytest.approx(36.0 * KMH)
    # the frame was used (for FR): its SNA value is a value rejection, not a frame one
    assert rejected(codec) == {}
    assert dict(codec.value_rejections) == {"sna": 1}
    data[2:4] = b"\xff\xff"  # FR = SNA too: nothing usable, the frame is rejected once
    data[6] = (data[6] & 0xF0) | 1  # next counter value
    data[7] = crc8_sae_j1850_data_id(0x1A0, bytes(data), 7)
    assert codec.decode(0x1A0, bytes(data), 0.01) is None
    assert rejected(codec) == {"sna": 1}
    assert dict(codec.value_rejections) == {"sna": 3}


def test_sna_signed_torque_from_val_table(codec: Codec, ref_db) -> None:
    msg = ref_db.get_message_by_name("WHEEL_TORQUES_F")
    data = bytearray(
        msg.encode({"WHEEL_TORQUE_FL": 0, "WHEEL_TORQUE_FR": 0, "TRQ_F_COUNTER": 0, "TRQ_F_CRC": 0})
    )
    data[0:4] = b"\x00\x80\x00\x80"  # both raw -32768 = SNA (VAL_ ... "SNA")
    from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

    data[7] = crc8_sae_j1850_data_id(0x1A2, bytes(data), 7)
    assert codec.decode(0x1A2, bytes(data), 0.0) is None  # nothing usable left
    assert rejected(codec) == {"sna": 1}  # one frame rejected ...
    assert dict(codec.value_rejections) == {"sna": 2}  # ... for two SNA values


def test_out_of_range(codec: Codec, ref_db) -> None:
    # 500.01 km/h: inside 16 bits, outside the DBC range [0|500]
    msg = ref_db.get_message_by_name("ABS_WHEEL_SPEEDS_F")
    data = bytearray(
        msg.encode({"WHEEL_SPEED_FL": 0, "WHEEL_SPEED_FR": 0, "ABS_F_COUNTER": 0, "ABS_F_CRC": 0})
    )
    data[0:2] = (50001).to_bytes(2, "little")
    from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

    data[7] = crc8_sae_j1850_data_id(0x1A0, bytes(data), 7)
    out = codec.decode(0x1A0, bytes(data), 0.0)
    assert out is not None and out.omega_rad_s[:2] == (None, 0.0)
    assert rejected(codec) == {}  # the frame was used for FR
    assert dict(codec.value_rejections) == {"out_of_range": 1}


def test_timeout_and_recovery(codec: Codec, ref_db) -> None:
    assert codec.check_timeouts(0.0) == []  # starts the clock for messages never seen
    assert codec.decode(0x1A0, _speeds_f(ref_db, 5), 0.0) is not None
    # 5 periods of 10 ms: 0.05 s
    assert codec.check_timeouts(0.04) == []
    timed = codec.check_timeouts(0.051)
    assert set(timed) == {
        "ABS_WHEEL_SPEEDS_F",
        "ABS_WHEEL_SPEEDS_R",
        "WHEEL_TORQUES_F",
        "WHEEL_TORQUES_R",
    }
    assert codec.check_timeouts(0.2) == []  # reported once per event
    assert codec.timed_out == set(timed)
    assert rejected(codec) == {"timeout": 4}
    # after a timeout the first frame is accepted whatever its counter
    assert codec.decode(0x1A0, _speeds_f(ref_db, 11), 0.3) is not None
    assert "ABS_WHEEL_SPEEDS_F" not in codec.timed_out
    assert rejected(codec) == {"timeout": 4}


def test_unmapped_is_not_a_rejection(codec: Codec) -> None:
    assert codec.decode(0x123, b"\x00" * 8, 0.0) is None
    assert codec.decode(0x1A0, b"\x00" * 8, 0.0, is_extended=True) is None  # other ID space
    assert codec.unmapped == 2
    assert sum(codec.rejections.values()) == 0


# --------------------------------------------------------------------------
# Synthetic DBCs: extended IDs, big endian, float signals, torque summation
# --------------------------------------------------------------------------

SYNTH_DBC = """VERSION ""
NS_ :
BS_:
BU_: ECU
BO_ 2566834433 EXT_SPEEDS: 8 ECU
 SG_ W_FL : 7|16@0+ (0.1,0) [0|0] "rad/s" ECU
 SG_ W_FR : 23|16@0+ (0.1,0) [0|0] "rad/s" ECU
 SG_ W_RL : 39|16@0+ (0.1,0) [0|0] "rad/s" ECU
 SG_ W_RR : 55|16@0+ (0.1,0) [0|0] "rad/s" ECU
BO_ 256 BRAKE: 8 ECU
 SG_ PRESSURE : 0|16@1+ (0.1,0) [0|250] "bar" ECU
BO_ 257 ENGINE: 8 ECU
 SG_ ENGINE_TQ : 0|16@1- (1,0) [-1000|1000] "Nm" ECU
 SG_ ETC : 16|32@1- (1,0) [-100|100] "Nm" ECU
BO_ 258 FLOATS: 8 ECU
 SG_ F_FL : 0|32@1- (1,0) [-500|500] "rpm" ECU
SIG_VALTYPE_ 258 F_FL : 1;
SIG_VALTYPE_ 257 ETC : 1;
"""


def _synth(tmp_path: Path, signals_yaml: str) -> Config:
    (tmp_path / "synth.dbc").write_text(SYNTH_DBC)
    text = f"dbc: synth.dbc\nalarm: {{enabled: false}}\nsignals:\n{signals_yaml}"
    return parse_config(text, base_dir=tmp_path)


def test_extended_id_big_endian_and_filters(tmp_path: Path) -> None:
    cfg = _synth(
        tmp_path,
        """  speed:
    FL: {message: EXT_SPEEDS, signal: W_FL}
    RR: {message: EXT_SPEEDS, signal: W_RR}
  torque: none
""",
    )
    codec = Codec.from_config(cfg)
    fid = 2566834433 & 0x1FFFFFFF
    assert codec.can_filters() == [{"can_id": fid, "can_mask": 0x1FFFFFFF, "extended": True}]
    data = bytes.fromhex("0064 0000 0000 01F4".replace(" ", ""))  # FL 10.0, RR 50.0 rad/s
    assert codec.decode(fid, data, 1.0) is None  # a standard frame with that ID: unmapped
    out = codec.decode(fid, data, 1.0, is_extended=True)
    assert out is not None
    assert out.omega_rad_s == (10.0, None, None, 50.0)
    assert out.torque_nm == (0.0, None, None, 0.0)  # torque: none -> 0 N m with each speed


def test_float_signal_and_nan_is_decode_error(tmp_path: Path) -> None:
    cfg = _synth(tmp_path, "  speed:\n    FL: {message: FLOATS, signal: F_FL}\n  torque: none\n")
    codec = Codec.from_config(cfg)
    out = codec.decode(258, struct.pack("<f", 60.0) + bytes(4), 0.0)
    assert out is not None and out.omega_rad_s[0] == pytest.approx(2 * math.pi)
    assert codec.decode(258, struct.pack("<f", math.nan) + bytes(4), 0.0) is None
    assert codec.decode(258, struct.pack("<f", 600.0) + bytes(4), 0.0) is None
    assert rejected(codec) == {"decode_error": 1, "out_of_range": 1}


def test_torque_summed_across_messages(tmp_path: Path) -> None:
    cfg = _synth(
        tmp_path,
        """  speed:
    FL: {message: EXT_SPEEDS, signal: W_FL}
  torque:
    FL: {message: BRAKE, signal: PRESSURE, scale: 20}
    sources:
      - {message: ENGINE, signal: ENGINE_TQ, gain: -2.0, wheels: [FL, FR]}
""",
    )
    codec = Codec.from_config(cfg)
    brake = (500).to_bytes(2, "little") + bytes(6)  # 50 bar -> 1000 N m
    engine = (100).to_bytes(2, "little", signed=True) + bytes(6)  # 100 N m -> -200 each
    assert codec.decode(256, brake, 0.0) is None  # FL waits for the engine part
    assert sum(codec.rejections.values()) == 0  # waiting is not a rejection
    assert codec.held == 1 and codec.unmapped == 0  # but the frame is accounted for
    out = codec.decode(257, engine, 0.01)
    assert out is not None and out.torque_nm == (800.0, -200.0, None, None)
    out = codec.decode(256, (0).to_bytes(2, "little") + bytes(6), 0.02)
    assert out is not None and out.torque_nm == (-200.0, None, None, None)
    assert codec.held == 1 and codec.accepted == 2  # read 3 = used 2 + held 1


RATIO_SIGNALS = """  speed:
    FL: {message: EXT_SPEEDS, signal: W_FL}
    FR: {message: EXT_SPEEDS, signal: W_FR}
  torque:
    sources:
      - {message: ENGINE, signal: ENGINE_TQ, gain: -0.5, wheels: [FL, FR],
         ratio: {message: FLOATS, signal: F_FL}}
"""


def _speeds(w_rad_s: float) -> bytes:
    raw = round(w_rad_s * 10)
    return raw.to_bytes(2, "big") * 2 + bytes(4)


def test_a_measured_drive_ratio_multiplies_the_engine_torque(tmp_path: Path) -> None:
    """``ratio``: the engine speed (F_FL, rpm by its DBC unit) over the mean latest speed
    of the source's wheels. 450 rpm = 47.12 rad/s over 10 rad/s is a ratio of 4.712, so
    100 N m of engine torque gives -0.5 * 100 * 4.712 on each front wheel. Before the
    first engine speed the torque is not known (the frame is held); wheels below 1 rad/s,
    or a ratio below 1 (an open clutch), give 0 N m and are counted."""
    cfg = _synth(tmp_path, RATIO_SIGNALS)
    (src,) = cfg.signals.torque
    assert src.ratio is not None and src.ratio.unit == "rpm"
    assert set(cfg.signals.messages) == {"EXT_SPEEDS", "ENGINE", "FLOATS"}
    codec = Codec.from_config(cfg)
    fid = 2566834433 & 0x1FFFFFFF
    engine = (100).to_bytes(2, "little", signed=True) + bytes(6)
    assert codec.decode(257, engine, 0.0) is None and codec.held == 1  # no ratio yet
    out = codec.decode(fid, _speeds(10.0), 0.01, is_extended=True)
    assert out is not None and out.omega_rad_s[:2] == (10.0, 10.0)
    assert codec.decode(258, struct.pack("<f", 450.0) + bytes(4), 0.02) is None
    assert codec.held == 2  # the engine speed alone waits for a torque frame
    out = codec.decode(257, engine, 0.03)
    ratio = 450.0 * 2.0 * math.pi / 60.0 / 10.0
    assert out is not None and out.torque_nm[:2] == pytest.approx(
        (-0.5 * 100 * ratio, -0.5 * 100 * ratio), rel=1e-12)
    assert codec.ratio_dropped == 0
    codec.decode(fid, _speeds(0.5), 0.04, is_extended=True)  # below 1 rad/s
    out = codec.decode(257, engine, 0.05)
    assert out is not None and out.torque_nm[:2] == (0.0, 0.0) and codec.ratio_dropped == 2
    codec.decode(fid, _speeds(100.0), 0.06, is_extended=True)  # ratio 0.47: no gear
    out = codec.decode(257, engine, 0.07)
    assert out is not None and out.torque_nm[:2] == (0.0, 0.0) and codec.ratio_dropped == 4
    assert sum(codec.rejections.values()) == 0


def test_a_torque_given_in_percent_of_a_reference_torque(tmp_path: Path) -> None:
    """``percent_of_nm``: ENGINE_TQ read as a percentage of 250 N m; 40 % on two wheels
    with gain -0.5 is -0.5 * 0.40 * 250 = -50 N m each. A reference of 0 is an error."""
    text = RATIO_SIGNALS.replace(",\n         ratio: {message: FLOATS, signal: F_FL}",
                                 ", percent_of_nm: 250")
    cfg = _synth(tmp_path, text)
    codec = Codec.from_config(cfg)
    out = codec.decode(257, (40).to_bytes(2, "little", signed=True) + bytes(6), 0.0)
    assert out is not None and out.torque_nm[:2] == (-50.0, -50.0)
    with pytest.raises(ConfigError) as err:
        _synth(tmp_path, text.replace("percent_of_nm: 250", "percent_of_nm: 0"))
    assert any("percent_of_nm" in p and "must be > 0" in p for p in err.value.problems)


@pytest.mark.parametrize(("ratio", "message"), [
    ("{message: FLOATS, signal: F_FL, unit: kph}", "unit 'kph' is not one of rpm, rad/s"),
    ("{message: ENGINE, signal: ETC}", "missing, and the DBC unit 'Nm' of ETC is not one"),
    ("{message: FLOATS, signal: NOPE}", "NOPE"),
])
def test_a_bad_ratio_is_a_config_error(tmp_path: Path, ratio: str, message: str) -> None:
    text = RATIO_SIGNALS.replace("{message: FLOATS, signal: F_FL}", ratio)
    with pytest.raises(ConfigError) as err:
        _synth(tmp_path, text)
    assert any("signals.torque.sources[0].ratio" in p and message in p
               for p in err.value.problems), err.value.problems


# --------------------------------------------------------------------------
# Property tests
# --------------------------------------------------------------------------


def _all_dbcs() -> list[tuple[str, cantools.database.Database]]:
    out = [("tfdaemon", cantools.database.load_file(str(REF_DBC)))]
    if RAV4_DBC.exists():
        out.append(("rav4", cantools.database.load_file(str(RAV4_DBC), strict=False)))
    if WRX_DBC.exists():
        out.append(("wrx", cantools.database.load_file(str(WRX_DBC))))
    return out


def _cantools_decodes(msg) -> bool:
    try:
        msg.decode(bytes(msg.length))
    except cantools.database.DecodeError:
        return False  # overlapping signals (the RAV4's PCS_HUD): cantools cannot decode
    return True


_MESSAGES = [
    (dbname, m)
    for dbname, db in _all_dbcs()
    for m in db.messages
    if not m.is_multiplexed() and _cantools_decodes(m)
]


@pytest.mark.parametrize(
    "msg", [m for _, m in _MESSAGES], ids=[f"{d}:{m.name}" for d, m in _MESSAGES]
)
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_compiled_extraction_equals_cantools(msg, data) -> None:
    """Our shift/mask decoder equals cantools on random payloads, raw and scaled, for
    every signal of every message of the three DBCs."""
    payload = data.draw(st.binary(min_size=msg.length, max_size=msg.length))
    layout = MessageLayout(msg)
    ours_raw = layout.decode_raw(payload)
    theirs_raw = msg.decode(payload, decode_choices=False, scaling=False)
    assert ours_raw.keys() == theirs_raw.keys()
    for name, v in theirs_raw.items():
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(ours_raw[name])
        else:
            assert ours_raw[name] == v, name
    theirs = msg.decode(payload, decode_choices=False, scaling=True)
    ours = layout.decode(payload)
    for name, v in theirs.items():
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(ours[name])
        else:
            assert ours[name] == v, name


def _check_any_payload(cfg: Config, fid: int, payload: bytes, t: float, codec: Codec) -> None:
    before = sum(codec.rejections.values())
    held = codec.held
    out = codec.decode(fid, payload, t)
    after = sum(codec.rejections.values())
    r = cfg.vehicle.wheel_radius_m
    by_name = {m.name: m for m in cfg.db.messages}
    if out is None:
        # rejected, and counted; or held (a torque part, or the engine speed of a
        # measured drive ratio, waiting for the frames it combines with)
        assert after > before or codec.held == held + 1
        return
    # every value it passes on lies within its signal's DBC range
    for s in cfg.signals.speed:
        i = ("FL", "FR", "RL", "RR").index(s.wheel)
        sig = by_name[s.message].get_signal_by_name(s.signal)
        w = out.omega_rad_s[i]
        if w is None or by_name[s.message].frame_id != fid:
            continue
        k = speed_factor_rad_s(s.unit, r)
        assert math.isfinite(w)
        if sig.minimum is not None:
            assert w >= sig.minimum * k - 1e-9
        if sig.maximum is not None:
            assert w <= sig.maximum * k + 1e-9
    for tq in out.torque_nm:
        assert tq is None or math.isfinite(tq)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from([0x1A0, 0x1A1, 0x1A2, 0x1A3]),
    st.binary(min_size=8, max_size=8),
    st.booleans(),
)
def test_any_payload_decodes_in_range_or_is_rejected(ref_cfg: Config, fid, payload, fix_crc):
    codec = Codec.from_config(ref_cfg)
    if fix_crc:  # make most frames pass integrity so the value checks get exercised
        from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

        payload = payload[:7] + bytes([crc8_sae_j1850_data_id(fid, payload, 7)])
    _check_any_payload(ref_cfg, fid, payload, 0.0, codec)
    if fix_crc:
        out = codec.decode(fid, payload, 0.01)  # same counter again: stale
        assert out is None and codec.rejections["counter"] == 1


@pytest.mark.parametrize("which", ["rav4", "wrx"])
@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_any_payload_real_dbcs(request, which, data) -> None:
    need(RAV4_DBC if which == "rav4" else WRX_DBC)
    cfg: Config = request.getfixturevalue(f"{which}_cfg")
    codec = Codec.from_config(cfg)
    fid = data.draw(st.sampled_from(sorted(codec.mapped_ids)))
    payload = data.draw(st.binary(min_size=8, max_size=8))
    _check_any_payload(cfg, fid, payload, 0.0, codec)


# --------------------------------------------------------------------------
# Issue 20: a message the DBC flags CAN FD whose frames arrive as classic frames
# --------------------------------------------------------------------------

#: opendbc's Ford DBCs flag every message CAN FD (VFrameFormat 14, StandardCAN_FD), also
#: 8-byte ones whose frames are classic on the car's bus.
FD_FLAGGED_DBC = (Path(__file__).resolve().parents[1] / "files" / "dbc"
                  / "ford-fd-flagged-8-byte.dbc").read_text()

FD_FLAGGED_SPEEDS = """  speed:
    FL: {message: WheelSpeed, signal: WhlFl_W_Meas}
    FR: {message: WheelSpeed, signal: WhlFr_W_Meas}
    RL: {message: WheelSpeed, signal: WhlRl_W_Meas}
    RR: {message: WheelSpeed, signal: WhlRr_W_Meas}
  torque: none
"""


def _fd_flagged(tmp_path: Path, extra: str = "", top: str = "") -> Config:
    (tmp_path / "ford.dbc").write_text(FD_FLAGGED_DBC)
    text = f"dbc: ford.dbc\nalarm: {{enabled: false}}\n{top}signals:\n{FD_FLAGGED_SPEEDS}{extra}"
    return parse_config(text, base_dir=tmp_path)


def test_fd_flagged_message_is_decoded_from_classic_frames_with_one_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = _fd_flagged(tmp_path)  # bus.fd false: not an error
    assert cfg.db.get_message_by_name("WheelSpeed").is_fd
    assert any("the DBC flags WheelSpeed CAN FD, but it is 8 bytes long" in w
               for w in cfg.warnings), cfg.warnings
    codec = Codec.from_config(cfg)
    data = bytes.fromhex("03E8 07D0 0BB8 0FA0".replace(" ", ""))  # 10, 20, 30, 40 rad/s
    with caplog.at_level("WARNING", logger="tfdaemon.canio.codec"):
        outs = [codec.decode(0x42D, data, 0.01 * k) for k in range(5)]  # classic frames
    assert all(o is not None and o.omega_rad_s == pytest.approx((10.0, 20.0, 30.0, 40.0))
               for o in outs), outs
    assert rejected(codec) == {}
    assert codec.fd_as_classic == {"WheelSpeed": 5}
    warned = [r for r in caplog.records if "flagged CAN FD in the DBC" in r.getMessage()]
    assert len(warned) == 1, [r.getMessage() for r in caplog.records]
    assert "WheelSpeed" in warned[0].getMessage()
    # real FD frames of it are decoded too (and are not counted as classic)
    assert codec.decode(0x42D, data, 1.0, is_fd=True) is not None
    assert codec.fd_as_classic == {"WheelSpeed": 5}
    # a classic frame rejected whole (every speed all ones: not available) was not
    # decoded: it is a rejection, not one more classic frame decoded
    assert codec.decode(0x42D, b"\xff" * 8, 1.01) is None
    assert rejected(codec) == {"sna": 1}
    assert codec.fd_as_classic == {"WheelSpeed": 5}


def test_frame_format_says_which_frames_are_decoded(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = bytes.fromhex("03E8 07D0 0BB8 0FA0".replace(" ", ""))
    cfg = _fd_flagged(tmp_path, "  integrity:\n    WheelSpeed: {frame_format: classic}\n")
    assert not any("WheelSpeed" in w for w in cfg.warnings), cfg.warnings
    codec = Codec.from_config(cfg)
    with caplog.at_level("WARNING", logger="tfdaemon.canio.codec"):
        assert codec.decode(0x42D, data, 0.0) is not None
    assert not [r for r in caplog.records if "flagged CAN FD" in r.getMessage()]
    assert codec.fd_as_classic == {}
    assert codec.decode(0x42D, data, 0.01, is_fd=True) is None
    assert rejected(codec) == {"fd_mismatch": 1}

    cfg = _fd_flagged(
        tmp_path, "  integrity:\n    WheelSpeed: {frame_format: fd}\n", top="bus: {fd: true}\n"
    )
    codec = Codec.from_config(cfg)
    assert codec.decode(0x42D, data, 0.0, is_fd=True) is not None
    assert codec.decode(0x42D, data, 0.01) is None
    assert rejected(codec) == {"fd_mismatch": 1}
