"""Shared fixtures: the default configuration and simulated drives (cached per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import Config, load_config
from tfdaemon.sim.plant import Drive
from tfdaemon.sim.scenario import Scenario, load_scenario

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cfg() -> Config:
    return load_config(REPO / "config" / "tfdaemon.yaml")


@pytest.fixture(scope="session")
def gains(cfg: Config) -> Gains:
    return resolve_gains(cfg)


_DRIVES: dict[str, tuple[Scenario, Drive]] = {}


@pytest.fixture(scope="session")
def drive():
    """drive(name) -> (scenario, simulated drive), simulated once per session."""

    def get(name: str) -> tuple[Scenario, Drive]:
        if name not in _DRIVES:
            sc = load_scenario(name)
            _DRIVES[name] = (sc, sc.simulate())
        return _DRIVES[name]

    return get


@pytest.fixture
def engine_for(cfg: Config, gains: Gains):
    def make(config: Config | None = None):
        return build_engine(config or cfg, gains=gains if config is None else None)[0]

    return make


def write_two_vehicles(base: Path, drive, cfg: Config, healthy_suffix: str = ".log"
                       ) -> list[Path]:
    """Two vehicles' logs in ``base``: the paper's jump drive (FL raises JUMP_FAULT),
    ``veh-0042.2026-12-01.log``, and the same trip on four healthy tires,
    ``veh-0043.2026-12-01`` + ``healthy_suffix``."""
    import dataclasses

    from tfdaemon.sim import profiles as pr
    from tfdaemon.sim.drive import write_drive
    from tfdaemon.sim.plant import simulate

    sc, d = drive("paper-jump")
    jump = base / "veh-0042.2026-12-01.log"
    write_drive(d, cfg, jump)
    th = pr.ThetaSpec(pr.PiecewiseLinear.constant(1.0), None, ())
    ok = base / f"veh-0043.2026-12-01{healthy_suffix}"
    write_drive(simulate(dataclasses.replace(sc.case, theta=(th, th, th, th))), cfg, ok)
    return [jump, ok]

