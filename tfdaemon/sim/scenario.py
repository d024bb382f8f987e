"""Simulation scenarios: YAML files -> validated, frozen :class:`Scenario` objects.

The schema is documented in ``tfdaemon/sim/scenarios/README.md``; the library of
shipped scenarios lives in ``tfdaemon/sim/scenarios/*.yaml``. Every problem found is
reported with the key path it concerns (``theta.FL.faults[0].jump.at_s: ...``),
all at once, as a :class:`ScenarioError` (a :class:`~tfdaemon.errors.ConfigError`).

The numeric core never sees YAML: a scenario becomes a
:class:`~tfdaemon.sim.plant.PlantCase` plus
:class:`~tfdaemon.sim.plant.IntegratorOptions`, and :meth:`Scenario.simulate`
runs it.
"""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

from tfdaemon.config import yaml_error_at
from tfdaemon.core.params import (
    PAPER_BAND,
    PAPER_SECTION4,
    PASSENGER_CAR,
    ModelParams,
    ThetaBand,
    TireParams,
    VehicleParams,
)
from tfdaemon.core.types import WHEELS
from tfdaemon.errors import ConfigError
from tfdaemon.sim import profiles as pr
from tfdaemon.sim.plant import (
    Drive,
    DriverSpec,
    IntegratorOptions,
    PlantCase,
    SensorFailure,
    SensorSpec,
    SlipControl,
    SpeedSensorSpec,
    TorqueSensorSpec,
    compile_thetas,
    simulate,
)

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
"""The shipped scenario library."""

VEHICLE_PRESETS: dict[str, ModelParams] = {
    "passenger-car": PASSENGER_CAR,
    "paper-section4": PAPER_SECTION4,
}

#: Wheel groups usable as keys of ``theta`` and ``inputs.torque_nm``, least specific first.
WHEEL_GROUPS: dict[str, tuple[str, ...]] = {
    "all": WHEELS,
    "front": ("FL", "FR"),
    "rear": ("RL", "RR"),
    **{w: (w,) for w in WHEELS},
}


class ScenarioError(ConfigError):
    """A scenario file is invalid; ``problems`` lists each problem with its key path."""


@dataclass(frozen=True)
class FaultExpectation:
    """Ground truth of one fault.

    Attributes:
        wheel: FL, FR, RL or RR.
        type: ``jump`` (rule 1) or ``shift`` (rule 2).
        onset_s: when the fault starts [s].
        leaves_band_s: for a shift, when the true theta leaves the normal band [s].
    """

    wheel: str
    type: Literal["jump", "shift"]
    onset_s: float
    leaves_band_s: float | None = None

    @property
    def wheel_index(self) -> int:
        return WHEELS.index(self.wheel)


@dataclass(frozen=True)
class ExcitationWindow:
    """A time window in which a wheel is stated to slip (theta observable)."""

    wheel: str
    from_s: float
    to_s: float


@dataclass(frozen=True)
class Expectation:
    """What tests may assume: the band, the faults (empty: fault-free), excitation."""

    band: ThetaBand
    faults: tuple[FaultExpectation, ...] = ()
    excited: tuple[ExcitationWindow, ...] = ()

    @property
    def fault_free(self) -> bool:
        return not self.faults


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        name, description: from the file.
        case: the plant case (vehicle, inputs, theta, sensors, seed).
        options: integrator and output options (the ``sim`` block).
        expect: the fault ground truth.
        source: where it was loaded from.
    """

    name: str
    description: str
    case: PlantCase
    options: IntegratorOptions
    expect: Expectation
    source: str = field(default="<string>", compare=False)

    @property
    def duration_s(self) -> float:
        return self.case.duration_s

    @property
    def seed(self) -> int:
        return self.case.seed

    @property
    def params(self) -> ModelParams:
        return self.case.params

    def with_seed(self, seed: int) -> Scenario:
        return dataclasses.replace(self, case=dataclasses.replace(self.case, seed=seed))

    def simulate(self, options: IntegratorOptions | None = None) -> Drive:
        """Run the scenario (``options`` overrides the file's ``sim`` block)."""
        return simulate(self.case, options or self.options)

    def theta_profiles(self) -> list[pr.PiecewiseLinear]:
        """The true theta(t) per wheel (as the simulation will use them)."""
        return compile_thetas([self.case])[0]


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------


# A sentence ends at . ! ? before a space and a capital (or an opening parenthesis), not
# after an abbreviation: "Figs. 2-3" goes on (a digit follows), so does "e.g. Foo".
_SENTENCE_END = re.compile(
    r"(?<=[.!?])(?<!\be\.g\.)(?<!\bi\.e\.)(?<!\bcf\.)(?<!\bvs\.)(?<!\bFig\.)"
    r"(?<!\bFigs\.)(?<!\bEq\.)(?<!\bEqs\.)\s+(?=[A-Z(])"
)


def first_sentence(text: str) -> str:
    """The first sentence of a description, whole (its whitespace made single spaces)."""
    flat = " ".join(text.split())
    return _SENTENCE_END.split(flat, maxsplit=1)[0]


def wrap_text(text: str, indent: str = "", first_indent: str | None = None,
              width: int | None = None) -> str:
    """``text`` wrapped to the terminal's width (``shutil.get_terminal_size``: the
    COLUMNS variable, else the terminal, else 80; never under 40), lines indented by
    ``indent`` (the first by ``first_indent`` if given). Words are never cut."""
    cols = width or shutil.get_terminal_size((80, 24)).columns
    return textwrap.fill(
        " ".join(text.split()), width=max(cols, 40),
        initial_indent=indent if first_indent is None else first_indent,
        subsequent_indent=indent, break_long_words=False, break_on_hyphens=False,
    )


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def scenario_path(name: str) -> Path:
    """Path of a shipped scenario by name (``paper-jump``) or of a file."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    q = SCENARIO_DIR / f"{name}.yaml"
    if q.exists():
        return q
    raise ScenarioError(
        [f"{name}: no such scenario file or shipped scenario (shipped: "
         f"{', '.join(list_scenarios())})"]
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a YAML file by path."""
    path = scenario_path(str(name_or_path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError([f"{path}: cannot read: {e.strerror}"]) from None
    return load_scenario_text(text, source=str(path))


def load_scenario_text(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from YAML text."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        where, what = yaml_error_at(e)
        at = f" ({where})" if where else ""
        raise ScenarioError([f"{source}: not valid YAML{at}: {what}"]) from None
    return scenario_from_dict(doc, source=source)


def scenario_from_dict(doc: Any, source: str = "<dict>") -> Scenario:
    """Validate a scenario given as plain data (what YAML gives)."""
    v = _V(source)
    sc = v.scenario(doc)
    if v.problems or sc is None:
        raise ScenarioError(v.problems or [f"{source}: invalid scenario"])
    return sc


# ---------------------------------------------------------------------------
# The validator
# ---------------------------------------------------------------------------

T = TypeVar("T")


class _Bad(Exception):
    """Raised inside the validator to abandon one subtree (already recorded)."""


class _V:
    def __init__(self, source: str) -> None:
        self.source = source
        self.problems: list[str] = []

    # -- recording -------------------------------------------------------
    def bad(self, path: str, msg: str) -> _Bad:
        self.problems.append(f"{self.source}: {path or '<top>'}: {msg}")
        return _Bad()

    def guard(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T | None:
        """Call fn; a _Bad (already recorded) gives None."""
        try:
            return fn(*args, **kwargs)
        except _Bad:
            return None

    # -- primitive readers ------------------------------------------------
    def mapping(self, x: Any, path: str, allowed: Sequence[str],
                required: Sequence[str] = ()) -> Mapping[str, Any]:
        if not isinstance(x, Mapping):
            raise self.bad(path, f"must be a mapping, got {_kind(x)}")
        unknown = [k for k in x if k not in allowed]
        for k in unknown:
            self.bad(_join(path, str(k)),
                     f"unknown key (expected one of: {', '.join(allowed)})")
        missing = [k for k in required if k not in x]
        for k in missing:
            self.bad(_join(path, k), "is required")
        if unknown or missing:
            raise _Bad()
        return x

    def number(self, x: Any, path: str, *, min_: float | None = None, gt: float | None = None,
               max_: float | None = None) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise self.bad(path, f"must be a number, got {_kind(x)}")
        f = float(x)
        if not math.isfinite(f):
            raise self.bad(path, f"must be finite, got {x!r}")
        if min_ is not None and f < min_:
            raise self.bad(path, f"must be >= {min_:g}, got {x!r}")
        if gt is not None and f <= gt:
            raise self.bad(path, f"must be > {gt:g}, got {x!r}")
        if max_ is not None and f > max_:
            raise self.bad(path, f"must be <= {max_:g}, got {x!r}")
        return f

    def integer(self, x: Any, path: str, *, min_: int | None = None) -> int:
        if isinstance(x, bool) or not isinstance(x, int):
            raise self.bad(path, f"must be an integer, got {_kind(x)}")
        if min_ is not None and x < min_:
            raise self.bad(path, f"must be >= {min_}, got {x!r}")
        return int(x)

    def string(self, x: Any, path: str, choices: Sequence[str] | None = None) -> str:
        if not isinstance(x, str) or not x.strip():
            raise self.bad(path, f"must be a non-empty string, got {_kind(x)}")
        if choices is not None and x not in choices:
            raise self.bad(path, f"must be one of {', '.join(choices)}, got {x!r}")
        return x

    def boolean(self, x: Any, path: str) -> bool:
        if not isinstance(x, bool):
            raise self.bad(path, f"must be true or false, got {_kind(x)}")
        return x

    def seq(self, x: Any, path: str, *, min_len: int = 0) -> list[Any]:
        if not isinstance(x, list):
            raise self.bad(path, f"must be a list, got {_kind(x)}")
        if len(x) < min_len:
            raise self.bad(path, f"needs at least {min_len} item(s), got {len(x)}")
        return x

    def fields(self, x: Mapping[str, Any], path: str, spec: Mapping[str, dict[str, Any]]
               ) -> dict[str, Any]:
        """Read numeric/bool/string fields given as name -> reader options."""
        out: dict[str, Any] = {}
        for name, opts in spec.items():
            if name not in x:
                continue
            kind = opts.get("kind", "number")
            p = _join(path, name)
            val: Any
            if kind == "number":
                val = self.guard(self.number, x[name], p, min_=opts.get("min"),
                                 gt=opts.get("gt"), max_=opts.get("max"))
            elif kind == "bool":
                val = self.guard(self.boolean, x[name], p)
            elif kind == "int":
                val = self.guard(self.integer, x[name], p, min_=opts.get("min"))
            elif kind == "optnumber":
                if x[name] is None:
                    out[name] = None
                    continue
                val = self.guard(self.number, x[name], p, gt=opts.get("gt"))
            else:
                val = self.guard(self.string, x[name], p, opts.get("choices"))
            if val is not None:
                out[name] = val
        return out

    def construct(self, cls: Callable[..., T], kwargs: dict[str, Any], path: str) -> T:
        try:
            return cls(**kwargs)
        except (ValueError, pr.ProfileError) as e:
            raise self.bad(path, str(e)) from None

    # -- profiles ------------------------------------------------------------
    def profile(self, x: Any, path: str) -> pr.PiecewiseLinear:
        """A number, {knots: [[t, v], ...]} or {start:, segments: [...]}."""
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return pr.PiecewiseLinear.constant(self.number(x, path))
        m = self.mapping(x, path, ("knots", "start", "t0_s", "segments"))
        if "knots" in m:
            if "segments" in m or "start" in m:
                raise self.bad(path, "give either knots or start/segments, not both")
            knots = self.seq(m["knots"], _join(path, "knots"), min_len=1)
            pts = []
            for i, k in enumerate(knots):
                kp = f"{_join(path, 'knots')}[{i}]"
                if not isinstance(k, list) or len(k) != 2:
                    self.bad(kp, f"a knot is [t_s, value], got {k!r}")
                    continue
                t = self.guard(self.number, k[0], kp + "[0]", min_=0.0)
                val = self.guard(self.number, k[1], kp + "[1]")
                if t is not None and val is not None:
                    pts.append((t, val))
            if len(pts) != len(knots):
                raise _Bad()
            try:
                return pr.PiecewiseLinear.from_knots(pts)
            except pr.ProfileError as e:
                raise self.bad(_join(path, "knots"), str(e)) from None
        if "segments" not in m:
            raise self.bad(path, "needs knots or segments")
        start = self.number(m.get("start", 0.0), _join(path, "start"))
        t0 = self.number(m.get("t0_s", 0.0), _join(path, "t0_s"), min_=0.0)
        segs_raw = self.seq(m["segments"], _join(path, "segments"), min_len=1)
        segs: list[pr.Segment] = []
        ok = True
        for i, sraw in enumerate(segs_raw):
            seg = self.guard(self.segment, sraw, f"{_join(path, 'segments')}[{i}]")
            if seg is None:
                ok = False
            else:
                segs.append(seg)
        if not ok:
            raise _Bad()
        try:
            return pr.segments(start, segs, t0)
        except pr.ProfileError as e:
            raise self.bad(_join(path, "segments"), str(e)) from None

    def segment(self, x: Any, path: str) -> pr.Segment:
        kinds = ("hold", "ramp", "step", "pulse")
        if not isinstance(x, Mapping) or len(x) != 1:
            raise self.bad(path, f"a segment is a one-key mapping ({', '.join(kinds)}), "
                                 f"got {x!r}")
        kind, body = next(iter(x.items()))
        p = _join(path, str(kind))
        if kind not in kinds:
            raise self.bad(p, f"unknown segment (expected one of: {', '.join(kinds)})")
        if kind == "hold":
            if isinstance(body, (int, float)) and not isinstance(body, bool):
                return pr.Hold(self.number(body, p, min_=0.0))
            m = self.mapping(body, p, ("duration_s", "value"), ("duration_s",))
            val = None if "value" not in m else self.number(m["value"], _join(p, "value"))
            return pr.Hold(self.number(m["duration_s"], _join(p, "duration_s"), min_=0.0), val)
        if kind == "ramp":
            m = self.mapping(body, p, ("to", "duration_s"), ("to", "duration_s"))
            return pr.Ramp(self.number(m["to"], _join(p, "to")),
                           self.number(m["duration_s"], _join(p, "duration_s"), min_=0.0))
        if kind == "step":
            if isinstance(body, (int, float)) and not isinstance(body, bool):
                return pr.Step(self.number(body, p))
            m = self.mapping(body, p, ("to",), ("to",))
            return pr.Step(self.number(m["to"], _join(p, "to")))
        m = self.mapping(body, p, ("value", "width_s", "rise_s", "fall_s", "gap_s", "repeat"),
                         ("value", "width_s"))
        kw = self.fields(m, p, {"value": {}, "width_s": {"min": 0.0}, "rise_s": {"min": 0.0},
                                "fall_s": {"min": 0.0}, "gap_s": {"min": 0.0},
                                "repeat": {"kind": "int", "min": 1}})
        if len(kw) != len(m):
            raise _Bad()
        return self.construct(pr.Pulse, kw, p)

    # -- theta ---------------------------------------------------------------
    def theta_spec(self, x: Any, path: str) -> pr.ThetaSpec:
        if isinstance(x, str) or (isinstance(x, (int, float)) and not isinstance(x, bool)):
            return pr.ThetaSpec.constant(self.surface(x, path))
        m = self.mapping(x, path, ("base", "road", "variation", "faults"))
        if ("base" in m) == ("road" in m):
            raise self.bad(path, "give exactly one of base and road")
        base = self.guard(lambda: self.theta_base(m, path))
        variation = None
        if "variation" in m:
            vp = _join(path, "variation")
            vm = self.guard(lambda: self.mapping(
                m["variation"], vp, ("amplitude", "tau_per_s", "correlation_s", "knot_spacing_s"),
                ("amplitude", "tau_per_s")))
            if vm is not None:
                kw = self.fields(vm, vp, {"amplitude": {"gt": 0.0}, "tau_per_s": {"gt": 0.0},
                                          "correlation_s": {"gt": 0.0},
                                          "knot_spacing_s": {"gt": 0.0}})
                if len(kw) == len(vm):
                    variation = self.guard(lambda: self.construct(pr.RoadVariation, kw, vp))
            if variation is None:
                raise _Bad()
        faults: list[pr.Fault] = []
        if "faults" in m:
            fp = _join(path, "faults")
            raw = self.seq(m["faults"], fp)
            ok = True
            for i, f in enumerate(raw):
                got = self.guard(self.fault, f, f"{fp}[{i}]")
                if got is None:
                    ok = False
                else:
                    faults.append(got)
            if not ok:
                raise _Bad()
        if base is None:
            raise _Bad()
        return pr.ThetaSpec(base, variation, tuple(faults))

    def surface(self, x: Any, path: str) -> float:
        if isinstance(x, str):
            if x not in pr.SURFACE_THETA:
                raise self.bad(path, f"unknown surface {x!r} (known: "
                                     f"{', '.join(pr.SURFACE_THETA)}, or a number > 0)")
            return pr.SURFACE_THETA[x]
        return self.number(x, path, gt=0.0)

    def theta_base(self, m: Mapping[str, Any], path: str) -> pr.PiecewiseLinear:
        if "base" in m:
            bp = _join(path, "base")
            b = m["base"]
            if isinstance(b, str) or (isinstance(b, (int, float)) and not isinstance(b, bool)):
                return pr.PiecewiseLinear.constant(self.surface(b, bp))
            return self.profile(b, bp)
        rp = _join(path, "road")
        rm = self.mapping(m["road"], rp, ("surfaces", "transition_rate_per_s"),
                          ("surfaces", "transition_rate_per_s"))
        rate = self.number(rm["transition_rate_per_s"], _join(rp, "transition_rate_per_s"),
                           gt=0.0)
        sp = _join(rp, "surfaces")
        surf = self.seq(rm["surfaces"], sp, min_len=1)
        pieces: list[tuple[float, str | float]] = []
        for i, item in enumerate(surf):
            ip = f"{sp}[{i}]"
            if not isinstance(item, list) or len(item) != 2:
                self.bad(ip, f"a surface is [from_s, dry|wet|snow|theta], got {item!r}")
                continue
            t = self.guard(self.number, item[0], ip + "[0]", min_=0.0)
            th = self.guard(self.surface, item[1], ip + "[1]")
            if t is not None and th is not None:
                pieces.append((t, th))
        if len(pieces) != len(surf):
            raise _Bad()
        try:
            return pr.road_profile(pieces, rate)
        except pr.ProfileError as e:
            raise self.bad(sp, str(e)) from None

    def fault(self, x: Any, path: str) -> pr.Fault:
        if not isinstance(x, Mapping) or len(x) != 1:
            raise self.bad(path, f"a fault is a one-key mapping (jump or drift), got {x!r}")
        kind, body = next(iter(x.items()))
        p = _join(path, str(kind))
        if kind == "jump":
            m = self.mapping(body, p, ("at_s", "to", "by"), ("at_s",))
            if ("to" in m) == ("by" in m):
                raise self.bad(p, "give exactly one of to and by")
            at = self.number(m["at_s"], _join(p, "at_s"), min_=0.0)
            if "to" in m:
                return pr.Jump(at, to=self.number(m["to"], _join(p, "to"), gt=0.0))
            return pr.Jump(at, by=self.number(m["by"], _join(p, "by")))
        if kind == "drift":
            m = self.mapping(body, p, ("onset_s", "rate_per_s", "limit"),
                             ("onset_s", "rate_per_s"))
            onset = self.number(m["onset_s"], _join(p, "onset_s"), min_=0.0)
            rate = self.number(m["rate_per_s"], _join(p, "rate_per_s"))
            if rate == 0:
                raise self.bad(_join(p, "rate_per_s"), "must not be 0")
            limit = None
            if m.get("limit") is not None:
                limit = self.number(m["limit"], _join(p, "limit"), gt=0.0)
            return pr.Drift(onset, rate, limit)
        raise self.bad(p, "unknown fault (expected jump or drift)")

    def per_wheel(self, x: Any, path: str, read: Callable[[Any, str], T]) -> dict[str, T]:
        """Wheel-group mapping -> per wheel value; more specific groups win."""
        m = self.mapping(x, path, tuple(WHEEL_GROUPS))
        out: dict[str, T] = {}
        ok = True
        for group in WHEEL_GROUPS:  # least specific first
            if group not in m:
                continue
            got = self.guard(read, m[group], _join(path, group))
            if got is None:
                ok = False
                continue
            for wname in WHEEL_GROUPS[group]:
                out[wname] = got
        if not ok:
            raise _Bad()
        return out

    # -- blocks ----------------------------------------------------------------
    def vehicle(self, x: Any, path: str) -> ModelParams:
        if isinstance(x, str):
            if x not in VEHICLE_PRESETS:
                raise self.bad(path, f"unknown vehicle preset {x!r} (known: "
                                     f"{', '.join(VEHICLE_PRESETS)})")
            return VEHICLE_PRESETS[x]
        veh_keys = ("mass_kg", "wheel_radius_m", "wheel_inertia_kg_m2", "sigma_v")
        m = self.mapping(x, path, ("preset", "tire", *veh_keys))
        base = PASSENGER_CAR
        if "preset" in m:
            name = self.string(m["preset"], _join(path, "preset"), tuple(VEHICLE_PRESETS))
            base = VEHICLE_PRESETS[name]
        vkw = self.fields(m, path, {k: {} for k in veh_keys})
        tire = base.tire
        if "tire" in m:
            tp = _join(path, "tire")
            tkeys = ("sigma0_per_m", "sigma1_s_per_m", "sigma2_s_per_m", "mu_c", "mu_s", "vs_m_s")
            tm = self.mapping(m["tire"], tp, tkeys)
            tkw = self.fields(tm, tp, {k: {} for k in tkeys})
            if len(tkw) != len(tm):
                raise _Bad()
            tire = self.construct(lambda **kw: dataclasses.replace(base.tire, **kw), tkw, tp)
            assert isinstance(tire, TireParams)
        if len(vkw) != len([k for k in m if k in veh_keys]):
            raise _Bad()
        veh = self.construct(lambda **kw: dataclasses.replace(base.vehicle, **kw), vkw, path)
        assert isinstance(veh, VehicleParams)
        name = base.name if not vkw and "tire" not in m else f"{base.name}+custom"
        return ModelParams(tire=tire, vehicle=veh, name=name)

    def driver(self, x: Any, path: str) -> DriverSpec:
        keys = ("target_speed_m_s", "kp_per_s", "ki_per_s2", "driven_axle", "brake_front_share",
                "max_accel_m_s2", "max_decel_m_s2", "feedforward")
        m = self.mapping(x, path, keys, ("target_speed_m_s",))
        target = self.guard(lambda: self.profile(m["target_speed_m_s"],
                                                 _join(path, "target_speed_m_s")))
        kw = self.fields(m, path, {
            "kp_per_s": {"min": 0.0}, "ki_per_s2": {"min": 0.0},
            "driven_axle": {"kind": "str", "choices": ("front", "rear", "all")},
            "brake_front_share": {"min": 0.0, "max": 1.0},
            "max_accel_m_s2": {"min": 0.0}, "max_decel_m_s2": {"min": 0.0},
            "feedforward": {"kind": "bool"},
        })
        if target is None or len(kw) != len(m) - 1:
            raise _Bad()
        return self.construct(DriverSpec, {"target_speed_m_s": target, **kw}, path)

    def slip_control(self, x: Any, path: str) -> SlipControl | None:
        if isinstance(x, bool):
            return SlipControl() if x else None
        keys = ("slip_release", "slip_reapply", "release_rate_nm_s", "apply_rate_nm_s",
                "min_speed_m_s")
        m = self.mapping(x, path, keys)
        kw = self.fields(m, path, {k: {"gt": 0.0} for k in keys})
        if len(kw) != len(m):
            raise _Bad()
        return self.construct(SlipControl, kw, path)

    def sensor(self, x: Any, path: str) -> SensorSpec:
        m = self.mapping(x, path, ("speed", "torque"))
        common: dict[str, dict[str, Any]] = {
            "period_s": {"gt": 0.0}, "phase_s": {"min": 0.0}, "jitter_s": {"min": 0.0},
            "latency_s": {}, "drop_prob": {"min": 0.0, "max": 0.999}}
        speed = SpeedSensorSpec()
        torque = TorqueSensorSpec()
        ok = True
        if "speed" in m:
            sp = _join(path, "speed")
            spec: dict[str, dict[str, Any]] = {
                **common, "noise_rad_s": {"min": 0.0}, "resolution_km_h": {"min": 0.0},
                "max_km_h": {"kind": "optnumber", "gt": 0.0}}
            sm = self.guard(lambda: self.mapping(m["speed"], sp, (*spec, "failures")))
            got = None
            if sm is not None:
                kw = self.fields(sm, sp, spec)
                failures = self.failures(sm["failures"], _join(sp, "failures")) \
                    if "failures" in sm else ()
                if len(kw) == len(sm) - ("failures" in sm) and failures is not None:
                    kw["failures"] = failures
                    got = self.guard(lambda: self.construct(SpeedSensorSpec, kw, sp))
            if got is None:
                ok = False
            else:
                speed = got
        if "torque" in m:
            tp = _join(path, "torque")
            spec2: dict[str, dict[str, Any]] = {
                **common, "noise_nm": {"min": 0.0}, "resolution_nm": {"min": 0.0}}
            tm = self.guard(self.mapping, m["torque"], tp, tuple(spec2))
            got2 = None
            if tm is not None:
                kw = self.fields(tm, tp, spec2)
                if len(kw) == len(tm):
                    got2 = self.guard(lambda: self.construct(TorqueSensorSpec, kw, tp))
            if got2 is None:
                ok = False
            else:
                torque = got2
        if not ok:
            raise _Bad()
        return SensorSpec(speed, torque)

    def failures(self, x: Any, path: str) -> tuple[SensorFailure, ...] | None:
        """``sensor.speed.failures``: [{wheel, from_s, to_s?, mode?}, ...]; None if any
        item is bad (each problem recorded)."""
        raw = self.guard(lambda: self.seq(x, path))
        if raw is None:
            return None
        out: list[SensorFailure] = []
        ok = True
        for i, item in enumerate(raw):
            ip = f"{path}[{i}]"
            fm = self.guard(self.mapping, item, ip, ("wheel", "from_s", "to_s", "mode"),
                            ("wheel", "from_s"))
            if fm is None:
                ok = False
                continue
            kw = self.fields(fm, ip, {"wheel": {"kind": "str", "choices": WHEELS},
                                      "from_s": {"min": 0.0},
                                      "to_s": {"kind": "optnumber", "gt": 0.0},
                                      "mode": {"kind": "str", "choices": ("zero", "frozen")}})
            if len(kw) != len(fm):
                ok = False
                continue
            kw["wheel"] = WHEELS.index(kw["wheel"])
            got = self.guard(lambda kw=kw, ip=ip: self.construct(SensorFailure, kw, ip))
            if got is None:
                ok = False
            else:
                out.append(got)
        return tuple(out) if ok else None

    def road_path(self, x: Any, path: str, duration: float | None) -> pr.PathSpec:
        """``path``: {track_m, wheelbase_m, turns: [{at_s, duration_s, radius_m, direction,
        ramp_s}, ...]}; each turn must start before ``duration`` (when it is known)."""
        m = self.mapping(x, path, ("track_m", "wheelbase_m", "turns"), ("turns",))
        kw = self.fields(m, path, {"track_m": {"gt": 0.0}, "wheelbase_m": {"gt": 0.0}})
        ok = len(kw) == len(m) - 1
        track = kw.get("track_m", pr.PathSpec().track_m)
        tp = _join(path, "turns")
        raw = self.guard(lambda: self.seq(m["turns"], tp))
        if raw is None:
            raise _Bad()
        keys = ("at_s", "duration_s", "radius_m", "direction", "ramp_s")
        spec: dict[str, dict[str, Any]] = {
            "at_s": {"min": 0.0}, "duration_s": {"gt": 0.0},
            "radius_m": {"min": pr.MIN_TURN_RADIUS_M},
            "direction": {"kind": "str", "choices": ("left", "right")}, "ramp_s": {"gt": 0.0}}
        turns: list[pr.Turn] = []
        for i, item in enumerate(raw):
            ip = f"{tp}[{i}]"
            tm = self.guard(self.mapping, item, ip, keys, keys[:4])
            if tm is None:
                ok = False
                continue
            tkw = self.fields(tm, ip, spec)
            if len(tkw) != len(tm):
                ok = False
                continue
            if duration is not None and tkw["at_s"] >= duration:
                self.bad(_join(ip, "at_s"), f"{tkw['at_s']:g} is not before duration_s "
                                            f"{duration:g}")
                ok = False
                continue
            got = self.guard(lambda tkw=tkw, ip=ip: self.construct(pr.Turn, tkw, ip))
            if got is None:
                ok = False
                continue
            problem = pr.turn_problem(got, turns[-1] if turns else None, track)
            if problem is not None:
                self.bad(ip, problem)
                ok = False
                continue
            turns.append(got)
        if not ok:
            raise _Bad()
        return self.construct(pr.PathSpec, {"turns": tuple(turns), **kw}, path)

    def sim(self, x: Any, path: str) -> IntegratorOptions:
        names = [f.name for f in dataclasses.fields(IntegratorOptions)]
        m = self.mapping(x, path, names)
        spec: dict[str, dict[str, Any]] = {n: {"gt": 0.0} for n in names}
        spec["chunk_steps"] = {"kind": "int", "min": 16}
        spec["engine"] = {"kind": "str", "choices": ("auto", "python", "numpy")}
        kw = self.fields(m, path, spec)
        if len(kw) != len(m):
            raise _Bad()
        return self.construct(IntegratorOptions, kw, path)

    def expect(self, x: Any, path: str) -> Expectation:
        m = self.mapping(x, path, ("band", "faults", "excited"), ("faults",))
        band = PAPER_BAND
        if "band" in m:
            bp = _join(path, "band")
            bkeys = ("theta_bar", "dtheta_max", "tau_per_s", "theta_e_max")
            bm = self.guard(lambda: self.mapping(m["band"], bp, bkeys))
            got = None
            if bm is not None:
                kw = self.fields(bm, bp, {k: {"gt": 0.0} for k in bkeys})
                if len(kw) == len(bm):
                    got = self.guard(lambda: self.construct(
                        lambda **k: dataclasses.replace(PAPER_BAND, **k), kw, bp))
            if got is not None:  # otherwise the problem is recorded already
                assert isinstance(got, ThetaBand)
                band = got
        faults: list[FaultExpectation] = []
        fp = _join(path, "faults")
        raw = self.guard(lambda: self.seq(m["faults"], fp)) or []
        for i, f in enumerate(raw):
            ip = f"{fp}[{i}]"
            fm = self.guard(self.mapping, f, ip, ("wheel", "type", "onset_s", "leaves_band_s"),
                            ("wheel", "type", "onset_s"))
            if fm is None:
                continue
            kw = self.fields(fm, ip, {"wheel": {"kind": "str", "choices": WHEELS},
                                      "type": {"kind": "str", "choices": ("jump", "shift")},
                                      "onset_s": {"min": 0.0}, "leaves_band_s": {"min": 0.0}})
            if len(kw) != len(fm):
                continue
            if kw["type"] == "shift" and "leaves_band_s" not in kw:
                self.bad(_join(ip, "leaves_band_s"), "is required for a shift fault")
                continue
            if kw["type"] == "jump" and "leaves_band_s" in kw:
                self.bad(_join(ip, "leaves_band_s"), "only applies to a shift fault")
                continue
            faults.append(FaultExpectation(**kw))
        excited: list[ExcitationWindow] = []
        if "excited" in m:
            ep = _join(path, "excited")
            raw_e = self.guard(lambda: self.seq(m["excited"], ep)) or []
            for i, e in enumerate(raw_e):
                ip = f"{ep}[{i}]"
                em = self.guard(self.mapping, e, ip, ("wheel", "from_s", "to_s"),
                                ("wheel", "from_s", "to_s"))
                if em is None:
                    continue
                kw = self.fields(em, ip, {"wheel": {"kind": "str", "choices": WHEELS},
                                          "from_s": {"min": 0.0}, "to_s": {"min": 0.0}})
                if len(kw) != 3:
                    continue
                if kw["to_s"] <= kw["from_s"]:
                    self.bad(_join(ip, "to_s"), "must be after from_s")
                    continue
                excited.append(ExcitationWindow(**kw))
        return Expectation(band, tuple(faults), tuple(excited))

    # -- the whole document ------------------------------------------------------
    def scenario(self, doc: Any) -> Scenario | None:
        top = ("name", "description", "duration_s", "seed", "vehicle", "initial", "inputs",
               "theta", "path", "sensor", "sim", "expect")
        m = self.guard(lambda: self.mapping(
            doc, "", top, ("name", "description", "duration_s", "initial", "inputs", "theta",
                           "expect")))
        if m is None:
            return None
        name = self.guard(lambda: self.string(m["name"], "name"))
        desc = self.guard(lambda: self.string(m["description"], "description"))
        duration = self.guard(lambda: self.number(m["duration_s"], "duration_s", gt=0.0))
        seed = self.guard(lambda: self.integer(m.get("seed", 0), "seed", min_=0))
        params = self.guard(lambda: self.vehicle(m.get("vehicle", "passenger-car"), "vehicle"))

        def initial() -> tuple[float, tuple[float, float, float, float] | None]:
            im = self.mapping(m["initial"], "initial", ("speed_m_s", "omega_rad_s"),
                              ("speed_m_s",))
            v0 = self.number(im["speed_m_s"], "initial.speed_m_s", min_=0.0)
            om = None
            if "omega_rad_s" in im:
                raw = self.seq(im["omega_rad_s"], "initial.omega_rad_s", min_len=4)
                if len(raw) != 4:
                    raise self.bad("initial.omega_rad_s", "needs 4 values (FL, FR, RL, RR)")
                vals = [self.number(raw[i], f"initial.omega_rad_s[{i}]", min_=0.0)
                        for i in range(4)]
                om = (vals[0], vals[1], vals[2], vals[3])
            return v0, om

        init = self.guard(initial)

        def inputs() -> tuple[tuple[pr.PiecewiseLinear, ...] | None, DriverSpec | None,
                              SlipControl | None]:
            im = self.mapping(m["inputs"], "inputs", ("torque_nm", "driver", "slip_control"))
            if ("torque_nm" in im) == ("driver" in im):
                raise self.bad("inputs", "give exactly one of torque_nm and driver")
            sc = None
            if "slip_control" in im:
                sc = self.guard(lambda: self.slip_control(im["slip_control"],
                                                          "inputs.slip_control"))
                if sc is None and im["slip_control"] is not False:
                    raise _Bad()
            if "driver" in im:
                return None, self.driver(im["driver"], "inputs.driver"), sc
            per = self.per_wheel(im["torque_nm"], "inputs.torque_nm", self.profile)
            zero = pr.PiecewiseLinear.constant(0.0)
            return tuple(per.get(wn, zero) for wn in WHEELS), None, sc

        inp = self.guard(inputs)

        def theta() -> tuple[pr.ThetaSpec, ...]:
            per = self.per_wheel(m["theta"], "theta", self.theta_spec)
            missing = [wn for wn in WHEELS if wn not in per]
            if missing:
                raise self.bad("theta", f"no theta for wheel(s) {', '.join(missing)} "
                                        "(use 'all' or name them)")
            return tuple(per[wn] for wn in WHEELS)

        thetas = self.guard(theta)
        road = None
        if "path" in m:
            road = self.guard(lambda: self.road_path(m["path"], "path", duration))
        sensor = self.guard(lambda: self.sensor(m.get("sensor", {}), "sensor"))
        options = self.guard(lambda: self.sim(m.get("sim", {}), "sim"))
        expect = self.guard(lambda: self.expect(m["expect"], "expect"))
        if self.problems:
            return None
        assert name is not None and desc is not None and duration is not None
        assert seed is not None and params is not None and init is not None
        assert inp is not None and thetas is not None and sensor is not None
        assert options is not None and expect is not None
        torque, driver, slip = inp
        try:
            case = PlantCase(
                params=params, duration_s=duration, v0_m_s=init[0],
                theta=(thetas[0], thetas[1], thetas[2], thetas[3]),
                torque_nm=None if torque is None else (torque[0], torque[1], torque[2], torque[3]),
                driver=driver, slip_control=slip, sensor=sensor, seed=seed,
                omega0_rad_s=init[1], path=road,
            )
        except ValueError as e:
            self.bad("", str(e))
            return None
        sc = Scenario(name=name, description=desc.strip(), case=case, options=options,
                      expect=expect, source=self.source)
        self.check_consistency(sc)
        return None if self.problems else sc

    # -- cross-checks between theta and expect -------------------------------
    def check_consistency(self, sc: Scenario) -> None:
        try:
            profs = sc.theta_profiles()
        except (ValueError, pr.ProfileError) as e:
            self.bad("theta", str(e))
            return
        band = sc.expect.band
        T = sc.duration_s
        for i, f in enumerate(sc.expect.faults):
            if f.onset_s >= T:
                self.bad(f"expect.faults[{i}].onset_s", f"{f.onset_s:g} is not before "
                                                         f"duration_s {T:g}")
        faulty = {f.wheel for f in sc.expect.faults}
        for wi, wn in enumerate(WHEELS):
            prof = profs[wi]
            if float(min(prof.values)) <= 0:
                self.bad(f"theta.{wn}", "theta must stay > 0")
                continue
            if wn in faulty:
                continue
            exit_t = pr.first_exit(prof, band.low, band.high)
            if exit_t is not None and exit_t <= T:
                self.bad(f"theta.{wn}", f"leaves the normal band [{band.low:g}, {band.high:g}] "
                                        f"at t={exit_t:.3f} s but expect.faults lists no fault "
                                        f"for {wn}")
            steps = [s for s in prof.steps() if s[0] <= T]
            if steps:
                self.bad(f"theta.{wn}", f"jumps at t={steps[0][0]:g} s but expect.faults lists "
                                        f"no fault for {wn}")
            slope = prof.max_abs_slope()
            if slope > band.tau_per_s * (1 + 1e-9):
                self.bad(f"theta.{wn}", f"changes at up to {slope:.4g}/s, faster than "
                                        f"expect.band.tau_per_s = {band.tau_per_s:g}, but "
                                        f"expect.faults lists no fault for {wn}")
        for i, f in enumerate(sc.expect.faults):
            prof = profs[f.wheel_index]
            p = f"expect.faults[{i}]"
            if f.type == "jump":
                near = [s for s in prof.steps() if abs(s[0] - f.onset_s) < 1e-9]
                if not near:
                    self.bad(p, f"theta.{f.wheel} has no jump at onset_s={f.onset_s:g}")
                elif abs(near[0][2] - near[0][1]) <= band.theta_e_max:
                    self.bad(p, f"theta.{f.wheel} jumps by only "
                                f"{near[0][2] - near[0][1]:.3g} at {f.onset_s:g} s (not more "
                                f"than theta_e_max={band.theta_e_max:g})")
            else:
                assert f.leaves_band_s is not None
                exit_t = pr.first_exit(prof, band.low, band.high)
                if exit_t is None or exit_t > T:
                    self.bad(p, f"theta.{f.wheel} never leaves the band [{band.low:g}, "
                                f"{band.high:g}] before duration_s")
                elif abs(exit_t - f.leaves_band_s) > 0.01:
                    self.bad(_join(p, "leaves_band_s"),
                             f"says {f.leaves_band_s:g} s but theta.{f.wheel} leaves the band "
                             f"at {exit_t:.3f} s")
                if f.onset_s > (f.leaves_band_s or 0):
                    self.bad(_join(p, "onset_s"), "is after leaves_band_s")
        for i, win in enumerate(sc.expect.excited):
            if win.to_s > T + 1e-9:
                self.bad(f"expect.excited[{i}].to_s", f"{win.to_s:g} is after duration_s {T:g}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _kind(x: Any) -> str:
    if x is None:
        return "nothing (null)"
    if isinstance(x, bool):
        return f"a boolean ({x!r})"
    if isinstance(x, Mapping):
        return "a mapping"
    if isinstance(x, list):
        return "a list"
    if isinstance(x, str):
        return f"a string ({x!r})"
    return f"{type(x).__name__} ({x!r})"
