"""Latched alarms are cleared by ``tfdaemon reset-alarms``, and only while no daemon
owns the state directory (its lock). Real daemons (no bus: ``bus_factory`` returns
None, as with a missing interface), the real CLI and the real flock."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tfdaemon.cli import main
from tfdaemon.cli.run import build_daemon
from tfdaemon.config import load_config
from tfdaemon.core.types import Rule, WheelState
from tfdaemon.errors import StateInUseError
from tfdaemon.statefile import StateLock

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cfg():
    return load_config(REPO / "config" / "tfdaemon.yaml")


def latched(cfg, state_dir: Path) -> dict:
    """A daemon that raised FL's jump (and learnt a grip reading) and stopped; returns
    the state it wrote."""
    d, _ = build_daemon(cfg, state_dir, serve_metrics=False, bus_factory=lambda: None)
    d.start()
    assert d.engine.rules[0].raise_jump() and d.engine.rules[3].raise_shift()
    d.engine.alarms[(0, Rule.JUMP)] += 1
    d.engine.alarms[(3, Rule.SHIFT)] += 1
    d.engine._grip_ref[0], d.engine._grip_ref_t[0] = 3.0, d.clock() - 1.0
    d.engine._step_run[0] = 1
    d.shutdown()
    return json.loads((state_dir / "state.json").read_text())


def restarted_states(cfg, state_dir: Path) -> tuple[list[WheelState], object]:
    d, _ = build_daemon(cfg, state_dir, serve_metrics=False, bus_factory=lambda: None)
    d.start()
    states = d.engine.states
    d.shutdown()
    return states, d


def test_reset_clears_one_wheels_latch_and_keeps_its_history(cfg, tmp_path, capsys) -> None:
    before = latched(cfg, tmp_path)
    assert before["wheels"]["FL"]["jump_active"] and before["wheels"]["RR"]["shift_active"]
    states, _ = restarted_states(cfg, tmp_path)
    assert states[0] == WheelState.JUMP_FAULT and states[3] == WheelState.SHIFT_FAULT

    assert main(["reset-alarms", "--state-dir", str(tmp_path), "--wheel", "FL"]) == 0
    assert capsys.readouterr().out.splitlines() == ["FL: cleared jump alarm"]
    after = json.loads((tmp_path / "state.json").read_text())
    fl = after["wheels"]["FL"]
    assert (fl["jump_active"], fl["shift_active"]) == (False, False)
    assert fl["alarms_jump"] == 1  # the total is history
    assert fl["theta_hat"] == before["wheels"]["FL"]["theta_hat"]
    assert fl["grip"]["ref_theta"] == 3.0 and fl["grip"]["step_run"] == 0
    assert after["wheels"]["RR"] == before["wheels"]["RR"]  # not asked for: untouched

    states, d = restarted_states(cfg, tmp_path)
    assert states[0] != WheelState.JUMP_FAULT and states[3] == WheelState.SHIFT_FAULT
    assert d.metrics.alarms.labels("FL", "jump")._value.get() == 1


def test_a_new_tire_is_learnt_anew(cfg, tmp_path, capsys) -> None:
    latched(cfg, tmp_path)
    assert main(["reset-alarms", "--state-dir", str(tmp_path), "--wheel", "FL",
                 "--new-tire"]) == 0
    assert "theta_hat, grip readings and rolling radius dropped" in capsys.readouterr().out
    state = json.loads((tmp_path / "state.json").read_text())
    fl = state["wheels"]["FL"]
    assert "theta_hat" not in fl and "grip" not in fl and "radius_log" not in fl
    assert state["radius_learned_s"] == 0.0  # the radii are unsure again
    d, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    problems = d.engine.restore_state(
        json.loads((tmp_path / "state.json").read_text()), wall_offset_s=0.0, now_s=0.0)
    assert not [p for p in problems if ".FL." in p], problems  # nothing to warn about
    assert d.engine._grip_ref[0] == float("inf")
    assert d.engine.snapshot(0).theta_hat == pytest.approx(cfg.band.theta_bar)  # theta_init


def test_no_reset_and_no_second_daemon_while_one_runs(cfg, tmp_path, capsys) -> None:
    before = latched(cfg, tmp_path)
    d, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
    d.start()
    try:
        assert main(["reset-alarms", "--state-dir", str(tmp_path)]) == 6
        err = capsys.readouterr().err
        assert f"is in use by tfdaemon process {os.getpid()}: stop it first" in err, err
        assert json.loads((tmp_path / "state.json").read_text()) == before
        # a second daemon on the same directory refuses to start, and never writes it
        d2, _ = build_daemon(cfg, tmp_path, serve_metrics=False, bus_factory=lambda: None)
        with pytest.raises(StateInUseError):
            d2.start()
        d2.engine.rules[1].raise_jump()
        d2.shutdown()
        assert json.loads((tmp_path / "state.json").read_text()) == before
    finally:
        d.shutdown()
    assert main(["reset-alarms", "--state-dir", str(tmp_path)]) == 0  # stopped: allowed


def test_the_lock_goes_with_a_killed_process(tmp_path) -> None:
    """SIGKILL leaves no stale lock: the kernel drops a flock with its last descriptor."""
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from pathlib import Path; from tfdaemon.statefile import StateLock;"
         f" StateLock(Path({str(tmp_path)!r})).acquire(); print('locked', flush=True);"
         " time.sleep(60)"],
        stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(StateInUseError, match=f"process {holder.pid}"):
            StateLock(tmp_path).acquire()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=10)
    lock = StateLock(tmp_path)
    lock.acquire()
    assert lock.held
    lock.release()


def test_nothing_to_reset_and_a_bad_file(tmp_path, capsys) -> None:
    assert main(["reset-alarms", "--state-dir", str(tmp_path)]) == 0
    assert "no state file; nothing to reset" in capsys.readouterr().out
    (tmp_path / "state.json").write_text('{"version": 1, "wheels": {"FL"')  # torn
    assert main(["reset-alarms", "--state-dir", str(tmp_path)]) == 1
    assert "left as it is" in capsys.readouterr().err
    assert (tmp_path / "state.json").read_text() == '{"version": 1, "wheels": {"FL"'
    assert main(["reset-alarms", "--state-dir", str(tmp_path / "nope")]) == 1
    assert "no such state directory" in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to own files as another user")
def test_files_root_writes_are_owned_like_the_state_directory(cfg, tmp_path) -> None:
    """On a box systemd's DynamicUser owns /var/lib/tfdaemon; reset-alarms runs as
    root. The rewritten state.json (0600) and the lock must stay the daemon's."""
    latched(cfg, tmp_path)
    os.chown(tmp_path, 61234, 61234)  # the daemon's user owns the directory
    for f in tmp_path.iterdir():
        os.chown(f, 61234, 61234)
    (tmp_path / ".lock").unlink()  # and the lock is made anew by root
    assert main(["reset-alarms", "--state-dir", str(tmp_path)]) == 0
    for name in ("state.json", ".lock"):
        st = (tmp_path / name).stat()
        assert (st.st_uid, st.st_gid) == (61234, 61234), name
