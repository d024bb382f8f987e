"""``tfdaemon replay`` as a newcomer meets it (issue 18): what it says about a log.

* a log no frame could be read from fails, in one line, with the count of skipped lines
  and the first bad line and why; a log with some lines skipped says so in the table;
* a log whose frames gave no wheel-speed sample fails, with the counts by reason
  (other channels, unmapped IDs, codec rejections), a real log on the wrong channel too.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tfdaemon.cli import main
from tfdaemon.errors import LogFormatError, TfdError
from tfdaemon.sim.drive import write_drive

REPO = Path(__file__).resolve().parents[2]
REAL = REPO.parent / "shared" / "realdata"


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out
    return code, out, err


@pytest.fixture(scope="module")
def jump_log(tmp_path_factory, drive, cfg) -> Path:
    _sc, d = drive("paper-jump")
    p = tmp_path_factory.mktemp("replay-cli") / "paper-jump.log"
    write_drive(d, cfg, p)
    return p


def test_a_log_of_garbage_fails_with_the_skipped_count_and_the_first_bad_line(
    tmp_path: Path, capsys
) -> None:
    p = tmp_path / "garbage.log"
    p.write_text("# recorded by hand\nhello world\nthis is not a log\n(12.5) can0 XYZ#00\n")
    for json_flag in ((), ("--json",)):
        code, out, err = _cli(capsys, "replay", str(p), *json_flag)
        assert code == LogFormatError.exit_code, (code, out, err)
        (line,) = err.strip().splitlines()  # one line
        assert line.startswith(f"tfdaemon: error: {p}: no CAN frame could be read"), line
        assert "all 4 lines were skipped" in line and "bad_syntax=2" in line, line
        assert "bad_id=1" in line and "comment=1" in line, line
        # the first bad line (not the comment before it), its reason and what is wrong
        assert "first bad line: 2 (bad_syntax): expected '(timestamp) interface" in line, line


def test_an_empty_log_fails(tmp_path: Path, capsys) -> None:
    p = tmp_path / "empty.log"
    p.write_bytes(b"")
    code, _out, err = _cli(capsys, "replay", str(p))
    assert code == LogFormatError.exit_code
    assert err.strip() == f"tfdaemon: error: {p}: the log is empty: no frame to replay"


def test_some_skipped_lines_are_counted_in_the_readable_summary(
    jump_log: Path, tmp_path: Path, capsys
) -> None:
    lines = jump_log.read_text().splitlines(keepends=True)
    lines.insert(10, "garbage\n")
    lines.insert(20, "(1.0) can0 12#00\n")
    p = tmp_path / "some-junk.log"
    p.write_text("".join(lines))
    code, out, err = _cli(capsys, "replay", str(p))
    assert code == 0, err
    assert "lines skipped 2 (bad_id=1, bad_syntax=1); first bad line: 11 (bad_syntax)" in out, out
    code, out, _err = _cli(capsys, "replay", str(jump_log))
    assert code == 0 and "lines skipped" not in out  # a clean log: nothing to say


def test_a_log_on_another_channel_fails_with_the_channels_in_it(
    jump_log: Path, tmp_path: Path, capsys
) -> None:
    p = tmp_path / "can3.log"
    p.write_text(jump_log.read_text().replace(" can0 ", " can3 "))
    code, out, err = _cli(capsys, "replay", str(p))
    assert code == TfdError.exit_code, (code, err)
    (line,) = err.strip().splitlines()
    n = len(jump_log.read_text().splitlines())
    assert f"{p}: no frame gave a wheel-speed sample: of {n} frames read" in line, line
    assert (f"{n} on channels other than 'can0' (the log's others: can3={n}; replay "
            "with --channel NAME or --channel all)") in line, line
    # the table is still printed, and so is the JSON summary with --json
    assert "frames read" in out
    code, out, _ = _cli(capsys, "replay", str(p), "--channel", "can3")
    assert code == 0 and "JUMP_FAULT" in out


def test_frames_without_a_wheel_sample_fail_with_the_counts_by_reason(
    tmp_path: Path, capsys
) -> None:
    p = tmp_path / "unmapped.log"
    # ten frames of an ID the DBC does not map, two frames of wheel speeds (0x1A0,
    # WHEEL_SPEEDS in dbc/tfdaemon.dbc) with a wrong length, one error frame
    p.write_text(
        "".join(f"({1 + k * 0.01:.2f}) can0 7F0#0011\n" for k in range(10))
        + "(2.00) can0 1A0#00\n(2.01) can0 1A0#00\n(2.02) can0 20000004#0000000000000000\n"
    )
    code, _out, err = _cli(capsys, "replay", str(p))
    assert code == TfdError.exit_code, err
    (line,) = err.strip().splitlines()
    assert "no frame gave a wheel-speed sample: of 13 frames read" in line, line
    assert "10 with an ID the DBC maps to no signal" in line, line
    assert "3 rejected (bad_dlc=2, error_frame=1)" in line, line


def test_a_real_log_on_the_wrong_channel_is_explained(capsys) -> None:
    folder = REAL / "toyota-rav4"
    log = folder / "rav4-highway-seg40.candump.log"
    if not log.is_file():
        pytest.skip(f"{log} absent: real-vehicle data lives in ../shared/realdata/")
    code, out, err = _cli(
        capsys, "replay", str(log), "-c", str(REPO / "config" / "rav4.yaml"),
        "--set", f"dbc={folder / 'toyota_new_mc_pt_generated.dbc'}", "--channel", "can7",
    )
    assert code == TfdError.exit_code, err
    (line,) = err.strip().splitlines()
    assert "135468 on channels other than 'can7' (the log's others: can0=" in line, line
    assert "warning: no frame on channel 'can7'" in out


def test_the_readable_events_name_what_raised_an_alarm(jump_log: Path, capsys) -> None:
    """Issue 18: the table showed the residual of the moment beside an alarm a
    breakaway step raised; now it names the raiser and what that compared."""
    import json

    code, out, _ = _cli(capsys, "replay", str(jump_log))
    assert code == 0
    (row,) = [ln for ln in out.splitlines() if ln.split()[1:3] == ["FL", "JUMP_FAULT"]]
    assert "raised by" in out.splitlines()[1]
    assert row.split("JUMP_FAULT")[1].split(maxsplit=1)[1].startswith(
        "breakaway step: theta read - reference "), row
    code, out, _ = _cli(capsys, "replay", str(jump_log), "--json")
    (ev,) = [json.loads(ln) for ln in out.splitlines() if '"state": "JUMP_FAULT"' in ln]
    # the fields of before, and what raised it
    assert {"t", "t_rel", "wheel", "state", "old", "theta_hat", "residual", "rule"} <= set(ev)
    assert ev["rule"] == "jump" and ev["raised_by"] == "breakaway_step"
    assert ev["value"] >= ev["threshold"] > 0


def test_classic_frames_of_an_fd_flagged_message_are_used_and_said_so(
    tmp_path: Path, capsys
) -> None:
    """Issue 20: opendbc flags every Ford message CAN FD; the car's frames are classic.
    Replay uses them (it rejected all as fd_mismatch) and says once that it did."""
    import json

    # WheelSpeed: 8 bytes, FD-flagged, four 16-bit big-endian speeds at 7 + 16 i
    (tmp_path / "ford.dbc").write_text(
        (REPO / "tests" / "files" / "dbc" / "ford-fd-flagged-8-byte.dbc").read_text())
    cfg = tmp_path / "ford.yaml"
    cfg.write_text(
        "dbc: ford.dbc\nalarm: {enabled: false}\nsignals:\n  torque: none\n  speed:\n"
        + "".join(f"    {w}: {{message: WheelSpeed, signal: Whl{w.title()}_W_Meas}}\n"
                  for w in ("FL", "FR", "RL", "RR"))
    )
    log = tmp_path / "ford.log"
    log.write_text("".join(f"({1 + k * 0.01:.2f}) can0 42D#03E807D00BB80FA0\n"
                           for k in range(200)))
    code, out, err = _cli(capsys, "replay", str(log), "-c", str(cfg))
    assert code == 0, err
    assert "frames read 200, used 200, rejected none" in out, out
    assert ("note: WheelSpeed is flagged CAN FD in the DBC; 200 classic frames of it were "
            "decoded") in out, out
    code, out, err = _cli(capsys, "replay", str(log), "-c", str(cfg), "--json")
    assert code == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    summary = summary.get("summary", summary)
    assert summary["frames_fd_as_classic"] == {"WheelSpeed": 200}, summary
    assert summary["frames_rejected"] == {}


def test_the_table_and_the_plot_say_what_was_judged(jump_log: Path, capsys,
                                                    tmp_path: Path) -> None:
    """Issue 20, coverage: the summary gives each wheel's judged and excited seconds
    (paper-jump: FL slips alone, the others roll and are never judged), the table
    prints them, and the plot draws each wheel's state as a band under its traces
    with a legend entry for every line and state."""
    pytest.importorskip("matplotlib")
    import json

    from tfdaemon.config import load_config
    from tfdaemon.core.types import WheelState
    from tfdaemon.plot import STATE_COLORS, replay_figure

    code, out, _ = _cli(capsys, "replay", str(jump_log), "--json")
    assert code == 0
    summary = json.loads(out.splitlines()[-1])["summary"]
    assert summary["judged_s"]["FL"] > 0 and summary["excited_s"]["FL"] > 0
    assert summary["judged_s"]["FL"] <= summary["duration_s"]
    assert all(summary["judged_s"][w] == 0 for w in ("FR", "RL", "RR")), summary["judged_s"]
    code, out, _ = _cli(capsys, "replay", str(jump_log))
    (line,) = [ln for ln in out.splitlines() if ln.startswith("judged s ")]
    assert f"FL {summary['judged_s']['FL']:.1f}" in line and "FR 0.0" in line

    png = tmp_path / "replay.png"
    code, out, _ = _cli(capsys, "replay", str(jump_log), "--plot", str(png))
    assert code == 0 and png.stat().st_size > 10_000

    import matplotlib.pyplot as plt

    from tfdaemon.replay import replay_log

    cfg = load_config(REPO / "config" / "tfdaemon.yaml")
    from tfdaemon.app import build_engine
    from tfdaemon.canio.codec import Codec

    engine, _ = build_engine(cfg)
    res = replay_log(jump_log, Codec.from_config(cfg), engine, channel=cfg.bus.channel,
                     trace_every_s=0.02)
    fig = replay_figure(res, cfg)
    try:
        (legend,) = fig.legends
        labels = [tx.get_text() for tx in legend.get_texts()]
        assert {"theta_hat", "residual y - y_hat", "alarm raised"} <= set(labels)
        assert any(lb.startswith("rule-1 threshold") for lb in labels)
        assert [f"state {st.name}" for st in STATE_COLORS] == labels[-len(STATE_COLORS):]
        # FL's band shows the fault, FR's shows it was never judged
        from matplotlib.colors import to_rgba

        def band_colors(ax) -> set:
            return {p.get_facecolor() for p in ax.patches}

        fl, fr = fig.axes[0], fig.axes[2]
        assert to_rgba(STATE_COLORS[WheelState.JUMP_FAULT]) in band_colors(fl)
        assert to_rgba(STATE_COLORS[WheelState.UNOBSERVABLE]) in band_colors(fr)
        assert to_rgba(STATE_COLORS[WheelState.JUMP_FAULT]) not in band_colors(fr)
    finally:
        plt.close(fig)


def test_replay_designs_the_gains_once_per_model(
        tmp_path: Path, jump_log: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Offline commands keep the gains they designed in the user's cache
    ($TFDAEMON_CACHE_DIR here), by model hash: the second replay finds them there and
    designs nothing (the design is made to fail to show it)."""
    import tfdaemon.core.design as design

    monkeypatch.setenv("TFDAEMON_CACHE_DIR", str(tmp_path / "cache"))
    assert _cli(capsys, "replay", str(jump_log))[0] == 0
    cached = list((tmp_path / "cache").glob("design-*.json"))
    assert len(cached) == 1

    def no_design(*_a: object, **_k: object) -> None:
        raise AssertionError("designed again")

    monkeypatch.setattr(design, "design_gains", no_design)
    assert _cli(capsys, "replay", str(jump_log))[0] == 0
    assert list((tmp_path / "cache").glob("design-*.json")) == cached
