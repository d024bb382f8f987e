"""``tfdaemon evaluate``: a small seeded matrix end to end, and scoring against known drives.

* Known drives: the demo (FL's theta jumps 1 -> 3 at 20 s under braking, so FL slips at
  once) must be labelled observable and detected on FL within 0.6 s, on no other
  wheel; the same jump moved into the coasting phase (15 s: no torque, FL stuck) must
  be labelled unobservable, excited later. paper-shift's documented excitation windows
  (FL alone from about 2 s to 14 s) must be what the labelling computes.
* The CLI on a seeded matrix: the JSON schema, and every drive's score re-derived from
  its alarms and its truth label re-derived from a fresh simulation of that drive.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from typing import Any

import numpy as np
import pytest

from tfdaemon.app import Gains
from tfdaemon.cli import main
from tfdaemon.config import Config
from tfdaemon.core.params import ModelParams
from tfdaemon.core.types import WHEELS
from tfdaemon.sim import profiles as pr
from tfdaemon.sim.evaluate import (
    IDENT_CARRY_MARGIN,
    PLANT_RTOL,
    DriveSpec,
    EvalContext,
    FaultTruth,
    MatrixSpec,
    _beyond_error,
    _fault_stats,
    _targets,
    draw_drive,
    excited_alone,
    identifiability,
    outside_vehicle_events,
    reading_errors,
    rescore,
    run_drives,
    score_fault,
)
from tfdaemon.sim.plant import IntegratorOptions, simulate
from tfdaemon.sim.scenario import load_scenario

from .conftest import REPO

CONFIG = REPO / "config" / "tfdaemon.yaml"
SPEC = MatrixSpec()


def _demo_drive(onset_s: float) -> DriveSpec:
    sc = load_scenario("demo")
    th = list(sc.case.theta)
    base = pr.PiecewiseLinear.constant(1.0)
    th[0] = pr.ThetaSpec(base, None, (pr.Jump(onset_s, to=3.0),))
    case = dataclasses.replace(sc.case, theta=(th[0], th[1], th[2], th[3]))
    return DriveSpec("jump", 0, "demo", "dry", {}, case,
                     FaultTruth("jump", 0, onset_s, 2.0, None), ())


def test_demo_jump_under_braking_is_observable_and_detected_on_fl(
    cfg: Config, gains: Gains
) -> None:
    (row,) = run_drives(EvalContext(cfg, gains, SPEC), [_demo_drive(20.0)])
    f, s = row["fault"], row["score"]
    assert f["observable"] and f["wheel"] == "FL"
    # the brake pulse on FL alone at 1 s (healthy tire) learns 0.22 s without an alarm,
    # the ABS stop at 10 s about 0.08 s more (its cycles, against the fastest wheel):
    # rule 1's arming (rules.arm_learning_s 0.3) is at the margin. (A release's torque
    # noise once took the car for driving and FL, rolling back up, for a slip: one
    # sample more, 0.309.) The jump is judged at its first slip either way
    assert f["learned_s_at_onset"] == pytest.approx(0.30, abs=0.015)
    assert 20.0 <= f["first_excited_s"] <= 20.1
    assert s["detected"] and 0.0 < s["latency_s"] <= 0.6
    assert s["wrong_wheels"] == [] and not s["early_alarm"]
    assert {a["wheel"] for a in row["alarms"]} == {"FL"}


def test_jump_while_coasting_is_unobservable_until_the_brake(cfg: Config, gains: Gains) -> None:
    (row,) = run_drives(EvalContext(cfg, gains, SPEC), [_demo_drive(15.0)])
    f = row["fault"]
    assert not f["observable"] and f["excited_s_in_window"] == 0.0
    assert f["excited_later"] and f["first_excited_later_s"] >= 19.0  # the brake from 19 s
    assert row["score"]["wrong_wheels"] == []


def test_labelling_finds_paper_shift_documented_excitation(drive: Any, cfg: Config) -> None:
    sc, d = drive("paper-shift")
    rp = cfg.rules
    alone = excited_alone(d, rp.excitation_min_slip_m_s, rp.min_speed_m_s,
                          rp.common_mode_wheels)
    t = np.asarray(d.truth.t_s)
    (win,) = [w for w in sc.expect.excited if w.from_s > 4.0]
    sel = (t >= win.from_s) & (t <= win.to_s)
    # FL slips alone while braked (ABS cycles it below the 0.5 m/s excitation slip about
    # half of the time), never before the brake; the free-rolling wheels never
    assert alone[sel, 0].mean() > 0.4
    for a in np.arange(win.from_s, win.to_s - 1.0, 1.0):
        assert alone[(t >= a) & (t < a + 1.0), 0].any()
    assert not alone[t < 1.8, 0].any()
    assert not alone[:, 1:].any()


def test_vehicle_events_hold_slips_of_other_wheels(cfg: Config) -> None:
    """Synthetic truth at 100 Hz: FR slips 1.0-1.1 s, FL at 1.5-1.7 s (0.4 s after FR
    ended: one vehicle event with the 1 s hold) and at 2.5-2.7 s (1.4 s after: alone).
    Both FL slips are excited alone at their instants; only the second is outside
    vehicle events."""
    from types import SimpleNamespace

    rp = cfg.rules
    r = cfg.vehicle.wheel_radius_m
    t = np.round(np.arange(0.0, 4.0, 0.01), 6)
    om = np.full((t.size, 4), 20.0 / r)
    slip = 2.0 * rp.excitation_min_slip_m_s / r
    for w, (a, b) in ((1, (1.0, 1.1)), (0, (1.5, 1.7)), (0, (2.5, 2.7))):
        om[(t >= a) & (t < b), w] -= slip
    d: Any = SimpleNamespace(params=SimpleNamespace(vehicle=cfg.vehicle),
                             truth=SimpleNamespace(t_s=t, omega_rad_s=om,
                                                   speed_factor=np.ones_like(om)))
    alone = excited_alone(d, rp.excitation_min_slip_m_s, rp.min_speed_m_s,
                          rp.common_mode_wheels)
    held = outside_vehicle_events(d, alone, rp.excitation_min_slip_m_s,
                                  rp.common_mode_wheels, rp.common_mode_hold_s)
    first, second = (t >= 1.5) & (t < 1.7), (t >= 2.5) & (t < 2.7)
    assert alone[first, 0].all() and alone[second, 0].all()
    assert not held[first, 0].any() and held[second, 0].all()
    # the hold looks back, as the engine's: FR slipped first, with nothing before it
    assert held[(t >= 1.0) & (t < 1.1), 1].all()
    assert (held <= alone).all()
    # with no hold, the label is the instantaneous one
    assert np.array_equal(outside_vehicle_events(
        d, alone, rp.excitation_min_slip_m_s, rp.common_mode_wheels, 0.0), alone)


def _label(row: dict[str, Any], cfg: Config) -> tuple[bool, float]:
    """The observability label of a matrix drive, from a fresh simulation (own code)."""
    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    spec = MatrixSpec(seed=SEED)
    d = draw_drive(spec, params, 0.5, 4.5, row["kind"], row["index"])
    drive = simulate(d.case, IntegratorOptions(truth_rate_hz=100.0, rtol=PLANT_RTOL))
    f = row["fault"]
    w = WHEELS.index(f["wheel"])
    t0 = f["onset_s"] if f["type"] == "jump" else f["leaves_band_s"]
    win = spec.jump_window_s if f["type"] == "jump" else spec.shift_window_s
    om = np.asarray(drive.truth.omega_rad_s)
    t = np.asarray(drive.truth.t_s)
    r = cfg.vehicle.wheel_radius_m
    thr = cfg.rules.excitation_min_slip_m_s
    excited_s = 0.0
    for k in np.flatnonzero((t >= t0) & (t <= t0 + win)):
        ref = float(np.median(om[k]))
        slips = [abs(r * (ref - om[k, i])) >= thr for i in range(4)]
        if (slips[w] and r * ref >= cfg.rules.min_speed_m_s
                and sum(slips) < cfg.rules.common_mode_wheels):
            excited_s += 0.01
    return excited_s >= spec.min_excited_s - 1e-9, excited_s


SEED = 5


@pytest.fixture(scope="module")
def report() -> dict[str, Any]:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["evaluate", "-c", str(CONFIG), "--seed", str(SEED), "--jumps", "4",
                   "--limit-jumps", "2", "--shifts", "2", "--hours", "0.05",
                   "--free-drive-s", "90", "--batch", "2", "-j", "1", "-q", "--json"])
    assert rc == 0
    rep: dict[str, Any] = json.loads(buf.getvalue())
    return rep


def test_report_schema(report: dict[str, Any]) -> None:
    assert set(report) >= {"matrix", "config", "run", "faults", "false_alarms", "wrong_wheel",
                           "unobservable_share", "thresholds", "targets", "drives"}
    assert report["matrix"]["seed"] == SEED and report["matrix"]["fault_drives"] == 8
    assert report["matrix"]["free_drives"] == 2
    for typ in ("jump", "shift"):
        for sub in ("all", "observable", "unobservable", "unobservable_excited_later"):
            st = report["faults"][typ][sub]
            assert set(st) >= {"drives", "detected", "detection_rate", "latency_p50_s",
                               "latency_p95_s", "wrong_wheel_rate", "early_alarm_drives"}
        all_, obs, un = (report["faults"][typ][k] for k in ("all", "observable", "unobservable"))
        assert all_["drives"] == obs["drives"] + un["drives"]
        assert all_["detected"] == obs["detected"] + un["detected"]
    assert report["faults"]["jump"]["all"]["drives"] == 6
    fa = report["false_alarms"]
    assert fa["fault_free_hours"] == pytest.approx(0.05)
    assert fa["per_1000h"] == pytest.approx(fa["alarms"] / fa["fault_free_hours"] * 1000, rel=1e-3)
    for style, u in report["unobservable_share"].items():
        assert style in ("highway", "city", "braking")
        assert all(0.0 <= u[w] <= 1.0 for w in WHEELS)
    th = report["thresholds"]
    assert th["theory_rad_s"] == pytest.approx(2 / 0.3 * th["dbar"], rel=1e-3)
    assert th["configured_rad_s"] == 5.0
    assert report["matrix"]["seed_role"] == "fresh"  # seed 5 was never tuned on
    names = [t["target"] for t in report["targets"]]
    assert len(names) == 6 and all(t["result"] in ("PASS", "FAIL", "n/a")
                                   for t in report["targets"])
    # 0.05 h cannot pass a 200-h target: never PASS on too few hours
    (fa_t,) = [t for t in report["targets"] if t["target"].startswith("false alarms")]
    assert fa_t["result"] == "FAIL"


def test_fault_targets_without_fault_drives_have_no_verdict(
    report: dict[str, Any], cfg: Config, gains: Gains
) -> None:
    # a fault-free-only run (--jumps 0 --limit-jumps 0 --shifts 0) says nothing about
    # detection or wrong wheels: n/a, never PASS
    rep = rescore({**report, "drives": []}, cfg, gains)
    res = {t["target"]: t["result"] for t in rep["targets"]}
    assert res["wrong-wheel alarms"] == "n/a"
    assert res["jump |dtheta|>=1.5 identifiable: detection"] == "n/a"
    assert res["pre-onset alarms"] == "n/a"
    assert res["shift (observable): detected within 2 s of leaving the band"] == "n/a"
    assert rep["false_alarms"] == report["false_alarms"]


def test_every_drive_is_scored_against_the_fault_that_caused_it(
    report: dict[str, Any], cfg: Config
) -> None:
    rows = report["drives"]
    assert len(rows) == 8
    assert sum(r["kind"] == "jump-limit" for r in rows) == 2
    assert any(r["fault"]["observable"] for r in rows)
    assert any(r["score"]["detected"] for r in rows)
    for row in rows:
        f, s = row["fault"], row["score"]
        assert f["placement"] == ("at-limit" if row["kind"] == "jump-limit" else "random")
        assert isinstance(f["armed_at_onset"], bool) and f["learned_s_at_onset"] >= 0.0
        assert s == score_fault(f, row["alarms"])
        mine = [a for a in row["alarms"] if a["wheel"] == f["wheel"] and a["t"] >= f["onset_s"]]
        assert s["detected"] == bool(mine)
        if s["detected"]:
            ref = f["onset_s"] if f["type"] == "jump" else f["leaves_band_s"]
            assert s["latency_s"] == pytest.approx(min(a["t"] for a in mine) - ref, abs=1e-3)
            assert s["latency_s"] < 40.0
        assert s["wrong_wheels"] == sorted(
            {a["wheel"] for a in row["alarms"] if a["wheel"] != f["wheel"]
             and a["t"] >= f["onset_s"]})
        assert f["observable"] == (f["excited_s_in_window"] >= SPEC.min_excited_s - 1e-9)
    # the truth label of a few drives, recomputed from a fresh simulation
    for row in rows[:4] + [r for r in rows if r["fault"]["observable"]][:2]:
        obs, exc = _label(row, cfg)
        assert obs == row["fault"]["observable"], row
        assert exc == pytest.approx(row["fault"]["excited_s_in_window"], abs=0.021)


def test_table_output_names_targets_and_thresholds(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["evaluate", "-c", str(CONFIG), "--seed", "2", "--jumps", "1", "--shifts", "1",
               "--limit-jumps", "0", "--hours", "0", "-q"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "targets (default config):" in out and "theory (2/r) dbar" in out
    assert len([ln for ln in out.splitlines()
                if ln.strip().startswith(("PASS", "FAIL", "n/a"))]) == 6
    # seed 2 was looked at while the rules were changed: the table says so
    assert "seed 2 is a tuning seed" in out


def test_bad_matrix_arguments_are_one_line_errors(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["evaluate", "--fault-drive-s", "5", "-q"])
    err = capsys.readouterr().err
    assert rc != 0 and err.startswith("tfdaemon: error: evaluate: fault_drive_s")
    rc = main(["evaluate", "-j", "0"])
    assert rc != 0 and "-j must be >= 1" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# Identifiable jumps, the first-slip drives, and targets with their intervals
# ---------------------------------------------------------------------------


def _first_slip(cfg: Config, index: int, seed: int = SEED) -> tuple[DriveSpec, Any]:
    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    d = draw_drive(MatrixSpec(seed=seed), params, 0.5, 4.5, "jump-first", index)
    return d, simulate(d.case, IntegratorOptions(truth_rate_hz=100.0, rtol=PLANT_RTOL))


def test_a_first_slip_drive_carries_more_than_the_new_grip_and_slips_only_after(
    cfg: Config,
) -> None:
    """The drive kind keeps its promise, checked on the plant's truth with own code: the
    faulty wheel carried at least 1.15 times the grip it has after the onset for the
    lead time before it, and (without the ABS stop first) no wheel slipped before."""
    seen = 0
    for index in range(16):
        d, drive = _first_slip(cfg, index)
        f = d.fault
        assert f is not None and f.type == "jump" and d.style.startswith("first-slip")
        t = np.asarray(drive.truth.t_s)
        mu = np.abs(np.asarray(drive.truth.mu)[:, f.wheel])
        th = np.asarray(drive.truth.theta)[:, f.wheel]
        k_on = int(np.searchsorted(t, f.onset_s))
        new_grip = cfg.tire.mu_s / th[k_on + 2]
        if abs(pr.SURFACE_THETA[d.road] + f.magnitude - 5.8) < 1e-9:
            continue  # the jump was capped at theta 5.8: no promise made
        seen += 1
        # the manoeuvre began at least 0.6 s before the onset; the driver's PI needs a
        # few tenths to settle onto the demand: the last 0.2 s before the onset
        pre = (t >= f.onset_s - 0.2) & (t < f.onset_s)
        assert mu[pre].min() >= 1.1 * new_grip, (index, mu[pre].min(), new_grip)
        ident = identifiability(drive, f, cfg.rules.excitation_min_slip_m_s,
                                cfg.band.tau_per_s)
        assert ident["carried_ratio_before"] == pytest.approx(
            mu[(t >= f.onset_s - 3.0) & (t < f.onset_s)].max() * th[k_on + 2] / cfg.tire.mu_s,
            rel=1e-3)
        assert ident["proved"] == (ident["carried_ratio_before"] >= 1 + IDENT_CARRY_MARGIN
                                   or (ident["last_read_before_s"] is not None
                                   and ident["last_read_before_s"]
                                   <= (abs(f.magnitude) - 0.5) / cfg.band.tau_per_s))
        if d.style == "first-slip":
            om = np.asarray(drive.truth.omega_rad_s)
            r = cfg.vehicle.wheel_radius_m
            slip = np.abs(r * (np.median(om, axis=1)[:, None] - om))
            assert (slip[:k_on] < cfg.rules.excitation_min_slip_m_s).all(), index
            assert ident["last_read_before_s"] is None
    assert seen >= 4


def test_a_limit_drive_drives_one_weaker_healthy_tire_past_its_grip(cfg: Config) -> None:
    """The fault-free ``limit`` kind keeps its promise, on the plant's truth: no fault;
    one wheel's theta is constant, inside the band by 0.5, 1.25-1.5 times the others'
    (a weaker tire from the start); in the drives without an ABS stop first it is the
    first wheel to slip alone: a healthy wheel at its own limit."""
    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    rp = cfg.rules
    band_high = cfg.band.theta_bar + cfg.band.dtheta_max
    slipped = 0
    for index in range(10):
        d = draw_drive(MatrixSpec(seed=SEED), params, 0.5, band_high, "limit", index)
        assert d.fault is None and d.style.startswith("limit")
        drive = simulate(d.case, IntegratorOptions(truth_rate_hz=100.0, rtol=PLANT_RTOL))
        th = np.asarray(drive.truth.theta)
        base = th.mean(axis=0)
        weak = int(np.argmax(base))
        others = [w for w in range(4) if w != weak]
        assert base[weak] <= band_high - 0.5 + 0.2 + 1e-9  # (+ the road variation)
        assert 1.2 <= base[weak] / base[others].mean() <= 1.55
        if d.style != "limit":
            continue
        alone = excited_alone(drive, rp.excitation_min_slip_m_s, rp.min_speed_m_s,
                              rp.common_mode_wheels)
        if not alone[:, weak].any():
            continue  # (pulling away within 3 m/s^2 may not reach a dry road's grip)
        slipped += 1
        # the first wheel to slip alone is the weak one (its axle mate may follow, when
        # the ABS/TCS cycles the weak wheel)
        first = int(np.argmax(alone.any(axis=1)))
        assert alone[first, weak] and not alone[first, others].any(), index
    assert slipped >= 3


def test_the_demo_jump_is_identifiable_and_the_coasting_one_is_not(
    cfg: Config, gains: Gains
) -> None:
    """The demo's jump 1 -> 3 at 20 s comes under braking: FL carried more than 1.15
    times its new grip 0.9 / 3 just before, and slips at once: identifiable. Moved to
    15 s, into the coasting phase, FL carries next to nothing before it and does not
    slip: neither observable nor identifiable."""
    ctx = EvalContext(cfg, gains, SPEC)
    (braking,) = run_drives(ctx, [_demo_drive(20.0)])
    (coasting,) = run_drives(ctx, [_demo_drive(15.0)])
    f = braking["fault"]
    assert f["observable"] and f["identifiable"]
    assert f["carried_ratio_before"] >= 1 + IDENT_CARRY_MARGIN
    f = coasting["fault"]
    assert not f["observable"] and not f["identifiable"]
    assert f["carried_ratio_before"] < 0.5


def _rows(n: int, detected: int, latency_s: float = 0.3) -> list[dict[str, Any]]:
    rows = []
    for k in range(n):
        det = k < detected
        rows.append({"fault": {"type": "jump", "magnitude": 2.0, "observable": True,
                               "identifiable": True},
                     "score": {"detected": det, "latency_s": latency_s if det else None,
                               "rule": "jump" if det else None, "wrong_wheels": [],
                               "early_alarm": False, "masked": False}})
    return rows


@pytest.mark.parametrize(("n", "detected", "result"), [
    (300, 300, "PASS"),  # 100 %, exact lower bound 98.8 %
    (300, 297, "FAIL"),  # 99.0 %, but the lower bound is 97.1 %
    (22, 22, "FAIL"),    # 22 of 22 does not show 99 %: lower bound 84.6 %
    (600, 596, "PASS"),  # 99.3 %, lower bound 98.3 %
])
def test_the_jump_target_needs_its_lower_bound(n: int, detected: int, result: str) -> None:
    st = _fault_stats(_rows(n, detected))
    empty = _fault_stats([])
    by_type = {
        "jump": {"identifiable_dtheta_ge_1.5_unmasked": st, "identifiable_dtheta_ge_1.5": st,
                 "excited_not_identifiable": empty},
        "shift": {"observable_unmasked": empty, "observable": empty,
                  "observable_unmasked_detected_within_2s": 0},
    }
    t = {x["target"]: x for x in _targets(by_type, 0, 200.0, 0, n, 0)}
    jt = t["jump |dtheta|>=1.5 identifiable: detection"]
    assert jt["result"] == result, jt
    assert "95 % CI" in jt["measured"]
    assert t["false alarms in fault-free hours"]["result"] == "PASS"
    # zero in 200 h: the rate's exact upper bound is 3.689 / 200 h
    assert "18.4 per 1000 h" in t["false alarms in fault-free hours"]["note"]


def test_a_shift_is_provable_beyond_the_band_by_the_readings_error(cfg: Config) -> None:
    """The band of config/tfdaemon.yaml is 0.5-4.5 and a grip reading is exact to within
    rules.slide_error (0.1): one reading proves theta above the band from 4.95 on, and
    below it under 0.5 / 1.1 = 0.4545. The shift target's note gives the provable
    shifts apart, with their interval."""
    assert (cfg.band.theta_bar, cfg.band.dtheta_max, cfg.rules.slide_error) == (
        2.5, 2.0, 0.1)
    th = np.array([[4.9, 4.96, 0.46, 0.45]])
    assert _beyond_error(th, cfg, cfg.rules, 1.0).tolist() == [[False, True, False,
                                                                      False]]
    assert _beyond_error(th, cfg, cfg.rules, -1.0).tolist() == [[False, False, False,
                                                                       True]]
    empty = _fault_stats([])
    rows = [{"fault": {"type": "shift"}, "score": {"detected": k < 9, "latency_s": 1.0,
                                                     "rule": "shift", "masked": False,
                                                     "wrong_wheels": [],
                                                     "early_alarm": False}}
            for k in range(10)]
    by_type = {
        "jump": {"identifiable_dtheta_ge_1.5_unmasked": empty,
                 "identifiable_dtheta_ge_1.5": empty, "excited_not_identifiable": empty},
        "shift": {"observable_unmasked": _fault_stats(rows + rows), "observable": empty,
                  "observable_unmasked_detected_within_2s": 18,
                  "provable_unmasked": _fault_stats(rows),
                  "provable_unmasked_detected_within_2s": 9,
                  "provable_unmasked_within_2s_ci95": [0.555, 0.9975]},
    }
    t = {x["target"]: x for x in _targets(by_type, 0, 200.0, 0, 20, 0)}
    st = t["shift (observable): detected within 2 s of leaving the band"]
    assert st["measured"].startswith("18/20") and st["result"] == "FAIL"
    assert "9/10 within 2 s [95 % CI 55.5-99.8 %]" in st["note"]


def test_profile_full_turns_on_the_new_drive_kinds(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["evaluate", "-c", str(CONFIG), "--profile", "full", "--seed", str(SEED),
               "--jumps", "0", "--limit-jumps", "0", "--first-slip-jumps", "1",
               "--limit-free", "1", "--shifts", "0", "--hours", "0", "-q", "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["matrix"]["abs_variety"] is True
    assert rep["matrix"]["first_slip_jump_drives"] == 1
    assert rep["matrix"]["limit_free_drives"] == 1
    (free,) = rep["free_drives"]
    assert free["kind"] == "limit" and rep["at_limit"]["limit"]["drives"] == 1
    assert rep["false_alarms"]["drives"] == 1  # its alarms would be false alarms
    (row,) = rep["drives"]
    assert row["kind"] == "jump-first" and row["fault"]["placement"] == "first-slip"
    assert set(row["fault"]) >= {"identifiable", "carried_ratio_before", "last_read_before_s"}
    # the healthy wheel driven past its grip gives grip readings, measured against the
    # plant's own theta: the median of mu_s / max |x1_meas| lies near it (a wrong
    # friction level, mu_c for mu_s, reads 44 % low; another wheel's theta, off by the
    # limit drive's weaker tire)
    gr = rep["grip_readings"]
    assert gr["readings"] == free["reading_error"]["n"] > 0
    assert -0.15 < gr["error"][2] < 0.25
    assert gr["slide_error"] == 0.1


def test_reading_errors_measure_each_reading_and_each_pair_against_the_truth() -> None:
    t = np.array([0.0, 10.0])
    theta = np.array([[2.0, 1.0, 4.0, 4.0], [2.0, 3.0, 4.0, 4.0]])  # FR: 1 -> 3 over 10 s
    readings = [
        (0, 1.0, 2.0 * 1.10),   # FL +10 %
        (1, 5.0, 2.0 * 0.95),   # FR -5 % of its theta then (2.0, interpolated)
        (0, 2.0, 2.0 * 0.90),   # FL -10 %: the pair is ln(0.9 / 1.1)
        (0, 3.0, math.inf),     # no reading (no friction carried): left out
        (2, 3.0, 13.0),         # above breakaway_theta_max: no grip reading
        (0, 4.0, 2.0 * 1.10),   # FL +10 % again: pair ln(1.1 / 0.9)
    ]
    out = reading_errors(readings, t, theta, 12.0)
    assert out["n"] == 4
    bins = out["err"]
    assert sum(bins.values()) == 4
    assert bins[str(math.floor(math.log(1.10) / 0.01))] == 2
    assert bins[str(math.floor(math.log(0.95) / 0.01))] == 1
    assert bins[str(math.floor(math.log(0.90) / 0.01))] == 1
    pair = out["pair"]
    assert sum(pair.values()) == 2  # FL's two pairs; FR and RL have one reading each
    assert pair[str(math.floor(math.log(0.9 / 1.1) / 0.01))] == 1
    assert pair[str(math.floor(math.log(1.1 / 0.9) / 0.01))] == 1


def test_the_matrix_drives_curves_from_their_own_stream(cfg: Config) -> None:
    """``MatrixSpec.curves`` (module doc, "The matrix"): a city trip turns at every
    pull-away from a stop (a junction, 8-12 m or wider at speed) and bends between, each
    within its style's lateral acceleration at the fastest target speed inside it; the
    simulated car's geometry is within 3 % of the configured one; and the curves come
    from their own random stream, so everything else of a drive is what it was on a
    straight road."""
    from tfdaemon.sim.evaluate import CURVES, JUNCTION_RADIUS_M

    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    seen_junction = 0
    cities = 0
    for index in range(40):
        on = draw_drive(MatrixSpec(seed=SEED), params, 0.5, 4.5, "none", index)
        if on.style == "city":
            cities += 1
        elif index >= 6:
            continue
        off = draw_drive(MatrixSpec(seed=SEED, curves=False), params, 0.5, 4.5, "none", index)
        assert off.case.path is None
        path = on.case.path
        assert path is not None and path.turns
        assert dataclasses.replace(on.case, path=None) == off.case
        assert abs(path.track_m / cfg.vehicle.track_m - 1) <= 0.03
        assert abs(path.wheelbase_m / cfg.vehicle.wheelbase_m - 1) <= 0.03
        target = on.case.driver.target_speed_m_s if on.case.driver else None
        assert target is not None
        a_max = CURVES[on.style][1]
        kappa = path.curvature(on.case.duration_s)
        for tr in path.turns:
            t = np.linspace(tr.at_s, tr.end_s, 401)
            assert np.max(target(t) ** 2 * np.abs(kappa(t))) <= 1.01 * a_max
            if tr.radius_m <= JUNCTION_RADIUS_M[1]:
                assert on.style == "city"
                seen_junction += 1
        assert all(b.at_s >= a.end_s for a, b in itertools.pairwise(path.turns))
        if cities >= 2:
            break
    assert cities >= 2 and seen_junction >= 10


def test_the_probe_records_each_grip_reading_once_as_the_engine_read_it(
    cfg: Config, gains: Gains
) -> None:
    from tfdaemon.app import build_engine
    from tfdaemon.calibrate import ResidualRecorder, replay_probed
    from tfdaemon.canio.codec import Codec
    from tfdaemon.sim.drive import drive_frames

    d = _demo_drive(20.0)
    drive = simulate(d.case, IntegratorOptions(truth_rate_hz=100.0, rtol=PLANT_RTOL))
    engine, _ = build_engine(cfg, gains=gains)
    rec = ResidualRecorder()
    replay_probed("demo", Codec.from_config(cfg), engine, rec, channel=cfg.bus.channel,
                  frames=drive_frames(drive, cfg))
    assert len(rec.readings) >= 4  # the brake pulse, the ABS stop's cycles, the jump
    for w in range(4):
        mine = [(t, th) for i, t, th in rec.readings if i == w]
        times = [t for t, _ in mine]
        assert times == sorted(set(times))  # one entry per reading, in order
        if mine:
            assert mine[-1] == (engine.breakaway_t_s[w], engine.breakaway_theta[w])
    # FL's readings after the jump at 20 s read its new grip (theta 1 -> 3)
    fl_after = [th for i, t, th in rec.readings if i == 0 and t > 20.0]
    assert fl_after and min(fl_after) > 2.0
