"""The observability files against the real daemon and the real Prometheus tools.

* ``config/prometheus/tfdaemon-alerts.yml``: ``promtool check rules`` is clean and
  ``promtool test rules`` passes; every alert has its annotations, labels, a firing and a
  not-firing unit test and a runbook section.
* ``config/prometheus/prometheus-scrape.example.yml``: ``promtool check config`` is clean.
* ``config/grafana/tfdaemon-dashboard.json``: structurally sound (datasource variable used
  everywhere, every panel has PromQL targets, the state timeline maps the daemon's
  WheelState codes), and every expression is valid PromQL for Prometheus' own parser.
* Every ``tfdaemon_*`` name used by the rules or the dashboard is exported: the names are
  read out of the PromQL and looked up in what the real demo daemon
  (``python -m tfdaemon demo``) serves on /metrics while it runs, with the exposition's
  suffix rules (a counter ``x`` is queried as ``x_total``, a histogram as ``x_bucket``,
  ``x_sum``, ``x_count``).
* A real Prometheus server scrapes the demo every second and evaluates the alert rules:
  the FL wheel's jump alarm (injected at 20 s of simulated time) is in its TSDB, and every
  rule evaluates without error on the real series.

Without promtool/prometheus (Debian: ``apt-get install prometheus``) those tests skip,
except with CI=true where a skip would hide a broken pipeline, so they fail instead.
"""

from __future__ import annotations

import json
import math
import os
import queue
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from prometheus_client.parser import text_string_to_metric_families

from tfdaemon.core.types import WheelState

REPO = Path(__file__).resolve().parent.parent
PROM_DIR = REPO / "config" / "prometheus"
ALERT_RULES = PROM_DIR / "tfdaemon-alerts.yml"
ALERT_TESTS = PROM_DIR / "tfdaemon-alerts.test.yml"
SCRAPE_EXAMPLE = PROM_DIR / "prometheus-scrape.example.yml"
RUNBOOK = PROM_DIR / "RUNBOOK.md"
DASHBOARD = REPO / "config" / "grafana" / "tfdaemon-dashboard.json"

IN_CI = os.environ.get("CI", "").lower() == "true"
DS_REF = {"type": "prometheus", "uid": "${datasource}"}


def _skip_or_fail(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: this check must run, so it fails instead of skipping)")
    pytest.skip(reason)


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        _skip_or_fail(f"{name} not found on PATH (Debian: apt-get install prometheus)")
    assert path is not None
    return path


@pytest.fixture(scope="module")
def promtool() -> str:
    return _tool("promtool")


def _run(cmd: list[str], timeout: float = 120, **kw: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ------------------------------------------------------------------ PromQL name extraction

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"|\'(?:[^\'\\]|\\.)*\'|`[^`]*`')
# Label lists of aggregations and vector matching: label names, not metric names.
_LABEL_LIST = re.compile(r"\b(?:by|without|on|ignoring|group_left|group_right)\s*\([^()]*\)")
# Left to right: a bare {...} (its label names are skipped), or an identifier with an
# optional {...} of label matchers right after it.
_TOKEN = re.compile(r"(\{[^{}]*\})|(?<![\w:$.])([a-zA-Z_:][\w:]*)(\s*\{[^{}]*\})?")
_MATCHER = re.compile(r'\s*([a-zA-Z_]\w*)\s*(=~|!~|!=|=)\s*"#(\d+)"\s*,?')


@dataclass
class Selector:
    """A metric name used in PromQL, with the label matchers written next to it."""

    name: str
    matchers: list[tuple[str, str, str]] = field(default_factory=list)


def promql_selectors(expr: str, prefix: str = "tfdaemon_") -> list[Selector]:
    """Metric names starting with ``prefix`` in a PromQL expression, with their matchers.

    Not a full PromQL parser, but robust where a regex over the raw text is not: string
    literals are masked first (label values and label_replace arguments such as
    "tfdaemon_wheel_state" are no metric names), label lists of ``by``/``without``/
    ``on``/``ignoring``/``group_*`` are dropped (``by (tfdaemon_wheel_state)`` names a
    label), and label names inside ``{...}`` are taken as matchers, not as metrics.
    Function names (an identifier followed by ``(``) are skipped.
    """
    strings: list[str] = []

    def mask(m: re.Match[str]) -> str:
        strings.append(m.group(0)[1:-1])
        return f'"#{len(strings) - 1}"'

    text = _LABEL_LIST.sub(" ", _STRING.sub(mask, expr))
    out: list[Selector] = []
    for m in _TOKEN.finditer(text):
        ident, braces = m.group(2), m.group(3)
        if ident is None or not ident.startswith(prefix):
            continue
        if braces is None and re.match(r"\s*\(", text[m.end():]):
            continue  # a function call
        sel = Selector(ident)
        for mm in _MATCHER.finditer(braces or ""):
            sel.matchers.append((mm.group(1), mm.group(2), strings[int(mm.group(3))]))
        out.append(sel)
    return out


def test_promql_selectors_extraction() -> None:
    expr = """
      max without (tfdaemon_wheel_state) (
        label_replace(
          tfdaemon_wheel_state{tfdaemon_wheel_state=~"JUMP_FAULT|SHIFT_FAULT", wheel="FL"} == 1,
                      "fault", "$1", "tfdaemon_wheel_state", "(.*)")
      )
      or ignoring (fault)
      histogram_quantile(0.99, sum by (le) (rate(tfdaemon_loop_latency_seconds_bucket[5m])))
      / on (job) group_left tfdaemon_frames_received_total{job=~"$job"}
    """
    sels = promql_selectors(expr)
    assert [s.name for s in sels] == [
        "tfdaemon_wheel_state",
        "tfdaemon_loop_latency_seconds_bucket",
        "tfdaemon_frames_received_total",
    ]
    assert sels[0].matchers == [
        ("tfdaemon_wheel_state", "=~", "JUMP_FAULT|SHIFT_FAULT"),
        ("wheel", "=", "FL"),
    ]
    assert sels[2].matchers == [("job", "=~", "$job")]
    # A label that shares a metric's name, alone in braces, is not a metric use.
    assert promql_selectors('up{tfdaemon_x="1"}') == []


# ---------------------------------------------------------------------- files under test


def _alert_rules() -> list[dict[str, Any]]:
    doc = yaml.safe_load(ALERT_RULES.read_text())
    return [r for g in doc["groups"] for r in g["rules"] if "alert" in r]


def _dashboard() -> dict[str, Any]:
    return json.loads(DASHBOARD.read_text())


def _panels(dash: dict[str, Any]) -> Iterator[dict[str, Any]]:
    for p in dash["panels"]:
        yield p
        yield from p.get("panels", [])  # collapsed rows carry their panels


def _dashboard_exprs(dash: dict[str, Any]) -> list[tuple[str, str]]:
    """(where, PromQL) of every query in the dashboard: panels, annotations, variables."""
    out = []
    for p in _panels(dash):
        for t in p.get("targets", []):
            out.append((f"panel {p['title']!r} target {t.get('refId')}", t.get("expr", "")))
    for a in dash.get("annotations", {}).get("list", []):
        if a.get("expr"):
            out.append((f"annotation {a['name']!r}", a["expr"]))
    for v in dash.get("templating", {}).get("list", []):
        if v.get("type") == "query":
            q = v["query"]["query"] if isinstance(v["query"], dict) else v["query"]
            out.append((f"variable {v['name']!r}", q))
    return out


def _used_selectors() -> list[tuple[str, Selector]]:
    used = [(f"alert {r['alert']}", s) for r in _alert_rules() for s in promql_selectors(r["expr"])]
    used += [(where, s) for where, e in _dashboard_exprs(_dashboard()) for s in promql_selectors(e)]
    return used


# ------------------------------------------------------------------------- alert rules


def test_promtool_check_rules(promtool: str) -> None:
    r = _run([promtool, "check", "rules", str(ALERT_RULES)])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "SUCCESS" in r.stdout, r.stdout
    # promtool's lint findings are printed but do not fail the check: there must be none.
    assert "WARNING" not in (r.stdout + r.stderr).upper(), r.stdout + r.stderr


def test_promtool_test_rules(promtool: str) -> None:
    r = _run([promtool, "test", "rules", str(ALERT_TESTS)])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "SUCCESS" in r.stdout, r.stdout


def test_promtool_check_scrape_example(promtool: str) -> None:
    r = _run([promtool, "check", "config", str(SCRAPE_EXAMPLE)])
    assert r.returncode == 0, r.stdout + r.stderr
    doc = yaml.safe_load(SCRAPE_EXAMPLE.read_text())
    jobs = {j["job_name"]: j for j in doc["scrape_configs"]}
    targets = [t for sc in jobs["tfdaemon"]["static_configs"] for t in sc["targets"]]
    assert targets == ["127.0.0.1:9712"]  # the literal loopback address the unit allows
    assert doc["global"]["external_labels"].get("vehicle"), "rules/annotations rely on it"


def test_alert_rules_are_complete() -> None:
    rules = _alert_rules()
    names = [r["alert"] for r in rules]
    assert len(names) == len(set(names)), "duplicate alert names"
    expected = {
        "TfdaemonTireFault", "TfdaemonWheelStale", "TfdaemonBusDown", "TfdaemonDown",
        "TfdaemonFramesRejectedHigh", "TfdaemonQueueOverrun",
    }
    assert expected <= set(names)
    runbook = RUNBOOK.read_text()
    for r in rules:
        a = r["alert"]
        assert {"summary", "description", "runbook"} <= set(r.get("annotations", {})), a
        assert r["labels"]["severity"] in {"critical", "warning"}, a
        assert r["labels"]["category"] in {"tire", "telematics"}, a
        assert re.search(rf"^## {a} ", runbook, re.M), f"{a} has no section in RUNBOOK.md"
        # Box identity must survive: no aggregation that keeps only job/instance.
        assert not re.search(r"\bby\s*\(\s*job\s*,\s*instance", r["expr"]), a
    tire = next(r for r in rules if r["alert"] == "TfdaemonTireFault")
    assert tire["labels"]["severity"] == "critical"
    assert "tfdaemon_wheel_state_code" in tire["expr"]
    assert "JUMP_FAULT" in tire["expr"] and "SHIFT_FAULT" in tire["expr"]


def test_every_alert_has_firing_and_quiet_unit_tests() -> None:
    doc = yaml.safe_load(ALERT_TESTS.read_text())
    firing: set[str] = set()
    quiet: set[str] = set()
    for group in doc["tests"]:
        for case in group.get("alert_rule_test", []):
            (firing if case.get("exp_alerts") else quiet).add(case["alertname"])
    names = {r["alert"] for r in _alert_rules()}
    assert names - firing == set(), "alerts never tested firing"
    assert names - quiet == set(), "alerts never tested quiet"
    assert (firing | quiet) - names == set(), "tests of alerts that do not exist"


# ---------------------------------------------------------------------------- dashboard


def test_dashboard_structure() -> None:
    dash = _dashboard()
    assert 36 <= dash["schemaVersion"] <= 39
    assert dash["uid"] and dash["title"]
    assert dash.get("id") is None, "an exported id would clash on import"
    variables = {v["name"]: v for v in dash["templating"]["list"]}
    ds = variables["datasource"]
    assert ds["type"] == "datasource" and ds["query"] == "prometheus"
    for name in ("job", "instance"):
        v = variables[name]
        assert v["type"] == "query" and v["datasource"] == DS_REF, name
    assert variables["wheel"]["type"] == "query"

    ids: set[int] = set()
    seen_types: set[str] = set()
    for p in _panels(dash):
        assert p["id"] not in ids, f"duplicate panel id {p['id']}"
        ids.add(p["id"])
        g = p["gridPos"]
        assert g["x"] >= 0 and g["w"] > 0 and g["x"] + g["w"] <= 24, p["title"]
        if p["type"] == "row":
            continue
        seen_types.add(p["type"])
        assert p.get("datasource") == DS_REF, f"{p['title']!r}: datasource not ${{datasource}}"
        assert p.get("targets"), f"panel {p['title']!r} has no targets"
        for t in p["targets"]:
            expr = t.get("expr")
            assert isinstance(expr, str) and expr.strip(), f"{p['title']!r}: empty expr"
            assert t.get("datasource") == DS_REF, f"{p['title']!r} target {t.get('refId')}"
        refs = [t["refId"] for t in p["targets"]]
        assert len(refs) == len(set(refs)), p["title"]
        if p.get("repeat"):
            assert p["repeat"] in variables, p["title"]
            assert f"${p['repeat']}" in p["title"], "repeated panels must say which value"
    assert {"timeseries", "state-timeline"} <= seen_types
    for a in dash["annotations"]["list"]:
        if not a.get("builtIn"):
            assert a["datasource"] == DS_REF, a["name"]
    # Panels do not overlap (a repeated panel is laid out once, in its first slot).
    cells: dict[tuple[int, int], str] = {}
    for p in _panels(dash):
        g = p["gridPos"]
        for x in range(g["x"], g["x"] + g["w"]):
            for y in range(g["y"], g["y"] + g["h"]):
                assert (x, y) not in cells, f"{p['title']!r} overlaps {cells[(x, y)]!r}"
                cells[(x, y)] = p["title"]


def _panel_with(dash: dict[str, Any], metric: str, ptype: str | None = None) -> dict[str, Any]:
    for p in _panels(dash):
        if ptype and p["type"] != ptype:
            continue
        if any(metric in t.get("expr", "") for t in p.get("targets", [])):
            return p
    raise AssertionError(f"no {ptype or ''} panel queries {metric}")


def test_dashboard_content() -> None:
    dash = _dashboard()
    st = _panel_with(dash, "tfdaemon_wheel_state_code", "state-timeline")
    texts = {}
    for m in st["fieldConfig"]["defaults"]["mappings"]:
        assert m["type"] == "value"
        texts.update({int(k): v["text"] for k, v in m["options"].items()})
    assert texts == {int(s): s.name for s in WheelState}, "mappings must be the daemon's codes"
    theta = _panel_with(dash, "tfdaemon_theta_hat", "timeseries")
    exprs = " ".join(t["expr"] for t in theta["targets"])
    assert "tfdaemon_theta_band_low" in exprs and "tfdaemon_theta_band_high" in exprs
    res = _panel_with(dash, "tfdaemon_residual_radians_per_second", "timeseries")
    assert "tfdaemon_residual_threshold_radians_per_second" in " ".join(
        t["expr"] for t in res["targets"])
    lat = _panel_with(dash, "tfdaemon_loop_latency_seconds_bucket", "timeseries")
    assert all("histogram_quantile" in t["expr"] or "_sum" in t["expr"] for t in lat["targets"])
    rej = _panel_with(dash, "tfdaemon_frames_rejected_total")
    assert any("by (reason)" in t["expr"] for t in rej["targets"])
    alarms = _panel_with(dash, "tfdaemon_alarms_total", "bargauge")
    assert "by (wheel, rule)" in alarms["targets"][0]["expr"]
    for metric in ("tfdaemon_bus_up", "tfdaemon_bus_reconnects_total",
                   "tfdaemon_frames_received_total"):
        _panel_with(dash, metric)
    for where, e in _dashboard_exprs(dash):
        if "tfdaemon_" in e and not e.startswith("label_values("):
            assert '$job' in e and '$instance' in e, f"{where} ignores the job/instance variables"


_GRAFANA_VARS = {
    "$__rate_interval": "1m", "$__interval": "1m", "$__range": "1h",
    "${datasource}": "x", "$job": ".*", "$instance": ".*", "$vehicle": ".*", "$wheel": ".*",
}


def test_dashboard_promql_parses(promtool: str, tmp_path: Path) -> None:
    """Every dashboard query is valid PromQL: promtool parses each as a recording rule."""
    rules = []
    for i, (where, e) in enumerate(_dashboard_exprs(_dashboard())):
        m = re.fullmatch(r"\s*label_values\((.*),\s*\w+\s*\)\s*", e, re.S)
        if m:
            e = m.group(1)  # Grafana's variable function around a selector
        for k, v in sorted(_GRAFANA_VARS.items(), key=lambda kv: -len(kv[0])):
            e = e.replace(k, v)
        assert "$" not in e, f"{where}: unknown variable in {e}"
        rules.append({"record": f"dashboard:query_{i}", "expr": e})
    f = tmp_path / "dashboard-queries.yml"
    f.write_text(yaml.safe_dump({"groups": [{"name": "dashboard", "rules": rules}]}))
    r = _run([promtool, "check", "rules", str(f)])
    assert r.returncode == 0, r.stdout + r.stderr


# ------------------------------------------------------------- the real daemon's metrics


class Demo:
    """``python -m tfdaemon demo`` in a subprocess; learns its metrics URL from stdout."""

    def __init__(self, *args: str) -> None:
        self.args = list(args)
        self.proc: subprocess.Popen[str] | None = None
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.output: list[str] = []
        self.url: str | None = None

    def start(self, timeout: float = 60.0) -> str:
        for _attempt in range(3):  # the free port may be taken in between
            port = _free_port()
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "tfdaemon", "demo", "--port", str(port), *self.args],
                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
            threading.Thread(target=self._pump, daemon=True).start()
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                try:
                    line = self.lines.get(timeout=0.5)
                except queue.Empty:
                    continue
                if line is None:
                    break
                m = re.match(r"metrics: (http://\S+/metrics)", line)
                if m:
                    self.url = m.group(1)
                    return self.url
                if "running without metrics" in line:
                    break
            self.stop()
        raise AssertionError("the demo never served metrics:\n" + "".join(self.output))

    def _pump(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)
        self.lines.put(None)

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def wait(self, timeout: float) -> int:
        assert self.proc is not None
        return self.proc.wait(timeout=timeout)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


@dataclass
class Scrape:
    """Everything seen on /metrics over the demo's run."""

    texts: list[str]
    families: dict[str, str]  # family name -> type, as text_string_to_metric_families says
    samples: dict[str, set[tuple[tuple[str, str], ...]]]  # sample name -> label sets


def _http_get(url: str, timeout: float = 2.0) -> str:
    with urllib.request.urlopen(url, timeout=timeout) as resp:
        return resp.read().decode()


@pytest.fixture(scope="module")
def demo_scrape() -> Scrape:
    demo = Demo("--speed", "10", "--quiet")
    url = demo.start()
    texts: list[str] = []
    try:
        deadline = time.monotonic() + 120
        failures = 0
        while demo.running() and time.monotonic() < deadline:
            try:
                texts.append(_http_get(url))
                failures = 0
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                # The demo shuts its server down when the drive ends: a refused or reset
                # connection then is the end, not an error. Anything longer is.
                failures += 1
                assert failures < 20, f"metrics endpoint unreachable while the demo runs: {url}"
            time.sleep(0.25)
        assert not demo.running(), "the demo did not end within 120 s"
        assert demo.wait(10) == 0, "".join(demo.output)
    finally:
        demo.stop()
    assert texts, "no successful scrape while the demo ran:\n" + "".join(demo.output)
    families: dict[str, str] = {}
    samples: dict[str, set[tuple[tuple[str, str], ...]]] = {}
    for text in texts:
        for fam in text_string_to_metric_families(text):
            families[fam.name] = fam.type
            for s in fam.samples:
                samples.setdefault(s.name, set()).add(tuple(sorted(s.labels.items())))
    return Scrape(texts, families, samples)


#: Sample-name suffixes by family type (Prometheus text and OpenMetrics exposition).
_SUFFIXES = {
    "counter": ("_total", "_created"),
    "histogram": ("_bucket", "_sum", "_count", "_created"),
    "gaugehistogram": ("_bucket", "_gsum", "_gcount"),
    "summary": ("_sum", "_count", "_created"),
    "info": ("_info",),
}
_PLAIN_TYPES = {"gauge", "untyped", "unknown", "stateset", "summary"}


def resolve_metric(name: str, families: dict[str, str]) -> tuple[str, str] | None:
    """The (family, type) a PromQL metric name refers to, or None if none is exported.

    A bare name must be a gauge-like family (a counter ``x`` is stored as ``x_total``,
    never as ``x``); a suffixed name must be the suffix its family's type defines.
    """
    if families.get(name) in _PLAIN_TYPES:
        return name, families[name]
    for ftype, suffixes in _SUFFIXES.items():
        for suf in suffixes:
            if name.endswith(suf) and families.get(name[: -len(suf)]) == ftype:
                return name[: -len(suf)], ftype
    return None


def test_resolve_metric_suffix_rules() -> None:
    fams = {"a": "counter", "h_seconds": "histogram", "g": "gauge", "b_info": "gauge",
            "i": "info", "s": "summary"}
    assert resolve_metric("a_total", fams) == ("a", "counter")
    assert resolve_metric("a", fams) is None  # a counter is never queried bare
    assert resolve_metric("h_seconds_bucket", fams) == ("h_seconds", "histogram")
    assert resolve_metric("h_seconds_count", fams) == ("h_seconds", "histogram")
    assert resolve_metric("h_seconds", fams) is None
    assert resolve_metric("g", fams) == ("g", "gauge")
    assert resolve_metric("g_total", fams) is None
    assert resolve_metric("b_info", fams) == ("b_info", "gauge")
    assert resolve_metric("i_info", fams) == ("i", "info")
    assert resolve_metric("s", fams) == ("s", "summary")
    assert resolve_metric("s_sum", fams) == ("s", "summary")


def test_used_metric_names_are_exported(demo_scrape: Scrape) -> None:
    used = _used_selectors()
    names = {s.name for _w, s in used}
    # The files do use the metrics they are meant to (guards the extraction itself).
    assert {"tfdaemon_wheel_state", "tfdaemon_wheel_state_code", "tfdaemon_bus_up",
            "tfdaemon_frames_rejected_total", "tfdaemon_frames_dropped_total",
            "tfdaemon_theta_hat", "tfdaemon_theta_band_low", "tfdaemon_theta_band_high",
            "tfdaemon_residual_threshold_radians_per_second",
            "tfdaemon_loop_latency_seconds_bucket", "tfdaemon_alarms_total"} <= names
    # The demo runs on a python-can virtual bus: the kernel counters of a SocketCAN
    # interface (tfdaemon_can_*, a collector run sets up for socketcan only) come from
    # that collector on the host's lo here; tests/vcan checks them from a daemon on vcan0.
    from prometheus_client import CollectorRegistry, generate_latest

    from tfdaemon.metrics import InterfaceCounters

    reg = CollectorRegistry()
    reg.register(InterfaceCounters("lo"))
    families = dict(demo_scrape.families)
    for fam in text_string_to_metric_families(generate_latest(reg).decode()):
        families[fam.name] = fam.type
    missing = sorted(
        {f"{n} (used by {w})" for w, s in used
         if resolve_metric((n := s.name), families) is None}
    )
    assert not missing, (
        "metric names used by the alert rules/dashboard that the daemon does not export:\n  "
        + "\n  ".join(missing)
        + "\nexported families: "
        + ", ".join(f"{k}({v})" for k, v in sorted(demo_scrape.families.items()))
    )


def test_used_label_values_are_exported(demo_scrape: Scrape) -> None:
    """Literal label matchers (wheel="FL", tfdaemon_wheel_state="STALE", ...) match series."""
    problems = []
    for where, sel in _used_selectors():
        labelsets = demo_scrape.samples.get(sel.name)
        if not labelsets:
            continue  # e.g. tfdaemon_frames_rejected_total before the first rejection
        for label, op, value in sel.matchers:
            if "$" in value or op not in ("=", "=~"):
                continue
            values = {v for ls in labelsets for k, v in ls if k == label}
            if label in ("job", "instance", "vehicle"):
                continue  # target labels: added by Prometheus, not by the daemon
            alternatives = value.split("|") if op == "=~" and re.fullmatch(r"[\w|]+", value) else (
                [value] if op == "=" else [])
            for alt in alternatives:
                if alt not in values:
                    problems.append(f"{where}: {sel.name}{{{label}{op}{value!r}}}: "
                                    f"{alt!r} not among {sorted(values)}")
    assert not problems, "\n".join(problems)


def test_demo_scrape_has_the_per_wheel_series(demo_scrape: Scrape) -> None:
    wheels = {dict(ls).get("wheel") for ls in demo_scrape.samples["tfdaemon_theta_hat"]}
    assert wheels == {"FL", "FR", "RL", "RR"}
    states = {dict(ls).get("tfdaemon_wheel_state")
              for ls in demo_scrape.samples["tfdaemon_wheel_state"]}
    assert states == {s.name for s in WheelState}
    assert demo_scrape.families["tfdaemon_loop_latency_seconds"] == "histogram"


def test_demo_scrape_shows_the_rolling_grip_bound(demo_scrape: Scrape) -> None:
    """The demo car starts with theta_hat = theta_bar = 2.5 (0.36 of grip) on a dry road
    and brakes hard with its wheels rolling: the bound must lower theta_hat on the wheels
    that roll, and the measured bristle friction must have been seen braking (< 0) there.
    Values from the scrapes over HTTP, as Prometheus would read them."""
    last: dict[str, float] = {}
    lowest: dict[str, float] = {}
    for text in demo_scrape.texts:
        for fam in text_string_to_metric_families(text):
            for smp in fam.samples:
                w = smp.labels.get("wheel")
                if smp.name == "tfdaemon_grip_bounds_total":
                    last[w] = smp.value
                elif smp.name == "tfdaemon_bristle_friction":
                    lowest[w] = min(lowest.get(w, 0.0), smp.value)
    assert set(last) == set(lowest) == {"FL", "FR", "RL", "RR"}
    rolled = {w for w, n in last.items() if n > 0}
    assert {"FR", "RL", "RR"} <= rolled, last  # FL slips (its brake pulse, then the jump)
    # on the three that roll throughout, a scrape saw more friction than 2.5 could hold
    # (FL's bound may act between its slips too, but what a scrape instant catches of
    # a slipping wheel's friction depends on the timing)
    assert all(lowest[w] < -0.36 for w in ("FR", "RL", "RR")), lowest


def test_demo_scrape_shows_the_breakaway_test(demo_scrape: Scrape) -> None:
    """The demo's FL is healthy on a dry road (theta 1.0) until its theta jumps to 3.0
    at 20 s. Its brake pulse at 1 s breaks away at the grip theta_hat promised: counted
    as a slip at its own limit, and the reading is the road's theta (about 10 % high,
    as the bristles let go just below mu_s / theta). After the jump the reading is the
    faulty tire's theta, while the slip raised JUMP_FAULT. Values from the scrapes."""
    readings: list[float] = []
    consistent = 0.0
    for text in demo_scrape.texts:
        for fam in text_string_to_metric_families(text):
            for smp in fam.samples:
                if smp.labels.get("wheel") != "FL":
                    continue
                if smp.name == "tfdaemon_breakaway_theta" and math.isfinite(smp.value):
                    readings.append(smp.value)
                elif smp.name == "tfdaemon_grip_consistent_slips_total":
                    consistent = max(consistent, smp.value)
    assert consistent >= 1
    assert readings, "no breakaway reading of FL in any scrape"
    assert 0.95 <= readings[0] <= 1.3, readings[:3]  # the dry road
    assert 2.7 <= readings[-1] <= 3.6, readings[-3:]  # the faulty tire
    # the breakaway step's alarms are a part of the jump alarms, the breakaway band's
    # a part of the shift alarms, on every wheel
    steps: dict[str, float] = {}
    bands: dict[str, float] = {}
    jumps: dict[str, float] = {}
    shifts: dict[str, float] = {}
    for fam in text_string_to_metric_families(demo_scrape.texts[-1]):
        for smp in fam.samples:
            if smp.name == "tfdaemon_breakaway_step_alarms_total":
                steps[smp.labels["wheel"]] = smp.value
            elif smp.name == "tfdaemon_breakaway_band_alarms_total":
                bands[smp.labels["wheel"]] = smp.value
            elif smp.name == "tfdaemon_alarms_total" and smp.labels["rule"] == "jump":
                jumps[smp.labels["wheel"]] = smp.value
            elif smp.name == "tfdaemon_alarms_total" and smp.labels["rule"] == "shift":
                shifts[smp.labels["wheel"]] = smp.value
    assert set(steps) == set(jumps) == set(bands) == set(shifts) == {"FL", "FR", "RL", "RR"}
    assert all(steps[w] <= jumps[w] for w in steps), (steps, jumps)
    assert all(bands[w] <= shifts[w] for w in bands), (bands, shifts)
    assert jumps["FL"] >= 1 and all(jumps[w] == 0 for w in ("FR", "RL", "RR")), jumps


def test_demo_scrape_shows_what_was_judged(demo_scrape: Scrape) -> None:
    """Coverage: the demo's FL slips alone (its brake pulse, then the fault), so the
    rules judged it; FR, RL and RR roll throughout and were never looked at."""
    judged: dict[str, float] = {}
    for fam in text_string_to_metric_families(demo_scrape.texts[-1]):
        for smp in fam.samples:
            if smp.name == "tfdaemon_judged_seconds_total":
                judged[smp.labels["wheel"]] = smp.value
    assert set(judged) == {"FL", "FR", "RL", "RR"}
    assert judged["FL"] > 0.5, judged
    assert all(judged[w] == 0 for w in ("FR", "RL", "RR")), judged


def test_demo_scrape_shows_the_torque_check(demo_scrape: Scrape) -> None:
    """The demo car's torques are exact (the simulator's own, through the reference
    DBC), and it brakes hard and accelerates with its wheels rolling: the torque
    check's slopes are near 1, inside the band
    where the check finds nothing (0.5-2; the braking one reads about 0.7, as x1_meas
    lags the friction by sigma1 / sigma0 = 0.12 s in the demo's short stops), and no
    rolling wheel implied more than 1.5 of friction. From the last scrape."""
    slope: dict[str, float] = {}
    windows: dict[str, float] = {}
    bad: dict[str, float] = {}
    for fam in text_string_to_metric_families(demo_scrape.texts[-1]):
        for smp in fam.samples:
            if smp.name == "tfdaemon_torque_fit_slope":
                slope[smp.labels["direction"]] = smp.value
            elif smp.name == "tfdaemon_torque_fit_windows_total":
                windows[smp.labels["direction"]] = smp.value
            elif smp.name == "tfdaemon_torque_implausible_samples_total":
                bad[smp.labels["wheel"]] = smp.value
    assert set(slope) == set(windows) == {"drive", "brake"}
    assert windows["brake"] >= 2 and 0.6 <= slope["brake"] <= 1.3, (slope, windows)
    assert windows["drive"] >= 2 and 0.8 <= slope["drive"] <= 1.3, (slope, windows)
    assert bad == {"FL": 0.0, "FR": 0.0, "RL": 0.0, "RR": 0.0}


# ---------------------------------------------------------------- a real Prometheus server


def _prom_query(base: str, q: str) -> list[dict[str, Any]]:
    url = f"{base}/api/v1/query?" + urllib.parse.urlencode({"query": q})
    body = json.loads(_http_get(url, timeout=5))
    assert body["status"] == "success", body
    return list(body["data"]["result"])


@pytest.mark.slow
def test_prometheus_scrapes_demo_and_evaluates_rules(tmp_path: Path) -> None:
    prometheus = _tool("prometheus")
    # Speed 2: the daemon runs on the frames' (compressed) kernel timestamps, and at 5x or
    # more the demo's FL fault is not reliably detected in the first drive. --forever and
    # --duration bound the run; the polls below end as soon as the alarm is seen.
    demo = Demo("--speed", "2", "--forever", "--duration", "60", "--quiet")
    prom: subprocess.Popen[bytes] | None = None
    log = tmp_path / "prometheus.log"
    try:
        url = demo.start()
        target = urllib.parse.urlsplit(url).netloc
        web_port = _free_port()
        cfg = {
            "global": {"scrape_interval": "1s", "scrape_timeout": "900ms",
                       "evaluation_interval": "1s"},
            "rule_files": [str(ALERT_RULES)],
            "scrape_configs": [{"job_name": "tfdaemon",
                                "static_configs": [{"targets": [target]}]}],
        }
        (tmp_path / "prometheus.yml").write_text(yaml.safe_dump(cfg))
        with log.open("wb") as lf:
            prom = subprocess.Popen(
                [prometheus, f"--config.file={tmp_path / 'prometheus.yml'}",
                 f"--storage.tsdb.path={tmp_path / 'tsdb'}",
                 f"--web.listen-address=127.0.0.1:{web_port}"],
                stdout=lf, stderr=subprocess.STDOUT,
            )
        base = f"http://127.0.0.1:{web_port}"
        deadline = time.monotonic() + 30
        while True:
            try:
                if "Ready" in _http_get(f"{base}/-/ready"):
                    break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                pass
            assert prom.poll() is None, log.read_text()
            assert time.monotonic() < deadline, "prometheus not ready in 30 s\n" + log.read_text()
            time.sleep(0.2)

        found: dict[str, Any] = {}
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if "theta" not in found:
                r = _prom_query(base, 'tfdaemon_theta_hat{job="tfdaemon",wheel="FL"}')
                if r:
                    found["theta"] = r
            if "alarm" not in found:
                r = _prom_query(base, 'tfdaemon_alarms_total{wheel="FL",rule="jump"} >= 1')
                if r:
                    found["alarm"] = r
            if "theta" in found and "alarm" in found:
                break
            if not demo.running() and "alarm" not in found:
                break
            time.sleep(0.5)
        assert "theta" in found, "tfdaemon_theta_hat{wheel=FL} never reached Prometheus"
        assert "alarm" in found, (
            "the demo's FL jump alarm never reached Prometheus "
            "(tfdaemon_alarms_total{wheel=\"FL\",rule=\"jump\"} >= 1); demo output:\n"
            + "".join(demo.output)
        )
        # The alarm shows up as an alert: TfdaemonTireFault while FL is in JUMP_FAULT, or
        # TfdaemonTireAlarmTransient once it cleared. Rule evaluation every second.
        deadline = time.monotonic() + 15
        alerts: list[dict[str, Any]] = []
        while time.monotonic() < deadline and not alerts:
            alerts = _prom_query(
                base,
                'max_over_time(ALERTS{alertname=~"TfdaemonTireFault|TfdaemonTireAlarmTransient",'
                'wheel="FL",alertstate="firing"}[5m])',
            )
            time.sleep(0.5)
        assert alerts, "no tire alert for FL although its alarm counter rose"
        # Every rule evaluates without error on the real series.
        rules = json.loads(_http_get(f"{base}/api/v1/rules", timeout=5))["data"]["groups"]
        evaluated = {r["name"]: r for g in rules for r in g["rules"]}
        assert set(evaluated) == {r["alert"] for r in _alert_rules()}
        bad = {n: r.get("lastError") for n, r in evaluated.items() if r["health"] != "ok"}
        assert not bad, bad
    finally:
        demo.stop()
        if prom is not None:
            prom.terminate()
            try:
                prom.wait(timeout=15)
            except subprocess.TimeoutExpired:
                prom.kill()
                prom.wait(timeout=10)
