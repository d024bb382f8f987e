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


# The readings of two healthy wheels' ABS stops on snow that raised the false alarms
# of the 200-hour run (seed 20261229, a tuning seed since; drives none-119.1 and
# none-136.1, true theta 4.02 and 4.02), in the order the engine judged them (FL's
# reading at 109.549 s waited for FR's). Over a second of ABS cycles a wheel's
# readings wander by their error: FL read 4.40 and 4.31, then 3.83-3.81 (5 % low)
# three times, then 4.83 and 4.77 (20 % high). Against the last reference alone that
# was a step twice in a row; against the least grip read in the last
# common_mode_hold_s (4.31 at 108.54 s) it is within the error.
FL, FR = 0, 1
NONE_119_1 = [(107.56, FR, 3.978), (107.87, FR, 4.118), (107.75, FL, 4.092), (108.14, FR, 4.35),
              (108.07, FL, 3.994), (108.3, FL, 4.401), (108.39, FR, 4.046), (108.54, FL, 4.31),
              (108.65, FR, 4.334), (108.761, FL, 4.111), (108.88, FR, 4.27), (108.98, FL, 3.825),
              (109.1, FR, 4.092), (109.17, FL, 3.805), (109.31, FR, 3.808), (109.36, FL, 3.805),
              (109.5, FR, 4.091), (109.69, FR, 3.872), (109.549, FL, 4.833), (109.731, FL, 4.769)]
NONE_136_1 = [(207.509, RL, 3.854), (207.72, RL, 4.147), (207.691, RR, 4.283),
              (207.932, RL, 4.149), (207.892, RR, 3.894), (208.151, RL, 3.815),
              (208.101, RR, 4.275), (208.309, RR, 4.697), (208.361, RL, 3.815),
              (208.51, RR, 3.851), (208.56, RL, 4.632), (208.751, RL, 4.856),
              (208.689, RR, 3.831), (208.939, RL, 4.831), (208.901, RR, 3.796)]


@pytest.mark.parametrize("readings", [NONE_119_1, NONE_136_1], ids=["none-119.1", "none-136.1"])
def test_readings_that_wander_within_their_error_over_an_abs_stop_are_no_step(
    gains: Gains, readings: list[tuple[float, int, float]]
) -> None:
    assert judge(gains, readings).step_alarms == [0, 0, 0, 0]


def test_a_loss_of_grip_beyond_every_recent_reference_still_raises(gains: Gains) -> None:
    # FL's grip drops by 1.5 (theta 4.0 -> 5.5, the smallest target jump) in the stop
    # above: its readings then read 5.5 and 5.45, 1.3 and 1.2 beyond the least grip
    # read in the last second (4.11 at 108.76 s, aged): too small to raise at once, the
    # second raises
    lost = [*NONE_119_1[:-2], (109.549, FL, 5.5), (109.731, FL, 5.45)]
    eng = judge(gains, lost[:-1])
    assert eng.step_alarms == [0, 0, 0, 0]
    assert judge(gains, lost).step_alarms == [1, 0, 0, 0]
