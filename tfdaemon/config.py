"""Configuration: YAML -> validation -> frozen objects, with every problem reported at once.

``load_config(path)`` reads a YAML file (``yaml.SafeLoader``; the node tree is kept so that
every problem names its key path and line, e.g. ``signals.speed.FL.signal (line 12): ...``),
validates the whole tree against the schema documented in ``config/tfdaemon.yaml``, loads
and checks the DBC files it names, and returns a frozen :class:`Config`. All problems are
collected and raised together as one :class:`tfdaemon.errors.ConfigError`.

Relative paths (``dbc``, ``alarm.dbc``, ``state_dir``) resolve against the directory of the
config file. ``overrides`` (``{"dbc": "/x/y.dbc"}``, dotted keys) replace values of the file
before validation; ``tfdaemon check-config --set KEY=VALUE`` uses them.

The physical sections (``vehicle``, ``tire``, ``band``) become the core's SI dataclasses;
``observer`` and ``rules`` stay plain config objects (:class:`ObserverConfig`,
:class:`RulesConfig`): the engine maps them onto core types (it designs gains at start-up
for ``gains: design`` and resolves ``residual_threshold_rad_s: theory``).
"""

from __future__ import annotations

import difflib
import ipaddress
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import yaml

from tfdaemon.core.params import (
    PAPER_BAND,
    PASSENGER_CAR,
    RuleParams,
    ThetaBand,
    TireParams,
    VehicleParams,
)
from tfdaemon.core.types import WHEELS, WheelState, is_number
from tfdaemon.errors import ConfigError

#: Names accepted by ``signals.integrity.<msg>.checksum.algorithm`` (implemented in
#: :mod:`tfdaemon.canio.checksums`; a test checks the two lists agree), and those that
#: take a ``data_id``.
ALGORITHMS: tuple[str, ...] = ("crc8_sae_j1850", "crc8_sae_j1850_data_id", "toyota", "subaru")
TAKES_DATA_ID: frozenset[str] = frozenset({"crc8_sae_j1850_data_id"})

# The alarm frames' contract with their DBC (encoded by :mod:`tfdaemon.canio.alarm`): the
# signals each message must have, checked here so that a bad alarm DBC is reported with
# every other problem of the file, at its line.
STATUS_SIGNALS: tuple[str, ...] = (
    *(f"STATE_{w}" for w in WHEELS),
    *(f"RULE_{w}" for w in WHEELS),
    "COUNTER",
    "CRC",
)
WHEEL_SIGNALS: tuple[str, ...] = ("STATE", "RULE", "THETA_HAT", "RESIDUAL", "COUNTER", "CRC")


def layout_problems(
    db: Any, status_message: str, wheel_messages: Mapping[str, str]
) -> list[tuple[str, str]]:
    """Problems of the alarm layout in ``db`` as (``"status"`` or wheel, text) pairs."""
    names = {m.name: m for m in db.messages}
    out: list[tuple[str, str]] = []
    wanted = [("status", status_message, STATUS_SIGNALS)] + [
        (w, name, WHEEL_SIGNALS) for w, name in wheel_messages.items()
    ]
    for key, name, sigs in wanted:
        msg = names.get(name)
        if msg is None:
            close = difflib.get_close_matches(name, list(names), n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            out.append((key, f"no message {name!r} in the alarm DBC{hint}"))
            continue
        have = {s.name: s for s in msg.signals}
        missing = [s for s in sigs if s not in have]
        if missing:
            out.append((key, f"{name} lacks signal(s) {', '.join(missing)}"))
            continue
        top = max(WheelState)
        for sig in [s for n, s in have.items() if n == "STATE" or n.startswith("STATE_")]:
            fits = (1 << (sig.length - (1 if sig.is_signed else 0))) - 1
            if sig.maximum is not None:
                fits = min(fits, int((sig.maximum - sig.offset) / sig.scale))
            if fits < int(top):
                out.append((key, f"{name}.{sig.name} cannot carry {top.name} ({int(top)}): "
                                 f"its range ends at {fits} (tfdaemon's own dbc/tfdaemon.dbc "
                                 "has the layout)"))
        crc = have["CRC"]
        aligned = (crc.byte_order == "little_endian" and crc.start % 8 == 0) or (
            crc.byte_order == "big_endian" and crc.start % 8 == 7
        )
        if crc.length != 8 or not aligned:
            out.append((key, f"{name}.CRC must be one whole byte (8 bits, aligned)"))
        if msg.is_fd:
            out.append((key, f"{name} is CAN FD: alarms are classical CAN"))
    return out


#: Values of ``signals.integrity.<msg>.frame_format`` (see :class:`IntegrityConfig`).
FRAME_FORMATS: tuple[str, ...] = ("auto", "classic", "fd")

#: The most data bytes a classic CAN frame carries.
CLASSIC_MAX_BYTES = 8

#: Speed units tfdaemon converts to rad/s (see :mod:`tfdaemon.canio.codec`).
SPEED_UNITS: tuple[str, ...] = ("rad/s", "rpm", "km/h", "m/s")

#: DBC unit spellings understood as one of :data:`SPEED_UNITS` when ``unit`` is omitted
#: (compared lower-case, spaces removed).
DBC_SPEED_UNIT_ALIASES: dict[str, str] = {
    "rad/s": "rad/s",
    "rad/sec": "rad/s",
    "rpm": "rpm",
    "1/min": "rpm",
    "km/h": "km/h",
    "kph": "km/h",
    "kmh": "km/h",
    "kmph": "km/h",
    "m/s": "m/s",
    "mps": "m/s",
}

#: DBC unit spellings of newton-metres (lower-case, spaces removed).
TORQUE_UNITS: frozenset[str] = frozenset({"nm", "n.m", "n*m", "n·m", "newtonmeter"})

DEFAULT_STATE_DIR = Path("/var/lib/tfdaemon")
THEORY: Literal["theory"] = "theory"
DESIGN: Literal["design"] = "design"

# --------------------------------------------------------------------------
# The frozen result
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class BusConfig:
    """The CAN interface (python-can ``can.Bus`` arguments).

    Attributes:
        interface: python-can interface name (``socketcan``, ``virtual``, ...).
        channel: the channel (``can0``, ``vcan0``).
        fd: open the bus in CAN FD mode.
        receive_own_messages: deliver our own alarm frames back to us.
        bitrate: bit rate [bit/s] for interfaces that set it; ``None`` for socketcan,
            whose bit rate belongs to ``ip link``.
    """

    interface: str = "socketcan"
    channel: str = "can0"
    fd: bool = False
    receive_own_messages: bool = False
    bitrate: int | None = None


@dataclass(frozen=True)
class SpeedSignal:
    """Where one wheel's speed comes from. ``unit`` is one of :data:`SPEED_UNITS`."""

    wheel: str
    message: str
    signal: str
    unit: str


#: Engine-speed units of a torque source's ``ratio`` -> factor to rad/s.
ENGINE_SPEED_UNITS: dict[str, float] = {"rpm": 2.0 * math.pi / 60.0, "rad/s": 1.0}


@dataclass(frozen=True)
class RatioSignal:
    """The engine speed a torque source's overall drive ratio is measured from: the
    ratio is ``omega_engine / omega_wheels`` (the mean of the source's wheels)."""

    message: str
    signal: str
    unit: str

    @property
    def factor_rad_s(self) -> float:
        return ENGINE_SPEED_UNITS[self.unit]


@dataclass(frozen=True)
class TorqueSource:
    """One torque contribution: ``gain * value`` [N m] is added to each of ``wheels``.

    ``value`` is the signal's physical (DBC-scaled) value; ``gain`` includes the sign that
    makes the result "positive brakes" and, for a shared source, the split (e.g. engine
    torque times the overall drive ratio divided by the number of driven wheels). A
    per-wheel entry ``{scale, sign}`` becomes ``gain = scale * sign`` on that one wheel.
    Contributions to one wheel are summed. With ``ratio`` the contribution is ``gain *
    value * omega_engine / omega_wheels``: the overall drive ratio of a gear-dependent
    driveline, measured (see :mod:`tfdaemon.canio.codec`).
    """

    message: str
    signal: str
    gain: float
    wheels: tuple[str, ...]
    ratio: RatioSignal | None = None


@dataclass(frozen=True)
class ChecksumConfig:
    """The checksum signal (one whole byte) and the registered algorithm that checks it."""

    signal: str
    algorithm: str
    data_id: int | None = None


@dataclass(frozen=True)
class IntegrityConfig:
    """Integrity checks of one input message.

    Attributes:
        message: the DBC message name.
        counter: rolling-counter signal, or None.
        checksum: checksum signal and algorithm, or None.
        timeout_periods: the message times out after this many periods without a frame.
        period_s: the message period [s] (``period_s`` of the config, else the DBC's
            GenMsgCycleTime), or None when neither is known.
        frame_format: which frames of the message are decoded: ``"classic"``, ``"fd"``,
            or ``"auto"`` (the DBC's flag; a message the DBC flags CAN FD that fits a
            classic frame, 8 bytes or less, is also decoded from classic frames).
    """

    message: str
    counter: str | None = None
    checksum: ChecksumConfig | None = None
    timeout_periods: float | None = None
    period_s: float | None = None
    frame_format: str = "auto"

    @property
    def timeout_s(self) -> float | None:
        """The timeout [s], or None when no timeout is configured."""
        if self.timeout_periods is None or self.period_s is None:
            return None
        return self.timeout_periods * self.period_s


@dataclass(frozen=True)
class SignalsConfig:
    """The signal mapping: what the codec decodes, for which wheel, in which unit.

    Attributes:
        speed: one entry per configured wheel, in :data:`WHEELS` order.
        torque: torque contributions (empty when ``torque_none``).
        torque_none: no torque signal is configured (``torque: none``). The codec reports
            0 N m with every speed sample of a wheel no torque source feeds (a warning
            is logged).
        integrity: integrity checks per input message.
    """

    speed: tuple[SpeedSignal, ...]
    torque: tuple[TorqueSource, ...] = ()
    torque_none: bool = False
    integrity: tuple[IntegrityConfig, ...] = ()

    def speed_for(self, wheel: str) -> SpeedSignal | None:
        for s in self.speed:
            if s.wheel == wheel:
                return s
        return None

    def integrity_for(self, message: str) -> IntegrityConfig | None:
        for i in self.integrity:
            if i.message == message:
                return i
        return None

    @property
    def messages(self) -> tuple[str, ...]:
        """Names of every message that carries a mapped signal, in first-use order."""
        names = [s.message for s in self.speed] + [t.message for t in self.torque]
        names += [t.ratio.message for t in self.torque if t.ratio is not None]
        return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class GivenGains:
    """Observer gains given in the config instead of designed at start-up.

    Attributes:
        L: observer feedback, 3 entries (eq. 11).
        P: the 3x3 symmetric positive definite matrix of the LMI (17) (row-major).
        gamma2: the gain of eq. (12)-(13) that multiplies B' P.
    """

    L: tuple[float, float, float]
    P: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    gamma2: float


DESIGN_OBJECTIVES = ("margin", "printed", "lemma")


@dataclass(frozen=True)
class ObserverConfig:
    """Observer settings as configured (the engine maps them onto core types).

    Attributes:
        gamma1: adaptation gain of eq. (12) [-].
        k_sgn: gain of the switching term [-].
        boundary_layer_rad_s: sgn boundary-layer width [rad/s]; 0 = exact sgn.
        theta_min, theta_max: projection bounds of theta_hat [-].
        theta_init: initial theta_hat [-] (defaults to band.theta_bar).
        max_substep_s: largest integration sub-step [s].
        gains: ``"design"`` (designed at start-up from Theorem 1) or :class:`GivenGains`.
        adapt_min_slip_m_s: excitation dead-zone of the adaptation law [m/s].
        design_objective: with ``gains: design``, "printed" (the default) or "lemma"
            (smallest Theorem 1 dbar), or "margin" (largest lambda_min(Q), real output
            injection).
        speed_ref_gain_per_s: vehicle-speed injection gain (see ObserverGains) [1/s].
        adapt_bandwidth_per_s: normalised-adaptation bandwidth (see ObserverGains) [1/s].
        slip_substep_s: largest sub-step while the wheel slips (see ObserverGains) [s].
        grip_bound: the rolling-grip bound on theta_hat (see ObserverGains).
        grip_bound_margin: the headroom the bound restores (see ObserverGains) [-].
        grip_bound_trigger: where the bound acts (see ObserverGains) [-].
    """

    gamma1: float = 200.0
    k_sgn: float = 0.05
    boundary_layer_rad_s: float = 0.1
    theta_min: float = 0.2
    theta_max: float = 6.0
    theta_init: float = PAPER_BAND.theta_bar
    max_substep_s: float = 0.01
    gains: Literal["design"] | GivenGains = DESIGN
    adapt_min_slip_m_s: float = 0.05
    design_objective: str = "printed"
    speed_ref_gain_per_s: float = 30.0
    adapt_bandwidth_per_s: float = 300.0
    slip_substep_s: float = 0.001
    grip_bound: bool = True
    grip_bound_margin: float = 0.3
    grip_bound_trigger: float = 0.03


_RULE_DEFAULTS: dict[str, Any] = {
    f.name: f.default for f in fields(RuleParams) if f.default is not MISSING
}


@dataclass(frozen=True)
class RulesConfig:
    """Fault-rule settings as configured; the fields of :class:`RuleParams`, except that
    ``residual_threshold_rad_s`` may be the marker ``"theory"`` (Theorem 1: (2/r) dbar),
    resolved by the engine."""

    residual_threshold_rad_s: float | Literal["theory"] = 5.0
    # the rest: RuleParams' own defaults (one place to change them)
    jump_trigger_samples: int = _RULE_DEFAULTS["jump_trigger_samples"]
    shift_trigger_samples: int = _RULE_DEFAULTS["shift_trigger_samples"]
    clear_samples: int = _RULE_DEFAULTS["clear_samples"]
    latch: bool = _RULE_DEFAULTS["latch"]
    excitation_min_slip_m_s: float = _RULE_DEFAULTS["excitation_min_slip_m_s"]
    excitation_hold_s: float = _RULE_DEFAULTS["excitation_hold_s"]
    stale_timeout_s: float = _RULE_DEFAULTS["stale_timeout_s"]
    min_speed_m_s: float = _RULE_DEFAULTS["min_speed_m_s"]
    common_mode_wheels: int = _RULE_DEFAULTS["common_mode_wheels"]
    common_mode_hold_s: float = _RULE_DEFAULTS["common_mode_hold_s"]
    lone_slip_min_s: float = _RULE_DEFAULTS["lone_slip_min_s"]
    differential_residual: bool = _RULE_DEFAULTS["differential_residual"]
    arm_learning_s: float = _RULE_DEFAULTS["arm_learning_s"]
    breakaway_dtheta_min: float = _RULE_DEFAULTS["breakaway_dtheta_min"]
    breakaway_window_s: float = _RULE_DEFAULTS["breakaway_window_s"]
    breakaway_drift_per_s: float = _RULE_DEFAULTS["breakaway_drift_per_s"]
    breakaway_step_readings: int = _RULE_DEFAULTS["breakaway_step_readings"]
    breakaway_step_at_once_dtheta: float = _RULE_DEFAULTS["breakaway_step_at_once_dtheta"]
    breakaway_step_at_once_ratio: float = _RULE_DEFAULTS["breakaway_step_at_once_ratio"]
    breakaway_step_at_once_lone: bool = _RULE_DEFAULTS["breakaway_step_at_once_lone"]
    breakaway_theta_max: float = _RULE_DEFAULTS["breakaway_theta_max"]
    breakaway_band_readings: int = _RULE_DEFAULTS["breakaway_band_readings"]
    breakaway_gain_readings: int = _RULE_DEFAULTS["breakaway_gain_readings"]
    slide_error: float = _RULE_DEFAULTS["slide_error"]
    sensor_fault_s: float = _RULE_DEFAULTS["sensor_fault_s"]

    def to_rule_params(self, theory_threshold_rad_s: float | None = None) -> RuleParams:
        """The core :class:`RuleParams`, with ``"theory"`` replaced by the given value.

        Raises:
            ValueError: the threshold is ``"theory"`` and no value is given.
        """
        thr = self.residual_threshold_rad_s
        if thr == THEORY:
            if theory_threshold_rad_s is None:
                raise ValueError("residual_threshold_rad_s is 'theory': give the value")
            thr = theory_threshold_rad_s
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw["residual_threshold_rad_s"] = float(thr)
        return RuleParams(**kw)


@dataclass(frozen=True)
class AlarmConfig:
    """Alarm frames sent on the bus (layout: :mod:`tfdaemon.canio.alarm`).

    Attributes:
        enabled: send alarm frames.
        dbc: the DBC that defines the alarm messages (default: the vehicle DBC).
        status_message: the summary message (all wheels' state and rule).
        wheel_messages: per wheel (in :data:`WHEELS` order) the detail message, as
            ``(wheel, message)`` pairs; empty to send the summary only.
        cycle_s: cyclic send period [s].
        send_on_change: also send at once when a wheel's state or rule changes.
    """

    enabled: bool = True
    dbc: Path | None = None
    status_message: str = "TFD_STATUS"
    wheel_messages: tuple[tuple[str, str], ...] = tuple((w, f"TFD_WHEEL_{w}") for w in WHEELS)
    cycle_s: float = 0.1
    send_on_change: bool = True


@dataclass(frozen=True)
class MetricsConfig:
    """Prometheus endpoint. ``address`` defaults to loopback: never every interface."""

    enabled: bool = True
    address: str = "127.0.0.1"
    port: int = 9712


@dataclass(frozen=True)
class Config:
    """A validated configuration. ``db`` and ``alarm_db`` are the loaded cantools
    databases (``alarm_db`` is ``db`` when the alarm messages live in the vehicle DBC,
    None when alarms are disabled)."""

    source: Path | None
    bus: BusConfig
    dbc: Path
    dbc_strict: bool
    signals: SignalsConfig
    vehicle: VehicleParams
    tire: TireParams
    band: ThetaBand
    observer: ObserverConfig
    rules: RulesConfig
    alarm: AlarmConfig
    metrics: MetricsConfig
    state_dir: Path | None
    queue_size: int
    warnings: tuple[str, ...] = ()
    db: Any = field(default=None, compare=False, repr=False)
    alarm_db: Any = field(default=None, compare=False, repr=False)

    def resolve_state_dir(self, environ: Mapping[str, str] | None = None) -> Path:
        """The state directory, resolved at use (not at parse) so that systemd's
        ``StateDirectory=`` (exported as ``$STATE_DIRECTORY``, possibly a colon-separated
        list: the first is used) applies to the running daemon: ``state_dir`` if
        configured, else ``$STATE_DIRECTORY``, else ``/var/lib/tfdaemon``."""
        if self.state_dir is not None:
            return self.state_dir
        env = os.environ if environ is None else environ
        sd = env.get("STATE_DIRECTORY", "")
        first = sd.split(":")[0].strip()
        return Path(first) if first else DEFAULT_STATE_DIR


# --------------------------------------------------------------------------
# YAML with line numbers
# --------------------------------------------------------------------------

KeyPath = tuple[str | int, ...]


def _dotted(path: KeyPath) -> str:
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += f".{p}" if out else str(p)
    return out or "<top level>"


class _Loader(yaml.SafeLoader):
    """SafeLoader; composition only (the walk below builds the data)."""


def yaml_error_at(err: yaml.YAMLError) -> tuple[str, str]:
    """``("line L, column C", what is wrong)`` of a YAML error, for a person ("" for
    an error without a place).

    PyYAML's marks are 0-based. A scanner error's problem mark is where the scanner
    noticed the problem, not where it is: a key without its ``:`` is noticed at the next
    token, a line or (past blank and comment lines) several later. Its context mark is
    the start of the token being scanned (that key, an unclosed quote): the line to
    fix. A parser error's problem mark is the token that does not fit, its context mark
    the start of the collection it is in.
    """
    if not isinstance(err, yaml.MarkedYAMLError):
        return "", str(err)
    pm, cm = err.problem_mark, err.context_mark
    scanner = isinstance(err, yaml.scanner.ScannerError)
    at, other = (cm, pm) if scanner and cm is not None else (pm or cm, cm if pm else None)
    what = err.problem or err.context or str(err)
    if err.context and err.problem:
        what += f" ({err.context}"
        if other is not None and at is not None and other.line != at.line:
            what += "; noticed at" if scanner else " begun at"
            what += f" line {other.line + 1}, column {other.column + 1}"
        what += ")"
    if at is None:
        return "", what
    return f"line {at.line + 1}, column {at.column + 1}", what


def _parse_yaml(text: str) -> tuple[Any, dict[KeyPath, int], list[str]]:
    """YAML text -> (data, line of every key path (1-based), problems)."""
    lines: dict[KeyPath, int] = {}
    problems: list[str] = []
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, lines, problems

        def walk(n: yaml.Node, path: KeyPath) -> Any:
            if isinstance(n, yaml.MappingNode):
                loader.flatten_mapping(n)
                out: dict[Any, Any] = {}
                for knode, vnode in n.value:
                    key = loader.construct_object(knode, deep=True)
                    kline = knode.start_mark.line + 1
                    if not isinstance(key, str | int) or isinstance(key, bool):
                        problems.append(
                            f"{_dotted(path)} (line {kline}): key {key!r} is not a name"
                        )
                        continue
                    if key in out:
                        problems.append(f"{_dotted((*path, key))} (line {kline}): duplicate key")
                    lines[(*path, key)] = kline
                    out[key] = walk(vnode, (*path, key))
                return out
            if isinstance(n, yaml.SequenceNode):
                items = []
                for i, item in enumerate(n.value):
                    lines[(*path, i)] = item.start_mark.line + 1
                    items.append(walk(item, (*path, i)))
                return items
            return loader.construct_object(n, deep=True)

        lines[()] = node.start_mark.line + 1
        return walk(node, ()), lines, problems
    finally:
        loader.dispose()


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------

_MISSING: Any = object()


def _suggest(name: object, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(str(name), list(choices), n=3, cutoff=0.6)
    return f"; did you mean {', '.join(close)}?" if close else ""


class _Checker:
    """Collects problems and warnings, each prefixed with its key path and line."""

    def __init__(self, lines: Mapping[KeyPath, int], overridden: set[KeyPath]) -> None:
        self.lines = lines
        self.overridden = overridden
        self.problems: list[str] = []
        self.warnings: list[str] = []
        #: per loaded database (by id) that imports others (opendbc's CM_ "IMPORT"):
        #: what to add to a "no message" problem
        self.import_hints: dict[int, str] = {}

    def where(self, path: KeyPath) -> str:
        for i in range(len(path), -1, -1):
            p = path[:i]
            if p in self.overridden:
                return f"{_dotted(path)} (override)"
            if p in self.lines:
                return f"{_dotted(path)} (line {self.lines[p]})"
        return _dotted(path)

    def error(self, path: KeyPath, msg: str) -> None:
        self.problems.append(f"{self.where(path)}: {msg}")

    def warn(self, path: KeyPath, msg: str) -> None:
        self.warnings.append(f"{self.where(path)}: {msg}")

    # -- structure --------------------------------------------------------

    def mapping(
        self, value: Any, path: KeyPath, allowed: Iterable[str], *, none_ok: bool = True
    ) -> dict[Any, Any] | None:
        """``value`` as a mapping (None -> {} if ``none_ok``); reports unknown keys."""
        if value is None and none_ok:
            return {}
        if not isinstance(value, dict):
            self.error(path, f"must be a mapping, got {_typename(value)}")
            return None
        allowed = list(allowed)
        for k in value:
            if k not in allowed:
                self.error((*path, k), "unknown key" + _suggest(k, allowed))
        return value

    def get(self, m: Mapping[Any, Any], key: str, path: KeyPath, default: Any) -> Any:
        if key in m:
            return m[key]
        if default is _MISSING:
            self.error((*path, key), "missing required key")
        return default

    def number(
        self,
        m: Mapping[Any, Any],
        key: str,
        path: KeyPath,
        default: Any = _MISSING,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        integer: bool = False,
        optional: bool = False,
    ) -> Any:
        """A finite number (int if ``integer``) checked against bounds, or ``_MISSING``."""
        v = self.get(m, key, path, default)
        if v is _MISSING or (v is None and optional):
            return v
        p = (*path, key)
        if integer:
            if not isinstance(v, int) or isinstance(v, bool):
                self.error(p, f"must be an integer, got {_typename(v)} {v!r}")
                return _MISSING
        elif not is_number(v):
            self.error(p, f"must be a number, got {_typename(v)} {v!r}")
            return _MISSING
        if not math.isfinite(v):
            self.error(p, f"must be finite, got {v!r}")
            return _MISSING
        if gt is not None and not v > gt:
            self.error(p, f"must be > {gt:g}, got {v!r}")
            return _MISSING
        if ge is not None and not v >= ge:
            self.error(p, f"must be >= {ge:g}, got {v!r}")
            return _MISSING
        if le is not None and not v <= le:
            self.error(p, f"must be <= {le:g}, got {v!r}")
            return _MISSING
        return v if integer else float(v)

    def boolean(self, m: Mapping[Any, Any], key: str, path: KeyPath, default: Any) -> Any:
        v = self.get(m, key, path, default)
        if v is _MISSING:
            return v
        if not isinstance(v, bool):
            self.error((*path, key), f"must be true or false, got {_typename(v)} {v!r}")
            return _MISSING
        return v

    def string(
        self,
        m: Mapping[Any, Any],
        key: str,
        path: KeyPath,
        default: Any = _MISSING,
        *,
        optional: bool = False,
    ) -> Any:
        v = self.get(m, key, path, default)
        if v is _MISSING or (v is None and optional):
            return v
        if not isinstance(v, str) or not v.strip():
            self.error((*path, key), f"must be a non-empty string, got {_typename(v)} {v!r}")
            return _MISSING
        return v


def _typename(v: object) -> str:
    if v is None:
        return "null"
    return {dict: "mapping", list: "list", str: "string", bool: "boolean"}.get(
        type(v), type(v).__name__
    )


def _ok(*values: Any) -> bool:
    return all(v is not _MISSING for v in values)


# --------------------------------------------------------------------------
# DBC handling
# --------------------------------------------------------------------------


def _load_dbc(ck: _Checker, path: KeyPath, file: Path, strict: bool) -> Any:
    """Load a DBC (or any cantools format) or report why not; returns None on failure."""
    if not file.is_file():
        ck.error(path, f"DBC file not found: {file}")
        return None
    try:
        db, unflagged = _cantools_load(file, strict)
    except Exception as err:  # cantools raises many types; report its message
        hint = ""
        if strict:
            try:
                _cantools_load(file, False)
                hint = " (it loads with dbc_strict: false)"
            except Exception:
                pass
        ck.error(path, f"cannot load DBC {file}: {err}{hint}")
        return None
    for m in unflagged:
        ck.warn(
            path,
            f"{m.name} has the frame ID 0x{m.frame_id:X}, more than 11 bits, but {file.name} "
            "does not mark it extended (a DBC writes a 29-bit ID with bit 31 set, "
            f"BO_ {m.frame_id | 0x80000000}): it is taken as a 29-bit ID",
        )
    if not hasattr(db, "messages"):
        ck.error(path, f"{file} is not a CAN database")
        return None
    imports = _dbc_imports(file)
    them = ", ".join(imports[:3]) + (", ..." if len(imports) > 3 else "")
    if not db.messages:
        # one problem, not one "no message X" per mapped signal (the callers skip those)
        if imports:
            why = (
                f"; it imports {them} (CM_ \"IMPORT ...\"), which cantools does not "
                "follow: it looks like an opendbc generator template, use the generated "
                "DBC (opendbc/dbc/*_generated.dbc)"
            )
        else:
            why = (
                ": is it a template that must be generated first (as opendbc's "
                "dbc/generator/ files are), or a fragment of the vehicle's DBC?"
            )
        ck.error(path, f"{file} loads but defines no messages (no BO_ entry){why}")
        return None
    if imports:
        what = (
            f"{file.name} imports {them} (CM_ \"IMPORT ...\"), which cantools does not "
            "follow: the messages defined there are missing (opendbc's generated DBC has them)"
        )
        ck.warn(path, what)
        ck.import_hints[id(db)] = what
    return db


#: Where a DBC names a message by its ID: ``BO_ 123``, ``CM_ BO_ 123``, ``CM_ SG_ 123``,
#: ``BA_ "x" BO_ 123``, ``VAL_ 123``, ...
_DBC_ID_REF = r"\b(BO_|SG_|VAL_|SIG_VALTYPE_|BO_TX_BU_|SG_MUL_VAL_|SIG_GROUP_)(\s+)(\d+)\b"


def _cantools_load(file: Path, strict: bool) -> tuple[Any, list[Any]]:
    """cantools' database of ``file``, and the messages of it whose ID the DBC writes as
    more than 11 bits without the extended flag (bit 31 of the ``BO_`` ID).

    cantools refuses such a DBC whole, strict or not ("Standard frame id ... is more
    than 11 bits"); opendbc's Honda DBCs have some. An 11-bit ID cannot exceed 0x7FF,
    so those IDs are read as the 29-bit IDs they are (the flag is set wherever the DBC
    names the message by ID) and the DBC loaded again.

    Raises:
        Exception: what cantools raises for the file (with those IDs read as 29-bit).
    """
    import re

    import cantools

    try:
        return cantools.database.load_file(str(file), strict=strict), []
    except Exception as err:
        if "is more than 11 bits" not in str(err) or file.suffix.lower() != ".dbc":
            raise
        try:
            text = file.read_text(encoding="cp1252", errors="replace")
        except OSError:
            raise err from None
        ids = {int(n) for n in re.findall(r"^\s*BO_\s+(\d+)\s", text, flags=re.MULTILINE)}
        bad = {n for n in ids if 0x7FF < n < 0x80000000}

        def flag(m: re.Match[str]) -> str:
            n = int(m.group(3))
            return m.group(0) if n not in bad else f"{m.group(1)}{m.group(2)}{n | 0x80000000}"

        # (the same lines: a problem that remains is reported at its line)
        db: Any = cantools.database.load_string(
            re.sub(_DBC_ID_REF, flag, text), database_format="dbc", strict=strict
        )
        return db, [m for m in db.messages if m.is_extended_frame and m.frame_id in bad]


def _dbc_imports(file: Path) -> list[str]:
    """The files a DBC imports with opendbc's ``CM_ "IMPORT name";`` lines (which cantools
    reads as comments), in order; [] for any other file."""
    import re

    try:
        text = file.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    return re.findall(r'^\s*CM_\s+"IMPORT\s+([^"]+?)\s*"\s*;', text, flags=re.MULTILINE)


def _find_message(ck: _Checker, db: Any, ref: Any, path: KeyPath) -> Any:
    """The cantools Message named (or with the frame ID) ``ref``, or None (reported)."""
    if db is None:
        return None
    if is_number(ref) and isinstance(ref, int):
        for m in db.messages:
            if m.frame_id == ref:
                return m
        hint = f" ({ck.import_hints[id(db)]})" if id(db) in ck.import_hints else ""
        ck.error(path, f"no message with frame ID 0x{ref:X} in the DBC{hint}")
        return None
    for m in db.messages:
        if m.name == ref:
            return m
    hint = _suggest(ref, (m.name for m in db.messages))
    if id(db) in ck.import_hints:
        hint += f" ({ck.import_hints[id(db)]})"
    ck.error(path, f"no message {ref!r} in the DBC{hint}")
    return None


def _find_signal(ck: _Checker, msg: Any, name: Any, path: KeyPath) -> Any:
    if msg is None:
        return None
    for s in msg.signals:
        if s.name == name:
            if s.multiplexer_ids:
                ck.error(path, f"signal {name!r} of {msg.name} is multiplexed: not supported")
                return None
            return s
    ck.error(
        path,
        f"no signal {name!r} in message {msg.name}" + _suggest(name, (s.name for s in msg.signals)),
    )
    return None


def _whole_byte(sig: Any) -> int | None:
    """Index of the byte an 8-bit byte-aligned signal occupies, else None."""
    if sig.length != 8:
        return None
    if sig.byte_order == "little_endian" and sig.start % 8 == 0:
        return int(sig.start // 8)
    if sig.byte_order == "big_endian" and sig.start % 8 == 7:
        return int(sig.start // 8)
    return None


# --------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------

_TOP_KEYS = (
    "bus",
    "dbc",
    "dbc_strict",
    "signals",
    "vehicle",
    "tire",
    "band",
    "observer",
    "rules",
    "alarm",
    "metrics",
    "state_dir",
    "queue_size",
)


def _resolve(base_dir: Path, p: str) -> Path:
    q = Path(os.path.expanduser(p))
    return q if q.is_absolute() else (base_dir / q).resolve()


def _bus(ck: _Checker, raw: Any) -> BusConfig | None:
    path: KeyPath = ("bus",)
    m = ck.mapping(raw, path, ("interface", "channel", "fd", "receive_own_messages", "bitrate"))
    if m is None:
        return None
    d = BusConfig()
    interface = ck.string(m, "interface", path, d.interface)
    channel = m.get("channel", d.channel)
    if isinstance(channel, int) and not isinstance(channel, bool):
        channel = str(channel)  # e.g. "channel: 0" for a PCAN/Kvaser index
    elif not isinstance(channel, str) or not channel:
        ck.error((*path, "channel"), f"must be a non-empty string, got {channel!r}")
        channel = _MISSING
    fd = ck.boolean(m, "fd", path, d.fd)
    own = ck.boolean(m, "receive_own_messages", path, d.receive_own_messages)
    bitrate = ck.number(m, "bitrate", path, None, gt=0, integer=True, optional=True)
    if _ok(interface):
        try:
            from can.interfaces import VALID_INTERFACES

            if interface not in VALID_INTERFACES:
                ck.error(
                    (*path, "interface"),
                    f"unknown python-can interface {interface!r}"
                    + _suggest(interface, VALID_INTERFACES),
                )
        except ImportError:  # pragma: no cover - python-can is a dependency
            pass
        if interface == "socketcan" and bitrate not in (None, _MISSING):
            ck.warn(
                (*path, "bitrate"),
                "not used by socketcan (set it with `ip link set can0 type can bitrate ...`)",
            )
    if not _ok(interface, channel, fd, own, bitrate):
        return None
    return BusConfig(interface, channel, fd, own, bitrate)


def _speed(ck: _Checker, raw: Any, db: Any, uses: _Uses) -> tuple[SpeedSignal, ...]:
    path: KeyPath = ("signals", "speed")
    m = ck.mapping(raw, path, WHEELS, none_ok=False)
    if m is None:
        return ()
    if not m:
        ck.error(path, "no wheel configured (need at least one of FL, FR, RL, RR)")
        return ()
    out = []
    for wheel in WHEELS:
        if wheel not in m:
            continue
        wp = (*path, wheel)
        e = ck.mapping(m[wheel], wp, ("message", "signal", "unit"), none_ok=False)
        if e is None:
            continue
        msg_ref = ck.get(e, "message", wp, _MISSING)
        sig_name = ck.string(e, "signal", wp)
        unit = ck.string(e, "unit", wp, None, optional=True)
        if unit not in (None, _MISSING) and unit not in SPEED_UNITS:
            ck.error((*wp, "unit"), f"unit {unit!r} is not one of {', '.join(SPEED_UNITS)}")
            unit = _MISSING
        msg = _find_message(ck, db, msg_ref, (*wp, "message")) if msg_ref is not _MISSING else None
        sig = _find_signal(ck, msg, sig_name, (*wp, "signal")) if _ok(sig_name) else None
        if sig is not None:
            dbc_unit = DBC_SPEED_UNIT_ALIASES.get((sig.unit or "").lower().replace(" ", ""))
            if unit is None:
                if dbc_unit is None:
                    ck.error(
                        (*wp, "unit"),
                        f"missing, and the DBC unit {sig.unit!r} of {sig.name} is not one of "
                        f"{', '.join(SPEED_UNITS)}",
                    )
                    unit = _MISSING
                else:
                    unit = dbc_unit
            elif _ok(unit) and dbc_unit is not None and dbc_unit != unit:
                ck.warn((*wp, "unit"), f"{unit} given, but the DBC says {sig.unit!r}")
            if msg is not None:  # (a signal was found in it)
                uses.setdefault(msg.name, (msg, (*wp, "message")))
        if msg is not None and sig is not None and _ok(unit):
            out.append(SpeedSignal(wheel, msg.name, sig.name, unit))
    if out and len(out) < len(WHEELS):
        missing = [w for w in WHEELS if all(s.wheel != w for s in out)]
        ck.warn(path, f"no speed for {', '.join(missing)}: those wheels stay INIT")
    return tuple(out)


#: Mapped messages by name: the cantools message and the key path of its first use.
_Uses = dict[str, tuple[Any, KeyPath]]


def _check_frame_format(
    ck: _Checker, msg: Any, path: KeyPath, bus_fd: bool | None, integ: IntegrityConfig | None
) -> None:
    """The frames the codec will decode for ``msg`` can arrive on the bus (see
    :class:`IntegrityConfig`.frame_format); ``path`` is the message's first use."""
    name, n = msg.name, msg.length
    ff = integ.frame_format if integ is not None else "auto"
    fpath: KeyPath = ("signals", "integrity", name, "frame_format")
    if ff == "classic":
        if n > CLASSIC_MAX_BYTES:
            ck.error(
                fpath,
                f"classic, but {name} is {n} bytes long in the DBC: a classic frame holds "
                f"at most {CLASSIC_MAX_BYTES}",
            )
        return
    if ff == "fd":
        if bus_fd is False:
            ck.error(fpath, f"fd, but bus.fd is false: no CAN FD frame of {name} is received")
        return
    if not msg.is_fd or bus_fd is not False:
        return
    if n > CLASSIC_MAX_BYTES:
        ck.error(
            path,
            f"{name} is a CAN FD message of {n} bytes (a classic frame holds at most "
            f"{CLASSIC_MAX_BYTES}) but bus.fd is false",
        )
        return
    ck.warn(
        path,
        f"the DBC flags {name} CAN FD, but it is {n} bytes long: classic frames of it are "
        "decoded (a warning is logged when the first arrives). Set bus.fd: true only if the "
        f"bus carries CAN FD frames; signals.integrity.{name}.frame_format: classic (or fd) "
        "says which and silences this",
    )


def _message_signal(ck: _Checker, db: Any, e: Mapping[Any, Any], path: KeyPath) -> tuple[Any, Any]:
    """The DBC message and signal an entry's ``message`` and ``signal`` name (None where
    not found; each problem reported at its key)."""
    msg_ref = ck.get(e, "message", path, _MISSING)
    sig_name = ck.string(e, "signal", path)
    msg = _find_message(ck, db, msg_ref, (*path, "message")) if msg_ref is not _MISSING else None
    sig = _find_signal(ck, msg, sig_name, (*path, "signal")) if _ok(sig_name) else None
    return msg, sig


def _torque_signal(
    ck: _Checker, db: Any, e: Mapping[Any, Any], path: KeyPath, uses: _Uses,
    percent: bool = False,
) -> tuple[Any, Any]:
    msg, sig = _message_signal(ck, db, e, path)
    if sig is not None:
        if msg is not None:  # (a signal was found in it)
            uses.setdefault(msg.name, (msg, (*path, "message")))
        unit = (sig.unit or "").lower().replace(" ", "")
        if percent:
            if unit not in ("%", "percent", "pct", ""):
                ck.warn((*path, "signal"), f"{sig.name} has unit {sig.unit!r}, but "
                        "percent_of_nm reads it as a percentage")
        elif unit not in TORQUE_UNITS:
            ck.warn(
                (*path, "signal"),
                f"{sig.name} has unit {sig.unit!r}, not N m: the gain/scale must make it N m",
            )
    return msg, sig


def _ratio_signal(ck: _Checker, db: Any, raw: Any, path: KeyPath, uses: _Uses) -> Any:
    """A torque source's ``ratio`` (the engine speed): None when absent, a
    :class:`RatioSignal`, or _MISSING after an error."""
    if raw is None:
        return None
    e = ck.mapping(raw, path, ("message", "signal", "unit"), none_ok=False)
    if e is None:
        return _MISSING
    msg, sig = _message_signal(ck, db, e, path)
    unit = ck.string(e, "unit", path, None, optional=True)
    if unit not in (None, _MISSING) and unit not in ENGINE_SPEED_UNITS:
        ck.error((*path, "unit"), f"unit {unit!r} is not one of {', '.join(ENGINE_SPEED_UNITS)}")
        unit = _MISSING
    if sig is not None and unit is None:
        dbc = (sig.unit or "").lower().replace(" ", "")
        unit = dbc if dbc in ENGINE_SPEED_UNITS else None
        if unit is None:
            ck.error((*path, "unit"), f"missing, and the DBC unit {sig.unit!r} of {sig.name} "
                     f"is not one of {', '.join(ENGINE_SPEED_UNITS)}")
            unit = _MISSING
    if msg is None or sig is None or not _ok(unit):
        return _MISSING
    uses.setdefault(msg.name, (msg, (*path, "message")))
    return RatioSignal(msg.name, sig.name, unit)


def _torque(
    ck: _Checker, raw: Any, db: Any, uses: _Uses, present: bool
) -> tuple[tuple[TorqueSource, ...], bool]:
    path: KeyPath = ("signals", "torque")
    if raw is None or raw == "none":
        ck.warn(
            path,
            ("none" if present else "not configured")
            + ": no torque signal, torque is taken as 0 N m (the observer then sees "
            "free-rolling wheels)",
        )
        return (), True
    out: list[TorqueSource] = []
    sources: Any = None
    if isinstance(raw, list):
        sources = raw
        spath: KeyPath = path
    else:
        m = ck.mapping(raw, path, (*WHEELS, "sources"), none_ok=False)
        if m is None:
            return (), False
        spath = (*path, "sources")
        sources = m.get("sources")
        for wheel in WHEELS:
            if wheel not in m:
                continue
            entries = m[wheel] if isinstance(m[wheel], list) else [m[wheel]]
            for i, ent in enumerate(entries):
                ep: KeyPath = (*path, wheel, i) if isinstance(m[wheel], list) else (*path, wheel)
                e = ck.mapping(ent, ep, ("message", "signal", "scale", "sign"), none_ok=False)
                if e is None:
                    continue
                msg, sig = _torque_signal(ck, db, e, ep, uses)
                scale = ck.number(e, "scale", ep, 1.0)
                if _ok(scale) and scale == 0:
                    ck.error((*ep, "scale"), "must not be 0")
                    scale = _MISSING
                sign = e.get("sign", 1)
                if sign not in (1, -1) or isinstance(sign, bool | float):
                    ck.error((*ep, "sign"), f"must be +1 or -1, got {sign!r}")
                    sign = _MISSING
                if msg is not None and sig is not None and _ok(scale, sign):
                    out.append(TorqueSource(msg.name, sig.name, float(scale * sign), (wheel,)))
        if sources is None and not out and not any(w in m for w in WHEELS):
            ck.error(path, "no torque configured: give wheels FL..RR, sources, or none")
    if sources is not None:
        if not isinstance(sources, list):
            ck.error(spath, f"must be a list, got {_typename(sources)}")
            sources = []
        for i, ent in enumerate(sources):
            ep = (*spath, i)
            e = ck.mapping(
                ent, ep, ("message", "signal", "gain", "wheels", "ratio", "percent_of_nm"),
                none_ok=False)
            if e is None:
                continue
            pct = ck.number(e, "percent_of_nm", ep, None, gt=0.0, optional=True)
            msg, sig = _torque_signal(ck, db, e, ep, uses, percent="percent_of_nm" in e)
            ratio = _ratio_signal(ck, db, e.get("ratio"), (*ep, "ratio"), uses)
            gain = ck.number(e, "gain", ep)
            if _ok(gain) and gain == 0:
                ck.error((*ep, "gain"), "must not be 0")
                gain = _MISSING
            if _ok(gain, pct) and pct is not None:
                gain = gain * pct / 100.0  # a percentage of that torque
            wheels = ck.get(e, "wheels", ep, _MISSING)
            if _ok(wheels):
                if not isinstance(wheels, list) or not wheels:
                    ck.error((*ep, "wheels"), "must be a non-empty list of FL, FR, RL, RR")
                    wheels = _MISSING
                else:
                    for j, w in enumerate(wheels):
                        if w not in WHEELS:
                            ck.error(
                                (*ep, "wheels", j),
                                f"unknown wheel {w!r}: not one of FL, FR, RL, RR"
                                + _suggest(w, WHEELS),
                            )
                            wheels = _MISSING
                            break
                    if _ok(wheels) and len(set(wheels)) != len(wheels):
                        ck.error((*ep, "wheels"), "a wheel is listed twice")
                        wheels = _MISSING
            if msg is not None and sig is not None and _ok(gain, wheels, ratio):
                order = tuple(w for w in WHEELS if w in wheels)
                out.append(TorqueSource(msg.name, sig.name, float(gain), order,
                                        ratio if isinstance(ratio, RatioSignal) else None))
    return tuple(out), False


def _integrity(ck: _Checker, raw: Any, db: Any, mapped: set[str]) -> tuple[IntegrityConfig, ...]:
    path: KeyPath = ("signals", "integrity")
    if raw is None:
        return ()
    if not isinstance(raw, dict):
        ck.error(path, f"must be a mapping of message name to checks, got {_typename(raw)}")
        return ()
    out = []
    for name, ent in raw.items():
        ip = (*path, name)
        e = ck.mapping(
            ent,
            ip,
            ("counter", "checksum", "timeout_periods", "period_s", "frame_format"),
            none_ok=False,
        )
        if e is None:
            continue
        msg = _find_message(ck, db, name, ip)
        if msg is not None and mapped and msg.name not in mapped:
            ck.error(ip, f"{msg.name} carries no mapped speed or torque signal")
        counter = ck.string(e, "counter", ip, None, optional=True)
        if msg is not None and counter not in (None, _MISSING):
            csig = _find_signal(ck, msg, counter, (*ip, "counter"))
            if csig is not None and (
                csig.is_signed or csig.conversion.is_float or csig.scale != 1 or csig.offset != 0
            ):
                ck.error((*ip, "counter"), f"{counter} is not an unsigned raw integer")
                counter = _MISSING
            elif csig is None:
                counter = _MISSING
        checksum: Any = None
        if "checksum" in e:
            cp = (*ip, "checksum")
            c = ck.mapping(e["checksum"], cp, ("signal", "algorithm", "data_id"), none_ok=False)
            if c is None:
                checksum = _MISSING
            else:
                csig_name = ck.string(c, "signal", cp)
                algo = ck.string(c, "algorithm", cp)
                data_id = ck.number(
                    c, "data_id", cp, None, ge=0, le=0xFFFF, integer=True, optional=True
                )
                if _ok(algo) and algo not in ALGORITHMS:
                    ck.error(
                        (*cp, "algorithm"),
                        f"unknown algorithm {algo!r}; known: {', '.join(ALGORITHMS)}"
                        + _suggest(algo, ALGORITHMS),
                    )
                    algo = _MISSING
                if _ok(algo, data_id) and data_id is not None and algo not in TAKES_DATA_ID:
                    ck.error((*cp, "data_id"), f"algorithm {algo} takes no data_id")
                    data_id = _MISSING
                sig = _find_signal(ck, msg, csig_name, (*cp, "signal")) if _ok(csig_name) else None
                if sig is not None and _whole_byte(sig) is None:
                    ck.error(
                        (*cp, "signal"), f"{sig.name} must be one whole byte (8 bits, aligned)"
                    )
                    sig = None
                if msg is not None and sig is None:
                    checksum = _MISSING
                elif _ok(csig_name, algo, data_id):
                    checksum = ChecksumConfig(csig_name, algo, data_id)
                else:
                    checksum = _MISSING
        periods = ck.number(e, "timeout_periods", ip, None, gt=0, optional=True)
        period = ck.number(e, "period_s", ip, None, gt=0, optional=True)
        if period is None and msg is not None and msg.cycle_time:
            period = msg.cycle_time / 1000.0
        if periods not in (None, _MISSING) and period is None and msg is not None:
            ck.error(
                (*ip, "timeout_periods"),
                f"{msg.name} has no GenMsgCycleTime in the DBC: give period_s",
            )
            periods = _MISSING
        ff = ck.string(e, "frame_format", ip, "auto")
        if _ok(ff) and ff not in FRAME_FORMATS:
            ck.error(
                (*ip, "frame_format"),
                f"{ff!r} is not one of {', '.join(FRAME_FORMATS)}" + _suggest(ff, FRAME_FORMATS),
            )
            ff = _MISSING
        if msg is not None and _ok(counter, checksum, periods, period, ff):
            out.append(IntegrityConfig(msg.name, counter, checksum, periods, period, ff))
    return tuple(out)


def _signals(ck: _Checker, raw: Any, db: Any, bus_fd: bool | None) -> SignalsConfig | None:
    path: KeyPath = ("signals",)
    m = ck.mapping(raw, path, ("speed", "torque", "integrity"), none_ok=False)
    if m is None:
        return None
    speed: tuple[SpeedSignal, ...] = ()
    uses: _Uses = {}
    if "speed" in m:
        speed = _speed(ck, m["speed"], db, uses)
    else:
        ck.error((*path, "speed"), "missing required key")
    torque, none = _torque(ck, m.get("torque"), db, uses, "torque" in m)
    mapped = {s.message for s in speed} | {t.message for t in torque}
    integrity = _integrity(ck, m.get("integrity"), db, mapped)
    if db is None:
        return None
    by_msg = {i.message: i for i in integrity}
    for name, (msg, first) in uses.items():
        _check_frame_format(ck, msg, first, bus_fd, by_msg.get(name))
    # one source per (message, signal) and wheel
    seen: dict[tuple[str, str, str], int] = {}
    for t in torque:
        for w in t.wheels:
            key = (t.message, t.signal, w)
            seen[key] = seen.get(key, 0) + 1
            if seen[key] == 2:
                ck.error(
                    (*path, "torque"),
                    f"{t.message}.{t.signal} is added to {w} twice",
                )
    if not none and torque:
        fed = {w for t in torque for w in t.wheels}
        unfed = [s.wheel for s in speed if s.wheel not in fed]
        if unfed:
            ck.warn((*path, "torque"), f"no torque for {', '.join(unfed)}: taken as 0 N m")
    return SignalsConfig(speed, torque, none, integrity)


def _physical(
    ck: _Checker, raw: Any, name: str, cls: type, default: Any, rules: Mapping[str, str]
) -> Any:
    """vehicle / tire / band: each field overrides the default; ``rules`` field -> '>0'|'>=0'."""
    path: KeyPath = (name,)
    names = [f.name for f in fields(cls)]
    m = ck.mapping(raw, path, names)
    if m is None:
        return None
    kw = {}
    good = True
    for f in names:
        rule = rules.get(f)
        v = ck.number(
            m,
            f,
            path,
            getattr(default, f),
            gt=0 if rule == ">0" else None,
            ge=0 if rule == ">=0" else None,
        )
        good &= _ok(v)
        kw[f] = v
    if not good:
        return None
    try:
        return cls(**kw)
    except ValueError as err:
        ck.error(path, str(err))
        return None


def _observer(ck: _Checker, raw: Any, band: ThetaBand | None) -> ObserverConfig | None:
    path: KeyPath = ("observer",)
    m = ck.mapping(
        raw,
        path,
        (
            "gamma1",
            "k_sgn",
            "boundary_layer_rad_s",
            "theta_min",
            "theta_max",
            "theta_init",
            "max_substep_s",
            "adapt_min_slip_m_s",
            "design_objective",
            "speed_ref_gain_per_s",
            "adapt_bandwidth_per_s",
            "slip_substep_s",
            "grip_bound",
            "grip_bound_margin",
            "grip_bound_trigger",
            "gains",
        ),
    )
    if m is None:
        return None
    d = ObserverConfig()
    gamma1 = ck.number(m, "gamma1", path, d.gamma1, gt=0)
    k_sgn = ck.number(m, "k_sgn", path, d.k_sgn, ge=0)
    bl = ck.number(m, "boundary_layer_rad_s", path, d.boundary_layer_rad_s, ge=0)
    tmin = ck.number(m, "theta_min", path, d.theta_min, gt=0)
    tmax = ck.number(m, "theta_max", path, d.theta_max, gt=0)
    init_default = band.theta_bar if band is not None else d.theta_init
    tinit = ck.number(m, "theta_init", path, init_default, gt=0)
    sub = ck.number(m, "max_substep_s", path, d.max_substep_s, gt=0, le=0.1)
    dz = ck.number(m, "adapt_min_slip_m_s", path, d.adapt_min_slip_m_s, ge=0)
    kv = ck.number(m, "speed_ref_gain_per_s", path, d.speed_ref_gain_per_s, ge=0)
    bw = ck.number(m, "adapt_bandwidth_per_s", path, d.adapt_bandwidth_per_s, ge=0)
    slip_sub = ck.number(m, "slip_substep_s", path, d.slip_substep_s, ge=0, le=0.1)
    grip = ck.boolean(m, "grip_bound", path, d.grip_bound)
    grip_margin = ck.number(m, "grip_bound_margin", path, d.grip_bound_margin, ge=0, le=1)
    grip_trigger = ck.number(m, "grip_bound_trigger", path, d.grip_bound_trigger, ge=0, le=1)
    if _ok(grip_margin, grip_trigger) and grip_trigger > grip_margin:
        ck.error(
            (*path, "grip_bound_trigger"),
            f"must be <= grip_bound_margin ({grip_margin:g}), got {grip_trigger:g}",
        )
        grip_trigger = _MISSING
    if _ok(sub, slip_sub) and slip_sub > sub:
        ck.error((*path, "slip_substep_s"), f"must be <= max_substep_s ({sub:g}), got {slip_sub:g}")
        slip_sub = _MISSING
    objective = m.get("design_objective", d.design_objective)
    if objective not in DESIGN_OBJECTIVES:
        ck.error(
            (*path, "design_objective"),
            f"must be one of {', '.join(DESIGN_OBJECTIVES)}, got {objective!r}",
        )
        objective = _MISSING
    if _ok(tmin, tmax) and not tmin < tmax:
        ck.error((*path, "theta_max"), f"must be > theta_min ({tmin:g}), got {tmax:g}")
        tmax = _MISSING
    if _ok(tmin, tmax, tinit) and not tmin <= tinit <= tmax:
        ck.error(
            (*path, "theta_init"),
            f"must lie in [theta_min, theta_max] = [{tmin:g}, {tmax:g}], got {tinit:g}",
        )
        tinit = _MISSING
    if _ok(tmin, tmax) and band is not None and not (tmin <= band.low and band.high <= tmax):
        ck.warn(
            path,
            f"the projection [{tmin:g}, {tmax:g}] does not contain the normal band "
            f"[{band.low:g}, {band.high:g}]: rule 2 cannot fire on the clipped side",
        )
    gains = _gains(ck, m.get("gains", DESIGN), (*path, "gains"))
    if not _ok(gamma1, k_sgn, bl, tmin, tmax, tinit, sub, gains, dz, objective, kv, bw, slip_sub,
               grip, grip_margin, grip_trigger):
        return None
    return ObserverConfig(
        gamma1, k_sgn, bl, tmin, tmax, tinit, sub, gains, dz, objective, kv, bw, slip_sub,
        grip, grip_margin, grip_trigger,
    )


def _gains(ck: _Checker, raw: Any, path: KeyPath) -> Any:
    if raw == DESIGN:
        return DESIGN
    if not isinstance(raw, dict):
        ck.error(path, f"must be 'design' or a mapping {{L, P, gamma2}}, got {raw!r}")
        return _MISSING
    m = ck.mapping(raw, path, ("L", "P", "gamma2"), none_ok=False)
    assert m is not None
    good = True
    L = ck.get(m, "L", path, _MISSING)
    if _ok(L) and not (
        isinstance(L, list) and len(L) == 3 and all(is_number(x) and math.isfinite(x) for x in L)
    ):
        ck.error((*path, "L"), f"must be a list of 3 finite numbers, got {L!r}")
        good = False
    P = ck.get(m, "P", path, _MISSING)
    if _ok(P):
        shape_ok = (
            isinstance(P, list)
            and len(P) == 3
            and all(
                isinstance(r, list)
                and len(r) == 3
                and all(is_number(x) and math.isfinite(x) for x in r)
                for r in P
            )
        )
        if not shape_ok:
            ck.error((*path, "P"), "must be a 3x3 list of lists of finite numbers")
            good = False
        else:
            import numpy as np

            a = np.array(P, dtype=float)
            if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12):
                ck.error((*path, "P"), "must be symmetric")
                good = False
            elif np.linalg.eigvalsh(a).min() <= 0:
                ck.error((*path, "P"), "must be positive definite")
                good = False
    gamma2 = ck.number(m, "gamma2", path, gt=0)
    if not (good and _ok(L, P, gamma2)):
        return _MISSING
    return GivenGains(
        (float(L[0]), float(L[1]), float(L[2])),
        tuple(tuple(float(x) for x in r) for r in P),  # type: ignore[arg-type]
        gamma2,
    )


def _rules(ck: _Checker, raw: Any) -> RulesConfig | None:
    path: KeyPath = ("rules",)
    d = RulesConfig()
    m = ck.mapping(raw, path, [f.name for f in fields(RulesConfig)])
    if m is None:
        return None
    thr: Any = m.get("residual_threshold_rad_s", d.residual_threshold_rad_s)
    if thr != THEORY:
        thr = ck.number(m, "residual_threshold_rad_s", path, d.residual_threshold_rad_s, gt=0)
        if isinstance(m.get("residual_threshold_rad_s"), str):
            ck.problems[-1] += " (or 'theory')"
    ints = [
        ck.number(m, n, path, getattr(d, n), ge=1, integer=True)
        for n in ("jump_trigger_samples", "shift_trigger_samples", "clear_samples",
                  "common_mode_wheels")
    ]
    latch = ck.boolean(m, "latch", path, d.latch)
    diff = ck.boolean(m, "differential_residual", path, d.differential_residual)
    lone_at_once = ck.boolean(m, "breakaway_step_at_once_lone", path,
                              d.breakaway_step_at_once_lone)
    floats = [
        ck.number(m, n, path, getattr(d, n), ge=0)
        for n in ("excitation_min_slip_m_s", "excitation_hold_s", "stale_timeout_s",
                  "min_speed_m_s", "arm_learning_s", "common_mode_hold_s", "lone_slip_min_s",
                  "breakaway_dtheta_min", "breakaway_drift_per_s",
                  "breakaway_step_at_once_dtheta", "breakaway_step_at_once_ratio",
                  "slide_error", "sensor_fault_s")
    ]
    if _ok(floats[2]) and floats[2] == 0:
        ck.error((*path, "stale_timeout_s"), "must be > 0")
        floats[2] = _MISSING
    window = ck.number(m, "breakaway_window_s", path, d.breakaway_window_s, gt=0)
    steps = ck.number(m, "breakaway_step_readings", path, d.breakaway_step_readings, ge=0,
                      integer=True)
    reading_max = ck.number(m, "breakaway_theta_max", path, d.breakaway_theta_max, gt=0)
    band_n = ck.number(m, "breakaway_band_readings", path, d.breakaway_band_readings, ge=0,
                       integer=True)
    gain_n = ck.number(m, "breakaway_gain_readings", path, d.breakaway_gain_readings, ge=0,
                       integer=True)
    if not _ok(thr, latch, diff, lone_at_once, window, steps, reading_max, band_n, gain_n,
               *ints, *floats):
        return None
    return RulesConfig(
        residual_threshold_rad_s=thr,
        jump_trigger_samples=ints[0],
        shift_trigger_samples=ints[1],
        clear_samples=ints[2],
        latch=latch,
        excitation_min_slip_m_s=floats[0],
        excitation_hold_s=floats[1],
        stale_timeout_s=floats[2],
        min_speed_m_s=floats[3],
        common_mode_wheels=ints[3],
        differential_residual=diff,
        arm_learning_s=floats[4],
        common_mode_hold_s=floats[5],
        lone_slip_min_s=floats[6],
        breakaway_dtheta_min=floats[7],
        breakaway_window_s=window,
        breakaway_drift_per_s=floats[8],
        breakaway_step_at_once_dtheta=floats[9],
        breakaway_step_at_once_ratio=floats[10],
        breakaway_step_at_once_lone=lone_at_once,
        breakaway_step_readings=steps,
        breakaway_theta_max=reading_max,
        breakaway_band_readings=band_n,
        breakaway_gain_readings=gain_n,
        slide_error=floats[11],
        sensor_fault_s=floats[12],
    )


def _alarm(
    ck: _Checker,
    raw: Any,
    base_dir: Path,
    main_dbc: Path | None,
    main_db: Any,
    strict: bool,
    mapped_ids: set[int],
) -> tuple[AlarmConfig | None, Any]:
    path: KeyPath = ("alarm",)
    d = AlarmConfig()
    m = ck.mapping(
        raw,
        path,
        (
            "enabled",
            "dbc",
            "dbc_strict",
            "status_message",
            "wheel_messages",
            "cycle_s",
            "send_on_change",
        ),
    )
    if m is None:
        return None, None
    enabled = ck.boolean(m, "enabled", path, d.enabled)
    dbc_s = ck.string(m, "dbc", path, None, optional=True)
    a_strict = ck.boolean(m, "dbc_strict", path, True)
    status = ck.string(m, "status_message", path, d.status_message)
    wm_raw = m.get("wheel_messages", _MISSING)
    wheel_messages: Any = d.wheel_messages
    if wm_raw is None:
        wheel_messages = ()
    elif wm_raw is not _MISSING:
        wm = ck.mapping(wm_raw, (*path, "wheel_messages"), WHEELS, none_ok=False)
        if wm is None:
            wheel_messages = _MISSING
        else:
            pairs = []
            for w in WHEELS:
                if w in wm:
                    name = ck.string(wm, w, (*path, "wheel_messages"))
                    if _ok(name):
                        pairs.append((w, name))
            wheel_messages = tuple(pairs)
    cycle = ck.number(m, "cycle_s", path, d.cycle_s, gt=0)
    on_change = ck.boolean(m, "send_on_change", path, d.send_on_change)
    if not _ok(enabled, dbc_s, a_strict, status, wheel_messages, cycle, on_change):
        return None, None
    dbc_path = _resolve(base_dir, dbc_s) if dbc_s else main_dbc
    cfg = AlarmConfig(enabled, dbc_path, status, wheel_messages, cycle, on_change)
    if not enabled:
        return cfg, None
    if dbc_path is None:
        return cfg, None
    if dbc_s is None or (main_dbc is not None and dbc_path == main_dbc and a_strict == strict):
        adb = main_db
    else:
        adb = _load_dbc(ck, (*path, "dbc"), dbc_path, a_strict)
    if adb is None:
        return cfg, None
    names = {mm.name: mm for mm in adb.messages}
    our = [status, *(n for _, n in wheel_messages)]
    if not any(n in names for n in our):
        ck.error(
            path,
            f"the alarm DBC {dbc_path} defines none of {', '.join(our)}: set alarm.dbc to "
            "tfdaemon's dbc/tfdaemon.dbc, or alarm.enabled: false",
        )
        return cfg, None
    for key, msg in layout_problems(adb, status, dict(wheel_messages)):
        sub: KeyPath = (
            (*path, "status_message") if key == "status" else (*path, "wheel_messages", key)
        )
        ck.error(sub, msg)
    for name in our:
        am = names.get(name)
        if am is None:
            continue
        if am.frame_id in mapped_ids:
            ck.error(path, f"alarm message {name} (0x{am.frame_id:X}) has the ID of an input")
        if main_db is not None and adb is not main_db:
            for vm in main_db.messages:
                if vm.frame_id == am.frame_id and vm.is_extended_frame == am.is_extended_frame:
                    ck.error(
                        path,
                        f"alarm message {name} (0x{am.frame_id:X}) collides with {vm.name} of "
                        "the vehicle DBC",
                    )
        if am.cycle_time and abs(am.cycle_time / 1000.0 - cycle) > 1e-9:
            ck.warn(
                (*path, "cycle_s"),
                f"{cycle:g} s, but {name} has GenMsgCycleTime {am.cycle_time} ms in the DBC",
            )
    return cfg, adb


def _metrics(ck: _Checker, raw: Any) -> MetricsConfig | None:
    path: KeyPath = ("metrics",)
    d = MetricsConfig()
    m = ck.mapping(raw, path, ("enabled", "address", "port"))
    if m is None:
        return None
    enabled = ck.boolean(m, "enabled", path, d.enabled)
    address = ck.string(m, "address", path, d.address)
    if _ok(address) and address != "localhost":
        try:
            ip = ipaddress.ip_address(address)
            if ip.is_unspecified:
                ck.warn(
                    (*path, "address"),
                    f"{address} listens on every interface, including the cellular modem",
                )
        except ValueError:
            ck.error((*path, "address"), f"not an IP address: {address!r}")
            address = _MISSING
    port = ck.number(m, "port", path, d.port, ge=1, le=65535, integer=True)
    if not _ok(enabled, address, port):
        return None
    return MetricsConfig(enabled, address, port)


# --------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------


def apply_overrides(
    data: Any, overrides: Mapping[str, Any], problems: list[str]
) -> tuple[Any, set[KeyPath]]:
    """Set dotted keys (``"rules.latch"``) in a parsed YAML document, creating the
    mappings on the way; returns the document and the key paths set. A key below a
    non-mapping is not set and goes to ``problems``."""
    if data is None:
        data = {}
    done: set[KeyPath] = set()
    for dotted, value in overrides.items():
        keys = tuple(dotted.split("."))
        node = data
        ok = isinstance(node, dict)
        for k in keys[:-1]:
            if not ok:
                break
            if k not in node or node[k] is None:
                node[k] = {}
            node = node[k]
            ok = isinstance(node, dict)
        if not ok:
            problems.append(f"{dotted} (override): cannot set below a non-mapping")
            continue
        node[keys[-1]] = value
        done.add(keys)
    return data, done


def parse_config(
    text: str,
    *,
    base_dir: Path | str = ".",
    source: Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Validate YAML ``text`` as a configuration. Relative paths resolve against ``base_dir``.

    Raises:
        ConfigError: with every problem found.
    """
    base = Path(base_dir).resolve()
    try:
        data, lines, problems = _parse_yaml(text)
    except yaml.MarkedYAMLError as err:
        where, what = yaml_error_at(err)
        raise ConfigError([f"({where or '?'}): YAML syntax error: {what}"]) from err
    except yaml.YAMLError as err:
        raise ConfigError([f"YAML error: {err}"]) from err
    data, overridden = apply_overrides(data, overrides or {}, problems)
    ck = _Checker(lines, overridden)
    ck.problems.extend(problems)
    top = ck.mapping(data, (), _TOP_KEYS)
    if top is None:
        raise ConfigError(ck.problems)

    bus = _bus(ck, top.get("bus"))
    dbc_strict = ck.boolean(top, "dbc_strict", (), True)
    dbc_s = ck.string(top, "dbc", ())
    dbc_path = _resolve(base, dbc_s) if _ok(dbc_s) else None
    db = (
        _load_dbc(ck, ("dbc",), dbc_path, bool(dbc_strict))
        if dbc_path and _ok(dbc_strict)
        else None
    )
    signals = None
    if "signals" in top:
        signals = _signals(ck, top["signals"], db, bus.fd if bus else None)
    else:
        ck.error(("signals",), "missing required key")

    car = PASSENGER_CAR
    vehicle = _physical(
        ck,
        top.get("vehicle"),
        "vehicle",
        VehicleParams,
        car.vehicle,
        {"mass_kg": ">0", "wheel_radius_m": ">0", "wheel_inertia_kg_m2": ">0", "sigma_v": ">=0",
         "track_m": ">0", "wheelbase_m": ">0"},
    )
    tire = _physical(
        ck,
        top.get("tire"),
        "tire",
        TireParams,
        car.tire,
        {
            "sigma0_per_m": ">0",
            "sigma1_s_per_m": ">0",
            "sigma2_s_per_m": ">=0",
            "mu_c": ">0",
            "mu_s": ">0",
            "vs_m_s": ">0",
        },
    )
    band = _physical(
        ck,
        top.get("band"),
        "band",
        ThetaBand,
        PAPER_BAND,
        {"theta_bar": ">0", "dtheta_max": ">0", "tau_per_s": ">0", "theta_e_max": ">0"},
    )
    observer = _observer(ck, top.get("observer"), band)
    rules = _rules(ck, top.get("rules"))
    mapped_ids: set[int] = set()
    if db is not None and signals is not None:
        mapped_ids = {m.frame_id for m in db.messages if m.name in signals.messages}
    alarm, alarm_db = _alarm(ck, top.get("alarm"), base, dbc_path, db, bool(dbc_strict), mapped_ids)
    metrics = _metrics(ck, top.get("metrics"))
    sd = ck.string(top, "state_dir", (), None, optional=True)
    state_dir = _resolve(base, sd) if sd not in (None, _MISSING) else None
    queue_size = ck.number(top, "queue_size", (), 4096, ge=1, le=10_000_000, integer=True)

    if ck.problems:
        raise ConfigError(ck.problems)
    assert bus and dbc_path and signals and vehicle and tire and band and observer
    assert rules and alarm and metrics
    return Config(
        source=source,
        bus=bus,
        dbc=dbc_path,
        dbc_strict=bool(dbc_strict),
        signals=signals,
        vehicle=vehicle,
        tire=tire,
        band=band,
        observer=observer,
        rules=rules,
        alarm=alarm,
        metrics=metrics,
        state_dir=state_dir,
        queue_size=int(queue_size),
        warnings=tuple(ck.warnings),
        db=db,
        alarm_db=alarm_db,
    )


def load_config(path: Path | str, *, overrides: Mapping[str, Any] | None = None) -> Config:
    """Read, validate and freeze the configuration file ``path``.

    Raises:
        ConfigError: the file cannot be read, or with every problem found in it.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError([f"cannot read config file {p}: {err.strerror or err}"]) from err
    except UnicodeDecodeError as err:
        raise ConfigError([f"config file {p} is not UTF-8 text: {err}"]) from err
    return parse_config(text, base_dir=p.resolve().parent, source=p, overrides=overrides)
