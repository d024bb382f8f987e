"""A lost torque frame: the friction of that interval is not measured.

The observer measures the bristle friction through the wheel equation, ``mu =
-(u_T + r omega_dot) / (alpha - g)``, with ``u_T`` the torque over the interval. When a
torque frame is lost the engine holds the last torque; in an ABS release that held
brake torque and the wheel's re-acceleration add up: on seed 20261223 (drive
none-97.6, braking on snow) two lost frames put a mu of 0.7 into a wheel carrying
0.22, the grip reading read 3.40 against a true 4.05, and that reading became the
reference of a false breakaway-step alarm.

Here the wheel speeds are generated from the engine's own wheel equation for a
constant friction (so a measurement with the right torque is exact) under a brake
torque that is released at 0.5 s; the torque frames of the release are lost. The
measured friction must not take the held torque for the wheel's, the engine counts
the stale samples, and a torque sent at half the speed rate is not stale.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import Engine
from tfdaemon.core.types import WheelInputs

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
DT_S = 0.01
MU = -0.2  # the friction the wheels carry (braking)
V0_M_S = 20.0


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def feed(gains: Gains, lost: set[int], torque_every: int = 1, n: int = 100
         ) -> tuple[Engine, list[float]]:
    """Frames k = 0..n-1: every wheel brakes with 400 N m until k = 50, then 0; speeds
    from the engine's wheel equation at friction MU; the torque is sent every
    ``torque_every`` frames and not at all in the frames ``lost``. Returns the engine
    and FL's ``x1_meas`` after each frame."""
    eng = build_engine(load_config(CONFIG), gains=gains)[0]
    m = None
    omega = V0_M_S / 0.3
    u_prev = None
    x1: list[float] = []
    for k in range(n):
        t = round(k * DT_S, 6)
        torque = 400.0 if k < 50 else 0.0
        if m is not None:
            # the engine's discretisation: mu = -(mean u + r domega/dt) / (alpha - g)
            u = m.u_per_torque * torque
            assert u_prev is not None
            omega += DT_S * (-MU / (m.inv_alpha_minus_g * m.r_m) - 0.5 * (u_prev + u) / m.r_m)
        sent = k % torque_every == 0 and k not in lost
        tq = (torque,) * 4 if sent else (None,) * 4
        eng.on_inputs(WheelInputs(t, (omega,) * 4, tq))
        if m is None:
            m = eng.observers[0].m
        u_prev = m.u_per_torque * torque
        x1.append(eng.observers[0].x1_meas)
    return eng, x1


def test_the_held_torque_of_lost_frames_is_not_measured_as_friction(gains: Gains) -> None:
    clean, x1_clean = feed(gains, set())
    assert clean.torque_stale_samples == [0, 0, 0, 0]
    assert x1_clean[-1] == pytest.approx(MU, rel=1e-3)  # exact, as the speeds were made
    eng, x1 = feed(gains, {50, 51})
    # the speed sample at 0.51 s: its torque is two periods old (the one at 0.50 s is one
    # period old, as a torque frame sent just after its speed frame would be)
    assert eng.torque_stale_samples == [1, 1, 1, 1]
    # with the 400 N m held, mu read 0.36 too much over 0.50-0.51 s (x1_meas 23 % too
    # high); what is left is the interval that ends at the first lost frame, at half that
    assert max(abs(a - b) for a, b in zip(x1, x1_clean, strict=True)) < 0.02
    assert min(x1) > MU * 1.06
    eng, x1 = feed(gains, {50, 51, 52})
    assert eng.torque_stale_samples == [2, 2, 2, 2]
    assert min(x1) > MU * 1.06


def test_a_torque_sent_at_half_the_speed_rate_is_not_stale(gains: Gains) -> None:
    eng, _ = feed(gains, set(), torque_every=2)
    assert eng.torque_stale_samples == [0, 0, 0, 0]
    # two of them lost (0.50 s and 0.52 s): stale from 0.51 s (1.5 periods) to 0.54 s
    eng, _ = feed(gains, {50, 52}, torque_every=2)
    assert all(2 <= n <= 3 for n in eng.torque_stale_samples), eng.torque_stale_samples
