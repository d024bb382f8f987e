"""Replay and evaluate on a Dask distributed cluster (issue 22, item 3).

A real ``dask scheduler`` and real ``dask worker`` processes on loopback (no mock: the
same commands a fleet engineer starts on a cluster, ``--no-nanny`` so that killing a
worker's process kills the worker). Checked against a local run in this process:

* ``tfdaemon replay LOGS --scheduler`` gives the local run's events and summaries, and
  complete Parquet tables;
* a worker killed (SIGKILL) while it replays a log loses no log: the scheduler hands
  its task to the other worker, and the output is still the local run's;
* ``tfdaemon evaluate --scheduler`` gives the local report, drive by drive;
* logs as fsspec URLs (``file://``) replay as their paths;
* a scheduler that does not answer, a log the workers cannot see, workers that run
  other tfdaemon code, and ``-j`` beside ``--scheduler`` are one-line errors.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tfdaemon.cli import main
from tfdaemon.core.types import WHEELS
from tfdaemon.sim.drive import write_drive

from .conftest import write_two_vehicles

IN_CI = os.environ.get("CI", "").lower() == "true"
try:
    import distributed
except ImportError:  # pragma: no cover - the cluster extra is part of scripts/setup
    if IN_CI:
        raise
    pytest.skip("the cluster extra (dask[distributed]) is not installed",
                allow_module_level=True)

pq = pytest.importorskip("pyarrow.parquet", reason="the fleet extra (pyarrow) is not installed")

REPO = Path(__file__).resolve().parents[2]
#: what differs between two runs of the same work: the wall time and speeds
TIMING_KEYS = frozenset({"wall_s", "speed_x_realtime", "sim_wall_s", "replay_wall_s"})


def _dask_cli() -> list[str]:
    exe = Path(sys.executable).parent / "dask"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("dask")
    assert found, "the dask command (dask[distributed]) is not on PATH"
    return [found]


@dataclasses.dataclass
class Cluster:
    """A scheduler and its workers, each a process of its own."""

    address: str
    scheduler: subprocess.Popen[bytes]
    workers: dict[str, subprocess.Popen[bytes]]
    base: Path

    def client(self) -> Any:
        return distributed.Client(self.address, timeout=30, set_as_default=False)

    def add_worker(self, name: str, *extra: str) -> None:
        log = (self.base / f"{name}.log").open("wb")
        self.workers[name] = subprocess.Popen(
            [*_dask_cli(), "worker", self.address, "--name", name, "--nthreads", "1",
             "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", *extra],
            stdout=log, stderr=subprocess.STDOUT, cwd=self.base)

    def wait_for(self, n: int) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=60)

    def stop(self) -> None:
        for p in [*self.workers.values(), self.scheduler]:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def start_cluster(base: Path, workers: int) -> Cluster:
    base.mkdir(parents=True, exist_ok=True)
    sfile = base / "scheduler.json"
    log = (base / "scheduler.log").open("wb")
    sched = subprocess.Popen(
        [*_dask_cli(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(sfile)], stdout=log, stderr=subprocess.STDOUT, cwd=base)
    deadline = time.monotonic() + 60
    while not sfile.exists() or not sfile.read_text().strip():
        if sched.poll() is not None or time.monotonic() > deadline:
            sched.kill()
            raise AssertionError("the dask scheduler wrote no scheduler file:\n"
                                 + (base / "scheduler.log").read_text())
        time.sleep(0.1)
    address = json.loads(sfile.read_text())["address"]
    cl = Cluster(address, sched, {}, base)
    try:
        for i in range(workers):
            cl.add_worker(f"w{i + 1}")
        if workers:
            cl.wait_for(workers)
    except BaseException:
        cl.stop()  # no scheduler or worker outlives a failed start
        raise
    return cl


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    cl = start_cluster(tmp_path_factory.mktemp("dask"), workers=2)
    yield cl
    cl.stop()


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory, drive: Any, cfg: Any) -> list[Path]:
    """Two vehicles: the paper's jump drive (FL raises JUMP_FAULT) and its healthy twin
    (gzipped: a URL keeps the suffix)."""
    return write_two_vehicles(tmp_path_factory.mktemp("cluster-logs"), drive, cfg, ".log.gz")


def _strip(x: Any) -> Any:
    """``x`` without its timing fields (dicts and lists, recursively)."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _lines(text: str) -> list[dict[str, Any]]:
    return [_strip(json.loads(ln)) for ln in text.splitlines() if ln.strip()]


def _replay_json(capsys: pytest.CaptureFixture[str], *args: str) -> list[dict[str, Any]]:
    rc = main(["replay", *args, "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return _lines(out)


def test_a_replay_on_the_cluster_is_the_local_replay(
    cluster: Cluster, logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    local = _replay_json(capsys, *map(str, logs))
    remote = _replay_json(capsys, *map(str, logs), "--scheduler", cluster.address,
                          "--parquet", str(tmp_path / "pq"))
    assert remote == local
    alarms = [(e["wheel"], e["state"]) for e in local if e.get("state") == "JUMP_FAULT"]
    assert alarms == [("FL", "JUMP_FAULT")]  # the events carry the fault
    # the Parquet tables are complete: every event, one summary row per log and wheel
    ev = pq.read_table(tmp_path / "pq" / "events.parquet").to_pylist()
    assert len(ev) == sum(1 for e in local if "state" in e)
    su = pq.read_table(tmp_path / "pq" / "summaries.parquet").to_pylist()
    assert [(r["vehicle"], r["wheel"]) for r in su] == [
        (v, w) for v in ("veh-0042", "veh-0043") for w in WHEELS]
    # the scheduler file is an address too
    by_file = _replay_json(capsys, str(logs[0]), "--scheduler",
                           str(cluster.base / "scheduler.json"))
    assert by_file == _replay_json(capsys, str(logs[0]))


def test_a_log_url_replays_as_its_path(
    cluster: Cluster, logs: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    url = logs[1].as_uri()  # file:///.../veh-0043.2026-12-01.log.gz: the .gz suffix kept
    by_path = _replay_json(capsys, str(logs[1]))
    by_url = _replay_json(capsys, url)
    on_cluster = _replay_json(capsys, url, "--scheduler", cluster.address)
    for run in (by_url, on_cluster):
        assert run[-1]["summary"]["log"] == url
        run[-1]["summary"]["log"] = str(logs[1])
        assert run == by_path
    assert main(["replay", logs[1].parent.as_uri() + "/veh-9999.log"]) != 0
    err = capsys.readouterr().err
    assert "veh-9999.log: no such log" in err and "Traceback" not in err


def test_a_worker_killed_in_mid_run_loses_no_log(
    tmp_path: Path, drive: Any, cfg: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    _, d = drive("city-junctions")
    src = tmp_path / "logs" / "veh-0000.log"
    src.parent.mkdir()
    write_drive(d, cfg, src)
    logs = [src] + [src.with_name(f"veh-{i:04d}.log") for i in range(1, 8)]
    for p in logs[1:]:
        shutil.copyfile(src, p)
    local = _replay_json(capsys, *map(str, logs))
    cl = start_cluster(tmp_path / "dask", workers=2)
    try:
        out = tmp_path / "pq"
        cmd = [sys.executable, "-m", "tfdaemon", "replay", *map(str, logs), "--json",
               "--scheduler", cl.address, "--parquet", str(out)]
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
        with cl.client() as c:
            # the first worker seen replaying a log is killed while it does
            victim = key = None
            deadline = time.monotonic() + 120
            while victim is None:
                assert run.poll() is None, run.communicate()
                assert time.monotonic() < deadline, "no worker ever replayed a log"
                names = {a: w["name"] for a, w in c.scheduler_info()["workers"].items()}
                for addr, keys in c.processing().items():
                    if keys:
                        victim, key = names[addr], keys[0]
                        cl.workers[victim].send_signal(signal.SIGKILL)
                        break
                else:
                    time.sleep(0.01)
            stdout, stderr = run.communicate(timeout=300)
            assert run.returncode == 0, stderr.decode()
            assert cl.workers[victim].wait(timeout=10) == -signal.SIGKILL
            # the scheduler lost the worker, and its task was run again elsewhere
            left = {w["name"] for w in c.scheduler_info()["workers"].values()}
            assert victim not in left and len(left) == 1
            # the scheduler's story of that task: processing, released when its
            # worker was lost, then processed again and done
            story = [t for t in c.story(key) if t[0] == "scheduler"]
            moves = [(t[2], t[3], str(t[5])) for t in story]
            lost = [i for i, (a, b, why) in enumerate(moves)
                    if (a, b) == ("processing", "released") and "worker-cleanup" in why]
            assert lost, moves
            assert ("processing", "memory") in [(a, b) for a, b, _ in moves[lost[0]:]], moves
        assert _lines(stdout.decode()) == local
        su = pq.read_table(out / "summaries.parquet").to_pylist()
        assert sorted({r["vehicle"] for r in su}) == [f"veh-{i:04d}" for i in range(8)]
        assert len(su) == 8 * len(WHEELS)
    finally:
        cl.stop()


def test_an_evaluation_on_the_cluster_is_the_local_evaluation(
    cluster: Cluster, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["evaluate", "--seed", "7", "--jumps", "3", "--limit-jumps", "2", "--shifts", "2",
            "--hours", "0.1", "--free-drive-s", "180", "--batch", "2", "-q", "--json"]
    assert main(args) == 0
    local = json.loads(capsys.readouterr().out)
    assert main([*args, "--scheduler", cluster.address]) == 0
    remote = json.loads(capsys.readouterr().out)
    assert remote["run"]["scheduler"] == cluster.address
    for rep in (local, remote):
        rep.pop("run")
    assert _strip(remote) == _strip(local)
    assert len(local["drives"]) == 7 and len(local["free_drives"]) == 2


def test_what_cannot_run_on_a_cluster_is_one_line(
    cluster: Cluster, logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from tfdaemon import cluster as tc

    def one_line(args: list[str], *say: str) -> None:
        assert main(args) != 0
        out, err = capsys.readouterr()
        assert "Traceback" not in err and out == "", err
        for s in say:
            assert s in err, err

    monkeypatch.setattr(tc, "CONNECT_TIMEOUT_S", 2.0)
    one_line(["replay", str(logs[0]), "--scheduler", "tcp://127.0.0.1:9"],
             "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered within 2 s")
    # the workers check the paths they were given
    one_line(["replay", str(tmp_path / "veh-1.log"), "--scheduler", cluster.address],
             f"{tmp_path / 'veh-1.log'}: no such log file")
    one_line(["replay", str(logs[0]), "-j", "2", "--scheduler", cluster.address],
             "-j and --scheduler")
    one_line(["evaluate", "-j", "2", "--scheduler", cluster.address], "-j and --scheduler")


def test_workers_that_run_other_code_are_refused(
    tmp_path: Path, logs: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    # a worker of another tfdaemon, simulated: a preload changes its code fingerprint
    pre = tmp_path / "other_tfdaemon.py"
    pre.write_text("import tfdaemon.cluster as c\nc._fingerprint = '0123456789abcdef'\n")
    cl = start_cluster(tmp_path / "dask", workers=0)
    try:
        cl.add_worker("old", "--preload", str(pre))
        cl.wait_for(1)
        assert main(["replay", str(logs[0]), "--scheduler", cl.address]) != 0
        out, err = capsys.readouterr()
        assert "1 of 1 workers run other tfdaemon code than this one" in err, err
        assert "Traceback" not in err and out == ""
    finally:
        cl.stop()
