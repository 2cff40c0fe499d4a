"""Brute-force NumPy energies of the full model, the reference of :mod:`drillopt.fe.nonlinear`.

Nothing here shares the closed-form section integration of :mod:`drillopt.fe.nonlinear`: the
strain energy is computed from the displacement field itself (seed eq. 6, or the consistent
field), its gradient grad p by complex-step differentiation (exact to round-off), the
Green-Lagrange tensor E = 1/2 (H + H^T + H^T H) (seed eq. 5) at every point of a polar
quadrature of the annular section (Gauss-Legendre in r with weight r, equispaced angles), and
summed with the same Gauss points along the elements. The kinetic energy is the spec's formula
(docs/model.md section 2) evaluated on the fields. Slow (Python loops over elements); for tests.
"""

from __future__ import annotations

import numpy as np

from drillopt.fe.mesh import DOF
from drillopt.fe.nonlinear import NONLINEAR_GAUSS_POINTS, check_kinematics, element_gauss_points
from drillopt.io.case import Case

_H = 1e-30  # complex step


def displacement(g: np.ndarray, y, z, kinematics: str) -> np.ndarray:
    """Displacement p = (u_x, u_y, u_z) of the section point (y, z) for the fields
    g = (u, v, w, theta_x, theta_y, theta_z) (docs/model.md section 2; module docstring of
    :mod:`drillopt.fe.nonlinear` for the consistent field). Works on complex values."""
    u, v, w, tx, ty, tz = g
    c, s = np.cos(tx), np.sin(tx)
    Y = y * c - z * s
    Z = y * s + z * c
    if kinematics == "consistent":
        ux = u - Y * tz + Z * ty
    else:
        ux = u - y * tz + z * ty
    return np.array([ux, v + Y - y, w + Z - z])


def _grad_p(g: np.ndarray, dg: np.ndarray, y: float, z: float, kinematics: str) -> np.ndarray:
    """H_ij = d p_i / d X_j, X = (x, y, z), by complex steps (g' = dg along x)."""
    H = np.zeros((3, 3))
    H[:, 0] = np.imag(displacement(g + 1j * _H * dg, y, z, kinematics)) / _H
    H[:, 1] = np.imag(displacement(g, y + 1j * _H, z, kinematics)) / _H
    H[:, 2] = np.imag(displacement(g, y, z + 1j * _H, kinematics)) / _H
    return H


def _section_points(ro: float, ri: float, n_r: int, n_t: int):
    xr, wr = np.polynomial.legendre.leggauss(n_r)
    r = 0.5 * (ro - ri) * xr + 0.5 * (ro + ri)
    wr = 0.5 * (ro - ri) * wr * r
    th = 2 * np.pi * np.arange(n_t) / n_t
    pts = [
        (ri_ * np.cos(t), ri_ * np.sin(t), wi * 2 * np.pi / n_t)
        for ri_, wi in zip(r, wr, strict=True)
        for t in th
    ]
    return pts


def _fields(case: Case, q: np.ndarray, shear: bool, gauss: int):
    """Yield (section, le, wq, g, dg) at every Gauss point: the fields (u, v, w, theta_x,
    theta_y, theta_z) and their x-derivatives."""
    comps = (DOF.U, DOF.V, DOF.W, DOF.TX, DOF.TY, DOF.TZ)
    for pt in element_gauss_points(case, shear, gauss):
        qe = q[pt.dofs]
        g = np.array([pt.N[c] @ qe for c in comps])
        dg = np.array([pt.dN[c] @ qe for c in comps])
        yield pt.section, pt.length, pt.weight, g, dg


def strain_energy(
    case: Case,
    q: np.ndarray,
    *,
    shear: bool = True,
    kinematics: str = "consistent",
    gauss: int = NONLINEAR_GAUSS_POINTS,
    n_r: int = 4,
    n_t: int = 8,
) -> float:
    """Green-Lagrange strain energy of the full DOF vector ``q`` (J).

    Stress: E eps_xx; k_s G on the section-average shear strains and G on their part linear in
    (y, z) (the choice of :mod:`drillopt.fe.nonlinear`); engineering shear gamma = 2 E_xy.
    """
    check_kinematics(kinematics)
    total = 0.0
    for sec, le, wq, g, dg in _fields(case, np.asarray(q, float), shear, gauss):
        mat = sec.material
        E, G = mat.youngs_modulus, mat.shear_modulus
        ksG = mat.shear_factor * G

        def strains(y, z, g=g, dg=dg):
            H = _grad_p(g, dg, y, z, kinematics)
            Egl = 0.5 * (H + H.T + H.T @ H)
            return Egl[0, 0], 2 * Egl[1, 0], 2 * Egl[2, 0]

        _, g0y, g0z = strains(0.0, 0.0)
        dens = 0.0
        for y, z, wa in _section_points(sec.outer_diameter / 2, sec.inner_diameter / 2, n_r, n_t):
            exx, gxy, gxz = strains(y, z)
            dens += wa * (
                E * exx**2 + ksG * (g0y**2 + g0z**2) + G * ((gxy - g0y) ** 2 + (gxz - g0z) ** 2)
            )
        total += 0.5 * wq * le * dens
    return total


def kinetic_energy(
    case: Case,
    q: np.ndarray,
    qd: np.ndarray,
    *,
    shear: bool = True,
    kinematics: str = "consistent",
    gauss: int = NONLINEAR_GAUSS_POINTS,
) -> float:
    """T = 1/2 int rho [A |u'|^2 + I_p (theta_x' -+ theta_y theta_z')^2 + I (theta_y'^2 +
    theta_z'^2)] dx (docs/model.md section 2; dots are time derivatives; minus: consistent)."""
    check_kinematics(kinematics)
    sgn = -1.0 if kinematics == "consistent" else 1.0
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    total = 0.0
    vel = _fields(case, qd, shear, gauss)
    for (sec, le, wq, g, _), (_, _, _, gd, _) in zip(
        _fields(case, q, shear, gauss), vel, strict=True
    ):
        rho = sec.material.density
        ud, vd, wd, txd, tyd, tzd = gd
        ty = g[4]
        total += (
            0.5
            * wq
            * le
            * rho
            * (
                sec.area * (ud**2 + vd**2 + wd**2)
                + sec.polar_inertia * (txd + sgn * ty * tzd) ** 2
                + sec.inertia * (tyd**2 + tzd**2)
            )
        )
    return total


__all__ = ["displacement", "kinetic_energy", "strain_energy"]
