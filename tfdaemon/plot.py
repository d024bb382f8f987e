"""Figures (optional extra ``plot``: matplotlib).

* :func:`plot_replay`: theta_hat and the residual per wheel of a replay, with
  the band, the rule-1 threshold and the alarm intervals shaded, each wheel's state
  as a band under its traces (grey: never judged), and a legend for every line.
* :func:`paper_figures`: the equivalents of the paper's Figs. 2-5 for the
  ``paper-jump`` and ``paper-shift`` scenarios: the residual y - y_hat against
  its threshold, and theta and theta_hat against time with the band.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tfdaemon.core.types import WHEELS, WheelState
from tfdaemon.errors import TfdError

FAULT_CODES = (int(WheelState.JUMP_FAULT), int(WheelState.SHIFT_FAULT))


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise TfdError("plots need matplotlib: pip install 'tfdaemon[plot]'") from err
    return plt


def _runs(t: list[float], keys: list[Any]) -> Iterator[tuple[float, float, Any]]:
    """(start, end, key) of each run of equal ``keys`` over the times ``t``: a run ends
    at the first sample of the next, the last at ``t[-1]``."""
    if not t:
        return
    start, cur = t[0], keys[0]
    for tk, k in zip(t[1:], keys[1:], strict=False):
        if k != cur:
            yield start, tk, cur
            start, cur = tk, k
    yield start, t[-1], cur


def _shade_alarms(ax: Any, t: list[float], codes: list[float]) -> None:
    for start, end, on in _runs(t, [int(c) in FAULT_CODES for c in codes]):
        if on:
            ax.axvspan(start, end, color="tab:red", alpha=0.15, lw=0)


#: the colour of each state in the state bands of :func:`plot_replay`
STATE_COLORS: dict[WheelState, str] = {
    WheelState.INIT: "0.85",
    WheelState.OK: "tab:green",
    WheelState.UNOBSERVABLE: "0.6",
    WheelState.STALE: "tab:orange",
    WheelState.JUMP_FAULT: "tab:red",
    WheelState.SHIFT_FAULT: "tab:purple",
    WheelState.SENSOR_FAULT: "tab:brown",
}


def _state_band(ax: Any, t: list[float], codes: list[float]) -> None:
    """The wheel's state as a coloured band along the bottom of ``ax``: green where it
    was judged healthy, grey where it was never looked at (UNOBSERVABLE)."""
    for start, end, code in _runs(t, [int(c) for c in codes]):
        ax.axvspan(start, end, ymin=0.0, ymax=0.07, color=STATE_COLORS[WheelState(code)],
                   lw=0)


def replay_figure(result: Any, cfg: Any) -> Any:
    """The figure of :func:`plot_replay` (returned for inspection; the caller closes
    it): per wheel theta_hat with the band and the residual with the rule-1 threshold,
    alarms shaded, the state as a band under each trace, one legend for every line."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _pyplot()
    tr = result.trace
    if not tr or not tr["t"]:
        raise TfdError("nothing to plot: the replay used no frame")
    t0 = tr["t"][0]
    t = [x - t0 for x in tr["t"]]
    thr = cfg.rules.residual_threshold_rad_s
    fig, axes = plt.subplots(4, 2, figsize=(13, 10.5), sharex=True)
    for i, w in enumerate(WHEELS):
        a_th, a_res = axes[i]
        a_th.plot(t, tr[f"theta_{w}"], color="tab:blue", lw=1)
        a_th.axhline(cfg.band.low, color="k", ls="--", lw=0.8)
        a_th.axhline(cfg.band.high, color="k", ls="--", lw=0.8)
        a_th.set_ylabel(f"{w} theta_hat")
        a_res.plot(t, tr[f"residual_{w}"], color="tab:green", lw=0.8)
        if isinstance(thr, (int, float)):
            a_res.axhline(thr, color="tab:red", ls="--", lw=0.8)
            a_res.axhline(-thr, color="tab:red", ls="--", lw=0.8)
        a_res.set_ylabel(f"{w} y - y_hat [rad/s]")
        for ax in (a_th, a_res):
            _shade_alarms(ax, t, tr[f"state_{w}"])
            _state_band(ax, t, tr[f"state_{w}"])
    axes[-1][0].set_xlabel("t since first frame [s]")
    axes[-1][1].set_xlabel("t since first frame [s]")
    handles = [
        Line2D([], [], color="tab:blue", lw=1, label="theta_hat"),
        Line2D([], [], color="k", ls="--", lw=0.8,
               label=f"theta band {cfg.band.low:g}..{cfg.band.high:g} (rule 2)"),
        Line2D([], [], color="tab:green", lw=0.8, label="residual y - y_hat"),
        Patch(color="tab:red", alpha=0.15, label="alarm raised"),
    ]
    if isinstance(thr, (int, float)):
        handles.insert(3, Line2D([], [], color="tab:red", ls="--", lw=0.8,
                                 label=f"rule-1 threshold +-{thr:g} rad/s"))
    handles += [Patch(color=c, label=f"state {st.name}") for st, c in STATE_COLORS.items()]
    fig.legend(handles=handles, loc="upper center", ncol=7, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.965))
    fig.suptitle(f"tfdaemon replay: {result.path}")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig


def plot_replay(result: Any, cfg: Any, out: Path) -> Path:
    """theta_hat and residual per wheel against log time, alarms shaded, states as
    bands (:func:`replay_figure`), written to ``out``."""
    plt = _pyplot()
    fig = replay_figure(result, cfg)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def paper_figures(cfg: Any, out_dir: Path) -> list[Path]:
    """Figs. 2-5 equivalents: paper-jump and paper-shift through the default engine."""
    from tfdaemon.app import build_engine
    from tfdaemon.sim.scenario import load_scenario

    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, figs in (("paper-jump", (2, 3)), ("paper-shift", (4, 5))):
        sc = load_scenario(name)
        d = sc.simulate()
        (fault,) = sc.expect.faults
        i = WHEELS.index(fault.wheel)
        eng, _ = build_engine(cfg)
        t, res, th, state = [], [], [], []
        for inp in d.wheel_inputs():
            eng.on_inputs(inp)
            if inp.omega_rad_s[i] is not None and eng.observers[i] is not None:
                s = eng.snapshot(i)
                t.append(inp.t_s)
                res.append(s.residual_rad_s)
                th.append(s.theta_hat)
                state.append(float(int(s.state)))
        thr = eng.rule_params.residual_threshold_rad_s
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(t, res, lw=0.8, color="tab:green", label="y - y_hat = omega - omega_hat")
        ax.axhline(thr, color="tab:red", ls="--", lw=0.8, label=f"threshold {thr:g} rad/s")
        ax.axhline(-thr, color="tab:red", ls="--", lw=0.8)
        _shade_alarms(ax, t, state)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("rad/s")
        ax.set_title(f"Fig. {figs[0]} equivalent ({name}, wheel {fault.wheel}; alarm shaded)")
        ax.legend(loc="lower left", fontsize=8)
        fig.tight_layout()
        p = out_dir / f"fig{figs[0]}-{name}-residual.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(d.truth.t_s, d.truth.theta[:, i], color="k", lw=1.2, label="theta (true)")
        ax.plot(t, th, color="tab:blue", lw=1, label="theta_hat")
        band = sc.expect.band
        ax.axhline(band.high, color="tab:red", ls="--", lw=0.8, label="theta_bar +/- dtheta_max")
        ax.axhline(band.low, color="tab:red", ls="--", lw=0.8)
        _shade_alarms(ax, t, state)
        ax.set_xlabel("t [s]")
        ax.set_title(f"Fig. {figs[1]} equivalent ({name}, wheel {fault.wheel}; alarm shaded)")
        ax.legend(loc="upper left", fontsize=8)
        fig.tight_layout()
        p = out_dir / f"fig{figs[1]}-{name}-theta.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written
