"""Tests of the derivative-free solver (:func:`drillopt.optim.dfo.solve_cobyqa`).

On the analytic surrogate problems of ``test_optim_solvers`` (closed-form optima, real
Formulations): COBYQA must find the same optima from values only, agree with Ipopt, report an
infeasible problem as a failure and count what it evaluated. Its constraints are
``Formulation.values``; these are checked against the exact measures by hand.

Tolerances: COBYQA stops when its trust-region radius reaches ``radius_end`` (1e-7 here, in the
scaled decisions); its quadratic models of a quadratic objective and linear (or piecewise-linear,
the CVaR) constraints are exact up to the interpolation's rounding, so the final iterate is within
a few radii of the optimum: 1e-5 in s, and the objective error is second order in that distance
plus first order in the constraint violation (<= 1e-6): 1e-5 relative, the tolerance of the
other two solvers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_optim_solvers import (
    CRITICAL_BIT_FORCE,
    DEVIATIONS,
    F_TOL,
    LOWER,
    PROBLEMS,
    SPAN,
    UPPER,
    WEIGHTS,
    Z_START,
    QuadraticSurrogate,
    solution_errors,
    solve_surrogate,
    surrogate_problem,
)

from drillopt.optim.dfo import solve_cobyqa
from drillopt.optim.formulation import Formulation
from drillopt.optim.risk import CHANCE_WIDTH, cvar
from drillopt.optim.study import Limit

RADIUS_END = 1e-7
S_TOL = 1e-5


def _cobyqa(name: str):
    prob = surrogate_problem(name)
    ev = prob.make()
    res = solve_cobyqa(
        ev, prob.formulation(), LOWER, UPPER, Z_START, max_evaluations=2000, radius_end=RADIUS_END
    )
    return res, ev


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_cobyqa_finds_closed_form_optimum(name: str) -> None:
    res, ev = _cobyqa(name)
    assert res.success, res.status
    assert res.solver == "cobyqa"
    ds, df = solution_errors(name, res)
    assert ds <= S_TOL, f"{name}: |s - s*| = {ds:.2e}"
    assert df <= F_TOL, f"{name}: relative objective error {df:.2e}"
    assert all(v["satisfied"] for v in res.report["limits"].values())
    # values only: no sensitivities asked for, every evaluation counted once per scenario
    assert res.gradient_simulations == 0 and ev.gradient_simulations == 0
    assert res.simulations == ev.simulations >= res.iterations * surrogate_problem(name).n_scenarios
    assert len(res.history) == res.iterations
    assert res.best_feasible_objective is not None
    assert res.best_feasible_objective <= res.objective + 1e-12


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_cobyqa_agrees_with_ipopt(name: str) -> None:
    a, _ = _cobyqa(name)
    b, _ = solve_surrogate(name, "ipopt")
    assert a.success and b.success, (a.status, b.status)
    assert abs(a.objective - b.objective) <= 1e-4 * abs(b.objective)


def test_cobyqa_infeasible_limit_is_a_failure() -> None:
    lim = Limit("stick_slip", True, "expectation", 0.2)
    form = Formulation(limits=(lim,), risk_weight=0.0, n_scenarios=5)
    res = solve_cobyqa(QuadraticSurrogate((0.4, 0.6, 0.7)), form, LOWER, UPPER, Z_START)
    assert not res.success
    assert res.best_feasible_z is None and res.best_feasible_objective is None
    assert not res.report["limits"]["stick_slip"]["satisfied"]


def test_cobyqa_evaluation_cap_is_a_failure() -> None:
    prob = surrogate_problem("expectation")
    res = solve_cobyqa(prob.make(), prob.formulation(), LOWER, UPPER, Z_START, max_evaluations=8)
    assert not res.success
    assert res.iterations <= 9  # the cap, and the start point evaluated before COBYQA starts


def test_values_are_the_measures_scaled_by_their_bounds() -> None:
    limits = (
        Limit("stick_slip", True, "expectation", 0.4),
        Limit("buckling", True, "cvar", 0.5, beta=0.9),
        Limit("stick_slip", True, "chance", 0.5, eps=0.1),
    )
    form = Formulation(limits=limits, risk_weight=0.0, n_scenarios=5)
    z = LOWER + np.array([0.3, 0.6, 0.8]) * SPAN
    q = QuadraticSurrogate((0.4, 0.6, 0.7), sev_0=0.45)
    ev = q.evaluate(z, derivatives=False)
    sev = ev.values["severity_smooth"]
    ratio = (z[0] - DEVIATIONS) / CRITICAL_BIT_FORCE
    sig = 1.0 / (1.0 + np.exp(-(sev - 0.5) / (CHANCE_WIDTH * 0.5)))
    by_hand = [
        (WEIGHTS @ sev - 0.4) / 0.4,
        (cvar(ratio, WEIGHTS, 0.9) - 0.5) / 0.5,
        WEIGHTS @ sig - 0.1,
    ]
    np.testing.assert_allclose(form.values(ev), by_hand, rtol=1e-14, atol=1e-16)


def test_study_refuses_an_end_radius_above_the_start(tmp_path) -> None:
    from drillopt.optim.study import StudyError
    from drillopt.optim.studyfile import load_study

    shipped = Path(__file__).parents[1] / "studies" / "robust_vs_nominal.toml"
    text = shipped.read_text().replace(
        "[solver]\n", "[solver]\ncobyqa_radius_start = 0.01\ncobyqa_radius_end = 0.05\n"
    )
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(StudyError, match=r"solver\.cobyqa_radius_end.*cobyqa_radius_start"):
        load_study(p)
