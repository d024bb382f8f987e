"""Fixtures of the robustness tests: the reference config, its gains, simulated drives
(each simulated once per session) and frame builders for the reference DBC."""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.canio.checksums import crc8_sae_j1850_data_id
from tfdaemon.config import Config, load_config
from tfdaemon.sim.plant import Drive
from tfdaemon.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
REF_CONFIG = REPO / "config" / "tfdaemon.yaml"

#: mapped IDs of the reference config: speeds F/R, torques F/R
SPEED_IDS = (0x1A0, 0x1A1)
TORQUE_IDS = (0x1A2, 0x1A3)
MAPPED_IDS = SPEED_IDS + TORQUE_IDS


def ref_payload(frame_id: int, raw1: int, raw2: int, counter: int) -> bytes:
    """A reference-DBC frame: two 16-bit raw values (bytes 0-1, 2-3, little endian, two's
    complement for the signed torques), the 4-bit counter in bits 48..51 and a correct
    E2E CRC-8 in byte 7."""
    d = bytearray(8)
    d[0:2] = (raw1 & 0xFFFF).to_bytes(2, "little")
    d[2:4] = (raw2 & 0xFFFF).to_bytes(2, "little")
    d[6] = counter & 0x0F
    d[7] = crc8_sae_j1850_data_id(frame_id, bytes(d), 7)
    return bytes(d)


def counter_of(data: bytes) -> int:
    return data[6] & 0x0F


def crc_ok(frame_id: int, data: bytes) -> bool:
    return crc8_sae_j1850_data_id(frame_id, data[:8], 7) == data[7]


@pytest.fixture(scope="session")
def cfg() -> Config:
    return load_config(REF_CONFIG)


@pytest.fixture(scope="session")
def gains(cfg: Config) -> Gains:
    return resolve_gains(cfg)


_DRIVES: dict[str, Drive] = {}


@pytest.fixture(scope="session")
def drive():
    """drive(name) -> the simulated drive of a shipped scenario (once per session)."""

    def get(name: str) -> Drive:
        if name not in _DRIVES:
            _DRIVES[name] = load_scenario(name).simulate()
        return _DRIVES[name]

    return get


@pytest.fixture
def new_engine(cfg: Config, gains: Gains):
    def make():
        return build_engine(cfg, gains=gains)[0]

    return make
