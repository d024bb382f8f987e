"""The breakaway step against the readings' relative error (``rules.slide_error``).

A grip reading ``mu_s / max |x1_meas|`` has a relative error: in ABS stops on snow
(theta 4) the readings of a healthy wheel scatter from 0.93 to 1.20 times its theta
(seed 20261223, drives none-84.6 and none-121.2: 1 % and 99 % quantiles of 2000
readings). Two readings of one theta then lie within ``(1 + e) / (1 - e)`` of each
other, ``e = slide_error`` (0.1): a step of less grip must exceed ``2 e / (1 - e)``
(22 %) of the reading it is measured from, and ``breakaway_dtheta_min`` (0.75). At
theta 4 that is 0.89, above 0.75: a reading between the two is within the readings'
error of a step, and neither counts, nor breaks the row, nor becomes the reference.

The readings below are RL's and RR's of drive none-84.6 (braking, snow, true theta
4.03), the two that raised a false alarm there, fed to the engine's judgement in
their order; then the same with a loss of grip that reads 0.4 more on RL (1.2 above
its reference: a step beyond the error, too small to raise at once).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import Engine

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
RL, RR = 2, 3
#: (t, wheel, reading) of drive none-84.6 around its false alarm at 436.60 s
HEALTHY = [(436.18, RL, 3.91), (436.23, RR, 3.94), (436.36, RL, 4.69), (436.40, RR, 3.80),
           (436.54, RL, 4.77), (436.59, RR, 3.86)]


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def judge(gains: Gains, readings: list[tuple[float, int, float]], **rules: float) -> Engine:
    """A fresh engine judging the readings in order, each a slip along the torque."""
    cfg = load_config(CONFIG, overrides={f"rules.{k}": v for k, v in rules.items()})
    eng = build_engine(cfg, gains=gains)[0]
    for t, i, theta in readings:
        # what _read_grip records before it judges a reading
        eng.breakaway_theta[i] = theta
        eng.breakaway_t_s[i] = t
        eng._read_along[i] = True
        eng._judge_reading(i, theta, t)
    return eng


def test_steps_within_the_readings_error_do_not_count(gains: Gains) -> None:
    assert load_config(CONFIG).rules.slide_error == 0.1
    eng = judge(gains, HEALTHY)
    assert eng.step_alarms == [0, 0, 0, 0]
    assert eng._grip_ref[RL] == 3.91  # neither became the reference
    # measured as before (slide_error 0: the absolute 0.75 alone), both were steps
    eng = judge(gains, HEALTHY, slide_error=0.0)
    assert eng.step_alarms == [0, 0, 1, 0]


def test_a_loss_of_grip_beyond_the_error_still_raises_at_the_second_reading(
    gains: Gains,
) -> None:
    lost = [(t, i, th + 0.4 if i == RL and t > 436.3 else th) for t, i, th in HEALTHY]
    assert judge(gains, lost[:4]).step_alarms == [0, 0, 0, 0]  # one step: not yet
    assert judge(gains, lost).step_alarms == [0, 0, 1, 0]
