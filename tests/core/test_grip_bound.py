"""The rolling-grip bound (observer.grip_bound_tau_s) on a simulated drive, against
the plant's truth.

The drive is the shipped ``brake-accel`` scenario: dry asphalt (theta 1, so
mu_s / theta = 0.9 of grip) while every observer starts at theta_bar = 2.5 (0.36 of
grip). It brakes at about 3 m/s^2 from 20 s (true |mu| up to 0.37 on the fronts)
and ends with an emergency stop from 36 s in which the fronts slip under ABS and
the rears roll at |mu| about 0.75, above the 0.36 the unbounded model can hold.

Without the bound the model wheels lock where the real ones roll and y_hat drifts
by hundreds of rad/s; with it theta_hat is pulled down to what the rolling wheels
prove (the plant's own bristle friction sigma0 z is the reference), never below
the documented fraction of the road's true theta, and the residual stays at the
level of the ABS cycles. The engine is fed decoded inputs directly (no codec: that path has
its own tests); the numbers come from the plant (``Drive.truth``), not from the
observer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tfdaemon.app import build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.sim.plant import Drive
from tfdaemon.sim.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
FRONT, REAR = [0, 1], [2, 3]


@pytest.fixture(scope="module")
def drive() -> Drive:
    return load_scenario("brake-accel").simulate()


def run(d: Drive, on: bool):
    """(t, theta_hat (n, 4), residual (n, 4), engine) at every speed sample."""
    cfg = load_config(CONFIG, overrides={"observer.grip_bound": on})
    eng = build_engine(cfg, gains=resolve_gains(cfg))[0]
    t, th, res = [], [], []
    for inp in d.wheel_inputs():
        eng.on_inputs(inp)
        if inp.omega_rad_s[0] is not None:
            t.append(inp.t_s)
            th.append([o.theta_hat for o in eng.observers])
            res.append([o.residual_rad_s for o in eng.observers])
    return np.array(t), np.array(th), np.array(res), eng


def truth_window(d: Drive, a_s: float, b_s: float):
    """The plant's mu, theta and x1 = sigma0 z (each (k, 4)) in [a_s, b_s)."""
    tt = np.asarray(d.truth.t_s)
    k = (tt >= a_s) & (tt < b_s)
    x1 = np.asarray(d.truth.z_m)[k] * d.case.params.tire.sigma0_per_m
    return np.asarray(d.truth.mu)[k], np.asarray(d.truth.theta)[k], x1


def test_without_the_bound_the_model_wheels_lock_in_the_emergency_stop(drive) -> None:
    """The failure the bound exists for (off: the paper's observer): theta_hat stays
    near 2.5 and every residual passes 100 rad/s while the real wheels roll or cycle."""
    t, th, res, _ = run(drive, False)
    stop = (t >= 36.0) & (t < 41.5)
    assert np.all(np.abs(res[stop]).max(axis=0) > 100.0)
    assert np.all(th[-1] > 2.0)


def test_the_bound_keeps_the_model_on_the_road(drive) -> None:
    t, th, res, eng = run(drive, True)
    mu_s, margin, trigger = eng.model.mu_s, eng.model.grip_margin, eng.model.grip_trigger
    assert margin > trigger > 0
    low = (1.0 + trigger) / (1.0 + margin)  # the documented worst case, as a factor
    _, theta_true, _ = truth_window(drive, 0.0, 60.0)

    # the documented worst case: never below (1 + trigger) / (1 + margin) of the road's
    assert th.min() >= low * theta_true.min()

    # the 3 m/s^2 stop (20-24 s): the fronts end between where the bound acts on the
    # plant's own peak bristle friction x1 = sigma0 z and where it sets theta_hat (with
    # the headroom); the rears (bound 3.7) are left alone
    _, _, x1 = truth_window(drive, 20.0, 24.0)
    at24 = np.searchsorted(t, 24.0)
    proven = mu_s / np.abs(x1[:, FRONT]).max(axis=0)
    assert np.all(th[at24, FRONT] <= 1.01 * proven / (1.0 + trigger))
    assert np.all(th[at24, FRONT] >= 0.99 * proven / (1.0 + margin))
    assert np.all(th[at24, REAR] == 2.5)

    # the emergency stop: the rolling rears' residual stays at the level of the ABS
    # cycles (the fronts slip under ABS: a vehicle event, judged by nobody) ...
    stop = (t >= 36.0) & (t < 41.5)
    assert np.all(np.abs(res[stop][:, REAR]).max(axis=0) < 20.0)
    assert np.all(np.abs(res[stop][:, FRONT]).max(axis=0) < 100.0)
    # ... and they end within the same interval of what |x1| = 0.75 proves (rolling
    # proves only an upper bound); the fronts, which slipped and adapted, end near the
    # road's theta, and no wheel below the documented worst case
    _, _, x1 = truth_window(drive, 36.6, 41.5)
    proven = mu_s / np.abs(x1[:, REAR]).max(axis=0)
    assert np.all(th[-1, REAR] <= 1.01 * proven / (1.0 + trigger))
    assert np.all(th[-1, REAR] >= 0.99 * proven / (1.0 + margin))
    assert np.all(th[-1] >= low)
    assert np.all(th[-1, FRONT] <= 1.15)
    assert not eng.alarms
