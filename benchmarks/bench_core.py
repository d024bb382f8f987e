"""Cost of the observer: per wheel-step and the core share at 4 wheels x 100 Hz.

Prints figures (no pass/fail): the machine is noisy, so ratios are against a
baseline measured in the same run:
  * the built kernel (setup.py compiles tfdaemon/core/observer.py with mypyc), with
    the sub-steps the shipped configuration takes for a 10 ms frame period
    (max_substep_s = 10 ms -> 1 sub-step);
  * baseline: the same source interpreted (tfdaemon._pure.interpreted_module), the
    cost without the build (TFDAEMON_PURE=1).
Run: python benchmarks/bench_core.py
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from tfdaemon._pure import build_status, interpreted_module
from tfdaemon.core import observer as built


def model() -> built.ObserverModel:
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


def per_step(mod: Any, m: Any, om_l: list[float], tq_l: list[float], dt: float) -> float:
    def run() -> None:
        o = mod.WheelObserver(m, 2.5, om_l[0])
        for w, t in zip(om_l, tq_l, strict=False):
            o.step(dt, w, t)

    return best_of(run) / len(om_l)


def main() -> None:
    n = 20000
    dt = 0.01
    omega, torque = inputs(n)
    om_l, tq_l = omega.tolist(), torque.tolist()
    m = model()
    subs = math.ceil(dt / m.max_substep_s - 1e-9)
    src = interpreted_module("tfdaemon.core.observer")
    m_src = src.ObserverModel(**{f.name: getattr(m, f.name) for f in dataclasses.fields(m)})
    t_built = per_step(built, m, om_l, tq_l, dt)
    t_src = per_step(src, m_src, om_l, tq_l, dt)
    core = 4 * 100 * t_built
    print(f"build: {build_status()}; scheme: linearly implicit Euler, {subs} sub-step(s) "
          f"per 10 ms frame, FOH inputs")
    print(f"built kernel (daemon)   : {t_built * 1e6:8.3f} us per wheel-step "
          f"({t_built / subs * 1e6:.3f} us per sub-step)")
    print(f"interpreted (baseline)  : {t_src * 1e6:8.3f} us per wheel-step "
          f"(the build is {t_src / t_built:.1f}x faster)")
    print(f"4 wheels x 100 Hz       : {core * 100:8.4f} % of one core (target <= 0.5 %); "
          f"interpreted {4 * 100 * t_src * 100:.3f} %")


if __name__ == "__main__":
    main()
