"""The real RAV4 and WRX logs replayed through the daemon's pipeline.

They must replay with no exception, every frame accounted for (used, rejected by
reason, unmapped, or on another channel), plausible theta_hat, and states that are
honest about excitation: a healthy car on a highway is not a fault. Read from
../shared/realdata/ (skipped with the reason where it is absent).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tfdaemon.app import build_engine
from tfdaemon.canio.codec import Codec
from tfdaemon.config import load_config
from tfdaemon.replay import replay_log

REPO = Path(__file__).resolve().parents[2]
REAL = REPO.parent / "shared" / "realdata"

CARS = {
    "rav4": ("toyota-rav4", "toyota_new_mc_pt_generated.dbc", "rav4-highway-seg40.candump.log"),
    "wrx": ("subaru-wrx", "subaru_outback_2015_generated.dbc", "wrx-allgears.candump.log"),
}


@pytest.mark.parametrize("car", sorted(CARS))
def test_real_log_replays_honestly(car: str) -> None:
    folder, dbc, log = CARS[car]
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    cfg = load_config(REPO / "config" / f"{car}.yaml", overrides={"dbc": str(REAL / folder / dbc)})
    eng, _ = build_engine(cfg)
    res = replay_log(log_path, Codec.from_config(cfg), eng, channel=cfg.bus.channel)
    s = res.summary
    rejected = sum(s["frames_rejected"].values())
    assert s["frames_read"] == (
        s["frames_used"] + rejected + s["frames_unmapped"] + s["frames_held"]
        + s["frames_other_channel"]
    ), s
    assert s["lines_skipped"] == {} or set(s["lines_skipped"]) <= {"comment", "blank"}
    assert min(s["wheel_samples"].values()) > 500
    # A healthy car: no alarm, and no wheel judged OK without slipping against the others.
    assert all(a["jump"] == 0 and a["shift"] == 0 for a in s["alarms"].values()), s["alarms"]
    assert set(s["final_states"].values()) <= {"UNOBSERVABLE", "OK"}
    for th in s["final_theta_hat"].values():
        assert cfg.band.low <= th <= cfg.band.high
    if car == "rav4":  # a highway: the wheels rarely slip against each other (two brief
        # differences over 0.5 m/s: 7 short excited moments in 60 s), so adaptation
        # barely moves theta_hat; but the driven front wheels carry up to 0.55 of
        # friction with the measured drive ratio, and the rolling-grip bound (theta <=
        # mu_s / |x1|, with the observer's headroom) lowers their theta_hat towards a dry
        # road's (about 1); the undriven rear wheels keep their prior
        assert set(s["final_states"].values()) == {"UNOBSERVABLE"}
        th = s["final_theta_hat"]
        assert all(1.0 <= th[w] < cfg.observer.theta_init - 0.5 for w in ("FL", "FR")), th
        assert all(abs(th[w] - cfg.observer.theta_init) < 0.5 for w in ("RL", "RR")), th
        ok_events = [e for e in res.events if e["state"] == "OK"]
        assert len(ok_events) <= 10, ok_events


TOP_GEAR = {"signals.torque": {"sources": [
    {"message": "GAS_PEDAL", "signal": "ETQREAL", "gain": -1.0, "wheels": ["FL", "FR"]}]}}


@pytest.mark.parametrize("case", ["rav4", "rav4-top-gear", "wrx"])
def test_the_torque_check_reads_the_real_mappings(case: str) -> None:
    """config/rav4.yaml maps engine torque times the drive ratio measured from
    ENGINE_RPM onto the front wheels (no brake torque): while the car accelerates the
    torques carry 1.0-1.5 times the friction its acceleration shows (more than 1:
    drag and rolling resistance take their share at highway speed), no finding. The
    same with a fixed top-gear ratio of 2 (the config before the ratio was measured):
    0.3-0.5, and the check says to scale the torques up by 2-3. The WRX's config has
    ``torque: none``: nothing to check, no finding."""
    car = case.split("-")[0]
    folder, dbc, log = CARS[car]
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    over: dict[str, object] = {"dbc": str(REAL / folder / dbc)}
    if case == "rav4-top-gear":
        over.update(TOP_GEAR)
    cfg = load_config(REPO / "config" / f"{car}.yaml", overrides=over)
    eng, _ = build_engine(cfg)
    s = replay_log(log_path, Codec.from_config(cfg), eng, channel=cfg.bus.channel).summary
    tc = s["torque_check"]
    assert tc["implausible_samples"] == {"FL": 0, "FR": 0, "RL": 0, "RR": 0}
    if case == "rav4":
        assert tc["drive"]["windows"] >= 10 and 1.0 <= tc["drive"]["slope"] <= 1.5
        assert tc["findings"] == [] and s["torque_ratio_dropped"] == 0
    elif case == "rav4-top-gear":
        assert tc["drive"]["windows"] >= 10 and 0.3 <= tc["drive"]["slope"] <= 0.5
        assert len(tc["findings"]) == 1 and "driving torques" in tc["findings"][0]
        factor = float(tc["findings"][0].split("scale them by ")[1])
        assert 2.0 <= factor <= 3.3
    else:
        assert max(tc["mu_max"].values()) < 0.05 and tc["findings"] == []


def test_a_dead_wheel_speed_sensor_on_the_real_rav4_log_is_a_sensor_fault(
        tmp_path: Path) -> None:
    """The real RAV4 drive with FL's speed signal re-encoded as 0 from 20 s into the log
    (a broken sensor, as on the GT350 log of issue #20): FL enters SENSOR_FAULT
    ``rules.sensor_fault_s`` later and stays there; no other wheel does, and no wheel
    raises a tire alarm or learns from the broken signal."""
    import cantools

    from tfdaemon.logio import open_log, write_log

    folder, dbc, log = CARS["rav4"]
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    cfg = load_config(REPO / "config" / "rav4.yaml", overrides={"dbc": str(REAL / folder / dbc)})
    db = cantools.database.load_file(str(REAL / folder / dbc), strict=False)
    msg = db.get_message_by_name("WHEEL_SPEEDS")
    frames = list(open_log(log_path))
    t0 = frames[0].t_s
    out = []
    for f in frames:
        if f.arbitration_id == msg.frame_id and f.t_s - t0 >= 20.0:
            values = msg.decode(f.data, decode_choices=False, scaling=True)
            values["WHEEL_SPEED_FL"] = 0.0
            f = f._replace(data=msg.encode(values, strict=False))
        out.append(f)
    broken = tmp_path / "rav4-fl-dead.log"
    write_log(broken, out)
    eng, _ = build_engine(cfg)
    res = replay_log(broken, Codec.from_config(cfg), eng, channel=cfg.bus.channel)
    s = res.summary
    entered = [(e["wheel"], e["t_rel"]) for e in res.events if e["state"] == "SENSOR_FAULT"]
    assert [w for w, _ in entered] == ["FL"], entered
    assert entered[0][1] == pytest.approx(20.0 + cfg.rules.sensor_fault_s, abs=0.05)
    assert s["final_states"]["FL"] == "SENSOR_FAULT"
    assert s["sensor_faults"] == {"FL": 1, "FR": 0, "RL": 0, "RR": 0}
    assert s["sensor_fault_s"]["FL"] == pytest.approx(s["duration_s"] - 22.0, abs=0.5)
    assert all(a["jump"] == 0 and a["shift"] == 0 for a in s["alarms"].values()), s["alarms"]
    assert s["judged_s"]["FL"] <= 0.2  # (0.186 s, all before 20 s, as on the intact log)
    # FR's slips are not judged while its axle mate is blind (a driven-axle slip would
    # look like FR slipping alone): 1.7 s of them were, before that rule
    assert s["judged_s"]["FR"] == 0.0


def _curves_against(car: str, refs: dict[str, tuple[str, str]]):
    """Replay ``car``'s log; returns (the engine, per wheel-speed frame (t, the
    curvature the engine read [1/m], the rear axle's speed [m/s]), and for each name of
    ``refs`` (message, signal) the signal's (t, value) as decoded with cantools)."""
    import cantools

    from tfdaemon.logio import open_log

    folder, dbc, log = CARS[car]
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    cfg = load_config(REPO / "config" / f"{car}.yaml", overrides={"dbc": str(REAL / folder / dbc)})
    db = cantools.database.load_file(str(REAL / folder / dbc), strict=False)
    msgs = {name: (db.get_message_by_name(m), sig) for name, (m, sig) in refs.items()}
    series: dict[str, list[tuple[float, float]]] = {name: [] for name in refs}
    for f in open_log(log_path):
        if f.channel != cfg.bus.channel:
            continue
        for name, (msg, sig) in msgs.items():
            if f.arbitration_id == msg.frame_id:
                series[name].append((f.t_s, msg.decode(f.data, decode_choices=False)[sig]))
    eng, _ = build_engine(cfg)
    r = cfg.vehicle.wheel_radius_m
    seen: list[tuple[float, float, float]] = []

    def probe(t: float) -> None:
        om = eng.omega_last
        if all(w is not None for w in om):
            seen.append((t, eng.curvature_per_m, r * (om[2] + om[3]) / 2))  # type: ignore[operator]

    replay_log(log_path, Codec.from_config(cfg), eng, channel=cfg.bus.channel, after_frame=probe)
    ref = {name: np.asarray(v).T for name, v in series.items()}
    return cfg, eng, np.asarray(seen).T, ref


def test_the_curves_read_on_the_wrx_follow_its_steering() -> None:
    """The curvature the engine reads from the WRX's wheel speeds alone
    (core/kinematics.py) against two signals it never sees: the steering wheel angle
    (Steering 0x002) and the lateral acceleration sensor (G_Sensor 0x0D0). Measured: a
    correlation of 0.94 and -0.93 (the sensor's sign is the DBC's), and 0.75 of the
    curvature of a 13:1 steering ratio (the WRX's), as an understeering car turns
    less than its wheels point; the reference speed the curve sets is within 0.12 m/s of
    that steering's curve (0.08 at the 95th percentile): a quarter of the excitation
    threshold. The drive bends to a 31 m radius at 3.9 m/s^2."""
    cfg, eng, (t, kappa, v), ref = _curves_against(
        "wrx", {"steer": ("Steering", "Steering_Angle"), "lat": ("G_Sensor", "Lateral")})
    moving = v >= cfg.rules.min_speed_m_s
    steer_deg = np.interp(t, *ref["steer"])[moving]
    lateral = np.interp(t, *ref["lat"])[moving]
    k = kappa[moving]
    assert np.corrcoef(k, steer_deg)[0, 1] > 0.9
    assert np.corrcoef(k, lateral)[0, 1] < -0.9
    k_steer = np.tan(np.radians(steer_deg) / 13.0) / cfg.vehicle.wheelbase_m
    slope = float(np.polyfit(k_steer, k, 1)[0])
    assert 0.6 < slope < 1.0, slope
    err = np.abs(k - k_steer) * cfg.vehicle.track_m / 2 * v[moving]
    assert np.percentile(err, 95) < 0.15 and err.max() < 0.25, np.percentile(err, [95, 100])
    assert 2.0 < eng.lateral_max_m_s2 < 0.5 * 9.81, eng.lateral_max_m_s2


def test_the_curves_read_on_the_rav4_are_its_yaw_rates_within_noise() -> None:
    """The RAV4's highway drive against its yaw-rate sensor (KINEMATICS 0x024, never
    read by the engine): the road is nearly straight (|yaw rate| <= 2.3 deg/s, radii
    above 500 m) and the wheel speeds' 0.3 % noise is most of the curvature read, but
    the reference speed the curve read sets is within 0.13 m/s of the yaw rate's curve
    (0.03 m/s at the 95th percentile), so a highway does not excite a wheel."""
    cfg, eng, (t, kappa, v), ref = _curves_against("rav4", {"yaw": ("KINEMATICS", "YAW_RATE")})
    moving = v >= cfg.rules.min_speed_m_s
    k_yaw = np.radians(np.interp(t, *ref["yaw"]))[moving] / v[moving]
    assert np.abs(ref["yaw"][1]).max() < 5.0  # deg/s (a highway)
    err = np.abs(kappa[moving] - k_yaw) * cfg.vehicle.track_m / 2 * v[moving]
    assert np.percentile(err, 95) < 0.06 and err.max() < 0.25, np.percentile(err, [95, 100])
    assert eng.lateral_max_m_s2 < 0.5 * 9.81
