"""Shape functions of the two-node 3D Timoshenko element (docs/model.md section 3).

Axial u and torsion theta_x use linear shape functions. Bending uses the shear-locking-free
interdependent interpolation (cubic displacement, quadratic rotation) of Friedman and Kosmatka
(1993) with the shear parameter Phi = 12 E I / (k_s G A l^2); Phi = 0 gives Euler-Bernoulli.

In the x-y plane the pair is (v, theta_z) with theta_z = v' for Euler-Bernoulli; in the x-z plane
the pair is (w, -theta_y) (theta_y = -w'), docs/model.md section 2.

The functions here return numbers for a numeric local coordinate; both the NumPy element
matrices (:mod:`drillopt.fe.elements`) and the CasADi energies (:mod:`drillopt.fe.symbolic`)
are built from them, so that the two agree by construction of the energies, not of the matrices.
"""

from __future__ import annotations

import numpy as np

from drillopt.fe.mesh import DOF, NDOF_NODE

#: Gauss-Legendre order used for every element integral. Four points integrate polynomials of
#: degree 7 exactly: the consistent mass (degree 6) and K_g with a linear axial force (degree 5).
GAUSS_POINTS = 4

FIELDS = ("u", "v", "w", "tx", "ty", "tz")


def gauss_points(n: int = GAUSS_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [0, 1]."""
    xi, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (xi + 1.0), 0.5 * w


def _hermite_timoshenko(xi: float, le: float, phi: float):
    """Bending shape functions of Friedman and Kosmatka (1993), x-y plane.

    Returns (N, dN, R, dR): displacement and rotation interpolants and their x-derivatives,
    each over the nodal values (v1, theta1, v2, theta2).
    """
    c = 1.0 / (1.0 + phi)
    N = c * np.array(
        [
            2 * xi**3 - 3 * xi**2 - phi * xi + 1 + phi,
            le * (xi**3 - (2 + phi / 2) * xi**2 + (1 + phi / 2) * xi),
            -(2 * xi**3 - 3 * xi**2 - phi * xi),
            le * (xi**3 - (1 - phi / 2) * xi**2 - (phi / 2) * xi),
        ]
    )
    dN = (c / le) * np.array(
        [
            6 * xi**2 - 6 * xi - phi,
            le * (3 * xi**2 - 2 * (2 + phi / 2) * xi + (1 + phi / 2)),
            -(6 * xi**2 - 6 * xi - phi),
            le * (3 * xi**2 - 2 * (1 - phi / 2) * xi - phi / 2),
        ]
    )
    R = c * np.array(
        [
            6.0 / le * (xi**2 - xi),
            3 * xi**2 - (4 + phi) * xi + 1 + phi,
            -6.0 / le * (xi**2 - xi),
            3 * xi**2 - (2 - phi) * xi,
        ]
    )
    dR = (c / le) * np.array(
        [
            6.0 / le * (2 * xi - 1),
            6 * xi - (4 + phi),
            -6.0 / le * (2 * xi - 1),
            6 * xi - (2 - phi),
        ]
    )
    return N, dN, R, dR


def shape_rows(xi: float, le: float, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows mapping the element's 12 DOFs to the 6 fields and their x-derivatives at ``xi``.

    Parameters
    ----------
    xi : float
        Local coordinate in [0, 1].
    le : float
        Element length (m).
    phi : float
        Shear parameter 12 E I / (k_s G A le^2).

    Returns
    -------
    N, dN : numpy.ndarray
        Shape (6, 12): ``N[f] @ q_e`` is field ``f`` (order of :data:`FIELDS`) at ``xi``, and
        ``dN[f] @ q_e`` its derivative d/dx.
    """
    N = np.zeros((6, 2 * NDOF_NODE))
    dN = np.zeros((6, 2 * NDOF_NODE))
    a = NDOF_NODE  # offset of node 2
    lin = np.array([1.0 - xi, xi])
    dlin = np.array([-1.0, 1.0]) / le
    for comp in (DOF.U, DOF.TX):
        N[comp, [comp, a + comp]] = lin
        dN[comp, [comp, a + comp]] = dlin
    Hn, dHn, Hr, dHr = _hermite_timoshenko(xi, le, phi)
    # x-y plane: (v1, tz1, v2, tz2)
    cols = [DOF.V, DOF.TZ, a + DOF.V, a + DOF.TZ]
    N[DOF.V, cols] = Hn
    dN[DOF.V, cols] = dHn
    N[DOF.TZ, cols] = Hr
    dN[DOF.TZ, cols] = dHr
    # x-z plane: (w1, psi1, w2, psi2) with psi = -theta_y
    cols = [DOF.W, DOF.TY, a + DOF.W, a + DOF.TY]
    sgn = np.array([1.0, -1.0, 1.0, -1.0])
    N[DOF.W, cols] = Hn * sgn
    dN[DOF.W, cols] = dHn * sgn
    N[DOF.TY, cols] = -Hr * sgn
    dN[DOF.TY, cols] = -dHr * sgn
    return N, dN
