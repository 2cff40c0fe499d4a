"""Prestressed configuration, weight, hook load and the buckling limit (docs/model.md section 5).

Axial force convention: positive in tension. x points down from the top (x = 0) to the bit.

Effective tension (docs/model.md section 5): N_eff = N_true + A_o p_o - A_i p_i. Axial equilibrium
of the steel with gravity rho A g, the fluid force f_f and the pressure forces on the shoulders and
ends gives, per section,

    dN_eff/dx = -[(rho - rho_f) A g - 1/2 C_f rho_f D_o U_o^2 - F_fo],  N_eff(L) = -f_c,

so N_eff is continuous (the pressure loads at a joint jump N_true and A_o p_o - A_i p_i by the
same amount) and linear on every element. The true force at the bit is
N_true(L) = -f_c - p_o(L) A_o + p_i(L) A_i, and the hook load is N_true(0).

The critical bit force f_c,cr is the f_c at which the lowest eigenvalue of K + K_stab + K_f
+ K_g(N_eff(f_c)) on the free lateral DOFs reaches zero. N_eff is affine in f_c, so this is the
generalised eigenproblem (K + K_stab + K_f + K_g(N_eff at f_c = 0)) phi = f_c K_g(1) phi.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from drillopt.fe.assembly import FEModel
from drillopt.fe.fluid import FluidState
from drillopt.fe.mesh import DOF, LATERAL_COMPONENTS

#: Above this many free lateral DOFs the buckling eigenproblem is solved with ARPACK.
DENSE_LIMIT = 3000


def _section_arrays(fe: FEModel, attr: str) -> np.ndarray:
    return np.array([getattr(s, attr) for s in fe.case.sections])


def effective_axial_force(fe: FEModel, bit_force: float, fluid: FluidState) -> np.ndarray:
    """N_eff at the nodes (N), docs/model.md section 5.

    Parameters
    ----------
    fe : FEModel
        The FE model.
    bit_force : float
        f_c, the static reaction of the rock on the bit (N, >= 0 pushes up).
    fluid : FluidState
        Fluid state (its flow sets the friction terms).
    """
    case = fe.case
    g, rho_f = case.gravity, case.fluid.density
    rho = np.array([s.material.density for s in case.sections])
    area = _section_arrays(fe, "area")
    q_eff = (rho - rho_f) * area * g - fluid.drag - fluid.annulus_friction  # N/m, per section
    q_el = q_eff[fe.mesh.element_section] * fe.mesh.element_length
    # N_eff(x) = -f_c + int_x^L q_eff ds
    tail = np.concatenate([np.cumsum(q_el[::-1])[::-1], [0.0]])
    return -float(bit_force) + tail


def true_axial_force(fe: FEModel, bit_force: float, fluid: FluidState) -> np.ndarray:
    """N_true at both ends of every element (N), shape (n_elements, 2).

    N_true = N_eff - A_o p_o + A_i p_i with the element's own areas: it jumps at section joints.
    """
    n_eff = effective_axial_force(fe, bit_force, fluid)
    es = fe.mesh.element_section
    a_o = _section_arrays(fe, "outer_area")[es]
    a_i = _section_arrays(fe, "inner_area")[es]
    out = np.empty((fe.mesh.n_elements, 2))
    for k, sl in enumerate((slice(None, -1), slice(1, None))):
        out[:, k] = n_eff[sl] - a_o * fluid.p_annulus[sl] + a_i * fluid.p_inside[sl]
    return out


def hook_load(fe: FEModel, bit_force: float, fluid: FluidState) -> float:
    """Hook load N_true(0) (N) for the bit force ``bit_force`` (docs/model.md section 5)."""
    return float(true_axial_force(fe, bit_force, fluid)[0, 0])


def weight(fe: FEModel, fluid: FluidState) -> float:
    """The model's weight: the hook load with the bit off bottom (f_c = 0), in N.

    Not the case input ``hook_load.maximum`` (the seed's w_2 of the Beta support).
    """
    return hook_load(fe, 0.0, fluid)


def steel_weight(fe: FEModel) -> float:
    """Weight of the steel in air, sum of rho A g L over the sections (N)."""
    return float(
        sum(s.material.density * s.area * s.length for s in fe.case.sections) * fe.case.gravity
    )


def axial_static_load(fe: FEModel, bit_force: float, fluid: FluidState) -> np.ndarray:
    """Axial load vector of the static problem (N): f_g + f_f + pressure end loads + bit.

    Point loads (positive down): at a joint from section s to s+1,
    p_o (A_o,s+1 - A_o,s) + p_i (A_i,s - A_i,s+1); at the bit, -f_c - p_o A_o + p_i A_i.
    """
    mesh = fe.mesh
    f = fe.gravity_load() + fe.fluid_load(fluid)
    a_o = _section_arrays(fe, "outer_area")
    a_i = _section_arrays(fe, "inner_area")
    es = mesh.element_section
    for e in np.flatnonzero(np.diff(es)):
        s0, s1 = es[e], es[e + 1]
        j = e + 1
        f[mesh.dof(j, DOF.U)] += fluid.p_annulus[j] * (a_o[s1] - a_o[s0]) + fluid.p_inside[j] * (
            a_i[s0] - a_i[s1]
        )
    f[mesh.dof(-1, DOF.U)] += (
        -float(bit_force) - fluid.p_annulus[-1] * a_o[-1] + fluid.p_inside[-1] * a_i[-1]
    )
    return f


def static_solution(fe: FEModel, bit_force: float, fluid: FluidState) -> tuple[np.ndarray, float]:
    """u_S: axial static displacement with the top held (docs/model.md section 5).

    Returns
    -------
    u_static : numpy.ndarray
        Full DOF vector (only axial entries are non-zero), m.
    top_reaction : float
        The force the top support carries (N): equals the hook load.
    """
    mesh = fe.mesh
    u_dofs = mesh.dofs(DOF.U)
    K = fe.K[u_dofs][:, u_dofs].tocsc()
    f = axial_static_load(fe, bit_force, fluid)[u_dofs]
    u = np.zeros(u_dofs.size)
    u[1:] = spla.spsolve(K[1:, 1:], f[1:])
    reaction = float(np.asarray(K[0, :] @ u).ravel()[0] - f[0])
    full = np.zeros(fe.n_dofs)
    full[u_dofs] = u
    return full, -reaction


def lateral_free_dofs(fe: FEModel) -> np.ndarray:
    """Free DOFs of the lateral components v, w, theta_y, theta_z."""
    lat = np.sort(np.concatenate([fe.mesh.dofs(c) for c in LATERAL_COMPONENTS]))
    return np.setdiff1d(lat, fe.constrained)


def critical_bit_force(fe: FEModel, fluid: FluidState) -> float:
    """f_c,cr: the bit force at which the lateral stiffness loses definiteness (N).

    Parameters
    ----------
    fe : FEModel
        The FE model (stabilizers and lateral boundary conditions included).
    fluid : FluidState
        The flow (K_f and the friction part of N_eff depend on it).

    Returns
    -------
    float
        The smallest positive f_c with det(K + K_stab + K_f + K_g(f_c)) = 0.
    """
    dofs = lateral_free_dofs(fe)
    n0 = effective_axial_force(fe, 0.0, fluid)
    A = fe.K + fe.K_stab + fe.fluid_stiffness(fluid) + fe.geometric_stiffness(n0)
    B = fe.unit_geometric_stiffness()
    A = A[dofs][:, dofs]
    B = B[dofs][:, dofs]
    # A phi = f_c B phi; B >= 0, A > 0 if the string is stable off bottom. The largest mu of
    # B phi = mu A phi gives f_c,cr = 1 / mu. Independent blocks (the x-y and x-z planes of the
    # linear model) are solved one by one.
    n_comp, labels = csgraph.connected_components(abs(A) + abs(B), directed=False)
    mu_max = -np.inf
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        mu_max = max(mu_max, _largest_pencil_eigenvalue(A[idx][:, idx], B[idx][:, idx]))
    if mu_max <= 0:
        return float("inf")
    return 1.0 / mu_max


def _largest_pencil_eigenvalue(A: sp.csr_matrix, B: sp.csr_matrix) -> float:
    """Largest mu of B phi = mu A phi, A symmetric positive definite."""
    n = A.shape[0]
    if n <= DENSE_LIMIT:
        Ad = A.toarray()
        try:
            sla.cholesky(Ad)
        except np.linalg.LinAlgError as err:
            raise ValueError(
                "critical_bit_force: the string buckles laterally with the bit off bottom "
                "(K + K_f + K_g(f_c = 0) is not positive definite)"
            ) from err
        return float(sla.eigh(B.toarray(), Ad, eigvals_only=True, subset_by_index=[n - 1] * 2)[0])
    return float(
        spla.eigsh(
            sp.csc_matrix(B), k=1, M=sp.csc_matrix(A), which="LA", return_eigenvectors=False
        )[0]
    )


@dataclass(frozen=True)
class Prestress:
    """The prestressed state of a setpoint (plain data).

    Attributes
    ----------
    bit_force : float
        f_c (N).
    inlet_velocity : float
        U_in (m/s).
    u_static : numpy.ndarray
        u_S, full DOF vector (m).
    n_eff : numpy.ndarray
        Effective axial force at the nodes (N).
    n_true : numpy.ndarray
        True axial force at both ends of each element (N), shape (n_elements, 2).
    hook_load : float
        N_true(0) (N).
    weight : float
        Hook load with the bit off bottom (N).
    pump_pressure : float
        p_cte (Pa).
    """

    bit_force: float
    inlet_velocity: float
    u_static: np.ndarray
    n_eff: np.ndarray
    n_true: np.ndarray
    hook_load: float
    weight: float
    pump_pressure: float


def prestress(
    fe: FEModel, bit_force: float | None = None, inlet_velocity: float | None = None
) -> Prestress:
    """Solve the prestressed state (docs/model.md section 5) at a setpoint (defaults: the
    case's)."""
    f_c = fe.case.operating_point.bit_force if bit_force is None else float(bit_force)
    fluid = fe.fluid(inlet_velocity)
    u_s, _ = static_solution(fe, f_c, fluid)
    return Prestress(
        bit_force=f_c,
        inlet_velocity=fluid.inlet_velocity,
        u_static=u_s,
        n_eff=effective_axial_force(fe, f_c, fluid),
        n_true=true_axial_force(fe, f_c, fluid),
        hook_load=hook_load(fe, f_c, fluid),
        weight=weight(fe, fluid),
        pump_pressure=fluid.pump_pressure,
    )
