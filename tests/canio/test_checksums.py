"""Checksums: public test vectors, the registry, and real frames."""

from __future__ import annotations

import cantools
import pytest
from canio_helpers import RAV4_DBC, RAV4_LOG, need, read_candump

from tfdaemon import config
from tfdaemon.canio.checksums import (
    ALGORITHMS,
    TAKES_DATA_ID,
    crc8_sae_j1850,
    crc8_sae_j1850_bytes,
    crc8_sae_j1850_data_id,
    get_checksum,
    subaru,
    toyota,
)

# AUTOSAR SWS CRC Library, 8-bit SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) table.
AUTOSAR_J1850 = [
    ("00000000", 0x59),
    ("F20183", 0x37),
    ("0FAA0055", 0x79),
    ("00FF5511", 0xB8),
    ("332255AABBCCDDEEFF", 0xCB),
    ("926B55", 0x8C),
    ("FFFFFFFF", 0x74),
]


def test_check_value_123456789() -> None:
    assert crc8_sae_j1850_bytes(b"123456789") == 0x4B


@pytest.mark.parametrize("hexdata, crc", AUTOSAR_J1850)
def test_autosar_vectors(hexdata: str, crc: int) -> None:
    assert crc8_sae_j1850_bytes(bytes.fromhex(hexdata)) == crc


def test_checksum_byte_is_excluded() -> None:
    data = bytes.fromhex("F20183") + b"\xaa"
    assert crc8_sae_j1850(0x123, data, 3) == 0x37
    assert crc8_sae_j1850(0x123, b"\xaa" + bytes.fromhex("F20183"), 0) == 0x37


def test_data_id_is_prefixed_low_byte_first() -> None:
    data = bytes(range(7)) + b"\x00"
    assert crc8_sae_j1850_data_id(0x1A0, data, 7) == crc8_sae_j1850_bytes(
        b"\xa0\x01" + bytes(range(7))
    )
    fn = get_checksum("crc8_sae_j1850_data_id", data_id=0x1234)
    assert fn(0x1A0, data, 7) == crc8_sae_j1850_bytes(b"\x34\x12" + bytes(range(7)))


def test_toyota_and_subaru_formulas() -> None:
    d = bytes([1, 2, 3, 4, 5, 6, 7, 0xEE])
    assert toyota(0x2C1, d, 7) == (8 + 0x02 + 0xC1 + 28) & 0xFF
    d0 = bytes([0xEE, 1, 2, 3, 4, 5, 6, 7])
    assert subaru(0x122, d0, 0) == (0x01 + 0x22 + 28) & 0xFF


def test_registry() -> None:
    assert set(ALGORITHMS) == {"crc8_sae_j1850", "crc8_sae_j1850_data_id", "toyota", "subaru"}
    # The configuration's schema names the same algorithms, in the same order, and the
    # same ones take a data ID: config validates the names, canio implements them.
    assert config.ALGORITHMS == tuple(ALGORITHMS)
    assert config.TAKES_DATA_ID == TAKES_DATA_ID
    assert get_checksum("toyota") is toyota
    with pytest.raises(KeyError):
        get_checksum("crc32")
    with pytest.raises(ValueError):
        get_checksum("toyota", data_id=1)


def test_toyota_checksum_valid_on_every_real_rav4_frame() -> None:
    """Every checksummed Toyota message in the real log (GAS_PEDAL 0x2C1: 1890 frames)."""
    db = cantools.database.load_file(str(need(RAV4_DBC)), strict=False)
    by_id = {m.frame_id: m for m in db.messages if "CHECKSUM" in [s.name for s in m.signals]}
    counts: dict[str, list[int]] = {}
    for _, fid, data in read_candump(need(RAV4_LOG)):
        m = by_id.get(fid)
        if m is None:
            continue
        c = counts.setdefault(m.name, [0, 0])
        d = data[: m.length]
        c[toyota(fid, d, m.length - 1) == d[-1]] += 1
    assert counts["GAS_PEDAL"] == [0, 1890]
    assert all(bad == 0 for bad, _ in counts.values()), counts
