"""``TFDAEMON_PURE=1``: run the interpreted source even where the mypyc build exists.

setup.py compiles the hot path (observer, rules, kinematics, engine, codec, candump and TRC
parsers, pipeline, replay) ahead of time into C extension modules that sit next to their
``.py`` source; Python's import system prefers the extension. With
``TFDAEMON_PURE=1`` in the environment this finder, installed first on
``sys.meta_path`` by ``tfdaemon/__init__.py``, loads the ``.py`` source of every
``tfdaemon`` module instead. Results are the same (the tests compare both); the
benchmarks use it as their interpreted baseline.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Sequence
from types import ModuleType


class _SourceFirst(importlib.abc.MetaPathFinder):
    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        if not fullname.startswith("tfdaemon.") or path is None:
            return None
        leaf = fullname.rpartition(".")[2]
        for d in path:
            src = os.path.join(d, leaf + ".py")
            if os.path.isfile(src):
                return importlib.util.spec_from_file_location(fullname, src)
        return None


def install() -> None:
    if not any(isinstance(f, _SourceFirst) for f in sys.meta_path):
        sys.meta_path.insert(0, _SourceFirst())


def compiled_modules() -> dict[str, bool]:
    """Every loaded ``tfdaemon`` module: True where it runs compiled (an extension)."""
    out = {}
    for name, mod in sorted(sys.modules.items()):
        if name == "tfdaemon" or name.startswith("tfdaemon."):
            f = getattr(mod, "__file__", None) or ""
            out[name] = f.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))
    return out


def interpreted_module(name: str) -> ModuleType:
    """A fresh copy of module ``name`` executed from its ``.py`` source (interpreted).

    Registered as ``<package>._source_<leaf>`` so it does not replace the module in
    use; its relative imports resolve to the package's modules as loaded. The tests
    compare it with the built module, the benchmarks use it as the baseline.
    """
    from tfdaemon import PACKAGE_DIR

    importlib.import_module(name)  # its package and imports are loaded the usual way
    parts = name.split(".")
    if parts[0] != "tfdaemon" or len(parts) < 2:
        raise ImportError(f"{name} is not a tfdaemon module")
    src = os.path.join(PACKAGE_DIR, *parts[1:-1], parts[-1] + ".py")
    package, _, leaf = name.rpartition(".")
    alias = f"{package}._source_{leaf}"
    spec = importlib.util.spec_from_file_location(alias, src)
    if spec is None or spec.loader is None:
        raise ImportError(f"no source for {name} at {src}")
    copy = importlib.util.module_from_spec(spec)
    sys.modules[alias] = copy  # dataclasses look their module up while it executes
    spec.loader.exec_module(copy)
    return copy


#: The modules setup.py compiles (its ``COMPILED``; tests/test_build.py checks the two
#: lists agree).
HOT_PATH: tuple[str, ...] = (
    "tfdaemon.core.observer", "tfdaemon.core.rules", "tfdaemon.core.kinematics",
    "tfdaemon.core.engine", "tfdaemon.core.types", "tfdaemon.canio.checksums",
    "tfdaemon.canio.codec",
    "tfdaemon.logio.frame", "tfdaemon.logio.candump", "tfdaemon.logio.trc", "tfdaemon.pipeline",
    "tfdaemon.replay",
)


def build_status() -> str:
    """``compiled`` when every module of the hot path (:data:`HOT_PATH`) runs compiled,
    ``interpreted`` when none does, else ``mixed`` (a partial or stale build)."""
    for name in HOT_PATH:
        importlib.import_module(name)
    flags = compiled_modules()
    states = {flags[n] for n in HOT_PATH}
    if states == {True}:
        return "compiled"
    return "interpreted" if states == {False} else "mixed"
