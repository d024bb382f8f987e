"""The mypyc build of the hot path (setup.py): present, current, and switchable.

The numbers of the compiled modules are checked against their interpreted source in
tests/core/test_observer.py and tests/system/test_replay_paths.py; this file checks
that the build under test is the one those comparisons assume.
"""

from __future__ import annotations

import ast
import importlib.machinery
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def compiled_sources() -> list[Path]:
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "COMPILED":
            return [REPO / p for p in ast.literal_eval(node.value)]
    raise AssertionError("setup.py has no COMPILED list")


def extension_of(src: Path) -> Path | None:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        so = src.with_name(src.stem + suffix)
        if so.exists():
            return so
    return None


def native_library() -> Path | None:
    """The group's shared library (setup.py group_name): it holds all the compiled code;
    the per-module extensions are stubs that setuptools does not rebuild when unchanged."""
    return extension_of(REPO / "tfdaemon" / "_native__mypyc.py")


pure = os.environ.get("TFDAEMON_PURE") == "1"


@pytest.mark.skipif(pure, reason="TFDAEMON_PURE=1: the suite runs the interpreted source")
def test_every_listed_module_is_built_and_newer_than_its_source() -> None:
    """A stale extension would shadow an edited .py: scripts/setup rebuilds; this catches it."""
    problems = []
    lib = native_library()
    assert lib is not None, "tfdaemon/_native__mypyc.*.so is missing: run ./scripts/setup"
    for src in compiled_sources():
        if extension_of(src) is None:
            problems.append(f"{src.relative_to(REPO)}: not built")
        elif lib.stat().st_mtime < src.stat().st_mtime:
            problems.append(f"{src.relative_to(REPO)}: edited after the build ({lib.name})")
    assert not problems, "run ./scripts/setup (or python setup.py build_ext --inplace): " + (
        "; ".join(problems)
    )


@pytest.mark.skipif(pure, reason="TFDAEMON_PURE=1: the suite runs the interpreted source")
def test_the_hot_path_runs_compiled() -> None:
    import tfdaemon.config  # noqa: F401
    from tfdaemon._pure import build_status, compiled_modules

    assert build_status() == "compiled"
    flags = compiled_modules()
    for src in compiled_sources():
        name = ".".join(src.relative_to(REPO).with_suffix("").parts)
        __import__(name)
        assert compiled_modules()[name], name
    assert not flags["tfdaemon.config"]  # the edges stay plain Python


def test_build_status_checks_every_compiled_module() -> None:
    """``tfdaemon --version`` and ``tfdaemon_build_info`` judge the build on the modules
    setup.py compiles, all of them: a stale build of any shows as ``mixed``."""
    from tfdaemon._pure import HOT_PATH

    names = [".".join(src.relative_to(REPO).with_suffix("").parts) for src in compiled_sources()]
    assert sorted(HOT_PATH) == sorted(names)


def test_tfdaemon_pure_loads_every_module_from_source() -> None:
    code = (
        "import tfdaemon.replay, tfdaemon.daemon\n"
        "from tfdaemon._pure import build_status, compiled_modules\n"
        "assert not any(compiled_modules().values()), compiled_modules()\n"
        "print(build_status())\n"
    )
    env = dict(os.environ, TFDAEMON_PURE="1")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "interpreted"


def test_version_names_the_build() -> None:
    def version(extra: dict[str, str]) -> str:
        env = {k: v for k, v in os.environ.items() if k != "TFDAEMON_PURE"} | extra
        return subprocess.run(
            [sys.executable, "-m", "tfdaemon", "--version"],
            env=env, capture_output=True, text=True, check=True,
        ).stdout.strip()

    import tfdaemon

    assert version({"TFDAEMON_PURE": "1"}) == f"tfdaemon {tfdaemon.__version__} (interpreted build)"
    if native_library() is not None:
        assert version({}) == f"tfdaemon {tfdaemon.__version__} (compiled build)"
