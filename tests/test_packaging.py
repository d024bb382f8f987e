"""The sdist and the wheel carry what an installed tfdaemon needs.

``python -m build`` (sdist, then the wheel from that sdist, as a release build does) runs
on a copy of the work tree, so the test neither writes build/ or *.egg-info into the
checkout nor races another build there. Checked:

* the build is the compiled one (setup.py's mypyc build, issue 18): the wheel is tagged for
  this Python and platform and carries ``tfdaemon/_native__mypyc*.so`` and one extension per
  module of setup.py's ``COMPILED``, and the installed ``tfdaemon --version`` (from the wheel
  and from ``pip install`` of the source tree) says "compiled build"; with
  ``TFDAEMON_PURE=1`` the sdist builds the interpreted, pure-Python wheel instead, and
  without it a C compiler that fails fails the build and says to set ``TFDAEMON_PURE=1``;
* the wheel has every module of the package, the scenario library as package data
  (``tfdaemon/sim/scenarios/*.yaml`` + README.md), and the data files under
  ``<prefix>/share/tfdaemon/``: the default DBC (``dbc/tfdaemon.dbc``), the default config
  (``config/tfdaemon.yaml``), the alert rules, the dashboard and the systemd units;
* the sdist has README.md, pyproject.toml, MANIFEST.in, dbc/, config/, systemd/, the
  package with its scenarios, and the tests, and nothing compiled (no .so, no build/);
* ``pip install`` of the source tree into a fresh venv gives a working install: the data
  files are found through ``importlib.metadata`` (the way the daemon should find them),
  ``tfdaemon check-config`` accepts the installed default config with its installed DBC,
  and ``tfdaemon simulate --list`` lists the installed scenarios.

An inherited ``TFDAEMON_PURE=1`` (the suite's interpreted run) is dropped from the builds'
and the installed CLI's environments, so they check the compiled build all the same.

The build uses the running interpreter's setuptools when it satisfies
``[build-system] requires`` (``--no-isolation``: fast, offline), else an isolated build
environment from PyPI. Without the ``build`` package it is installed into a temporary
directory. When neither works (offline and nothing installed) the tests skip, except
with CI=true where they fail.
"""

from __future__ import annotations

import ast
import fnmatch
import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

import tfdaemon

REPO = Path(__file__).resolve().parent.parent
IN_CI = os.environ.get("CI", "").lower() == "true"
NAME = "tfdaemon"
VERSION = tfdaemon.__version__
DATA = f"{NAME}-{VERSION}.data/data/share/tfdaemon"

pytestmark = pytest.mark.slow  # a compiled build takes 1-2 min (mypyc, then gcc)

#: Not copied into the build tree: VCS, virtualenvs, caches, earlier build output, and the
#: checkout's in-place extensions (a clean clone has none; the build must make its own).
_IGNORE = shutil.ignore_patterns(
    ".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", "*.pyc",
    ".pytest_cache", ".mypy_cache", ".ruff_cache", ".hypothesis", ".benchmarks", "out",
    "*.so",
)

#: The extension modules' file name suffix here, e.g. ``.cpython-311-x86_64-linux-gnu.so``.
EXT_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX")
_PY = f"cp{sys.version_info.major}{sys.version_info.minor}"
#: The compiled wheel's tag: this CPython and this platform (setuptools' bdist_wheel).
WHEEL_TAG = "-".join([
    _PY, _PY + ("t" if sysconfig.get_config_var("Py_GIL_DISABLED") else ""),
    sysconfig.get_platform().replace("-", "_").replace(".", "_"),
])


def _compiled() -> list[str]:
    """setup.py's ``COMPILED``: the modules mypyc compiles (paths like tfdaemon/pipeline.py)."""
    for node in ast.parse((REPO / "setup.py").read_text()).body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "COMPILED":
            return list(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no COMPILED list")


def _clean_env(**extra: str) -> dict[str, str]:
    """This environment without TFDAEMON_PURE (nor PYTHONPATH/PYTHONHOME), plus ``extra``."""
    drop = ("TFDAEMON_PURE", "PYTHONPATH", "PYTHONHOME")
    return {k: v for k, v in os.environ.items() if k not in drop} | {
        "PIP_DISABLE_PIP_VERSION_CHECK": "1", **extra}


def _skip_or_fail(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: this check must run, so it fails instead of skipping)")
    pytest.skip(reason)


def _run(cmd: list[str], timeout: float = 600, **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def _skip_if_offline(r: subprocess.CompletedProcess[str], what: str) -> None:
    """Skip (fail with CI=true) when ``r`` failed because PyPI could not be reached."""
    out = r.stdout + r.stderr
    if r.returncode != 0 and ("Could not find a version" in out or "NewConnectionError" in out):
        _skip_or_fail(f"{what} needs PyPI for the build requirements: {out.strip()[-800:]}")


@dataclass
class Built:
    src: Path
    wheel: Path
    sdist: Path
    isolated: bool


def _build_env(tmp: Path) -> dict[str, str]:
    """Environment in which ``python -m build`` works (installing `build` if needed)."""
    env = {k: v for k, v in os.environ.items() if k != "TFDAEMON_PURE"}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    if _run([sys.executable, "-c", "import build"]).returncode == 0:
        return env
    tool = tmp / "buildtool"
    r = _run([sys.executable, "-m", "pip", "install", "-q", "--target", str(tool), "build"])
    if r.returncode != 0:
        _skip_or_fail("the `build` package is not installed and `pip install build` failed "
                      f"(no PyPI?): {r.stderr.strip()[-500:]}")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tool), env.get("PYTHONPATH")]))
    return env


#: Exit status 1 if the interpreter lacks a [build-system] requirement of the project.
_REQS_UNMET = (
    "import sys, build\n"
    "reqs = build.ProjectBuilder(sys.argv[1]).build_system_requires\n"
    "sys.exit(any(next(iter(build.check_dependency(r)), None) for r in reqs))\n"
)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    tmp = tmp_path_factory.mktemp("pkg")
    src = tmp / "src"
    shutil.copytree(REPO, src, ignore=_IGNORE, symlinks=True)
    out = tmp / "dist"
    env = _build_env(tmp)
    cmd = [sys.executable, "-m", "build", "--outdir", str(out), str(src)]
    # --no-isolation only when this interpreter meets [build-system] requires.
    isolated = _run([sys.executable, "-c", _REQS_UNMET, str(src)], env=env).returncode != 0
    r = _run(cmd if isolated else [*cmd[:3], "--no-isolation", *cmd[3:]], env=env)
    if isolated:
        _skip_if_offline(r, "the isolated build")
    assert r.returncode == 0, f"python -m build failed:\n{r.stdout}\n{r.stderr}"
    wheels = list(out.glob("*.whl"))
    sdists = list(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, sorted(p.name for p in out.iterdir())
    return Built(src, wheels[0], sdists[0], isolated)


def _pip_wheel_from_sdist(built: Built, tmp: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """``pip wheel -q`` of the unpacked sdist (a box's build from the sdist) into
    ``tmp/wheels``, with ``env`` added. Unpacked: pip caches a wheel it builds from an
    archive (by the archive's path), so a second test would get the first one's wheel."""
    with tarfile.open(built.sdist) as t:
        t.extractall(tmp / "sdist", **({"filter": "data"} if hasattr(tarfile, "data_filter")
                                       else {}))
    (src,) = (tmp / "sdist").iterdir()
    r = _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "wheels"),
              str(src)], env=_clean_env(**env))
    _skip_if_offline(r, "pip's isolated build")
    return r


def _repo_files(pattern: str) -> set[str]:
    return {p.relative_to(REPO).as_posix() for p in REPO.glob(pattern) if p.is_file()}


def _wheel_is_pure(wheel: Path) -> bool:
    meta = zipfile.ZipFile(wheel).read(f"{NAME}-{VERSION}.dist-info/WHEEL").decode()
    assert "Root-Is-Purelib: " in meta, meta
    return "Root-Is-Purelib: true" in meta


def test_wheel_name(built: Built) -> None:
    """The compiled wheel: for this Python and platform only (systemd/README.md says so)."""
    assert built.wheel.name == f"{NAME}-{VERSION}-{WHEEL_TAG}.whl"
    assert not _wheel_is_pure(built.wheel)


def test_wheel_carries_the_compiled_hot_path(built: Built) -> None:
    """The group's library and one extension per COMPILED module, next to its source."""
    names = set(zipfile.ZipFile(built.wheel).namelist())
    want = {f"{NAME}/_native__mypyc{EXT_SUFFIX}"} | {
        src.removesuffix(".py") + EXT_SUFFIX for src in _compiled()}
    assert len(want) == len(_compiled()) + 1
    assert want <= names, f"not in the wheel: {sorted(want - names)}"
    assert set(_compiled()) <= names  # the sources stay (TFDAEMON_PURE=1)
    extensions = {n for n in names if n.endswith(".so")}
    assert extensions == want, f"unexpected extensions: {sorted(extensions - want)}"


def test_wheel_carries_the_package_and_scenarios(built: Built) -> None:
    names = set(zipfile.ZipFile(built.wheel).namelist())
    modules = {f for f in _repo_files("tfdaemon/**/*.py") if "__pycache__" not in f}
    assert modules and modules <= names, f"modules missing: {sorted(modules - names)}"
    scenarios = _repo_files("tfdaemon/sim/scenarios/*.yaml")
    assert "tfdaemon/sim/scenarios/demo.yaml" in scenarios
    assert scenarios | {"tfdaemon/sim/scenarios/README.md", "tfdaemon/py.typed"} <= names, (
        sorted(scenarios - names))
    assert not any(n.endswith((".pyc", ".pyo")) or "__pycache__" in n for n in names)
    # The data files are not also dumped into site-packages as stray top-level dirs.
    tops = {n.split("/", 1)[0] for n in names}
    assert tops == {NAME, f"{NAME}-{VERSION}.data", f"{NAME}-{VERSION}.dist-info"}, tops


def test_wheel_carries_dbc_config_and_deployment_files(built: Built) -> None:
    z = zipfile.ZipFile(built.wheel)
    names = set(z.namelist())
    # Default DBC and config, byte for byte.
    for rel in ("dbc/tfdaemon.dbc", "config/tfdaemon.yaml"):
        assert f"{DATA}/{rel}" in names, rel
        assert z.read(f"{DATA}/{rel}") == (REPO / rel).read_bytes(), rel
    # Every DBC, config, observability and systemd file of the tree, by glob (not a list).
    wanted = (_repo_files("dbc/*.dbc") | _repo_files("config/*.yaml")
              | _repo_files("config/prometheus/*.yml") | _repo_files("config/prometheus/*.md")
              | _repo_files("config/grafana/*.json") | _repo_files("systemd/*.service")
              | _repo_files("systemd/*.network") | _repo_files("systemd/*.netdev")
              | _repo_files("systemd/*.conf") | {"systemd/README.md"})
    assert {"config/prometheus/tfdaemon-alerts.yml", "config/grafana/tfdaemon-dashboard.json",
            "systemd/tfdaemon.service"} <= wanted
    missing = sorted(rel for rel in wanted if f"{DATA}/{rel}" not in names)
    assert not missing, f"not in the wheel's share/tfdaemon: {missing}"
    # The shipped config's relative DBC path still points at the shipped DBC.
    cfg = yaml.safe_load(z.read(f"{DATA}/config/tfdaemon.yaml"))
    dbc = os.path.normpath(f"{DATA}/config/{cfg['dbc']}").replace(os.sep, "/")
    assert dbc in names, f"config/tfdaemon.yaml's dbc ({cfg['dbc']}) is not shipped at {dbc}"


def test_sdist_contents(built: Built) -> None:
    with tarfile.open(built.sdist) as t:
        members = t.getnames()
    root = f"{NAME}-{VERSION}/"
    assert all(m == root.rstrip("/") or m.startswith(root) for m in members)
    names = {m[len(root):] for m in members if m.startswith(root)}
    for rel in ("README.md", "pyproject.toml", "MANIFEST.in", "PKG-INFO",
                "dbc/tfdaemon.dbc", "config/tfdaemon.yaml",
                "config/prometheus/tfdaemon-alerts.yml", "config/grafana/tfdaemon-dashboard.json",
                "systemd/tfdaemon.service", "systemd/README.md",
                "tfdaemon/__init__.py", "tfdaemon/sim/scenarios/README.md",
                "tfdaemon/sim/scenarios/demo.yaml", "tests/test_packaging.py"):
        assert rel in names, f"sdist lacks {rel}"
    for d in ("dbc", "config", "systemd", "tests"):
        assert set(_tracked(d)) <= names, (d, sorted(set(_tracked(d)) - names))
    bad = [n for n in names if fnmatch.fnmatch(n, "*.py[co]") or "__pycache__" in n
           or n.endswith(".so") or n.startswith((".git/", ".venv/", "build/"))]
    assert not bad, bad


def _tracked(directory: str) -> list[str]:
    """Files git tracks under ``directory`` (empty when the tree is no git checkout)."""
    r = _run(["git", "-C", str(REPO), "ls-files", "--", directory], timeout=30)
    if r.returncode != 0:
        return []
    return [f for f in r.stdout.splitlines() if (REPO / f).is_file()]


#: Run inside the installed venv: where the data files are, found the way the daemon should.
PROBE = r"""
import importlib.metadata as md, importlib.resources as res, json, sys
import tfdaemon
dist = md.distribution("tfdaemon")
def find(suffix):
    hits = [str(f.locate()) for f in dist.files if f.as_posix().endswith(suffix)]
    return hits[0] if len(hits) == 1 else hits
print(json.dumps({
    "package": tfdaemon.__file__,
    "prefix": sys.prefix,
    "dbc": find("share/tfdaemon/dbc/tfdaemon.dbc"),
    "config": find("share/tfdaemon/config/tfdaemon.yaml"),
    "alerts": find("share/tfdaemon/config/prometheus/tfdaemon-alerts.yml"),
    "scenarios": sorted(p.name for p in res.files("tfdaemon.sim").joinpath("scenarios").iterdir()),
}))
"""


def _venv_with(venv: Path, target: Path, **build_env: str) -> Path:
    """A fresh venv at ``venv`` with ``pip install --no-deps target`` (a wheel or a source
    tree, built by pip with ``build_env`` added); returns its python."""
    r = _run([sys.executable, "-m", "venv", str(venv)])
    assert r.returncode == 0, r.stderr
    py = venv / "bin" / "python"
    r = _run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(target)],
             env=_clean_env(**build_env))
    _skip_if_offline(r, "pip's isolated build")
    assert r.returncode == 0, f"pip install {target.name} failed:\n{r.stdout}\n{r.stderr}"
    # Runtime dependencies: borrow this interpreter's (a .pth adds its site dirs after the
    # venv's own, so the installed tfdaemon is the one imported, not the checkout).
    site_dirs = [d for d in (*site.getsitepackages(), site.getusersitepackages())
                 if Path(d).is_dir()]
    (pth,) = (venv / "lib").glob("python3*/site-packages")
    (pth / "_borrowed_deps.pth").write_text("\n".join(site_dirs) + "\n")
    return py


def _version(venv: Path, cwd: Path) -> str:
    """The installed ``tfdaemon --version`` (run without TFDAEMON_PURE: the build says)."""
    r = _run([str(venv / "bin" / "tfdaemon"), "--version"], cwd=cwd, env=_clean_env(),
             timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_pip_install_gives_a_working_install(built: Built, tmp_path: Path) -> None:
    venv = tmp_path / "venv"
    # `pip install .` from the (copied) source tree, as the README's install does.
    py = _venv_with(venv, built.src)
    assert _version(venv, tmp_path) == f"{NAME} {VERSION} (compiled build)"

    env = _clean_env()
    r = _run([str(py), "-c", PROBE], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    prefix = Path(info["prefix"]).resolve()
    assert prefix == venv.resolve()
    assert Path(info["package"]).resolve().is_relative_to(prefix), info["package"]
    share = prefix / "share" / "tfdaemon"
    assert Path(info["dbc"]).resolve() == share / "dbc" / "tfdaemon.dbc"
    assert Path(info["config"]).resolve() == share / "config" / "tfdaemon.yaml"
    assert Path(info["alerts"]).resolve() == share / "config" / "prometheus" / "tfdaemon-alerts.yml"
    assert (share / "dbc" / "tfdaemon.dbc").read_bytes() == (REPO / "dbc/tfdaemon.dbc").read_bytes()
    want = sorted(p.name for p in (REPO / "tfdaemon" / "sim" / "scenarios").iterdir() if p.is_file()
                  and p.suffix in (".yaml", ".md"))
    assert info["scenarios"] == want

    cli = venv / "bin" / "tfdaemon"
    r = _run([str(cli), "check-config", "-c", info["config"]], cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 0, f"installed default config rejected:\n{r.stdout}\n{r.stderr}"
    if not Path("/etc/tfdaemon/tfdaemon.yaml").exists():
        # without -c: no checkout, no /etc config -> the copy the install carries
        r = _run([str(cli), "check-config"], cwd=tmp_path, env=env, timeout=120)
        assert r.returncode == 0, f"check-config without -c:\n{r.stdout}\n{r.stderr}"
        assert str(share / "config" / "tfdaemon.yaml") in r.stdout + r.stderr, r.stdout
    r = _run([str(cli), "simulate", "--list"], cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    listed = r.stdout.split()
    for name in (p.removesuffix(".yaml") for p in want if p.endswith(".yaml")):
        assert name in listed, f"scenario {name} not listed by the installed tfdaemon: {r.stdout}"


def test_the_wheel_installs_compiled(built: Built, tmp_path: Path) -> None:
    """The box's route (systemd/README.md): the built wheel into a fresh venv."""
    _venv_with(tmp_path / "venv", built.wheel)
    assert _version(tmp_path / "venv", tmp_path) == f"{NAME} {VERSION} (compiled build)"


def test_tfdaemon_pure_builds_the_interpreted_wheel(built: Built, tmp_path: Path) -> None:
    """TFDAEMON_PURE=1 while building (here: from the sdist): no mypyc, a pure wheel."""
    r = _pip_wheel_from_sdist(built, tmp_path, TFDAEMON_PURE="1")
    assert r.returncode == 0, f"pip wheel failed:\n{r.stdout}\n{r.stderr}"
    (wheel,) = (tmp_path / "wheels").glob("*.whl")
    assert wheel.name == f"{NAME}-{VERSION}-py3-none-any.whl"
    assert _wheel_is_pure(wheel)
    names = zipfile.ZipFile(wheel).namelist()
    assert not [n for n in names if n.endswith(".so")]
    assert set(_compiled()) <= set(names)
    _venv_with(tmp_path / "venv", wheel)
    assert _version(tmp_path / "venv", tmp_path) == f"{NAME} {VERSION} (interpreted build)"


def test_a_failed_compile_fails_the_build_and_says_how(built: Built, tmp_path: Path) -> None:
    """No silent interpreted install (7x the CPU): a C compiler that fails (CC=false) fails
    the build, and pip -q, which hides a successful build's output, shows the hint."""
    r = _pip_wheel_from_sdist(built, tmp_path, CC="false")
    assert r.returncode != 0, "CC=false built a wheel"
    assert not list((tmp_path / "wheels").glob("*.whl"))
    out = r.stdout + r.stderr
    assert "tfdaemon: compiling tfdaemon._native__mypyc failed" in out, out[-3000:]
    assert "set TFDAEMON_PURE=1 to install the interpreted build" in out, out[-3000:]
