"""Frame checksums and CRCs, and a registry of them by name.

Every algorithm in the registry has one shape: given the frame ID, the frame's data bytes
and the index of the (whole) byte that carries the checksum, it returns the checksum value
that byte must hold. The checksum byte itself is never part of the input.

Algorithms:

``crc8_sae_j1850``
    CRC-8 SAE J1850 (AUTOSAR ``Crc_CalculateCRC8``): poly 0x1D, init 0xFF, xorout 0xFF,
    not reflected; check value 0x4B for ASCII ``123456789``. Over the data bytes except
    the checksum byte.
``crc8_sae_j1850_data_id``
    AUTOSAR E2E profile 1 style: the same CRC over the 16-bit data ID, low byte first,
    then the data bytes except the checksum byte. The data ID defaults to the frame ID
    (tfdaemon's reference DBC and alarm frames use that).
``toyota``
    Toyota's 8-bit sum (opendbc ``toyota_checksum``): frame length + the bytes of the
    frame ID + the data bytes except the checksum byte, modulo 256.
``subaru``
    Subaru's 8-bit sum (opendbc ``subaru_checksum``, checksum in byte 0 on the global
    platform): the bytes of the frame ID + the data bytes except the checksum byte,
    modulo 256. Not verified on real frames here (the WRX log has no checksummed frame).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Final

ChecksumFn = Callable[[int, bytes, int], int]
"""``fn(frame_id, data, checksum_byte_index) -> expected checksum byte``."""


def _make_crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_J1850_TABLE: Final[tuple[int, ...]] = _make_crc8_table(0x1D)


def crc8_sae_j1850_bytes(data: bytes, init: int = 0xFF, xorout: int = 0xFF) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) of ``data``.

    >>> hex(crc8_sae_j1850_bytes(b"123456789"))
    '0x4b'
    """
    return _crc8_j1850_skip(init, data, -1) ^ xorout


def _id_bytes_sum(frame_id: int) -> int:
    s = 0
    while frame_id:
        s += frame_id & 0xFF
        frame_id >>= 8
    return s


def _crc8_j1850_skip(crc: int, data: bytes, skip: int) -> int:
    """Continue a J1850 CRC (register ``crc``, before xorout) over ``data`` less byte ``skip``.

    The CRC of ``data[:skip] + data[skip + 1:]`` without building that copy (this runs
    on every checksummed frame); ``skip = -1`` skips nothing.
    """
    table = _J1850_TABLE
    for k in range(len(data)):
        if k != skip:
            crc = table[crc ^ data[k]]
    return crc


def crc8_sae_j1850(frame_id: int, data: bytes, checksum_byte: int) -> int:
    """CRC-8 SAE J1850 over ``data`` without the checksum byte (the ID is not covered)."""
    del frame_id
    return _crc8_j1850_skip(0xFF, data, checksum_byte) ^ 0xFF


def crc8_sae_j1850_data_id(
    frame_id: int, data: bytes, checksum_byte: int, *, data_id: int | None = None
) -> int:
    """CRC-8 SAE J1850 over the data ID (low byte, high byte) and ``data`` without the
    checksum byte. ``data_id`` defaults to ``frame_id`` (its low 16 bits)."""
    did = frame_id if data_id is None else data_id
    table = _J1850_TABLE
    crc = table[0xFF ^ (did & 0xFF)]
    crc = table[crc ^ ((did >> 8) & 0xFF)]
    return _crc8_j1850_skip(crc, data, checksum_byte) ^ 0xFF


def toyota(frame_id: int, data: bytes, checksum_byte: int) -> int:
    """Toyota: (len(data) + ID bytes + data bytes except the checksum byte) & 0xFF."""
    s = len(data) + _id_bytes_sum(frame_id) + sum(data) - data[checksum_byte]
    return s & 0xFF


def subaru(frame_id: int, data: bytes, checksum_byte: int) -> int:
    """Subaru: (ID bytes + data bytes except the checksum byte) & 0xFF."""
    s = _id_bytes_sum(frame_id) + sum(data) - data[checksum_byte]
    return s & 0xFF


#: The checksum functions by the names the configuration accepts
#: (:data:`tfdaemon.config.ALGORITHMS`; a test checks the two agree).
ALGORITHMS: dict[str, ChecksumFn] = {
    "crc8_sae_j1850": crc8_sae_j1850,
    "crc8_sae_j1850_data_id": crc8_sae_j1850_data_id,
    "toyota": toyota,
    "subaru": subaru,
}
TAKES_DATA_ID: frozenset[str] = frozenset({"crc8_sae_j1850_data_id"})


def get_checksum(name: str, data_id: int | None = None) -> ChecksumFn:
    """The checksum function registered as ``name``, bound to ``data_id`` if it takes one.

    Raises:
        KeyError: ``name`` is not registered.
        ValueError: a ``data_id`` was given to an algorithm that takes none.
    """
    fn = ALGORITHMS[name]
    if name in TAKES_DATA_ID:
        return partial(crc8_sae_j1850_data_id, data_id=data_id) if data_id is not None else fn
    if data_id is not None:
        raise ValueError(f"checksum algorithm {name!r} takes no data_id")
    return fn
