"""The quadratic energies of the string as CasADi expressions (docs/model.md sections 2-4).

This is the symbolic twin of :mod:`drillopt.fe.elements`: the same shape functions and Gauss
points, but the energy densities are written as scalar formulas of the field values and their
derivatives, and the matrices are obtained by algorithmic differentiation (Hessians). The test
suite checks that they equal the assembled NumPy/SciPy matrices (the design card's
symbolic/numeric consistency). Later issues add the non-quadratic (finite-strain, kinetic)
terms to the same energies.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.fe.assembly import FEModel
from drillopt.fe.elements import shear_parameter
from drillopt.fe.fluid import FluidState
from drillopt.fe.mesh import DOF
from drillopt.fe.shape import gauss_points, shape_rows


@dataclass(frozen=True)
class SymbolicEnergies:
    """Energies of the whole string as SX expressions of the DOFs ``q`` and velocities ``qd``.

    Attributes
    ----------
    q, qd : casadi.SX
        Displacements and velocities, shape (n_dofs, 1).
    kinetic : casadi.SX
        1/2 qd^T M qd (structure).
    strain : casadi.SX
        1/2 q^T K q (elastic).
    geometric : casadi.SX
        1/2 int N_eff (v'^2 + w'^2 + I_p/A thx'^2) dx.
    fluid_kinetic : casadi.SX
        1/2 int (M_f + chi rho_f A_o) (vd^2 + wd^2) dx.
    fluid_strain : casadi.SX
        1/2 int -(M_f U_i^2 + chi rho_f A_o U_o^2) (v'^2 + w'^2) dx.
    fluid_dissipation : casadi.SX
        Bilinear form q^T C_f qd: int c_drag (v vd + w wd) + c_cor (v vd' + w wd') dx.
    stabilizer : casadi.SX
        1/2 k_stab (v^2 + w^2) at each stabilizer.
    """

    q: ca.SX
    qd: ca.SX
    kinetic: ca.SX
    strain: ca.SX
    geometric: ca.SX
    fluid_kinetic: ca.SX
    fluid_strain: ca.SX
    fluid_dissipation: ca.SX
    stabilizer: ca.SX


def symbolic_energies(
    fe: FEModel, axial_force_nodes: np.ndarray, fluid: FluidState
) -> SymbolicEnergies:
    """Build the quadratic energies of ``fe`` for a given N_eff (at nodes) and fluid state."""
    case, mesh = fe.case, fe.mesh
    n = mesh.n_dofs
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    xi_g, w_g = gauss_points()
    rho_f = case.fluid.density
    T = U = Ug = Tf = Uf = Df = ca.SX(0)
    for e in range(mesh.n_elements):
        sec = case.sections[mesh.element_section[e]]
        s = int(mesh.element_section[e])
        mat = sec.material
        le = float(mesh.element_length[e])
        phi = shear_parameter(sec, le, fe.shear)
        dofs = mesh.element_dofs(e)
        qe, qde = q[dofs], qd[dofs]
        A, I, Ip = sec.area, sec.inertia, sec.polar_inertia
        E, G, ks, rho = mat.youngs_modulus, mat.shear_modulus, mat.shear_factor, mat.density
        a_o = sec.outer_area
        m_add = fluid.inner_mass[s] + fluid.chi[s] * rho_f * a_o
        c_flow = -(
            fluid.inner_mass[s] * fluid.u_inside[s] ** 2
            + fluid.chi[s] * rho_f * a_o * fluid.u_annulus[s] ** 2
        )
        c_drag = (
            0.5 * case.fluid.drag_coefficient * rho_f * sec.outer_diameter * fluid.u_annulus[s]
            + case.fluid.viscous_damping
        )
        c_cor = 2.0 * (
            fluid.inner_mass[s] * fluid.u_inside[s]
            - fluid.chi[s] * rho_f * a_o * fluid.u_annulus[s]
        )
        na, nb = float(axial_force_nodes[e]), float(axial_force_nodes[e + 1])
        for xi, wq in zip(xi_g, w_g, strict=True):
            N, dN = shape_rows(xi, le, phi)
            f = {c: ca.dot(ca.DM(N[c]), qe) for c in DOF}
            fx = {c: ca.dot(ca.DM(dN[c]), qe) for c in DOF}
            fd = {c: ca.dot(ca.DM(N[c]), qde) for c in DOF}
            fdx = {c: ca.dot(ca.DM(dN[c]), qde) for c in DOF}
            dw = wq * le
            # seed eqs. 2-3, quadratic part
            T += (
                0.5
                * dw
                * rho
                * (
                    A * (fd[DOF.U] ** 2 + fd[DOF.V] ** 2 + fd[DOF.W] ** 2)
                    + Ip * fd[DOF.TX] ** 2
                    + I * (fd[DOF.TY] ** 2 + fd[DOF.TZ] ** 2)
                )
            )
            # seed eqs. 4-6, quadratic part; shear strains gamma_xy = v' - thz, gamma_xz = w' + thy
            U += (
                0.5
                * dw
                * (
                    E * A * fx[DOF.U] ** 2
                    + G * Ip * fx[DOF.TX] ** 2
                    + E * I * (fx[DOF.TY] ** 2 + fx[DOF.TZ] ** 2)
                    + ks * G * A * ((fx[DOF.V] - f[DOF.TZ]) ** 2 + (fx[DOF.W] + f[DOF.TY]) ** 2)
                )
            )
            n_eff = (1.0 - xi) * na + xi * nb
            Ug += 0.5 * dw * n_eff * (fx[DOF.V] ** 2 + fx[DOF.W] ** 2 + (Ip / A) * fx[DOF.TX] ** 2)
            Tf += 0.5 * dw * m_add * (fd[DOF.V] ** 2 + fd[DOF.W] ** 2)
            Uf += 0.5 * dw * c_flow * (fx[DOF.V] ** 2 + fx[DOF.W] ** 2)
            Df += dw * (
                c_drag * (f[DOF.V] * fd[DOF.V] + f[DOF.W] * fd[DOF.W])
                + c_cor * (f[DOF.V] * fdx[DOF.V] + f[DOF.W] * fdx[DOF.W])
            )
    Us = ca.SX(0)
    for st in case.stabilizers:
        node = mesh.node_at(st.position)
        Us += 0.5 * st.stiffness * (q[mesh.dof(node, DOF.V)] ** 2 + q[mesh.dof(node, DOF.W)] ** 2)
    return SymbolicEnergies(q, qd, T, U, Ug, Tf, Uf, Df, Us)


def symbolic_matrices(energies: SymbolicEnergies) -> dict[str, np.ndarray]:
    """Matrices of the energies by algorithmic differentiation (dense NumPy arrays).

    Returns the Hessians ``M`` (of ``kinetic`` in qd), ``K``, ``K_g``, ``K_f``, ``K_stab``
    (in q), ``M_f`` (in qd), and ``C_f`` = d^2 D / (dq dqd).
    """
    q, qd = energies.q, energies.qd
    exprs = {
        "M": ca.hessian(energies.kinetic, qd)[0],
        "K": ca.hessian(energies.strain, q)[0],
        "K_g": ca.hessian(energies.geometric, q)[0],
        "M_f": ca.hessian(energies.fluid_kinetic, qd)[0],
        "K_f": ca.hessian(energies.fluid_strain, q)[0],
        "K_stab": ca.hessian(energies.stabilizer, q)[0],
        "C_f": ca.jacobian(ca.gradient(energies.fluid_dissipation, q), qd),
    }
    fun = ca.Function("matrices", [q, qd], list(exprs.values()))
    zeros = np.zeros(q.shape[0])
    return {k: np.array(v) for k, v in zip(exprs, fun(zeros, zeros), strict=True)}
