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
