"""Cost of the observer: per wheel-step, the core share at 4 wheels x 100 Hz, and batched.

Prints figures (no pass/fail): the machine is noisy, so ratios are against
baselines measured in the same run:
  * baseline A: the same kernel on numpy arrays of one wheel (what a naive
    "vectorised" per-wheel implementation costs);
  * the scalar path (the daemon), with the sub-steps the shipped configuration
    takes for a 10 ms frame period (max_substep_s = 10 ms -> 1 sub-step);
  * the batch path over 4096 wheels (fleet replay), per wheel-step.
Run: python benchmarks/bench_core.py
"""

from __future__ import annotations

import math
import time

import numpy as np

from tfdaemon.core.observer import BatchObserver, ObserverModel, WheelObserver


def model() -> ObserverModel:
    """The shipped configuration's observer (config/tfdaemon.yaml, gains designed)."""
    from pathlib import Path

    from tfdaemon.app import build_engine
    from tfdaemon.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[1] / "config" / "tfdaemon.yaml")
    return build_engine(cfg)[0].model


def inputs(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    omega = 80.0 - np.cumsum(np.abs(rng.normal(0.05, 0.05, n)))
    torque = 900.0 + 300.0 * np.sin(np.arange(n) * 0.05)
    return np.maximum(omega, 0.0), torque


def best_of(fn, repeat: int = 5) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    n = 20000
    dt = 0.01
    omega, torque = inputs(n)
    om_l, tq_l = omega.tolist(), torque.tolist()
    m = model()
    subs = math.ceil(dt / m.max_substep_s - 1e-9)

    def scalar() -> None:
        o = WheelObserver(m, 2.5, om_l[0])
        for w, t in zip(om_l, tq_l, strict=False):
            o.step(dt, w, t)

    def numpy_one() -> None:
        o = BatchObserver(m, 2.5, np.array([om_l[0]]))
        for k in range(n // 10):
            o.step(dt, omega[k : k + 1], torque[k : k + 1])

    t_scalar = best_of(scalar) / n
    t_np1 = best_of(numpy_one, 3) / (n // 10)
    per_substep = t_scalar / subs
    core = 4 * 100 * t_scalar
    print(f"scheme: linearly implicit Euler, {subs} sub-step(s) per 10 ms frame, FOH inputs")
    print(f"scalar (daemon) path   : {t_scalar * 1e6:8.2f} us per wheel-step "
          f"({per_substep * 1e6:.2f} us per sub-step)")
    print(f"baseline numpy 1-wheel : {t_np1 * 1e6:8.2f} us per wheel-step "
          f"(scalar is {t_np1 / t_scalar:.1f}x faster)")
    print(f"4 wheels x 100 Hz      : {core * 100:8.3f} % of one core (target <= 0.5 %)")

    nb = 4096
    steps = 200
    rng = np.random.default_rng(2)
    om0 = rng.uniform(20, 90, nb)
    bo = BatchObserver(m, 2.5, om0)
    om_b = om0.copy()

    def batch() -> None:
        nonlocal om_b
        for _k in range(steps):
            om_b = np.maximum(om_b - 0.05, 0.0)
            bo.step(dt, om_b, 900.0)

    t_batch = best_of(batch, 3) / (steps * nb)
    print(f"batch over {nb} wheels : {t_batch * 1e6:8.3f} us per wheel-step "
          f"({t_scalar / t_batch:.0f}x the scalar path's throughput)")


if __name__ == "__main__":
    main()
