"""The codec's inverse: wheel speeds and torques -> CAN frames through the DBC mapping.

Used by ``tfdaemon simulate`` and the demo, so simulated drives travel the same
DBC, scaling, counters and checksums as a real vehicle's frames. Any mapping the
codec accepts can be written, with two approximations stated here:

* a shared torque source (``gain * value`` onto several wheels) is written with
  ``value = mean(torque of its wheels) / gain``;
* signals the mapping does not use are sent as 0 (their raw value, clamped to
  the signal's range).

Counters advance by one per frame of a message; checksums use the same
registered algorithms the codec checks.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from tfdaemon.canio.checksums import get_checksum
from tfdaemon.canio.codec import speed_factor_rad_s
from tfdaemon.config import Config
from tfdaemon.core.types import WHEELS


@dataclass
class _Msg:
    msg: Any
    speed: list[tuple[str, int, float]]  # (signal, wheel index, rad/s per unit)
    torque: list[tuple[str, tuple[int, ...], float]]  # (signal, wheels, gain)
    counter: str | None
    counter_mod: int
    checksum: Any
    checksum_byte: int | None
    count: int = 0


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame to send or log."""

    t_s: float
    arbitration_id: int
    data: bytes
    is_extended: bool = False
    is_fd: bool = False


class Framer:
    """Encodes speed and torque samples as the configured messages."""

    def __init__(self, cfg: Config) -> None:
        db = cfg.db
        r = cfg.vehicle.wheel_radius_m
        self._msgs: dict[str, _Msg] = {}
        sig = cfg.signals

        def entry(name: str) -> _Msg:
            if name not in self._msgs:
                m = db.get_message_by_name(name)
                integ = sig.integrity_for(name)
                counter = integ.counter if integ else None
                mod = 1 << m.get_signal_by_name(counter).length if counter else 1
                ck = ck_byte = None
                if integ and integ.checksum:
                    ck = get_checksum(integ.checksum.algorithm, integ.checksum.data_id)
                    s = m.get_signal_by_name(integ.checksum.signal)
                    ck_byte = s.start // 8  # a whole byte (checked by the config)
                self._msgs[name] = _Msg(m, [], [], counter, mod, ck, ck_byte)
            return self._msgs[name]

        for s in sig.speed:
            entry(s.message).speed.append(
                (s.signal, WHEELS.index(s.wheel), speed_factor_rad_s(s.unit, r))
            )
        for t in sig.torque:
            entry(t.message).torque.append(
                (t.signal, tuple(WHEELS.index(w) for w in t.wheels), t.gain)
            )
        self.speed_messages = [n for n, m in self._msgs.items() if m.speed]
        self.torque_messages = [n for n, m in self._msgs.items() if m.torque and not m.speed]

    def _encode(self, e: _Msg, values: dict[str, float]) -> bytes:
        m = e.msg
        full = {}
        for s in m.signals:
            if s.name in values:
                v = values[s.name]
            else:
                v = 0.0
            lo = s.minimum if s.minimum is not None else None
            hi = s.maximum if s.maximum is not None else None
            if lo is not None and v < lo:
                v = lo
            if hi is not None and v > hi:
                v = hi
            full[s.name] = v
        if e.counter:
            full[e.counter] = e.count % e.counter_mod
            e.count += 1
        data = bytearray(m.encode(full, scaling=True, strict=False, padding=False))
        if e.checksum is not None and e.checksum_byte is not None:
            data[e.checksum_byte] = e.checksum(m.frame_id, bytes(data), e.checksum_byte)
        return bytes(data)

    def speed_frames(self, t_s: float, omega_rad_s: Sequence[float]) -> list[Frame]:
        out = []
        for name in self.speed_messages:
            e = self._msgs[name]
            vals = {s: omega_rad_s[i] / f for s, i, f in e.speed}
            out.append(Frame(t_s, e.msg.frame_id, self._encode(e, vals), e.msg.is_extended_frame,
                             bool(getattr(e.msg, "is_fd", False))))
        return out

    def torque_frames(self, t_s: float, torque_nm: Sequence[float]) -> list[Frame]:
        out = []
        for name in self.torque_messages:
            e = self._msgs[name]
            vals = {
                s: (sum(torque_nm[i] for i in ws) / len(ws)) / g for s, ws, g in e.torque if g
            }
            out.append(Frame(t_s, e.msg.frame_id, self._encode(e, vals), e.msg.is_extended_frame,
                             bool(getattr(e.msg, "is_fd", False))))
        return out


def frames_from_samples(
    framer: Framer,
    speed: Iterable[tuple[float, Sequence[float]]],
    torque: Iterable[tuple[float, Sequence[float]]],
) -> Iterator[Frame]:
    """Merge speed and torque sample streams (each time-ordered) into time-ordered frames."""
    si, ti = iter(speed), iter(torque)
    s = next(si, None)
    t = next(ti, None)
    while s is not None or t is not None:
        if t is None or (s is not None and s[0] < t[0]):  # torque first on ties
            assert s is not None
            yield from framer.speed_frames(s[0], s[1])
            s = next(si, None)
        else:
            yield from framer.torque_frames(t[0], t[1])
            t = next(ti, None)
