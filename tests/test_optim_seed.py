"""A reduced seed study (2 Gauss nodes, 1 s runs): Ipopt and SCP agree, no grid point beats them.

The full shipped study (studies/robust_vs_nominal.toml) is run by studies/robust_vs_nominal.py
and benchmarks/bench_optimize.py; here the same problem is shortened so that CI can solve it on
CasADi's virtual machine: runs of 1 s from the steady start, window [0.5, 1] s. Measured: both
solvers at 97.44 kN, 1.19 m/s, 200 rpm (buckling and hole cleaning active; E[ROP] within 1.3e-7
relative, f_c within 1.2e-7), the nominal optimum at 100 kN, 200 rpm (as with 3 s runs).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from drillopt.optim.formulation import Formulation
from drillopt.optim.problem import ScenarioEvaluator
from drillopt.optim.run import grid_verification, optimize
from drillopt.optim.studyfile import load_study

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study():
    data = tomllib.loads((ROOT / "studies" / "robust_vs_nominal.toml").read_text())
    data["simulation"].update({"t_end": "1 s", "window_start": "0.5 s"})
    data["scenarios"]["n"] = 2
    data["verification"].update({"grid": [3, 2, 3], "slice": [3, 3]})
    return load_study(data)


@pytest.fixture(scope="module")
def evaluator(study):
    return ScenarioEvaluator.from_study(study, nominal=False, compiler=None)


@pytest.fixture(scope="module")
def solutions(study, evaluator):
    out = {}
    for solver in ("ipopt", "scp"):
        evaluator.cache.clear()
        out[solver], _ = optimize(study, solver=solver, evaluator=evaluator)
    return out


def test_both_solvers_succeed_and_agree(solutions):
    ip, scp = solutions["ipopt"], solutions["scp"]
    assert ip.success, ip.status
    assert scp.success, scp.status
    a = ip.report["expected_rop_m_per_s"]
    b = scp.report["expected_rop_m_per_s"]
    # both stop on tolerances of 1e-6 (Ipopt) and 1e-4 (SCP, step and relative improvement in
    # the scaled variables); the objective is first order in the active constraints' violation
    assert abs(a - b) <= 1e-4 * abs(a), (a, b)
    # the active decisions agree: bit force and rotary speed (the flow only enters through the
    # hole-cleaning limit and f_c,cr, both active or nearly flat)
    assert abs(ip.z[0] - scp.z[0]) <= 1e-3 * ip.z[0]
    assert abs(ip.z[2] - scp.z[2]) <= 1e-3 * ip.z[2]
    for res in (ip, scp):
        assert all(v["satisfied"] for v in res.report["limits"].values()), res.report["limits"]
        assert res.gradient_simulations > 0
    json.dumps(ip.to_dict())  # plain data


def test_no_grid_point_beats_the_optimum(study, evaluator, solutions):
    ip = solutions["ipopt"]
    v = grid_verification(study, evaluator, ip.z)
    assert v["optimum_feasible"]
    assert not v["any_grid_point_beats_optimum"], v["grid_points_beating_optimum"]
    assert v["grid_best_feasible_rop_m_per_s"] <= v["optimum_expected_rop_m_per_s"]
    assert np.array(v["slice_expected_rop_m_per_s"]).shape == (3, 3)


def test_robust_is_more_cautious_than_nominal(study, evaluator, solutions):
    """The nominal optimum sits on the bit-force bound; the robust one keeps the CVaR of the
    dynamic WOB below f_c,cr, so its bit force is lower, and its E[ROP] (on the robust
    scenarios) is not higher."""
    nom, _ = optimize(
        study,
        nominal=True,
        solver="ipopt",
        evaluator=ScenarioEvaluator.from_study(study, nominal=True, compiler=None),
    )
    rob = solutions["ipopt"]
    assert nom.success, nom.status
    assert rob.z[0] < nom.z[0]
    form = Formulation.from_study(study, evaluator.rule(float(nom.z[0])).weights.size)
    on_robust = form.report(evaluator.evaluate(nom.z, derivatives=False))
    # the nominal setpoint breaks the robust buckling limit, or it would be the robust optimum
    assert not on_robust["limits"]["buckling"]["satisfied"]
