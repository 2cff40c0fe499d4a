"""The top drive (docs/model.md section 11): its data on the basis, the soft and stiff tunings,
and the controlled top drive's part of the Newmark step.

An ideal top drive imposes the top's rotation (the seed); a controlled one is the top drive's
rotary inertia J on the top node's rotation theta_top = b^T q (b: the top's torsion row of the
basis) driven by a PI speed controller whose motor torque saturates smoothly at the rated
torque: J theta_top'' = T_m - (torque of the string), T_m = sat(k_p (Omega - theta_top') +
k_i (Omega t - theta_top) + lambda0). The controller's integral state
e = Omega t - theta_top + lambda0 / k_i is the top's angle: with the average-acceleration rule
the trapezoid integral of e' = Omega - b^T v equals Omega t - b^T (q - q0) exactly, so the
integral state is carried by the Newmark state itself (q0 has b^T q0 = 0 for every start).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

#: share of the rated torque up to which the smooth saturation of the motor torque is the
#: identity
SATURATION_KNEE = 0.9

if TYPE_CHECKING:
    from drillopt.io.case import Case
    from drillopt.reduced.modes import ReducedModel


@dataclass(frozen=True)
class TopDriveData:
    """A controlled top drive on the basis (docs/model.md section 11), plain data.

    Attributes
    ----------
    inertia : float
        J (kg m^2).
    k_p, k_i : float
        The default gains (N m s/rad, N m/rad): the tuning's, or the case's custom ones.
    rated_torque : float
        T_r (N m): the motor torque T_r sat(T / T_r) never exceeds it.
    tuning : str
        "soft", "stiff" or "custom".
    impedance : float
        zeta = I_p sqrt(G rho) of the top section (N m s/rad).
    tuning_frequency : float
        w_s (rad/s): the first torsional frequency of the reduced model with the top held.
    """

    inertia: float
    k_p: float
    k_i: float
    rated_torque: float
    tuning: str
    impedance: float
    tuning_frequency: float


def held_top_frequency(reduced: ReducedModel, rows: dict, case: Case) -> float:
    """w_s (rad/s): the lowest torsional frequency of the reduced model with b^T q = 0 (the
    top's rotation held), at the case's operating point (docs/model.md section 11)."""
    idx = [i for i, d in enumerate(reduced.directions) if d == "torsional"]
    if not idx:
        raise ValueError("top_drive: a controlled top drive needs torsional modes in the basis")
    K = reduced.stiffness(case.operating_point.bit_force, case.fluid.inlet_velocity)
    M, K = reduced.mass[np.ix_(idx, idx)], K[np.ix_(idx, idx)]
    b = rows["top_torsion"][idx]
    # an orthonormal basis N of b^T q = 0, then the eigenvalues of (N^T K N, N^T M N)
    _, _, vt = np.linalg.svd(b[None, :])
    N = vt[1:].T
    import scipy.linalg as sla

    w2 = sla.eigh(N.T @ K @ N, N.T @ M @ N, eigvals_only=True)
    w2 = w2[w2 > 0]
    if w2.size == 0:
        raise ValueError("top_drive: the basis has no torsional mode with the top held")
    return float(np.sqrt(w2.min()))


def top_drive_data(
    case: Case, reduced: ReducedModel, rows: dict, choice: str | None
) -> TopDriveData | None:
    """The controlled top drive of a case (None for an ideal one), with the option ``choice``
    (:data:`TOP_DRIVE_CHOICES`) overriding the case's ``[top_drive]``.

    Soft speed (Kyllingstad and Nessjoen 2009; docs/model.md section 11): k_p = zeta, the
    torsional characteristic impedance I_p sqrt(G rho) of the top section, and k_i = w_s^2 J, so
    that the top's impedance Z(i w) = i w J + k_p + k_i / (i w) equals zeta at w = w_s (no
    reflection there). Stiff: both times :data:`drillopt.io.case.STIFF_FACTOR`.
    """
    from drillopt.io.case import STIFF_FACTOR

    td = case.top_drive
    if choice == "ideal" or (choice is None and not td.controlled):
        return None
    tuning = td.tuning if choice is None else choice
    top = case.sections[0]
    zeta = top.polar_inertia * np.sqrt(top.material.shear_modulus * top.material.density)
    w_s = held_top_frequency(reduced, rows, case)
    if tuning == "custom":
        k_p, k_i = float(td.k_p), float(td.k_i)
    else:
        k_p, k_i = zeta, w_s**2 * td.inertia
        if tuning == "stiff":
            k_p, k_i = STIFF_FACTOR * k_p, STIFF_FACTOR * k_i
    return TopDriveData(
        inertia=float(td.inertia),
        k_p=float(k_p),
        k_i=float(k_i),
        rated_torque=float(case.rig.rated_torque),
        tuning=tuning,
        impedance=float(zeta),
        tuning_frequency=w_s,
    )


def saturate(x, rated: float):
    """The smooth saturation of the motor torque (docs/model.md section 11): the identity up to
    x_0 = SATURATION_KNEE T_r, then x_0 + d tanh((|x| - x_0) / d) with d = T_r - x_0 (sign of
    x): C2, increasing, at most T_r in magnitude. SX or MX."""
    x0 = SATURATION_KNEE * rated
    d = rated - x0
    ax = ca.fabs(x)
    return ca.if_else(ax <= x0, x, ca.sign(x) * (x0 + d * ca.tanh((ax - x0) / d)))


def controller_terms(top_row: np.ndarray, qt, vt, t1, p, preset):
    """A controlled top drive's part of a step (docs/model.md section 11), MX, columns side by
    side (p rows of :data:`PARAMETERS`, preset 1 x B).

    The PI torque T = k_p (Omega - b^T v) + k_i (Omega t - b^T q) + lambda0 is linear in the
    state: its -k_p b b^T v and -k_i b b^T q are in C and K, and this returns the rest of the
    right-hand side, b (k_p Omega + k_i Omega t1), with T~ = T at the predictors (q~, v~): the
    iterate's torque is T~ - kappa b^T a, kappa = k_p gamma h + k_i beta h^2.
    """
    b = ca.sparsify(ca.DM(np.asarray(top_row, float)))
    omega, k_p, k_i = p[2, :], p[4, :], p[5, :]
    g = ca.mtimes(b, k_p * omega + k_i * omega * t1)
    tlin = k_p * (omega - ca.mtimes(b.T, vt)) + k_i * (omega * t1 - ca.mtimes(b.T, qt)) + preset
    return g, tlin


def controller_torque(top_row: np.ndarray, weights: tuple[float, float], rated: float, tlin, a, p):
    """The motor torque sat(T~ - kappa b^T a) at the accelerations a (controller_terms), with
    kappa = k_p gamma h + k_i beta h^2, ``weights`` = (gamma h, beta h^2) of the Newmark rule,
    and the rated torque."""
    b = ca.sparsify(ca.DM(np.asarray(top_row, float)))
    kappa = p[4, :] * weights[0] + p[5, :] * weights[1]
    return saturate(tlin - kappa * ca.mtimes(b.T, a), rated)


__all__ = [
    "SATURATION_KNEE",
    "TopDriveData",
    "controller_terms",
    "controller_torque",
    "held_top_frequency",
    "saturate",
    "top_drive_data",
]
