"""Build hook: compile the hot path ahead of time with mypyc (pyproject.toml holds the rest).

The modules listed in ``COMPILED`` are ordinary, fully typed Python; mypyc turns the
same source into C extension modules (unboxed float arithmetic, native calls
between them). It is an ahead-of-time build: nothing is generated at run time, so
the systemd unit's MemoryDenyWriteExecute=yes holds. Set ``TFDAEMON_PURE=1`` while
installing to skip it (the package then runs interpreted, same results, slower);
set it at run time to load the interpreted source even where the build exists
(see tfdaemon/_pure.py; the benchmarks use that as their baseline). Where the build
cannot run (no C compiler, a type error) the install goes on interpreted, with a
warning; ``tfdaemon --version`` and the ``tfdaemon_build_info`` metric tell which.
"""

from __future__ import annotations

import os
import sys

from setuptools import setup

COMPILED = [
    "tfdaemon/core/observer.py",
    "tfdaemon/core/rules.py",
    "tfdaemon/core/engine.py",
    "tfdaemon/core/types.py",
    "tfdaemon/canio/checksums.py",
    "tfdaemon/canio/codec.py",
    "tfdaemon/logio/frame.py",
    "tfdaemon/logio/candump.py",
    "tfdaemon/pipeline.py",
    "tfdaemon/replay.py",
]


def ext_modules() -> list:
    if os.environ.get("TFDAEMON_PURE") == "1":
        return []
    try:
        from mypyc.build import mypycify

        # --ignore-missing-imports: the build environment need not hold numpy or the
        # yaml stubs (what the compiled modules take from them is Any to mypyc);
        # --follow-imports=silent: only the compiled modules' own typing can fail it.
        exts = mypycify(
            ["--ignore-missing-imports", "--follow-imports=silent", *COMPILED],
            opt_level="3",
            debug_level="0",
            group_name="tfdaemon._native",
        )
    except (Exception, SystemExit) as exc:  # mypy reports a type error by exiting
        print(f"tfdaemon: mypyc build skipped, installing interpreted: {exc}", file=sys.stderr)
        return []
    for ext in exts:
        ext.optional = True  # no C compiler: a working, slower, interpreted install
    return exts


setup(ext_modules=ext_modules())
