"""ASAM MDF4 (.mf4) bus logging read through open_log (tfdaemon.logio.mf4).

The MF4 files here are written by an independent writer, python-can's MF4Writer (built
on asammdf), from frames python-can itself read: the shipped RAV4 and WRX logs (from
../shared/realdata, skipped with the reason where it is absent) and a synthetic log
with every frame kind. Read back, they must give the frames of the candump log (time
within 1 us) and, replayed, its events and summary.
"""

from __future__ import annotations

import gzip
import sys
from pathlib import Path

import can
import pytest

from tfdaemon.app import build_engine
from tfdaemon.canio.codec import Codec
from tfdaemon.config import load_config
from tfdaemon.errors import LogFormatError
from tfdaemon.logio import LogFrame, open_log, write_log
from tfdaemon.replay import replay_log

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "realdata"
CARS = {
    "rav4": ("toyota-rav4", "toyota_new_mc_pt_generated.dbc", "rav4-highway-seg40.candump.log"),
    "wrx": ("subaru-wrx", "subaru_outback_2015_generated.dbc", "wrx-allgears.candump.log"),
}


def to_mf4(log: Path, out: Path) -> int:
    """Write the frames python-can reads from ``log`` with python-can's MF4Writer."""
    n = 0
    with can.MF4Writer(str(out), compression_level=0) as w:
        for msg in can.LogReader(str(log)):
            w.on_message_received(msg)
            n += 1
    return n


def frames(path: Path, **kw: object) -> tuple[list[LogFrame], object]:
    with open_log(path, **kw) as stream:  # type: ignore[arg-type]
        out = list(stream)
    return out, stream.stats


def same_frames(a: list[LogFrame], b: list[LogFrame]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert abs(x.t_s - y.t_s) < 1e-6, (x, y)
        # channel, ID, data, extended, FD, remote, error, (line), FD flags, remote DLC
        assert (x[1:8], x[9:]) == (y[1:8], y[9:]), (x, y)


def test_every_frame_kind_reads_back_as_written(tmp_path: Path) -> None:
    """Standard, extended, empty, FD (with BRS and ESI), remote and error frames on two
    buses, written as candump, converted by python-can, read back: the same frames."""
    src = [
        LogFrame(100.000001, "can0", 0x123, bytes(range(8)), False, False, False, False, 0, 0, 0),
        LogFrame(100.010002, "can0", 0x1ABCDEF0, b"\x01\x02", True, False, False, False, 0, 0,
                 0),
        LogFrame(100.020003, "can1", 0x7FF, b"", False, False, False, False, 0, 0, 0),
        LogFrame(100.030004, "can1", 0x456, bytes(range(64)), False, True, False, False, 0, 3,
                 0),
        LogFrame(100.040005, "can0", 0x321, bytes(range(12)), True, True, False, False, 0, 0, 0),
        LogFrame(100.050006, "can0", 0x111, b"", False, False, True, False, 0, 0, 4),
    ]
    log = tmp_path / "all.log"
    write_log(log, src)
    mf4 = tmp_path / "all.mf4"
    assert to_mf4(log, mf4) == len(src)
    want, _ = frames(log)
    got, stats = frames(mf4)
    same_frames(got, want)
    assert [f.line for f in got] == [1, 2, 3, 4, 5, 6]  # the record index
    assert (stats.lines, stats.frames, dict(stats.skipped)) == (6, 6, {})  # type: ignore[attr-defined]
    only, stats = frames(mf4, channels=["can1"])
    assert [f.arbitration_id for f in only] == [0x7FF, 0x456]
    assert dict(stats.skipped) == {"other_channel": 4}  # type: ignore[attr-defined]


@pytest.mark.parametrize("car", sorted(CARS))
def test_a_real_log_as_mf4_replays_to_the_same_events(car: str, tmp_path: Path) -> None:
    folder, dbc, log = CARS[car]
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    mf4 = tmp_path / f"{car}.mf4"
    n = to_mf4(log_path, mf4)
    a, _ = frames(log_path)
    b, _ = frames(mf4)
    assert len(a) == n
    same_frames(b, a)
    cfg = load_config(REPO / "config" / f"{car}.yaml", overrides={"dbc": str(REAL / folder / dbc)})
    out = []
    for path in (log_path, mf4):
        eng, _ = build_engine(cfg)
        out.append(replay_log(path, Codec.from_config(cfg), eng, channel=cfg.bus.channel))
    ref, res = out
    assert len(res.events) == len(ref.events) > 0 or car == "wrx"
    for x, y in zip(res.events, ref.events, strict=True):
        assert (x["wheel"], x["state"], x["old"]) == (y["wheel"], y["state"], y["old"])
        assert x["t"] == pytest.approx(y["t"], abs=1e-6)
        # (the float times differ by up to 0.12 us, and with them each dt)
        assert x["theta_hat"] == pytest.approx(y["theta_hat"], abs=1e-5)
        assert x["residual"] == pytest.approx(y["residual"], abs=1e-5)
    skip = {"log", "wall_s", "speed_x_realtime"}
    ra = {k: v for k, v in res.summary.items() if k not in skip}
    rb = {k: v for k, v in ref.summary.items() if k not in skip}
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k] == pytest.approx(rb[k], abs=1e-5) if isinstance(ra[k], float) \
            else ra[k] == rb[k], k


def test_what_is_not_a_readable_mf4_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="no such file"):
        open_log(tmp_path / "missing.mf4")
    junk = tmp_path / "junk.mf4"
    junk.write_bytes(b"not an MDF file at all" * 10)
    with pytest.raises(LogFormatError, match="not an MDF4 file"):
        open_log(junk)
    log = tmp_path / "one.log"
    write_log(log, [LogFrame(1.0, "can0", 0x10, b"\x01", False, False, False, False, 0, 0, 0)])
    mf4 = tmp_path / "one.mf4"
    to_mf4(log, mf4)
    cut = tmp_path / "cut.mf4"
    cut.write_bytes(mf4.read_bytes()[:200])
    with pytest.raises(LogFormatError, match=r"cut\.mf4"):
        with open_log(cut) as stream:
            list(stream)
    gz = tmp_path / "one.mf4.gz"
    gz.write_bytes(gzip.compress(mf4.read_bytes()))
    with pytest.raises(LogFormatError, match="decompress it first"):
        open_log(gz)


def test_without_asammdf_the_error_names_the_extra(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """The box installs no mf4 extra: reading a .mf4 says what to install (python-can's
    reader cannot work without asammdf; simulated by hiding the module)."""
    monkeypatch.setitem(sys.modules, "asammdf", None)
    (tmp_path / "x.mf4").write_bytes(b"")
    with pytest.raises(LogFormatError, match=r"pip install 'tfdaemon\[mf4\]'"):
        open_log(tmp_path / "x.mf4")


CANEDGE = REPO / "tests" / "files" / "mf4" / "canedge-00000001-60B621D9.MF4"


def test_a_canedge_log_reads_as_asammdf_sees_it() -> None:
    """A CANedge logger's own MDF 4.11 file (tests/files/mf4/README.md: source and
    licence), neither python-can's nor ours: every CAN_DataFrame record a frame, with
    the ID, bytes and port asammdf reads from the raw channels (an independent read),
    the time the header's start plus the record's stamp, CANedge's ports 1 and 2 as
    can1 and can2; the file's LIN group is no CAN and is not read."""
    import asammdf
    import numpy as np

    got, stats = frames(CANEDGE)
    mdf = asammdf.MDF(str(CANEDGE))
    try:
        ids = mdf.get("CAN_DataFrame.ID")
        raw = mdf.get("CAN_DataFrame.DataBytes").samples
        length = mdf.get("CAN_DataFrame.DataLength").samples
        port = mdf.get("CAN_DataFrame.BusChannel").samples
        ide = mdf.get("CAN_DataFrame.IDE").samples
        t0 = mdf.header.start_time.timestamp()
    finally:
        mdf.close()
    n = len(ids.samples)
    assert n == 1815 and len(got) == n
    assert (stats.lines, dict(stats.skipped)) == (n, {})  # type: ignore[attr-defined]
    order = np.argsort(ids.timestamps, kind="stable")  # (one group: in time order already)
    for f, k in zip(got, order, strict=True):
        assert f.t_s == pytest.approx(t0 + float(ids.timestamps[k]), abs=1e-6)
        assert f.arbitration_id == int(ids.samples[k]) & 0x1FFFFFFF
        assert f.data == bytes(raw[k][: int(length[k])])
        assert f.channel == f"can{int(port[k])}" and f.is_extended == bool(ide[k])
    assert {f.channel for f in got} == {"can1", "can2"}
    assert 1622547829.0 < got[0].t_s < got[-1].t_s < 1622548017.0  # 1 June 2021, UTC
