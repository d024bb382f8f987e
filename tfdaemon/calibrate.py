"""Threshold calibration from fault-free logs (``tfdaemon calibrate``).

The logs are replayed through the daemon's own path (:func:`tfdaemon.replay.replay_log`:
codec, engine, rules). What rule 1 compares with its threshold -- the *judged
residual*, ``|y - y_hat|`` against the axle mate's, on samples where the wheel is
excited alone, armed and not right after a resynchronisation -- is what the engine
reports through ``Engine.judged_sink``, collected by :class:`JudgedProbe` after every
frame. The same probe keeps ``|theta_hat - theta_bar|`` wherever rule 2 judges it.

Method: peaks over threshold on block maxima
--------------------------------------------
1. Log time is cut into blocks of ``block_s`` (60 s) per wheel; every block with at
   least one judged sample gives its maximum ``M`` (so ``M > x`` means "a residual
   above x at least once in that wheel-minute").
2. The ``k = max(10, n/5)`` largest of the ``n`` maxima exceed ``u`` (the next one).
   Their excesses ``M - u`` are fitted with a generalised Pareto distribution by
   probability-weighted moments (Hosking & Wallis, Technometrics 29, 1987; robust for
   small samples, no optimiser), shape ``xi`` limited to ``[-0.5, 0.5]``.
3. The exceedance rate of ``u`` is ``lambda_u = k / H`` per hour of logs (all wheels
   of the vehicle together, ``H`` the log hours), so the rate of exceeding ``x`` is
   ``lambda_u (1 + xi (x - u) / sigma) ^ (-1 / xi)``. The threshold is the ``x`` whose
   rate is the target (``--target-far`` per 1000 h):
   ``x = u + sigma / xi ((lambda_u / lambda_t) ^ xi - 1)`` (``xi -> 0``:
   ``u + sigma ln(lambda_u / lambda_t)``).
4. The threshold written is ``max(x, 1.1 * largest judged residual seen)``: never at
   or below anything in the logs.

Counting a block with one exceedance as one alarm ignores the debounce
(``jump_trigger_samples`` consecutive samples), so the estimate is conservative.

How much data: at least 30 wheel-blocks with judged samples are required (else an
error). Extrapolation beyond about 100 times the logged (vehicle) hours is unreliable;
the result carries the ratio and a warning above 100. For 1 false alarm per 1000 h
that means about 10 h of logs *with excitation* (braking and acceleration that make
single wheels slip: motorway cruising adds hours but no judged samples).

The theta band: the same fit on the block maxima of ``|theta_hat - theta_bar|`` gives
the smallest ``dtheta_max`` with the target rate; the band written is never narrower
than the configured one (the band defines what a shift fault is), and a wider band is
reported as a finding.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tfdaemon.core.engine import Engine
from tfdaemon.errors import TfdError
from tfdaemon.logio import LogFrame
from tfdaemon.replay import ReplayResult, replay_log

MIN_BLOCKS = 30
MIN_EXCEEDANCES = 10
SAFETY_FACTOR = 1.1
XI_LIMIT = 0.5
MAX_EXTRAPOLATION = 100.0


class CalibrationError(TfdError):
    """The logs cannot calibrate the thresholds (the message says why)."""

    exit_code = 6


# ---------------------------------------------------------------------------
# Recording what the rules judge
# ---------------------------------------------------------------------------


class JudgedProbe:
    """Records what rules 1 and 2 judged, frame by frame, from the engine's own report.

    Rule 1: the engine appends every residual it judges (the wheel's residual minus
    its axle mate's, as compared with the threshold) to ``engine.judged_sink``,
    including the held samples of a lone slip it judged on confirmation. Rule 2: after
    each frame, a wheel whose sample count moved and that rule 2 judges
    (``observable``) gives ``|theta_hat - theta_bar|``. The breakaway test's grip
    readings: a wheel whose reading time (``breakaway_t_s``) moved gives ``(wheel, t,
    theta)`` to ``rec.readings`` (for the evaluation's measured reading error).
    """

    def __init__(self, engine: Engine, rec: ResidualRecorder) -> None:
        self.engine = engine
        self.rec = rec
        self._samples = list(engine.samples)
        self._read_t = list(engine.breakaway_t_s)
        self._sink: list[tuple[int, float, float]] = []
        engine.judged_sink = self._sink

    def after(self, t_s: float) -> None:
        eng = self.engine
        rec = self.rec
        sink = self._sink
        if sink:
            for i, t, judged in sink:
                rec.residual(i, t, abs(judged))
            sink.clear()
        read_t = eng.breakaway_t_s
        if read_t != self._read_t:
            for i in range(len(read_t)):
                if read_t[i] != self._read_t[i]:
                    rec.readings.append((i, read_t[i], eng.breakaway_theta[i]))
            self._read_t = list(read_t)
        samples = eng.samples
        if samples == self._samples:
            return
        obs = eng.observers
        rules = eng.rules
        for i in range(len(samples)):
            if samples[i] != self._samples[i] and rules[i].observable(t_s):
                o = obs[i]
                if o is not None:
                    rec.theta(i, t_s, abs(o.theta_hat - rec.theta_bar))
        self._samples = list(samples)


def replay_probed(
    name: str | Path, codec: Any, engine: Engine, rec: ResidualRecorder, *,
    channel: str | None, frames: Iterable[LogFrame] | None = None,
) -> ReplayResult:
    """:func:`tfdaemon.replay.replay_log` with a :class:`JudgedProbe` after every frame.

    The frames go through replay_log itself (the same Replayer, codec, engine and
    ticks); the probe reads the engine's state after each one.

    Raises:
        LogFormatError: the log cannot be read.
    """
    probe = JudgedProbe(engine, rec)
    return replay_log(
        name, codec, engine, channel=channel, frames=frames, after_frame=probe.after
    )


@dataclass
class ResidualRecorder:
    """Block maxima of the judged residual and theta deviation, per wheel."""

    block_s: float = 60.0
    theta_bar: float = 2.5
    judged: int = 0
    theta_judged: int = 0
    residual_max: dict[tuple[int, int], float] = field(default_factory=dict)
    theta_max: dict[tuple[int, int], float] = field(default_factory=dict)
    offset: int = 0  # block index offset, so several logs never share a block
    #: the breakaway test's grip readings, (wheel, t [s], theta), in order
    readings: list[tuple[int, float, float]] = field(default_factory=list)

    def _key(self, wheel: int, t_s: float) -> tuple[int, int]:
        return wheel, self.offset + math.floor(t_s / self.block_s)

    def _peak(self, store: dict[tuple[int, int], float], wheel: int, t_s: float,
              value: float) -> bool:
        """Keep ``value`` if it is the block's largest; False for a non-finite value."""
        if not math.isfinite(value):
            return False
        k = self._key(wheel, t_s)
        if value > store.get(k, -1.0):
            store[k] = value
        return True

    def residual(self, wheel: int, t_s: float, value: float) -> None:
        if self._peak(self.residual_max, wheel, t_s, value):
            self.judged += 1

    def theta(self, wheel: int, t_s: float, value: float) -> None:
        if self._peak(self.theta_max, wheel, t_s, value):
            self.theta_judged += 1

    def next_log(self, duration_s: float) -> None:
        """Move the block index past a log of ``duration_s`` (for the next log)."""
        self.offset += math.floor(max(duration_s, 0.0) / self.block_s) + 2

    def peaks(self) -> list[float]:
        """The block maxima of the judged residual (one per wheel and block with samples)."""
        return [round(v, 6) for v in self.residual_max.values()]

    @property
    def theta_dev_max(self) -> float | None:
        return max(self.theta_max.values()) if self.theta_max else None


# ---------------------------------------------------------------------------
# The statistics
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ThresholdFit:
    """A peaks-over-threshold fit and the threshold it gives (module doc)."""

    threshold_rad_s: float
    evt_value: float
    largest_seen: float
    u: float
    sigma: float
    xi: float
    xi_raw: float
    exceedances: int
    blocks: int
    hours: float
    target_per_1000h: float
    extrapolation: float
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {
            "threshold_rad_s": round(self.threshold_rad_s, 4),
            "evt_value": round(self.evt_value, 4),
            "largest_seen": round(self.largest_seen, 4),
            "u": round(self.u, 4),
            "sigma": round(self.sigma, 5),
            "xi": round(self.xi, 4),
            "xi_raw": round(self.xi_raw, 4),
            "exceedances": self.exceedances,
            "blocks": self.blocks,
            "hours": round(self.hours, 4),
            "target_per_1000h": self.target_per_1000h,
            "extrapolation": round(self.extrapolation, 2),
            "warnings": list(self.warnings),
        }


def gpd_pwm(excess: Sequence[float]) -> tuple[float, float]:
    """(sigma, xi) of a generalised Pareto fit by probability-weighted moments.

    Hosking & Wallis (1987): with the excesses sorted ascending, ``a0 = mean(y)``,
    ``a1 = mean((1 - p_j) y_(j))``, ``p_j = (j - 0.35) / k``; then
    ``k_h = a0 / (a0 - 2 a1) - 2``, ``sigma = 2 a0 a1 / (a0 - 2 a1)`` and ``xi = -k_h``.
    """
    y = np.sort(np.asarray(excess, dtype=float))
    k = y.size
    a0 = float(y.mean())
    if k < 2 or a0 <= 0.0:
        return max(a0, 1e-12), 0.0
    p = (np.arange(1, k + 1) - 0.35) / k
    a1 = float(np.mean((1.0 - p) * y))
    den = a0 - 2.0 * a1
    if den <= 1e-15:
        return a0, 0.0
    kh = a0 / den - 2.0
    sigma = 2.0 * a0 * a1 / den
    return max(sigma, 1e-12), -kh


def fit_threshold(peaks: Sequence[float], *, hours: float, target_per_1000h: float,
                  block_s: float, what: str = "judged rule-1 residual") -> ThresholdFit:
    """The threshold with ``target_per_1000h`` exceedances per 1000 h (module doc).

    Raises:
        CalibrationError: no peaks, or too few for a fit.
    """
    if not (math.isfinite(target_per_1000h) and target_per_1000h > 0):
        raise CalibrationError(f"--target-far must be > 0 per 1000 h, got {target_per_1000h!r}")
    n = len(peaks)
    if n == 0:
        raise CalibrationError(
            f"no judged samples of the {what}: no wheel slipped alone (excited, above "
            "rules.min_speed_m_s, not common-mode) in the logs, or the breakaway test "
            "found every lone slip at the grip the wheel was known to have "
            "(rules.breakaway_dtheta_min); calibration needs drives with braking or "
            "acceleration that makes single wheels slip")
    if n < MIN_BLOCKS:
        raise CalibrationError(
            f"too little data: {n} {block_s:g}-s wheel-blocks with judged samples of the {what} "
            f"in {hours:.2f} h of logs; need at least {MIN_BLOCKS} (more logs with braking "
            "and acceleration)")
    if hours <= 0:
        raise CalibrationError("the logs span no time")
    m = np.sort(np.asarray(peaks, dtype=float))[::-1]
    k = max(MIN_EXCEEDANCES, n // 5)
    k = min(k, n - 1)
    u = float(m[k])
    excess = m[:k] - u
    sigma, xi_raw = gpd_pwm(excess.tolist())
    xi = min(max(xi_raw, -XI_LIMIT), XI_LIMIT)
    lam_u = k / hours
    lam_t = target_per_1000h / 1000.0
    ratio = lam_u / lam_t
    if ratio <= 1.0:
        x = u
    elif abs(xi) < 1e-6:
        x = u + sigma * math.log(ratio)
    else:
        x = u + sigma / xi * (ratio**xi - 1.0)
    largest = float(m[0])
    thr = max(x, SAFETY_FACTOR * largest)
    extrap = (1000.0 / target_per_1000h) / hours
    warns = []
    if extrap > MAX_EXTRAPOLATION:
        warns.append(
            f"the target's return period ({1000.0 / target_per_1000h:.0f} h) is "
            f"{extrap:.0f}x the {hours:.2f} h of logs (> {MAX_EXTRAPOLATION:.0f}x): the "
            "extrapolation is uncertain; calibrate on more hours")
    if xi_raw > XI_LIMIT:
        warns.append(f"heavy tail (fitted xi {xi_raw:.2f} limited to {XI_LIMIT}): check the "
                     "logs for faults or glitches")
    return ThresholdFit(thr, x, largest, u, sigma, xi, xi_raw, k, n, hours, target_per_1000h,
                        extrap, tuple(warns))


# ---------------------------------------------------------------------------
# Logs -> thresholds -> config
# ---------------------------------------------------------------------------


@dataclass
class Calibration:
    """What calibrate found: the fits, the per-log summaries and the values to write."""

    residual: ThresholdFit
    theta: ThresholdFit | None
    theta_note: str
    logs: list[dict[str, Any]]
    hours: float
    judged: int
    values: dict[str, float]
    theory_threshold_rad_s: float
    configured: dict[str, Any]
    warnings: list[str]

    def as_dict(self) -> dict[str, Any]:
        return {
            "values": self.values,
            "configured": self.configured,
            "theory_threshold_rad_s": round(self.theory_threshold_rad_s, 4),
            "residual_fit": self.residual.as_dict(),
            "theta_fit": None if self.theta is None else self.theta.as_dict(),
            "theta_note": self.theta_note,
            "hours": round(self.hours, 4),
            "judged_samples": self.judged,
            "logs": self.logs,
            "warnings": self.warnings,
        }


def calibrate_logs(cfg: Any, logs: Sequence[Path], *, target_per_1000h: float = 1.0,
                   block_s: float = 60.0, channel: str | None = None) -> Calibration:
    """Replay fault-free ``logs`` and derive the thresholds (module doc).

    Raises:
        CalibrationError: a log decodes to nothing, or the data cannot calibrate.
        LogFormatError: a log cannot be read.
    """
    from tfdaemon.app import build_engine, resolve_gains, user_cache_dir
    from tfdaemon.canio.codec import Codec

    if not (math.isfinite(block_s) and block_s > 0):
        raise CalibrationError(f"--block-s must be > 0, got {block_s!r}")
    for p in logs:
        if not Path(p).is_file():
            raise CalibrationError(f"{p}: no such log file")
    gains = resolve_gains(cfg, user_cache_dir())
    rec = ResidualRecorder(block_s, cfg.band.theta_bar)
    hours = 0.0
    per_log: list[dict[str, Any]] = []
    warnings: list[str] = []
    ch = channel if channel is not None else cfg.bus.channel
    for p in logs:
        engine, _ = build_engine(cfg, gains=gains)
        codec = Codec.from_config(cfg)
        judged0 = rec.judged
        res = replay_probed(p, codec, engine, rec, channel=None if ch == "all" else ch)
        s = res.summary
        if s["frames_used"] == 0:
            why = s.get("warning") or (
                f"{s['frames_read']} frames read, none decoded through the config's DBC and "
                "signal mapping")
            raise CalibrationError(f"{p}: no usable frame: {why}")
        dur = float(s["duration_s"])
        hours += dur / 3600.0
        rec.next_log(dur)
        alarms = {w: a for w, a in s["alarms"].items() if a["jump"] or a["shift"]}
        if alarms:
            warnings.append(
                f"{p}: the current config raises alarms on this log ("
                + ", ".join(f"{w} jump {a['jump']} shift {a['shift']}" for w, a in alarms.items())
                + "): calibrate assumes fault-free logs; check it")
        per_log.append({"log": str(p), "duration_s": round(dur, 3),
                        "judged_samples": rec.judged - judged0,
                        "frames_used": s["frames_used"], "alarms": alarms})
    if hours <= 0:
        raise CalibrationError("the logs span no time (one frame each?)")
    peaks = list(rec.residual_max.values())
    fit = fit_threshold(peaks, hours=hours, target_per_1000h=target_per_1000h, block_s=block_s)
    warnings.extend(fit.warnings)
    band = cfg.band
    theta_fit: ThresholdFit | None = None
    theta_note = ""
    values: dict[str, float] = {"rules.residual_threshold_rad_s": round(fit.threshold_rad_s, 3)}
    try:
        theta_fit = fit_threshold(list(rec.theta_max.values()), hours=hours,
                                  target_per_1000h=target_per_1000h, block_s=block_s,
                                  what="|theta_hat - theta_bar|")
        need = theta_fit.threshold_rad_s
        if need > band.dtheta_max:
            values["band.dtheta_max"] = round(need, 3)
            theta_note = (f"theta_hat strays up to {theta_fit.largest_seen:.3g} from theta_bar on "
                          f"these fault-free logs: the band must widen to dtheta_max "
                          f"{need:.3g} (configured {band.dtheta_max:g}) for the target rate")
            warnings.append(theta_note)
        else:
            theta_note = (f"dtheta_max {band.dtheta_max:g} kept: the fit needs only {need:.3g} "
                          f"(largest |theta_hat - theta_bar| seen {theta_fit.largest_seen:.3g})")
    except CalibrationError as err:
        theta_note = f"dtheta_max {band.dtheta_max:g} kept (not calibrated: {err})"
    thr_cfg = cfg.rules.residual_threshold_rad_s
    return Calibration(
        residual=fit, theta=theta_fit, theta_note=theta_note, logs=per_log, hours=hours,
        judged=rec.judged, values=values, theory_threshold_rad_s=gains.theory_threshold_rad_s,
        configured={"rules.residual_threshold_rad_s": thr_cfg,
                    "band.dtheta_max": band.dtheta_max},
        warnings=warnings,
    )


_PATH_KEYS: tuple[tuple[str, ...], ...] = (("dbc",), ("alarm", "dbc"), ("state_dir",))


def calibrated_config_text(cfg: Any, cal: Calibration, *, command: str = "",
                           overrides: dict[str, Any] | None = None) -> str:
    """The full config (the input's keys) with the calibrated values, as YAML text.

    ``overrides`` (the ``--set`` values the calibration ran with) are written too.
    Relative paths of the input (``dbc``, ``alarm.dbc``, ``state_dir``) are rewritten to
    absolute ones, so the file works wherever it is written.
    """
    import yaml

    from tfdaemon.config import apply_overrides

    src = Path(cfg.source)
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    if not isinstance(doc, dict):
        raise CalibrationError(f"{src}: not a mapping")
    base = src.resolve().parent
    problems: list[str] = []
    apply_overrides(doc, overrides or {}, problems)
    for keys in _PATH_KEYS:
        node: Any = doc
        for k in keys[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict) and isinstance(node.get(keys[-1]), str):
            p = Path(node[keys[-1]])
            if not p.is_absolute():
                node[keys[-1]] = str((base / p).resolve())
    apply_overrides(doc, cal.values, problems)
    if problems:
        raise CalibrationError(f"{src}: " + "; ".join(problems))
    f = cal.residual
    head = [
        "# tfdaemon configuration written by `tfdaemon calibrate`",
        f"# from {src} {('(' + command + ')') if command else ''}".rstrip(),
        f"# {len(cal.logs)} fault-free log(s), {cal.hours:.3f} h, {cal.judged} judged samples",
        f"# rule 1: the {f.exceedances} largest of {f.blocks} wheel-block maxima fitted above u:",
        f"#   u {f.u:.4g}, sigma {f.sigma:.4g}, xi {f.xi:.3g}; rate {f.target_per_1000h:g} per "
        f"1000 h at {f.evt_value:.4g} rad/s; largest seen {f.largest_seen:.4g};",
        f"#   written max(fit, {SAFETY_FACTOR} x largest) = {f.threshold_rad_s:.4g} rad/s "
        f"(theory (2/r) dbar = {cal.theory_threshold_rad_s:.4g})",
        f"# rule 2: {cal.theta_note}",
    ]
    for w in cal.warnings:
        head.append(f"# warning: {w}")
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    return "\n".join(head) + "\n" + body
