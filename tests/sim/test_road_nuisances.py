"""Split friction and patches in the fault-free drives (issue 20, item 3).

A patch lies on the road, not on a tire: the rear wheel of a side meets it
``wheelbase / v`` after the front one, each for ``length / v``, and the grip comes back
behind it. A split-friction stretch holds both wheels of one side on another surface.
Checked on the theta profiles :func:`road_nuisances` gives, sampled on a fine grid.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tfdaemon.core.params import ModelParams
from tfdaemon.sim import evaluate as ev
from tfdaemon.sim import profiles as pr

DT = 0.001


def _intervals(x: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) of the runs where ``x`` is on (True)."""
    on = np.flatnonzero(np.diff(np.concatenate([[0], x.astype(int), [0]])))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(on[::2], on[1::2], strict=True)]


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 6, 7, 8])
def test_a_patch_meets_the_rear_wheel_wheelbase_over_v_after_the_front(seed: int) -> None:
    base = pr.PiecewiseLinear.constant(1.0)
    v = 15.0
    speed = pr.PiecewiseLinear.constant(v)
    dur, wb = 300.0, 2.7
    thetas, label = ev.road_nuisances(np.random.default_rng(seed), base, speed, dur, wb)
    t = np.arange(0.0, dur, DT)
    th = np.stack([np.asarray(p(t)) for p in thetas])
    assert th.min() >= ev.THETA_FLOOR and th.max() <= 5.8
    if "split(" in label:
        return  # (splits: the next test; here the patches alone)
    assert "patches(" in label
    for side in (0, 1):
        front, rear = th[side] - 1.0, th[side + 2] - 1.0
        fr = _intervals(front > 1e-9, t)
        rr = _intervals(rear > 1e-9, t)
        assert len(fr) == len(rr)
        for (a, b), (c, d) in zip(fr, rr, strict=True):
            assert c - a == pytest.approx(wb / v, abs=3 * DT)  # the same spot, later
            assert (d - c) == pytest.approx(b - a, abs=3 * DT)
            assert 1.0 / v - 3 * DT <= b - a <= 20.0 / v + 3 * DT  # 1-20 m at v
        assert front[-1] == 0.0 and rear[-1] == 0.0  # behind the patches the grip is back
    # the same seed gives the same road
    again, label2 = ev.road_nuisances(np.random.default_rng(seed), base, speed, dur, wb)
    assert label2 == label and all(a == b for a, b in zip(again, thetas, strict=True))


def test_a_split_holds_one_side_on_another_surface_and_ends() -> None:
    base = pr.PiecewiseLinear.constant(1.0)
    found = 0
    for seed in range(40):
        thetas, label = ev.road_nuisances(np.random.default_rng(seed), base,
                                          pr.PiecewiseLinear.constant(1.0), 300.0, 2.7)
        if "split(" not in label:
            continue
        found += 1
        t = np.arange(0.0, 300.0, 0.01)
        th = np.stack([np.asarray(p(t)) for p in thetas])
        side = 0 if label.split("split(")[1][0] == "L" else 1
        # at v = 1 m/s no patch is shorter than 1 s; the split is the long run
        runs = _intervals(th[side] > 1.0 + 1e-9, t)
        longest = max(runs, key=lambda r: r[1] - r[0])
        assert 20.0 - 0.1 <= longest[1] - longest[0] <= 120.0 + 0.1
        mid = int((longest[0] + longest[1]) / 2 / 0.01)
        assert th[side][mid] == pytest.approx(th[side + 2][mid])  # both wheels of the side
        assert th[side][mid] in (pytest.approx(2.5), pytest.approx(4.0))  # wet or snow
        assert th[side][-1] == pytest.approx(1.0)  # the road comes back
    assert 4 <= found <= 24  # SPLIT_SHARE of 40 drives, loosely


def test_the_nuisances_change_only_the_fault_free_drives_theta() -> None:
    from pathlib import Path

    from tfdaemon.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml")
    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    spec = ev.MatrixSpec(seed=5)
    with_n = dataclasses.replace(spec, road_nuisances=True)
    for kind in ("none", "jump"):
        a = ev.draw_drive(spec, params, 0.5, 1.5, kind, 3)
        b = ev.draw_drive(with_n, params, 0.5, 1.5, kind, 3)
        # the trip, the car and its sensors are the drive's as before
        assert a.case.driver == b.case.driver and a.sensor == b.sensor
        assert a.case.seed == b.case.seed and a.style == b.style
        assert a.case.path == b.case.path
        if kind == "jump":
            assert a == b
        else:
            assert b.road.startswith(a.road + "+") and "patches(" in b.road
            assert b.case.theta != a.case.theta
