"""DBC codec: CAN frames -> :class:`~tfdaemon.core.types.WheelInputs`, fast, with every
rejection counted.

The codec is built from the DBC and the signal mapping alone (``Codec.from_config(cfg)``):
no code changes for another vehicle. For each mapped message it compiles, from cantools'
signal definitions (start bit, length, byte order, signedness, scale, offset, min/max), a
bit extraction on one Python integer per byte order: ``raw = (x >> shift) & mask``. That
is the same arithmetic cantools/bitstruct does, about 10x cheaper per frame; the tests
check it equals ``cantools`` on random payloads for every signal of the three DBCs.

Unit handling happens here and only here (:func:`speed_factor_rad_s`): physical speed in
the DBC's unit times one factor gives rad/s (``omega = v / r`` for linear units, r the
rolling radius); torque is ``gain * value`` summed per wheel, positive braking (for a
shared source with ``ratio``, ``gain * value * omega_engine / omega_wheels``: the overall
drive ratio measured from the engine speed and the mean latest speed of its wheels, 0 N m
outside :data:`RATIO_RANGE`; a frame of the engine-speed message alone is counted in
``held``). A wheel that
no torque source feeds (or every wheel with ``torque: none``) gets 0 N m with each of its
speed samples; a wheel fed by torque messages gets a torque only in frames of those
messages (the engine holds the last one).

What is rejected, and counted in ``codec.rejections`` by reason:

``error_frame``, ``remote_frame``
    error or remote frames for any ID.
``fd_mismatch``
    a CAN FD frame for a classical message or the reverse. A message the DBC flags CAN FD
    that fits a classic frame (8 bytes or less) is also decoded from classic frames (many
    DBCs, opendbc's Ford ones for instance, flag every message FD): those frames are
    counted per message in ``codec.fd_as_classic`` and a warning is logged at the first.
    ``signals.integrity.<msg>.frame_format`` (``classic``, ``fd``, ``auto``) fixes which
    frames are decoded.
``bad_dlc``
    fewer data bytes than the DBC message length (more are ignored).
``decode_error``
    data that cannot be unpacked, or a float signal that is NaN/inf.
``checksum``
    the checksum byte does not match (the frame is dropped, its counter not consumed).
``counter``
    the rolling counter did not advance by exactly 1 (modulo its range): a repeated
    (stale) or skipped (lost) frame is dropped; the codec resynchronises on it, so the next
    frame in sequence is accepted. The first frame after start or a timeout is accepted.
``sna``
    a value equal to its SNA pattern: the raw value a VAL_ entry names ``SNA`` (or
    ``NOT_AVAILABLE``/``INVALID``), else all ones for an unsigned signal.
``out_of_range``
    a value outside the signal's DBC [min|max] (when the DBC defines one).
``timeout``
    one per timeout event reported by :meth:`Codec.check_timeouts`.

``sna`` and ``out_of_range`` count per value and drop only that wheel's value; the other
reasons count per frame and drop the frame. Frames for IDs that are not mapped are not
rejections: they are counted in ``codec.unmapped`` (kernel filters normally drop them).
"""

from __future__ import annotations

import collections
import logging
import math
import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

from tfdaemon.canio.checksums import ChecksumFn, get_checksum
from tfdaemon.config import CLASSIC_MAX_BYTES
from tfdaemon.core.types import WHEELS, WheelInputs

if TYPE_CHECKING:
    from tfdaemon.config import Config, SignalsConfig

log = logging.getLogger(__name__)

#: SocketCAN's flag for 29-bit IDs, used to key extended IDs apart from standard ones.
CAN_EFF_FLAG: Final = 0x80000000
CAN_SFF_MASK: Final = 0x7FF
CAN_EFF_MASK: Final = 0x1FFFFFFF

REJECTION_REASONS: tuple[str, ...] = (
    "error_frame",
    "remote_frame",
    "fd_mismatch",
    "bad_dlc",
    "decode_error",
    "checksum",
    "counter",
    "sna",
    "out_of_range",
    "timeout",
)

#: VAL_ names (upper case) that mark a raw value as "signal not available".
SNA_NAMES: frozenset[str] = frozenset(
    {"SNA", "NOT_AVAILABLE", "SIGNAL_NOT_AVAILABLE", "INVALID", "NA"}
)

_TWO_PI: Final = 2.0 * math.pi

RATIO_RANGE: Final = (1.0, 40.0)
"""A measured overall drive ratio (engine speed over wheel speed) outside this is no gear
of a road vehicle (a car's runs from about 2 in top gear to about 20 in first): the
clutch or the converter is open, or slipping, and the contribution is 0 N m."""

RATIO_MIN_WHEEL_RAD_S: Final = 1.0
"""Below this wheel speed (0.3 m/s on a 0.3 m wheel) the ratio is not measured."""


def speed_factor_rad_s(unit: str, wheel_radius_m: float) -> float:
    """Factor from a speed in ``unit`` to wheel angular speed [rad/s].

    Linear units are the wheel's circumferential speed: omega = v / r.
    """
    if unit == "rad/s":
        return 1.0
    if unit == "rpm":
        return _TWO_PI / 60.0
    if unit == "km/h":
        return 1.0 / (3.6 * wheel_radius_m)
    if unit == "m/s":
        return 1.0 / wheel_radius_m
    raise ValueError(f"unknown speed unit {unit!r}")


def speed_factor_m_s(unit: str, wheel_radius_m: float) -> float:
    """Factor from a speed in ``unit`` to circumferential wheel speed [m/s] (omega r)."""
    if unit == "km/h":
        return 1.0 / 3.6
    if unit == "m/s":
        return 1.0
    return speed_factor_rad_s(unit, wheel_radius_m) * wheel_radius_m


# --------------------------------------------------------------------------
# Compiled bit extraction
# --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Field:
    """One signal compiled to shifts and masks.

    ``raw = (x >> shift) & mask`` where ``x`` is the message's bytes as one integer, big
    endian if ``big`` else little endian; then two's complement if signed, or the IEEE
    bit pattern if float. ``raw_lo``/``raw_hi`` are the DBC min/max in raw units (integer
    signals), ``phys_lo``/``phys_hi`` the same physically; None where undefined.
    """

    name: str
    big: bool
    shift: int
    mask: int
    length: int
    signed: bool
    float_fmt: str | None
    scale: float
    offset: float
    raw_lo: int | None
    raw_hi: int | None
    phys_lo: float | None
    phys_hi: float | None
    sna_raw: int | None
    lo: int = 0
    hi: int = 0
    rshift: int = 0

    def bits(self, d: bytes) -> int:
        """The field's raw bits, unsigned, from the message bytes ``d``.

        Only the bytes ``d[lo:hi]`` the field touches are read, as one integer in the
        field's byte order, then shifted by ``rshift`` and masked (the same bits as
        ``(x >> shift) & mask`` on the whole message as one integer ``x``; an 8-byte
        message as one integer is a bignum, a 2-byte span is not).
        """
        r = 0
        if self.big:
            for k in range(self.lo, self.hi):
                r = (r << 8) | d[k]
        else:
            for k in range(self.hi - 1, self.lo - 1, -1):
                r = (r << 8) | d[k]
        return (r >> self.rshift) & self.mask

    def raw(self, d: bytes) -> int | float:
        """The raw value (two's complement applied, or the IEEE float) from ``d``."""
        r = self.bits(d)
        if self.float_fmt is not None:
            return float(struct.unpack(self.float_fmt, r.to_bytes(self.length // 8, "big"))[0])
        if self.signed and r >> (self.length - 1):
            r -= 1 << self.length
        return r

    def scaled(self, raw: int | float) -> float:
        return raw * self.scale + self.offset


def compile_signal(sig: Any, message_length: int) -> Field:
    """Compile a cantools signal of a message of ``message_length`` bytes."""
    if sig.byte_order == "little_endian":
        big = False
        shift = sig.start
    else:
        # cantools' big-endian start is the MSB in sawtooth numbering; count from the
        # left (bit 0 = MSB of byte 0) to find the LSB, then shift from the right.
        msb_from_left = (sig.start // 8) * 8 + (7 - sig.start % 8)
        lsb_from_left = msb_from_left + sig.length - 1
        big = True
        shift = 8 * message_length - 1 - lsb_from_left
    if shift < 0 or shift + sig.length > 8 * message_length:
        raise ValueError(f"signal {sig.name} does not fit in {message_length} bytes")
    conv = sig.conversion
    is_float = bool(getattr(conv, "is_float", False)) and sig.length in (32, 64)
    float_fmt = (">f" if sig.length == 32 else ">d") if is_float else None
    scale = float(conv.scale)
    offset = float(conv.offset)
    raw_lo = raw_hi = None
    if not is_float and scale != 0:
        bounds = []
        for v in (sig.minimum, sig.maximum):
            bounds.append(None if v is None else (v - offset) / scale)
        lo, hi = bounds
        if scale < 0:
            lo, hi = hi, lo
        raw_lo = None if lo is None else math.ceil(lo - 1e-9)
        raw_hi = None if hi is None else math.floor(hi + 1e-9)
    sna: int | None = None
    choices = getattr(sig, "choices", None) or {}
    for k, v in choices.items():
        if str(v).upper() in SNA_NAMES:
            sna = int(k)
            break
    if sna is None and not sig.is_signed and not is_float and sig.length > 1:
        sna = (1 << sig.length) - 1
    # the bytes the field touches and its shift within them (see Field.bits)
    if big:
        k_hi = message_length - 1 - shift // 8
        k_lo = message_length - 1 - (shift + sig.length - 1) // 8
        lo, hi, rshift = k_lo, k_hi + 1, shift - 8 * (message_length - 1 - k_hi)
    else:
        lo, hi = shift // 8, (shift + sig.length - 1) // 8 + 1
        rshift = shift - 8 * lo
    return Field(
        name=sig.name,
        big=big,
        shift=shift,
        mask=(1 << sig.length) - 1,
        length=sig.length,
        signed=bool(sig.is_signed),
        float_fmt=float_fmt,
        scale=scale,
        offset=offset,
        raw_lo=raw_lo,
        raw_hi=raw_hi,
        phys_lo=sig.minimum,
        phys_hi=sig.maximum,
        sna_raw=sna,
        lo=lo,
        hi=hi,
        rshift=rshift,
    )


class MessageLayout:
    """All signals of one cantools message compiled (multiplexed signals excluded)."""

    def __init__(self, msg: Any) -> None:
        self.name: str = msg.name
        self.length: int = msg.length
        self.fields: dict[str, Field] = {
            s.name: compile_signal(s, msg.length) for s in msg.signals if not s.multiplexer_ids
        }

    def decode_raw(self, data: bytes) -> dict[str, int | float]:
        """Raw values of every compiled signal (what cantools gives with scaling=False).

        Raises:
            IndexError: ``data`` is shorter than the message.
        """
        d = bytes(data[: self.length])
        if len(d) < self.length:
            raise IndexError(f"{self.name}: {len(d)} bytes, the message has {self.length}")
        return {n: f.raw(d) for n, f in self.fields.items()}

    def decode(self, data: bytes) -> dict[str, float]:
        """Physical values of every compiled signal (DBC units)."""
        return {n: self.fields[n].scaled(v) for n, v in self.decode_raw(data).items()}


# --------------------------------------------------------------------------
# The codec
# --------------------------------------------------------------------------


class _Plan:
    """Everything needed to decode one mapped message, plus its receive state."""

    __slots__ = (
        "accept_classic",
        "accept_fd",
        "checksum",
        "classic_of_fd",
        "counter",
        "counter_mod",
        "extended",
        "fd",
        "frame_id",
        "last_counter",
        "last_rx_s",
        "last_seen_counter",
        "layout",
        "length",
        "name",
        "ratio_values",
        "ratios",
        "speed_values",
        "speeds",
        "timed_out",
        "timeout_s",
        "torque_values",
        "torques",
        "values",
    )

    def __init__(self, msg: Any, frame_format: str = "auto") -> None:
        self.name: str = msg.name
        self.frame_id: int = msg.frame_id
        self.extended: bool = bool(msg.is_extended_frame)
        self.fd: bool = bool(msg.is_fd)
        self.length: int = msg.length
        # which frame formats are decoded (see the module docstring, ``fd_mismatch``)
        if frame_format == "classic":
            self.accept_classic, self.accept_fd = True, False
        elif frame_format == "fd":
            self.accept_classic, self.accept_fd = False, True
        else:
            self.accept_classic = not self.fd or self.length <= CLASSIC_MAX_BYTES
            self.accept_fd = self.fd
        #: classic frames of it are counted in ``Codec.fd_as_classic`` (and logged once)
        self.classic_of_fd: bool = frame_format == "auto" and self.fd and self.accept_classic
        self.layout = MessageLayout(msg)
        # (wheel index, field, factor to rad/s, factor to m/s)
        self.speeds: list[tuple[int, Field, float, float]] = []
        # (wheel index, field, gain, ratio source index or -1)
        self.torques: list[tuple[int, Field, float, int]] = []
        # engine speeds of drive ratios: (ratio source index, field, factor to rad/s)
        self.ratios: list[tuple[int, Field, float]] = []
        # distinct value fields, each checked once per frame
        self.values: list[Field] = []
        self.counter: Field | None = None
        self.counter_mod = 0
        self.checksum: tuple[int, ChecksumFn] | None = None  # (byte index, algorithm)
        self.timeout_s: float | None = None
        self.last_counter: int | None = None
        self.last_seen_counter: int | None = None
        self.last_rx_s: float | None = None
        self.timed_out = False
        # the hot path's view (finish()): speeds and torques by position in values
        self.speed_values: list[tuple[int, int, float]] = []
        self.torque_values: list[tuple[int, int, float, int]] = []
        self.ratio_values: list[tuple[int, int, float]] = []

    def add_value(self, f: Field) -> None:
        if f not in self.values:
            self.values.append(f)

    def finish(self) -> None:
        """Index speeds and torques by value position (the hot path's view)."""
        self.speed_values = [(wi, self.values.index(f), k) for wi, f, k, _ in self.speeds]
        self.torque_values = [(wi, self.values.index(f), g, r) for wi, f, g, r in self.torques]
        self.ratio_values = [(k, self.values.index(f), c) for k, f, c in self.ratios]


def _checksum_byte(f: Field, length: int) -> int:
    if f.length != 8 or f.shift % 8:
        raise ValueError(f"checksum signal {f.name} must be one whole byte")
    # little endian: byte = shift / 8; big endian: counted from the right end
    return f.shift // 8 if not f.big else length - 1 - f.shift // 8


class Codec:
    """Decodes mapped CAN frames into :class:`WheelInputs`.

    Attributes:
        rejections: count per reason (see the module docstring); every reason of
            :data:`REJECTION_REASONS` is present, at 0 until it happens.
        unmapped: frames for IDs the mapping does not use.
        accepted: frames that produced a :class:`WheelInputs`.
    """

    def __init__(self, db: Any, signals: SignalsConfig, wheel_radius_m: float) -> None:
        """Build the codec from a cantools database and a validated signal mapping.

        Raises:
            KeyError: a mapped message or signal is not in ``db`` (config validation
                prevents this).
            ValueError: a checksum signal is not a whole byte.
        """
        self.rejections: collections.Counter[str] = collections.Counter(
            dict.fromkeys(REJECTION_REASONS, 0)
        )
        #: per-value rejections (sna, out_of_range, decode_error), of every frame decoded
        #: (also of frames rejected whole); a frame is in ``rejections`` only when
        #: nothing in it was usable, so frames read = used + rejected + unmapped + held.
        self.value_rejections: collections.Counter[str] = collections.Counter()
        self.unmapped = 0
        #: frames accepted whose only content, a part of a torque summed over several
        #: messages, waits for the other parts (it is used when they arrive)
        self.held = 0
        self.accepted = 0
        #: per message the DBC flags CAN FD, its classic frames decoded (frame_format
        #: auto); a warning is logged at the first of each message
        self.fd_as_classic: dict[str, int] = {}
        self.wheel_radius_m = wheel_radius_m
        self._plans: dict[int, _Plan] = {}
        self._first_check_s: float | None = None
        by_name = {m.name: m for m in db.messages}

        def plan_for(name: str) -> _Plan:
            msg = by_name[name]
            key = msg.frame_id | (CAN_EFF_FLAG if msg.is_extended_frame else 0)
            if key not in self._plans:
                integ = signals.integrity_for(name)
                self._plans[key] = _Plan(msg, integ.frame_format if integ else "auto")
            return self._plans[key]

        for s in signals.speed:
            p = plan_for(s.message)
            f = p.layout.fields[s.signal]
            p.speeds.append(
                (
                    WHEELS.index(s.wheel),
                    f,
                    speed_factor_rad_s(s.unit, wheel_radius_m),
                    speed_factor_m_s(s.unit, wheel_radius_m),
                )
            )
            p.add_value(f)
        # torque: which messages feed each wheel (summed across messages)
        self._torque_needed: list[set[int]] = [set() for _ in WHEELS]
        self._torque_latest: list[dict[int, float]] = [{} for _ in WHEELS]
        # measured drive ratios: per ratio source its wheels and latest engine speed
        # [rad/s] (None: none yet, or its message timed out), and each wheel's latest
        # speed [rad/s]
        self._ratio_wheels: list[tuple[int, ...]] = []
        self._engine_omega: list[float | None] = []
        self._omega_latest: list[float | None] = [None, None, None, None]
        #: torque contributions set to 0 N m because the measured ratio was implausible
        #: (outside RATIO_RANGE: an open clutch or converter, or the wheels below
        #: RATIO_MIN_WHEEL_RAD_S)
        self.ratio_dropped = 0
        for t in signals.torque:
            p = plan_for(t.message)
            f = p.layout.fields[t.signal]
            src = -1
            if t.ratio is not None:
                src = len(self._ratio_wheels)
                self._ratio_wheels.append(tuple(WHEELS.index(w) for w in t.wheels))
                self._engine_omega.append(None)
                rp = plan_for(t.ratio.message)
                rf = rp.layout.fields[t.ratio.signal]
                rp.ratios.append((src, rf, t.ratio.factor_rad_s))
                rp.add_value(rf)
            for w in t.wheels:
                wi = WHEELS.index(w)
                p.torques.append((wi, f, t.gain, src))
                self._torque_needed[wi].add(p.frame_id | (CAN_EFF_FLAG if p.extended else 0))
            p.add_value(f)
        for integ in signals.integrity:
            p = plan_for(integ.message)
            if integ.counter:
                c = p.layout.fields[integ.counter]
                p.counter = c
                sig = by_name[integ.message].get_signal_by_name(integ.counter)
                mod = 1 << c.length
                if sig.maximum is not None and 0 < sig.maximum < mod - 1:
                    mod = int(sig.maximum) + 1
                p.counter_mod = mod
            if integ.checksum:
                cf = p.layout.fields[integ.checksum.signal]
                p.checksum = (
                    _checksum_byte(cf, p.length),
                    get_checksum(integ.checksum.algorithm, integ.checksum.data_id),
                )
            p.timeout_s = integ.timeout_s
        for p in self._plans.values():
            p.finish()
        self._needed_counts = [len(s) for s in self._torque_needed]
        # wheels no torque source feeds: 0 N m with every speed sample (free rolling)
        self._zero_torque = tuple(wi for wi in range(4) if not self._torque_needed[wi])
        if self._zero_torque:
            log.warning(
                "no torque signal for %s: torque is taken as 0 N m",
                ", ".join(WHEELS[wi] for wi in self._zero_torque),
            )

    @classmethod
    def from_config(cls, cfg: Config) -> Codec:
        """The codec for a validated :class:`~tfdaemon.config.Config`."""
        return cls(cfg.db, cfg.signals, cfg.vehicle.wheel_radius_m)

    # -- introspection ------------------------------------------------------

    @property
    def mapped_ids(self) -> frozenset[int]:
        """Arbitration IDs of the mapped messages (extended and standard mixed)."""
        return frozenset(p.frame_id for p in self._plans.values())

    def can_filters(self) -> list[dict[str, Any]]:
        """python-can ``can_filters`` that pass exactly the mapped IDs (and their
        frame format: a standard filter does not pass the extended frame of equal ID)."""
        return [
            {
                "can_id": p.frame_id,
                "can_mask": CAN_EFF_MASK if p.extended else CAN_SFF_MASK,
                "extended": p.extended,
            }
            for p in sorted(self._plans.values(), key=lambda q: (q.extended, q.frame_id))
        ]

    @property
    def message_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self._plans.values())

    # -- the hot path -------------------------------------------------------

    def decode(
        self,
        arbitration_id: int,
        data: Any,
        timestamp: float,
        *,
        is_extended: bool = False,
        is_fd: bool = False,
        is_remote: bool = False,
        is_error: bool = False,
    ) -> WheelInputs | None:
        """Decode one frame; None when it carries nothing usable now: rejected (the
        reason is counted), unmapped (counted in ``unmapped``), or only a torque part that
        waits for the wheel's other torque messages.

        Never raises for any frame content. ``data`` is any bytes-like object
        (python-can gives a ``bytearray``); anything else is a ``decode_error``.
        """
        rej = self.rejections
        if is_error:
            rej["error_frame"] += 1
            return None
        if is_remote:
            rej["remote_frame"] += 1
            return None
        p = self._plans.get(arbitration_id | CAN_EFF_FLAG if is_extended else arbitration_id)
        if p is None:
            self.unmapped += 1
            return None
        if not (p.accept_fd if is_fd else p.accept_classic):
            rej["fd_mismatch"] += 1
            return None
        n = p.length
        try:
            if len(data) < n:
                rej["bad_dlc"] += 1
                return None
            d = data if type(data) is bytes and len(data) == n else bytes(data[:n])
        except (TypeError, ValueError):
            rej["decode_error"] += 1
            return None
        if p.checksum is not None:
            idx, fn = p.checksum
            if fn(p.frame_id, d, idx) != d[idx]:
                rej["checksum"] += 1
                return None
        c = p.counter
        if c is not None:
            # Continuity against the last *accepted* frame, so a stray frame with a
            # wrong counter cannot make the next genuine one be rejected; a sender that
            # really skipped is followed again after two consecutive frames agree.
            cv = c.bits(d)
            last, seen = p.last_counter, p.last_seen_counter
            p.last_seen_counter = cv
            mod = p.counter_mod
            if last is not None and cv != (last + 1) % mod and (
                seen is None or cv != (seen + 1) % mod
            ):
                rej["counter"] += 1
                p.last_rx_s = timestamp
                return None
            p.last_counter = cv
        p.last_rx_s = timestamp
        p.timed_out = False

        # value checks: one physical value per distinct field, or None if rejected.
        # Rejected values are counted in value_rejections; the frame counts as rejected
        # (once, by its first value's reason) only when none of its values is usable.
        vrej = self.value_rejections
        first_bad: str | None = None
        phys: list[float | None] = []  # by position in p.values
        for f in p.values:
            r = f.bits(d)
            bad: str | None = None
            if f.float_fmt is not None:
                v = float(struct.unpack(f.float_fmt, r.to_bytes(f.length // 8, "big"))[0])
                if not math.isfinite(v):
                    bad = "decode_error"
                elif (f.phys_lo is not None and v < f.phys_lo) or (
                    f.phys_hi is not None and v > f.phys_hi
                ):
                    bad = "out_of_range"
                else:
                    phys.append(v * f.scale + f.offset)
                    continue
            else:
                if f.signed and r >> (f.length - 1):
                    r -= f.mask + 1
                if r == f.sna_raw:
                    bad = "sna"
                elif (f.raw_lo is not None and r < f.raw_lo) or (
                    f.raw_hi is not None and r > f.raw_hi
                ):
                    bad = "out_of_range"
                else:
                    phys.append(r * f.scale + f.offset)
                    continue
            vrej[bad] += 1
            phys.append(None)
            if first_bad is None:
                first_bad = bad

        for src, vi, k in p.ratio_values:
            ev = phys[vi]
            self._engine_omega[src] = None if ev is None else ev * k
        omega: list[float | None] = [None, None, None, None]
        got = False
        for wi, vi, k in p.speed_values:
            sv = phys[vi]
            if sv is not None:
                omega[wi] = sv * k
                self._omega_latest[wi] = sv * k
                got = True
        torque: list[float | None] = [None, None, None, None]
        if p.torques:
            got = self._torque(p, phys, torque) or got
        if got and p.speeds:
            for wi in self._zero_torque:
                if omega[wi] is not None:
                    torque[wi] = 0.0
        if not got and first_bad is not None:
            self.rejections[first_bad] += 1
            return None
        if p.classic_of_fd and not is_fd:
            self._classic_of_fd(p)  # counted once accepted: used now, or held below
        if not got:
            self.held += 1  # a torque part, stored until the wheel's other parts come
            return None
        self.accepted += 1
        return WheelInputs(
            timestamp,
            (omega[0], omega[1], omega[2], omega[3]),
            (torque[0], torque[1], torque[2], torque[3]),
        )

    def _classic_of_fd(self, p: _Plan) -> None:
        """Count a classic frame of a message the DBC flags CAN FD; warn at the first."""
        k = self.fd_as_classic.get(p.name, 0)
        if k == 0:
            log.warning(
                "%s is flagged CAN FD in the DBC but arrives as classic frames: they are "
                "decoded (%d bytes fit a classic frame); set "
                "signals.integrity.%s.frame_format: classic to say so",
                p.name,
                p.length,
                p.name,
            )
        self.fd_as_classic[p.name] = k + 1

    def _torque(self, p: _Plan, phys: list[float | None], out: list[float | None]) -> bool:
        """Sum this message's torque contributions per wheel; combine with the latest
        contributions of the wheel's other torque messages (all must be current).
        Returns whether any wheel's torque was set in ``out``."""
        key = p.frame_id | (CAN_EFF_FLAG if p.extended else 0)
        sums: list[float | None] = [None, None, None, None]
        seen = [False, False, False, False]
        for wi, vi, gain, src in p.torque_values:
            v = phys[vi]
            if v is not None and src >= 0:
                v = self._drive_ratio(src, v)
            if v is None:
                sums[wi] = None
            elif not seen[wi]:
                sums[wi] = v * gain
            else:
                prev = sums[wi]
                sums[wi] = None if prev is None else prev + v * gain
            seen[wi] = True
        got = False
        for wi in range(4):
            if not seen[wi]:
                continue
            s = sums[wi]
            if self._needed_counts[wi] == 1:
                out[wi] = s
                got = got or s is not None
                continue
            latest = self._torque_latest[wi]
            if s is None:
                latest.pop(key, None)
                continue
            latest[key] = s
            if len(latest) == self._needed_counts[wi]:
                out[wi] = sum(latest.values())
                got = True
        return got

    def _drive_ratio(self, src: int, value: float) -> float | None:
        """``value`` times ratio source ``src``'s measured overall drive ratio, engine
        speed over the mean speed of its wheels; None before the first engine speed;
        0.0 (counted in ``ratio_dropped``) when the ratio lies outside RATIO_RANGE or
        the wheels turn slower than RATIO_MIN_WHEEL_RAD_S (no torque reaches them
        through an open clutch, and a slipping converter's ratio says nothing)."""
        eo = self._engine_omega[src]
        if eo is None:
            return None
        total = 0.0
        n = 0
        for wi in self._ratio_wheels[src]:
            w = self._omega_latest[wi]
            if w is not None:
                total += w
                n += 1
        if n == 0:
            return None
        wm = total / n
        lo, hi = RATIO_RANGE
        if wm < RATIO_MIN_WHEEL_RAD_S or not lo <= eo / wm <= hi:
            self.ratio_dropped += 1
            return 0.0
        return value * eo / wm

    # -- supervision ------------------------------------------------------

    def check_timeouts(self, now_s: float) -> list[str]:
        """Names of messages that timed out since the last call (each once per event).

        ``now_s`` is on the clock of the frame timestamps. A message with a timeout
        (``signals.integrity.<msg>.timeout_periods``) times out when no frame arrived
        for that long; one never received counts from the first call. A timeout resets
        the message's counter check (the next frame is accepted) and drops its torque
        contribution until a frame arrives again.
        """
        if self._first_check_s is None:
            self._first_check_s = now_s
        out = []
        for key, p in self._plans.items():
            if p.timeout_s is None or p.timed_out:
                continue
            since = p.last_rx_s if p.last_rx_s is not None else self._first_check_s
            if now_s - since > p.timeout_s:
                p.timed_out = True
                p.last_counter = None
                p.last_seen_counter = None
                for src, _f, _k in p.ratios:
                    self._engine_omega[src] = None
                for latest in self._torque_latest:
                    latest.pop(key, None)
                self.rejections["timeout"] += 1
                out.append(p.name)
        return out

    @property
    def timed_out(self) -> frozenset[str]:
        """Messages currently timed out."""
        return frozenset(p.name for p in self._plans.values() if p.timed_out)

    # -- stateless helpers (tests, tools) -----------------------------------

    def decode_physical(
        self, arbitration_id: int, data: bytes, *, is_extended: bool = False
    ) -> dict[str, float]:
        """Every signal of a mapped message in DBC units, with no checks and no state.

        Raises:
            KeyError: the ID is not mapped.
        """
        p = self._plans[arbitration_id | CAN_EFF_FLAG if is_extended else arbitration_id]
        return p.layout.decode(data)

    def ground_speeds_m_s(
        self, arbitration_id: int, data: bytes, *, is_extended: bool = False
    ) -> tuple[float | None, ...]:
        """Per wheel (FL, FR, RL, RR) the circumferential speed omega r [m/s] a frame
        carries, straight from the DBC value (no division by r), with no state.

        Raises:
            KeyError: the ID is not mapped.
        """
        p = self._plans[arbitration_id | CAN_EFF_FLAG if is_extended else arbitration_id]
        d = bytes(data[: p.length])
        if len(d) < p.length:
            raise IndexError(f"{p.name}: {len(d)} bytes, the message has {p.length}")
        out: list[float | None] = [None, None, None, None]
        for wi, f, _, k in p.speeds:
            out[wi] = f.scaled(f.raw(d)) * k
        return tuple(out)
