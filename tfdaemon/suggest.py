"""A configuration draft from a DBC and a log: which signals are the wheel speeds.

``tfdaemon suggest-config --dbc CAR.dbc LOG`` (:mod:`tfdaemon.cli.suggest_config`) reads
the log through the DBC and proposes what a new user would otherwise find by hand:

* **the speed mapping**: for each wheel, a signal whose name says which wheel (``FL``,
  ``LF``, ``Fl``, ``FRONT_LEFT``, ...) and whose unit is a speed (the DBC's unit read as
  one of :data:`~tfdaemon.config.SPEED_UNITS`, or a name that says speed), in one or two
  messages; of the candidate sets the one whose four speeds agree best while the car
  moves (the median over the log of the largest relative difference from their
  median, at speeds above ``MIN_SPEED_M_S``);
* **the torque candidates**: signals in N m or named torque, with the range they take
  in the log, and engine-speed candidates for a measured drive ratio (``ratio``);
* **the periods**: each chosen message's median frame interval, as
  ``signals.integrity.<msg>.period_s``.

The draft is YAML that ``tfdaemon check-config`` accepts: ``torque: none`` with the
candidates as comments (a torque mapping needs the gain, split and sign a person
decides), ``alarm.enabled: false`` (the vehicle's DBC has no alarm messages). Nothing is
guessed silently: what was not found is an error that says what was looked for.
"""

from __future__ import annotations

import itertools
import math
import re
import statistics
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from tfdaemon.config import DBC_SPEED_UNIT_ALIASES, TORQUE_UNITS
from tfdaemon.core.types import WHEELS
from tfdaemon.errors import TfdError
from tfdaemon.logio import LogFrame

#: Speeds below this [m/s] are not compared (near standstill every sensor reads 0 alike).
MIN_SPEED_M_S = 3.0

#: A candidate set whose four speeds differ by more than this (relative, median over
#: the log) does not measure one car's wheels.
MAX_SPREAD = 0.05

#: Frames decoded per message at most (the agreement needs no more).
MAX_FRAMES_PER_MESSAGE = 20000

_WHEEL_TOKENS: dict[str, tuple[tuple[str, ...], ...]] = {
    "FL": (("fl",), ("lf",), ("front", "left"), ("left", "front"), ("vl",)),
    "FR": (("fr",), ("rf",), ("front", "right"), ("right", "front"), ("vr",)),
    "RL": (("rl",), ("lr",), ("rear", "left"), ("left", "rear"), ("hl",)),
    "RR": (("rr",), ("rear", "right"), ("right", "rear"), ("hr",)),
}
_SPEED_WORDS = frozenset({"speed", "spd", "vel", "velocity", "wheelspeed", "whlspd", "meas"})
_TORQUE_WORDS = frozenset({"torque", "trq", "tq", "tqi", "etq", "etqreal"})
_ENGINE_WORDS = frozenset({"engine", "eng", "rpm", "ne"})


def tokens(name: str) -> list[str]:
    """A signal name's words, lower case: ``WhlFl_W_Meas`` -> whl, fl, w, meas."""
    parts = re.split(r"[_\W]+", name)
    out: list[str] = []
    for p in parts:
        out += [t.lower() for t in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", p)]
    return [t for t in out if t]


def wheel_of(name: str) -> str | None:
    """The wheel a signal name says, or None (none, or more than one)."""
    words = tokens(name)
    found = set()
    for wheel, pats in _WHEEL_TOKENS.items():
        for pat in pats:
            n = len(pat)
            if any(tuple(words[i:i + n]) == pat for i in range(len(words) - n + 1)):
                found.add(wheel)
    return found.pop() if len(found) == 1 else None


@dataclass
class _Series:
    t: list[float] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Draft:
    """What the scan found (see the module doc)."""

    channel: str
    speed: dict[str, tuple[str, str, str]]  # wheel -> (message, signal, unit)
    spread: float  # the chosen set's agreement: median relative spread
    periods_s: dict[str, float]  # message -> median frame interval
    torque: list[tuple[str, str, str, float, float]]  # message, signal, unit, min, max
    engine_speed: list[tuple[str, str, str, float, float]]
    frames: int


def _unit(sig: Any) -> str:
    return (sig.unit or "").lower().replace(" ", "")


def _speed_unit(sig: Any) -> str | None:
    unit = DBC_SPEED_UNIT_ALIASES.get(_unit(sig))
    if unit is None and not _unit(sig) and _SPEED_WORDS & set(tokens(sig.name)):
        return "km/h"  # the commonest; said in the draft's comment
    return unit


def _to_m_s(v: float, unit: str, radius_m: float) -> float:
    return {"km/h": v / 3.6, "m/s": v, "rad/s": v * radius_m,
            "rpm": v * 2.0 * math.pi / 60.0 * radius_m}[unit]


def scan(db: Any, frames: Iterable[LogFrame], channel: str | None = None,
         radius_m: float = 0.3) -> Draft:
    """Scan ``frames`` through the cantools database ``db`` (see the module doc).

    Raises:
        TfdError: no frame of the DBC's messages in the log, or no four wheel speeds.
    """
    by_id = {(m.frame_id, bool(m.is_extended_frame)): m for m in db.messages}
    wheel_sigs: dict[str, list[tuple[Any, Any, str]]] = {w: [] for w in WHEELS}
    wanted: set[str] = set()
    torque_sigs: list[tuple[Any, Any]] = []
    engine_sigs: list[tuple[Any, Any]] = []
    for m in db.messages:
        for s in m.signals:
            w = wheel_of(s.name)
            unit = _speed_unit(s)
            words = set(tokens(s.name))
            if w is not None and unit is not None:
                wheel_sigs[w].append((m, s, unit))
                wanted.add(m.name)
            elif _unit(s) in TORQUE_UNITS or words & _TORQUE_WORDS:
                torque_sigs.append((m, s))
                wanted.add(m.name)
            elif _unit(s) == "rpm" and words & _ENGINE_WORDS and w is None:
                engine_sigs.append((m, s))
                wanted.add(m.name)
    missing = [w for w in WHEELS if not wheel_sigs[w]]
    if missing:  # (the DBC alone says so: before the log is read)
        raise TfdError(
            f"no wheel-speed signal found for {', '.join(missing)}: looked for signals "
            "whose name says the wheel (FL, LF, Fl, FRONT_LEFT, ...) and whose DBC unit is "
            "a speed (km/h, m/s, rad/s, rpm) or whose name says speed")
    counts: dict[str, int] = {}
    times: dict[tuple[str, str], list[float]] = {}
    series: dict[tuple[str, str], _Series] = {}
    n = 0
    for f in frames:
        m = by_id.get((f.arbitration_id, f.is_extended))
        if m is None or not f.data:
            continue
        n += 1
        counts[f.channel] = counts.get(f.channel, 0) + 1
        key = (f.channel, m.name)
        tl = times.setdefault(key, [])
        if len(tl) < MAX_FRAMES_PER_MESSAGE:
            tl.append(f.t_s)
            if m.name in wanted:
                try:
                    d = m.decode(bytes(f.data), decode_choices=False)
                except Exception:
                    continue
                se = series.setdefault(key, _Series())
                se.t.append(f.t_s)
                for k, v in d.items():
                    if isinstance(v, int | float):
                        se.values.setdefault(k, []).append(float(v))
    if not counts:
        raise TfdError("no frame of the log has an ID of a message of the DBC: is it the "
                       "vehicle's DBC, and the log's bus?")
    ch = channel if channel is not None else max(counts, key=lambda c: counts[c])
    best: tuple[float, dict[str, tuple[str, str, str]]] | None = None
    combos: list[dict[str, tuple[Any, Any, str]]] = [{}]
    for w in WHEELS:
        combos = [{**c, w: cand} for c in combos for cand in wheel_sigs[w]
                  if (ch, cand[0].name) in series][:64]
    for combo in combos:
        msgs = {c[0].name for c in combo.values()}
        if len(msgs) > 2:
            continue
        spread = _spread(series, ch, combo, radius_m)
        if spread is None:
            continue
        if best is None or spread < best[0]:
            best = (spread, {w: (c[0].name, c[1].name, c[2]) for w, c in combo.items()})
    if best is None or best[0] > MAX_SPREAD:
        got = "" if best is None else f" (the best set differs by {best[0] * 100:.0f} %)"
        raise TfdError(f"no four wheel speeds on {ch} agree while the car moves{got}: "
                       "is the car driven in this log?")
    periods = {}
    for name in {v[0] for v in best[1].values()}:
        tl = times.get((ch, name), [])
        if len(tl) > 2:
            periods[name] = statistics.median(b - a for a, b in itertools.pairwise(tl))

    def ranges(sigs: list[tuple[Any, Any]]) -> list[tuple[str, str, str, float, float]]:
        out = []
        for m, s in sigs:
            se = series.get((ch, m.name))
            vals = se.values.get(s.name, []) if se is not None else []
            if vals and max(vals) != min(vals):
                out.append((m.name, s.name, s.unit or "", min(vals), max(vals)))
        return out

    return Draft(ch, best[1], best[0], periods, ranges(torque_sigs), ranges(engine_sigs), n)


def _spread(series: dict[tuple[str, str], _Series], ch: str,
            combo: dict[str, tuple[Any, Any, str]], radius_m: float) -> float | None:
    """The median over the log of the largest relative difference of the four speeds
    from their median, at the frames of the first wheel's message (the others' latest
    values), where the median is above MIN_SPEED_M_S; None without such a frame."""
    import numpy as np

    first = series[(ch, combo["FL"][0].name)]
    t = np.asarray(first.t)
    cols = []
    for w in WHEELS:
        m, s, unit = combo[w]
        se = series[(ch, m.name)]
        vals = se.values.get(s.name)
        if not vals:
            return None
        v = np.asarray([_to_m_s(x, unit, radius_m) for x in vals])
        st = np.asarray(se.t)
        idx = np.clip(np.searchsorted(st, t, side="right") - 1, 0, len(st) - 1)
        cols.append(v[idx])
    a = np.stack(cols, axis=1)
    med = np.median(a, axis=1)
    ok = med >= MIN_SPEED_M_S
    if not ok.any():
        return None
    rel = np.max(np.abs(a[ok] - med[ok, None]), axis=1) / med[ok]
    return float(np.median(rel))


def draft_yaml(d: Draft, dbc: str, strict: bool, log: str) -> str:
    """The draft configuration as commented YAML (see the module doc)."""
    lines = [
        f"# Draft by `tfdaemon suggest-config` from {log}. Check every line, then run",
        "# `tfdaemon check-config -c THIS --log LOG` (docs/configuration.md lists every key).",
        f"# The four speeds below agree to {d.spread * 100:.2f} % (median over the log at",
        f"# speeds above {MIN_SPEED_M_S:g} m/s).",
        f"dbc: {dbc}",
        f"dbc_strict: {'true' if strict else 'false'}",
        "bus:",
        "  interface: socketcan",
        f"  channel: {d.channel}                 # the log's bus with the most DBC frames",
        "signals:",
        "  speed:",
    ]
    for w in WHEELS:
        m, s, unit = d.speed[w]
        lines.append(f"    {w}: {{message: {m}, signal: {s}, unit: {unit}}}")
    lines.append("  torque: none                  # the candidates, to map with gain, split "
                 "and sign:")
    if not d.torque:
        lines.append("  #   (no signal in N m or named torque changed in the log)")
    for m, s, unit, lo, hi in d.torque:
        lines.append(f"  #   {m}.{s} [{unit}] {lo:g} .. {hi:g}")
    if d.engine_speed:
        lines.append("  # engine speed, for a measured drive ratio (sources[].ratio):")
        for m, s, unit, lo, hi in d.engine_speed:
            lines.append(f"  #   {m}.{s} [{unit}] {lo:g} .. {hi:g}")
    if d.periods_s:
        lines.append("  integrity:")
        for name, p in sorted(d.periods_s.items()):
            lines.append(f"    {name}: {{period_s: {p:.4g}, timeout_periods: 5}}")
    lines += [
        "vehicle:                        # set the car's own values",
        "  mass_kg: 1600.0",
        "  wheel_radius_m: 0.3",
        "  track_m: 1.55                 # between the wheels of an axle (curves)",
        "  wheelbase_m: 2.7              # between the axles (curves)",
        "alarm:",
        "  enabled: false                # the vehicle's DBC has no tfdaemon alarm messages",
        "",
    ]
    return "\n".join(lines)
