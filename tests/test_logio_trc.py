"""tfdaemon's own .trc reader (tfdaemon.logio.trc) against the python-can path it replaces.

Issue 20: .trc is read fast, and keeps what the python-can path gives. Every check here
reads the same text both ways -- :func:`iter_trc` (as ``open_log`` does for ``.trc``) and
``pycan.iter_text("trc", ...)``, which feeds python-can's ``TRCReader`` -- and asserts the
same frames, the same skips in the same order with the same line numbers, the same stats
(``first_skip`` texts included) and the same error, strict or not. The files: written by
``can.TRCWriter`` (2.1 and 1.0), hand-written lines of each version python-can reads
(1.0, 1.1, 1.3, 2.0, 2.1) with events, RTR, CAN FD, extended IDs, several buses and
corrupt lines, and random mixtures of those lines, damaged.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import can
import pytest
from can.io.trc import TRCFileVersion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tfdaemon._pure import interpreted_module
from tfdaemon.errors import LogFormatError
from tfdaemon.logio import LogFrame, LogStats, open_log
from tfdaemon.logio import trc as trc_module
from tfdaemon.logio.files import MAX_LINE
from tfdaemon.logio.pycan import iter_text

REPO = Path(__file__).resolve().parents[1]
RAV4_LOG = REPO.parent / "shared" / "realdata" / "toyota-rav4" / "rav4-highway-seg40.candump.log"

Outcome = tuple[list[tuple[Any, ...]], tuple[Any, ...], str | None]


@pytest.fixture(autouse=True)
def _quiet_python_can(caplog: pytest.LogCaptureFixture) -> None:
    """python-can logs a warning per line it cannot parse: both paths, not the test's."""
    caplog.set_level(logging.CRITICAL, logger="can.io.trc")


@functools.cache
def _interpreted() -> ModuleType:
    return interpreted_module("tfdaemon.logio.trc")


def _fast(mod: ModuleType) -> Callable[..., Iterator[LogFrame]]:
    return mod.iter_trc  # type: ignore[no-any-return]


def _reference(lines: Iterable[str], **kw: Any) -> Iterator[LogFrame]:
    return iter_text("trc", lines, **kw)


def outcome(
    reader: Callable[..., Iterator[LogFrame]], lines: object, source: str = "s.trc", **kw: Any
) -> Outcome:
    """Everything a reader shows: frames and skips interleaved, the stats, the error."""
    events: list[tuple[Any, ...]] = []
    stats = LogStats(path=source)
    error = None
    try:
        for f in reader(
            lines, source=source, stats=stats, on_skip=lambda n, r: events.append((n, r)), **kw
        ):
            events.append(tuple(f))
    except LogFormatError as exc:
        error = str(exc)
    snap = (stats.lines, stats.frames, dict(stats.skipped), stats.first_skip, stats.dropped_frames)
    return events, snap, error


def assert_same(text: str, **kw: Any) -> Outcome:
    """Read ``text`` (lines with their terminators) both ways, compiled and interpreted."""
    lines = text.splitlines(keepends=True)
    want = outcome(_reference, lines, **kw)
    for mod in (trc_module, _interpreted()):
        got = outcome(_fast(mod), lines, **kw)
        assert got[2] == want[2], (mod.__file__, got[2], want[2])
        assert got[1] == want[1], mod.__file__
        assert got[0] == want[0], mod.__file__
    return want


def frames_of(out: Outcome) -> list[LogFrame]:
    return [LogFrame(*e) for e in out[0] if len(e) > 2]


def _every_way(text: str) -> None:
    assert_same(text)
    assert_same(text, strict=True)
    assert_same(text, channels=["can1"])
    assert_same(text, max_line=40)


# -- hand-written lines of every version -----------------------------------------------------

V1_0 = """\
;##########################################################################
;   C:\\logs\\v10.trc
;
;    Start time: 24.02.2025 10:00:00.000
;
;   Message Number
;   |         Time Offset (ms)
;   |         |       ID (hex)
;   |         |       |     Data Length Code
;   |         |       |     |   Data Bytes (hex) ...
;   |         |       |     |   |
;---+--   ----+----  --+--  +  -+ -- -- -- -- -- -- --
     1)      1841  0001  8  00 01 02 03 04 05 06 07
     2)      1842  0008  4  11 22 33 44
     3)      1843  1FFFFFFF  2  AB cd
     4)      1844  0100  2  RTR
     5)      1845  FFFFFFFF  4  00 00 00 08  BUSHEAVY
     6)      1846  0002  0
     7)      1847  0G02  1  00
     8)      1848  0800  1  00
     9)      1849  0003  8  00 11
    10)      nan  0004  1  00
    11)      1850  0005  1  100
    12)      1851  0006  2  1 02
    13)      1852  0007  9  00 01 02 03 04 05 06 07 08
    14)      1853  0008  1  +1

    15)      1854  0009  3  01 02 03 04
    16)      1855  000A
; a comment
    17)      inf  000B  1  00
    18)      1856.5  7FF  8  FF FF FF FF FF FF FF FF
    19)      1857  000C  2  A B
    20)      1858  000D  3  1 1 02
"""

V1_1 = """\
;$FILEVERSION=1.1
;$STARTTIME=43474.5017581944
;
;   Start time: 09.01.2019 12:02:31.907.0
;   Generated by PCAN-View v4.2.1.533
;
;   Message Number
;   |         Time Offset (ms)
;   |         |        Type
;   |         |        |        ID (hex)
;   |         |        |        |     Data Length
;   |         |        |        |     |   Data Bytes (hex) ...
;   |         |        |        |     |   |
;---+--   ----+----  --+--  ----+---  +  -+ -- -- -- -- -- -- --
     1)         0.1  Rx         0100  8  00 01 02 03 04 05 06 07
     2)        10.2  Tx     00000200  3  AA BB CC
     3)        20.3  Rx         0300  4  RTR
     4)        30.4  Warng  FFFFFFFF  4  00 00 00 08  BUSHEAVY
     5)        40.5  Error      0004  5  00 11 22 33 44
     6)        50.6  Rx         0101  8  00 01 02
     7)        60.7  Rx         0102  9  00 01 02 03 04 05 06 07 08
     8)        70.8  Rx         0103  9  RTR
     9)        80.9  Rx     20000000  1  00
    10)        90.0  Rx         0104  1  0x1
    11)       100.1  Rx         0105  -1
    12)       110.2  Rx         7ff  2  10 20
    13)       120.3  Rx         0106  2  1 F
"""

V1_3 = """\
;$FILEVERSION=1.3
;$STARTTIME=43474.5017581944
;
;   Message Number
;   |         Time Offset (ms)
;   |         |       Bus
;   |         |       |    Type
;   |         |       |    |       ID (hex)
;   |         |       |    |       |    Reserved
;   |         |       |    |       |    |   Data Length Code
;   |         |       |    |       |    |   |    Data Bytes (hex) ...
;   |         |       |    |       |    |   |    |
;---+-- ------+------ +- --+-- ----+--- +- -+-- -+ -- -- -- -- -- -- --
     1)      1841.000 1  Rx        0100 -  8    00 01 02 03 04 05 06 07
     2)      1842.000 2  Tx    1FFFFFFF -  2    AA BB
     3)      1843.000 1  Rx        0200 -  2    RTR
     4)      1844.000 1  Warng FFFFFFFF -  4    00 00 00 08 BUSHEAVY
     5)      1845.000 x  Rx        0300 -  1    00
     6)      1846.000 130 Rx       0301 -  1    5A
     7)      1847.000 2  Rx        0302 -  3    5A
     8)      1848.000 02 Rx        0303 -  0
"""

V2_0 = (
    """\
;$FILEVERSION=2.0
;$STARTTIME=43474.5017581944
;$COLUMNS=N,O,T,I,d,l,D
;
;   Message   Time    Type ID     Rx/Tx
;   Number    Offset  |    [hex]  |  Data Length
;   |         [ms]    |    |      |  |  Data [hex] ...
;   |         |       |    |      |  |  |
;---+-- ------+------ +- --+----- +- +- +- -- -- -- -- -- -- --
      1      1059.900 DT     0300 Rx 7  00 00 00 00 04 00 00
      2      1283.231 DT     0300 Rx 7  00 00 00 00 04 00 00
      3      1298.945 FD     0400 Rx 12 00 11 22 33 44 55 66 77 88 99 AA BB
      4      1300.000 FB 18DAF110 Tx 8  01 02 03 04 05 06 07 08
      5      1310.000 FE     0401 Rx 3  01 02 03
      6      1320.000 BI     0402 Rx 0
      7      1330.000 RR     0403 Rx 4
      8      1340.000 ST          Rx    00 00 00 08
      9      1350.000 ER     0404 Rx 5  00 11 22 33 44
     10      1360.000 EC          Rx    02 00
     11      1370.000 DT     0405 Rx 2  0011
     12      1380.000 DT     0406 Rx 2  00  11
     13      1390.000 DT     0407 Rx 2  0 011
     14      1400.000 FD     0408 Rx 10 00 11 22 33 44 55 66 77 88 99
     15      1410.000 DT     0409 Rx 8  00 11 22
     16      1420.000 DT     040A
     17      1430.000 FD     040B Rx 64 """
    + " ".join(["5A"] * 64)
    + """
     18      1440.000 DT    -0001 Rx 1  00
"""
)

V2_1 = """\
;$FILEVERSION=2.1
;$STARTTIME=43474.5017581944
;$COLUMNS=N,O,T,B,I,d,R,L,D
;
;   Message   Time    Type    ID     Rx/Tx
;   Number    Offset  |  Bus  [hex]  |  Reserved
;   |         [ms]    |  |    |      |  |  Data Length Code
;   |         |       |  |    |      |  |  |    Data [hex] ...
;   |         |       |  |    |      |  |  |    |
;---+-- ------+------ +- +- --+----- +- +- +--- +- -- -- -- -- -- -- --
      1      1059.900 DT 1      0300 Rx -  7    00 00 00 00 04 00 00
      2      1283.231 FB 2  18DAF110 Tx -  8    01 02 03 04 05 06 07 08
      3      1290.000 FD 1      0400 Rx -  9    00 11 22 33 44 55 66 77 88 99 AA BB
      4      1300.000 RR 3      0401 Rx -  2
      5      1310.000 DT 1      0402 Rx -  2    0G 11
      6      1320.000 DT 1      0403 Rx -  8    00 11
      7      1330.000 DT 130    0404 Rx -  1    5A
      8      1340.000 ER 1      0405 Rx -  1    5A
      9      1350.000 DT 2      0406 Rx -  12   00 11 22 33 44 55 66 77
     10      1360.000 DT 1      0407 Rx -  0
     11      1370.000 FE 2      0408 Rx -  1    5A
     12      1380.000 BI 2      0409 Rx -  1    5A
     13      1390.000 DT 1      0800 Rx -  1    5A
     14      1400.000 DT 1  20000000 Rx -  1    5A
     15      1410.000 DT B      040A Rx -  1    5A
     16      nan      DT 1      040B Rx -  1    5A
     17      1420.000 DT 1      040c Rx -  1    5a
"""

VERSIONS = {"1.0": V1_0, "1.1": V1_1, "1.3": V1_3, "2.0": V2_0, "2.1": V2_1}


@pytest.mark.parametrize("version", sorted(VERSIONS))
def test_every_version_reads_as_python_can_reads_it(version: str) -> None:
    text = VERSIONS[version]
    out = assert_same(text)
    assert frames_of(out) and out[1][2], "frames and skips both"
    _every_way(text)
    _every_way(text.replace("\n", "\r\n"))  # PEAK and TRCWriter write CRLF
    _every_way(text[:-1])  # the last line cut short
    _every_way(text[: len(text) * 2 // 3])  # cut in the middle of a line


def test_what_the_fast_path_keeps_from_a_2_1_file() -> None:
    """Not only equal to python-can: the values are the ones the file states."""
    frames = {f.line: f for f in frames_of(assert_same(V2_1))}
    start = (43474.5017581944 - 25569) * 86400  # days since 1899-12-30 -> Unix time
    f11 = frames[11]
    assert math.isclose(f11.t_s, start + 1.059900, abs_tol=1e-5)
    assert (f11.channel, f11.arbitration_id, f11.data) == ("can0", 0x300, bytes(4) + b"\x04\0\0")
    f12 = frames[12]
    assert (f12.channel, f12.is_extended, f12.is_fd, f12.fd_flags) == ("can1", True, True, 1)
    f14 = frames[14]
    assert (f14.channel, f14.is_remote, f14.remote_dlc, f14.data) == ("can2", True, 2, b"")
    assert frames[17].channel == "can129"
    assert frames[21].fd_flags == 3 and frames[22].fd_flags == 2
    assert frames[27].arbitration_id == 0x40C and frames[27].data == b"\x5a"
    assert 13 not in frames  # FD 12 bytes: python-can reads the DLC code 9 as the length


# -- headers and failures ------------------------------------------------------------------


def _v21(*data: str, header: Iterable[str] = ()) -> str:
    head = [";$FILEVERSION=2.1", ";$STARTTIME=45000.25", ";$COLUMNS=N,O,T,B,I,d,R,L,D", *header]
    return "".join(ln + "\n" for ln in [*head, *data])


DT = "      1      1059.900 DT 1      0300 Rx -  2    00 11"
BAD = "      2      1060.000 DT 1      0G00 Rx -  2    00 11"


@pytest.mark.parametrize(
    "text",
    [
        "",
        "\n",
        ";only a comment\n",
        ";only a comment",
        DT + "\n",  # no header: version 1.0, and this is no 1.0 line
        _v21(),
        _v21(DT),
        _v21("", DT, "", DT),  # a blank line ends the header
        _v21(DT, BAD, ";$STARTTIME=46000.5", DT),  # after a failure ";" lines are header
        _v21(DT, BAD, ";$FILEVERSION=1.1", "   3)  1.0  Rx  0100  1  5A", DT),
        _v21(DT, BAD, ";$COLUMNS=N,O,T,I,d,L,D", "  3  1.5 DT 0100 Rx 1 5A", DT),
        _v21(DT, ";$STARTTIME=46000.5", DT),  # not after a failure: a comment
        _v21(DT, BAD, ";$STARTTIME=not-a-number", DT),
        _v21(DT, header=[";$STARTTIME=1e300"]),  # python-can: OverflowError
        _v21(DT, header=[";$STARTTIME=nan"]),
        _v21(DT, header=[";$STARTTIME"]),  # no "=": python-can ignores it
        _v21(DT, header=[";$FILEVERSION=3.0"]),  # unknown: read as 1.0
        _v21(DT, header=[";$COLUMNS=N,O,T,B,I,d,R,L,D,X"]),  # D not last: slow path
        _v21(DT, header=[";$COLUMNS=N,O,T,B,I,R,L,D"]),  # no d: python-can's KeyError
        _v21(DT, header=[";$COLUMNS=N,O,T,B,I,d,R,D"]),  # no length column
        _v21(DT, header=[";$COLUMNS=N,O,T,B,I,d,R,L,D,D"]),
        _v21(*[BAD] * 150),  # the same failure 150 times in a row: give up
        _v21(*[BAD] * 99, DT, *[BAD] * 99),
        _v21(BAD),  # fails on the last line: python-can cannot go on
        _v21(BAD, ";trailing comment"),
        "".join(ln for ln in _v21(DT, DT).splitlines(True) if "$COLUMNS" not in ln),
        ";$FILEVERSION=1.1\n;$COLUMNS=N,O,d,I,L,D\n     1)  0.1  Rx  0100  2  00 01\n",
        ";$FILEVERSION=1.3\n     1)  1.0  1  Rx  0100  -  1  00\n" * 3,
        "    1)  1841  0001  1  00\n" + "x" * 100 + "\n    2)  1842  0002  1  11\n",
        "    1)  1841  0001  1  00\n" + "y" * 100,
        "\t1)\t1841\t0001\t1\t00\n\x0c 2)  1842  0002  1  11 \u00a0\n",
        "   1)  1841  0001  1  \u0661\u0662\n",  # non-ASCII digits: int() takes them
        # the file ends inside a header: python-can parses the last header line it read
        ";x  1841  0001  1  00\n",
        ";$STARTTIME=zz  1841  0001  1  00\n",
        "    1)  1841  0001  1  00\n    2)  1841  0G01  1  00\n;x  1842  0002  1  11\n",
    ],
)
def test_headers_failures_and_oddities(text: str) -> None:
    _every_way(text)


def test_long_lines_are_dropped_in_pieces_on_both_paths() -> None:
    text = _v21(DT, "z" * 500, DT, ";" + "c" * 300, DT) + "w" * 90
    for limit in (30, 64, 80, 200):
        assert_same(text, max_line=limit)
    pieces = [text[i : i + 16] for i in range(0, len(text), 16)]  # lines without terminators
    assert_same("".join(pieces))


# -- files written by python-can -------------------------------------------------------------


def _frames(n: int) -> list[LogFrame]:
    out = []
    for i in range(n):
        ext = i % 7 == 3
        cid = (i * 2654435761) & (0x1FFFFFFF if ext else 0x7FF)
        data = bytes((i * 31 + k) & 0xFF for k in range(i % 9))
        ch = ("can0", "can1", "can128")[i % 3]
        t = 1_757_618_000.0 + i * 0.000937
        out.append(LogFrame(t, ch, cid, data, ext, False, False, False, 0))
    return out


def write_trc(
    path: Path, frames: Iterable[LogFrame], version: TRCFileVersion | None = None
) -> None:
    w = can.TRCWriter(path)
    if version is not None:
        w.file_version = version
    for f in frames:
        w.on_message_received(
            can.Message(timestamp=f.t_s, arbitration_id=f.arbitration_id,
                        is_extended_id=f.is_extended, data=f.data, channel=int(f.channel[3:]))
        )  # fmt: skip
    w.stop()


def _both_from_file(path: Path, **kw: Any) -> Outcome:
    """open_log (the fast reader) against iter_text on the same file, opened alike."""

    def reference(_lines: object, **kw2: Any) -> Iterator[LogFrame]:
        f = open(path, encoding="utf-8", errors="replace", newline="")
        return iter_text("trc", iter(functools.partial(f.readline, MAX_LINE), ""),
                         on_end=f.close, max_line=MAX_LINE, **kw2)  # fmt: skip

    def fast(_lines: object, *, source: str, **kw2: Any) -> Iterator[LogFrame]:
        return open_log(path, **kw2)

    want = outcome(reference, None, str(path), **kw)
    assert outcome(fast, None, str(path), **kw) == want
    return want


@pytest.mark.parametrize("version", [None, TRCFileVersion.V1_0], ids=["2.1", "1.0"])
def test_files_written_by_trcwriter(tmp_path: Path, version: TRCFileVersion | None) -> None:
    frames = _frames(3000)
    p = tmp_path / "s.trc"
    write_trc(p, frames, version)
    out = _both_from_file(p)
    back = frames_of(out)
    assert len(back) == len(frames) and not out[1][2].get("bad_syntax")
    for a, b in zip(frames, back, strict=True):
        assert (b.arbitration_id, b.data, b.is_extended) == a[2:5]
        if version is None:  # 2.1: bus N+1, start + offset in us
            assert b.channel == a.channel and abs(b.t_s - a.t_s) <= 2e-6
        else:  # 1.0: no bus, whole milliseconds since the first frame
            assert b.channel == "can0" and abs(b.t_s - (a.t_s - frames[0].t_s)) <= 0.5e-3
    _both_from_file(p, channels=["can1", "can128"])
    # damage a few lines: a short data field, a bad ID, a cut last line
    lines = p.read_text().splitlines(True)
    k = next(i for i, ln in enumerate(lines) if not ln.startswith(";"))
    lines[k + 5] = lines[k + 5][:-7] + "\r\n"
    lines[k + 9] = lines[k + 9].replace(" 0", " G", 1)
    p.write_text("".join(lines)[:-5])
    out = _both_from_file(p)
    assert out[1][2]
    _both_from_file(p, strict=True)


def test_the_rav4_log_as_trc_reads_alike(tmp_path: Path) -> None:
    if not RAV4_LOG.exists():
        pytest.skip(f"real data {RAV4_LOG} is absent (it lives beside the repo)")
    with open_log(RAV4_LOG) as stream:
        frames = [f for f, _ in zip(stream, range(20000), strict=False)]
    p = tmp_path / "rav4.trc"
    write_trc(p, frames)
    back = frames_of(_both_from_file(p))
    assert [f.channel for f in back] == [f.channel for f in frames]  # can0/1/128/129 kept
    assert all(abs(a.t_s - b.t_s) < 2e-6 for a, b in zip(frames, back, strict=True))


# -- random mixtures ---------------------------------------------------------------------------

_POOL = sorted({ln for text in VERSIONS.values() for ln in text.splitlines() if ln})
_HEADERS = [
    "",
    ";$FILEVERSION=1.1\n;$STARTTIME=43474.5\n",
    ";$FILEVERSION=1.3\n;$STARTTIME=43474.5\n",
    ";$FILEVERSION=2.0\n;$STARTTIME=43474.5\n;$COLUMNS=N,O,T,I,d,l,D\n",
    ";$FILEVERSION=2.1\n;$STARTTIME=43474.5\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n",
    ";$FILEVERSION=2.1\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n",
]


@st.composite
def damaged_line(draw: st.DrawFn) -> str:
    line = draw(st.sampled_from(_POOL))
    how = draw(st.integers(0, 5))
    if how == 1 and line:  # replace one character
        i = draw(st.integers(0, len(line) - 1))
        line = line[:i] + draw(st.sampled_from("0F G;-.x \t\u00a0")) + line[i + 1 :]
    elif how == 2 and line:  # drop one
        i = draw(st.integers(0, len(line) - 1))
        line = line[:i] + line[i + 1 :]
    elif how == 3:
        line = draw(st.sampled_from(["", " ", ";c", ";$STARTTIME=45000.5", ";$FILEVERSION=1.3",
                                     ";$COLUMNS=N,O,T,I,d,L,D", ";$STARTTIME=zz"]))  # fmt: skip
    return line + draw(st.sampled_from(["\n", "\n", "\n", "\r\n", "", "\r"]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(_HEADERS),
    st.lists(damaged_line(), max_size=25),
    st.booleans(),
    st.sampled_from([None, 24, 60]),
)
def test_random_damaged_files_read_alike(
    header: str, lines: list[str], strict: bool, max_line: int | None
) -> None:
    assert_same(header + "".join(lines), strict=strict, max_line=max_line)


def _cut(exc: BaseException, after: int) -> Iterator[str]:
    """The lines of a small 2.1 file, until reading raises ``exc`` after ``after`` lines."""
    yield from _v21(DT, "z" * 50, DT).splitlines(True)[:after]
    raise exc


@pytest.mark.parametrize("after", [0, 3, 4, 6])
@pytest.mark.parametrize("exc", [EOFError("cut"), OSError(5, "I/O error")], ids=["eof", "oserr"])
def test_a_read_error_is_reported_alike(exc: BaseException, after: int) -> None:
    for max_line in (None, 20):  # 20: the error comes while a long line is being dropped
        for strict in (False, True):
            want = outcome(_reference, _cut(exc, after), max_line=max_line, strict=strict)
            assert (want[2] is None) == (isinstance(exc, EOFError) and not strict)
            for mod in (trc_module, _interpreted()):
                got = outcome(_fast(mod), _cut(exc, after), max_line=max_line, strict=strict)
                assert got == want


@pytest.mark.parametrize("exc", [OSError(5, "on_skip's"), EOFError("on_skip's"), KeyError("k")])
@pytest.mark.parametrize("reason", ["comment", "non_frame", "bad_syntax", "bad_length"])
def test_what_on_skip_raises_comes_through_unchanged(exc: BaseException, reason: str) -> None:
    """Not taken for a read error (OSError, EOFError) nor for a bad line (ValueError)."""
    lines = V2_1.splitlines(keepends=True)
    seen: list[tuple[int, str]] = []

    def on_skip(n: int, r: str) -> None:
        seen.append((n, r))
        if r == reason:
            raise exc

    for reader in (_reference, _fast(trc_module), _fast(_interpreted())):
        seen.clear()
        stats = LogStats()
        with pytest.raises(type(exc)) as info:
            list(reader(lines, source="s.trc", on_skip=on_skip, stats=stats))
        assert info.value is exc
        assert seen[-1][1] == reason and stats.lines == seen[-1][0], reader
