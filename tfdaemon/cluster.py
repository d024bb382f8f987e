"""Where independent tasks run: in this process, in worker processes, or on a Dask cluster.

``tfdaemon replay LOG...`` and ``tfdaemon evaluate`` split their work into tasks that
share nothing but read-only inputs: one task per log, one per batch of simulated
drives. :func:`run_tasks` runs ``fn(shared, item)`` for every item and returns the
results in the order of the items:

* ``jobs=1``, no scheduler: one after the other, in this process;
* ``jobs=N``: in N worker processes of this machine (:mod:`concurrent.futures`);
* ``scheduler="tcp://HOST:PORT"`` (or the path of a scheduler file): on a Dask
  distributed cluster, one Dask task per item. ``shared`` (the config, the gains, the
  matrix) is scattered to every worker once; the items travel with their tasks.

A task is a deterministic function of its item and ``shared``, so where it ran does not
change its result: a cluster run gives what a local run gives.

What can go wrong, and what the caller sees:

* **A worker dies in mid-task** (killed, out of memory, its machine lost). The scheduler
  hands the task to another worker; nothing is lost. A task whose run has killed
  ``distributed.scheduler.allowed-failures`` workers (Dask's default: 3) is given up:
  :class:`~tfdaemon.errors.TfdError` names it.
* **A task raises** (a log that cannot be read): that is the task's answer, not retried
  (it would fail again); the first such error is raised here as it was raised there.
* **No scheduler answers**, or it has no workers within ``timeout_s``: a TfdError
  naming the address.
* **Workers run other code**: every worker must run the same tfdaemon sources as this
  process (:func:`code_fingerprint`), or a cluster run could differ from a local one; a
  TfdError lists the workers that do not.

The Dask path needs the ``cluster`` extra (``dask[distributed]``); the local paths need
nothing beyond the standard library.
"""

from __future__ import annotations

import hashlib
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from tfdaemon.errors import TfdError

S = TypeVar("S")
T = TypeVar("T")
R = TypeVar("R")

#: what to do when Dask is missing
CLUSTER_EXTRA_HINT = "--scheduler needs Dask distributed: pip install 'tfdaemon[cluster]'"

#: how long to wait for the scheduler to answer, and for its first worker [s]
CONNECT_TIMEOUT_S = 30.0

_fingerprint: str | None = None


def code_fingerprint() -> str:
    """A short SHA-256 of the tfdaemon package's Python sources (path and bytes of every
    ``.py`` file), the same on every machine that runs the same code."""
    global _fingerprint
    if _fingerprint is None:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for p in sorted(root.rglob("*.py")):
            h.update(p.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(p.read_bytes())
        _fingerprint = h.hexdigest()[:16]
    return _fingerprint


def import_distributed() -> Any:
    """The ``distributed`` module, or a TfdError saying which extra to install."""
    try:
        import distributed
    except ImportError as err:
        raise TfdError(f"{CLUSTER_EXTRA_HINT} ({err})") from None
    return distributed


def connect(scheduler: str, *, timeout_s: float | None = None) -> Any:
    """A ``distributed.Client`` of the scheduler at ``scheduler`` (an address such as
    ``tcp://10.0.0.5:8786``, or the path of a scheduler file) that has at least one
    worker, every worker running this process's code. ``timeout_s``: how long to wait
    for each (default :data:`CONNECT_TIMEOUT_S`)."""
    distributed = import_distributed()
    if timeout_s is None:
        timeout_s = CONNECT_TIMEOUT_S
    kw: dict[str, Any] = {"timeout": timeout_s, "set_as_default": False}
    if "://" not in scheduler and Path(scheduler).is_file():
        kw["scheduler_file"] = scheduler
        where: str | None = None
    else:
        where = scheduler
    try:
        client = distributed.Client(where, **kw)
    except (OSError, TimeoutError, ValueError) as err:
        raise TfdError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                       f"{timeout_s:g} s ({err})") from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except (OSError, TimeoutError) as err:
            raise TfdError(f"--scheduler {scheduler}: the scheduler has no worker "
                           f"after {timeout_s:g} s ({err})") from None
        mine = code_fingerprint()
        theirs: dict[str, str] = client.run(code_fingerprint)
        other = sorted(w for w, fp in theirs.items() if fp != mine)
        if other:
            raise TfdError(
                f"--scheduler {scheduler}: {len(other)} of {len(theirs)} workers run other "
                f"tfdaemon code than this one ({mine}): {', '.join(other)}; install the "
                "same tfdaemon on every worker")
    except BaseException:
        client.close()
        raise
    return client


# -- local worker processes --------------------------------------------------------

_SHARED: Any = None


def _set_shared(shared: Any) -> None:
    global _SHARED
    _SHARED = shared


def _call_with_shared(job: tuple[Callable[[Any, Any], Any], Any]) -> Any:
    fn, item = job
    return fn(_SHARED, item)


# -- the one entry point -----------------------------------------------------------


def run_tasks(
    fn: Callable[[S, T], R],
    shared: S,
    items: Sequence[T],
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    name: str = "tfdaemon",
    progress: Callable[[int, int], None] | None = None,
) -> list[R]:
    """``[fn(shared, item) for item in items]``, run where the arguments say (see the
    module docstring). ``fn`` must be a module-level function (it is pickled by name),
    ``shared`` and the items picklable. ``progress(done, total)`` after each result;
    ``name`` prefixes the Dask task keys (what the dashboard shows)."""
    if jobs < 1:
        raise TfdError(f"-j must be >= 1, got {jobs}")
    total = len(items)
    out: list[R] = []
    if scheduler is not None:
        return _run_on_cluster(fn, shared, items, scheduler, name, progress)
    if jobs > 1 and total > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, total), initializer=_set_shared,
                                 initargs=(shared,)) as ex:
            for r in ex.map(_call_with_shared, [(fn, it) for it in items]):
                out.append(r)
                if progress:
                    progress(len(out), total)
        return out
    for it in items:
        out.append(fn(shared, it))
        if progress:
            progress(len(out), total)
    return out


def _run_on_cluster(
    fn: Callable[[S, T], R],
    shared: S,
    items: Sequence[T],
    scheduler: str,
    name: str,
    progress: Callable[[int, int], None] | None,
) -> list[R]:
    distributed = import_distributed()
    client = connect(scheduler)
    try:
        run_id = uuid.uuid4().hex[:8]
        total = len(items)
        # replicated on every worker, so that losing one loses no input
        # (in a list: one object, not a scatter of each element of a tuple)
        [shared_f] = client.scatter([shared], broadcast=True, hash=False)
        keys = [f"{name}-{run_id}-{i}" for i in range(total)]
        futures = client.map(fn, [shared_f] * total, list(items), key=keys, pure=False)
        done = 0
        for f in distributed.as_completed(futures, loop=client.loop):
            if f.status == "error":
                err = f.exception()
                if isinstance(err, distributed.KilledWorker):
                    raise TfdError(f"--scheduler {scheduler}: task {f.key} was given up after "
                                   f"it killed its workers ({err})") from None
                raise err
            done += 1
            if progress:
                progress(done, total)
        return list(client.gather(futures))
    finally:
        client.close()
