"""Checks of the deployment files in systemd/ with the real systemd 252 tools.

* ``systemd-analyze security --offline=true`` must rate tfdaemon.service at an overall
  exposure <= 1.5 (Debian's systemd-timesyncd scores 2.3), and the only failing checks
  must be the ones the daemon cannot avoid (it needs the host network for can0, AF_CAN,
  AF_INET on loopback and AF_UNIX).
* ``systemd-analyze verify`` must print nothing at all (it exits 0 even on warnings).
* The directives the daemon's contract relies on are present with the right values.
* The systemd-networkd .network/.netdev files use only keys that networkd 252 knows,
  with values of the documented syntax; where root may create namespaces, networkd itself
  parses them inside a throw-away network + mount namespace.

Without systemd-analyze the systemd tests skip, except with CI=true where a skip would
hide a broken pipeline, so they fail instead.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
UNITS = REPO / "systemd"
MAIN_UNIT = UNITS / "tfdaemon.service"
REPLAY_UNIT = UNITS / "tfdaemon-replay@.service"
CAN_NETWORK = UNITS / "80-can.network"
VCAN_NETDEV = UNITS / "80-vcan0.netdev"
VCAN_NETWORK = UNITS / "80-vcan0.network"
NETWORKD_DROPIN = UNITS / "80-tfdaemon-can-only.conf"

#: Where the unit expects the console script (venv under /opt/tfdaemon, see README).
EXEC_PATH = "/opt/tfdaemon/bin/tfdaemon"
MAX_EXPOSURE = 1.5
NETWORKD = next(
    (
        p
        for p in ("/lib/systemd/systemd-networkd", "/usr/lib/systemd/systemd-networkd")
        if os.path.exists(p)
    ),
    None,
)
IN_CI = os.environ.get("CI", "").lower() == "true"

#: Environment for the tools: no colours, no pager, plain ASCII output.
TOOL_ENV = {**os.environ, "SYSTEMD_COLORS": "0", "SYSTEMD_PAGER": "", "PAGER": "cat", "LC_ALL": "C"}


def _skip_or_fail(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: this check must run, so it fails instead of skipping)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def analyze() -> str:
    path = shutil.which("systemd-analyze")
    if path is None:
        _skip_or_fail("systemd-analyze not found on PATH (Debian: apt-get install systemd)")
    return path


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, env=TOOL_ENV, timeout=60, **kw)


# --------------------------------------------------------------------------- parsing


def parse_ini(path: Path) -> dict[str, list[tuple[str, str]]]:
    """Parse a systemd-style INI file keeping repeated keys in order.

    configparser cannot be used: systemd files legitimately repeat keys (After=,
    Environment=, SystemCallFilter=), and an empty assignment (``Key=``) means "reset".
    """
    sections: dict[str, list[tuple[str, str]]] = {}
    current: list[tuple[str, str]] | None = None
    for lineno, raw in enumerate(path.read_text().splitlines(), 1):
        line = raw.strip()
        if not line or line[0] in "#;":
            continue
        assert not line.endswith("\\"), (
            f"{path.name}:{lineno}: line continuations are not expected here"
        )
        if line.startswith("["):
            assert line.endswith("]"), f"{path.name}:{lineno}: bad section header {line!r}"
            current = sections.setdefault(line[1:-1], [])
            continue
        assert current is not None, f"{path.name}:{lineno}: assignment before any section"
        key, sep, value = line.partition("=")
        assert sep, f"{path.name}:{lineno}: not a Key=Value line: {line!r}"
        current.append((key.strip(), value.strip()))
    return sections


def values(sections: dict[str, list[tuple[str, str]]], section: str, key: str) -> list[str]:
    return [v for k, v in sections.get(section, []) if k == key]


def last(sections: dict[str, list[tuple[str, str]]], section: str, key: str) -> str | None:
    vals = values(sections, section, key)
    return vals[-1] if vals else None


def words(sections: dict[str, list[tuple[str, str]]], section: str, key: str) -> list[str]:
    """Space-separated list setting; an empty assignment resets what came before."""
    out: list[str] = []
    for v in values(sections, section, key):
        out = [] if v == "" else out + v.split()
    return out


_TIMESPAN_UNITS = {
    "us": 1e-6,
    "ms": 1e-3,
    "s": 1.0,
    "sec": 1.0,
    "min": 60.0,
    "m": 60.0,
    "h": 3600.0,
}


def timespan_seconds(text: str) -> float:
    """systemd time span ("10s", "100ms", "5min", "2", "1min 30s") in seconds."""
    total = 0.0
    parts = re.findall(r"(\d+(?:\.\d+)?)\s*([a-z]*)", text.strip())
    assert parts and "".join(n + u for n, u in parts) == text.replace(" ", ""), (
        f"bad time span {text!r}"
    )
    for number, unit in parts:
        assert unit in _TIMESPAN_UNITS or unit == "", f"unknown time unit in {text!r}"
        total += float(number) * _TIMESPAN_UNITS.get(unit, 1.0)
    return total


def is_yes(value: str | None) -> bool:
    return value is not None and value.lower() in {"yes", "true", "on", "1"}


# ------------------------------------------------------------------ systemd-analyze


def _installable_copy(unit: Path, dest: Path) -> Path:
    """Copy *unit* into *dest* with the ExecStart binary pointed at a stub that exists.

    ``systemd-analyze verify`` checks that every Exec*= binary exists and is executable.
    /opt/tfdaemon is only created when the daemon is installed on a box; creating it on a
    shared dev/CI machine would be a side effect outside the repo, so the test rewrites
    the one path to an executable stub in tmp_path and verifies that copy instead.
    Everything else in the unit is verified unchanged.
    """
    stub = dest / "bin" / "tfdaemon"
    stub.parent.mkdir(parents=True, exist_ok=True)
    stub.write_text("#!/bin/sh\nexit 0\n")
    stub.chmod(0o755)
    exec_line = re.compile(r"^(Exec[A-Za-z]+=[-+@:!]*)" + re.escape(EXEC_PATH) + r"(?=\s|$)", re.M)
    text, n = exec_line.subn(lambda m: m.group(1) + str(stub), unit.read_text())
    assert n == 1, f"{unit.name}: expected exactly one Exec*={EXEC_PATH} line to rewrite, found {n}"
    copy = dest / unit.name
    copy.write_text(text)
    return copy


def overall_exposure(analyze: str, unit: Path) -> tuple[float, str]:
    proc = _run([analyze, "security", "--offline=true", "--no-pager", str(unit)])
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", out)
    assert m, f"no overall exposure in systemd-analyze output:\n{out}"
    return float(m.group(1)), out


@pytest.mark.parametrize(
    "unit",
    [MAIN_UNIT, UNITS / "tfdaemon-replay@drive\\x2d01.asc.service"],
    ids=["tfdaemon.service", "tfdaemon-replay@.service"],
)
def test_security_exposure_at_most_1_5(analyze: str, unit: Path, tmp_path: Path) -> None:
    if "@" in unit.name:
        # An instance of the template (not present as a file): analyze loads the template.
        shutil.copy(REPLAY_UNIT, tmp_path / REPLAY_UNIT.name)
        unit = tmp_path / unit.name
    score, out = overall_exposure(analyze, unit)
    assert score <= MAX_EXPOSURE, f"exposure {score} > {MAX_EXPOSURE}:\n{out}"
    # Second opinion from the tool itself: --threshold is on the 0..100 scale, exit != 0 above.
    proc = _run(
        [
            analyze,
            "security",
            "--offline=true",
            "--no-pager",
            f"--threshold={int(MAX_EXPOSURE * 10)}",
            str(unit),
        ]
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


#: Checks tfdaemon.service fails by design; anything else failing is a regression.
EXPECTED_MAIN_FAILURES = {
    "PrivateNetwork",  # must see can0 in the host network namespace
    "RestrictAddressFamilies_AF_INET_INET6",  # Prometheus on 127.0.0.1 (AF_INET only)
    "RestrictAddressFamilies_OTHER",  # AF_CAN counts as "exotic"
    "RestrictAddressFamilies_AF_UNIX",  # sd_notify, journal
    "IPAddressDeny",  # allow-list with localhost entries only
    "RootDirectoryOrRootImage",  # runs from the host's /, read-only
    "DeviceAllow",  # char-rtc:r, implied by ProtectClock=yes
}


def test_security_only_expected_checks_fail(analyze: str) -> None:
    proc = _run(
        [analyze, "security", "--offline=true", "--no-pager", "--json=short", str(MAIN_UNIT)]
    )
    assert proc.returncode == 0, proc.stderr
    checks = json.loads(proc.stdout)
    failing = {c["json_field"] for c in checks if c["exposure"] not in (None, "0.0")}
    assert failing <= EXPECTED_MAIN_FAILURES, (
        f"new failing checks: {sorted(failing - EXPECTED_MAIN_FAILURES)}"
    )
    passing = {c["json_field"] for c in checks if c["exposure"] in (None, "0.0")}
    for field in (
        "RestrictAddressFamilies_AF_PACKET",
        "RestrictAddressFamilies_AF_NETLINK",
        "MemoryDenyWriteExecute",
        "UserOrDynamicUser",
        "NoNewPrivileges",
        "AmbientCapabilities",
        "CapabilityBoundingSet_CAP_SYS_ADMIN",
        "SystemCallArchitectures",
        "SystemCallFilter_privileged",
        "SystemCallFilter_resources",
        "ProtectSystem",
        "PrivateDevices",
        "UMask",
    ):
        assert field in passing, f"{field} is not satisfied"


@pytest.mark.parametrize(
    "unit,name",
    [(MAIN_UNIT, "tfdaemon.service"), (REPLAY_UNIT, "tfdaemon-replay@drive\\x2d01.asc.service")],
    ids=["tfdaemon.service", "tfdaemon-replay@.service"],
)
def test_verify_is_clean(analyze: str, unit: Path, name: str, tmp_path: Path) -> None:
    copy = _installable_copy(unit, tmp_path)
    target = tmp_path / name  # for the template: an instance name, resolved to the copy
    assert copy.parent == target.parent
    proc = _run([analyze, "verify", str(target)])
    out = (proc.stdout + proc.stderr).strip()
    assert proc.returncode == 0, out
    assert out == "", f"systemd-analyze verify printed warnings:\n{out}"


def test_verify_stub_trick_still_detects_problems(analyze: str, tmp_path: Path) -> None:
    """Guard for the test above: a bad key in the rewritten copy must be reported."""
    bad = tmp_path / "src" / "tfdaemon.service"
    bad.parent.mkdir()
    bad.write_text(
        MAIN_UNIT.read_text().replace("[Service]\n", "[Service]\nNoSuchDirective=1\n", 1)
    )
    copy = _installable_copy(bad, tmp_path)
    proc = _run([analyze, "verify", str(copy)])
    assert "NoSuchDirective" in proc.stdout + proc.stderr


# -------------------------------------------------------------- required directives


@pytest.fixture(scope="module")
def main_unit() -> dict[str, list[tuple[str, str]]]:
    return parse_ini(MAIN_UNIT)


def test_lifecycle_directives(main_unit) -> None:
    s = main_unit
    assert last(s, "Service", "Type") == "notify"
    assert last(s, "Service", "NotifyAccess") == "main"
    wd = timespan_seconds(last(s, "Service", "WatchdogSec") or "0")
    assert 2 <= wd <= 30, f"WatchdogSec={wd}s"
    assert last(s, "Service", "Restart") == "on-failure"
    assert timespan_seconds(last(s, "Service", "RestartSec") or "0") > 0
    # start limit lives in [Unit] since systemd 230
    assert int(last(s, "Unit", "StartLimitBurst") or 0) >= 1
    assert timespan_seconds(last(s, "Unit", "StartLimitIntervalSec") or "0") > 0
    exec_start = values(s, "Service", "ExecStart")
    assert exec_start == [f"{EXEC_PATH} run -c /etc/tfdaemon/tfdaemon.yaml"]
    assert values(s, "Install", "WantedBy") == ["multi-user.target"]


def test_directories_and_identity(main_unit) -> None:
    s = main_unit
    assert last(s, "Service", "ConfigurationDirectory") == "tfdaemon"
    assert last(s, "Service", "StateDirectory") == "tfdaemon"
    assert is_yes(last(s, "Service", "DynamicUser"))
    assert last(s, "Service", "User") in (None, "")
    assert last(s, "Service", "UMask") == "0077"
    assert last(s, "Service", "ProtectSystem") == "strict"


def test_no_capabilities(main_unit) -> None:
    s = main_unit
    for key in ("CapabilityBoundingSet", "AmbientCapabilities"):
        assert values(s, "Service", key), f"{key}= must be set (to empty)"
        assert words(s, "Service", key) == [], f"{key} grants {words(s, 'Service', key)}"
    assert is_yes(last(s, "Service", "NoNewPrivileges"))


def test_address_families(main_unit) -> None:
    fams = words(main_unit, "Service", "RestrictAddressFamilies")
    assert fams and not fams[0].startswith("~"), "must be an allow-list"
    for needed in ("AF_CAN", "AF_UNIX", "AF_INET"):
        assert needed in fams
    for forbidden in ("AF_PACKET", "AF_NETLINK", "AF_INET6"):
        assert forbidden not in fams, f"{forbidden} widens the sandbox; update README if intended"
    # metrics on loopback only
    assert words(main_unit, "Service", "IPAddressDeny") == ["any"]
    assert words(main_unit, "Service", "IPAddressAllow") == ["localhost"]


def test_network_visible_and_hardened(main_unit) -> None:
    s = main_unit
    assert not is_yes(last(s, "Service", "PrivateNetwork")), "PrivateNetwork would hide can0"
    assert last(s, "Service", "NetworkNamespacePath") is None
    for key in (
        "MemoryDenyWriteExecute",
        "LockPersonality",
        "RestrictRealtime",
        "RestrictSUIDSGID",
        "PrivateDevices",
        "PrivateTmp",
        "PrivateUsers",
        "ProtectClock",
        "ProtectHostname",
        "ProtectKernelTunables",
        "ProtectKernelModules",
        "ProtectKernelLogs",
        "ProtectControlGroups",
        "RestrictNamespaces",
        "ProtectHome",
    ):
        assert is_yes(last(s, "Service", key)), f"{key}=yes missing"
    assert last(s, "Service", "ProtectProc") == "invisible"
    assert last(s, "Service", "ProcSubset") == "pid"
    assert last(s, "Service", "DevicePolicy") == "closed"
    assert last(s, "Service", "SystemCallArchitectures") == "native"
    filters = values(s, "Service", "SystemCallFilter")
    assert filters[0] == "@system-service", "first SystemCallFilter= decides allow-list mode"
    denied = {w for f in filters[1:] if f.startswith("~") for w in f[1:].split()}
    assert {"@privileged", "@resources"} <= denied


def test_replay_template() -> None:
    s = parse_ini(REPLAY_UNIT)
    dev = "sys-subsystem-net-devices-vcan0.device"
    assert dev in words(s, "Unit", "After")
    assert dev in words(s, "Unit", "BindsTo")
    (exec_start,) = values(s, "Service", "ExecStart")
    assert exec_start.startswith(f"{EXEC_PATH} replay --realtime --bus vcan0 ")
    assert exec_start.endswith("/%I"), "instance name must be used unescaped (%I)"
    fams = words(s, "Service", "RestrictAddressFamilies")
    assert "AF_CAN" in fams and "AF_PACKET" not in fams and "AF_INET" not in fams
    assert not is_yes(last(s, "Service", "PrivateNetwork")), "PrivateNetwork would hide vcan0"
    assert words(s, "Service", "CapabilityBoundingSet") == []
    assert is_yes(last(s, "Service", "DynamicUser"))


# --------------------------------------------------------------------- networkd files

#: Keys this repo uses, per file type and section, as documented in systemd.network(5)
#: and systemd.netdev(5) of systemd 252.
DOCUMENTED = {
    ".network": {
        "Match": {
            "Name",
            "Kind",
            "Type",
            "Driver",
            "Path",
            "MACAddress",
            "PermanentMACAddress",
            "Property",
        },
        "Link": {"RequiredForOnline", "ActivationPolicy", "MTUBytes", "Unmanaged"},
        "CAN": {
            "BitRate",
            "SamplePoint",
            "RestartSec",
            "TimeQuantaNSec",
            "PropagationSegment",
            "PhaseBufferSegment1",
            "PhaseBufferSegment2",
            "SyncJumpWidth",
            "DataBitRate",
            "DataSamplePoint",
            "FDMode",
            "FDNonISO",
            "Termination",
            "TripleSampling",
            "BusErrorReporting",
            "ListenOnly",
            "Loopback",
            "OneShot",
            "PresumeAck",
            "ClassicDataLengthCode",
        },
    },
    ".netdev": {"NetDev": {"Name", "Kind", "Description", "MTUBytes", "MACAddress"}},
    # networkd.conf(5) drop-in
    ".conf": {"Network": {"ManageForeignRoutes", "ManageForeignRoutingPolicyRules", "SpeedMeter"}},
}


def _networkd_keys() -> set[str] | None:
    """Section.Key names compiled into systemd-networkd's config parser (gperf table)."""
    if NETWORKD is None:
        return None
    data = Path(NETWORKD).read_bytes()
    return {
        m.decode()
        for m in re.findall(rb"(?<![A-Za-z0-9.])[A-Z][A-Za-z0-9]*\.[A-Z][A-Za-z0-9]*(?=\x00)", data)
    }


@pytest.mark.parametrize(
    "path", [CAN_NETWORK, VCAN_NETDEV, VCAN_NETWORK, NETWORKD_DROPIN], ids=lambda p: p.name
)
def test_networkd_file_keys_are_known(path: Path) -> None:
    sections = parse_ini(path)
    documented = DOCUMENTED[path.suffix]
    compiled = _networkd_keys()
    for section, items in sections.items():
        assert section in documented, f"{path.name}: unexpected section [{section}]"
        for key, _ in items:
            assert key in documented[section], f"{path.name}: [{section}] {key}= not documented"
            if compiled is not None:
                # The binary is the ground truth for what this systemd version parses.
                assert f"{section}.{key}" in compiled, (
                    f"{path.name}: {NETWORKD} does not know {section}.{key}="
                )


def _bitrate(text: str) -> int:
    m = re.fullmatch(r"(\d+(?:\.\d+)?)([KM]?)", text)
    assert m, f"bad BitRate {text!r}"
    return int(float(m.group(1)) * {"": 1, "K": 1000, "M": 1000_000}[m.group(2)])


def test_can_network_values() -> None:
    s = parse_ini(CAN_NETWORK)
    assert words(s, "Match", "Name") == ["can*"]
    assert 1 <= _bitrate(last(s, "CAN", "BitRate") or "") <= 4294967295
    sp = last(s, "CAN", "SamplePoint")
    if sp is not None:
        m = re.fullmatch(r"(\d+(?:\.\d)?)%|(\d+)‰", sp)
        assert m, f"SamplePoint must be percent with one decimal or permille: {sp!r}"
        pct = float(m.group(1)) if m.group(1) else int(m.group(2)) / 10
        assert 50 <= pct < 100
    restart = timespan_seconds(last(s, "CAN", "RestartSec") or "0")
    assert 0 < restart <= 1, "bus-off auto-recovery must be on and quick"
    assert last(s, "Link", "RequiredForOnline") == "no"


def test_vcan_files() -> None:
    netdev = parse_ini(VCAN_NETDEV)
    assert last(netdev, "NetDev", "Kind") == "vcan"
    assert last(netdev, "NetDev", "Name") == "vcan0"
    network = parse_ini(VCAN_NETWORK)
    assert words(network, "Match", "Name") == ["vcan0"]


_NS_SCRIPT = r"""
set -eu
# Safety first: this shell must be in a brand-new network namespace holding only "lo".
# /proc/self/net/dev lists the interfaces of *this* process's network namespace.
n=$(tail -n +3 /proc/self/net/dev | wc -l)
if [ "$n" != 1 ]; then echo "NOT ISOLATED: $n interfaces" >&2; exit 97; fi
mount --make-rprivate /
mount -t tmpfs tmpfs /run
mkdir -p /run/systemd/netif
# Hide the host's /etc/systemd (in this mount namespace only) and offer just our files.
mount -t tmpfs tmpfs /etc/systemd
mkdir -p /etc/systemd/network /etc/systemd/networkd.conf.d
cp "$CONF"/network/* /etc/systemd/network/
cp "$CONF"/conf.d/* /etc/systemd/networkd.conf.d/
SYSTEMD_LOG_TARGET=console SYSTEMD_LOG_LEVEL=info timeout -s INT 4 "$NETWORKD" 2>&1 || true
"""


def test_networkd_parses_files_in_isolated_namespace(tmp_path: Path) -> None:
    """Let networkd 252 itself parse the files, without touching this machine's network.

    networkd runs inside ``unshare --net --mount``: a new network namespace containing only
    its own loopback (checked before networkd starts) and a private mount namespace with a
    tmpfs on /run and on /etc/systemd holding just our files.  It cannot see or change the
    host's links and cannot reach the host's D-Bus.  Canary files with bogus keys prove
    that parse warnings would be visible.
    """
    unshare = shutil.which("unshare")
    if NETWORKD is None or unshare is None:
        pytest.skip(
            "systemd-networkd or unshare(1) not installed; key names checked statically above"
        )
    if os.geteuid() != 0:
        pytest.skip(
            "needs root to create network/mount namespaces; key names checked statically above"
        )
    probe = _run([unshare, "--net", "--mount", "true"])
    if probe.returncode != 0:
        pytest.skip(
            f"cannot create namespaces here ({probe.stderr.strip()}); "
            "key names checked statically above"
        )
    conf = tmp_path / "conf"
    (conf / "network").mkdir(parents=True)
    (conf / "conf.d").mkdir()
    for p in (CAN_NETWORK, VCAN_NETDEV, VCAN_NETWORK):
        shutil.copy(p, conf / "network" / p.name)
    shutil.copy(NETWORKD_DROPIN, conf / "conf.d" / NETWORKD_DROPIN.name)
    canary = "[Match]\nName=canary0\n[CAN]\nBitRateCanary=1\n"
    (conf / "network" / "99-canary.network").write_text(canary)
    (conf / "conf.d" / "99-canary.conf").write_text("[Network]\nManageCanary=1\n")
    proc = subprocess.run(
        [unshare, "--net", "--mount", "--fork", "sh", "-c", _NS_SCRIPT],
        capture_output=True,
        text=True,
        timeout=60,
        env={**TOOL_ENV, "CONF": str(conf), "NETWORKD": NETWORKD},
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode != 97, out
    assert proc.returncode == 0, out
    if "BitRateCanary" not in out or "ManageCanary" not in out:
        pytest.skip(
            f"networkd did not get as far as parsing its configuration here:\n{out[-2000:]}"
        )
    ours = [
        line
        for line in out.splitlines()
        if re.search(r"/80-(can|vcan0|tfdaemon-can-only)\.(network|netdev|conf)", line)
    ]
    assert ours == [], "networkd complained about our files:\n" + "\n".join(ours)
