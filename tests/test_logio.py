"""Streaming CAN log I/O (tfdaemon.logio): every line a frame or a counted skip.

Real logs are read from ../shared/realdata beside the repository; those tests
skip, saying so, where it is absent.
"""

from __future__ import annotations

import collections
import gzip
import itertools
import math
import os
import re
import shutil
import struct
import subprocess
import tracemalloc
from pathlib import Path

import can
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tfdaemon.errors import LogFormatError
from tfdaemon.logio import (
    ALL_REASONS,
    BAD_DATA,
    BAD_ID,
    BAD_LENGTH,
    BAD_SYNTAX,
    BAD_TIMESTAMP,
    BLANK,
    COMMENT,
    DROPCOUNT,
    MALFORMED_REASONS,
    NON_FRAME,
    OTHER_CHANNEL,
    TRUNCATED,
    UNSUPPORTED,
    LogFrame,
    LogStats,
    OnSkip,
    Skip,
    check_frame,
    format_candump_line,
    iter_candump,
    open_log,
    parse_candump_line,
    write_log,
)
from tfdaemon.logio.pycan import BLF_META_OFFSET

REPO = Path(__file__).resolve().parents[1]
REALDATA = REPO.parent / "shared" / "realdata"
RAV4_LOG = REALDATA / "toyota-rav4" / "rav4-highway-seg40.candump.log"
WRX_LOG = REALDATA / "subaru-wrx" / "wrx-allgears.candump.log"
RAV4_CHANNELS = {"can0": 53800, "can1": 45000, "can128": 12434, "can129": 24234}


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"real data {path} is absent (it lives beside the repo in ../shared/realdata)")
    return path


def F(t: float, ch: str, cid: int, data: bytes = b"", **kw: object) -> LogFrame:
    fields: dict[str, object] = dict(
        is_extended=False, is_fd=False, is_remote=False, is_error=False, line=0
    )
    fields.update(kw)
    return LogFrame(t, ch, cid, data, **fields)  # type: ignore[arg-type]


def same(a: LogFrame, b: LogFrame, tol_s: float = 1e-6) -> bool:
    """Equal in everything but the source line; timestamps within ``tol_s``."""
    return (
        a._replace(t_s=0.0, line=0) == b._replace(t_s=0.0, line=0) and abs(a.t_s - b.t_s) <= tol_s
    )


def collector() -> tuple[list[tuple[int, str]], OnSkip]:
    """A list of ``(line, reason)`` and the ``on_skip`` callback that fills it."""
    seen: list[tuple[int, str]] = []

    def on_skip(line: int, reason: str) -> None:
        seen.append((line, reason))

    return seen, on_skip


def read(path: Path, **kw: object) -> tuple[list[LogFrame], LogStats]:
    stream = open_log(path, **kw)  # type: ignore[arg-type]
    frames = list(stream)
    return frames, stream.stats


# -- the candump parser, line by line --------------------------------------------------

EVERY_KIND = (
    "(1436509052.249713) can0 123#DEADBEEF\n"  # 1 classic 11-bit
    "(1436509052.249714) can1 12345678#0102\n"  # 2 extended
    "(1436509052.249715) can0 7FF#R\n"  # 3 remote, DLC 0
    "(1436509052.249716) can0 001#R8\n"  # 4 remote, DLC 8
    "(1436509052.249717) can0 1FFFFFFF##3" + "AA" * 12 + "\n"  # 5 FD, BRS|ESI, 12 bytes
    "(1436509052.249718) can0 123##1\n"  # 6 FD, BRS, empty
    "(1436509052.249719) can0 20000080#0000000000000000\n"  # 7 error frame (controller)
    "DROPCOUNT: dropped 7 CAN frames on 'can0' socket (total drops 7)\n"  # 8
    "# a comment\n"  # 9
    "\n"  # 10
    "   \t\n"  # 11
    "garbage that is no frame\n"  # 12
    "(1436509052.249720) can0 123#ABC\n"  # 13 odd hex digits
    "(1436509052.249721) can0 800#00\n"  # 14 11-bit ID too large
    "(1436509052.249722) can0 123#112233445566778899\n"  # 15 9 bytes classic
    "(1436509052.249723) can0 123##0" + "00" * 9 + "\n"  # 16 9 is no FD length
    "(14365x9052.2) can0 123#00\n"  # 17 bad timestamp
    "(nan) can0 123#00\n"  # 18 non-finite timestamp
    "(1436509052.249724) can0 12#00\n"  # 19 2-digit ID
    "(1436509052.249725) can0 123#R9\n"  # 20 remote DLC 9
    "(1436509052.249726) can0 123###00\n"  # 21 CAN XL
    "(1436509052.249727) can0 123#11 R\n"  # 22 candump -x direction
    "(1436509052.249728) can0 123#1122334455667788_C\n"  # 23 raw DLC 12
    "(1436509052.249729) can0 0000007F#\n"  # 24 extended, small ID, no data
    "(1436509052.249730) can0 123#11223"  # 25 truncated: no newline, cut mid-hex
)


def test_every_line_kind_is_a_frame_or_a_counted_skip(tmp_path: Path) -> None:
    p = tmp_path / "every-kind.log"
    p.write_text(EVERY_KIND)
    skips: list[tuple[int, str]] = []
    frames, stats = read(p, on_skip=lambda n, r: skips.append((n, r)))
    by_line = {f.line: f for f in frames}
    assert sorted(by_line) == [1, 2, 3, 4, 5, 6, 7, 22, 23, 24]
    assert by_line[1] == F(1436509052.249713, "can0", 0x123, bytes.fromhex("DEADBEEF"), line=1)
    assert by_line[2] == F(1436509052.249714, "can1", 0x12345678, b"\x01\x02", is_extended=True,
                           line=2)  # fmt: skip
    assert by_line[3] == F(1436509052.249715, "can0", 0x7FF, is_remote=True, line=3)
    assert by_line[4].is_remote and by_line[4].remote_dlc == 8 and by_line[4].data == b""
    f5 = by_line[5]
    assert (f5.is_fd, f5.is_extended, f5.arbitration_id, f5.fd_flags) == (True, True, 0x1FFFFFFF, 3)
    assert f5.data == b"\xaa" * 12
    assert by_line[6].is_fd and by_line[6].fd_flags == 1 and by_line[6].data == b""
    f7 = by_line[7]
    assert f7.is_error and not f7.is_extended and f7.arbitration_id == 0x80 and f7.data == bytes(8)
    assert by_line[22].data == b"\x11"
    assert by_line[23].data == bytes.fromhex("1122334455667788")
    assert by_line[24].is_extended and by_line[24].arbitration_id == 0x7F
    assert skips == [
        (8, DROPCOUNT), (9, COMMENT), (10, BLANK), (11, BLANK), (12, BAD_SYNTAX),
        (13, BAD_DATA), (14, BAD_ID), (15, BAD_LENGTH), (16, BAD_LENGTH), (17, BAD_TIMESTAMP),
        (18, BAD_TIMESTAMP), (19, BAD_ID), (20, BAD_LENGTH), (21, UNSUPPORTED), (25, TRUNCATED),
    ]  # fmt: skip
    assert stats.lines == 25 and stats.frames == 10 and stats.total_skipped == 15
    assert stats.dropped_frames == 7
    assert stats.malformed == 10
    assert stats.first_skip[BAD_DATA].startswith(f"{p}:13: ")


def test_strict_raises_on_the_first_malformed_line_with_its_number(tmp_path: Path) -> None:
    p = tmp_path / "every-kind.log"
    p.write_text(EVERY_KIND)
    with pytest.raises(LogFormatError, match=rf"^{p}:12: expected '\(timestamp\) interface"):
        list(open_log(p, strict=True))
    # comments, blank lines, DROPCOUNT are not errors even when strict
    q = tmp_path / "clean.log"
    q.write_text("".join(EVERY_KIND.splitlines(keepends=True)[:11]))
    frames, stats = read(q, strict=True)
    assert len(frames) == 7 and stats.skipped == {DROPCOUNT: 1, COMMENT: 1, BLANK: 2}


def test_truncated_last_line_is_a_counted_skip_even_when_it_parses(tmp_path: Path) -> None:
    p = tmp_path / "cut.log"
    p.write_text("(1.000000) can0 123#1122\n(1.000001) can0 123#11")
    frames, stats = read(p)
    assert [f.line for f in frames] == [1]
    assert stats.skipped == {TRUNCATED: 1}
    with pytest.raises(LogFormatError, match=r"cut.log:2: last line has no newline"):
        list(open_log(p, strict=True))


def test_lines_without_terminators_are_not_all_truncated() -> None:
    stats = LogStats()
    lines = ["(1.0) can0 123#11", "(2.0) can0 124#22", "(3.0) can0 125#33"]
    frames = list(iter_candump(lines, stats=stats))
    assert [f.arbitration_id for f in frames] == [0x123, 0x124]
    assert stats.skipped == {TRUNCATED: 1}  # only the last one might be cut


def test_channel_filter_counts_other_channels(tmp_path: Path) -> None:
    p = tmp_path / "two.log"
    p.write_text("(1.0) can0 123#11\n(1.1) can1 123#22\n(1.2) can0 124##0\n(1.3) vcan0 123#R\n")
    frames, stats = read(p, channels={"can0"})
    assert [f.line for f in frames] == [1, 3]
    assert stats.skipped == {OTHER_CHANNEL: 2}


def test_fast_path_agrees_with_the_slow_parser_on_every_line() -> None:
    for line in EVERY_KIND.splitlines(keepends=True)[:-1]:
        fast = list(iter_candump([line], stats=LogStats()))
        slow = parse_candump_line(line, 1)
        assert fast == ([slow] if isinstance(slow, LogFrame) else []), line


def test_python_can_logreader_is_what_we_replace(tmp_path: Path) -> None:
    """DESIGN.md: python-can 4.6.1's reader crashes on DROPCOUNT/comments, misreads errors."""
    p = tmp_path / "x.log"
    p.write_text("(1.0) can0 20000080#0000000000000000\n")
    (ours,) = open_log(p)
    (theirs,) = can.LogReader(p)
    assert ours.is_error and ours.arbitration_id == 0x80
    assert (theirs.is_error_frame, theirs.arbitration_id) != (True, 0x80)
    p.write_text("DROPCOUNT: dropped 1 CAN frame on 'can0' socket (total drops 1)\n")
    with pytest.raises(Exception):  # noqa: B017 - whatever it raises, it raises
        list(can.LogReader(p))
    assert list(open_log(p)) == []


# -- properties ----------------------------------------------------------------------------

candumpish = st.lists(
    st.sampled_from([*"()#.0123456789ABCDEFabcdefRx_ -\tn\r\n", "can0", "(1.5)", "123#"]),
    max_size=40,
).map("".join)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=80), candumpish, candumpish.map(lambda s: "(1.5) can0 " + s)))
@example("(1.0) can0 123#11\n")
@example("(1e400) can0 123#11\n")
@example("(１.0) can0 １２３#11\n")
def test_any_line_is_a_valid_frame_or_a_counted_skip(line: str) -> None:
    for text in (line, line + "\n"):
        stats = LogStats()
        seen, on_skip = collector()
        frames = list(iter_candump([text], stats=stats, on_skip=on_skip))
        assert len(frames) + len(seen) == stats.lines == 1
        assert stats.frames == len(frames)
        for n, reason in seen:
            assert n == 1 and reason in ALL_REASONS
        for f in frames:
            check_frame(f)  # a yielded frame is always a writable, valid frame
            assert f.line == 1 and f.channel and math.isfinite(f.t_s)
            # ... and it survives writing and reading back
            (back,) = iter_candump([format_candump_line(f)])
            assert same(back, f)
        slow = parse_candump_line(text, 1)
        if text.endswith("\n"):
            assert frames == ([slow] if isinstance(slow, LogFrame) else [])


def frames_strategy() -> st.SearchStrategy[LogFrame]:
    t = st.one_of(
        st.integers(0, 10**6 * 10**5).map(lambda us: us / 1e6),  # since boot
        st.integers(1_500_000_000 * 10**6, 1_900_000_000 * 10**6).map(lambda us: us / 1e6),
    )
    ch = st.sampled_from(["can0", "can1", "can128"])
    classic = st.builds(
        lambda t, c, ext, cid, d: F(t, c, cid & (0x1FFFFFFF if ext else 0x7FF), d,
                                    is_extended=ext),
        t, ch, st.booleans(), st.integers(0, 0x1FFFFFFF), st.binary(max_size=8),
    )  # fmt: skip
    remote = st.builds(
        lambda t, c, cid, n: F(t, c, cid, is_remote=True, remote_dlc=n),
        t, ch, st.integers(0, 0x7FF), st.integers(0, 8),
    )  # fmt: skip
    fd = st.builds(
        lambda t, c, cid, n, fl: F(t, c, cid, bytes(range(n)), is_fd=True, fd_flags=fl),
        t, ch, st.integers(0, 0x7FF), st.sampled_from([0, 1, 8, 12, 20, 48, 64]), st.integers(0, 3),
    )  # fmt: skip
    err = st.builds(
        lambda t, c, cls, d: F(t, c, cls, d, is_error=True),
        t, ch, st.integers(0, 0x1FFFFFFF), st.binary(min_size=8, max_size=8),
    )  # fmt: skip
    return st.one_of(classic, remote, fd, err)


@settings(max_examples=300, deadline=None)
@given(frames_strategy())
def test_format_then_parse_is_identity(frame: LogFrame) -> None:
    line = format_candump_line(frame)
    back = parse_candump_line(line, 7)
    assert isinstance(back, LogFrame)
    assert same(back, frame, tol_s=0.5e-6 + 1e-9)
    assert format_candump_line(back) == line


# -- real logs -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rav4() -> tuple[list[LogFrame], LogStats]:
    return read(need(RAV4_LOG))


def test_rav4_parses_with_zero_skips(rav4: tuple[list[LogFrame], LogStats]) -> None:
    frames, stats = rav4
    assert len(frames) == stats.frames == stats.lines == 135_468
    assert stats.total_skipped == 0 and stats.skipped == {}
    assert collections.Counter(f.channel for f in frames) == RAV4_CHANNELS
    assert frames[0] == F(46408.584930, "can0", 0x260, bytes.fromhex("08FFFB0000001884"), line=1)
    assert sum(f.arbitration_id == 0xAA for f in frames) == 4974  # = ground-truth rows
    assert all(b.t_s >= a.t_s for a, b in itertools.pairwise(frames))


def test_rav4_agrees_with_python_can(rav4: tuple[list[LogFrame], LogStats]) -> None:
    """python-can reads this clean file correctly: the same frames, field by field."""
    frames, _ = rav4
    for ours, msg in zip(frames[:20000], can.LogReader(RAV4_LOG), strict=False):
        assert (ours.t_s, ours.channel, ours.arbitration_id, ours.data, ours.is_extended) == (
            msg.timestamp, msg.channel, msg.arbitration_id, bytes(msg.data), msg.is_extended_id
        )  # fmt: skip


def test_rav4_channel_filter(rav4: tuple[list[LogFrame], LogStats]) -> None:
    frames, stats = read(need(RAV4_LOG), channels={"can0"})
    assert len(frames) == RAV4_CHANNELS["can0"]
    assert stats.skipped == {OTHER_CHANNEL: 135_468 - RAV4_CHANNELS["can0"]}
    assert frames == [f for f in rav4[0] if f.channel == "can0"]


def test_wrx_parses_and_rewrites_byte_identically(tmp_path: Path) -> None:
    frames, stats = read(need(WRX_LOG))
    assert len(frames) == 18_396 and stats.total_skipped == 0
    out = tmp_path / "wrx.log"
    assert write_log(out, frames) == 18_396
    assert out.read_bytes() == WRX_LOG.read_bytes()  # candump's own %010u.%06u layout


def test_streaming_is_constant_memory() -> None:
    """No whole-file loading: peak traced memory stays far below the file's 5.5 MB."""
    path = need(RAV4_LOG)
    peaks = []
    for count in (2_000, 16_000):  # 8x the frames, the same peak (tracemalloc is slow)
        tracemalloc.start()
        try:
            with open_log(path) as stream:
                n = sum(1 for _ in itertools.islice(stream, count))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert n == count
        peaks.append(peak)
    assert max(peaks) < 256 * 1024, peaks
    assert peaks[1] < peaks[0] * 1.5 + 16 * 1024, peaks


# -- round trips across formats --------------------------------------------------------------

SAMPLE = [
    F(46408.584930, "can0", 0x260, bytes.fromhex("08FFFB0000001884")),
    F(46408.584943, "can0", 0x2C1, bytes.fromhex("0014DF14BBCA3A91")),
    F(46408.584948, "can128", 0x2E4, bytes.fromhex("BE000000A9")),
    F(46408.585001, "can1", 0x18DAF110, b"\x02\x10\x03", is_extended=True),
    F(46408.585002, "can1", 0x7DF, is_remote=True, remote_dlc=8),
    F(46408.585003, "can1", 0x12345, is_extended=True, is_remote=True),
    F(46408.585004, "can2", 0x123, bytes(range(12)), is_fd=True, fd_flags=1),
    F(46408.585005, "can2", 0x1ABCDEF0, bytes(range(64)), is_extended=True, is_fd=True,
      fd_flags=3),
    F(46408.585006, "can2", 0x124, b"", is_fd=True),
    F(46408.585007, "can0", 0x80, bytes.fromhex("0000000000000000"), is_error=True),
    F(46408.585008, "can0", 0x04, bytes.fromhex("0000080000000000"), is_error=True),
    F(46408.585009, "can0", 0x000, b""),
    F(46468.584999, "can129", 0x7FF, b"\xff" * 8),
]  # fmt: skip
FORMATS = ["log", "log.gz", "asc", "asc.gz", "blf", "blf.gz"]


@pytest.mark.parametrize("ext", FORMATS)
@pytest.mark.parametrize("epoch", [0.0, 1_757_618_000.0], ids=["since-boot", "unix-time"])
def test_round_trip_identical_in_every_format(tmp_path: Path, ext: str, epoch: float) -> None:
    frames = [f._replace(t_s=f.t_s + epoch) for f in SAMPLE]
    p = tmp_path / f"sample.{ext}"
    assert write_log(p, frames) == len(frames)
    back, stats = read(p, strict=True)
    assert len(back) == len(frames) == stats.frames
    for a, b in zip(frames, back, strict=True):
        assert same(a, b), (ext, a, b)
    assert stats.malformed == 0


@pytest.mark.parametrize("ext", ["asc", "blf", "log.gz"])
def test_rav4_round_trip(tmp_path: Path, rav4: tuple[list[LogFrame], LogStats], ext: str) -> None:
    frames = rav4[0][:20000]
    p = tmp_path / f"rav4.{ext}"
    write_log(p, frames)
    back, _ = read(p)
    assert len(back) == len(frames)
    worst = max(abs(a.t_s - b.t_s) for a, b in zip(frames, back, strict=True))
    assert worst < 1e-6
    assert all(same(a, b) for a, b in zip(frames, back, strict=True))


def test_gzip_output_is_reproducible(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = tmp_path / "a" / "s.log.gz", tmp_path / "b" / "s.log.gz"
    write_log(a, SAMPLE)
    write_log(b, SAMPLE)
    assert a.read_bytes() == b.read_bytes()
    assert gzip.decompress(a.read_bytes()).decode() == "".join(map(format_candump_line, SAMPLE))


def test_python_can_reads_our_asc_and_blf(tmp_path: Path) -> None:
    frames = [f for f in SAMPLE if not f.is_error]
    write_log(tmp_path / "s.asc", frames)
    write_log(tmp_path / "s.blf", frames)
    asc = list(can.ASCReader(tmp_path / "s.asc"))
    blf = list(can.BLFReader(tmp_path / "s.blf"))
    assert (
        [m.arbitration_id for m in asc]
        == [m.arbitration_id for m in blf]
        == [f.arbitration_id for f in frames]
    )
    assert [m.channel for m in blf] == [int(f.channel[3:]) for f in frames]


def test_asc_timestamps_without_our_annotation_are_relative(tmp_path: Path) -> None:
    """A foreign ASC (no ``// tfdaemon-logio t0=``): t_s counts from the measurement start."""
    p = tmp_path / "s.asc"
    write_log(p, SAMPLE)
    text = p.read_text()
    assert "// tfdaemon-logio t0=46408.58493\n" in text
    q = tmp_path / "foreign.asc"
    q.write_text("".join(ln for ln in text.splitlines(True) if "tfdaemon-logio t0" not in ln))
    back, _ = read(q)
    t0 = SAMPLE[0].t_s
    assert all(abs(b.t_s - (a.t_s - t0)) < 1e-6 for a, b in zip(SAMPLE, back, strict=True))


def test_blf_without_our_header_note_has_python_can_times(tmp_path: Path) -> None:
    p = tmp_path / "s.blf"
    write_log(p, SAMPLE)
    raw = bytearray(p.read_bytes())
    raw[BLF_META_OFFSET : BLF_META_OFFSET + 16] = bytes(16)
    p.write_bytes(bytes(raw))
    back, _ = read(p)
    # before 1990 python-can has no header start: times count from the ms-truncated first
    start = math.floor(SAMPLE[0].t_s * 1000) / 1000
    assert all(abs(b.t_s - (a.t_s - start)) < 1e-6 for a, b in zip(SAMPLE, back, strict=True))


@pytest.mark.skipif(shutil.which("asc2log") is None, reason="can-utils' asc2log not installed")
def test_can_utils_asc2log_reads_our_asc_to_the_same_frames(tmp_path: Path) -> None:
    frames = [f for f in SAMPLE if not f.is_error and not f.is_fd]
    write_log(tmp_path / "s.asc", frames)
    subprocess.run(
        ["asc2log", "-I", str(tmp_path / "s.asc"), "-O", str(tmp_path / "s.log")],
        check=True, capture_output=True,
    )  # fmt: skip
    back, _ = read(tmp_path / "s.log", strict=True)
    off = back[0].t_s - frames[0].t_s  # asc2log dates it from the ASC header (ms precision)
    assert all(same(a._replace(t_s=a.t_s + off), b) for a, b in zip(frames, back, strict=True))


def test_writers_reject_what_a_format_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="vcan0"):
        write_log(tmp_path / "x.blf", [F(1.0, "vcan0", 1)])
    with pytest.raises(ValueError, match="before the first frame"):
        write_log(tmp_path / "x.asc", [F(2.0, "can0", 1), F(1.0, "can0", 2)])
    with pytest.raises(ValueError, match="exceeds 0x7FF"):
        write_log(tmp_path / "x.log", [F(1.0, "can0", 0x800)])
    with pytest.raises(LogFormatError, match="cannot write"):
        write_log(tmp_path / "x.trc", [])
    assert sorted(os.listdir(tmp_path)) == []  # no partial files left behind


# -- the other python-can formats ------------------------------------------------------------


def _write_with(writer_cls: type, path: Path, frames: list[LogFrame]) -> None:
    w = writer_cls(path)
    for f in frames:
        w.on_message_received(
            can.Message(timestamp=f.t_s, arbitration_id=f.arbitration_id,
                        is_extended_id=f.is_extended, data=f.data, channel=int(f.channel[3:]))
        )  # fmt: skip
    w.stop()


PLAIN = [
    f._replace(t_s=f.t_s + 1_757_618_000.0)
    for f in SAMPLE
    if not (f.is_error or f.is_remote or f.is_fd)
]


def test_trc_and_csv_read_through_python_can(tmp_path: Path) -> None:
    _write_with(can.TRCWriter, tmp_path / "s.trc", PLAIN)
    _write_with(can.CSVWriter, tmp_path / "s.csv", PLAIN)
    trc, trc_stats = read(tmp_path / "s.trc", strict=True)
    csv, csv_stats = read(tmp_path / "s.csv", strict=True)
    assert len(trc) == len(csv) == len(PLAIN)
    for a, t, c in zip(PLAIN, trc, csv, strict=True):
        assert same(a, t, tol_s=2e-6)  # TRC: offsets in 0.1 us, start in days (float)
        assert same(a._replace(channel="can0"), c)  # CSV has no channel column
    assert trc_stats.malformed == csv_stats.malformed == 0


# -- corrupt and truncated files -----------------------------------------------------------


def test_corrupt_asc_line_is_skipped_with_its_number_and_reading_goes_on(tmp_path: Path) -> None:
    p = tmp_path / "s.asc"
    write_log(p, SAMPLE[:4])
    lines = p.read_text().splitlines(True)
    n = next(i for i, ln in enumerate(lines) if " 2C1 " in ln)
    lines[n] = lines[n].replace(" 2C1 ", " 2G1 ")  # python-can raises on this ID
    lines.insert(n + 1, "   0.000030 1  123  Rx  d 8 01 02\n")  # DLC 8 but 2 bytes
    p.write_text("".join(lines))
    skips: list[tuple[int, str]] = []
    back, stats = read(p, on_skip=lambda ln, r: skips.append((ln, r)))
    assert [f.arbitration_id for f in back] == [0x260, 0x2E4, 0x18DAF110]
    assert (n + 1, BAD_SYNTAX) in skips and (n + 2, BAD_LENGTH) in skips
    assert stats.malformed == 2
    with pytest.raises(LogFormatError, match=rf"s.asc:{n + 1}: .*2G1"):
        list(open_log(p, strict=True))


def test_corrupt_csv_and_trc_lines(tmp_path: Path) -> None:
    _write_with(can.CSVWriter, tmp_path / "s.csv", PLAIN)
    lines = (tmp_path / "s.csv").read_text().splitlines(True)
    lines.insert(3, "not,a,frame\n")
    lines.insert(4, "\n")
    (tmp_path / "s.csv").write_text("".join(lines))
    back, stats = read(tmp_path / "s.csv")
    assert len(back) == len(PLAIN)
    assert stats.skipped == {NON_FRAME: 1, BAD_SYNTAX: 1, BLANK: 1}
    assert stats.first_skip[BAD_SYNTAX].startswith(f"{tmp_path / 's.csv'}:4: ")

    _write_with(can.TRCWriter, tmp_path / "s.trc", PLAIN)
    lines = (tmp_path / "s.trc").read_text().splitlines(True)
    k = next(i for i, ln in enumerate(lines) if not ln.startswith(";"))
    lines[k] = lines[k][:-12] + "\n"  # drop the last data bytes: fewer than the DLC
    (tmp_path / "s.trc").write_text("".join(lines))
    back, stats = read(tmp_path / "s.trc")
    assert len(back) == len(PLAIN) - 1 and stats.malformed == 1


def test_truncated_gzip_is_a_counted_skip_not_a_crash(tmp_path: Path) -> None:
    frames = [F(1.0 + i * 1e-3, "can0", i % 0x7FF, bytes(8)) for i in range(20000)]
    for ext in ("log.gz", "asc.gz", "blf.gz"):
        p = tmp_path / f"big.{ext}"
        write_log(p, frames)
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2])
        back, stats = read(p)
        assert 0 < len(back) < len(frames), ext
        assert stats.skipped.get(TRUNCATED) == 1, (ext, stats)
        with pytest.raises(LogFormatError, match=re.escape(str(p))):
            list(open_log(p, strict=True))


def test_truncated_and_corrupt_blf(tmp_path: Path) -> None:
    frames = [F(1.0 + i * 1e-3, "can0", i % 0x7FF, bytes(8)) for i in range(20000)]
    p = tmp_path / "big.blf"
    write_log(p, frames)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) * 2 // 3])
    back, stats = read(p)
    assert 0 < len(back) < len(frames) and stats.skipped == {TRUNCATED: 1}
    with pytest.raises(LogFormatError, match=r"big.blf:\d+: "):
        list(open_log(p, strict=True))
    # a damaged container: python-can cannot resume inside it -> error naming record and byte
    bad = bytearray(data)
    bad[400:440] = b"\xff" * 40
    p.write_bytes(bytes(bad))
    with pytest.raises(LogFormatError, match=r"big.blf: record \d+ near byte \d+: "):
        list(open_log(p))
    p.write_bytes(b"not a blf at all" * 20)
    with pytest.raises(LogFormatError, match="not a BLF file"):
        open_log(p)


def test_unopenable_and_unknown_files(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="cannot open"):
        open_log(tmp_path / "absent.log")
    with pytest.raises(LogFormatError, match="cannot tell the log format"):
        open_log(tmp_path / "x.mdf")
    p = tmp_path / "garbage.log.gz"
    p.write_bytes(b"\x1f\x8b\x08\x00" + os.urandom(200))
    with pytest.raises(LogFormatError, match=r"garbage\.log\.gz"):
        list(open_log(p))


def test_random_bytes_never_escape_as_anything_but_log_format_error(tmp_path: Path) -> None:
    rng = __import__("random").Random(1234)
    for ext in ("log", "asc", "trc", "csv", "blf"):
        for i in range(15):
            p = tmp_path / f"r{i}.{ext}"
            p.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 600))))
            try:
                stream = open_log(p)
                n = sum(1 for _ in stream)
                assert stream.stats.lines >= n
            except LogFormatError as exc:
                assert str(p) in str(exc)


def test_stream_closes_its_file(tmp_path: Path) -> None:
    p = tmp_path / "s.log"
    write_log(p, SAMPLE)
    with open_log(p) as stream:
        next(stream)
    assert stream._file.closed
    stream = open_log(p)
    list(stream)
    assert stream._file.closed and stream.stats.frames == len(SAMPLE)


def test_skip_reasons_are_partitioned() -> None:
    assert not (MALFORMED_REASONS & {BLANK, COMMENT, DROPCOUNT, OTHER_CHANNEL, NON_FRAME})
    assert isinstance(parse_candump_line("x"), Skip)


def test_blf_header_note_is_in_reserved_bytes(tmp_path: Path) -> None:
    p = tmp_path / "s.blf"
    write_log(p, SAMPLE)
    head = p.read_bytes()[:144]
    assert head[:4] == b"LOGG"
    assert head[72:BLF_META_OFFSET] == bytes(BLF_META_OFFSET - 72)  # restore points etc. stay 0
    magic, start = struct.unpack_from("<8sd", head, BLF_META_OFFSET)
    assert magic == b"tfdlogio" and start == math.floor(SAMPLE[0].t_s * 1000) / 1000


@pytest.mark.parametrize("ext", ["log", "asc", "trc", "csv"])
def test_a_file_cut_mid_line_ends_with_one_truncated_skip(tmp_path: Path, ext: str) -> None:
    p = tmp_path / f"s.{ext}"
    if ext in ("trc", "csv"):
        _write_with(can.TRCWriter if ext == "trc" else can.CSVWriter, p, PLAIN)
    else:
        write_log(p, PLAIN)
    lines = p.read_bytes().splitlines(keepends=True)
    if ext == "asc":
        lines = lines[:-1]  # "End TriggerBlock"
    p.write_bytes(b"".join(lines)[: -len(lines[-1]) // 2])
    back, stats = read(p)
    assert len(back) == len(PLAIN) - 1
    assert stats.skipped[TRUNCATED] == 1 and stats.malformed == 1
    with pytest.raises(LogFormatError, match=rf"s\.{ext}:{len(lines)}: "):
        list(open_log(p, strict=True))


@pytest.mark.parametrize("ext", ["log", "asc"])
def test_a_corrupt_file_without_newlines_is_read_in_bounded_pieces(
    tmp_path: Path, ext: str
) -> None:
    p = tmp_path / f"s.{ext}"
    write_log(p, PLAIN[:2])
    lines = p.read_text().splitlines(keepends=True)
    last = len(lines) - (2 if ext == "asc" else 1)  # the last frame's line
    lines.insert(last, "x" * 300_000 + "\n")  # one huge line, then the last frame
    p.write_text("".join(lines))
    back, stats = read(p)
    assert len(back) == 2
    huge = last + 1
    assert stats.first_skip[BAD_SYNTAX] == f"{p}:{huge}: line longer than 65536 characters"
    assert back[-1].line == huge + 1  # line numbers stay right after it


def test_gzip_cut_inside_the_only_line_counts_it_once(tmp_path: Path) -> None:
    """Found by tests/fuzz/fuzz_logio.py: the stream ended while the parser peeked past a
    line without a newline, and the line went uncounted (stats.frames was 1, not 0)."""
    p = tmp_path / "cut.log.gz"
    p.write_bytes(gzip.compress(b"(1.0) can0 123#11223344" + b"5" * 40, mtime=0)[:50])
    frames, stats = read(p)
    assert frames == [] and stats.lines == 1 and stats.frames == 0
    assert stats.skipped == {TRUNCATED: 1}


def test_a_reader_wide_python_can_failure_stops_loudly(tmp_path: Path) -> None:
    """A TRC 2.x header without $COLUMNS makes python-can fail on every line alike."""
    p = tmp_path / "s.trc"
    _write_with(can.TRCWriter, p, PLAIN[:1] * 300)
    p.write_text("".join(ln for ln in p.read_text().splitlines(True) if "$COLUMNS" not in ln))
    with pytest.raises(LogFormatError, match=r"s\.trc:\d+: .* lines in a row: .*no column"):
        list(open_log(p))


@pytest.mark.parametrize("epoch", [0.0, 1_757_618_000.0], ids=["since-boot", "unix-time"])
def test_the_three_formats_give_the_same_t_s(tmp_path: Path, epoch: float) -> None:
    """Sub-microsecond times: every writer keeps the microsecond, so all read back alike."""
    frames = [f._replace(t_s=f.t_s + epoch + i * 0.37e-6) for i, f in enumerate(SAMPLE)]
    back = {}
    for ext in ("log", "asc", "blf"):
        write_log(tmp_path / f"s.{ext}", frames)
        back[ext] = [f.t_s for f in read(tmp_path / f"s.{ext}", strict=True)[0]]
    step = math.ulp(frames[-1].t_s)
    for ext in ("asc", "blf"):
        worst = max(abs(a - b) for a, b in zip(back["log"], back[ext], strict=True))
        assert worst <= max(1e-9, step), (ext, worst)
    assert all(abs(b - f.t_s) <= 0.5e-6 + step for f, b in zip(frames, back["log"], strict=True))
