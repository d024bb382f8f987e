"""A step of grip that the road explains: the front wheel of the side read it first.

A patch of less grip (ice, wet paint, a manhole cover) or the start of a split road
passes under a side's front wheel first and under its rear wheel one wheelbase later;
a tire fault is on one wheel alone. So a rear wheel's step of less grip does not count
when the front wheel of its side read, within the two readings' error, the same grip
at the spot where the rear wheel is now (``Engine._road_ahead``).

The readings are FR's and RR's of a fault-free braking drive over a patch (tuning
seed 3 with ``--road-nuisances``, drive none-0.1: a wet road, theta 2.75, a patch of
theta about 4.1 under the right side at 20 m/s), with the distance the car had covered
at each reading; RR's two readings on the patch raised JUMP_FAULT by the breakaway
step before this test.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import Engine

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
FR, RR = 1, 3
#: (t, wheel, reading, distance covered [m], reference speed [m/s])
PATCH: list[Reading] = [
    (383.44, FR, 2.868, 7318.66, 23.29), (383.58, RR, 2.757, 7321.90, 23.04),
    (383.66, FR, 2.882, 7323.72, 22.69), (383.80, RR, 2.747, 7326.87, 22.37),
    (383.88, FR, 2.869, 7328.64, 22.05), (384.02, RR, 2.732, 7331.65, 21.76),
    (384.09, FR, 3.405, 7333.16, 21.40), (384.24, RR, 2.728, 7336.28, 21.19),
    (384.26, FR, 4.093, 7337.75, 20.97), (384.50, RR, 3.969, 7341.64, 20.50),
    (384.46, FR, 4.114, 7342.25, 20.35), (384.69, RR, 3.985, 7345.48, 20.02),
    (384.66, FR, 4.124, 7346.47, 19.87),
]


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


Reading = tuple[float, int, float, float, float]


def feed(eng: Engine, readings: list[Reading]) -> Engine:
    """``eng`` judging the readings in order, each a slip along the torque, at the
    distance and speed given (what _speed_sample keeps)."""
    for t, i, theta, odo, v in readings:
        eng._odo_m = odo
        eng._v_m_s = v
        eng.breakaway_theta[i] = theta
        eng.breakaway_t_s[i] = t
        eng._read_along[i] = True
        eng._judge_reading(i, theta, t)
    return eng


def judge(gains: Gains, readings: list[Reading]) -> Engine:
    """A fresh engine judging the readings (:func:`feed`)."""
    return feed(build_engine(load_config(CONFIG), gains=gains)[0], readings)


def snow_stop(rear_before: list[float], front: tuple[float, float],
              rear: tuple[float, float]) -> list[Reading]:
    """An ABS stop on snow (theta 4.0) at 15 m/s: a cycle for each of ``rear_before``
    in which FR and RL read the road and RR reads it; then FR reads ``front``, and RR,
    one wheelbase (2.7 m, 0.18 s) after each, ``rear``; RL, RR's mate, still reads the
    road."""
    rows: list[Reading] = []
    odo = 1000.0
    for k, th_r in enumerate(rear_before):
        t = 10.0 + 0.2 * k
        rows += [(t, FR, 4.0, odo + 3.0 * k, 15.0), (t + 0.01, 2, 4.0, odo + 3.0 * k, 15.0),
                 (t + 0.02, RR, th_r, odo + 3.0 * k, 15.0)]
    t0, o0 = 11.0, odo + 15.0
    rows += [(t0, FR, front[0], o0, 15.0), (t0 + 0.1, 2, 4.0, o0 + 1.5, 15.0),
             (t0 + 0.18, RR, rear[0], o0 + 2.7, 15.0), (t0 + 0.2, FR, front[1], o0 + 3.0, 15.0),
             (t0 + 0.3, 2, 4.02, o0 + 4.5, 15.0), (t0 + 0.38, RR, rear[1], o0 + 5.7, 15.0)]
    return rows


def test_a_patch_the_front_wheel_read_first_is_the_road(gains: Gains) -> None:
    eng = judge(gains, PATCH)
    assert eng.step_alarms == [0, 0, 0, 0]
    assert eng.road_readings == [0, 0, 0, 2]  # RR's two readings on the patch
    # without FR's readings RR's two steps raise, as they did before
    rear_only = judge(gains, [r for r in PATCH if r[1] == RR])
    assert rear_only.step_alarms == [0, 0, 0, 1] and rear_only.road_readings == [0] * 4


def test_a_rear_tire_that_loses_grip_alone_still_raises(gains: Gains) -> None:
    # FR rolls on over the road it had (2.87): RR's loss is its own
    alone = [(t, i, 2.87 if i == FR else th, odo, v) for t, i, th, odo, v in PATCH]
    eng = judge(gains, alone)
    assert eng.step_alarms == [0, 0, 0, 1] and eng.road_readings == [0] * 4


def test_the_front_reading_must_be_of_the_same_spot(gains: Gains) -> None:
    # the same readings, FR's 40 m further on: another stretch of road
    moved = [(t, i, th, odo + 40.0 if i == FR else odo, v) for t, i, th, odo, v in PATCH]
    assert judge(gains, moved).step_alarms == [0, 0, 0, 1]
    # and of the same grip within the readings' error: FR read far less grip there
    # (FR's own steps then raise on FR)
    worse = [(t, i, th + 2.0 if i == FR and th > 3.0 else th, odo, v)
             for t, i, th, odo, v in PATCH]
    eng = judge(gains, worse)
    assert eng.step_alarms[RR] == 1 and eng.road_readings[RR] == 0


def test_the_daemon_exports_the_road_readings(gains: Gains, tmp_path: Path) -> None:
    from tfdaemon.cli.run import build_daemon

    d, _ = build_daemon(load_config(CONFIG), tmp_path, serve_metrics=False,
                        bus_factory=lambda: None)
    c = d.metrics.road_counter(RR)
    assert c._value.get() == 0  # from the first scrape
    eng = feed(d.engine, PATCH)
    assert eng.snapshot(RR).road_readings == 2
    d._publish_wheel(RR)
    d._publish_wheel(RR)  # counted up once, not twice
    assert c._value.get() == 2
    assert d.metrics.road_counter(FR)._value.get() == 0


def test_a_patch_above_the_band_is_the_road_too(gains: Gains) -> None:
    # snow (theta 4.0), a patch of 5.6 under the right side at 15 m/s: FR reads it
    # first (5.6, 5.7), RR one wheelbase later; RL, RR's mate, reads the road
    rows = snow_stop([4.05] * 4, (5.6, 5.7), (5.65, 5.6))
    eng = judge(gains, rows)
    assert eng.band_alarms[RR] == 0 and eng.step_alarms[RR] == 0
    assert eng.road_readings[RR] == 2  # each reading counted once (band and step)
    rear_only = judge(gains, [r for r in rows if r[1] != FR])
    assert rear_only.band_alarms[RR] == 1 or rear_only.step_alarms[RR] == 1


def test_a_front_reading_within_the_error_but_inside_the_band_is_no_road(
    gains: Gains,
) -> None:
    # snow (4.0): RR drifts out of the band (5.5, 5.6) where FR read 4.8, 20 % high,
    # within the readings' error of RR's but no reading above the band: RR's own
    eng = judge(gains, snow_stop([4.05 + 0.3 * k for k in range(4)], (4.8, 4.8), (5.5, 5.6)))
    assert eng.band_alarms[RR] == 1 and eng.road_readings[RR] == 0
