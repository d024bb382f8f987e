"""Fixtures for the CAN edge tests (helpers live in canio_helpers)."""

from __future__ import annotations

import cantools
import pytest
from canio_helpers import RAV4_DBC, REF_CONFIG, REPO, WRX_DBC, need

from tfdaemon.config import Config, load_config


@pytest.fixture(scope="session")
def ref_cfg() -> Config:
    return load_config(REF_CONFIG)


@pytest.fixture(scope="session")
def ref_db(ref_cfg: Config) -> cantools.database.Database:
    return ref_cfg.db


@pytest.fixture(scope="session")
def rav4_cfg() -> Config:
    return load_config(REPO / "config" / "rav4.yaml", overrides={"dbc": str(need(RAV4_DBC))})


@pytest.fixture(scope="session")
def wrx_cfg() -> Config:
    return load_config(REPO / "config" / "wrx.yaml", overrides={"dbc": str(need(WRX_DBC))})
