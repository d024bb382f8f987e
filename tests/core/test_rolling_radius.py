"""Rolling radius (tfdaemon.core.kinematics, "Rolling radius"; engine module doc).

Each wheel's speed is measured in units of its own rolling radius, learnt while the car
cruises. The references here are the tires' radii themselves: synthetic wheel speeds
``v / r_i`` (plus noise) go into the learner and the engine, and what comes out is
compared with ``r_i`` over the four's geometric mean.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import Engine, reset_state
from tfdaemon.core.kinematics import (
    RADIUS_LEARN_TAU_S,
    RADIUS_LOG_MAX,
    RADIUS_STEP_MAX,
    radius_update,
)
from tfdaemon.core.types import WheelInputs

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
R_M = 0.3  # config/tfdaemon.yaml vehicle.wheel_radius_m
DT_S = 0.01
#: a spread of +-1 %: FL new, FR worn, RL another make, RR low on pressure
RADII = (1.010, 0.992, 1.004, 0.994)


def truth_log(radii=RADII) -> np.ndarray:
    lr = np.log(np.asarray(radii))
    return lr - lr.mean()


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def engine(gains: Gains) -> Engine:
    cfg = load_config(CONFIG)
    assert cfg.vehicle.wheel_radius_m == R_M
    return build_engine(cfg, gains=gains)[0]


def cruise(eng: Engine, t0: float, seconds: float, v_m_s: float, radii=RADII,
           torque_nm: float = 0.0, noise: float = 0.003, seed: int = 1) -> float:
    """Feed a straight cruise at ``v_m_s`` on tires of ``radii`` (x the nominal), speed
    noise ``noise`` (relative, rms; the RAV4 log's scatter); returns the end time."""
    rng = np.random.default_rng(seed)
    n = round(seconds / DT_S)
    w = v_m_s / (R_M * np.asarray(radii))
    jitter = 1.0 + noise * rng.standard_normal((n, 4))
    for k in range(n):
        t = round(t0 + k * DT_S, 6)
        om = w * jitter[k]
        eng.on_inputs(WheelInputs(t, (float(om[0]), float(om[1]), float(om[2]), float(om[3])),
                                  (torque_nm,) * 4))
    return t0 + n * DT_S


def test_the_learner_finds_the_radii_within_their_noise() -> None:
    """Ten minutes at 100 Hz with 0.3 % noise per sample: the log radii within 0.02 %
    of the truth (the mean's noise is 0.003 / sqrt(2 tau f) = 0.003 %; the clip makes
    the first 1 % take about 200 s), summing to 0."""
    rng = np.random.default_rng(7)
    c = [0.0] * 4
    w = 25.0 / (R_M * np.asarray(RADII))
    for _ in range(60000):
        assert radius_update(c, list(w * (1 + 0.003 * rng.standard_normal(4))),
                             DT_S / RADIUS_LEARN_TAU_S)
    assert np.allclose(c, truth_log(), atol=2e-4)
    assert sum(c) == pytest.approx(0.0, abs=1e-12)


def test_a_frame_far_off_teaches_nothing_and_a_near_one_at_most_the_clip() -> None:
    c = [0.0] * 4
    # RR 6 % slower than the others, 4.6 % off their geometric mean: a slip
    assert not radius_update(c, [100.0, 100.0, 100.0, 94.0], 0.5)
    assert c == [0.0] * 4
    assert not radius_update(c, [100.0, 100.0, 0.0, 100.0], 0.5)
    assert radius_update(c, [100.0, 100.0, 100.0, 98.0], 1.0)  # 2 %: clipped
    # each moves by at most the clip, and as much again when the four are centred
    assert max(abs(x) for x in c) <= 2 * RADIUS_STEP_MAX + 1e-15
    big = [0.0] * 4
    for _ in range(10000):
        radius_update(big, [100.0, 100.0, 100.0, 97.0], 0.1)  # 3 %: learnt, bounded
    assert abs(big[3]) <= RADIUS_LOG_MAX and big[3] == pytest.approx(
        truth_log((1, 1, 1, 1 / 0.97))[3], abs=1e-4)


def test_the_engine_learns_the_radii_while_cruising(gains: Gains) -> None:
    """Ten minutes at 25 m/s: each wheel's radius_scale within 0.03 % of its tire's
    radius over the geometric mean; the seconds it learnt from are counted."""
    eng = engine(gains)
    cruise(eng, 0.0, 600.0, 25.0)
    assert np.allclose(np.log(eng.radius_scale), truth_log(), atol=3e-4), eng.radius_scale
    assert eng.radius_learned_s == pytest.approx(600.0, rel=0.02)


def test_nothing_is_learnt_slow_braked_or_slipping(gains: Gains) -> None:
    """Below 40 km/h, under 300 N m of brake (about 0.3 g on a wheel), or with a wheel
    slipping 1 m/s, the radii stay as they were."""
    slow = engine(gains)
    cruise(slow, 0.0, 60.0, 10.0)
    braked = engine(gains)
    cruise(braked, 0.0, 60.0, 25.0, torque_nm=300.0)
    slipping = engine(gains)
    cruise(slipping, 0.0, 60.0, 25.0, radii=(1.0, 1.0, 1.0, 25.0 / 24.0))
    for eng in (slow, braked, slipping):
        assert eng.radius_scale == [1.0] * 4 and eng.radius_learned_s == 0.0


def test_slip_is_measured_against_the_learnt_radius(gains: Gains) -> None:
    """At 36 m/s a tire 2 % smaller than the others (RR) turns 0.73 m/s fast, above the
    excitation threshold (0.5 m/s), to an engine that does not know its radius. Once
    learnt (ten minutes at 25 m/s), the same drive measures no slip."""
    radii = (1.005, 1.005, 1.005, 0.985)
    eng = engine(gains)
    cruise(eng, 0.0, 20.0, 36.0, radii=radii, noise=0.0, torque_nm=400.0)  # (not learning)
    assert eng.slip_measured_m_s[3] == pytest.approx(-36.0 * (1.005 / 0.985 - 1), abs=0.02)
    eng = engine(gains)
    t = cruise(eng, 0.0, 600.0, 25.0, radii=radii)
    t = cruise(eng, t, 5.0, 36.0, radii=radii, noise=0.0)
    before = eng.lone_slips["confirmed"]  # (at 25 m/s RR ran 0.5 m/s fast at first)
    cruise(eng, t, 20.0, 36.0, radii=radii, noise=0.0)
    assert abs(eng.slip_measured_m_s[3]) < 0.03
    assert eng.lone_slips["confirmed"] == before


def test_the_radii_survive_a_restart_and_a_new_tire_relearns(gains: Gains) -> None:
    eng = engine(gains)
    cruise(eng, 0.0, 300.0, 25.0)
    st = eng.export_state()
    again = engine(gains)
    assert again.restore_state(st) == []
    assert again.radius_scale == pytest.approx(eng.radius_scale, abs=1e-12)
    assert again.radius_learned_s == eng.radius_learned_s
    reset_state(st, ["RR"], new_tire=True)
    tire = engine(gains)
    assert tire.restore_state(st) == []
    c = np.log(tire.radius_scale)
    assert c.sum() == pytest.approx(0.0, abs=1e-12)
    # the others keep their radii against each other; RR starts from 0 before the
    # four are centred: c_RR = -(c_FL + c_FR + c_RL) / 4 = c_RR(learnt) / 4
    learnt = np.log(eng.radius_scale)
    assert c[0] - c[1] == pytest.approx(learnt[0] - learnt[1], abs=1e-12)
    assert c[3] == pytest.approx(learnt[3] / 4, abs=1e-12)
    st["wheels"]["FL"]["radius_log"] = 0.5
    bad = engine(gains)
    (problem,) = bad.restore_state(st)
    assert "radius_log" in problem and bad.radius_scale[0] != math.exp(0.5)


def test_a_radius_not_learnt_yet_is_no_slip(gains: Gains) -> None:
    """A first drive on tires 2 % apart at 30 m/s (RR 0.6 m/s fast against the others,
    over the excitation threshold): the threshold allows for the radii not learnt yet
    (1.5 % of the speed at first), so RR never slips alone and is never judged; with
    the radii learnt the threshold is the configured one again."""
    from tfdaemon.core.kinematics import RADIUS_PRIOR, radius_uncertainty

    radii = (1.005, 1.005, 1.005, 0.985)
    eng = engine(gains)
    cruise(eng, 0.0, 30.0, 30.0, radii=radii, noise=0.0, torque_nm=400.0)  # braked: no learning
    assert eng.radius_learned_s == 0.0
    assert eng.slip_measured_m_s[3] == pytest.approx(-30.0 * (1.005 / 0.985 - 1), abs=0.02)
    assert eng.lone_slips["confirmed"] == 0 and eng.judged_s[3] == 0.0
    assert radius_uncertainty(0.0) == RADIUS_PRIOR
    assert radius_uncertainty(240.0) == pytest.approx(RADIUS_STEP_MAX)
    assert radius_uncertainty(420.0) == pytest.approx(RADIUS_STEP_MAX * math.exp(-3.0))
    st = {"version": 1, "radius_learned_s": 600.0, "wheels": {"FL": {"radius_log": 0.01}}}
    assert radius_uncertainty(600.0) < 1e-4
    reset_state(st, ["FL"], new_tire=True)
    assert st["radius_learned_s"] == 0.0 and "radius_log" not in st["wheels"]["FL"]
