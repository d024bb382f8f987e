"""Hypothesis properties of the codec and the engine.

* Codec: any 0..64-byte payload on each mapped ID of the reference config (classic or
  FD, any counter state) either decodes to values inside the DBC ranges (speeds 0..500
  km/h, torques -10000..10000 N m, all finite) or is rejected; every dropped frame and
  every dropped value is counted under one reason, and ``decode`` never raises.
* Engine: arbitrary WheelInputs (finite or not, None, huge) at any dt pattern
  (repeated, backwards, tiny, hours-long gaps, NaN times) never raise and never give a
  NaN/inf theta_hat or residual (snapshots and events), theta_hat stays in its
  projection bounds.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tfdaemon.canio.codec import Codec

from .conftest import MAPPED_IDS, SPEED_IDS, ref_payload

OMEGA_MAX = 500.0 / 3.6 / 0.3  # 500 km/h at r = 0.3 m [rad/s]
SETTINGS = settings(max_examples=200, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])
#: the engine streams are costly to generate (up to 60 inputs of 9 draws each)
ENGINE_SETTINGS = settings(SETTINGS, max_examples=50)


@st.composite
def payloads(draw):
    fid = draw(st.sampled_from(MAPPED_IDS))
    kind = draw(st.sampled_from(("random", "valid_crc")))
    if kind == "random":
        data = draw(st.binary(min_size=0, max_size=64))
    else:  # a correct CRC, so the value checks are reached
        a = draw(st.integers(0, 0xFFFF))
        b = draw(st.integers(0, 0xFFFF))
        data = ref_payload(fid, a, b, draw(st.integers(0, 15))) + draw(
            st.binary(max_size=56))
    return fid, data, draw(st.booleans()), draw(st.booleans())


@SETTINGS
@given(frames=st.lists(payloads(), min_size=1, max_size=8))
def test_codec_decodes_within_dbc_ranges_or_counts_a_rejection(cfg, frames) -> None:
    codec = Codec.from_config(cfg)

    def total() -> int:  # frame rejections, per-value rejections (if kept apart), unmapped
        vals = getattr(codec, "value_rejections", None)
        return sum(codec.rejections.values()) + codec.unmapped + (
            sum(vals.values()) if vals is not None else 0)

    for k, (fid, data, fd, ext) in enumerate(frames):
        before = total()
        inp = codec.decode(fid, data, 0.01 * k, is_fd=fd and k % 2 == 0,
                           is_extended=ext and k % 3 == 0)
        counted = total() - before
        wheels = (0, 1) if fid in (0x1A0, 0x1A2) else (2, 3)
        if inp is None:
            assert counted >= 1, (fid, data)
            continue
        assert inp.t_s == 0.01 * k
        if fid in SPEED_IDS:
            vals = [inp.omega_rad_s[w] for w in wheels]
            for v in vals:
                assert v is None or (math.isfinite(v) and 0.0 <= v <= OMEGA_MAX + 1e-9), v
            assert all(inp.omega_rad_s[w] is None for w in range(4) if w not in wheels)
        else:
            vals = [inp.torque_nm[w] for w in wheels]
            for v in vals:
                assert v is None or (math.isfinite(v) and -10000.0 <= v <= 10000.0), v
        # one counted rejection (sna / out_of_range) per value that was dropped
        assert counted == sum(v is None for v in vals)
        assert any(v is not None for v in vals)


def _floats():
    return st.one_of(
        st.none(),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-400.0, 400.0),
        st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324]),
    )


_DT = st.one_of(
    st.just(0.01),
    st.floats(0.0, 0.05),
    st.sampled_from([0.0, -0.003, -0.4, -1.0, -3600.0, 1e-9, 0.4999, 0.5001, 3600.0,
                     7200.5, 1e6, math.nan, math.inf, -math.inf]),
    st.floats(-10.0, 10000.0),
)


@st.composite
def input_streams(draw):
    from tfdaemon.core.types import WheelInputs

    n = draw(st.integers(1, 60))
    t = draw(st.sampled_from([0.0, 1e9, -5.0, 1.7e9]))
    out = []
    for _ in range(n):
        dt = draw(_DT)
        t_frame = t + dt if math.isfinite(dt) else dt
        if math.isfinite(t_frame):
            t = t_frame
        om = tuple(draw(_floats()) for _ in range(4))
        tq = tuple(draw(_floats()) for _ in range(4))
        out.append(WheelInputs(t_frame, om, tq))
    return out


def _check_engine(eng, events) -> None:
    m = eng.model
    for ev in events:
        assert math.isfinite(ev.theta_hat) and math.isfinite(ev.residual_rad_s), ev
    for i in range(4):
        s = eng.snapshot(i)
        assert math.isfinite(s.theta_hat), (i, s)
        assert math.isfinite(s.residual_rad_s), (i, s)
        assert math.isfinite(s.slip_m_s), (i, s)
        assert m.theta_min - 1e-12 <= s.theta_hat <= m.theta_max + 1e-12, (i, s)


@ENGINE_SETTINGS
@given(stream=input_streams(), tick=st.booleans())
def test_engine_never_raises_nor_produces_nan(new_engine, stream, tick) -> None:
    eng = new_engine()
    for inp in stream:
        events = eng.on_inputs(inp)
        if tick:
            events += eng.tick(inp.t_s)
        _check_engine(eng, events)


@ENGINE_SETTINGS
@given(stream=input_streams())
def test_engine_with_plausible_speeds_and_wild_times_stays_finite(new_engine, stream) -> None:
    """Physically plausible, consistent speeds (a car at 20 m/s), wild times and torques."""
    from tfdaemon.core.types import WheelInputs

    eng = new_engine()
    for k, inp in enumerate(stream):
        om = tuple(66.7 + (k % 5) * (0.5 if i == 0 else 0.0) for i in range(4))
        events = eng.on_inputs(WheelInputs(inp.t_s, om, inp.torque_nm))
        events += eng.tick(inp.t_s)
        _check_engine(eng, events)
