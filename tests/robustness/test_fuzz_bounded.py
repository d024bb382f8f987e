"""Bounded runs of the coverage-guided fuzzers (atheris/libFuzzer), 20 s each:
tests/fuzz/fuzz_codec.py (Codec.decode) and tests/fuzz/fuzz_logio.py (the log readers).

A run passes when libFuzzer ends normally (exit 0) without a crash report. Crash inputs
land in the test's tmp directory (-artifact_prefix) and are named in the failure.
atheris is not in the ``test`` extra: without it these tests skip, except with
``CI=true``, where a missing fuzzer is a failure (add ``atheris`` to the test extra).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HARNESSES = ["fuzz_codec.py", "fuzz_logio.py"]
SECONDS = int(os.environ.get("TFD_FUZZ_SECONDS", "20"))


def _need_atheris() -> None:
    if importlib.util.find_spec("atheris") is None:
        msg = "atheris is not installed (pip install atheris; not in tfdaemon[test])"
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true: {msg}")
        pytest.skip(msg)


@pytest.mark.timeout(SECONDS * 3 + 60)
@pytest.mark.parametrize("harness", HARNESSES)
def test_fuzzer_finds_nothing_in_bounded_run(harness, tmp_path) -> None:
    _need_atheris()
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(
        [sys.executable, str(REPO / "tests" / "fuzz" / harness), f"-max_total_time={SECONDS}",
         "-rss_limit_mb=1024", f"-artifact_prefix={tmp_path}/", "-print_final_stats=1"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=SECONDS * 3 + 30,
    )
    tail = proc.stderr[-4000:]
    crashes = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(
        ("crash-", "leak-", "timeout-", "oom-")))
    assert proc.returncode == 0 and not crashes, f"{harness}: rc={proc.returncode} " \
        f"artifacts={crashes}\n{tail}"
    assert "Uncaught Python exception" not in proc.stderr
    assert "Done " in proc.stderr, tail
