"""The documentation agrees with the code.

* ``docs/configuration.md`` documents exactly the keys the config schema accepts. The
  accepted keys are read from the checker itself: :func:`tfdaemon.config.parse_config`
  runs on a config that takes every branch of the schema, and every call of
  ``_Checker.mapping`` (the one place that says which keys a mapping may hold) is
  recorded with its key path and allowed keys. The test also fails when a
  ``mapping(...)`` call in ``tfdaemon/config.py`` was not reached (a new section or
  branch: extend :func:`_full_config`), so the enumeration cannot go stale silently.
* README.md stays a user's page: at most 25,000 bytes.
* Every relative link in README.md and docs/*.md points to a file of the repository,
  every repository path written in backticks exists, and every ``tfdaemon.x.y`` name in
  backticks imports.
* README.md names every metric ``tfdaemon/metrics.py`` exports.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import importlib
import re
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from tfdaemon import config as config_mod
from tfdaemon.core.types import WHEELS

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))
CONFIG_DOC = REPO / "docs" / "configuration.md"
README_MAX_BYTES = 25_000

KeyPath = tuple[Any, ...]


# --------------------------------------------------------------------------
# The configuration keys
# --------------------------------------------------------------------------


def _full_config() -> dict[str, Any]:
    """config/tfdaemon.yaml plus the branches it does not take: shared torque
    sources beside the per-wheel entries, given observer gains, a bus bit rate."""
    data = yaml.safe_load((REPO / "config" / "tfdaemon.yaml").read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    data["bus"]["bitrate"] = 500000
    data["signals"]["torque"]["sources"] = [
        {"message": "WHEEL_TORQUES_F", "signal": "WHEEL_TORQUE_FL", "gain": 1.0, "wheels": ["RL"],
         "percent_of_nm": 300.0,
         # (any signal will do for the schema: an engine speed in a real DBC)
         "ratio": {"message": "WHEEL_TORQUES_F", "signal": "WHEEL_TORQUE_FR", "unit": "rpm"}}
    ]
    data["observer"]["gains"] = {
        "L": [0.0, 0.0, 0.0],
        "P": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        "gamma2": 1.0,
    }
    data["alarm"]["dbc"] = "../dbc/tfdaemon.dbc"
    return data


def _mapping_call_sites() -> list[tuple[int, int]]:
    """Line ranges of every ``<checker>.mapping(...)`` call in tfdaemon/config.py."""
    tree = ast.parse(Path(config_mod.__file__).read_text(encoding="utf-8"))
    return sorted(
        (n.lineno, n.end_lineno or n.lineno)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        and isinstance(n.func, ast.Attribute)
        and n.func.attr == "mapping"
    )


def _normalise(path: KeyPath, allowed_at: dict[KeyPath, tuple[str, ...]]) -> str:
    """``("signals", "speed", "FL", "unit")`` -> ``signals.speed.<wheel>.unit``; list
    indices become ``[]``, names no schema lists (message names) ``<message>``."""
    out = ""
    for i, part in enumerate(path):
        parent = tuple(path[:i])
        if isinstance(part, int):
            out += "[]"
            continue
        if part in WHEELS:
            name = "<wheel>"
        elif parent in allowed_at and part in allowed_at[parent]:
            name = part
        else:
            name = "<message>"
        out += f".{name}" if out else name
    return out


def accepted_keys(monkeypatch: pytest.MonkeyPatch) -> set[str]:
    """Every key path the config schema accepts, placeholders for wheels and messages."""
    calls: list[tuple[int, KeyPath, tuple[str, ...]]] = []
    original = config_mod._Checker.mapping

    def recording(self: Any, value: Any, path: KeyPath, allowed: Any, **kw: Any) -> Any:
        allowed = tuple(allowed)
        caller = sys._getframe(1)
        if caller.f_code.co_filename == config_mod.__file__:
            calls.append((caller.f_lineno, tuple(path), allowed))
        return original(self, value, path, allowed, **kw)

    monkeypatch.setattr(config_mod._Checker, "mapping", recording)
    text = yaml.safe_dump(_full_config(), sort_keys=False)
    config_mod.parse_config(text, base_dir=REPO / "config")

    missed = [
        (a, b) for a, b in _mapping_call_sites() if not any(a <= ln <= b for ln, _, _ in calls)
    ]
    assert not missed, (
        f"mapping() calls at tfdaemon/config.py lines {missed} were not reached: "
        "extend _full_config() so that the key enumeration covers them"
    )
    allowed_at = {path: allowed for _, path, allowed in calls}
    return {
        _normalise((*path, key), allowed_at) for _, path, allowed in calls for key in allowed
    }


def documented_keys() -> list[str]:
    """The first cell of every table row of docs/configuration.md that is a key."""
    keys = []
    for line in CONFIG_DOC.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\|\s*`([^`]+)`\s*\|", line)
        if m:
            keys.append(m.group(1))
    return keys


def test_configuration_doc_lists_exactly_the_schema_keys(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    schema = accepted_keys(monkeypatch)
    doc = documented_keys()
    dupes = sorted({k for k in doc if doc.count(k) > 1})
    assert not dupes, f"documented twice in docs/configuration.md: {dupes}"
    undocumented = sorted(schema - set(doc))
    unknown = sorted(set(doc) - schema)
    assert not undocumented, (
        f"keys the schema accepts, missing from docs/configuration.md: {undocumented}"
    )
    assert not unknown, f"keys in docs/configuration.md the schema does not accept: {unknown}"


def test_key_enumeration_sees_every_section(monkeypatch: pytest.MonkeyPatch) -> None:
    keys = accepted_keys(monkeypatch)
    # a few known keys of each kind: top level, per wheel, per message, list entries
    for k in ("queue_size", "signals.speed.<wheel>.unit", "signals.torque.sources[].wheels",
              "signals.integrity.<message>.checksum.data_id", "observer.gains.gamma2",
              "rules.breakaway_gain_readings", "alarm.wheel_messages.<wheel>", "metrics.port"):
        assert k in keys, k
    assert {k for k in keys if k.startswith("rules.")} == {
        f"rules.{f.name}" for f in dataclasses.fields(config_mod.RulesConfig)
    }


# --------------------------------------------------------------------------
# README size, links, paths, names
# --------------------------------------------------------------------------


def test_readme_is_at_most_25_kb() -> None:
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, (
        f"README.md is {size} bytes (limit {README_MAX_BYTES}): move detail to docs/"
    )


def _prose(text: str) -> str:
    """Markdown without fenced code blocks (their brackets are no links)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


_LINK = re.compile(r"\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REF = re.compile(r"^\s*\[[^\]]+\]:\s*(\S+)", re.M)


def _links(text: str) -> list[str]:
    prose = re.sub(r"`[^`\n]*`", "", _prose(text))
    return _LINK.findall(prose) + _REF.findall(prose)


DOC_FILES = [README, *DOCS]


@pytest.mark.parametrize("doc", DOC_FILES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_relative_links_point_to_files(doc: Path) -> None:
    bad = []
    for target in _links(doc.read_text(encoding="utf-8")):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL, a mail address, an anchor on the same page
        rel = target.split("#", 1)[0]
        dest = (doc.parent / rel).resolve()
        if not dest.exists() or not dest.is_relative_to(REPO):
            bad.append(target)
    assert not bad, f"{doc.name}: links to no file of the repository: {bad}"


_TOP_DIRS = "tfdaemon|tests|config|dbc|systemd|scripts|benchmarks|docs|\\.ci"
_PATH = re.compile(rf"`((?:{_TOP_DIRS})/[^`\s]*)`")
_NAME = re.compile(r"`(tfdaemon(?:\.[A-Za-z_]\w*)+)`")
_FILE_SUFFIXES = (".service", ".yaml", ".yml", ".dbc", ".md", ".json", ".log", ".py")


@pytest.mark.parametrize("doc", DOC_FILES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_paths_and_module_names_exist(doc: Path) -> None:
    text = doc.read_text(encoding="utf-8")
    missing = []
    for p in _PATH.findall(text):
        if any(c in p for c in "*<>{}"):
            continue  # a pattern or a placeholder
        if not (REPO / p.rstrip("/.,:;")).exists():
            missing.append(p)
    for name in _NAME.findall(text):
        if name.endswith(_FILE_SUFFIXES):
            continue
        if not _resolves(name):
            missing.append(name)
    assert not missing, f"{doc.name} names what does not exist: {missing}"


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def exported_metric_names() -> set[str]:
    """The names tfdaemon's metrics have on the wire."""
    from tfdaemon.metrics import INTERFACE_COUNTERS, Metrics

    names = set()
    for fam in Metrics().registry.collect():
        suffix = {"counter": "_total", "info": "_info"}.get(fam.type, "")
        names.add(fam.name + suffix)
    names |= {f"tfdaemon_can_{n}_total" for n, _ in INTERFACE_COUNTERS}
    return names


def test_readme_names_every_metric() -> None:
    text = README.read_text(encoding="utf-8")
    exported = exported_metric_names()
    assert len(exported) > 20
    missing = sorted(n for n in exported if not re.search(rf"\b{re.escape(n)}\b", text))
    assert not missing, f"README.md's metrics table lacks {missing}"
    named = set(re.findall(r"\btfdaemon_[a-z0-9_]+\b", text))
    unknown = sorted(named - exported)
    assert not unknown, f"README.md names metrics that do not exist: {unknown}"


def test_replay_doc_names_every_summary_key() -> None:
    """docs/replay.md names (in backticks) every key of a replay's summary and of its
    torque check: a summary of a short simulated drive, the real Replayer's."""
    from tfdaemon.app import build_engine
    from tfdaemon.canio.codec import Codec
    from tfdaemon.config import load_config
    from tfdaemon.replay import replay_log
    from tfdaemon.sim.drive import drive_frames
    from tfdaemon.sim.plant import simulate
    from tfdaemon.sim.scenario import load_scenario

    cfg = load_config(REPO / "config" / "tfdaemon.yaml")
    eng, _ = build_engine(cfg)
    drive = simulate(load_scenario("paper-jump").case)
    s = replay_log("drive", Codec.from_config(cfg), eng, channel=cfg.bus.channel,
                   frames=drive_frames(drive, cfg)).summary
    text = (REPO / "docs" / "replay.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`([a-z_0-9]+)`", text))
    keys = {"log", *s, *s["torque_check"], *s["torque_check"]["drive"],
            *s["time_anomalies"], *s["lone_slips"]}
    missing = sorted(keys - named)
    assert not missing, f"docs/replay.md does not name the summary keys {missing}"
