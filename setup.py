"""Build hook: compile the hot path ahead of time with mypyc (pyproject.toml holds the rest).

The modules listed in ``COMPILED`` are ordinary, fully typed Python; mypyc turns the
same source into C extension modules (unboxed float arithmetic, native calls
between them). It is an ahead-of-time build: nothing is generated at run time, so
the systemd unit's MemoryDenyWriteExecute=yes holds. Set ``TFDAEMON_PURE=1`` while
installing to skip it (the package then runs interpreted, same results, about 7x the
CPU); set it at run time to load the interpreted source even where the build exists
(see tfdaemon/_pure.py; the benchmarks use that as their baseline).

Without ``TFDAEMON_PURE=1`` a build that cannot compile (mypyc missing, a type error, no
C compiler, a C error) fails, and says to set ``TFDAEMON_PURE=1`` for an interpreted
install: a box that silently ran interpreted would burn about 7x the CPU, and pip shows
a failed build's output even under ``-q`` (it hides a successful one's).
``tfdaemon --version`` and the ``tfdaemon_build_info`` metric tell which build runs.
"""

from __future__ import annotations

import os

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.dist import Distribution
from setuptools.errors import CCompilerError

COMPILED = [
    "tfdaemon/core/observer.py",
    "tfdaemon/core/rules.py",
    "tfdaemon/core/kinematics.py",
    "tfdaemon/core/engine.py",
    "tfdaemon/core/types.py",
    "tfdaemon/canio/checksums.py",
    "tfdaemon/canio/codec.py",
    "tfdaemon/logio/frame.py",
    "tfdaemon/logio/candump.py",
    "tfdaemon/logio/trc.py",
    "tfdaemon/pipeline.py",
    "tfdaemon/replay.py",
]

PURE = os.environ.get("TFDAEMON_PURE") == "1"
HINT = (
    "set TFDAEMON_PURE=1 to install the interpreted build instead "
    "(same results, about 7x the CPU)"
)

#: Commands that write only metadata or the sdist: they need no extension, so the type
#: check and C generation (10-20 s) are not run for them. pip runs setup.py three times
#: per install (egg_info, dist_info, bdist_wheel); only the last one builds.
NO_BUILD = {"egg_info", "dist_info", "sdist", "check", "clean"}


def ext_modules() -> list[Extension]:
    if PURE:
        return []
    try:
        from mypyc.build import mypycify
    except ImportError as exc:
        raise SystemExit(f"tfdaemon: no mypyc for the hot path ({exc})\ntfdaemon: {HINT}") from None
    try:
        # --ignore-missing-imports: the yaml stubs and the like need not be in the build
        # environment (what the compiled modules take from them is Any to mypyc). numpy
        # must be ([build-system] requires): observer.py reads model.py's numpy-typed
        # StateSpace, whose FloatArray would otherwise be an unresolved, unindexable type.
        # --follow-imports=silent: only the compiled modules' own typing can fail it.
        return mypycify(
            ["--ignore-missing-imports", "--follow-imports=silent", *COMPILED],
            opt_level="3",
            debug_level="0",
            group_name="tfdaemon._native",
        )
    except SystemExit as exc:  # mypyc exits: status 1 after printing mypy's errors, or a text
        why = exc.code if isinstance(exc.code, str) else f"exit status {exc.code}"
        raise SystemExit(f"tfdaemon: the mypyc build failed ({why})\ntfdaemon: {HINT}") from None


class BuildExt(build_ext):
    """build_ext that fails with the TFDAEMON_PURE hint when the C compiler fails."""

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except CCompilerError as exc:  # CompileError, LinkError; a missing gcc too
            msg = f"tfdaemon: compiling {ext.name} failed: {exc}\ntfdaemon: {HINT}"
            raise SystemExit(msg) from None


class LazyExtDistribution(Distribution):
    """Runs mypyc once the commands are known, and only for commands that build."""

    def run_commands(self) -> None:
        if set(self.commands) - NO_BUILD:
            self.ext_modules = ext_modules()
        super().run_commands()


setup(distclass=LazyExtDistribution, cmdclass={"build_ext": BuildExt})
