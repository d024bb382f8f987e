"""Plain value types that cross the boundary between the edges and the core."""

from __future__ import annotations

import enum
from typing import Final

WHEELS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
"""Wheel order everywhere: index 0..3."""


class WheelInputs:
    """What one decoded CAN frame tells the engine (immutable).

    Attributes:
        t_s: the frame's timestamp [s] (monotonic source: kernel timestamp or log time).
        omega_rad_s: 4 values, per wheel (FL, FR, RL, RR) the wheel angular speed
            [rad/s], or None where this frame carries no speed for that wheel.
        torque_nm: per wheel the brake torque on the wheel [N m] (positive brakes,
            negative drives), or None where this frame carries no torque for it.

    A plain class with ``Final`` attributes rather than a frozen dataclass: built
    with mypyc it is a native, read-only struct (a frozen dataclass would run
    interpreted code for every frame).
    """

    __slots__ = ("omega_rad_s", "t_s", "torque_nm")

    def __init__(
        self,
        t_s: float,
        omega_rad_s: tuple[float | None, ...],
        torque_nm: tuple[float | None, ...],
    ) -> None:
        # (Variable-length tuple types on purpose: mypyc stores a fixed-length tuple
        # unboxed and would build a new tuple for every indexing by a variable.)
        if len(omega_rad_s) != 4 or len(torque_nm) != 4:
            raise ValueError("WheelInputs needs 4 speeds and 4 torques (FL, FR, RL, RR)")
        self.t_s: Final = t_s
        # (explicit types: the len() check above narrows the parameters to 4-tuples)
        self.omega_rad_s: Final[tuple[float | None, ...]] = omega_rad_s
        self.torque_nm: Final[tuple[float | None, ...]] = torque_nm

    def _key(self) -> tuple[object, ...]:
        return (self.t_s, self.omega_rad_s, self.torque_nm)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WheelInputs) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return (
            f"WheelInputs(t_s={self.t_s!r}, omega_rad_s={self.omega_rad_s!r}, "
            f"torque_nm={self.torque_nm!r})"
        )


class WheelState(enum.IntEnum):
    """Per-wheel state. The integer values are the alarm frame's VAL_ table."""

    INIT = 0  # no sample yet
    OK = 1
    UNOBSERVABLE = 2  # no excitation: theta_hat is not being judged by rule 2
    STALE = 3  # no recent wheel-speed samples
    JUMP_FAULT = 4  # rule 1: |y - y_hat| > threshold
    SHIFT_FAULT = 5  # rule 2: |theta_hat - theta_bar| > dtheta_max
    SENSOR_FAULT = 6  # the wheel-speed signal is implausible (not a tire fault)


class Rule(enum.IntEnum):
    """Which fault rule fired (alarm frame VAL_ table)."""

    NONE = 0
    JUMP = 1
    SHIFT = 2


def is_number(v: object) -> bool:
    """An int or a float, as YAML or JSON gives them; not a bool (Python counts a bool
    as an int, and ``true`` is no number in a config or a state file)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)

