"""Alarm frames: what tfdaemon tells the bus, and a validating decoder for receivers.

Layout (``dbc/tfdaemon.dbc``; any DBC with these signal names works):

- status message (``TFD_STATUS``, 0x6E0): ``STATE_<W>`` (WheelState), ``RULE_<W>`` (Rule)
  for W in FL, FR, RL, RR, optional ``FAULT_ANY``, ``COUNTER``, ``CRC``;
- one detail message per wheel (``TFD_WHEEL_<W>``, 0x6E1..0x6E4): ``STATE``, ``RULE``,
  ``THETA_HAT``, ``RESIDUAL`` [rad/s], ``COUNTER``, ``CRC``.

``COUNTER`` advances by 1 per frame sent of that message (modulo its range); ``CRC`` is one
whole byte holding CRC-8 SAE J1850 over the data ID (= frame ID, low byte first) and every
other byte of the frame (:func:`tfdaemon.canio.checksums.crc8_sae_j1850_data_id`).

Values saturate at the signal's DBC range; NaN or infinite values are sent as the SNA
pattern (VAL_ ``SNA``, else all ones unsigned / most negative signed). Encoding never
raises for any value. Frames are ``(arbitration_id, bytes)``: the daemon wraps them in
``can.Message``; nothing here imports python-can.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

from tfdaemon.canio.checksums import crc8_sae_j1850_data_id
from tfdaemon.canio.codec import CAN_EFF_FLAG, Field, MessageLayout
from tfdaemon.config import layout_problems
from tfdaemon.core.types import WHEELS, Rule, WheelState

if TYPE_CHECKING:
    from tfdaemon.config import AlarmConfig, Config

_FAULTS = (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)


class WheelAlarm(NamedTuple):
    """What the engine reports for one wheel."""

    state: WheelState
    rule: Rule
    theta_hat: float
    residual_rad_s: float


class AlarmInput(Protocol):
    """Anything with a wheel's alarm values: :class:`WheelAlarm`, the engine's snapshot."""

    @property
    def state(self) -> WheelState: ...
    @property
    def rule(self) -> Rule: ...
    @property
    def theta_hat(self) -> float: ...
    @property
    def residual_rad_s(self) -> float: ...


def _crc_index(f: Field, length: int) -> int:
    return f.shift // 8 if not f.big else length - 1 - f.shift // 8


def _raw_range(f: Field) -> tuple[int, int]:
    """Valid raw range of a field: its DBC range, else the full range without SNA."""
    full_lo = -(1 << (f.length - 1)) if f.signed else 0
    full_hi = (1 << (f.length - 1)) - 1 if f.signed else f.mask
    lo = max(full_lo, f.raw_lo) if f.raw_lo is not None else full_lo
    hi = min(full_hi, f.raw_hi) if f.raw_hi is not None else full_hi
    if f.sna_raw == hi and f.raw_hi is None:
        hi -= 1
    if f.sna_raw == lo and f.raw_lo is None:
        lo += 1
    return lo, hi


def _sna(f: Field) -> int:
    if f.sna_raw is not None:
        return f.sna_raw
    return -(1 << (f.length - 1)) if f.signed else f.mask


def physical_to_raw(f: Field, value: float) -> int:
    """Saturating conversion of a physical value to the raw integer of ``f``;
    NaN/inf give the SNA pattern."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return _sna(f)
    if not math.isfinite(v):
        return _sna(f)
    lo, hi = _raw_range(f)
    r = (v - f.offset) / f.scale
    if r <= lo:
        return lo
    if r >= hi:
        return hi
    return round(r)


class _Out:
    """One alarm message compiled for packing."""

    def __init__(self, msg: Any) -> None:
        self.name: str = msg.name
        self.frame_id: int = msg.frame_id
        self.extended = bool(msg.is_extended_frame)
        self.length: int = msg.length
        self.layout = MessageLayout(msg)
        self.fields = self.layout.fields
        self.crc_index = _crc_index(self.fields["CRC"], self.length)
        c = self.fields["COUNTER"]
        self.counter_mod = 1 << c.length
        cmax = msg.get_signal_by_name("COUNTER").maximum
        if cmax is not None and 0 < cmax < self.counter_mod - 1:
            self.counter_mod = int(cmax) + 1

    def pack(self, raw: Mapping[str, int]) -> bytes:
        """Pack raw values; CRC is computed last over everything else."""
        le = be = 0
        for name, r in raw.items():
            f = self.fields[name]
            bits = (r & f.mask) << f.shift
            if f.big:
                be |= bits
            else:
                le |= bits
        data = bytearray(
            a | b
            for a, b in zip(
                le.to_bytes(self.length, "little"), be.to_bytes(self.length, "big"), strict=True
            )
        )
        data[self.crc_index] = 0
        data[self.crc_index] = crc8_sae_j1850_data_id(self.frame_id, bytes(data), self.crc_index)
        return bytes(data)


class AlarmEncoder:
    """Encodes alarm frames with rolling counters and CRC-8.

    ``encode(wheels)`` gives every alarm frame now; ``poll(wheels, now_s)`` gives them only
    when due (cycle elapsed, or a state/rule changed and ``send_on_change``).
    """

    def __init__(self, db: Any, cfg: AlarmConfig) -> None:
        """Raises:
        ValueError: the alarm layout in ``db`` is wrong (config validation prevents it).
        """
        wheel_messages = dict(cfg.wheel_messages)
        problems = layout_problems(db, cfg.status_message, wheel_messages)
        if problems:
            raise ValueError("; ".join(p for _, p in problems))
        by_name = {m.name: m for m in db.messages}
        self.cfg = cfg
        self._status = _Out(by_name[cfg.status_message])
        self._wheels = [(WHEELS.index(w), _Out(by_name[name])) for w, name in cfg.wheel_messages]
        self._counters: dict[str, int] = {}
        self._last_sent_s: float | None = None
        self._last_key: tuple[tuple[int, int], ...] | None = None

    @classmethod
    def from_config(cls, cfg: Config) -> AlarmEncoder:
        """Raises: ValueError: alarms are disabled (no alarm database loaded)."""
        if cfg.alarm_db is None:
            raise ValueError("alarms are disabled in the configuration")
        return cls(cfg.alarm_db, cfg.alarm)

    @property
    def frame_ids(self) -> tuple[int, ...]:
        return (self._status.frame_id, *(o.frame_id for _, o in self._wheels))

    def _next_counter(self, out: _Out) -> int:
        c = self._counters.get(out.name, -1)
        c = (c + 1) % out.counter_mod
        self._counters[out.name] = c
        return c

    @staticmethod
    def _enum_raw(f: Field, value: Any) -> int:
        try:
            r = int(value)
        except (TypeError, ValueError):
            return _sna(f)
        lo, hi = _raw_range(f)
        return min(max(r, lo), hi)

    def encode(self, wheels: Sequence[AlarmInput]) -> list[tuple[int, bytes]]:
        """All alarm frames for the per-wheel values (FL, FR, RL, RR order), each with
        its next counter value. Never raises for any value."""
        if len(wheels) != len(WHEELS):
            raise ValueError(f"need {len(WHEELS)} wheels, got {len(wheels)}")
        frames = []
        st = self._status
        raw: dict[str, int] = {}
        for i, name in enumerate(WHEELS):
            raw[f"STATE_{name}"] = self._enum_raw(st.fields[f"STATE_{name}"], wheels[i].state)
            raw[f"RULE_{name}"] = self._enum_raw(st.fields[f"RULE_{name}"], wheels[i].rule)
        if "FAULT_ANY" in st.fields:
            raw["FAULT_ANY"] = int(any(a.state in _FAULTS for a in wheels))
        raw["COUNTER"] = self._next_counter(st)
        frames.append((self._id(st), st.pack(raw)))
        for wi, out in self._wheels:
            w = wheels[wi]
            f = out.fields
            raw = {
                "STATE": self._enum_raw(f["STATE"], w.state),
                "RULE": self._enum_raw(f["RULE"], w.rule),
                "THETA_HAT": physical_to_raw(f["THETA_HAT"], w.theta_hat),
                "RESIDUAL": physical_to_raw(f["RESIDUAL"], w.residual_rad_s),
                "COUNTER": self._next_counter(out),
            }
            frames.append((self._id(out), out.pack(raw)))
        return frames

    @staticmethod
    def _id(out: _Out) -> int:
        return out.frame_id

    def poll(self, wheels: Sequence[AlarmInput], now_s: float) -> list[tuple[int, bytes]]:
        """The alarm frames if due at ``now_s`` (else ``[]``): at the first call, when
        ``cycle_s`` has elapsed since the last send, or at once when a wheel's state or
        rule changed and ``send_on_change`` is set."""
        key = tuple((int(w.state), int(w.rule)) for w in wheels)
        changed = self._last_key is not None and key != self._last_key
        due = (
            self._last_sent_s is None
            or now_s - self._last_sent_s >= self.cfg.cycle_s - 1e-9
            or (changed and self.cfg.send_on_change)
        )
        if not due:
            return []
        self._last_sent_s = now_s
        self._last_key = key
        return self.encode(wheels)


@dataclass(frozen=True)
class AlarmFrame:
    """A validated alarm frame as a receiver sees it.

    Attributes:
        message: message name.
        counter: its rolling counter.
        lost: frames of this message missed just before it (counter gap - 1).
        states, rules: per wheel the frame carries (all four for the status message).
        theta_hat, residual_rad_s: per wheel, detail messages only; None = SNA.
        fault_any: the status message's FAULT_ANY, if present.
    """

    message: str
    counter: int
    lost: int
    states: dict[str, WheelState]
    rules: dict[str, Rule]
    theta_hat: dict[str, float | None]
    residual_rad_s: dict[str, float | None]
    fault_any: bool | None = None


class AlarmDecoder:
    """Validates and decodes alarm frames (for receivers and tests).

    ``rejections`` counts ``bad_dlc``, ``crc``, ``counter`` (a repeated counter: a stale
    frame), ``out_of_range`` (a state or rule outside its table); ``unmapped`` counts
    frames that are not alarm frames; ``lost`` totals frames missed (counter gaps).
    """

    def __init__(self, db: Any, cfg: AlarmConfig) -> None:
        by_name = {m.name: m for m in db.messages}
        self._outs: dict[int, tuple[_Out, str | None]] = {}
        st = _Out(by_name[cfg.status_message])
        self._outs[self._key(st)] = (st, None)
        for w, name in cfg.wheel_messages:
            o = _Out(by_name[name])
            self._outs[self._key(o)] = (o, w)
        self._last: dict[str, int] = {}
        self.rejections: collections.Counter[str] = collections.Counter(
            dict.fromkeys(("bad_dlc", "crc", "counter", "out_of_range"), 0)
        )
        self.unmapped = 0
        self.lost = 0

    @staticmethod
    def _key(o: _Out) -> int:
        return o.frame_id | (CAN_EFF_FLAG if o.extended else 0)

    def decode(
        self, arbitration_id: int, data: bytes, *, is_extended: bool = False
    ) -> AlarmFrame | None:
        """The frame's content if its CRC holds and its counter is not repeated; None
        otherwise (counted)."""
        entry = self._outs.get(arbitration_id | CAN_EFF_FLAG if is_extended else arbitration_id)
        if entry is None:
            self.unmapped += 1
            return None
        out, wheel = entry
        if len(data) < out.length:
            self.rejections["bad_dlc"] += 1
            return None
        d = bytes(data[: out.length])
        if crc8_sae_j1850_data_id(out.frame_id, d, out.crc_index) != d[out.crc_index]:
            self.rejections["crc"] += 1
            return None
        raw = out.layout.decode_raw(d)
        counter = int(raw["COUNTER"])
        last = self._last.get(out.name)
        lost = 0
        if last is not None:
            step = (counter - last) % out.counter_mod
            if step == 0:
                self.rejections["counter"] += 1
                return None
            lost = step - 1
        self._last[out.name] = counter
        self.lost += lost
        try:
            if wheel is None:
                states = {w: WheelState(int(raw[f"STATE_{w}"])) for w in WHEELS}
                rules = {w: Rule(int(raw[f"RULE_{w}"])) for w in WHEELS}
            else:
                states = {wheel: WheelState(int(raw["STATE"]))}
                rules = {wheel: Rule(int(raw["RULE"]))}
        except ValueError:
            self.rejections["out_of_range"] += 1
            return None
        theta: dict[str, float | None] = {}
        resid: dict[str, float | None] = {}
        if wheel is not None:
            for name, target in (("THETA_HAT", theta), ("RESIDUAL", resid)):
                f = out.fields[name]
                r = raw[name]
                target[wheel] = None if r == f.sna_raw else f.scaled(r)
        fault_any = bool(raw["FAULT_ANY"]) if "FAULT_ANY" in raw and wheel is None else None
        return AlarmFrame(out.name, counter, lost, states, rules, theta, resid, fault_any)
