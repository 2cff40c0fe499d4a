"""The lateral quantities of a scenario: the largest contact force and von Mises stress over the
window, exact and smooth (docs/optimization.md "Lateral limits").

Per step of the window (and at the initial state when the window starts there), from the modal
displacements q of the step:

- the normal contact force at every node, f_n,i = k_ip (r_i - c_i)_+ with the model's smoothed
  onset (docs/model.md section 6; :func:`drillopt.dynamics.kernel.lateral_function`, the same
  Function the simulation kernel reduces to ``max_contact_force_n``);
- the von Mises stress at every stress point (docs/lateral.md section 6,
  :mod:`drillopt.lateral.stress`): the strains e = R q (R the strain rows on the basis,
  :func:`drillopt.lateral.stress.reduced_rows`), N = N_0(f_c, U_in) + E A u',
  sigma_a = k_t N / A, sigma_b = k_t M r_o / I with M = E I sqrt(theta_y'^2 + theta_z'^2),
  tau = k_t G I_p theta_x' r_o / I_p, sigma_vm = sqrt((|sigma_a| + sigma_b)^2 + 3 tau^2), as
  :func:`drillopt.lateral.stress.run_stresses` does. N_0 is the prestress's true axial force
  (:func:`drillopt.reduced.prestress.true_axial_force`); every fluid term of it is
  proportional to U_in^2 (docs/model.md section 4) and its bit-force term is -f_c
  (docs/model.md section 5), so N_0 = N_00 - f_c + N_02 U_in^2 exactly, with N_00 and N_02
  taken from two evaluations of it.

Each step gives its maximum over the nodes (points) and its log-sum-exp over them at the
temperature tau, m + tau log sum_i exp((y_i - m) / tau), m = max_i y_i; the window's exact
quantity is the maximum of the per-step maxima, its smooth one the log-sum-exp of the per-step
log-sum-exps, which is the log-sum-exp of all nodes and steps together (an upper bound of the
exact maximum, above it by at most tau log(N_steps N_nodes)). The smooth von Mises stress
replaces |sigma_a| by sqrt(sigma_a^2 + s_0^2) and the bending resultant by
sqrt(sigma_y^2 + sigma_z^2 + s_0^2), s_0 = ``STRESS_FLOOR`` (1 Pa): differentiable everywhere,
and still an upper bound (by at most 2 s_0 more).

Nothing of this is built unless a lateral limit asks for it (:class:`LateralSettings`): the
quantities of a study without lateral limits cost nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.dynamics.kernel import lateral_function
from drillopt.dynamics.system import N_PARAMETERS, ReducedSystem

#: default temperatures of the smooth maxima of the contact force (N) and of the von Mises stress
#: (Pa): their bias, at most tau log(N_steps N_points) ~ 13 tau for a window of 7500 steps and
#: 57 nodes or 112 stress points, is about 1 % of the collar-eccentricity case's 167 kN and
#: 161 MPa (docs/optimization.md "Lateral limits")
TAU_CONTACT = 100.0
TAU_STRESS = 1e5
#: s_0 of the smooth von Mises stress (Pa; module docstring)
STRESS_FLOOR = 1.0
#: the lateral quantities, in the order they follow :data:`drillopt.optim.quantities.QUANTITIES`'
#: others
LATERAL_QUANTITIES = (
    "contact_force_max",
    "contact_force_max_smooth",
    "von_mises_max",
    "von_mises_max_smooth",
)
#: the differentiable ones
LATERAL_SMOOTH = ("contact_force_max_smooth", "von_mises_max_smooth")


@dataclass(frozen=True, eq=False)
class StressData:
    """What the von Mises stress of a scenario needs of the model (plain NumPy data, SI).

    Attributes
    ----------
    rows : numpy.ndarray
        (4 P, n) strain rows on the basis, point by point in the order of
        :data:`drillopt.lateral.stress.STRAINS`.
    n00, n02 : numpy.ndarray
        (P,) N_0 = n00 - f_c + n02 U_in^2 (N; module docstring).
    area, inertia, polar_inertia, outer_radius, young, shear : numpy.ndarray
        (P,) the sections' constants at the points.
    x : numpy.ndarray
        (P,) the points' positions (m).
    scf : float
        The stress-concentration factor k_t >= 1.
    """

    rows: np.ndarray
    n00: np.ndarray
    n02: np.ndarray
    area: np.ndarray
    inertia: np.ndarray
    polar_inertia: np.ndarray
    outer_radius: np.ndarray
    young: np.ndarray
    shear: np.ndarray
    x: np.ndarray
    scf: float = 1.0

    @property
    def size(self) -> int:
        return int(self.x.size)


def stress_data(model, scf: float = 1.0) -> StressData:
    """The :class:`StressData` of a built model (:class:`drillopt.reduced.model.Model`).

    Parameters
    ----------
    model : drillopt.reduced.model.Model
        The model the scenarios run on (its FE model and basis phi).
    scf : float
        Stress-concentration factor k_t >= 1.
    """
    from drillopt.fe.fluid import fluid_state
    from drillopt.lateral.stress import reduced_rows, stress_points
    from drillopt.reduced.prestress import true_axial_force

    if not (isinstance(scf, (int, float)) and math.isfinite(scf) and scf >= 1.0):
        raise ValueError(f"scf: got {scf!r}, expected a stress-concentration factor >= 1")
    fe = model.fe
    pts = stress_points(fe.mesh, shear=model.reduced.shear)
    rows = reduced_rows(pts, model.reduced.phi)  # (P, 4, n)
    n00 = true_axial_force(fe, 0.0, fluid_state(fe.case, fe.mesh, 0.0)).ravel()
    n01 = true_axial_force(fe, 0.0, fluid_state(fe.case, fe.mesh, 1.0)).ravel()
    return StressData(
        rows=rows.reshape(-1, rows.shape[2]),
        n00=n00,
        n02=n01 - n00,
        area=pts.area,
        inertia=pts.inertia,
        polar_inertia=pts.polar_inertia,
        outer_radius=pts.outer_radius,
        young=pts.young,
        shear=pts.shear,
        x=pts.x,
        scf=float(scf),
    )


@dataclass(frozen=True, eq=False)
class LateralSettings:
    """Which lateral quantities a scenario computes, and their temperatures.

    Attributes
    ----------
    contact : bool
        The contact-force maximum (exact and smooth).
    stress : StressData or None
        The von Mises maximum (exact and smooth) with these data; None: not computed.
    tau_contact, tau_stress : float
        Temperatures of the smooth maxima (N, Pa).
    """

    contact: bool = False
    stress: StressData | None = None
    tau_contact: float = TAU_CONTACT
    tau_stress: float = TAU_STRESS

    def __post_init__(self) -> None:
        for nm in ("tau_contact", "tau_stress"):
            tau = getattr(self, nm)
            if not (isinstance(tau, (int, float)) and math.isfinite(tau) and tau > 0):
                raise ValueError(f"{nm}: got {tau!r}, expected a temperature > 0")

    @property
    def active(self) -> bool:
        """Any lateral quantity computed."""
        return self.contact or self.stress is not None

    @property
    def names(self) -> tuple[str, ...]:
        """The lateral quantities computed (of :data:`LATERAL_QUANTITIES`)."""
        out: tuple[str, ...] = ()
        if self.contact:
            out += LATERAL_QUANTITIES[:2]
        if self.stress is not None:
            out += LATERAL_QUANTITIES[2:]
        return out


def _lse_column(y, tau: float):
    """m + tau log(sum exp((y - m) / tau)), m = max(y), of a column (module docstring)."""
    m = ca.mmax(y)
    return m + tau * ca.log(ca.sum1(ca.exp((y - m) / tau)))


def von_mises(sd: StressData, q, p, smooth: bool = False):
    """The von Mises stresses (P x 1) at modal displacements q and parameters p (module
    docstring; CasADi SX or MX expressions); ``smooth``: the differentiable upper bound."""
    e = ca.mtimes(ca.sparsify(ca.DM(sd.rows)), q)
    ea, tw, ky, kz = (e[k::4] for k in range(4))
    dm = ca.DM
    n_axial = dm(sd.n00) - p[0] + dm(sd.n02) * (p[1] * p[1]) + dm(sd.young * sd.area) * ea
    m_y, m_z = dm(sd.young * sd.inertia) * ky, dm(sd.young * sd.inertia) * kz
    k = sd.scf
    sa = k * n_axial / dm(sd.area)
    tau = k * (dm(sd.shear * sd.polar_inertia) * tw) * dm(sd.outer_radius) / dm(sd.polar_inertia)
    c = dm(sd.outer_radius) / dm(sd.inertia)
    if smooth:
        s0 = STRESS_FLOOR
        by, bz = k * m_y * c, k * m_z * c
        sa_abs = ca.sqrt(sa * sa + s0 * s0)
        sb = ca.sqrt(by * by + bz * bz + s0 * s0)
    else:
        sa_abs = ca.fabs(sa)
        sb = k * ca.sqrt(m_y * m_y + m_z * m_z) * c
    return ca.sqrt((sa_abs + sb) ** 2 + 3.0 * tau * tau)


def step_function(rs: ReducedSystem, lat: LateralSettings) -> ca.Function:
    """(q (n), p (6)) -> (exact (k x 1), smooth (k x 1)): one step's maxima over the nodes
    (points) and their log-sum-exps, k the number of lateral maxima computed (contact force,
    von Mises stress, in that order; module docstring)."""
    if not lat.active:
        raise ValueError("lat: got settings with no lateral quantity, expected at least one")
    q, p = ca.SX.sym("q", rs.n), ca.SX.sym("p", N_PARAMETERS)
    exact, smooth = [], []
    if lat.contact:
        f_n = lateral_function(rs)(q)[1]
        exact.append(ca.mmax(f_n))
        smooth.append(_lse_column(f_n, lat.tau_contact))
    if lat.stress is not None:
        exact.append(ca.mmax(von_mises(lat.stress, q, p)))
        smooth.append(_lse_column(von_mises(lat.stress, q, p, smooth=True), lat.tau_stress))
    return ca.Function(
        "lateral_step", [q, p], [ca.vertcat(*exact), ca.vertcat(*smooth)], ["q", "p"], ["e", "s"]
    )


def with_lateral(step: ca.Function, lateral: ca.Function, n: int, directions: int) -> ca.Function:
    """A sensitivity step (x, X_dot, t1, p, P_dot, ...) -> (x_1, X_dot_1, ...) with the lateral
    step's outputs at x_1 appended: (..., exact (k x 1), smooth (k x 1), its tangents (k x D))."""
    ins = [ca.MX.sym(f"i{k}", step.sparsity_in(k)) for k in range(step.n_in())]
    outs = step(*ins)
    x1, xd1, p, pd = outs[0], outs[1], ins[3], ins[4]
    e, s = lateral(x1[:n], p)
    tan = lateral.forward(int(directions))(x1[:n], p, e, s, xd1[:n, :], pd)
    return ca.Function(f"{step.name()}_lateral", ins, [*outs, e, s, ca.densify(tan[1])])


def reduction(lat: LateralSettings, ns: int) -> ca.Function:
    """(exact (k x ns), smooth (k x ns)) -> (4 x 1) the window's :data:`LATERAL_QUANTITIES`
    (the largest per-step maximum, the log-sum-exp of the per-step log-sum-exps; NaN for those
    not computed)."""
    k = len(lat.names) // 2
    ex, sm = ca.MX.sym("exact", k, ns), ca.MX.sym("smooth", k, ns)
    out = [ca.MX(np.nan)] * 4
    taus = ([lat.tau_contact] if lat.contact else []) + (
        [lat.tau_stress] if lat.stress is not None else []
    )
    slots = ([0] if lat.contact else []) + ([2] if lat.stress is not None else [])
    for r, (slot, tau) in enumerate(zip(slots, taus, strict=True)):
        out[slot] = ca.mmax(ex[r, :])
        out[slot + 1] = _lse_column(sm[r, :].T, tau)
    return ca.Function("lateral_window", [ex, sm], [ca.vertcat(*out)])


__all__ = [
    "LATERAL_QUANTITIES",
    "LATERAL_SMOOTH",
    "STRESS_FLOOR",
    "TAU_CONTACT",
    "TAU_STRESS",
    "LateralSettings",
    "StressData",
    "reduction",
    "step_function",
    "stress_data",
    "von_mises",
    "with_lateral",
]
