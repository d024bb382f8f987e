"""``tfdaemon demo``'s output as a newcomer reads it (issue 18): the live ALARM line."""

from __future__ import annotations

import re

import pytest

from tfdaemon.cli import main


@pytest.fixture(scope="module")
def demo_output() -> str:
    """The demo drive at 10x real time (about 3 s), no metrics, no live view."""
    mp = pytest.MonkeyPatch()
    import io
    import sys

    buf = io.StringIO()
    mp.setattr(sys, "stdout", buf)
    mp.setenv("COLUMNS", "72")  # the width the description is wrapped to
    try:
        code = main(["demo", "--speed", "10", "--no-metrics", "--quiet"])
    finally:
        mp.undo()
    assert code == 0, buf.getvalue()
    return buf.getvalue()


def test_the_alarm_line_says_when_in_the_drive(demo_output: str) -> None:
    alarms = [ln for ln in demo_output.splitlines() if "*** ALARM" in ln]
    assert alarms, demo_output
    m = re.match(r"\*\*\* ALARM at t=(\d+\.\d+) s FL: JUMP_FAULT", alarms[0])
    assert m, alarms[0]
    # the demo's tire fails at 20 s of its 30 s drive (scenario demo)
    assert 20.0 <= float(m.group(1)) <= 30.0, alarms[0]


def test_the_alarm_line_names_what_raised_it(demo_output: str) -> None:
    (line,) = [ln for ln in demo_output.splitlines() if "*** ALARM" in ln]
    m = re.search(r"JUMP_FAULT raised by (rule 1 \(residual\)|breakaway step|slide test): "
                  r".* >=? \d+\.\d\d", line)
    assert m, line
    assert "residual=" not in line  # the residual of the moment says nothing of why


def test_the_description_is_wrapped_to_the_terminal(demo_output: str) -> None:
    """Issue 18: it printed as one line of 750 characters."""
    from tfdaemon.sim.scenario import load_scenario

    lines = demo_output.splitlines()
    assert lines[0].startswith("tfdaemon demo: scenario 'demo'")
    desc = []
    for ln in lines[1:]:
        if not ln.startswith("  "):
            break
        desc.append(ln)
    assert len(desc) > 5 and max(map(len, desc)) <= 72, desc
    assert " ".join(d.strip() for d in desc) == " ".join(
        load_scenario("demo").description.split())
