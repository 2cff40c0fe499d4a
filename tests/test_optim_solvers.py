"""Tests of the two solvers of the setpoint problem (docs/optimization.md "Solvers"):
:func:`drillopt.optim.scp.solve_scp` and :func:`drillopt.optim.ipopt.solve_ipopt`.

Both run on analytic surrogate problems whose optimum is known in closed form (or by a 1-D root
find): a fake evaluator returns a real :class:`~drillopt.optim.problem.Evaluation` built from
analytic per-scenario values with exact gradients, and the problem is a real
:class:`~drillopt.optim.formulation.Formulation`, so the rows, the CVaR auxiliaries and the
reports are the ones of a study.

Tolerances, from the solvers' stopping rules:

- decision (scaled to [0, 1]): SCP stops when an accepted step is below ``tol = 1e-4`` (in s);
  its model is a damped-BFGS QP, so the last steps contract superlinearly and the distance to the
  optimum is below the last step: 5e-4 (5 x tol). Ipopt stops at a scaled KKT error of 1e-6;
  with curvatures of order 1 in s that is a distance of order 1e-6: 2e-5.
- objective, relative: both points satisfy the rows to 1e-6 (the feasibility tolerance) and are
  stationary to the tolerances above; the objective error is first order in the violation
  (multipliers of order 1 to 10 on rows of order 1) and second order in the distance: 1e-5.
- agreement of the two solvers' objectives: 1e-4 relative (docs/optimization.md: they must agree).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.optimize import brentq

from drillopt.io.casefile import load_case
from drillopt.optim.formulation import ROP_SCALE, Formulation, pair
from drillopt.optim.ipopt import FEASIBILITY_TOL, SolveResult, solve_ipopt
from drillopt.optim.lateralq import LATERAL_QUANTITIES
from drillopt.optim.limits import (
    BUCKLING,
    HOLE_CLEANING,
    LIMIT_KINDS,
    PUMP,
    STICK_SLIP,
    LimitKind,
    limit_kind,
    register_limit,
)
from drillopt.optim.problem import Evaluation
from drillopt.optim.quantities import QUANTITIES
from drillopt.optim.risk import (
    CHANCE,
    CHANCE_WIDTH,
    CVAR,
    DETERMINISTIC,
    EXPECTATION,
    RISK_MEASURES,
    register_risk_measure,
    risk_measure,
)
from drillopt.optim.rules import ScenarioSet
from drillopt.optim.scp import solve_scp
from drillopt.optim.study import LIMIT_DEFAULTS, LIMITS, Limit

RPM = 2.0 * math.pi / 60.0  # rad/s
#: bounds of z = (f_c N, U_in m/s, Omega rad/s): the defaults of docs/optimization.md
LOWER = np.array([20e3, 0.5, 40 * RPM])
UPPER = np.array([200e3, 3.0, 200 * RPM])
SPAN = UPPER - LOWER
W2 = 1078e3  # hook-load support's upper end of the seed case (N)
A_BIT, A_INNER = 0.05, 0.01  # m2, only for the hole-cleaning and pump quantities

#: K = 5 scenarios with non-uniform weights (hook-load deviations dW_k, N)
WEIGHTS = np.array([0.05, 0.15, 0.30, 0.30, 0.20])
DEVIATIONS = np.array([-4e3, -2e3, 0.0, 1.5e3, 3e3])
#: CVaR_0.9 of -dW by hand: the upper 10 % tail of -dW holds 0.05 at 4 kN and 0.05 (of the 0.15)
#: at 2 kN, so its mean is 3 kN; then CVaR_0.9((f_c - dW) / f_cr) = (f_c + 3 kN) / f_cr
CVAR_09_MINUS_DW = 3e3
CRITICAL_BIT_FORCE = 200e3  # N

S_TOL = {"scp": 5e-4, "ipopt": 2e-5}
F_TOL = 1e-5
AGREE_TOL = 1e-4
SOLVERS = {"scp": solve_scp, "ipopt": solve_ipopt}


def _evaluation(z, weights, deviations, values, gradients, critical_bit_force) -> Evaluation:
    """A real Evaluation from per-scenario values (missing QUANTITIES filled in) and gradients."""
    K = weights.size
    vals = {
        "severity": values["severity_smooth"],
        "wob_max": values["wob_max_smooth"],
        "converged": np.ones(K),
        "stick_fraction": np.zeros(K),
        # the top drive's quantities (no limit on them in these problems)
        **{q: np.full(K, np.nan) for q in QUANTITIES if q.startswith("top_drive") or q == "mse"},
        **values,
    }
    # an evaluation without lateral limits holds no lateral quantity (problem.study_lateral)
    assert set(vals) == set(QUANTITIES) - set(LATERAL_QUANTITIES)
    sc = ScenarioSet(
        bit_force=float(z[0]),
        w0=W2 - float(z[0]),
        deviations=deviations.copy(),
        weights=weights.copy(),
        d_deviations=np.zeros(K),
        d_weights=np.zeros(K),
    )
    return Evaluation(
        z=np.asarray(z, float).copy(),
        scenarios=sc,
        values=vals,
        gradients=gradients,
        critical_bit_force=critical_bit_force,
        critical_bit_force_grad=0.0,
        flow_rate=float(z[1]) * A_INNER,
        pump_pressure=1e6 * float(z[1]) ** 2,
        pump_pressure_grad=2e6 * float(z[1]),
        a_bit=A_BIT,
        a_inner=A_INNER,
    )


class QuadraticSurrogate:
    """Analytic scenario quantities in the scaled decision s = (z - LOWER) / SPAN.

    - rop_k(s) = R (1 + e_k) - R sum_i a_i (s_i - c_i - h_k [i = 0])^2 (m/s), so that
      E[rop] = R (1 + E[e]) - R (sum_i a_i (s_i - m_i)^2 + a_0 Var[h]), m = c + E[h] e_0;
    - severity_smooth_k(s) = sev_0 + delta_k + p . s (linear in z);
    - wob_max_smooth_k = f_c - dW_k, with a constant critical bit force.
    """

    R = 5e-3
    A = np.array([1.0, 0.5, 2.0])
    E = np.array([-0.10, -0.05, 0.0, 0.05, 0.10])
    H = np.array([0.10, -0.05, 0.0, 0.05, 0.10])
    DELTA = np.array([-0.02, -0.01, 0.0, 0.01, 0.02])

    def __init__(self, centre, sev_0: float = 0.3, sev_slope=(0.1, 0.05, 0.1)) -> None:
        self.centre = np.asarray(centre, float)
        self.sev_0 = float(sev_0)
        self.sev_slope = np.asarray(sev_slope, float)
        self.simulations = 0
        self.gradient_simulations = 0

    @property
    def mean_centre(self) -> np.ndarray:
        """m: the maximiser of E[rop] over R^3."""
        return self.centre + np.array([WEIGHTS @ self.H, 0.0, 0.0])

    def expected_rop(self, s) -> float:
        var_h = WEIGHTS @ (self.H - WEIGHTS @ self.H) ** 2
        sq = self.A @ (np.asarray(s) - self.mean_centre) ** 2
        return float(self.R * (1 + WEIGHTS @ self.E) - self.R * (sq + self.A[0] * var_h))

    def evaluate(self, z, derivatives: bool = True) -> Evaluation:
        z = np.asarray(z, float)
        s = (z - LOWER) / SPAN
        K = WEIGHTS.size
        dev = np.tile(s - self.centre, (K, 1))
        dev[:, 0] -= self.H
        sev = self.sev_0 + self.DELTA + self.sev_slope @ s
        values = {
            "rop": self.R * (1 + self.E) - self.R * (self.A * dev**2).sum(axis=1),
            "severity_smooth": sev,
            "wob_max_smooth": z[0] - DEVIATIONS,
        }
        gradients = None
        if derivatives:
            self.gradient_simulations += K
            gradients = {
                "rop": -2 * self.R * self.A * dev / SPAN,
                "severity_smooth": np.tile(self.sev_slope / SPAN, (K, 1)),
                "wob_max_smooth": np.tile([1.0, 0.0, 0.0], (K, 1)),
            }
        else:
            self.simulations += K
        return _evaluation(z, WEIGHTS, DEVIATIONS, values, gradients, CRITICAL_BIT_FORCE)


class BitRockSteadyState:
    """The steady bit-rock law of the seed (docs/model.md section 6, seed eq. 15), nominal (K = 1):
    ROP = Z^2 (a2 WOB - a1) + Z a3 Omega, Z = Omega / sqrt(Omega^2 + e^2), WOB = f_c, and a
    linear limit quantity (f_c + r Omega) / w_ref served as the smooth severity."""

    R_OMEGA = 3000.0  # N s/rad
    W_REF = 250e3  # N

    def __init__(self) -> None:
        br = load_case("ritto2009").bit_rock
        self.a1, self.a2, self.a3, self.e = br.a1, br.a2, br.a3, br.regularisation
        self.simulations = 0
        self.gradient_simulations = 0

    def rop(self, f_c: float, omega: float) -> tuple[float, float, float]:
        """ROP and its derivatives w.r.t. f_c and Omega."""
        z = omega / math.sqrt(omega**2 + self.e**2)
        dz = self.e**2 / (omega**2 + self.e**2) ** 1.5
        r = z * z * (self.a2 * f_c - self.a1) + z * self.a3 * omega
        dr_f = z * z * self.a2
        dr_w = 2 * z * dz * (self.a2 * f_c - self.a1) + self.a3 * (dz * omega + z)
        return r, dr_f, dr_w

    def evaluate(self, z, derivatives: bool = True) -> Evaluation:
        z = np.asarray(z, float)
        r, dr_f, dr_w = self.rop(z[0], z[2])
        values = {
            "rop": np.array([r]),
            "severity_smooth": np.array([(z[0] + self.R_OMEGA * z[2]) / self.W_REF]),
            "wob_max_smooth": np.array([z[0]]),
        }
        gradients = None
        if derivatives:
            self.gradient_simulations += 1
            gradients = {
                "rop": np.array([[dr_f, 0.0, dr_w]]),
                "severity_smooth": np.array([[1.0, 0.0, self.R_OMEGA]]) / self.W_REF,
                "wob_max_smooth": np.array([[1.0, 0.0, 0.0]]),
            }
        else:
            self.simulations += 1
        return _evaluation(z, np.ones(1), np.zeros(1), values, gradients, CRITICAL_BIT_FORCE)


# -- the problems and their closed-form optima ------------------------------------------------
@dataclass(frozen=True)
class Problem:
    """A surrogate problem, its optimum s* (NaN: a coordinate the objective does not see) and
    the optimal objective f* = -E[ROP*] / ROP_SCALE."""

    make: Callable[[], object]
    limits: tuple
    n_scenarios: int
    s_opt: np.ndarray
    f_opt: float

    def formulation(self) -> Formulation:
        return Formulation(limits=self.limits, risk_weight=0.0, n_scenarios=self.n_scenarios)


def _quadratic(centre, s_opt, limits=(), **kw) -> Problem:
    q = QuadraticSurrogate(centre, **kw)
    s_opt = np.asarray(s_opt, float)
    return Problem(
        lambda: QuadraticSurrogate(centre, **kw),
        limits,
        5,
        s_opt,
        -q.expected_rop(s_opt) / ROP_SCALE,
    )


def _interior() -> Problem:
    q = QuadraticSurrogate((0.4, 0.6, 0.3))
    return _quadratic((0.4, 0.6, 0.3), q.mean_centre)


def _on_bound() -> Problem:
    # the objective's maximiser has s_2 = 1.3: the optimum is on the upper bound of Omega
    m = QuadraticSurrogate((0.4, 0.6, 1.3)).mean_centre
    return _quadratic((0.4, 0.6, 1.3), (m[0], m[1], 1.0))


def _expectation() -> Problem:
    # min sum a_i (s_i - m_i)^2 s.t. p . s <= b: s* = m - tau A^-1 p, tau = (p.m - b) / p A^-1 p
    centre, level = (0.6, 0.6, 0.7), 0.4
    q = QuadraticSurrogate(centre)
    m, p, a = q.mean_centre, q.sev_slope, q.A
    b = level - q.sev_0 - WEIGHTS @ q.DELTA
    tau = (p @ m - b) / (p @ (p / a))
    assert tau > 0  # the limit is active
    s_opt = m - tau * p / a
    assert np.all((s_opt > 0) & (s_opt < 1))
    return _quadratic(centre, s_opt, (Limit("stick_slip", True, "expectation", level),))


def _buckling_cvar_bit_force(level: float) -> float:
    # CVaR_0.9((f_c - dW) / f_cr) = (f_c + CVaR_0.9(-dW)) / f_cr <= level
    return level * CRITICAL_BIT_FORCE - CVAR_09_MINUS_DW


def _cvar() -> Problem:
    centre, level = (0.6, 0.6, 0.3), 0.5
    m = QuadraticSurrogate(centre).mean_centre
    s0 = (_buckling_cvar_bit_force(level) - LOWER[0]) / SPAN[0]
    assert s0 < m[0]  # the limit is active
    lim = Limit("buckling", True, "cvar", level, beta=0.9)
    return _quadratic(centre, (s0, m[1], m[2]), (lim,))


def _cvar_vertex() -> Problem:
    # the CVaR limit on f_c and the upper bounds of U_in and Omega: a vertex of the constraints
    centre, level = (0.6, 1.3, 1.3), 0.5
    s0 = (_buckling_cvar_bit_force(level) - LOWER[0]) / SPAN[0]
    lim = Limit("buckling", True, "cvar", level, beta=0.9)
    return _quadratic(centre, (s0, 1.0, 1.0), (lim,))


def _chance() -> Problem:
    # P(severity > 0.5) <= 0.1 with the logistic indicator of the formulation (width 0.02 max):
    # the SMOOTHED problem's optimum, s_2* the root of the smoothed probability minus eps (the
    # exact-indicator limit would allow s_2 <= 0.3, the weight 0.2 of the top scenario > eps)
    centre, level, eps = (0.4, 0.6, 0.7), 0.5, 0.1
    q = QuadraticSurrogate(centre, sev_0=0.45, sev_slope=(0.0, 0.0, 0.1))

    def smoothed(s2: float) -> float:
        g = q.sev_0 + q.DELTA + 0.1 * s2
        return float(WEIGHTS @ (1 / (1 + np.exp(-(g - level) / (CHANCE_WIDTH * level))))) - eps

    s2 = brentq(smoothed, 0.0, 1.0, xtol=1e-14)
    m = q.mean_centre
    assert s2 < m[2]  # the limit is active
    lim = Limit("stick_slip", True, "chance", level, eps=eps)
    return _quadratic(centre, (m[0], m[1], s2), (lim,), sev_0=0.45, sev_slope=(0.0, 0.0, 0.1))


def _bit_rock() -> Problem:
    # ROP grows with f_c, so the limit f_c + r Omega <= level w_ref is active; along it the
    # optimum is the root of d ROP / d Omega - r d ROP / d f_c (the KKT condition)
    br, level = BitRockSteadyState(), 0.5
    c = level * br.W_REF

    def kkt(omega: float) -> float:
        _, dr_f, dr_w = br.rop(c - br.R_OMEGA * omega, omega)
        return dr_w - br.R_OMEGA * dr_f

    omega = brentq(kkt, LOWER[2], UPPER[2], xtol=1e-14)
    f_c = c - br.R_OMEGA * omega
    s_opt = np.array([(f_c - LOWER[0]) / SPAN[0], np.nan, (omega - LOWER[2]) / SPAN[2]])
    assert 0 < s_opt[0] < 1 and 0 < s_opt[2] < 1
    lim = Limit("stick_slip", True, "expectation", level)
    return Problem(BitRockSteadyState, (lim,), 1, s_opt, -br.rop(f_c, omega)[0] / ROP_SCALE)


PROBLEMS = {
    "interior": _interior,
    "on_bound": _on_bound,
    "expectation": _expectation,
    "cvar": _cvar,
    "cvar_vertex": _cvar_vertex,
    "chance_smoothed": _chance,
    "bit_rock": _bit_rock,
}
Z_START = LOWER + 0.5 * SPAN  # infeasible for the expectation, CVaR and chance limits


@functools.cache
def surrogate_problem(name: str) -> Problem:
    return PROBLEMS[name]()


@functools.cache
def solve_surrogate(name: str, solver: str, hessian: str = "bfgs") -> tuple[SolveResult, object]:
    prob = surrogate_problem(name)
    ev = prob.make()
    kw = {"hessian": hessian} if solver == "scp" else {}
    return SOLVERS[solver](ev, prob.formulation(), LOWER, UPPER, Z_START, **kw), ev


def solution_errors(name: str, res: SolveResult) -> tuple[float, float]:
    prob = surrogate_problem(name)
    s = (res.z - LOWER) / SPAN
    seen = ~np.isnan(prob.s_opt)
    return (
        float(np.max(np.abs(s[seen] - prob.s_opt[seen]))),
        abs(res.objective - prob.f_opt) / abs(prob.f_opt),
    )


# -- (a), (b): each solver finds the closed-form optimum --------------------------------------
@pytest.mark.parametrize("solver", sorted(SOLVERS))
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_solver_finds_closed_form_optimum(name: str, solver: str) -> None:
    res, _ = solve_surrogate(name, solver)
    assert res.success, res.status
    assert res.solver == solver
    ds, df = solution_errors(name, res)
    assert ds <= S_TOL[solver], f"{name} {solver}: |s - s*| = {ds:.2e}"
    assert df <= F_TOL, f"{name} {solver}: relative objective error {df:.2e}"
    # the exact report agrees: every limit holds (exact quantities = smooth ones here, except
    # the chance limit, whose exact probability is below the smoothed one at this optimum)
    assert all(v["satisfied"] for v in res.report["limits"].values())
    assert res.best_feasible_z is not None
    assert res.best_feasible_objective <= res.objective + 1e-12


# -- (c): the solvers agree -------------------------------------------------------------------
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_solvers_agree(name: str) -> None:
    a, _ = solve_surrogate(name, "scp")
    b, _ = solve_surrogate(name, "ipopt")
    assert a.success and b.success, (a.status, b.status)
    assert abs(a.objective - b.objective) <= AGREE_TOL * abs(b.objective)


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_infeasible_limit_is_a_failure(solver: str) -> None:
    # E[severity] >= 0.3 + E[delta] over the whole box: a limit of 0.2 cannot be met
    lim = Limit("stick_slip", True, "expectation", 0.2)
    form = Formulation(limits=(lim,), risk_weight=0.0, n_scenarios=5)
    ev = QuadraticSurrogate((0.4, 0.6, 0.7))
    kw = {"max_iter": 50} if solver == "scp" else {}
    res = SOLVERS[solver](ev, form, LOWER, UPPER, Z_START, **kw)
    assert not res.success
    assert res.status not in ("converged", "Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert res.best_feasible_z is None and res.best_feasible_objective is None
    assert not res.report["limits"]["stick_slip"]["satisfied"]
    # both end at the least violation, the corner s = 0 where every severity is smallest
    np.testing.assert_allclose((res.z - LOWER) / SPAN, 0.0, atol=1e-4)
    if solver == "scp":
        assert res.status == "locally_infeasible"


# -- SCP specifics ----------------------------------------------------------------------------
def test_scp_lp_subproblem_at_a_vertex() -> None:
    # without curvature (an LP) the SCP converges on the tolerances at a vertex optimum ...
    res, _ = solve_surrogate("cvar_vertex", "scp", "none")
    assert res.success, res.status
    ds, df = solution_errors("cvar_vertex", res)
    assert ds <= S_TOL["scp"] and df <= F_TOL


def test_scp_lp_subproblem_off_a_vertex_is_not_reported_as_optimum() -> None:
    # ... but off a vertex its trust region collapses, which is not reported as a success
    res, _ = solve_surrogate("expectation", "scp", "none")
    assert not res.success
    assert res.status == "trust_region_collapsed"


def test_scp_history_and_counters() -> None:
    res, ev = solve_surrogate("cvar", "scp")
    h = res.history
    assert len(h) == res.iterations
    keys = {"s", "z", "merit", "objective", "max_violation", "trust_region", "accepted", "mu"}
    assert all(keys <= set(e) for e in h)
    assert all("rho" in e and "wall_time_s" in e for e in h[:-1])
    assert h[-1]["stop"] == "converged" == res.status
    # one evaluation (K gradient simulations) at the start and one per trial step
    trials = sum("rho" in e for e in h)
    assert res.gradient_simulations == ev.gradient_simulations == 5 * (1 + trials)
    assert res.simulations == 0
    # the start is infeasible (f_c = 110 kN above the 97 kN of the limit), the end feasible
    assert h[0]["trust_region"] == pytest.approx(0.2)
    assert h[-1]["max_violation"] <= FEASIBILITY_TOL
    assert res.to_dict()["solver"] == "scp"


def test_scp_max_iter_is_a_failure() -> None:
    prob = surrogate_problem("expectation")
    res = solve_scp(prob.make(), prob.formulation(), LOWER, UPPER, Z_START, max_iter=2)
    assert not res.success
    assert res.status == "max_iter"
    assert res.iterations == 2


def test_scp_refuses_bad_settings() -> None:
    prob = surrogate_problem("interior")
    with pytest.raises(ValueError, match="trust_region"):
        solve_scp(prob.make(), prob.formulation(), LOWER, UPPER, Z_START, trust_region=0.0)
    with pytest.raises(ValueError, match="hessian"):
        solve_scp(prob.make(), prob.formulation(), LOWER, UPPER, Z_START, hessian="exact")


class _FirstTrialFails(QuadraticSurrogate):
    """The surrogate whose second evaluation (the SCP's first trial point) returns NaN, as a
    simulation that failed."""

    def evaluate(self, z, derivatives: bool = True) -> Evaluation:
        ev = super().evaluate(z, derivatives)
        if self.gradient_simulations + self.simulations == 2 * WEIGHTS.size:
            ev.values["rop"] = np.full(WEIGHTS.size, np.nan)
        return ev


def test_scp_rejects_a_failed_trial_point() -> None:
    prob = surrogate_problem("interior")
    ev = _FirstTrialFails((0.4, 0.6, 0.3))
    res = solve_scp(ev, prob.formulation(), LOWER, UPPER, Z_START)
    assert res.success, res.status
    first, second = res.history[:2]
    assert not first["accepted"] and first["rho"] == -np.inf
    assert second["trust_region"] == pytest.approx(0.25 * first["trust_region"])
    ds, df = solution_errors("interior", res)
    assert ds <= S_TOL["scp"] and df <= F_TOL


def test_scp_without_a_subproblem_solver_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    import drillopt.optim.scp as scp

    monkeypatch.setattr(scp, "SOLVER_ORDER", ("NO_SUCH_SOLVER",))
    prob = surrogate_problem("cvar")
    res = scp.solve_scp(prob.make(), prob.formulation(), LOWER, UPPER, Z_START)
    assert not res.success
    assert res.status.startswith("subproblem_failed: ")
    assert res.best_feasible_z is None  # the start is infeasible and nothing else was evaluated


# -- the registries of limits and risk measures -----------------------------------------------
def test_registries_hold_every_limit_and_form_of_a_study() -> None:
    assert set(LIMIT_KINDS) == set(LIMITS)
    assert {form for _, form, _ in LIMIT_DEFAULTS.values()} <= set(RISK_MEASURES)
    assert set(RISK_MEASURES) == {"expectation", "cvar", "chance", "deterministic"}
    # the pump is the deterministic limit, and only the deterministic measure serves it
    assert [k.name for k in LIMIT_KINDS.values() if k.deterministic] == ["pump"]
    assert [m for m in RISK_MEASURES.values() if m.deterministic] == [DETERMINISTIC]
    for kind in LIMIT_KINDS.values():
        assert kind.description and kind.unit


def test_registries_refuse_duplicates_and_name_what_they_hold() -> None:
    with pytest.raises(ValueError, match="stick_slip"):
        register_limit(STICK_SLIP)
    with pytest.raises(ValueError, match="cvar"):
        register_risk_measure(CVAR)
    with pytest.raises(KeyError, match="stick_slip, buckling, hole_cleaning, pump"):
        limit_kind("torque")
    with pytest.raises(KeyError, match="expectation, cvar, chance, deterministic"):
        risk_measure("var")


def test_pair_follows_the_registries() -> None:
    assert pair(Limit("buckling", True, "chance", 1.0, eps=0.1)) == (BUCKLING, CHANCE)
    assert pair(Limit("hole_cleaning", True, "expectation", 0.04)) == (HOLE_CLEANING, EXPECTATION)
    # a deterministic kind takes the deterministic measure, whatever the form says
    assert pair(Limit("pump", True, "cvar", 20e6, beta=0.9)) == (PUMP, DETERMINISTIC)
    with pytest.raises(ValueError, match="varies with the scenario"):
        pair(Limit("stick_slip", True, "deterministic", 0.5))


#: every limit kind, each with a form (every pair is checked against FD in test_optim_gradients)
ALL_LIMITS = (
    Limit("stick_slip", True, "chance", 0.35, eps=0.2),
    Limit("buckling", True, "cvar", 0.5, beta=0.9),
    Limit("hole_cleaning", True, "cvar", 0.01, beta=0.8),
    Limit("pump", True, "deterministic", 2e6),
)


def test_each_limit_is_computed_once_per_evaluation(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    evaluate = LimitKind.evaluate

    def counted(self, ev):
        calls.append(self.name)
        return evaluate(self, ev)

    monkeypatch.setattr(LimitKind, "evaluate", counted)
    form = Formulation(limits=ALL_LIMITS, risk_weight=0.0, n_scenarios=5)
    ev = QuadraticSurrogate((0.4, 0.6, 0.3)).evaluate(Z_START)
    aux = form.aux_start(ev)
    form.rows(ev, aux)
    form.report(ev)
    form.rows(ev, aux)
    assert sorted(calls) == sorted(lim.name for lim in ALL_LIMITS)
    assert ev.limit("buckling") is ev.limit(BUCKLING)


def test_aux_layout_and_hard_rows() -> None:
    """The terms' aux slices tile the aux vector (t free, u_k >= 0 for each CVaR); the hard rows
    are exactly the CVaR excess rows and can always be met through the aux alone."""
    form = Formulation(limits=ALL_LIMITS, risk_weight=0.0, n_scenarios=5)
    sizes = [t.aux.stop - t.aux.start for t in form.terms]
    assert sizes == [0, 6, 6, 0] and form.n_aux == 12
    assert [t.aux.start for t in form.terms] == [0, 0, 6, 12]
    lo = form.aux_lower()
    assert np.all(lo[[0, 6]] == -np.inf) and np.all(lo[[*range(1, 6), *range(7, 12)]] == 0)
    ev = QuadraticSurrogate((0.4, 0.6, 0.3)).evaluate(Z_START)
    aux = np.zeros(form.n_aux)
    for t in form.terms[1:3]:
        g = ev.limit(t.kind).value
        aux[t.aux.start + 1 : t.aux.stop] = g + 1.0  # u_k = g_k - t + 1 with t = 0
    rows = form.rows(ev, aux)
    hard = [r.name for r in rows if r.hard]
    assert hard == [f"{n}:cvar_excess_{k}" for n in ("buckling", "hole_cleaning") for k in range(5)]
    assert all(r.value < 0 for r in rows if r.hard)
    assert [r.name for r in rows if not r.hard] == [
        "stick_slip:chance",
        "buckling:cvar",
        "hole_cleaning:cvar",
        "pump:deterministic",
    ]
    for r in rows:
        assert r.grad_z.shape == (3,) and r.grad_aux.shape == (form.n_aux,)


def test_report_measures_by_hand() -> None:
    """The exact measures of the report against hand values on the surrogate: the buckling
    CVaR_0.9 of (f_c - dW) / f_cr is (f_c + 3 kN) / f_cr (see CVAR_09_MINUS_DW), and at aux_start
    the CVaR row holds that exact CVaR; the chance measure is the weight of the scenarios above
    the level, its bound eps; the pump's is c_p U^2."""
    form = Formulation(limits=ALL_LIMITS, risk_weight=0.0, n_scenarios=5)
    q = QuadraticSurrogate((0.4, 0.6, 0.3), sev_0=0.22)
    ev = q.evaluate(Z_START)
    rep = form.report(ev)["limits"]
    expected = (Z_START[0] + CVAR_09_MINUS_DW) / CRITICAL_BIT_FORCE
    assert rep["buckling"]["measure"] == pytest.approx(expected, rel=1e-14)
    assert rep["buckling"]["form"] == "cvar" and rep["buckling"]["bound"] == 0.5
    rows = {r.name: r for r in form.rows(ev, form.aux_start(ev))}
    assert rows["buckling:cvar"].value == pytest.approx((expected - 0.5) / 0.5, rel=1e-14)
    sev = q.sev_0 + q.DELTA + q.sev_slope @ ((Z_START - LOWER) / SPAN)
    assert np.sum(sev > 0.35) == 2  # the level splits the scenarios
    assert rep["stick_slip"]["measure"] == float(WEIGHTS @ (sev > 0.35))
    assert rep["stick_slip"]["bound"] == 0.2
    assert rep["stick_slip"]["expectation"] == pytest.approx(WEIGHTS @ sev, rel=1e-15)
    assert rep["pump"]["measure"] == 1e6 * Z_START[1] ** 2
    assert rep["pump"]["form"] == "deterministic"
    # f_c = 110 kN at the start: 0.565 > 0.5; 1e6 1.75^2 Pa > 2 MPa
    assert not rep["buckling"]["satisfied"] and not rep["pump"]["satisfied"]
