"""Configuration: parse -> validate -> frozen objects; every problem at once with its key
path and line; the check-config command."""

from __future__ import annotations

import dataclasses
import math
import textwrap
from pathlib import Path

import pytest

from tfdaemon.cli import main
from tfdaemon.config import (
    DESIGN,
    THEORY,
    Config,
    GivenGains,
    RulesConfig,
    load_config,
    parse_config,
)
from tfdaemon.core.params import PAPER_BAND, PASSENGER_CAR, RuleParams
from tfdaemon.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
REF_CONFIG = REPO / "config" / "tfdaemon.yaml"
REF_DBC = REPO / "dbc" / "tfdaemon.dbc"
REALDATA = (REPO / ".." / "shared" / "realdata").resolve()
RAV4_DBC = REALDATA / "toyota-rav4" / "toyota_new_mc_pt_generated.dbc"

MINIMAL = f"""
dbc: {REF_DBC}
signals:
  speed:
    FL: {{message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FL}}
  torque: none
"""


def problems_of(text: str, base: Path | str = ".", **kw) -> list[str]:
    with pytest.raises(ConfigError) as exc:
        parse_config(textwrap.dedent(text), base_dir=base, **kw)
    return exc.value.problems


# --------------------------------------------------------------------------
# Valid configurations
# --------------------------------------------------------------------------


def test_reference_config_loads() -> None:
    cfg = load_config(REF_CONFIG)
    assert cfg.dbc == REF_DBC
    assert [s.wheel for s in cfg.signals.speed] == ["FL", "FR", "RL", "RR"]
    assert {s.unit for s in cfg.signals.speed} == {"km/h"}
    assert cfg.signals.messages == (
        "ABS_WHEEL_SPEEDS_F",
        "ABS_WHEEL_SPEEDS_R",
        "WHEEL_TORQUES_F",
        "WHEEL_TORQUES_R",
    )
    integ = cfg.signals.integrity_for("ABS_WHEEL_SPEEDS_F")
    assert integ is not None and integ.period_s == 0.01 and integ.timeout_s == pytest.approx(0.05)
    assert cfg.warnings == ()
    assert cfg.metrics.address == "127.0.0.1" and cfg.metrics.port == 9712
    assert cfg.alarm_db is cfg.db


def test_defaults_are_the_passenger_car() -> None:
    cfg = parse_config(MINIMAL)
    assert cfg.vehicle == PASSENGER_CAR.vehicle
    assert cfg.tire == PASSENGER_CAR.tire
    assert cfg.band == PAPER_BAND
    assert cfg.bus.interface == "socketcan" and cfg.bus.channel == "can0"
    assert cfg.bus.fd is False and cfg.bus.receive_own_messages is False
    assert cfg.bus.bitrate is None
    assert cfg.dbc_strict is True and cfg.queue_size == 4096
    o = cfg.observer
    # car-tuned defaults (docs/theory.md), the same as config/tfdaemon.yaml
    assert (o.gamma1, o.k_sgn, o.boundary_layer_rad_s) == (200.0, 0.05, 0.1)
    assert (o.speed_ref_gain_per_s, o.adapt_bandwidth_per_s) == (30.0, 300.0)
    assert o.design_objective == "printed"
    assert (o.theta_min, o.theta_max, o.max_substep_s) == (0.2, 6.0, 0.01)
    assert o.theta_init == PAPER_BAND.theta_bar and o.gains == DESIGN
    assert (o.grip_bound, o.grip_bound_trigger, o.grip_bound_margin) == (True, 0.03, 0.3)
    assert cfg.rules.residual_threshold_rad_s == 5.0
    assert cfg.alarm.enabled and cfg.alarm.cycle_s == 0.1 and cfg.alarm.send_on_change
    assert cfg.metrics.address == "127.0.0.1"
    assert cfg.signals.speed[0].unit == "km/h"  # from the DBC
    assert cfg.signals.torque_none
    assert any("torque" in w for w in cfg.warnings)
    assert any("RR" in w and "INIT" in w for w in cfg.warnings)


def test_rules_defaults_follow_rule_params() -> None:
    d = RulesConfig()
    for f in dataclasses.fields(RuleParams):
        if f.default is not dataclasses.MISSING:
            assert getattr(d, f.name) == f.default, f.name
    assert RulesConfig(residual_threshold_rad_s=0.3).to_rule_params() == RuleParams(0.3)
    theory = RulesConfig(residual_threshold_rad_s=THEORY)
    assert theory.to_rule_params(0.7).residual_threshold_rad_s == 0.7
    with pytest.raises(ValueError):
        theory.to_rule_params()


def test_config_is_frozen() -> None:
    cfg = parse_config(MINIMAL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.queue_size = 1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.bus.channel = "can1"  # type: ignore[misc]


def test_relative_paths_resolve_against_config_dir(tmp_path: Path) -> None:
    sub = tmp_path / "etc"
    (tmp_path / "dbc").mkdir()
    sub.mkdir()
    (tmp_path / "dbc" / "car.dbc").write_bytes(REF_DBC.read_bytes())
    (sub / "c.yaml").write_text(
        MINIMAL.replace(str(REF_DBC), "../dbc/car.dbc") + "state_dir: state\n"
    )
    cfg = load_config(sub / "c.yaml")
    assert cfg.dbc == tmp_path / "dbc" / "car.dbc"
    assert cfg.state_dir == sub / "state"
    assert cfg.source == sub / "c.yaml"


def test_state_dir_resolved_at_use() -> None:
    cfg = parse_config(MINIMAL)
    assert cfg.state_dir is None
    assert cfg.resolve_state_dir({}) == Path("/var/lib/tfdaemon")
    assert cfg.resolve_state_dir({"STATE_DIRECTORY": "/run/x:/run/y"}) == Path("/run/x")


def test_overrides_replace_file_values() -> None:
    cfg = parse_config(MINIMAL, overrides={"queue_size": 16, "bus.channel": "vcan0"})
    assert cfg.queue_size == 16 and cfg.bus.channel == "vcan0"
    probs = problems_of(MINIMAL, overrides={"queue_size": -1})
    assert probs == ["queue_size (override): must be >= 1, got -1"]


def test_torque_forms(tmp_path: Path) -> None:
    base = f"""
    dbc: {REF_DBC}
    signals:
      speed:
        FL: {{message: 0x1A0, signal: WHEEL_SPEED_FL, unit: km/h}}
        FR: {{message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FR, unit: km/h}}
      torque:
        FL:
          - {{message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FL, scale: 2, sign: -1}}
        sources:
          - {{message: WHEEL_TORQUES_R, signal: WHEEL_TORQUE_RL, gain: 0.5, wheels: [FR, FL]}}
    """
    cfg = parse_config(textwrap.dedent(base))
    assert cfg.signals.speed[0].message == "ABS_WHEEL_SPEEDS_F"  # by frame ID
    t = cfg.signals.torque
    assert t[0].gain == -2.0 and t[0].wheels == ("FL",)
    assert t[1].gain == 0.5 and t[1].wheels == ("FL", "FR")  # WHEELS order


def test_given_gains() -> None:
    text = (
        MINIMAL
        + """
observer:
  gains: {L: [1, 2, 3], P: [[2, 0, 0], [0, 2, 0], [0, 0, 2]], gamma2: 5}
"""
    )
    g = parse_config(text).observer.gains
    assert g == GivenGains(
        (1.0, 2.0, 3.0), ((2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0)), 5.0
    )
    bad = (
        MINIMAL
        + """
observer:
  gains: {L: [1, 2, 3], P: [[1, 2, 0], [2, 1, 0], [0, 0, 1]], gamma2: 5}
"""
    )
    assert any("observer.gains.P" in p and "positive definite" in p for p in problems_of(bad))


# --------------------------------------------------------------------------
# Problems: all at once, each with key path and line
# --------------------------------------------------------------------------

MANY_WRONG = f"""\
bus:
  interface: sockettcan
  fd: maybe
dbc: {REF_DBC}
signals:
  speed:
    FL: {{message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_XL, unit: km/h}}
    FR: {{message: ABS_WHEEL_SPEED_F, signal: WHEEL_SPEED_FR}}
    RL: {{message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RL, unit: mph}}
    XX: {{message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RR}}
    RR: {{message: ABS_WHEEL_SPEEDS_R}}
  torque:
    sources:
      - {{message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FL, gain: 1, wheels: [FL, RX]}}
  integrity:
    WHEEL_TORQUES_F: {{checksum: {{signal: TRQ_F_CRC, algorithm: crc8}}, timeout_periods: -1}}
vehicle:
  mass_kg: -5
  wheel_radius_m: 0
  colour: red
tire: {{mu_c: 0.95}}
observer: {{theta_min: 3, theta_max: 2, gains: {{L: [1, 2], gamma2: 0}}}}
rules: {{residual_threshold_rad_s: lots, latch: 1, jump_trigger_samples: 2.5}}
metrics: {{address: not-an-ip, port: 70000}}
alarm: {{status_message: TFD_STATS}}
queue_size: 0
bogus: 1
"""


def test_many_problems_reported_at_once() -> None:
    probs = problems_of(MANY_WRONG)
    expected = [
        "bus.interface (line 2): unknown python-can interface 'sockettcan'; did you mean socketcan",
        "bus.fd (line 3): must be true or false, got string 'maybe'",
        "signals.speed.FL.signal (line 7): no signal 'WHEEL_SPEED_XL' in message "
        "ABS_WHEEL_SPEEDS_F; did you mean WHEEL_SPEED_FL",
        "signals.speed.FR.message (line 8): no message 'ABS_WHEEL_SPEED_F' in the DBC; "
        "did you mean ABS_WHEEL_SPEEDS_F",
        "signals.speed.RL.unit (line 9): unit 'mph' is not one of rad/s, rpm, km/h, m/s",
        "signals.speed.XX (line 10): unknown key",
        "signals.speed.RR.signal (line 11): missing required key",
        "signals.torque.sources[0].wheels[1] (line 14): unknown wheel 'RX'",
        "signals.integrity.WHEEL_TORQUES_F.checksum.algorithm (line 16): unknown algorithm 'crc8'",
        "signals.integrity.WHEEL_TORQUES_F.timeout_periods (line 16): must be > 0, got -1",
        "vehicle.mass_kg (line 18): must be > 0, got -5",
        "vehicle.wheel_radius_m (line 19): must be > 0, got 0",
        "vehicle.colour (line 20): unknown key",
        "tire (line 21): need 0 < mu_c <= mu_s <= 1",
        "observer.theta_max (line 22): must be > theta_min (3), got 2",
        "observer.gains.L (line 22): must be a list of 3 finite numbers",
        "observer.gains.P (line 22): missing required key",
        "observer.gains.gamma2 (line 22): must be > 0, got 0",
        "rules.residual_threshold_rad_s (line 23): must be a number, got string 'lots' "
        "(or 'theory')",
        "rules.jump_trigger_samples (line 23): must be an integer, got float 2.5",
        "rules.latch (line 23): must be true or false, got int 1",
        "metrics.address (line 24): not an IP address: 'not-an-ip'",
        "metrics.port (line 24): must be <= 65535, got 70000",
        "alarm.status_message (line 25): no message 'TFD_STATS' in the alarm DBC; "
        "did you mean TFD_STATUS",
        "queue_size (line 26): must be >= 1, got 0",
        "bogus (line 27): unknown key",
    ]
    for e in expected:
        assert any(p.startswith(e) for p in probs), f"missing: {e}\ngot:\n" + "\n".join(probs)
    assert len(probs) == len(expected), "\n".join(probs)


def test_grip_bound_keys_are_checked() -> None:
    """The rolling-grip bound's keys: a boolean, two fractions, trigger <= margin."""
    base = MINIMAL + "observer:\n"
    assert problems_of(base + "  grip_bound: 1\n") == [
        "observer.grip_bound (line 8): must be true or false, got int 1"
    ]
    probs = problems_of(base + "  grip_bound_margin: 0.1\n  grip_bound_trigger: 0.2\n")
    assert probs == ["observer.grip_bound_trigger (line 9): must be <= grip_bound_margin "
                     "(0.1), got 0.2"]
    probs = problems_of(base + "  grip_bound_margin: -0.1\n")
    assert len(probs) == 1 and probs[0].startswith("observer.grip_bound_margin (line 8): must be")
    off = parse_config(base + "  grip_bound: false\n").observer
    assert off.grip_bound is False


def test_breakaway_keys_are_checked() -> None:
    """The breakaway test's keys: a threshold >= 0 (0 switches it off), a window > 0, a
    drift >= 0, whole numbers of step, band and gain readings >= 0, a reading ceiling > 0;
    they reach the engine's rule parameters."""
    base = MINIMAL + "rules:\n"
    probs = problems_of(base + "  breakaway_dtheta_min: -0.5\n")
    assert len(probs) == 1 and probs[0].startswith("rules.breakaway_dtheta_min (line 8): must be")
    probs = problems_of(base + "  breakaway_window_s: 0\n")
    assert len(probs) == 1 and probs[0].startswith("rules.breakaway_window_s (line 8): must be")
    probs = problems_of(base + "  breakaway_window_s: soon\n")
    assert len(probs) == 1 and probs[0].startswith("rules.breakaway_window_s (line 8):")
    for bad in ("-1", "1.5", "two"):
        probs = problems_of(base + f"  breakaway_step_readings: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_step_readings (line 8):"), bad
    assert parse_config(base + "  breakaway_step_readings: 0\n").rules.breakaway_step_readings == 0
    for bad in ("-1", "0.5", "many"):
        probs = problems_of(base + f"  breakaway_band_readings: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_band_readings (line 8):"), bad
    assert parse_config(base + "  breakaway_band_readings: 0\n").rules.breakaway_band_readings == 0
    for bad in ("-2", "1.5", "few"):
        probs = problems_of(base + f"  breakaway_gain_readings: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_gain_readings (line 8):"), bad
    assert parse_config(base + "  breakaway_gain_readings: 0\n").rules.breakaway_gain_readings == 0
    probs = problems_of(base + "  breakaway_step_at_once_dtheta: -1\n")
    assert len(probs) == 1 and probs[0].startswith(
        "rules.breakaway_step_at_once_dtheta (line 8): must")
    for bad in ("-0.5", "half", ".inf"):
        probs = problems_of(base + f"  breakaway_step_at_once_ratio: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_step_at_once_ratio (line 8): must"), bad
    for bad in ("1", "yes please", "0.5"):
        probs = problems_of(base + f"  breakaway_step_at_once_lone: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_step_at_once_lone (line 8):"), bad
    rules = parse_config(base + "  breakaway_step_at_once_ratio: 0.5\n"
                         "  breakaway_step_at_once_lone: false\n").rules.to_rule_params(1.0)
    assert (rules.breakaway_step_at_once_ratio, rules.breakaway_step_at_once_lone) == (0.5, False)
    probs = problems_of(base + "  breakaway_drift_per_s: -0.1\n")
    assert len(probs) == 1 and probs[0].startswith("rules.breakaway_drift_per_s (line 8): must")
    for bad in ("0", "-3", "high", ".nan"):
        probs = problems_of(base + f"  breakaway_theta_max: {bad}\n")
        assert len(probs) == 1 and probs[0].startswith(
            "rules.breakaway_theta_max (line 8):"), bad
    rules = parse_config(base + "  breakaway_dtheta_min: 0\n  breakaway_window_s: 1.5\n"
                         "  breakaway_drift_per_s: 0\n  breakaway_theta_max: 8\n").rules
    params = rules.to_rule_params(1.0)
    assert (params.breakaway_dtheta_min, params.breakaway_window_s,
            params.breakaway_drift_per_s, params.breakaway_theta_max) == (0.0, 1.5, 0.0, 8.0)
    default = parse_config(MINIMAL).rules.to_rule_params(1.0)
    assert (default.breakaway_drift_per_s, default.breakaway_window_s,
            default.breakaway_theta_max, default.breakaway_step_readings,
            default.breakaway_band_readings, default.breakaway_gain_readings,
            default.breakaway_step_at_once_dtheta, default.breakaway_step_at_once_ratio,
            default.breakaway_step_at_once_lone) == (0.1, 0.3, 12.0, 2, 2, 1, 1.5, 0.5, True)


def test_missing_dbc_and_sections(tmp_path: Path) -> None:
    probs = problems_of("dbc: nowhere.dbc\n", base=tmp_path)
    assert probs == [
        f"dbc (line 1): DBC file not found: {tmp_path.resolve() / 'nowhere.dbc'}",
        "signals (line 1): missing required key",
    ]
    assert problems_of("{}") == [
        "dbc (line 1): missing required key",
        "signals (line 1): missing required key",
    ]


def test_bad_dbc_reports_cantools_message(tmp_path: Path) -> None:
    (tmp_path / "bad.dbc").write_text(
        'VERSION ""\nBO_ 12 FOO: 8 X\n SG_ A : zero|8@1+ (1,0) [0|1]\n'
    )
    probs = problems_of(
        "dbc: bad.dbc\nsignals: {speed: {FL: {message: A, signal: B}}}\n", base=tmp_path
    )
    assert len(probs) == 1
    assert probs[0].startswith(f"dbc (line 1): cannot load DBC {tmp_path.resolve()}/bad.dbc: ")
    assert "Invalid syntax" in probs[0]


def test_strict_dbc_failure_suggests_non_strict(tmp_path: Path) -> None:
    (tmp_path / "ovl.dbc").write_text(
        'VERSION ""\nNS_ :\nBS_:\nBU_: X\nBO_ 12 FOO: 8 X\n'
        ' SG_ A : 0|16@1+ (1,0) [0|0] "km/h" X\n SG_ B : 8|8@1+ (1,0) [0|0] "" X\n'
    )
    text = "dbc: ovl.dbc\nsignals: {speed: {FL: {message: FOO, signal: A}}, torque: none}\n"
    probs = problems_of(text, base=tmp_path)
    assert "overlapping" in probs[0] and "(it loads with dbc_strict: false)" in probs[0]
    cfg = parse_config(text + "dbc_strict: false\nalarm: {enabled: false}\n", base_dir=tmp_path)
    assert cfg.signals.speed[0].signal == "A"


def test_unknown_dbc_unit_needs_explicit_unit(tmp_path: Path) -> None:
    (tmp_path / "u.dbc").write_text(
        'VERSION ""\nNS_ :\nBS_:\nBU_: X\nBO_ 12 FOO: 8 X\n'
        ' SG_ A : 0|16@1+ (1,0) [0|0] "furlong/fortnight" X\n'
        ' SG_ B : 16|16@1+ (0.0592,0) [0|255] "KPH" X\n'
    )
    text = (
        "dbc: u.dbc\nalarm: {enabled: false}\n"
        "signals: {speed: {FL: {message: FOO, signal: A}, FR: {message: FOO, signal: B}},"
        " torque: none}\n"
    )
    probs = problems_of(text, base=tmp_path)
    assert probs == [
        "signals.speed.FL.unit (line 3): missing, and the DBC unit 'furlong/fortnight' of A "
        "is not one of rad/s, rpm, km/h, m/s"
    ]
    cfg = parse_config(text.replace("signal: A}", "signal: A, unit: rpm}"), base_dir=tmp_path)
    assert [s.unit for s in cfg.signals.speed] == ["rpm", "km/h"]  # KPH -> km/h


def test_integrity_checks(tmp_path: Path) -> None:
    text = f"""
    dbc: {REF_DBC}
    signals:
      speed: {{FL: {{message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FL}}}}
      torque: none
      integrity:
        ABS_WHEEL_SPEEDS_F:
          counter: WHEEL_SPEED_FR
          checksum: {{signal: WHEEL_SPEED_FR, algorithm: toyota, data_id: 3}}
        ABS_WHEEL_SPEEDS_R: {{counter: ABS_R_COUNTER}}
        NOPE: {{}}
    """
    probs = problems_of(text)
    want = [
        "signals.integrity.ABS_WHEEL_SPEEDS_F.counter (line 8): WHEEL_SPEED_FR is not an "
        "unsigned raw integer",
        "signals.integrity.ABS_WHEEL_SPEEDS_F.checksum.data_id (line 9): algorithm toyota takes "
        "no data_id",
        "signals.integrity.ABS_WHEEL_SPEEDS_F.checksum.signal (line 9): WHEEL_SPEED_FR must be "
        "one whole byte",
        "signals.integrity.ABS_WHEEL_SPEEDS_R (line 10): ABS_WHEEL_SPEEDS_R carries no mapped",
        "signals.integrity.NOPE (line 11): no message 'NOPE' in the DBC",
    ]
    for w in want:
        assert any(p.startswith(w) for p in probs), f"missing {w}\n" + "\n".join(probs)
    assert len(probs) == len(want), "\n".join(probs)


def test_timeout_needs_a_period(tmp_path: Path) -> None:
    (tmp_path / "p.dbc").write_text(
        'VERSION ""\nNS_ :\nBS_:\nBU_: X\nBO_ 12 FOO: 8 X\n SG_ A : 0|16@1+ (1,0) [0|0] "m/s" X\n'
    )
    text = (
        "dbc: p.dbc\nalarm: {enabled: false}\nsignals:\n  speed: {FL: {message: FOO, signal: A}}\n"
        "  torque: none\n  integrity: {FOO: {timeout_periods: 3}}\n"
    )
    assert problems_of(text, base=tmp_path) == [
        "signals.integrity.FOO.timeout_periods (line 6): FOO has no GenMsgCycleTime in the DBC: "
        "give period_s"
    ]
    cfg = parse_config(
        text.replace("{timeout_periods: 3}", "{timeout_periods: 3, period_s: 0.02}"),
        base_dir=tmp_path,
    )
    assert cfg.signals.integrity[0].timeout_s == pytest.approx(0.06)


def test_alarm_id_collision_with_vehicle_dbc(tmp_path: Path) -> None:
    (tmp_path / "car.dbc").write_text(
        'VERSION ""\nNS_ :\nBS_:\nBU_: X\nBO_ 1760 CAR_THING: 8 X\n'
        ' SG_ A : 0|16@1+ (1,0) [0|0] "m/s" X\n'
    )
    text = (
        f"dbc: car.dbc\nalarm: {{dbc: {REF_DBC}}}\n"
        "signals: {speed: {FL: {message: CAR_THING, signal: A}}, torque: none}\n"
    )
    probs = problems_of(text, base=tmp_path)
    assert "alarm (line 2): alarm message TFD_STATUS (0x6E0) has the ID of an input" in probs
    assert (
        "alarm (line 2): alarm message TFD_STATUS (0x6E0) collides with CAR_THING of the "
        "vehicle DBC" in probs
    )


def test_an_alarm_dbc_whose_state_signal_cannot_carry_sensor_fault_is_refused(
        tmp_path: Path) -> None:
    """An alarm DBC of the layout before SENSOR_FAULT (STATE ranges [0|5]): the encoder
    saturates at the DBC's range, so state 6 would go out as 5, SHIFT_FAULT, a tire
    fault. check-config names every such signal instead."""
    old = tmp_path / "alarms.dbc"
    old.write_text(REF_DBC.read_text().replace("[0|6]", "[0|5]"))
    probs = problems_of(MINIMAL + f"alarm: {{dbc: {old}}}\n", base=tmp_path)
    want = "cannot carry SENSOR_FAULT (6): its range ends at 5"
    hits = [p for p in probs if want in p]
    assert len(hits) == 8, probs  # STATE_FL..RR of TFD_STATUS and the 4 wheels' STATE
    assert any("TFD_STATUS.STATE_RR" in p for p in hits)
    assert any("TFD_WHEEL_FL.STATE " in p for p in hits)
    assert parse_config(MINIMAL + f"alarm: {{dbc: {REF_DBC}}}\n").alarm_db is not None


def test_yaml_syntax_error_and_duplicates() -> None:
    probs = problems_of("bus: {channel: can0\n")
    assert len(probs) == 1 and probs[0].startswith("(line 2, column 1): YAML syntax error")
    probs = problems_of(MINIMAL + "queue_size: 1\nqueue_size: 2\n")
    assert probs == ["queue_size (line 8): duplicate key"]
    assert problems_of("- 1\n- 2\n") == ["<top level> (line 1): must be a mapping, got list"]


def test_a_yaml_syntax_error_in_a_file_names_the_line_of_the_mistake(tmp_path: Path) -> None:
    """A key without its ':' is the classic: PyYAML notices it only at the next token,
    a line (or, past comments and blank lines, several) later; the report names the
    line of the key (issue 18: it was reported one line late)."""
    lines = REF_CONFIG.read_text().splitlines(keepends=True)
    n = next(k for k, ln in enumerate(lines) if ln.startswith("  channel: can0"))
    lines[n] = lines[n].replace("channel: can0", "channel can0")
    broken = tmp_path / "broken.yaml"
    broken.write_text("".join(lines))
    with pytest.raises(ConfigError) as exc:
        load_config(broken)
    (prob,) = exc.value.problems
    assert prob.startswith(f"(line {n + 1}, column 3): YAML syntax error: could not find "
                           "expected ':'"), prob
    assert f"noticed at line {n + 2}, column 3" in prob, prob
    # a blank line and a comment between the key and the next token: still its line
    broken.write_text("bus:\n  interface: socketcan\n  channel can0\n\n  # the bus\n"
                      "  fd: false\n")
    with pytest.raises(ConfigError) as exc:
        load_config(broken)
    assert exc.value.problems[0].startswith("(line 3, column 3): YAML syntax error"), exc.value
    # a line indented wrong: the line found there (in the mapping begun above it)
    broken.write_text("bus:\n  interface: socketcan\n   channel: can0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(broken)
    assert exc.value.problems == [
        "(line 3, column 11): YAML syntax error: mapping values are not allowed here"
    ], exc.value


def test_metrics_on_every_interface_warns() -> None:
    cfg = parse_config(MINIMAL + "metrics: {address: 0.0.0.0}\n")
    assert any("metrics.address" in w and "every interface" in w for w in cfg.warnings)


def test_nan_and_bool_are_not_numbers() -> None:
    probs = problems_of(MINIMAL + "vehicle: {mass_kg: .nan, wheel_radius_m: true}\n")
    assert probs == [
        "vehicle.mass_kg (line 7): must be finite, got nan",
        "vehicle.wheel_radius_m (line 7): must be a number, got boolean True",
    ]


def test_real_vehicle_configs() -> None:
    if not RAV4_DBC.exists():
        pytest.skip(f"real data not present: {RAV4_DBC}")
    cfg: Config = load_config(REPO / "config" / "rav4.yaml", overrides={"dbc": str(RAV4_DBC)})
    assert cfg.dbc_strict is False
    assert cfg.signals.torque[0].wheels == ("FL", "FR") and cfg.signals.torque[0].gain < 0
    assert cfg.alarm.dbc == REF_DBC and cfg.alarm_db is not cfg.db
    # without the override the file names a DBC beside itself, which is not shipped
    with pytest.raises(ConfigError, match="DBC file not found"):
        load_config(REPO / "config" / "rav4.yaml")


# --------------------------------------------------------------------------
# tfdaemon check-config
# --------------------------------------------------------------------------


def test_check_config_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-config", "-c", str(REF_CONFIG)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"config OK: {REF_CONFIG}")
    assert "ABS_WHEEL_SPEEDS_F 0x1A0" in out and "speed  RR:" in out
    assert "TFD_STATUS 0x6E0" in out


def test_check_config_default_is_the_checkout(capsys: pytest.CaptureFixture[str]) -> None:
    from tfdaemon.cli.check_config import default_config_path

    assert default_config_path() == REF_CONFIG
    assert main(["check-config"]) == 0


def test_check_config_reports_all_and_exits_nonzero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(MANY_WRONG)
    assert main(["check-config", "-c", str(bad)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert lines[-1] == f"{bad}: 26 problems"
    assert f"{bad}: vehicle.mass_kg (line 18): must be > 0, got -5" in lines
    assert "Traceback" not in err


def test_check_config_set_and_unreadable(tmp_path: Path, capsys) -> None:
    assert main(["check-config", "-c", str(REF_CONFIG), "--set", "queue_size=0"]) == 2
    assert "queue_size (override): must be >= 1, got 0" in capsys.readouterr().err
    assert main(["check-config", "-c", str(tmp_path / "none.yaml")]) == 2
    assert "cannot read config file" in capsys.readouterr().err
    assert main(["check-config", "--set", "novalue"]) == 2


def test_float_inf_config_values() -> None:
    probs = problems_of(MINIMAL + "observer: {gamma1: .inf}\n")
    assert probs == ["observer.gamma1 (line 7): must be finite, got inf"]
    assert math.isinf(float("inf"))


def test_the_suv_config_is_the_shipped_defaults_but_its_vehicle() -> None:
    """config/suv.yaml (the evaluation's second vehicle) gives only what differs: its
    vehicle; every other section is what config/tfdaemon.yaml states for the car, and
    the observer gains are designed for the SUV (Theorem 1 holds for its model)."""
    from tfdaemon.app import model_state_space, resolve_gains

    car = load_config(REPO / "config" / "tfdaemon.yaml")
    suv = load_config(REPO / "config" / "suv.yaml")
    v = suv.vehicle
    assert (v.mass_kg, v.wheel_radius_m, v.wheel_inertia_kg_m2) == (2400.0, 0.37, 1.8)
    for section in ("tire", "band", "observer", "rules", "signals", "alarm", "bus"):
        assert getattr(suv, section) == getattr(car, section), section
    from tfdaemon.core.design import evaluate_gains

    gains = resolve_gains(suv)
    assert gains.source.startswith("design")
    # designed for the SUV's own model: (17)-(18) hold there, and not with the car's
    # gains (alpha = g (1 + m r^2 / 4J) is 1.58 times the car's)
    ob = suv.observer
    mine = evaluate_gains(model_state_space(suv), suv.band, ob.gamma1, gains.L, gains.P,
                          gains.gamma2)
    assert mine.check.ok
    car_gains = resolve_gains(car)
    other = evaluate_gains(model_state_space(suv), suv.band, ob.gamma1, car_gains.L,
                           car_gains.P, car_gains.gamma2)
    assert not other.check.ok


# --------------------------------------------------------------------------
# Issue 20: a mapping that works the first time
# --------------------------------------------------------------------------

#: the same fixture as tests/canio/test_codec.py's (a 16-byte message besides)
FD_DBC = (REPO / "tests" / "files" / "dbc" / "ford-fd-flagged-8-byte.dbc").read_text()


def test_an_fd_flagged_8_byte_message_is_a_warning_not_a_call_for_bus_fd(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "ford.dbc").write_text(FD_DBC)
    cfg_file = tmp_path / "ford.yaml"
    cfg_file.write_text(
        "dbc: ford.dbc\nalarm: {enabled: false}\nsignals:\n"
        "  speed:\n    FL: {message: WheelSpeed, signal: WhlFl_W_Meas}\n"
        "    FR: {message: WheelSpeed, signal: WhlFl_W_Meas}\n  torque: none\n"
    )
    assert main(["check-config", "-c", str(cfg_file)]) == 0
    out, err = capsys.readouterr()
    assert "config OK" in out
    assert "bus.fd is false" not in err
    # one warning for the message, at its first use, not one per wheel
    (line,) = [ln for ln in err.splitlines() if "WheelSpeed" in ln]
    assert (
        "signals.speed.FL.message (line 5): the DBC flags WheelSpeed CAN FD, but it is 8 bytes "
        "long: classic frames of it are decoded" in line
    ), line
    assert "Set bus.fd: true only if the bus carries CAN FD frames" in line, line
    assert "signals.integrity.WheelSpeed.frame_format: classic" in line, line


def test_frame_format_errors(tmp_path: Path) -> None:
    (tmp_path / "ford.dbc").write_text(FD_DBC)
    head = "dbc: ford.dbc\nalarm: {enabled: false}\n"
    probs = problems_of(
        head + "signals:\n  speed: {FL: {message: LongFd, signal: Whl_W}}\n  torque: none\n",
        base=tmp_path,
    )
    assert probs == [
        "signals.speed.FL.message (line 4): LongFd is a CAN FD message of 16 bytes (a classic "
        "frame holds at most 8) but bus.fd is false"
    ]
    probs = problems_of(
        head + "signals:\n  speed: {FL: {message: LongFd, signal: Whl_W}}\n  torque: none\n"
        "  integrity: {LongFd: {frame_format: classic}}\n",
        base=tmp_path,
    )
    assert probs == [
        "signals.integrity.LongFd.frame_format (line 6): classic, but LongFd is 16 bytes long "
        "in the DBC: a classic frame holds at most 8"
    ]
    probs = problems_of(
        head + "signals:\n  speed: {FL: {message: WheelSpeed, signal: WhlFl_W_Meas}}\n"
        "  torque: none\n  integrity: {WheelSpeed: {frame_format: fd}}\n",
        base=tmp_path,
    )
    assert probs == [
        "signals.integrity.WheelSpeed.frame_format (line 6): fd, but bus.fd is false: no CAN "
        "FD frame of WheelSpeed is received"
    ]
    probs = problems_of(
        head + "signals:\n  speed: {FL: {message: WheelSpeed, signal: WhlFl_W_Meas}}\n"
        "  torque: none\n  integrity: {WheelSpeed: {frame_format: clasic}}\n",
        base=tmp_path,
    )
    assert probs == [
        "signals.integrity.WheelSpeed.frame_format (line 6): 'clasic' is not one of auto, "
        "classic, fd; did you mean classic?"
    ]
    cfg = parse_config(
        head + "bus: {fd: true}\nsignals:\n  speed: {FL: {message: LongFd, signal: Whl_W}}\n"
        "  torque: none\n",
        base_dir=tmp_path,
    )
    assert not cfg.warnings or not any("LongFd" in w for w in cfg.warnings)


_SEVEN_SIGNALS = """signals:
  speed:
    FL: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_FL}
    FR: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_FR}
    RL: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RL}
    RR: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RR}
  torque:
    sources:
      - {message: POWERTRAIN_DATA, signal: ENGINE_TORQUE, gain: 1.0, wheels: [FL, FR]}
  integrity:
    WHEEL_SPEEDS: {counter: COUNTER}
"""


def test_a_dbc_without_messages_is_one_error_naming_the_file(tmp_path: Path) -> None:
    dbc = tmp_path / "header_only.dbc"
    dbc.write_text('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: EON\n')
    probs = problems_of(f"dbc: header_only.dbc\n{_SEVEN_SIGNALS}", base=tmp_path)
    assert probs == [
        f"dbc (line 1): {dbc.resolve()} loads but defines no messages (no BO_ entry): is it "
        "a template that must be generated first (as opendbc's dbc/generator/ files are), or "
        "a fragment of the vehicle's DBC?"
    ]


def test_an_ungenerated_opendbc_template_is_named_as_such(tmp_path: Path) -> None:
    dbc = tmp_path / "honda_civic_ex_2022_can.dbc"  # opendbc's generator input: imports only
    dbc.write_text('CM_ "IMPORT _honda_common.dbc";\nCM_ "IMPORT _bosch_2018.dbc";\n')
    probs = problems_of(f"dbc: {dbc.name}\n{_SEVEN_SIGNALS}", base=tmp_path)
    assert probs == [
        f"dbc (line 1): {dbc.resolve()} loads but defines no messages (no BO_ entry); it "
        'imports _honda_common.dbc, _bosch_2018.dbc (CM_ "IMPORT ..."), which cantools does '
        "not follow: it looks like an opendbc generator template, use the generated DBC "
        "(opendbc/dbc/*_generated.dbc)"
    ]
    # a template with messages of its own loads; the missing ones are explained once
    dbc.write_text(
        dbc.read_text() + 'BO_ 401 GEARBOX: 8 PCM\n SG_ GEAR : 39|8@0+ (1,0) [0|255] "" EON\n'
    )
    probs = problems_of(
        f"dbc: {dbc.name}\nalarm: {{enabled: false}}\n{_SEVEN_SIGNALS}", base=tmp_path
    )
    assert len(probs) == 6, probs  # 4 wheels, the torque source, the integrity entry
    for p in probs:
        assert "no message 'WHEEL_SPEEDS' in the DBC" in p or "POWERTRAIN_DATA" in p, p
        assert p.endswith(
            "(honda_civic_ex_2022_can.dbc imports _honda_common.dbc, _bosch_2018.dbc "
            '(CM_ "IMPORT ..."), which cantools does not follow: the messages defined there '
            "are missing (opendbc's generated DBC has them))"
        ), p
    text = (
        f"dbc: {dbc.name}\nalarm: {{enabled: false}}\n"
        "signals: {speed: {FL: {message: GEARBOX, signal: GEAR, unit: km/h}}, torque: none}\n"
    )
    cfg = parse_config(text, base_dir=tmp_path)
    (w,) = [w for w in cfg.warnings if "IMPORT" in w]
    assert w.startswith(f"dbc (line 1): {dbc.name} imports _honda_common.dbc, "
                        "_bosch_2018.dbc"), w
    assert "the messages defined there are missing" in w, w


UNFLAGGED_EXT_DBC = """VERSION ""
NS_ :
BS_:
BU_: ECU
BO_ 419358016 KINEMATICS: 8 ECU
 SG_ W_FL : 7|16@0+ (0.01,0) [0|600] "rad/s" ECU
 SG_ W_FR : 23|16@0+ (0.01,0) [0|600] "rad/s" ECU
BO_ 1024 OTHER: 8 ECU
 SG_ X : 0|8@1+ (1,0) [0|255] "" ECU
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
CM_ SG_ 419358016 W_FL "front left";
BA_ "GenMsgCycleTime" BO_ 419358016 20;
VAL_ 1024 X 1 "one";
"""


def test_a_29_bit_id_without_the_extended_flag_is_taken_as_extended(tmp_path: Path) -> None:
    """cantools refuses the whole DBC (strict or not: "Standard frame id 0x18fee540 is
    more than 11 bits"), as for two IDs of opendbc's Honda DBCs; an 11-bit ID cannot be
    that large, so the ID is read as 29-bit, with a warning, and its frames are used."""
    import cantools

    from tfdaemon.canio.codec import Codec

    (tmp_path / "honda.dbc").write_text(UNFLAGGED_EXT_DBC)
    for strict in (True, False):
        with pytest.raises(Exception, match="is more than 11 bits in message KINEMATICS"):
            cantools.database.load_file(str(tmp_path / "honda.dbc"), strict=strict)
    text = (
        "dbc: honda.dbc\nalarm: {enabled: false}\nsignals:\n  torque: none\n"
        "  speed: {FL: {message: KINEMATICS, signal: W_FL}, FR: {message: KINEMATICS, "
        "signal: W_FR}}\n  integrity: {KINEMATICS: {timeout_periods: 5}}\n"
    )
    cfg = parse_config(text, base_dir=tmp_path)
    assert cfg.warnings[0] == (
        "dbc (line 1): KINEMATICS has the frame ID 0x18FEE540, more than 11 bits, but "
        "honda.dbc does not mark it extended (a DBC writes a 29-bit ID with bit 31 set, "
        "BO_ 2566841664): it is taken as a 29-bit ID"
    ), cfg.warnings
    msg = cfg.db.get_message_by_name("KINEMATICS")
    assert (msg.frame_id, msg.is_extended_frame, msg.cycle_time) == (0x18FEE540, True, 20)
    assert msg.get_signal_by_name("W_FL").comment == "front left"  # references follow
    assert cfg.db.get_message_by_name("OTHER").is_extended_frame is False
    codec = Codec.from_config(cfg)
    assert codec.can_filters() == [{"can_id": 0x18FEE540, "can_mask": 0x1FFFFFFF,
                                    "extended": True}]
    data = bytes.fromhex("03E807D000000000")
    out = codec.decode(0x18FEE540, data, 0.0, is_extended=True)  # the bus's frame
    assert out is not None and out.omega_rad_s[:2] == pytest.approx((10.0, 20.0))


def test_an_unflagged_29_bit_id_and_another_problem_reports_the_other(tmp_path: Path) -> None:
    (tmp_path / "ovl.dbc").write_text(
        UNFLAGGED_EXT_DBC + 'BO_ 12 FOO: 8 ECU\n SG_ A : 0|16@1+ (1,0) [0|0] "km/h" ECU\n'
        ' SG_ B : 8|8@1+ (1,0) [0|0] "" ECU\n'
    )
    text = (
        "dbc: ovl.dbc\nsignals: {speed: {FL: {message: KINEMATICS, signal: W_FL}}, "
        "torque: none}\n"
    )
    (p,) = problems_of(text, base=tmp_path)
    assert p.startswith(f"dbc (line 1): cannot load DBC {tmp_path.resolve()}/ovl.dbc: "), p
    assert "overlapping" in p and p.endswith("(it loads with dbc_strict: false)"), p
    cfg = parse_config(
        text + "dbc_strict: false\nalarm: {enabled: false}\n", base_dir=tmp_path
    )
    assert cfg.db.get_message_by_name("KINEMATICS").is_extended_frame
    assert any("KINEMATICS has the frame ID 0x18FEE540" in w for w in cfg.warnings)


@pytest.mark.parametrize(("scale", "rc"), [(1.0, 0), (10.0, 1), (-1.0, 1)])
def test_check_config_with_a_log_checks_the_torque_mapping(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], scale: float, rc: int
) -> None:
    """``--log``: the brake-accel drive (simulated with the reference car's exact
    torques) replayed through the reference config with every torque scaled by
    ``scale``. Right: the braking fit's slope is near 1 and nothing is found. Ten
    times too large: the rolling wheels imply more than 1.5 of friction and the slope
    is near 10, so it says to scale by about 0.1, exit 1. The wrong sign: slope near
    -1, exit 1."""
    log = tmp_path / "brake-accel.log"
    assert main(["simulate", "brake-accel", "-o", str(log)]) == 0
    capsys.readouterr()
    sets = []
    for w in ("FL", "FR", "RL", "RR"):
        sets += ["--set", f"signals.torque.{w}.scale={abs(scale)}",
                 "--set", f"signals.torque.{w}.sign={1 if scale > 0 else -1}"]
    assert main(["check-config", "-c", str(REF_CONFIG), *sets, "--log", str(log)]) == rc
    cap = capsys.readouterr()
    line = next(x for x in cap.out.splitlines() if x.startswith(f"log {log}:"))
    brake = float(line.split("brake slope ")[1].split()[0])
    assert brake == pytest.approx(scale, rel=0.25), line
    if rc == 0:
        assert "torque:" not in cap.err
    elif scale > 0:
        factor = float(cap.err.split("scale them by ")[1].split()[0])
        assert factor == pytest.approx(1.0 / scale, rel=0.25) and "implies up to" in cap.err
    else:
        assert "wrong sign" in cap.err


def test_check_config_with_a_log_that_decodes_nothing_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "other.log"
    log.write_text("(0.000000) can0 123#0011223344556677\n(0.010000) can0 123#0011223344556677\n")
    assert main(["check-config", "-c", str(REF_CONFIG), "--log", str(log)]) == 1
    err = capsys.readouterr().err
    assert str(log) in err and "Traceback" not in err
