"""``tfdaemon design``: observer gains from Theorem 1 (LMI design and the paper's check).

* ``tfdaemon design --paper [--json]``: the paper's printed Section 4 matrices with
  the paper's own L and P, checked (not redesigned), plus under ``"design"`` a
  fresh LMI design for the same matrices. (18) is judged to the precision P is
  printed with (four decimals): it holds so with the B of the paper's parameters,
  not with its printed B3 = -64.21 (for -alpha sigma1 = -64.31, a misprint).
* ``tfdaemon design --model passenger-car|paper-section4|paper-printed [--json]``:
  an LMI design for a named parameter set.
* ``tfdaemon design -c CONFIG``: the design the daemon uses for that configuration
  (its vehicle, tire, band, gamma1 and design objective; given gains are verified).

Errors are :class:`tfdaemon.errors.TfdError` (``DesignError`` for the design
itself); :func:`tfdaemon.cli.main` prints them without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

from tfdaemon.errors import TfdError

#: Model names accepted by ``--model``.
MODEL_NAMES: tuple[str, ...] = ("passenger-car", "paper-section4", "paper-printed")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "design",
        help="design observer gains (Theorem 1) and print them",
        description=(
            "Design the observer gains L, P, gamma2 of Theorem 1 by LMI (needs "
            "tfdaemon[design]) and print dbar and the rule-1 threshold (2/r) dbar."
        ),
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--paper",
        action="store_true",
        help="the paper's printed matrices: verify its L and P, and design afresh",
    )
    src.add_argument("--model", choices=MODEL_NAMES, help="design for a named parameter set")
    src.add_argument("-c", "--config", help="design for a configuration file's vehicle")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--gamma1", type=float, default=20000.0, help="adaptation gain (default 20000)")
    p.add_argument(
        "--gamma2", type=float, default=1.0, help="gamma2 of (18), the normalisation (default 1)"
    )
    p.add_argument("--theta-bar", type=float, default=None, help="expected theta (default 2.5)")
    p.add_argument("--dtheta-max", type=float, default=None, help="band half-width (default 2)")
    p.add_argument("--tau", type=float, default=None, help="|theta_dot| bound [1/s] (default 0.1)")
    p.add_argument(
        "--theta-e-max", type=float, default=None, help="|theta_e|max of Theorem 1 (default 0.2)"
    )
    p.add_argument(
        "--objective",
        choices=("printed", "lemma"),
        default="printed",
        help="minimise dbar as printed in Theorem 1 (default) or as Lemma 1 gives it",
    )
    p.add_argument(
        "--pole-radius",
        type=float,
        default=None,
        help="bound on |eig(A+LC)| [1/s] (default 2 x the spectral radius of A; inf: none)",
    )
    p.set_defaults(func=run)


def _band(args: argparse.Namespace) -> Any:
    from tfdaemon.core.params import PAPER_BAND, ThetaBand

    try:
        return ThetaBand(
            theta_bar=PAPER_BAND.theta_bar if args.theta_bar is None else args.theta_bar,
            dtheta_max=PAPER_BAND.dtheta_max if args.dtheta_max is None else args.dtheta_max,
            tau_per_s=PAPER_BAND.tau_per_s if args.tau is None else args.tau,
            theta_e_max=PAPER_BAND.theta_e_max if args.theta_e_max is None else args.theta_e_max,
        )
    except ValueError as err:
        raise TfdError(f"theta band: {err}") from err


def _model(name: str) -> Any:
    from tfdaemon.core import model, params

    if name == "paper-printed":
        return model.paper_printed()
    sets = {"passenger-car": params.PASSENGER_CAR, "paper-section4": params.PAPER_SECTION4}
    return model.state_space(sets[name])


def _design_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {"gamma2": args.gamma2, "objective": args.objective, "pole_radius": args.pole_radius}


def paper_report(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--paper`` object: the paper's L, P checked, and a fresh design under "design".

    ``pb_printed_precision`` judges (18) against the rounding of P's printed digits
    (``design.pb_to_printed_precision``), with the printed B and with the B of the
    paper's own parameters; ``ok``, ``pb_ok`` and ``reasons`` stay the strict check.
    """
    from tfdaemon.core import design, model, params

    ss = model.paper_printed()
    band = _band(args)
    given = design.evaluate_gains(
        ss, band, args.gamma1, model.PAPER_L, model.PAPER_P, gamma2=args.gamma2
    )
    out = design.design_report(ss, band, args.gamma1, design=given)
    fit = design.verify_gains(ss, model.PAPER_L, model.PAPER_P, gamma2=None)
    out["gamma2_least_squares"] = fit.gamma2
    out["pb_residual_least_squares"] = fit.pb_residual
    out["Q_printed"] = (-model.PAPER_MINUS_Q).tolist()
    # (18) to the precision P is printed with: with the printed B, and with the B of the
    # paper's own parameters (B3 = -alpha sigma1 = -64.3125; printed: -64.21)
    h = design.printed_half_units(model.PAPER_P_PRINTED)
    out["pb_printed_precision"] = {
        "half_units_P": h.tolist(),
        **{
            key: _rounding(design.pb_to_printed_precision(m, model.PAPER_P, args.gamma2, h))
            for key, m in (("printed_B", ss),
                           ("parameters_B", model.state_space(params.PAPER_SECTION4)))
        },
    }
    out["design"] = design.design_report(ss, band, args.gamma1, **_design_kwargs(args))
    return out


def _rounding(chk: Any) -> dict[str, Any]:
    return {
        "B": chk.B.tolist(),
        "residual": chk.residual.tolist(),
        "allowed": chk.allowed.tolist(),
        "holds": chk.holds,
        "worst": chk.worst if math.isfinite(chk.worst) else None,
    }


def model_report(args: argparse.Namespace) -> dict[str, Any]:
    from tfdaemon.core import design

    return design.design_report(
        _model(args.model), _band(args), args.gamma1, **_design_kwargs(args)
    )


def _fmt(x: Any) -> str:
    if x is None:
        return "inf"
    if isinstance(x, float):
        return f"{x:.6g}" if math.isfinite(x) else str(x)
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def _summary(rep: dict[str, Any], title: str, emit: Callable[[str], None],
             printed: dict[str, Any] | None = None) -> None:
    """The readable report; ``printed``: (18) judged to the printed precision of P
    (``--paper``), which then gets a line of its own."""
    emit(f"{title}: model {rep['model']}")
    emit(f"  L        = {_fmt(rep['L'])}")
    for i, row in enumerate(rep["P"]):
        emit(f"  {'P        =' if i == 0 else '           '} {_fmt(row)}")
    res = _fmt(rep["pb_residual"])
    emit(f"  gamma2   = {_fmt(rep['gamma2'])}   (P B = gamma2 C^T relative residual {res})")
    emit(f"  eig P    = {_fmt(rep['eig_P'])}")
    emit(f"  eig Q    = {_fmt(rep['eig_Q'])}")
    emit("  eig A+LC = " + ", ".join(f"{_fmt(re)}{im:+.4g}j" for re, im in rep["eig_A_LC"]))
    emit(
        f"  dbar     = {_fmt(rep['dbar'])} (Theorem 1 as printed; Lemma 1 gives "
        f"{_fmt(rep['dbar_lemma'])})"
    )
    emit(f"  rule 1   : |y - y_hat| > {_fmt(rep['residual_threshold'])} rad/s")
    emit(f"  floor    : no gains give dbar < {_fmt(rep['dbar_floor'])} for this model and band")
    b = rep["band"]
    emit(
        f"  rule 2   : |theta_hat - {_fmt(b['theta_bar'])}| > {_fmt(b['dtheta_max'])}"
        f"   (|theta_e|max {_fmt(b['theta_e_max'])}, tau {_fmt(b['tau_per_s'])} 1/s, "
        f"gamma1 {_fmt(rep['gamma1'])})"
    )
    if rep["designed"]:
        emit(
            f"  solved   : {rep['objective']} objective, {rep['solver']}, {rep['n_solves']} LMI "
            f"solves in {rep['solve_time_s']:.2f} s"
        )
    if printed is None or rep["pb_ok"]:
        emit("  (17)-(18): " + ("hold" if rep["ok"] else "FAIL: " + "; ".join(rep["reasons"])))
    else:
        others = [r for r in rep["reasons"] if not r.startswith("P B != gamma2 C^T")]
        emit("  (17)     : " + ("FAIL: " + "; ".join(others) if others else
                                "holds (P > 0, Q > 0, gamma2 > 0)"))
        for line in _wrap(_printed_18(printed, rep["gamma2"]), "  (18)     : "):
            emit(line)
    for note in rep["notes"]:
        emit(f"  note: {note}")


def _printed_18(pp: dict[str, Any], gamma2: float) -> str:
    """(18) to the printed precision of the paper's P, in words."""
    pr, own = pp["printed_B"], pp["parameters_B"]

    def res(c: dict[str, Any]) -> str:
        return f"P B - gamma2 C^T = {_fmt3(c['residual'])}"

    allows = f"rounding P's printed digits allows up to {_fmt3(pr['allowed'])}"
    if pr["holds"]:
        return (f"P B = gamma2 C^T holds to the printed precision of P: {res(pr)}; {allows} "
                f"(gamma2 = {_fmt(gamma2)})")
    if own["holds"]:
        b3, b3p = own["B"][2], pr["B"][2]
        return (
            f"P B = gamma2 C^T holds to the printed precision of P with the B of the "
            f"paper's parameters, {_fmt(own['B'])} (B3 = -alpha sigma1): {res(own)}; "
            f"{allows}. The printed B3 = {_fmt(b3p)} is a misprint ({abs(b3 - b3p):.2g} "
            f"off): with it {res(pr)}, {pr['worst']:.3g}x the rounding in its worst "
            f"component"
        )
    return (f"FAIL: P B != gamma2 C^T beyond the printed precision of P: {res(pr)} "
            f"(printed B), {res(own)} (the B of the paper's parameters); {allows}")


def _fmt3(v: list[float]) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"


def _wrap(text: str, head: str, width: int = 88) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width=width, initial_indent=head,
                         subsequent_indent=" " * len(head), break_long_words=False,
                         break_on_hyphens=False)


def config_report(args: argparse.Namespace) -> dict[str, Any]:
    """The design the daemon uses for a configuration (its objective, its gamma1, and
    its given gains verified instead of redesigned when the config gives them)."""
    from tfdaemon.app import model_state_space
    from tfdaemon.config import GivenGains, load_config
    from tfdaemon.core.design import (
        design_gains,
        design_gains_margin,
        design_report,
        evaluate_gains,
    )

    cfg = load_config(args.config)
    ss = model_state_space(cfg)
    og = cfg.observer
    if isinstance(og.gains, GivenGains):
        d = evaluate_gains(ss, cfg.band, og.gamma1, og.gains.L, og.gains.P, og.gains.gamma2)
        rep = design_report(ss, cfg.band, og.gamma1, design=d)
    elif og.design_objective == "margin":
        rep = design_report(ss, cfg.band, og.gamma1, designer=design_gains_margin)
    else:
        rep = design_report(ss, cfg.band, og.gamma1, designer=design_gains,
                            objective=og.design_objective)
    rep["config"] = str(args.config)
    rep["threshold_in_use"] = cfg.rules.residual_threshold_rad_s
    return rep


def run(args: argparse.Namespace) -> int:
    if args.config:
        rep = config_report(args)
        if args.json:
            print(json.dumps(rep, allow_nan=False))
        else:
            _summary(rep, f"Design for {args.config}", print)
            print(f"  in use   : rule-1 threshold {rep['threshold_in_use']} (config)")
        return 0
    if args.paper:
        rep = paper_report(args)
    elif args.model:
        rep = model_report(args)
    else:
        raise TfdError("design: choose --paper, --model NAME or -c CONFIG")
    if args.json:
        print(json.dumps(rep, allow_nan=False))
        return 0
    if args.paper:
        _summary(rep, "Paper's L and P (checked, not redesigned)", print,
                 printed=rep["pb_printed_precision"])
        print()
        _summary(rep["design"], "Fresh LMI design", print)
    else:
        _summary(rep, "LMI design", print)
    return 0
