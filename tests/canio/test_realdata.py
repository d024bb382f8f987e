"""Real vehicles through the codec: the RAV4 highway log against comma's ground truth and
the WRX log's wheel speeds; skipped where ../shared/realdata is absent."""

from __future__ import annotations

import numpy as np
from canio_helpers import RAV4, RAV4_LOG, WRX_LOG, need, read_candump

from tfdaemon.canio.codec import Codec
from tfdaemon.config import Config


def test_rav4_wheel_speeds_match_ground_truth(rav4_cfg: Config) -> None:
    gt_dir = need(RAV4 / "ground-truth-wheel-speed")
    gt_t = np.load(gt_dir / "t.npy")
    gt_v = np.load(gt_dir / "value.npy")  # m/s, columns FL, FR, RL, RR
    codec = Codec.from_config(rav4_cfg)
    t, direct, via_omega = [], [], []
    r = rav4_cfg.vehicle.wheel_radius_m
    for ts, fid, data in read_candump(need(RAV4_LOG)):
        if fid != 0xAA:
            continue
        direct.append(codec.ground_speeds_m_s(fid, data))
        out = codec.decode(fid, data, ts)
        assert out is not None
        t.append(out.t_s)
        via_omega.append([w * r for w in out.omega_rad_s])
    assert len(t) == len(gt_t) == 4974
    assert np.abs(np.array(t) - gt_t).max() < 1e-6  # candump keeps microseconds
    err_direct = np.abs(np.array(direct, dtype=float) - gt_v).max()
    err_omega = np.abs(np.array(via_omega) - gt_v).max()
    assert err_direct <= 1e-9
    assert err_omega <= 1e-9
    assert sum(codec.rejections.values()) == 0


def test_rav4_whole_log_no_rejections_or_timeouts(rav4_cfg: Config) -> None:
    codec = Codec.from_config(rav4_cfg)
    n_torque = 0
    timeouts: list[str] = []
    for ts, fid, data in read_candump(need(RAV4_LOG)):
        out = codec.decode(fid, data, ts)
        timeouts += codec.check_timeouts(ts)
        if out is not None and out.torque_nm[0] is not None and fid == 0x2C1:
            n_torque += 1
            assert -1000 < out.torque_nm[0] < 100  # highway: driving (negative), some coast
            assert out.torque_nm[:2] == (out.torque_nm[0], out.torque_nm[0])
    # the Toyota checksum holds on every GAS_PEDAL frame (1890); the first arrives
    # before the first ENGINE_RPM frame, so its drive ratio is not known yet (held)
    assert n_torque == 1889 and codec.held >= 1
    assert timeouts == []
    assert sum(codec.rejections.values()) == 0
    assert codec.unmapped > 0  # the other IDs of the bus (no kernel filter here)


def test_wrx_wheel_speeds_plausible(wrx_cfg: Config) -> None:
    codec = Codec.from_config(wrx_cfg)
    kmh = []
    for ts, fid, data in read_candump(need(WRX_LOG)):
        if fid not in codec.mapped_ids:
            continue
        out = codec.decode(fid, data, ts)
        assert out is not None
        assert out.torque_nm == (0.0, 0.0, 0.0, 0.0)  # torque: none
        kmh.append([w * wrx_cfg.vehicle.wheel_radius_m * 3.6 for w in out.omega_rad_s])
    v = np.array(kmh)
    assert len(v) == 1046
    assert 21.6 < v.min() < 21.8 and 94.1 < v.max() < 94.3
    assert sum(codec.rejections.values()) == 0
