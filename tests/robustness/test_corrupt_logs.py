"""Corrupt and truncated logs.

A simulated candump .log (paper-jump, 4004 frames) has random lines corrupted in ways
that are malformed by construction (a non-ASCII character, a non-hex digit in the data,
the '#' or '(' replaced, a line cut before its '#' or to an odd number of hex digits),
garbage and binary lines inserted, and is truncated at random byte offsets. Asserted:

* non-strict ``open_log`` counts every bad line as one malformed skip with its line
  number (exactly the set of damaged line numbers), and yields every intact frame
  unchanged; replay uses exactly the intact lines' frames;
* strict ``open_log`` raises LogFormatError naming ``file:line`` of the first bad line;
* a file truncated at any byte offset: every complete line before the cut is a frame,
  the partial last line is one ``truncated`` skip;
* ``tfdaemon replay`` (``tfdaemon.cli.main``) on corrupt, truncated, empty, binary and
  gzip-damaged logs of every format: exit code 0 or a TfdError code with one-line
  messages, never a traceback.
"""

from __future__ import annotations

import gzip
import json
import random
from pathlib import Path

import pytest

from tfdaemon.canio.codec import Codec
from tfdaemon.errors import LogFormatError
from tfdaemon.logio import MALFORMED_REASONS, TRUNCATED, open_log
from tfdaemon.replay import replay_log
from tfdaemon.sim.drive import write_drive


@pytest.fixture(scope="module")
def clean_log(tmp_path_factory, drive, cfg) -> Path:
    p = tmp_path_factory.mktemp("corrupt") / "paper-jump.log"
    write_drive(drive("paper-jump"), cfg, p)
    return p


def _corrupt_line(rng: random.Random, line: str) -> str:
    """A candump frame line made malformed by construction (no trailing newline)."""
    ts, chan, frame = line.split()
    fid, _, data = frame.partition("#")
    kind = rng.randrange(7)
    if kind == 0:  # a non-ASCII character anywhere
        k = rng.randrange(len(line))
        return line[:k] + rng.choice("éü\u00ff\u2603") + line[k + 1:]
    if kind == 1:  # a data digit that is not hex
        k = rng.randrange(len(data))
        return f"{ts} {chan} {fid}#{data[:k]}{rng.choice('GgZz-!')}{data[k + 1:]}"
    if kind == 2:  # the separator replaced
        return f"{ts} {chan} {fid}{rng.choice('@$%:')}{data}"
    if kind == 3:  # the timestamp's parenthesis replaced or the number spoiled
        return rng.choice((f"x{ts[1:]}", f"{ts[:-1]}", f"({ts[1:-1]}e)")) + f" {chan} {frame}"
    if kind == 4:  # cut before the '#'
        k = rng.randrange(1, len(ts) + len(chan) + len(fid) + 2)
        cut = line[:k]
        return cut if cut.strip() else "x"
    if kind == 5:  # cut to an odd number of hex digits
        odd = rng.randrange(1, len(data), 2)
        return f"{ts} {chan} {fid}#{data[:odd]}"
    return f"{ts} {chan} {fid} #{data}"  # an extra field


def _garbage(rng: random.Random) -> str:
    if rng.random() < 0.5:  # printable garbage: one field that is not a comment
        return "X" + "".join(rng.choice("abcdef0123!?()#%") for _ in range(rng.randrange(40)))
    b = bytes(rng.choice([x for x in range(256) if x not in (10, 13)])
              for _ in range(rng.randrange(1, 60)))
    # first a non-ASCII, non-space byte (else leading control "spaces" + '#' = a comment)
    return (bytes([0xC0 + rng.randrange(64)]) + b).decode("latin-1")


def _damage(src: Path, dst: Path, seed: int, n_bad: int):
    """Write a damaged copy; returns (bad 1-based line numbers, intact frame lines)."""
    rng = random.Random(seed)
    lines = src.read_text().splitlines()
    victims = set(rng.sample(range(len(lines)), n_bad))
    out: list[str] = []
    bad: set[int] = set()
    intact: list[str] = []
    for i, line in enumerate(lines):
        if rng.random() < 0.01:  # an inserted line
            out.append(_garbage(rng))
            bad.add(len(out))
        if i in victims:
            out.append(_corrupt_line(rng, line))
            bad.add(len(out))
        else:
            out.append(line)
            intact.append(line)
    dst.write_bytes(("\n".join(out) + "\n").encode("latin-1", errors="strict")
                    if all(ord(c) < 256 for c in "".join(out))
                    else ("\n".join(out) + "\n").encode("utf-8"))
    return bad, intact


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_bad_line_is_a_counted_skip_with_its_number(clean_log, tmp_path, seed) -> None:
    bad_path = tmp_path / "damaged.log"
    bad, intact = _damage(clean_log, bad_path, seed, n_bad=200)
    skips: list[tuple[int, str]] = []
    stream = open_log(bad_path, on_skip=lambda n, r: skips.append((n, r)))
    frames = list(stream)
    assert {n for n, _ in skips} == bad
    assert len(skips) == len(bad)
    assert all(r in MALFORMED_REASONS for _, r in skips), set(r for _, r in skips)
    assert stream.stats.malformed == len(bad)
    assert stream.stats.lines == len(bad) + len(intact)
    ref = {f.line: f for f in open_log(clean_log)}
    by_text = {}
    for f in ref.values():
        by_text.setdefault(f.t_s, []).append(f)
    assert len(frames) == len(intact)
    for f in frames:  # every frame read is one of the original frames, unchanged
        assert any(f._replace(line=0) == g._replace(line=0) for g in by_text[f.t_s])


def test_replay_uses_exactly_the_intact_frames(clean_log, tmp_path, cfg, new_engine) -> None:
    bad_path = tmp_path / "damaged.log"
    bad, intact = _damage(clean_log, bad_path, 11, n_bad=300)
    res = replay_log(bad_path, Codec.from_config(cfg), new_engine(), channel="can0")
    s = res.summary
    assert s["frames_read"] == len(intact)
    # every intact frame decodes: the corrupted lines are gone, the counter check rejects
    # the frame after each lost one of its ID (a gap in the sequence), nothing else
    rejected = s["frames_rejected"]
    assert set(rejected) <= {"counter"}
    assert s["frames_used"] + rejected.get("counter", 0) == len(intact)
    assert sum(s["lines_skipped"].values()) == len(bad)
    assert s["lines"] == len(bad) + len(intact)


def test_strict_mode_names_file_and_first_bad_line(clean_log, tmp_path) -> None:
    bad_path = tmp_path / "damaged.log"
    bad, _ = _damage(clean_log, bad_path, 5, n_bad=20)
    first = min(bad)
    with pytest.raises(LogFormatError) as ei:
        list(open_log(bad_path, strict=True))
    assert str(ei.value).startswith(f"{bad_path}:{first}: "), str(ei.value)


@pytest.mark.parametrize("seed", range(6))
def test_truncated_at_any_byte(clean_log, tmp_path, seed) -> None:
    raw = clean_log.read_bytes()
    rng = random.Random(seed)
    cut = rng.randrange(1, len(raw))
    p = tmp_path / "cut.log"
    p.write_bytes(raw[:cut])
    skips: list[tuple[int, str]] = []
    stream = open_log(p, on_skip=lambda n, r: skips.append((n, r)))
    frames = list(stream)
    complete = raw[:cut].count(b"\n")
    partial = not raw[:cut].endswith(b"\n")
    assert len(frames) == complete
    assert skips == ([(complete + 1, TRUNCATED)] if partial else [])
    assert [f.line for f in frames] == list(range(1, complete + 1))


def _cli(argv, capsys):
    from tfdaemon.cli import main

    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return code, out, err


def test_cli_replay_on_damaged_logs_never_tracebacks(clean_log, tmp_path, cfg, drive,
                                                     capsys) -> None:
    bad = tmp_path / "damaged.log"
    _damage(clean_log, bad, 3, n_bad=100)
    raw = clean_log.read_bytes()
    cut = tmp_path / "cut.log"
    cut.write_bytes(raw[: len(raw) // 2 + 7])
    gz = tmp_path / "cut.log.gz"
    gz.write_bytes(gzip.compress(raw)[:5000])
    garbage_gz = tmp_path / "garbage.log.gz"
    garbage_gz.write_bytes(random.Random(1).randbytes(3000))
    binary = tmp_path / "binary.log"
    binary.write_bytes(random.Random(2).randbytes(20000))
    empty = tmp_path / "empty.log"
    empty.write_bytes(b"")
    blf = tmp_path / "d.blf"
    asc = tmp_path / "d.asc"
    write_drive(drive("paper-jump"), cfg, blf)
    write_drive(drive("paper-jump"), cfg, asc)
    blf_cut = tmp_path / "cut.blf"
    blf_cut.write_bytes(blf.read_bytes()[: blf.stat().st_size // 3])
    blf_junk = tmp_path / "junk.blf"
    b = bytearray(blf.read_bytes())
    rng = random.Random(4)
    for _ in range(200):
        b[rng.randrange(len(b))] = rng.randrange(256)
    blf_junk.write_bytes(bytes(b))
    asc_bad = tmp_path / "bad.asc"
    lines = asc.read_text().splitlines()
    for k in rng.sample(range(10, len(lines)), 100):
        lines[k] = lines[k][: rng.randrange(len(lines[k]) + 1)] + rng.choice(("", "zz", "\x00"))
    asc_bad.write_text("\n".join(lines[: len(lines) - 3]) + "\n" + lines[-3][:9])
    # one CLI call per group (each resolves the gains once): -j 1, all logs in one run
    logs = [bad, cut, gz, garbage_gz, binary, empty, blf_cut, blf_junk, asc_bad]
    results = {}
    for p in logs:
        code, out, err = _cli(["replay", str(p), "--json"], capsys)
        results[p.name] = (code, err)
        assert code in (0, LogFormatError.exit_code), (p.name, code, err)
        if code == 0:
            summ = json.loads(out.strip().splitlines()[-1])["summary"]
            assert summ["frames_read"] >= 0
        else:
            assert err.startswith("tfdaemon: error: "), (p.name, err)
            assert str(p) in err, (p.name, err)
    print({k: v[0] for k, v in results.items()})
    assert results["damaged.log"][0] == 0
    assert results["cut.log"][0] == 0
    # nothing to replay is an error that says so (issue 18), not a silent "no state changes"
    assert results["empty.log"] == (LogFormatError.exit_code,
                                    f"tfdaemon: error: {empty}: the log is empty: no frame "
                                    "to replay\n")
