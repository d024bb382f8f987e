#!/usr/bin/env python3
"""Atheris (libFuzzer) harness for the DBC codec (tfdaemon.canio.codec.Codec.decode).

    python tests/fuzz/fuzz_codec.py -max_total_time=30 [corpus_dir]

Each input is a sequence of frames fed to one codec of the reference config
(config/tfdaemon.yaml), so the counter state is exercised too: an arbitrary ID (mapped
IDs 0x1A0..0x1A3 favoured, standard or extended), arbitrary flags (FD, remote, error),
0..64 data bytes (sometimes with a correct CRC, so the value checks are reached) and an
arbitrary timestamp (NaN and inf included); ``check_timeouts`` is called in between.
``decode`` must never raise; a decoded value must be finite and inside the DBC range;
a frame that gives nothing must have been counted (rejection or unmapped).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import atheris  # type: ignore[import-untyped]

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

with atheris.instrument_imports():
    from tfdaemon.canio.checksums import crc8_sae_j1850_data_id
    from tfdaemon.canio.codec import Codec
    from tfdaemon.config import load_config

CFG = load_config(REPO / "config" / "tfdaemon.yaml")
MAPPED = (0x1A0, 0x1A1, 0x1A2, 0x1A3)
OMEGA_MAX = 500.0 / 3.6 / CFG.vehicle.wheel_radius_m


def TestOneInput(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    codec = Codec.from_config(CFG)
    for _ in range(fdp.ConsumeIntInRange(1, 8)):
        if fdp.remaining_bytes() == 0:
            break
        sel = fdp.ConsumeIntInRange(0, 7)
        if sel < 4:
            fid = MAPPED[sel]
        else:
            fid = fdp.ConsumeIntInRange(0, 0x1FFFFFFF if sel == 7 else 0x7FF)
        ext = fdp.ConsumeBool() and sel >= 6
        fd = fdp.ConsumeIntInRange(0, 7) == 0
        remote = fdp.ConsumeIntInRange(0, 15) == 0
        error = fdp.ConsumeIntInRange(0, 15) == 0
        t = fdp.ConsumeRegularFloat() if fdp.ConsumeBool() else fdp.ConsumeFloat()
        payload = bytearray(fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 64)))
        if len(payload) >= 8 and fdp.ConsumeBool():
            payload[7] = crc8_sae_j1850_data_id(fid & 0x7FF, bytes(payload[:8]), 7)
        before = sum(codec.rejections.values()) + codec.unmapped
        inp = codec.decode(fid, bytes(payload), t, is_extended=ext, is_fd=fd,
                           is_remote=remote, is_error=error)
        after = sum(codec.rejections.values()) + codec.unmapped
        if inp is None:
            assert after > before, (hex(fid), bytes(payload), ext, fd, remote, error)
        else:
            assert not (error or remote or ext or fd) and fid in MAPPED
            for w in inp.omega_rad_s:
                assert w is None or (math.isfinite(w) and 0.0 <= w <= OMEGA_MAX + 1e-9), w
            for q in inp.torque_nm:
                assert q is None or (math.isfinite(q) and -10000.0 <= q <= 10000.0), q
        if fdp.ConsumeIntInRange(0, 3) == 0:
            codec.check_timeouts(t)


def _seed_corpus() -> str:
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="fuzz_codec_")) / "corpus"
    d.mkdir()
    for i in range(8):
        (d / f"seed-{i}").write_bytes(bytes([i, i % 4, 0, 0, 0, 1, 8]) + bytes(range(i, i + 40)))
    return str(d)


def main() -> None:
    argv = list(sys.argv)
    if not any(not a.startswith("-") for a in argv[1:]):
        argv.append(_seed_corpus())
    atheris.Setup(argv, TestOneInput)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
