"""The full nonlinear forces f_ke and f_se from the element energies (docs/model.md sections 2, 7).

The seed's results switch off two forces of its model (seed eqs. 2-6, f_ke = f_se = 0): the
non-quadratic part of the kinetic energy (gyroscopic and centripetal coupling through the spin
theta_x) and the higher-order part of the Green-Lagrange strain energy (axial-torsional-lateral
coupling). This module writes both energies as scalar densities of the field values at Gauss
points, sums them over the elements with the element shape functions
(:func:`drillopt.fe.shape.shape_rows`) projected on a basis phi, and derives the forces in CasADi
by algorithmic differentiation:

- f_se = -dU_h/dq with U_h = U - U_2, the strain energy minus its quadratic part (the quadratic
  part is [K]; docs/model.md section 3);
- f_ke = -(d/dt dT_h/dq' - dT_h/dq) (Lagrange's equations) with T_h = T - 1/2 q'^T M q'; it
  depends on the accelerations through d/dt.

Both have zero value and zero Jacobian at rest. At a rigid spin of the string about its axis
(theta_x = alpha, theta_x' = Omega), with the default kinematics, they have zero value and zero
Jacobian in the displacements and accelerations: the stiffness and mass of the linear model
(M, K, K_g) stay those of the full model about the rotating state. What the forces add there
is the skew gyroscopic matrix -d f_ke / d v (rho I_p Omega coupling theta_y' and theta_z'), which
the linear model, its modes and its buckling limit do not contain.

Kinematics (a choice, stated here and in the issue note). docs/model.md section 2 restates the
seed's displacement field (seed eq. 6), u_x = u - y theta_z + z theta_y with the *material* section
coordinates y, z, and the seed's angular velocity omega_x = theta_x' + theta_y theta_z'. Both
describe theta_y, theta_z as tilts applied *after* the spin (about the spun axes), while the
linear model (the shear strains v' - theta_z, w' + theta_y of [K], and every boundary condition,
contact and output) treats them as tilts about the fixed y, z axes. With the seed's field, a
rigid spin of a bent string changes its strain energy by k_s G A-sized terms (the energy is not
invariant under rotations about the axis) and the linearised forces about the rotating state
are not zero. The default ``"consistent"`` kinematics applies the fixed-axis tilts to the spun
section: u_x = u - Y theta_z + Z theta_y with (Y, Z) = (y cos theta_x - z sin theta_x,
y sin theta_x + z cos theta_x), and omega_x = theta_x' - theta_y theta_z' (spin last; Lalanne and
Ferraris, Rotordynamics Prediction in Engineering, 1998, ch. 2), which give the forward whirl
above the backward one. ``"seed"`` keeps eq. 6 and the seed's omega literally.

Strain energy density, integrated over the annular section in closed form (a polynomial of
degree 4 in y, z; moments A, I = int y^2, K4 = int y^4 = pi (R_o^6 - R_i^6) / 8,
int y^2 z^2 = K4 / 3). With e0 = u', kappa = theta_x', the section-frame slopes
a + i b = exp(-i theta_x) (v' + i w') and tilts phi_z, phi_y (consistent:
phi_z + i phi_y = exp(i theta_x) (theta_z + i theta_y); seed: the unrotated theta_z, theta_y):

    u_x,x = e0 - y phi_z' + z phi_y' =: e0 + y e_y + z e_z,
    eps_xx = u_x,x + 1/2 (u_x,x^2 + u_y,x^2 + u_z,x^2)
           = c0 + y c_y + z c_z + y^2 d_yy + z^2 d_zz + y z d_yz,
      c0 = e0 + e0^2 / 2 + (v'^2 + w'^2) / 2,  c_y = e_y (1 + e0) + kappa b,
      c_z = e_z (1 + e0) - kappa a,  d_yy = (e_y^2 + kappa^2) / 2,  d_zz = (e_z^2 + kappa^2) / 2,
      d_yz = e_y e_z,
    gamma_xy = 2 E_xy = a - phi_z (1 + u_x,x) - kappa z,
    gamma_xz = 2 E_xz = b + phi_y (1 + u_x,x) + kappa y,

(engineering shear strains, as in the linear strains of docs/model.md section 2). The shear modulus:
k_s G on the section-average shear (the Timoshenko correction), G on the part linear in y, z
(St Venant torsion of the tube), so that the quadratic part is exactly [K] of docs/model.md section
3 (which has G I_p for torsion; D = diag(E, k_s G, k_s G) on everything would give k_s G I_p).

The reduced equations carry deviations from the prestressed state; U_h is evaluated on the
deviation: the prestress's axial strain (below 1e-3) is neglected inside the cubic and quartic
terms, its quadratic effect being K_g (docs/model.md section 5).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from drillopt.fe.elements import shear_parameter
from drillopt.fe.mesh import DOF, build_mesh
from drillopt.fe.shape import gauss_points, shape_rows
from drillopt.io.case import KINEMATICS, Case, Section
from drillopt.io.schema import choice_problem

#: Field values needed at each Gauss point: u', theta_x, theta_x', v', w', theta_y, theta_z,
#: theta_y', theta_z'.
FIELDS = ("du", "tx", "dtx", "dv", "dw", "ty", "tz", "dty", "dtz")
#: Section constants per Gauss point.
CONSTANTS = ("E", "G", "ksG", "A", "I", "K4", "rhoIp")
#: Gauss points per element of the nonlinear energies: the cubic terms (degree <= 6 in xi) are
#: integrated exactly by 4 points; the quartic terms (degree <= 8) to the quadrature error.
NONLINEAR_GAUSS_POINTS = 4

_ROWS = {
    "du": ("d", DOF.U),
    "tx": ("n", DOF.TX),
    "dtx": ("d", DOF.TX),
    "dv": ("d", DOF.V),
    "dw": ("d", DOF.W),
    "ty": ("n", DOF.TY),
    "tz": ("n", DOF.TZ),
    "dty": ("d", DOF.TY),
    "dtz": ("d", DOF.TZ),
}


@dataclass(frozen=True)
class NonlinearData:
    """The energies' data on a basis: plain NumPy (pickles; no CasADi handle).

    Attributes
    ----------
    rows : dict of str to numpy.ndarray
        For each name of :data:`FIELDS`, shape (n_gauss, n): the field at every Gauss point
        of every element is ``rows[name] @ q``.
    weights : numpy.ndarray
        Gauss weight times element length (m), shape (n_gauss,).
    constants : dict of str to numpy.ndarray
        Per Gauss point: E, G, k_s G (Pa), A (m2), I (m4), K4 = int y^4 dA (m6), rho I_p (kg m).
    kinematics : str
        "consistent" or "seed" (module docstring).
    """

    rows: dict[str, np.ndarray]
    weights: np.ndarray
    constants: dict[str, np.ndarray]
    kinematics: str = "consistent"

    @property
    def n(self) -> int:
        return int(next(iter(self.rows.values())).shape[1])

    @property
    def n_gauss(self) -> int:
        return int(self.weights.size)


def check_kinematics(kinematics: str) -> str:
    """Validate a kinematics name (the message of every choice, naming the field)."""
    problem = choice_problem("kinematics", kinematics, KINEMATICS)
    if problem is not None:
        raise ValueError(problem)
    return kinematics


@dataclass(frozen=True)
class GaussPoint:
    """One Gauss point of one element: its section, length (m), the element's 12 global DOFs,
    local coordinate and weight on [0, 1], and the shape rows N, dN (6 x 12) there."""

    element: int
    section: Section
    length: float
    dofs: np.ndarray
    xi: float
    weight: float
    N: np.ndarray
    dN: np.ndarray


def element_gauss_points(
    case: Case, shear: bool = True, gauss: int = NONLINEAR_GAUSS_POINTS
) -> Iterator[GaussPoint]:
    """Every Gauss point of every element of ``case``'s mesh, in element order."""
    mesh = build_mesh(case)
    xi_g, w_g = gauss_points(gauss)
    for e in range(mesh.n_elements):
        sec = case.sections[mesh.element_section[e]]
        le = float(mesh.element_length[e])
        ph = shear_parameter(sec, le, shear)
        dofs = mesh.element_dofs(e)
        for xi, wq in zip(xi_g, w_g, strict=True):
            N, dN = shape_rows(xi, le, ph)
            yield GaussPoint(e, sec, le, dofs, float(xi), float(wq), N, dN)


def nonlinear_data(
    case: Case,
    phi: np.ndarray,
    *,
    shear: bool = True,
    kinematics: str = "consistent",
    gauss: int = NONLINEAR_GAUSS_POINTS,
) -> NonlinearData:
    """Gauss-point rows of the fields on the basis ``phi`` and the section constants.

    Parameters
    ----------
    case : Case
        Gives the mesh and the sections.
    phi : numpy.ndarray
        Basis, full DOF vectors (n_dofs, n): a reduced basis, or columns of the identity.
    shear : bool
        Timoshenko (True) or Euler-Bernoulli shape functions; must match the FE model.
    kinematics : {"consistent", "seed"}
        See the module docstring.
    gauss : int
        Gauss points per element.
    """
    check_kinematics(kinematics)
    if not (isinstance(gauss, int) and gauss >= 1):
        raise ValueError(f"gauss: got {gauss!r}, expected an integer >= 1")
    mesh = build_mesh(case)
    phi = np.asarray(phi, float)
    if phi.ndim != 2 or phi.shape[0] != mesh.n_dofs:
        raise ValueError(
            f"phi: got shape {phi.shape}, expected ({mesh.n_dofs}, n) for {case.name!r}"
        )
    rows = {k: [] for k in FIELDS}
    weights, consts = [], {k: [] for k in CONSTANTS}
    for pt in element_gauss_points(case, shear, gauss):
        sec, mat = pt.section, pt.section.material
        pe = phi[pt.dofs]
        for name, (kind, comp) in _ROWS.items():
            rows[name].append((pt.dN if kind == "d" else pt.N)[comp] @ pe)
        weights.append(pt.weight * pt.length)
        ro, ri = sec.outer_diameter / 2, sec.inner_diameter / 2
        g = mat.shear_modulus
        for k, val in zip(
            CONSTANTS,
            (
                mat.youngs_modulus,
                g,
                mat.shear_factor * g,
                sec.area,
                sec.inertia,
                math.pi * (ro**6 - ri**6) / 8.0,  # K4 = int y^4 dA
                mat.density * sec.polar_inertia,
            ),
            strict=True,
        ):
            consts[k].append(val)
    return NonlinearData(
        rows={k: np.array(v) for k, v in rows.items()},
        weights=np.array(weights),
        constants={k: np.array(v, float) for k, v in consts.items()},
        kinematics=kinematics,
    )


# --------------------------------------------------------------------------------------------
# Densities (per unit length): plain arithmetic, so they evaluate on floats, NumPy arrays and
# CasADi expressions alike; cos and sin are passed in.
# --------------------------------------------------------------------------------------------


def strain_density(f: dict, c: dict, kinematics: str, cos, sin):
    """Green-Lagrange strain energy per unit length, section-integrated (module docstring)."""
    e0, k = f["du"], f["dtx"]
    co, si = cos(f["tx"]), sin(f["tx"])
    dv, dw, ty, tz, dty, dtz = f["dv"], f["dw"], f["ty"], f["tz"], f["dty"], f["dtz"]
    a = dv * co + dw * si
    b = -dv * si + dw * co
    if kinematics == "consistent":
        pz = co * tz - si * ty
        py = si * tz + co * ty
        gz = dtz - k * ty  # phi_z + i phi_y = exp(i theta_x) (theta_z + i theta_y): derivative
        gy = dty + k * tz
        ey = -(co * gz - si * gy)
        ez = si * gz + co * gy
    else:
        pz, py = tz, ty
        ey, ez = -dtz, dty
    one = 1.0 + e0
    c0 = e0 + 0.5 * e0 * e0 + 0.5 * (dv * dv + dw * dw)
    cy = ey * one + k * b
    cz = ez * one - k * a
    dyy = 0.5 * (ey * ey + k * k)
    dzz = 0.5 * (ez * ez + k * k)
    dyz = ey * ez
    g1 = a - pz * one
    g2 = b + py * one
    E, A, I, K4 = c["E"], c["A"], c["I"], c["K4"]
    axial = E * (
        A * c0 * c0
        + I * (cy * cy + cz * cz)
        + 2.0 * I * c0 * (dyy + dzz)
        + K4 * (dyy * dyy + dzz * dzz)
        + (K4 / 3.0) * (2.0 * dyy * dzz + dyz * dyz)
    )
    s1, s2, s3, s4 = pz * ey, k + pz * ez, k + py * ey, py * ez
    shear = c["ksG"] * A * (g1 * g1 + g2 * g2) + c["G"] * I * (
        s1 * s1 + s2 * s2 + s3 * s3 + s4 * s4
    )
    return 0.5 * (axial + shear)


def quadratic_strain_density(f: dict, c: dict):
    """The quadratic part: the density of [K] (docs/model.md section 3; fe/symbolic.py)."""
    E, A, I = c["E"], c["A"], c["I"]
    sv = f["dv"] - f["tz"]
    sw = f["dw"] + f["ty"]
    return 0.5 * (
        E * A * f["du"] ** 2
        + E * I * (f["dty"] ** 2 + f["dtz"] ** 2)
        + c["ksG"] * A * (sv * sv + sw * sw)
        + c["G"] * 2.0 * I * f["dtx"] ** 2
    )


def kinetic_density(tx_dot, ty, tz_dot, c: dict, kinematics: str):
    """Non-quadratic kinetic energy per unit length (docs/model.md section 2, seed eqs. 2-3):
    1/2 rho I_p [(theta_x' -+ theta_y theta_z')^2 - theta_x'^2] (dots are time derivatives;
    minus for the consistent kinematics, plus for the seed's).

    The quartic term 1/2 rho I_p theta_y^2 theta_z'^2 is docs/model.md's; the exact spin-last
    rotation would also give -1/2 rho I theta_y^2 theta_z'^2 (from I cos^2(theta_y) theta_z'^2),
    i.e. (I_p - I) instead of I_p. Kept as the spec states it: with theta ~ 1e-3 rad it is 1e-6 of
    the gyroscopic term.
    """
    sgn = -1.0 if kinematics == "consistent" else 1.0
    return 0.5 * c["rhoIp"] * (2.0 * sgn * tx_dot * ty * tz_dot + ty * ty * tz_dot * tz_dot)


# --------------------------------------------------------------------------------------------
# CasADi Functions
# --------------------------------------------------------------------------------------------


class NonlinearFunctions:
    """CasADi Functions of the nonlinear forces on a basis (build with
    :func:`nonlinear_functions`).

    Attributes
    ----------
    forces : casadi.Function
        (q, v, a) -> f_se + f_ke, generalized forces on the basis. An MX Function: the fields
        at the Gauss points are sparse products with the rows, and the per-point force
        densities (AD of one point's energy density) are mapped over the points, so generated
        code stays small (a loop, not 10^5 unrolled instructions).
    mass_jacobian : casadi.Function
        (q) -> d f_ke / d a = -d^2 T_h / dv^2 (f_ke is affine in a), from ``forces``.
    parts : casadi.Function
        (q, v, a) -> (f_se, f_ke) from the whole string's energies in SX (their gradient and
        Lagrange's equations): the cross-check of ``forces``; built on first use (about 0.4 s
        for the seed case, which the time integration does not need).
    energy : casadi.Function
        (q, v) -> (T_h, U_h), the non-quadratic energies (built on first use, with ``parts``).
    """

    def __init__(self, data: NonlinearData) -> None:
        import casadi as ca

        self.data = data
        self.forces = _mapped_forces(data)
        n = data.n
        q, a = ca.MX.sym("q", n), ca.MX.sym("a", n)
        jac = ca.Function(
            "nonlinear_da", [q, a], [ca.jacobian(self.forces(q, ca.DM.zeros(n), a), a)]
        )
        self.mass_jacobian = ca.Function(
            "nonlinear_mass_jacobian", [q], [jac(q, ca.DM.zeros(n))], ["q"], ["J"]
        )

    @functools.cached_property
    def _energy_functions(self):
        import casadi as ca

        data = self.data
        n = data.n
        q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
        R = {k: ca.sparsify(ca.DM(data.rows[k])) for k in FIELDS}
        c = {k: ca.DM(data.constants[k]) for k in CONSTANTS}
        w = ca.DM(data.weights)
        fq = {k: ca.mtimes(R[k], q) for k in FIELDS}
        W = strain_density(fq, c, data.kinematics, ca.cos, ca.sin) - quadratic_strain_density(fq, c)
        U_h = ca.dot(w, W)
        f_se = -ca.gradient(U_h, q)
        t = kinetic_density(
            ca.mtimes(R["tx"], v), fq["ty"], ca.mtimes(R["tz"], v), c, data.kinematics
        )
        T_h = ca.dot(w, t)
        p = ca.gradient(T_h, v)
        dpdt = ca.jtimes(p, q, v) + ca.jtimes(p, v, a)
        f_ke = -(dpdt - ca.gradient(T_h, q))
        parts = ca.Function(
            "nonlinear_parts", [q, v, a], [f_se, f_ke], ["q", "v", "a"], ["f_se", "f_ke"]
        )
        energy = ca.Function("nonlinear_energy", [q, v], [T_h, U_h], ["q", "v"], ["T_h", "U_h"])
        return parts, energy

    @property
    def parts(self):
        return self._energy_functions[0]

    @property
    def energy(self):
        return self._energy_functions[1]


def nonlinear_functions(data: NonlinearData) -> NonlinearFunctions:
    """The CasADi Functions of the nonlinear forces of ``data`` (Lagrange's equations by AD)."""
    return NonlinearFunctions(data)


def _mapped_forces(data: NonlinearData):
    """(q, v, a) -> f_se + f_ke as an MX Function (see :class:`NonlinearFunctions`).

    The projection q -> fields is linear and time-independent, so Lagrange's equations and the
    gradient commute with it: f = -sum_fields R_f^T (w * dW/df) for the strain energy and
    f = -sum_fields R_f^T (w * (d/dt dt/df' - dt/df)) for the kinetic energy.
    """
    import casadi as ca

    n, G = data.n, data.n_gauss
    kin = data.kinematics
    # one Gauss point: strain force density, d(W - W_2)/d fields
    fs = ca.SX.sym("f", len(FIELDS))
    cs = ca.SX.sym("c", len(CONSTANTS))
    fd = dict(zip(FIELDS, ca.vertsplit(fs), strict=True))
    cd = dict(zip(CONSTANTS, ca.vertsplit(cs), strict=True))
    W = strain_density(fd, cd, kin, ca.cos, ca.sin) - quadratic_strain_density(fd, cd)
    dW = ca.Function("strain_point", [fs, cs], [ca.gradient(W, fs)])
    # one Gauss point: Lagrange's equations of the kinetic density in (theta_x, theta_y, theta_z)
    th, thd, thdd = ca.SX.sym("th", 3), ca.SX.sym("thd", 3), ca.SX.sym("thdd", 3)
    rho_ip = ca.SX.sym("rhoIp")
    t = kinetic_density(thd[0], th[1], thd[2], {"rhoIp": rho_ip}, kin)
    p = ca.gradient(t, thd)
    dpdt = ca.jtimes(p, th, thd) + ca.jtimes(p, thd, thdd)
    dT = ca.Function("kinetic_point", [th, thd, thdd, rho_ip], [dpdt - ca.gradient(t, th)])

    R = ca.sparsify(ca.DM(np.vstack([data.rows[k] for k in FIELDS])))  # field-major rows
    Rk = ca.sparsify(ca.DM(np.vstack([data.rows[k] for k in ("tx", "ty", "tz")])))
    C = ca.DM(np.vstack([data.constants[k] for k in CONSTANTS]))  # (7, G)
    w = ca.DM(data.weights).T  # (1, G)
    q, v, a = ca.MX.sym("q", n), ca.MX.sym("v", n), ca.MX.sym("a", n)
    F = ca.reshape(ca.mtimes(R, q), G, len(FIELDS)).T  # (9, G)
    g = dW.map(G)(F, C)  # (9, G)
    f_se = -ca.mtimes(R.T, ca.reshape((g * ca.repmat(w, len(FIELDS), 1)).T, -1, 1))
    thq = ca.reshape(ca.mtimes(Rk, q), G, 3).T
    thv = ca.reshape(ca.mtimes(Rk, v), G, 3).T
    tha = ca.reshape(ca.mtimes(Rk, a), G, 3).T
    gk = dT.map(G)(thq, thv, tha, ca.DM(data.constants["rhoIp"]).T)  # (3, G)
    f_ke = -ca.mtimes(Rk.T, ca.reshape((gk * ca.repmat(w, 3, 1)).T, -1, 1))
    return ca.Function("nonlinear_forces", [q, v, a], [f_se + f_ke], ["q", "v", "a"], ["f"])


__all__ = [
    "CONSTANTS",
    "FIELDS",
    "KINEMATICS",
    "NONLINEAR_GAUSS_POINTS",
    "NonlinearData",
    "GaussPoint",
    "NonlinearFunctions",
    "check_kinematics",
    "element_gauss_points",
    "kinetic_density",
    "nonlinear_data",
    "nonlinear_functions",
    "quadratic_strain_density",
    "strain_density",
]
