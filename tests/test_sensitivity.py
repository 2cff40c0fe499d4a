"""Forward sensitivities of the optimiser's quantities (drillopt.optim.quantities
.sensitivity_function, drillopt.optim.sensitivity.tangent_step) against the reverse-mode
Jacobian through the whole rollout and against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import N_PARAMETERS, DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.optim.quantities import (
    QUANTITIES,
    SMOOTH,
    Window,
    jacobian_function,
    quantity_function,
    sensitivity_function,
)
from drillopt.reduced.model import build_model

TAU_W, TAU_F = 0.05, 500.0
#: seeds along (f_c, U_in, Omega, dW), the first four parameters
SEEDS4 = np.eye(N_PARAMETERS)[:, :4]
CASES = {
    # a steady start at the seed point, the window over the second half of 1 s
    "steady": DynamicsOptions(t_end=1.0, start="steady"),
    # impacts from the first steps and the collar's unbalance: the contact branch and the
    # unbalance's dependence on Omega
    "contact": DynamicsOptions(t_end=0.5, eccentricity=5e-3, initial_deflection=0.03),
}
WINDOWS = {"steady": (0.5, 1.0), "contact": (0.25, 0.5)}
#: agreement of forward and reverse mode, relative to each row's largest entry: both are the
#: exact derivative of the computed rollout, summed in another order (measured 2.2e-16 steady,
#: 1.3e-18 with contact)
AGREE = {"steady": 1e-14, "contact": 1e-14}


@pytest.fixture(scope="module")
def systems():
    case = load_case("ritto2009")
    model = build_model(case)
    out = {}
    for name, opts in CASES.items():
        sim = simulator(case, opts, model=model, compile_rollout=False)
        win = Window(*WINDOWS[name], opts.dt)
        fun = quantity_function(sim.system, sim.symbolic, win, TAU_W, TAU_F, chunk=100)
        out[name] = (sim, win, fun)
    return out


@pytest.fixture(scope="module")
def steady_tangents(systems):
    """The 4-direction sensitivity Function of the steady case and its values and tangents at
    the seed point with dW = 1 kN, built and run once for the tests that use them."""
    sim, win, _ = systems["steady"]
    sen = sensitivity_function(sim.system, sim.symbolic, win, TAU_W, TAU_F, directions=4, chunk=100)
    p = sim.parameters(hook_load_deviation=1e3)
    q, dq = (np.array(x) for x in sen(p, SEEDS4))
    return p, q, dq


@pytest.mark.parametrize("name", list(CASES))
def test_forward_sensitivities_equal_reverse_jacobian(systems, steady_tangents, name):
    sim, win, fun = systems[name]
    if name == "steady":
        p, q_fwd, dq = steady_tangents
    else:
        sen = sensitivity_function(
            sim.system, sim.symbolic, win, TAU_W, TAU_F, directions=4, chunk=100
        )
        p = sim.parameters(hook_load_deviation=0.0)
        q_fwd, dq = (np.array(x) for x in sen(p, SEEDS4))
    q_rev, J = (np.array(x) for x in jacobian_function(fun)(p))
    J = J[:, :4]  # the gains of the ideal top drive: unused
    # the same values, bit for bit (the lateral quantities, not asked for, NaN in both)
    assert np.array_equal(q_rev, q_fwd, equal_nan=True)
    assert q_fwd[QUANTITIES.index("converged")] == 1.0
    scale = np.abs(J).max(axis=1)
    rows = scale > 0
    assert rows[[QUANTITIES.index(s) for s in SMOOTH]].all()
    assert np.max(np.abs(dq - J)[rows] / scale[rows, None]) <= AGREE[name]
    assert np.array_equal(dq[~rows], J[~rows])  # the flat ones (converged, stick time): 0


def test_directions_combine_linearly(systems, steady_tangents):
    """Seeds that are combinations of the unit vectors give the same combinations of the
    columns (the chain rule through dW(f_c) the evaluator puts in the seeds): a 3-direction
    Function against the 4-direction one's unit columns (steady_tangents), at dW = 1 kN."""
    sim, win, _ = systems["steady"]
    sen = sensitivity_function(sim.system, sim.symbolic, win, TAU_W, TAU_F, directions=3, chunk=100)
    p, _, full = steady_tangents
    seeds = np.zeros((N_PARAMETERS, 3))
    seeds[:4] = [[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [-0.7, 0, 0]]
    _, dq = sen(p, seeds)
    dq = np.array(dq)
    expected = full[:, :3].copy()
    expected[:, 0] += -0.7 * full[:, 3]
    np.testing.assert_allclose(dq, expected, rtol=1e-12, atol=1e-14 * np.abs(full).max())


def test_forward_sensitivities_match_finite_differences(systems, steady_tangents):
    """Central differences of the quantity Function along each parameter (steps 1e-4 relative
    for f_c and U_in, 1e-5 for Omega, 10 N for dW), for the smooth quantities."""
    _, _, fun = systems["steady"]
    p, _, dq = steady_tangents
    steps = np.array([1e-4 * p[0], 1e-4 * p[1], 1e-5 * p[2], 10.0])
    for j, hj in enumerate(steps):
        e = np.zeros(N_PARAMETERS)
        e[j] = hj
        fd = (np.array(fun(p + e)) - np.array(fun(p - e))).ravel() / (2 * hj)
        for s in SMOOTH:
            i = QUANTITIES.index(s)
            scale = np.abs(dq[i]).max()
            assert abs(fd[i] - dq[i, j]) <= 1e-4 * scale, (s, j, fd[i], dq[i, j])
