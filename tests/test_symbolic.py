"""Symbolic/numeric consistency: CasADi Hessians of the energies vs the assembled matrices.

docs/model.md section 3: element matrices come from Gauss quadrature of the energies with the same
shape functions as the CasADi energies; the Hessians must equal the sparse NumPy/SciPy matrices.
"""

import dataclasses

import numpy as np
import pytest

from drillopt.fe import assemble
from drillopt.fe.symbolic import symbolic_energies, symbolic_matrices
from drillopt.io.casefile import load_case
from drillopt.reduced.prestress import effective_axial_force

#: round-off level of sums of O(100) terms of the element integrals
TOL = 1e-12


@pytest.fixture(scope="module")
def seed_small():
    # the seed string on a coarser mesh (14 + 7 elements, stabilizer still on a node)
    case = load_case("ritto2009")
    secs = tuple(
        dataclasses.replace(s, elements=n) for s, n in zip(case.sections, (14, 7), strict=True)
    )
    return case.replace(sections=secs)


@pytest.mark.parametrize("shear", [True, False], ids=["timoshenko", "euler-bernoulli"])
@pytest.mark.parametrize("inlet_velocity", [0.0, 1.5, 3.0])
def test_hessians_equal_assembled_matrices(seed_small, shear, inlet_velocity):
    fe = assemble(seed_small, shear=shear)
    fluid = fe.fluid(inlet_velocity)
    n_eff = effective_axial_force(fe, 100e3, fluid)
    sym = symbolic_matrices(symbolic_energies(fe, n_eff, fluid))
    ref = {
        "M": fe.M,
        "K": fe.K,
        "K_g": fe.geometric_stiffness(n_eff),
        "M_f": fe.M_f,
        "K_f": fe.fluid_stiffness(fluid),
        "K_stab": fe.K_stab,
        "C_f": fe.fluid_damping(fluid),
    }
    for name, mat in ref.items():
        dense = mat.toarray()
        scale = max(np.abs(dense).max(), np.abs(sym[name]).max())
        if scale == 0.0:  # K_f and C_f vanish without flow (k = 0 in the seed)
            assert inlet_velocity == 0.0 and name in ("K_f", "C_f")
            continue
        err = np.abs(sym[name] - dense).max() / scale
        assert err < TOL, f"{name}: relative difference {err:.3e}"


def test_symbolic_sees_a_wrong_matrix(seed_small):
    """The comparison can fail: a 3 % change of Poisson's ratio (so of G I_p) shows in K."""
    fe = assemble(seed_small)
    mat = dataclasses.replace(seed_small.sections[0].material, poisson_ratio=0.30)
    other = seed_small.replace(
        sections=(dataclasses.replace(seed_small.sections[0], material=mat),)
        + seed_small.sections[1:]
    )
    fe2 = assemble(other)
    fluid = fe.fluid()
    n_eff = effective_axial_force(fe, 100e3, fluid)
    sym = symbolic_matrices(symbolic_energies(fe2, n_eff, fluid))
    err = np.abs(sym["K"] - fe.K.toarray()).max() / np.abs(sym["K"]).max()
    assert err > 1e3 * TOL  # measured about 4e-7: far outside the consistency tolerance
