"""The reduced dynamics with the full nonlinear forces on (docs/model.md section 7).

- energy: rpm 0, initial twist and deflection, no damping, no contact, no bit: the total energy
  1/2 v^T M v + 1/2 q^T K q + T_h + U_h is conserved to the integrator's accuracy (its variation
  falls as dt^2), while the quadratic part alone is not;
- symmetry: without lateral excitation the lateral motion stays exactly zero;
- the compiled rollout equals the virtual machine's; the seed case's axial-torsional response
  barely moves;
- the optimiser's scenario quantities: AD through the nonlinear rollout against differences.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drillopt.dynamics.compile import find_compiler
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import N_PARAMETERS, DynamicsOptions
from drillopt.io.case import Basis
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model

#: a private code-generation cache for this module (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("private_codegen_cache")


@pytest.fixture(scope="module")
def seed():
    case = load_case("ritto2009")
    return case, build_model(case)


@pytest.fixture(scope="module")
def small(seed):
    """The seed case on a coarse mesh (13 elements: 10 pipe, 3 collar, against 42 + 14) and a
    basis of 6 modes (1 axial, 1 torsional, 2 lateral, 2 rigid): the nonlinear forces loop over
    the elements' Gauss points, so their code and their derivatives cost a quarter; for the
    properties that do not depend on the model's size (energy conservation, AD against
    differences)."""
    case = seed[0]
    case = case.replace(
        sections=tuple(dataclasses.replace(s, elements=s.elements // 4) for s in case.sections),
        basis=Basis(axial=1, torsional=1, lateral=2, rigid=2),
    )
    assert sum(s.elements for s in case.sections) == 13
    return case, build_model(case)


def _energy_run(seed, dt, nonlinear=True, t_end=8.0):
    case, model = seed
    opts = DynamicsOptions(
        dt=dt,
        t_end=t_end,
        bit_rock=False,
        contact=False,
        damping=False,
        nonlinear=nonlinear,
        initial_twist=2.0,
        initial_deflection=0.03,
    )
    # one run per system, so its setup (once per run) stays on CasADi's virtual machine: 12 ms a
    # call, where compiling the 3.3 MB of the nonlinear forces' setup takes seconds; the run's
    # engine (the states kept) is compiled, or for the short linear baseline runs on the virtual
    # machine as well (the compiled kernel gives the virtual machine's bits:
    # tests/test_dynamics_consistency.py)
    sim = simulator(case, opts, model=model, compiler=None, compile_rollout=False)
    sim.compiler = "auto" if nonlinear else None
    p = sim.parameters(rotary_speed=0.0)
    res = sim.run(p, keep_states=True)
    Q, V = res["q"], res["v"]
    from drillopt.dynamics.newmark import CONSTANTS

    consts = sim.symbolic.setup(p)
    K = np.array(consts[CONSTANTS.index("K")])
    M = sim.system.reduced.mass
    quad = 0.5 * np.einsum("ti,ij,tj->t", V, M, V) + 0.5 * np.einsum("ti,ij,tj->t", Q, K, Q)
    if not nonlinear:
        return quad, quad
    en = sim.symbolic.nonlinear.energy.map(Q.shape[0])
    T_h, U_h = (np.array(x).ravel() for x in en(Q.T, V.T))
    return quad + T_h + U_h, quad


def test_energy_conserved_with_nonlinear_forces(small):
    """On the small model (fixture ``small``): 8 s at dt = 2 ms and 1 ms."""
    e2, quad2 = _energy_run(small, 2e-3)
    e1, _ = _energy_run(small, 1e-3)
    var2 = np.abs(e2 - e2[0]).max() / e2[0]
    var1 = np.abs(e1 - e1[0]).max() / e1[0]
    quad_var = np.abs(quad2 - quad2[0]).max() / e2[0]
    # measured 1.5e-12 (2 ms), 3.7e-13 (1 ms); quadratic energy alone: 6.2e-5 (the seed's mesh
    # and basis: 5.9e-12, 1.6e-12, 4.8e-5)
    assert var2 <= 1e-10
    # second order: halving dt divides the variation by about 4
    assert 2.5 <= var2 / var1 <= 6.0
    # the nonlinear energies take part: the quadratic energy alone varies far more
    assert quad_var >= 1e3 * var2


def test_linear_energy_conserved_exactly_as_reference(small):
    """Without the nonlinear forces the same start conserves the quadratic energy to
    round-off (the trapezoidal rule on a linear system), the baseline of the test above."""
    e, _ = _energy_run(small, 2e-3, nonlinear=False, t_end=2.0)
    assert np.abs(e - e[0]).max() / e[0] <= 1e-11


@pytest.fixture(scope="module")
def seed_pair(seed):
    case, model = seed
    out = {}
    for nl in (False, True):
        opts = DynamicsOptions(t_end=2.0, nonlinear=nl)
        # the setups on the virtual machine (once per run); the nonlinear run's engine is
        # compiled (test_compiled_equals_virtual_machine's), the linear baseline's not: 0.6 s
        # on the virtual machine against 6.6 s of compiling (the same bits)
        sim = simulator(case, opts, model=model, compiler=None, compile_rollout=False)
        sim.compiler = "auto" if nl else None
        out[nl] = (sim, sim.run(keep_states=True))
    return out


def test_lateral_motion_stays_zero_without_excitation(seed_pair):
    """Every nonlinear force term on a lateral DOF carries a lateral factor (the energies are
    even in the lateral fields), so the seed case stays exactly straight."""
    _, res = seed_pair[True]
    _, lin = seed_pair[False]
    assert np.all(res["lateral_displacement"] == 0.0)
    # out of contact the smoothed contact leaves k_ip d^2 / (4 c) (7e-6 N), as without them
    np.testing.assert_array_equal(res["contact_force"], lin["contact_force"])
    assert res["converged"].all()


def test_seed_axial_torsional_response_barely_moves(seed_pair):
    """The twist's axial coupling (E I_p theta_x'^2 / 2, ~16 N) is all that acts: relative
    changes of the bit quantities below 1e-3 over 2 s."""
    _, lin = seed_pair[False]
    _, nl = seed_pair[True]
    for name in ("rop", "bit_speed", "torque_on_bit", "force_on_bit"):
        a, b = lin[name], nl[name]
        assert np.abs(b - a).max() <= 1e-3 * np.abs(a).max()
        assert np.abs(b - a).max() > 0  # the forces are on
    assert nl.attrs["options"]["nonlinear"] is True


@pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
def test_compiled_equals_virtual_machine(seed):
    """The compiled rollout with the nonlinear forces against the virtual machine's.

    Not bit for bit: the Function of f_ke + f_se alone, compiled, differs from the virtual
    machine by one ulp on some inputs (6e-21 absolute on random states of 1e-3, in the code
    before the batch kernel too); whether that shows in a run depends on the code around it
    (it did not with the earlier correction body, it does with the current one: 2.7e-20 in q,
    5e-22 of its largest entry). The run without them is bit for bit
    (tests/test_dynamics_consistency.py)."""
    case, model = seed
    opts = DynamicsOptions(t_end=0.2, nonlinear=True, initial_deflection=0.02, initial_twist=0.5)
    # the setup (once per run) on the virtual machine for both, as in _energy_run: compiling
    # its 3.4 MB of code took 2.6 s; the compared rollouts start from the same bits
    comp = simulator(case, opts, model=model, compiler=None, compile_rollout=False)
    comp.compiler = "auto"
    vm = simulator(case, opts, model=model, compiler=None, compile_rollout=False)
    # the engines that run below (the states kept)
    compiled_engine = comp.engine(keep_states=True).compiled
    assert compiled_engine.backend == "compiled", compiled_engine.reason
    assert vm.engine(keep_states=True).backend == "vm"
    a = comp.run(keep_states=True)
    b = vm.run(keep_states=True)
    for k in ("q", "v"):
        assert np.abs(a[k] - b[k]).max() <= 1e-15 * np.abs(b[k]).max(), k


def test_optimiser_quantities_differentiate_through_nonlinear_rollout(small):
    """The scenario quantities' AD Jacobian (the optimiser's gradients) with the nonlinear
    forces on, against central differences in f_c and Omega (virtual machine, short window;
    the small model of the fixture ``small``, 4 s of CPU against 16 s on the seed's mesh)."""
    from drillopt.dynamics.newmark import build_functions
    from drillopt.dynamics.system import reduced_system
    from drillopt.optim.quantities import (
        QUANTITIES,
        Window,
        jacobian_function,
        quantity_function,
        sensitivity_function,
    )

    case, model = small
    opts = DynamicsOptions(t_end=0.4, start="steady", nonlinear=True, initial_deflection=0.02)
    rs = reduced_system(case, model.reduced, opts)
    sym = build_functions(rs)
    win = Window(t_start=0.2, t_end=0.4, dt=opts.dt)
    fun = quantity_function(rs, sym, win, tau_speed=0.05, tau_force=500.0, chunk=100)
    jac = jacobian_function(fun)
    p0 = rs.parameter_rows([100e3, 1.5, 100 * np.pi / 30, 0.0])[0]  # ideal top drive: no gains
    q0, J = (np.array(x) for x in jac(p0))
    # the optimiser's forward sensitivities (CasADi's step.forward with the nonlinear forces)
    sens = sensitivity_function(rs, sym, win, 0.05, 500.0, directions=4, chunk=100)
    q1, dq = (np.array(x) for x in sens(p0, np.eye(N_PARAMETERS)[:, :4]))
    J = J[:, :4]
    assert np.array_equal(q0, q1, equal_nan=True)  # the lateral quantities, not asked: NaN
    scale = np.abs(J).max(axis=1)
    rows = scale > 0
    assert np.max(np.abs(dq - J)[rows] / scale[rows, None]) <= 1e-14
    i_rop = QUANTITIES.index("rop")
    for j, h in ((0, 10.0), (2, 1e-3)):
        dp = np.zeros(N_PARAMETERS)
        dp[j] = h
        fd = (np.array(fun(p0 + dp)) - np.array(fun(p0 - dp))).ravel()[i_rop] / (2 * h)
        assert abs(J[i_rop, j] - fd) <= 1e-5 * abs(J[i_rop, j]) + 1e-14
        assert J[i_rop, j] != 0


def test_options_errors_name_the_field():
    with pytest.raises(ValueError, match=r"nonlinear: got 'yes', expected True, False or None"):
        DynamicsOptions(nonlinear="yes")
    with pytest.raises(ValueError, match=r"kinematics: got 'exact', expected one of"):
        DynamicsOptions(kinematics="exact")
    with pytest.raises(ValueError, match=r"initial_twist: got inf, expected a finite angle"):
        DynamicsOptions(initial_twist=float("inf"))


def test_reference_integrator_refuses_nonlinear(seed):
    from drillopt.dynamics.reference import NumpyReference
    from drillopt.dynamics.system import reduced_system

    case, model = seed
    rs = reduced_system(case, model.reduced, DynamicsOptions(nonlinear=True))
    with pytest.raises(ValueError, match="options.nonlinear: got True"):
        NumpyReference(rs, rs.default_parameters(case))
