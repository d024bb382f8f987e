"""Helpers for the CAN edge tests: paths to the reference and real data, frame builders.

A uniquely named module (not ``conftest``) so that test modules can import it.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cantools
import pytest

from tfdaemon.canio.checksums import crc8_sae_j1850_data_id

REPO = Path(__file__).resolve().parents[2]
REF_CONFIG = REPO / "config" / "tfdaemon.yaml"
REF_DBC = REPO / "dbc" / "tfdaemon.dbc"
REALDATA = (REPO / ".." / "shared" / "realdata").resolve()
RAV4 = REALDATA / "toyota-rav4"
WRX = REALDATA / "subaru-wrx"
RAV4_DBC = RAV4 / "toyota_new_mc_pt_generated.dbc"
RAV4_LOG = RAV4 / "rav4-highway-seg40.candump.log"
WRX_DBC = WRX / "subaru_outback_2015_generated.dbc"
WRX_LOG = WRX / "wrx-allgears.candump.log"


def need(path: Path) -> Path:
    """Skip the test when real data is absent (a user's own clone)."""
    if not path.exists():
        pytest.skip(f"real data not present: {path} (expected beside the repo in ../shared)")
    return path


def read_candump(path: Path, channel: str = "can0") -> Iterator[tuple[float, int, bytes]]:
    """(timestamp, id, data) of every data frame of ``channel`` in a candump -L log."""
    with path.open() as fh:
        for line in fh:
            parts = line.split()
            if len(parts) < 3 or not parts[0].startswith("(") or parts[1] != channel:
                continue
            ident, _, data = parts[2].partition("#")
            if data.startswith("R"):
                continue
            yield float(parts[0][1:-1]), int(ident, 16), bytes.fromhex(data)


def ref_frame(db: cantools.database.Database, name: str, **signals: float) -> bytes:
    """A reference-DBC frame with the given physical values (unset signals 0) and a
    correct CRC in byte 7 (E2E: CRC-8 SAE J1850 over data ID = frame ID, then bytes 0..6)."""
    msg = db.get_message_by_name(name)
    values = {s.name: 0 for s in msg.signals}
    values.update(signals)
    data = bytearray(msg.encode(values, strict=False))
    data[7] = crc8_sae_j1850_data_id(msg.frame_id, bytes(data), 7)
    return bytes(data)
