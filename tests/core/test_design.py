"""Theorem 1: verification of given gains, the bound dbar, and the LMI design."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tfdaemon.cli import main
from tfdaemon.core import design
from tfdaemon.core.model import (
    PAPER_L,
    PAPER_MINUS_Q,
    PAPER_P,
    PAPER_P_PRINTED,
    StateSpace,
    paper_printed,
    state_space,
)
from tfdaemon.core.params import PAPER_BAND, PAPER_SECTION4, PASSENGER_CAR
from tfdaemon.errors import DesignError

GAMMA1 = 20000.0


def _hand_model(C: list[float], B: list[float] | None = None) -> StateSpace:
    """A small stable model with G(s) = sum_i c_i / (s + i) for B = [1, 1, 1]."""
    return StateSpace(
        A=np.diag([-1.0, -2.0, -3.0]),
        B=np.array([1.0, 1.0, 1.0] if B is None else B),
        C=np.array(C),
        E=np.array([0.0, 0.0, 1.0]),
        r_m=0.3,
        tire=PAPER_SECTION4.tire,
        u_per_torque=1.0,
        name="hand",
    )


def _independent_17_18(ss: StateSpace, L: np.ndarray, P: np.ndarray, gamma2: float) -> np.ndarray:
    """(17)-(18) checked with numpy alone; returns Q."""
    assert L.shape == (3,) and P.shape == (3, 3)
    assert np.allclose(P, P.T, rtol=0, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(P).min() > 0
    Acl = ss.A + np.outer(L, ss.C)
    Q = -(Acl.T @ P + P @ Acl)
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T)).min() > 0
    assert gamma2 > 0
    PB = P @ ss.B
    assert np.linalg.norm(PB - gamma2 * ss.C) <= 1e-6 * np.linalg.norm(PB)
    assert np.all(np.linalg.eigvals(Acl).real < 0)
    return Q


def _dbar_printed(eP: np.ndarray, eQ: np.ndarray, gamma2: float) -> float:
    te, tau = PAPER_BAND.theta_e_max, PAPER_BAND.tau_per_s
    num = eP.max() * 4 * te * tau + 4 * te**2
    return math.sqrt(num / (eP.min() * eQ.min()) * gamma2 / GAMMA1)


# --------------------------------------------------------------------------
# The paper's own numbers (no cvxpy needed)
# --------------------------------------------------------------------------


def test_paper_gains_reproduce_section4() -> None:
    ss = paper_printed()
    chk = design.verify_gains(ss, PAPER_L, PAPER_P, gamma2=1.0)
    np.testing.assert_allclose(chk.eig_P, [0.0061, 0.924, 1.904], rtol=5e-3, atol=1e-4)
    assert chk.eig_Q[0] == pytest.approx(0.665, abs=1e-3)
    np.testing.assert_allclose(chk.eig_Q, [0.665, 9.72, 60.0], rtol=5e-3)
    # The printed "Q" is -Q; it matches the printed A to two decimals.
    np.testing.assert_allclose(chk.Q, -PAPER_MINUS_Q, atol=0.02)
    ev = chk.eig_A_LC
    assert ev[0].real == pytest.approx(-70.0, abs=0.05)
    assert ev[1].real == pytest.approx(-10.9, abs=0.05)
    assert abs(ev[1].imag) == pytest.approx(16.2, abs=0.05)
    assert chk.p_pos_def and chk.q_pos_def
    # The printed P satisfies (18) only to about 2 %: it does not pass a 1e-6 check.
    assert not chk.pb_ok
    assert 0.01 < chk.pb_residual < 0.05
    bd = design.theorem1_bound(chk.eig_P, chk.eig_Q, GAMMA1, 1.0, PAPER_BAND, ss.r_m)
    assert bd.valid
    assert bd.dbar == pytest.approx(0.062, rel=0.01)
    assert bd.residual_threshold == pytest.approx(0.495, rel=0.01)
    assert bd.dbar == pytest.approx(_dbar_printed(chk.eig_P, chk.eig_Q, 1.0), rel=1e-12)


def test_printed_half_units_are_half_the_last_printed_digit() -> None:
    np.testing.assert_allclose(
        design.printed_half_units([["1.0", "-0.3872", "5"], ["0.1", "12", "-1e-3"]]),
        [[0.05, 0.00005, 0.5], [0.05, 0.5, 0.0005]])


def test_the_paper_p_fits_18_to_its_printed_digits_with_its_parameters_b() -> None:
    """Issue 18: `design --paper` printed FAIL for (18). P is printed to four decimals
    (its 1.0 and 0.1 to one), which allows P B to be off gamma2 C^T by at most
    sum_j h_kj |B_j| in component k: [3.45, 3.45, 0.0067] with the printed B. The third
    component, [-0.3872, -0.8552, 0.8342] . B, is off by 0.085: no rounding of P's
    digits explains that. The printed B3 = -64.21 does: with the B the paper's own
    parameters give (B3 = -alpha sigma1 = -64.3125, and its printed A has alpha sigma1
    = 12.86 x 5 = 64.3) P B - gamma2 C^T is [0.0018, 0.00005, -0.0007], within."""
    h = design.printed_half_units(PAPER_P_PRINTED)
    np.testing.assert_allclose(PAPER_P, [[float(x) for x in row] for row in PAPER_P_PRINTED])
    printed = design.pb_to_printed_precision(paper_printed(), PAPER_P, 1.0, h)
    np.testing.assert_allclose(printed.residual, [-0.0379, -0.0876, 0.0848], atol=1e-4)
    np.testing.assert_allclose(printed.allowed, [3.453, 3.453, 0.00666], atol=1e-3)
    assert not printed.holds and printed.worst == pytest.approx(0.0848 / 0.00666, rel=1e-2)
    own = design.pb_to_printed_precision(state_space(PAPER_SECTION4), PAPER_P, 1.0, h)
    np.testing.assert_allclose(own.residual, [0.0018, 0.00005, -0.0006875], atol=1e-6)
    assert own.holds and own.worst < 0.6
    # a genuine failure is one: gamma2 = 1.5
    assert not design.pb_to_printed_precision(state_space(PAPER_SECTION4), PAPER_P, 1.5,
                                              h).holds


def test_paper_gains_fail_on_plus_g_model() -> None:
    """With A[1,0] = +g (eq. 7) the paper's P, L give an indefinite Q."""
    chk = design.verify_gains(state_space(PAPER_SECTION4), PAPER_L, PAPER_P, gamma2=1.0)
    assert chk.eig_Q[0] == pytest.approx(-0.02, abs=0.005)
    assert not chk.q_pos_def and not chk.ok
    assert any("(17)" in r for r in chk.reasons)
    d = design.evaluate_gains(state_space(PAPER_SECTION4), PAPER_BAND, GAMMA1, PAPER_L, PAPER_P)
    assert not d.bound.valid and math.isinf(d.dbar)


def test_theorem1_bound_rounded_paper_numbers() -> None:
    """paper-notes.md: lambda 1.9 / 0.006 / 0.67 give dbar 0.0623 and (2/r) dbar 0.498."""
    bd = design.theorem1_bound([0.006, 1.9], [0.67], GAMMA1, 1.0, PAPER_BAND, 0.25)
    assert bd.dbar == pytest.approx(0.0623, abs=5e-5)
    assert bd.residual_threshold == pytest.approx(0.498, abs=5e-4)


def test_dbar_lemma_follows_from_r1_r2_r3() -> None:
    lP, LP, lQ, g2 = 0.006, 1.9, 0.67, 1.0
    te, tau = PAPER_BAND.theta_e_max, PAPER_BAND.tau_per_s
    k = g2 / GAMMA1
    # r3(s) = lQ s^2 - 4 k te tau vanishes at c; d0 = r1^{-1}(r2(c)).
    c = math.sqrt(4 * k * te * tau / lQ)
    r2c = LP * c**2 + 4 * k * te**2
    d0 = math.sqrt(r2c / lP)
    bd = design.theorem1_bound([lP, LP], [lQ], GAMMA1, g2, PAPER_BAND, 0.25)
    assert bd.dbar_lemma == pytest.approx(d0, rel=1e-12)
    assert bd.dbar_lemma < bd.dbar  # lambda_min(Q) < 1: the printed value is the larger


@settings(max_examples=50, deadline=None)
@given(s=st.floats(min_value=1.5, max_value=1e3))
def test_scaling_leaves_lemma_invariant_and_lowers_printed(s: float) -> None:
    chk = design.verify_gains(paper_printed(), PAPER_L, PAPER_P, gamma2=1.0)
    b1 = design.theorem1_bound(chk.eig_P, chk.eig_Q, GAMMA1, 1.0, PAPER_BAND, 0.25)
    bs = design.theorem1_bound(s * chk.eig_P, s * chk.eig_Q, GAMMA1, s, PAPER_BAND, 0.25)
    assert bs.dbar_lemma == pytest.approx(b1.dbar_lemma, rel=1e-9)
    assert bs.dbar < b1.dbar


def test_bound_invalid_without_positive_definiteness() -> None:
    bd = design.theorem1_bound([0.1, 1.0], [-0.02, 3.0], GAMMA1, 1.0, PAPER_BAND, 0.25)
    assert not bd.valid and math.isinf(bd.dbar) and math.isinf(bd.residual_threshold)


def test_verify_gains_fits_gamma2_and_flags_asymmetry() -> None:
    ss = _hand_model([1.0, 1.0, 1.0])  # C = B: P = 2 I gives P B = 2 C^T
    chk = design.verify_gains(ss, [-1.0, -1.0, -1.0], 2.0 * np.eye(3))
    assert chk.gamma2_fitted and chk.gamma2 == pytest.approx(2.0)
    assert chk.pb_ok and chk.ok
    P = 2.0 * np.eye(3)
    P[0, 1] = 0.1
    assert any("symmetric" in r for r in design.verify_gains(ss, [0, 0, 0], P).reasons)
    with pytest.raises(DesignError):
        design.verify_gains(ss, [1.0, 2.0], np.eye(3))


# --------------------------------------------------------------------------
# Structural pre-checks (no cvxpy needed: they run first)
# --------------------------------------------------------------------------


def test_invariant_zeros_match_transfer_numerator() -> None:
    # G(s) = 1/(s+1) + 1/(s+2) + 1/(s+3): numerator 3 s^2 + 12 s + 11.
    z = design.invariant_zeros(_hand_model([1.0, 1.0, 1.0]))
    np.testing.assert_allclose(np.sort(z.real), np.sort(np.roots([3, 12, 11]).real), rtol=1e-9)
    zp = design.invariant_zeros(paper_printed())
    np.testing.assert_allclose(zp.real, [-26.2, -8.14], atol=0.05)
    zs = design.invariant_zeros(state_space(PAPER_SECTION4))
    np.testing.assert_allclose(zs.real, [-4.9, -4.0], atol=1e-6)


def test_design_rejects_cb_not_positive() -> None:
    ss = _hand_model([-1.0, -1.0, -1.0])
    with pytest.raises(DesignError, match="C B"):
        design.design_gains(ss, PAPER_BAND, GAMMA1)


def test_design_rejects_right_half_plane_zero() -> None:
    # -1/(s+1) + 1/(s+2) + 1/(s+3): C B = 1 > 0, numerator s^2 + 2 s - 1, zero at +0.414.
    ss = _hand_model([-1.0, 1.0, 1.0])
    assert ss.CB > 0
    z = design.invariant_zeros(ss)
    assert z.real.max() == pytest.approx(math.sqrt(2) - 1, rel=1e-9)
    with pytest.raises(DesignError, match="zero"):
        design.design_gains(ss, PAPER_BAND, GAMMA1)


def test_design_rejects_zero_on_axis() -> None:
    """Without rolling resistance the LuGre model has a zero at -g sigma_v = 0."""
    from dataclasses import replace

    car = replace(PASSENGER_CAR, vehicle=replace(PASSENGER_CAR.vehicle, sigma_v=0.0))
    with pytest.raises(DesignError, match="sigma_v"):
        design.design_gains(state_space(car), PAPER_BAND, GAMMA1)


def test_missing_cvxpy_is_a_design_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(DesignError, match=r"tfdaemon\[design\]"):
        design.design_gains(paper_printed(), PAPER_BAND, GAMMA1)


def test_importing_design_does_not_import_cvxpy() -> None:
    code = "import sys, tfdaemon.core.design; print('cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------
# LMI design (cvxpy)
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ss", "dbar_max"),
    [
        (state_space(PASSENGER_CAR), 1.0),  # max lambda_min(Q) alone gives about 1.2
        (state_space(PAPER_SECTION4), 0.062),
        (paper_printed(), 0.062),  # the paper's own gains give 0.062
    ],
    ids=["passenger-car", "paper-section4", "paper-printed"],
)
def test_design_satisfies_17_18(ss: StateSpace, dbar_max: float) -> None:
    pytest.importorskip("cvxpy")
    d = design.design_gains(ss, PAPER_BAND, GAMMA1)
    Q = _independent_17_18(ss, d.L, d.P, d.gamma2)
    np.testing.assert_allclose(d.Q, Q, rtol=1e-9, atol=1e-9 * np.abs(Q).max())
    eP, eQ = np.linalg.eigvalsh(d.P), np.linalg.eigvalsh(Q)
    dbar = _dbar_printed(eP, eQ, d.gamma2)
    assert d.dbar == pytest.approx(dbar, rel=1e-9)
    assert d.residual_threshold == pytest.approx(2 / ss.r_m * dbar, rel=1e-9)
    assert d.dbar < dbar_max
    assert d.designed and d.check.ok and d.gamma2 == 1.0
    assert np.max(np.abs(np.linalg.eigvals(ss.A + np.outer(d.L, ss.C)))) <= d.pole_radius * 1.001
    assert d.solve_time_s < 10.0
    assert d.dbar_floor <= d.dbar and d.dbar_floor <= d.dbar_lemma


def test_dbar_floor() -> None:
    """The floor a |B|^2 / (2 zeta gamma1 C B) is below the paper's gains' dbar."""
    ss = paper_printed()
    fl = design.dbar_floor(ss, PAPER_BAND, GAMMA1)
    zeta = 8.1427  # the zero nearest the axis
    expect = math.sqrt(0.08 * float(ss.B @ ss.B) / (2 * zeta * GAMMA1 * ss.CB))
    assert fl == pytest.approx(expect, rel=1e-4)
    d = design.evaluate_gains(ss, PAPER_BAND, GAMMA1, PAPER_L, PAPER_P, 1.0)
    assert d.dbar_floor == pytest.approx(fl) and fl < d.dbar_lemma < d.dbar
    # The passenger car's rolling-resistance zero -g sigma_v sets a high floor.
    car = design.dbar_floor(state_space(PASSENGER_CAR), PAPER_BAND, GAMMA1)
    assert 0.4 < car < 0.6
    assert math.isinf(design.dbar_floor(_hand_model([-1.0, 1.0, 1.0]), PAPER_BAND, GAMMA1))


def test_design_lemma_objective_and_gamma2_normalisation() -> None:
    pytest.importorskip("cvxpy")
    ss = paper_printed()
    d1 = design.design_gains(ss, PAPER_BAND, GAMMA1, objective="lemma")
    d3 = design.design_gains(ss, PAPER_BAND, GAMMA1, gamma2=3.0, objective="lemma")
    _independent_17_18(ss, d3.L, d3.P, 3.0)
    # The Lemma 1 value does not depend on the scale fixed by gamma2.
    assert d3.dbar_lemma == pytest.approx(d1.dbar_lemma, rel=0.02)
    with pytest.raises(DesignError, match="objective"):
        design.design_gains(ss, PAPER_BAND, GAMMA1, objective="fastest")


def test_design_report_is_plain_json() -> None:
    pytest.importorskip("cvxpy")
    rep = design.design_report(state_space(PAPER_SECTION4), PAPER_BAND, GAMMA1)
    text = json.dumps(rep, allow_nan=False)
    back = json.loads(text)
    for key in (
        "A", "B", "C", "L", "P", "gamma2", "eig_P", "eig_Q", "dbar", "residual_threshold",
        "Q", "eig_A_LC", "dbar_lemma", "pb_residual", "model", "band", "gamma1",
    ):  # fmt: skip
        assert key in back, key
    assert back["model"] == "paper-section4" and back["ok"] is True
    assert np.array(back["P"]).shape == (3, 3) and len(back["L"]) == 3


# --------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------

REPORT_KEYS = {"A", "B", "C", "L", "P", "gamma2", "eig_P", "eig_Q", "dbar", "residual_threshold"}


def test_cli_paper_json(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("cvxpy")
    assert main(["design", "--paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert REPORT_KEYS <= set(out)
    assert out["dbar"] == pytest.approx(0.062, rel=0.01)
    assert out["residual_threshold"] == pytest.approx(0.495, rel=0.01)
    assert out["L"] == [5.0, 0.0, 5.0] and out["gamma2"] == 1.0 and out["designed"] is False
    np.testing.assert_allclose(out["P"], PAPER_P)
    np.testing.assert_allclose(out["eig_P"], [0.0061, 0.924, 1.904], rtol=5e-3, atol=1e-4)
    assert REPORT_KEYS <= set(out["design"])
    assert out["design"]["ok"] is True and out["design"]["designed"] is True
    assert out["design"]["dbar"] < out["dbar"]


def test_cli_paper_says_18_holds_to_the_printed_precision_and_why(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Issue 18: it printed "verified", then "FAIL: P B != gamma2 C^T (0.0231)"."""
    pytest.importorskip("cvxpy")
    assert main(["design", "--paper"]) == 0
    text = capsys.readouterr().out
    paper = text.split("Fresh LMI design")[0]
    assert "FAIL" not in paper and "verified" not in paper, paper
    assert "(17)     : holds" in paper, paper
    flat = " ".join(paper.split())
    assert ("(18) : P B = gamma2 C^T holds to the printed precision of P with the B of the "
            "paper's parameters, [-20, -49, -64.3125]") in flat, flat
    assert "The printed B3 = -64.21 is a misprint" in flat, flat
    assert "P B - gamma2 C^T = [-0.0379, -0.0876, 0.0848]" in flat, flat
    assert "rounding P's printed digits allows up to [3.45, 3.45, 0.00666]" in flat, flat
    # a genuine failure still says so
    assert main(["design", "--paper", "--gamma2", "1.5"]) == 0
    paper = capsys.readouterr().out.split("Fresh LMI design")[0]
    assert "(18)     : FAIL: P B != gamma2 C^T beyond the printed precision of P" in paper
    # and the JSON carries the check (the strict 1e-6 one unchanged)
    assert main(["design", "--paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pb_ok"] is False and out["ok"] is False
    pp = out["pb_printed_precision"]
    assert pp["printed_B"]["holds"] is False and pp["parameters_B"]["holds"] is True
    assert pp["parameters_B"]["B"] == [-20.0, -49.0, -64.3125]


@pytest.mark.parametrize("name", ["passenger-car", "paper-section4"])
def test_cli_model_json(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("cvxpy")
    assert main(["design", "--model", name, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert REPORT_KEYS <= set(out) and out["model"] == name and out["ok"] is True


def test_cli_summary_and_errors(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("cvxpy")
    assert main(["design", "--model", "paper-section4"]) == 0
    text = capsys.readouterr().out
    assert "dbar" in text and "rule 1" in text and "hold" in text
    assert main(["design", "-c", "no-such-config.yaml"]) == 2  # a ConfigError, no traceback
    assert "no-such-config.yaml" in capsys.readouterr().err
    assert main(["design"]) == 1
    assert "--paper" in capsys.readouterr().err
