"""Assembly: a validated :class:`~tfdaemon.config.Config` -> the engine and its edges.

The daemon, the demo, replay, simulate and calibrate all build their engine
here, so every path runs the same maths with the same gains.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tfdaemon.config import Config, GivenGains
from tfdaemon.core.engine import Engine
from tfdaemon.core.model import StateSpace, state_space
from tfdaemon.core.observer import ObserverModel
from tfdaemon.core.params import ModelParams, ObserverGains
from tfdaemon.errors import ConfigError

if TYPE_CHECKING:
    from tfdaemon.core.design import Design

log = logging.getLogger("tfdaemon")


@dataclass(frozen=True)
class Gains:
    """The observer gains in use and where they came from."""

    L: tuple[float, float, float]
    P: tuple[tuple[float, ...], ...]
    gamma2: float
    dbar: float
    theory_threshold_rad_s: float
    source: str  # "design", "design-cache" or "given"


def model_state_space(cfg: Config) -> StateSpace:
    return state_space(ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config"))


def _design_key(cfg: Config) -> str:
    blob = json.dumps(
        {
            "tire": cfg.tire.__dict__,
            # (the geometry sets no gain: a car's track or wheelbase shares its design)
            "vehicle": {k: v for k, v in cfg.vehicle.__dict__.items()
                        if k not in ("track_m", "wheelbase_m")},
            "band": cfg.band.__dict__,
            "gamma1": cfg.observer.gamma1,
            "objective": cfg.observer.design_objective,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _gains_from(d: Design, source: str) -> Gains:
    """The plain-float view of a Theorem 1 design (given or designed)."""
    return Gains(
        L=(float(d.L[0]), float(d.L[1]), float(d.L[2])),
        P=tuple(tuple(float(v) for v in row) for row in d.P),
        gamma2=float(d.gamma2),
        dbar=float(d.dbar),
        theory_threshold_rad_s=float(d.residual_threshold),
        source=source,
    )


def user_cache_dir() -> Path | None:
    """Where offline commands (replay, check-config --log, evaluate, calibrate) keep the
    observer gains they designed, by model hash (``tfdaemon.app.resolve_gains``), so a
    process that replays one short log does not pay for a design (about 1 s with the
    cvxpy import): ``$TFDAEMON_CACHE_DIR``, else ``$XDG_CACHE_HOME/tfdaemon``, else
    ``~/.cache/tfdaemon``; None (no cache) when no home is known. The daemon caches in
    its state directory."""
    env = os.environ.get("TFDAEMON_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "tfdaemon"
    try:
        return Path.home() / ".cache" / "tfdaemon"
    except RuntimeError:  # no home directory
        return None


def resolve_gains(cfg: Config, cache_dir: Path | None = None) -> Gains:
    """The configured gains, or a Theorem 1 design (cached in ``cache_dir`` by model hash).

    Raises:
        DesignError: no design exists for these parameters, or cvxpy is missing.
        ConfigError: given gains fail conditions (17)-(18).
    """
    from tfdaemon.core.design import design_gains, design_gains_margin, evaluate_gains

    ss = model_state_space(cfg)
    og = cfg.observer
    if isinstance(og.gains, GivenGains):
        d = evaluate_gains(ss, cfg.band, og.gamma1, og.gains.L, og.gains.P, og.gains.gamma2)
        if not d.check.ok:
            raise ConfigError(
                [
                    f"observer.gains: the given L, P, gamma2 fail Theorem 1: {r}"
                    for r in d.check.reasons
                ]
            )
        return _gains_from(d, "given")
    key = _design_key(cfg)
    cache = cache_dir / f"design-{key}.json" if cache_dir is not None else None
    if cache is not None and cache.is_file():
        try:
            c = json.loads(cache.read_text())
            return Gains(
                L=(float(c["L"][0]), float(c["L"][1]), float(c["L"][2])),
                P=tuple(tuple(r) for r in c["P"]),
                gamma2=float(c["gamma2"]),
                dbar=float(c["dbar"]),
                theory_threshold_rad_s=float(c["residual_threshold"]),
                source="design-cache",
            )
        except (OSError, ValueError, KeyError, TypeError) as err:
            log.warning("ignoring design cache %s: %s", cache, err)
    if og.design_objective == "margin":
        d = design_gains_margin(ss, cfg.band, og.gamma1)
    else:
        d = design_gains(ss, cfg.band, og.gamma1, objective=og.design_objective)
    g = _gains_from(d, "design")
    if cache is not None:
        try:
            from tfdaemon.statefile import write_json_atomic

            write_json_atomic(
                cache,
                {
                    "L": g.L,
                    "P": g.P,
                    "gamma2": g.gamma2,
                    "dbar": g.dbar,
                    "residual_threshold": g.theory_threshold_rad_s,
                },
            )
        except OSError as err:
            log.warning("cannot cache the gain design in %s: %s", cache, err)
    return g


def observer_model(cfg: Config, gains: Gains) -> ObserverModel:
    og = cfg.observer
    try:
        og_core = ObserverGains(
            L=gains.L,
            gamma1=og.gamma1,
            k_sgn=og.k_sgn,
            theta_min=og.theta_min,
            theta_max=og.theta_max,
            boundary_layer_rad_s=og.boundary_layer_rad_s,
            max_substep_s=og.max_substep_s,
            slip_substep_s=og.slip_substep_s,
            adapt_min_slip_m_s=og.adapt_min_slip_m_s,
            speed_ref_gain_per_s=og.speed_ref_gain_per_s,
            adapt_bandwidth_per_s=og.adapt_bandwidth_per_s,
            grip_bound=og.grip_bound,
            grip_margin=og.grip_bound_margin,
            grip_trigger=og.grip_bound_trigger,
        )
    except ValueError as err:
        raise ConfigError([f"observer: {err}"]) from err
    return ObserverModel.from_design(model_state_space(cfg), og_core)


def build_engine(
    cfg: Config, *, cache_dir: Path | None = None, gains: Gains | None = None
) -> tuple[Engine, Gains]:
    """The engine for a config: gains resolved (or the ones given), theory threshold filled in."""
    if gains is None:
        gains = resolve_gains(cfg, cache_dir)
    model = observer_model(cfg, gains)
    try:
        rules = cfg.rules.to_rule_params(gains.theory_threshold_rad_s)
    except ValueError as err:
        raise ConfigError([f"rules: {err}"]) from err
    eng = Engine(model, cfg.band, rules, theta0=cfg.observer.theta_init,
                 track_m=cfg.vehicle.track_m, wheelbase_m=cfg.vehicle.wheelbase_m)
    return eng, gains


def config_info(cfg: Config, gains: Gains) -> dict[str, str]:
    return {
        "config": str(cfg.source or ""),
        "dbc": str(cfg.dbc),
        "interface": cfg.bus.interface,
        "channel": cfg.bus.channel,
        "gains": gains.source,
    }


__all__ = ["Gains", "build_engine", "config_info", "observer_model", "resolve_gains"]
