"""Scenario files: loading, precise errors, the shipped library and its ground truth."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import numpy as np
import pytest
import yaml

from tfdaemon.core.types import WHEELS
from tfdaemon.errors import ConfigError
from tfdaemon.sim.plant import Drive
from tfdaemon.sim.profiles import PathSpec, Turn, wheel_speed_factors
from tfdaemon.sim.scenario import (
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    list_scenarios,
    load_scenario,
    load_scenario_text,
    scenario_from_dict,
)

SHIPPED = ["brake-accel", "city-junctions", "dry-wet-snow", "highway-1h", "paper-jump",
           "paper-shift"]
SLIP = 0.05  # |vr| [m/s] above which a wheel counts as slipping (excited)
STUCK = 1e-3  # |vr| [m/s] below which a wheel counts as stuck

MINIMAL: dict[str, Any] = {
    "name": "t",
    "description": "test",
    "duration_s": 2.0,
    "initial": {"speed_m_s": 20.0},
    "inputs": {"torque_nm": {"all": {"knots": [[0, 0], [1, 300]]}}},
    "theta": {"all": "dry"},
    "expect": {"faults": []},
}


def doc(**changes: Any) -> dict[str, Any]:
    d = copy.deepcopy(MINIMAL)
    for k, v in changes.items():
        d[k] = v
    return d


def problems(d: Any) -> list[str]:
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(d, source="x.yaml")
    return ei.value.problems


_DRIVES: dict[str, Drive] = {}


def drive(name: str) -> Drive:
    """Simulate a shipped scenario once per test session (highway-1h: first 120 s)."""
    if name not in _DRIVES:
        sc = load_scenario(name)
        if name == "highway-1h":
            sc = dataclasses.replace(sc, case=dataclasses.replace(sc.case, duration_s=120.0))
        _DRIVES[name] = sc.simulate()
    return _DRIVES[name]


def window(tr: Any, t0: float, t1: float) -> np.ndarray:
    return (tr.t_s >= t0) & (tr.t_s <= t1)


# ---------------------------------------------------------------------------
# Loading and errors
# ---------------------------------------------------------------------------


def test_minimal_loads() -> None:
    sc = scenario_from_dict(doc())
    assert isinstance(sc, Scenario)
    assert sc.case.params.name == "passenger-car"
    assert sc.expect.fault_free
    assert sc.options.truth_rate_hz == 1000.0
    p = sc.case.torque_nm
    assert p is not None and float(p[2](0.5)) == pytest.approx(150.0)


def test_library_is_complete() -> None:
    assert set(SHIPPED) <= set(list_scenarios())
    assert (SCENARIO_DIR / "README.md").exists()


@pytest.mark.parametrize("name", sorted(set(SHIPPED) | set(list_scenarios())))
def test_every_library_scenario_loads(name: str) -> None:
    sc = load_scenario(name)
    assert sc.name == name
    assert len(sc.description) > 200  # says when the wheels are excited
    assert "excit" in sc.description or "stuck" in sc.description


def test_scenario_error_is_a_config_error() -> None:
    assert issubclass(ScenarioError, ConfigError)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"duration_s": -1}, "x.yaml: duration_s: must be > 0, got -1"),
        ({"duration_s": "ten"}, "duration_s: must be a number, got a string ('ten')"),
        ({"theta": {"all": "ice"}}, "theta.all: unknown surface 'ice'"),
        ({"theta": {"XX": 1.0}}, "theta.XX: unknown key"),
        ({"theta": {"FL": 1.0}}, "theta: no theta for wheel(s) FR, RL, RR"),
        ({"theta": {"all": {"base": 1.0, "fault": []}}}, "theta.all.fault: unknown key"),
        ({"theta": {"all": {"base": 1.0, "faults": [{"jump": {"at_s": 1.0}}]}}},
         "theta.all.faults[0].jump: give exactly one of to and by"),
        ({"theta": {"all": {"base": 1, "faults": [
            {"drift": {"onset_s": 1, "rate_per_s": "x"}}]}}},
         "theta.all.faults[0].drift.rate_per_s: must be a number"),
        ({"inputs": {"torque_nm": {"all": {"segments": [
            {"hold": 1}, {"ramp": {"to": "a", "duration_s": 1}}]}}}},
         "inputs.torque_nm.all.segments[1].ramp.to: must be a number"),
        ({"inputs": {"torque_nm": {"all": {"segments": [{"wait": 1}]}}}},
         "inputs.torque_nm.all.segments[0].wait: unknown segment"),
        ({"inputs": {"torque_nm": {"all": {"knots": [[1, 0], [0, 1]]}}}},
         "inputs.torque_nm.all.knots: knot times must not decrease"),
        ({"inputs": {}}, "inputs: give exactly one of torque_nm and driver"),
        ({"inputs": {"driver": {"target_speed_m_s": 20, "driven_axle": "middle"}}},
         "inputs.driver.driven_axle: must be one of front, rear, all"),
        ({"vehicle": "truck"}, "vehicle: unknown vehicle preset 'truck'"),
        ({"vehicle": {"mass_kg": -3}}, "vehicle: mass_kg must be > 0"),
        ({"vehicle": {"tire": {"mu_s": 0.3}}}, "vehicle.tire: need 0 < mu_c <= mu_s <= 1"),
        ({"sensor": {"speed": {"drop_prob": 2}}}, "sensor.speed.drop_prob: must be <= 0.999"),
        ({"sensor": {"torque": {"period": 0.01}}}, "sensor.torque.period: unknown key"),
        ({"sim": {"engine": "fortran"}}, "sim.engine: must be one of auto, python, numpy"),
        ({"expect": {"faults": [{"wheel": "FL", "type": "shift", "onset_s": 1}]}},
         "expect.faults[0].leaves_band_s: is required for a shift fault"),
        ({"expect": {"faults": [{"wheel": "XL", "type": "jump", "onset_s": 1}]}},
         "expect.faults[0].wheel: must be one of FL, FR, RL, RR"),
        ({"expect": {}}, "expect.faults: is required"),
        ({"speed": 3}, "x.yaml: speed: unknown key"),
    ],
)
def test_errors_name_the_key_path(change: dict[str, Any], expected: str) -> None:
    got = problems(doc(**change))
    assert any(expected in p for p in got), got


def turn(**changes: Any) -> dict[str, Any]:
    t: dict[str, Any] = {"at_s": 0.5, "duration_s": 1.0, "radius_m": 10, "direction": "left",
                         "ramp_s": 0.4}
    t.update(changes)
    return t


def test_path_section_loads() -> None:
    sc = scenario_from_dict(doc(path={"track_m": 1.6, "turns": [
        turn(), {"at_s": 1.5, "duration_s": 0.5, "radius_m": 3, "direction": "right",
                 "ramp_s": 0.25}]}))
    assert sc.case.path == PathSpec((Turn(0.5, 1.0, 10.0, "left", 0.4),
                                     Turn(1.5, 0.5, 3.0, "right", 0.25)), track_m=1.6)
    assert scenario_from_dict(doc()).case.path is None
    assert scenario_from_dict(doc(path={"turns": []})).case.path == PathSpec()
    plain = {k: v for k, v in turn(duration_s=2.0).items() if k != "ramp_s"}
    p = scenario_from_dict(doc(path={"turns": [plain]})).case.path
    assert p is not None and p.turns[0].ramp_s == 1.0  # the default ramp


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        ([turn()], "x.yaml: path: must be a mapping, got a list"),
        ({}, "x.yaml: path.turns: is required"),
        ({"turns": "none"}, "x.yaml: path.turns: must be a list, got a string ('none')"),
        ({"turns": [], "wheelbase": 2.7},
         "x.yaml: path.wheelbase: unknown key (expected one of: track_m, wheelbase_m, turns)"),
        ({"turns": [], "track_m": 0}, "x.yaml: path.track_m: must be > 0, got 0"),
        ({"turns": [], "wheelbase_m": "long"},
         "x.yaml: path.wheelbase_m: must be a number, got a string ('long')"),
        ({"turns": [3]}, "x.yaml: path.turns[0]: must be a mapping, got int (3)"),
        ({"turns": [{"at_s": 0.5, "radius_m": 10, "direction": "left"}]},
         "x.yaml: path.turns[0].duration_s: is required"),
        ({"turns": [turn(angle=90)]},
         "x.yaml: path.turns[0].angle: unknown key (expected one of: at_s, duration_s, "
         "radius_m, direction, ramp_s)"),
        ({"turns": [turn(radius_m=2)]}, "x.yaml: path.turns[0].radius_m: must be >= 3, got 2"),
        ({"turns": [turn(direction="up")]},
         "x.yaml: path.turns[0].direction: must be one of left, right, got 'up'"),
        ({"turns": [turn(at_s=-1)]}, "x.yaml: path.turns[0].at_s: must be >= 0, got -1"),
        ({"turns": [turn(ramp_s=0)]}, "x.yaml: path.turns[0].ramp_s: must be > 0, got 0"),
        ({"turns": [turn(ramp_s=0.6)]},
         "x.yaml: path.turns[0]: duration_s must be >= 2 ramp_s = 1.2 (a ramp in and a ramp "
         "out), got 1.0"),
        ({"turns": [turn(at_s=2.0)]}, "x.yaml: path.turns[0].at_s: 2 is not before duration_s 2"),
        ({"turns": [turn(), turn(at_s=1.2)]},
         "x.yaml: path.turns[1]: starts at 1.2 s, before the previous turn ends (at_s + "
         "duration_s = 1.5 s); turns must be in time order and must not overlap"),
        ({"track_m": 7, "turns": [turn(radius_m=3)]},
         "x.yaml: path.turns[0]: radius_m 3 m is not larger than half the track (track_m / 2 "
         "= 3.5 m): the inner rear wheel would not roll forward"),
    ],
)
def test_path_errors_name_the_key_path(path: Any, expected: str) -> None:
    got = problems(doc(path=path))
    assert expected in got, got


def test_several_path_problems_at_once() -> None:
    got = problems(doc(duration_s=0, path={"track_m": -1, "turns": [
        turn(radius_m="tight"), turn(direction="straight"), turn(at_s=1.0)]}))
    text = "\n".join(got)
    assert "duration_s: must be > 0" in text
    assert "path.track_m: must be > 0" in text
    assert "path.turns[0].radius_m: must be a number" in text
    assert "path.turns[1].direction: must be one of left, right" in text
    assert len(got) == 4, got


def test_missing_keys_are_all_reported() -> None:
    got = problems({"name": "x"})
    for key in ("description", "duration_s", "initial", "inputs", "theta", "expect"):
        assert any(f"{key}: is required" in p for p in got), got


def test_several_problems_at_once() -> None:
    got = problems(doc(duration_s=0, seed=-1, theta={"all": "mud"}))
    assert len(got) == 3


def test_consistency_with_the_fault_ground_truth() -> None:
    jumpy = {"all": "dry", "FL": {"base": "dry", "faults": [{"jump": {"at_s": 1.0, "to": 3}}]}}
    got = problems(doc(theta=jumpy))
    assert any("theta.FL: jumps at t=1 s but expect.faults lists no fault for FL" in p
               for p in got), got
    ok = scenario_from_dict(doc(theta=jumpy, expect={
        "faults": [{"wheel": "FL", "type": "jump", "onset_s": 1.0}]}))
    assert ok.expect.faults[0].wheel_index == 0
    got = problems(doc(theta=jumpy, expect={
        "faults": [{"wheel": "FL", "type": "jump", "onset_s": 1.5}]}))
    assert any("expect.faults[0]: theta.FL has no jump at onset_s=1.5" in p for p in got), got
    drift = {"all": 2.5, "FL": {"base": 2.5, "faults": [
        {"drift": {"onset_s": 0.5, "rate_per_s": 2.0}}]}}
    got = problems(doc(theta=drift, expect={
        "faults": [{"wheel": "FL", "type": "shift", "onset_s": 0.5, "leaves_band_s": 1.2}]}))
    assert any("expect.faults[0].leaves_band_s: says 1.2 s but theta.FL leaves the band at "
               "1.500 s" in p for p in got), got
    fast_road = {"all": {"road": {"transition_rate_per_s": 0.5, "surfaces": [[0, "dry"],
                                                                           [0.5, "wet"]]}}}
    got = problems(doc(theta=fast_road))
    assert any("faster than expect.band.tau_per_s" in p for p in got), got


def test_yaml_syntax_error_names_the_line() -> None:
    with pytest.raises(ScenarioError, match=r"not valid YAML \(line 2"):
        load_scenario_text("name: x\n  bad: [\n", source="bad.yaml")


def test_a_yaml_syntax_error_in_a_scenario_file_names_the_line_of_the_mistake(
    tmp_path,
) -> None:
    lines = (SCENARIO_DIR / "paper-jump.yaml").read_text().splitlines(keepends=True)
    n = next(k for k, ln in enumerate(lines) if ln.startswith("duration_s:"))
    lines[n] = lines[n].replace("duration_s:", "duration_s")
    p = tmp_path / "broken.yaml"
    p.write_text("".join(lines))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(p))
    (prob,) = exc.value.problems
    assert prob == (
        f"{p}: not valid YAML (line {n + 1}, column 1): could not find expected ':' "
        f"(while scanning a simple key; noticed at line {n + 2}, column 1)"
    )


def test_the_first_sentence_of_a_description_is_whole() -> None:
    from tfdaemon.sim.scenario import first_sentence

    assert first_sentence(load_scenario("paper-jump").description) == (
        "The paper's jump fault (Section 4, Figs. 2-3) on a passenger car: theta of the "
        "front-left wheel jumps from 1 (dry) to 3 at t = 5 s; the other wheels stay at 1.")
    assert first_sentence("One hour, e.g. on a highway. Then more.") == (
        "One hour, e.g. on a highway.")
    assert first_sentence("  No full stop at all ") == "No full stop at all"


def test_simulate_list_shows_each_first_sentence_whole_wrapped_to_the_terminal(
    capsys, monkeypatch
) -> None:
    """Issue 18: --list cut paper-jump's description at 'Figs'."""
    from tfdaemon.cli import main
    from tfdaemon.sim.scenario import first_sentence

    monkeypatch.setenv("COLUMNS", "72")
    assert main(["simulate", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(map(len, lines)) <= 72, lines
    entries: dict[str, list[str]] = {}
    for ln in lines:
        if ln[:1] != " ":
            name, _dur, _s, text = ln.split(maxsplit=3)
            entries[name] = [text]
        else:
            entries[name].append(ln.strip())
    assert sorted(entries) == list_scenarios()
    for name, parts in entries.items():
        assert " ".join(parts) == first_sentence(load_scenario(name).description), name
    assert len(entries["paper-jump"]) > 1  # wrapped, not cut


def test_unknown_scenario_name() -> None:
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario("no-such-thing")


def test_round_trip_of_a_shipped_file() -> None:
    text = (SCENARIO_DIR / "paper-jump.yaml").read_text()
    a = load_scenario_text(text)
    b = scenario_from_dict(yaml.safe_load(text))
    assert a.case == b.case and a.expect == b.expect


def test_with_seed() -> None:
    sc = scenario_from_dict(doc())
    assert sc.with_seed(5).seed == 5 and sc.seed == 0


# ---------------------------------------------------------------------------
# The shipped scenarios run and keep their promises
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs(name: str) -> None:
    sc = load_scenario(name)
    d = drive(name)
    tr = d.truth
    assert np.all(np.isfinite(tr.omega_rad_s)) and np.all(np.isfinite(tr.z_m))
    assert tr.v_m_s.min() >= 0 and tr.omega_rad_s.min() >= 0
    assert d.speed.t_s.size > 0.9 * tr.t_s[-1] / sc.case.sensor.speed.period_s
    band = sc.expect.band
    faulty = {f.wheel_index for f in sc.expect.faults}
    for i in range(4):
        if i not in faulty:
            assert band.low <= tr.theta[:, i].min() and tr.theta[:, i].max() <= band.high
    for e in sc.expect.excited:
        sel = window(tr, e.from_s, e.to_s)
        slipping = np.abs(tr.vr_m_s[sel, WHEELS.index(e.wheel)]) > SLIP
        assert slipping.mean() > 0.5, (name, e)


def test_paper_jump_excites_only_the_faulty_wheel() -> None:
    sc = load_scenario("paper-jump")
    (f,) = sc.expect.faults
    assert (f.wheel, f.type, f.onset_s) == ("FL", "jump", 5.0)
    tr = drive("paper-jump").truth
    i = f.wheel_index
    before = window(tr, 3.5, f.onset_s - 1e-6)
    after = window(tr, f.onset_s + 0.05, 9.5)
    assert np.all(tr.theta[before, i] == 1.0) and np.all(tr.theta[after, i] == 3.0)
    # before the jump every wheel is stuck under the 450 N m braking
    assert np.abs(tr.vr_m_s[before]).max() < STUCK
    assert np.allclose(tr.mu[before], tr.mu[before].mean(), atol=0.01)
    assert -0.4 < tr.mu[before].mean() < -0.34
    # after it the faulty wheel slips and the others stay stuck
    assert np.abs(tr.vr_m_s[after, i]).mean() > 0.1
    others = [k for k in range(4) if k != i]
    assert np.abs(tr.vr_m_s[after][:, others]).max() < STUCK
    # slides within about 30 ms of the jump
    onset = tr.t_s[np.argmax((tr.t_s >= f.onset_s) & (np.abs(tr.vr_m_s[:, i]) > SLIP))]
    assert f.onset_s < onset < f.onset_s + 0.03
    assert tr.v_m_s[-1] > 3.0  # still moving at the end


def test_paper_shift_leaves_the_band_while_excited() -> None:
    sc = load_scenario("paper-shift")
    (f,) = sc.expect.faults
    assert f.type == "shift" and f.leaves_band_s == pytest.approx(10.0)
    tr = drive("paper-shift").truth
    i = f.wheel_index
    k = np.argmax(tr.theta[:, i] > sc.expect.band.high)
    assert tr.t_s[k] == pytest.approx(10.0, abs=2e-3)
    drifting = window(tr, f.onset_s, sc.duration_s)
    assert (np.abs(tr.vr_m_s[drifting, i]) > SLIP).mean() > 0.6
    others = [k for k in range(4) if k != i]
    assert np.abs(tr.vr_m_s[window(tr, 3.0, 14.0)][:, others]).max() < STUCK
    assert np.all(tr.theta[:, others] == 2.5)


def test_dry_wet_snow_surfaces() -> None:
    tr = drive("dry-wet-snow").truth
    at = {t: int(np.argmin(np.abs(tr.t_s - t))) for t in (10.0, 27.5, 40.0, 70.0)}
    assert np.allclose(tr.theta[at[10.0]], 1.0)
    assert np.allclose(tr.theta[at[27.5]], 1.75)
    assert np.allclose(tr.theta[at[40.0]], 2.5)
    assert np.allclose(tr.theta[at[70.0]], 4.0)
    # on dry nothing slides, whatever the driver does (only brief transients)
    assert (np.abs(tr.vr_m_s[tr.t_s < 20.0]) > SLIP).mean() < 0.01


def test_highway_is_unexcited_and_within_band() -> None:
    sc = load_scenario("highway-1h")
    assert sc.duration_s == 3600.0
    tr = drive("highway-1h").truth  # first 120 s
    assert np.abs(tr.vr_m_s).max() < 0.05
    var = tr.theta - 1.0
    assert np.abs(var).max() <= 0.3 + 1e-9
    assert np.abs(np.diff(tr.theta, axis=0)).max() / np.diff(tr.t_s).min() <= 0.05 + 1e-9
    assert not np.allclose(tr.theta[:, 0], tr.theta[:, 1])  # independent per wheel


@pytest.mark.slow
def test_highway_full_hour() -> None:
    sc = load_scenario("highway-1h")
    d = sc.simulate()
    tr = d.truth
    assert tr.t_s[-1] == pytest.approx(3600.0)
    assert d.speed.t_s.size > 350_000
    assert np.abs(tr.vr_m_s).max() < 0.05
    assert d.stats["wall_s"] < 60.0


def test_city_junctions_rolls_every_wheel_on_its_own_path() -> None:
    """Fault-free and unexcited in tight turns: the wheel speeds differ by the curve's
    geometry (up to 27 %, 0.75 m/s from the vehicle's speed), the true slip against each
    wheel's own ground speed stays below 0.08 m/s; the junction exits have drive torque
    on, and the bend is braked with the curvature held."""
    sc = load_scenario("city-junctions")
    assert sc.expect.fault_free and not sc.expect.excited
    path = sc.case.path
    assert path is not None and len(path.turns) == 8
    assert min(t.radius_m for t in path.turns) == 8.0
    tr = drive("city-junctions").truth
    r = sc.params.vehicle.wheel_radius_m
    # stuck: the micro-slip of torque changes only, as on a straight road (brake-accel)
    assert np.abs(tr.vr_m_s).max() < 0.08
    assert np.median(np.abs(tr.vr_m_s)) < 1e-4 and (np.abs(tr.vr_m_s) < 0.03).mean() > 0.98
    assert np.abs(tr.v_m_s[:, None] - r * tr.omega_rad_s).max() > 0.7  # against the vehicle
    j2 = window(tr, 28.0, 29.0)  # the R 8 m left junction, curvature held
    u, y = 1.55 / 2 / 8.0, 2.7 / 8.0
    _, k_fr, k_rl, _ = wheel_speed_factors(1 / 8.0, 1.55, 2.7)
    assert np.allclose(tr.speed_factor[j2, 1], k_fr) and np.allclose(tr.speed_factor[j2, 2], k_rl)
    ratio = tr.omega_rad_s[j2, 1] / tr.omega_rad_s[j2, 2]  # outer front / inner rear
    # the geometric 1.27 (the driven FR's micro-slip after the 28 s speed knot: 1 %)
    assert np.allclose(ratio, np.hypot(1 + u, y) / (1 - u), rtol=0.015)
    assert ratio.min() > 1.25
    for t_exit in (10.5, 29.5, 93.0, 107.0):  # accelerating out of each junction
        assert np.all(tr.torque_nm[window(tr, t_exit, t_exit + 0.3), :2] < -100.0), t_exit
    bend = window(tr, 70.3, 71.8)
    assert np.all(tr.torque_nm[bend] > 100.0)
    assert np.allclose(tr.speed_factor[bend, 2], 1 - 1.55 / 2 / 25.0)


def test_speed_sensor_failures_read_zero_or_freeze_and_bad_ones_are_named() -> None:
    """sensor.speed.failures breaks a wheel's signal, not its physics: FL reads 0 in
    [1, 2) s and RR repeats its 0.5 s value from then on; the truth is untouched. A bad
    item is reported with its key path."""
    sc = scenario_from_dict(doc(sensor={"speed": {"failures": [
        {"wheel": "FL", "from_s": 1.0, "to_s": 2.0},
        {"wheel": "RR", "from_s": 0.5, "mode": "frozen"}]}}))
    d = sc.simulate()
    t, om = d.speed.t_s, d.speed.omega_rad_s
    dead = (t >= 1.01) & (t < 1.99)
    assert dead.any() and np.all(om[dead, 0] == 0.0)
    assert np.all(om[t < 0.99, 0] > 0.0) and np.all(om[t > 2.01, 0] > 0.0)
    frozen = om[t > 0.51, 3]
    assert frozen.size and np.all(frozen == frozen[0])
    assert d.truth.omega_rad_s[:, 0].min() > 0.0  # the wheel itself rolls on
    got = problems(doc(sensor={"speed": {"failures": [
        {"wheel": "XX", "from_s": 1.0}, {"wheel": "FL", "from_s": 2.0, "to_s": 1.0},
        {"wheel": "FR", "from_s": 1.0, "mode": "stuck"}]}}))
    text = "\n".join(got)
    assert "sensor.speed.failures[0].wheel" in text
    assert "sensor.speed.failures[1]" in text and "to_s must be after from_s" in text
    assert "sensor.speed.failures[2].mode" in text
