"""The package's imports point one way: cli (and the plot and Parquet outputs) -> sim ->
daemon/replay -> pipeline -> canio/logio -> config -> core.

Every ``import`` of a ``tfdaemon`` module is read from the source with :mod:`ast`, lazy
imports inside functions and ``TYPE_CHECKING`` imports included (they are still a
dependency a reader must follow). A module may import from its own layer or a lower one,
and the module graph has no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "tfdaemon"

#: Lowest first. A module's layer is that of the longest prefix listed here.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("tfdaemon", "tfdaemon._pure", "tfdaemon.errors"),
    ("tfdaemon.core",),
    ("tfdaemon.config", "tfdaemon.statefile", "tfdaemon.sdnotify"),
    ("tfdaemon.canio", "tfdaemon.logio"),
    ("tfdaemon.pipeline", "tfdaemon.metrics", "tfdaemon.app"),
    ("tfdaemon.daemon", "tfdaemon.replay", "tfdaemon.calibrate", "tfdaemon.suggest",
     "tfdaemon.cluster"),
    ("tfdaemon.sim",),
    ("tfdaemon.plot", "tfdaemon.parquet", "tfdaemon.cli", "tfdaemon.__main__"),
)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _layer(mod: str) -> int:
    best, best_len = -1, -1
    for i, names in enumerate(LAYERS):
        for n in names:
            if (mod == n or mod.startswith(n + ".")) and len(n) > best_len:
                best, best_len = i, len(n)
    assert best >= 0, f"{mod} is in no layer: add it to LAYERS"
    return best


def _imports(path: Path, mod: str) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("tfdaemon"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            if not target.startswith("tfdaemon"):
                continue
            out.add(target)
            # ``from tfdaemon.sim import profiles``: the submodule is the dependency
            for a in node.names:
                sub = f"{target}.{a.name}"
                if (PKG.parent / Path(*sub.split("."))).with_suffix(".py").exists():
                    out.add(sub)
    out.discard(mod)
    return out


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p, _module_name(p)) for p in PKG.rglob("*.py")}


def test_imports_point_down_the_layers() -> None:
    up = []
    for mod, deps in sorted(_graph().items()):
        for dep in sorted(deps):
            if dep == "tfdaemon":  # the package's face (version), layer 0
                continue
            if _layer(dep) > _layer(mod):
                up.append(f"{mod} (layer {_layer(mod)}) imports {dep} (layer {_layer(dep)})")
    assert not up, "imports that point up:\n" + "\n".join(up)


def test_no_import_cycle() -> None:
    graph = _graph()
    # a package's modules depend on its __init__ only through Python, not through code
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if d not in graph or d == "tfdaemon":
                continue
            if state.get(d) == 1:
                cycles.append([*stack[stack.index(d):], d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_daemon_never_loads_the_test_bench() -> None:
    """What runs on the box (the daemon's and replay's modules) does not import tfdaemon.sim."""
    graph = _graph()
    seen: set[str] = set()
    todo = ["tfdaemon.daemon", "tfdaemon.replay", "tfdaemon.cli.run"]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(d for d in graph.get(m, ()) if d in graph)
    assert not [m for m in seen if m.startswith("tfdaemon.sim")], sorted(seen)
