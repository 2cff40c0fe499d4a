"""Nonlinear forces of the seed's model (docs/model.md section 6; seed eq. 15).

Every function here uses only arithmetic and ``** 0.5``, so the same code evaluates on floats,
NumPy arrays (elementwise) and CasADi SX/MX expressions (elementwise). The symbolic step
(:mod:`drillopt.dynamics.newmark`) and the NumPy reference (:mod:`drillopt.dynamics.reference`)
both call these functions.

Regularisations (smooth, stated once here):

- the bit-rock law uses the seed's Z(w) = w / sqrt(w^2 + e^2) (e: ``BitRock.regularisation``);
- sign(w) of the rubbing torque is Z(w) with the speed ``SIGN_SPEED`` (0.01 rad/s), the same
  algebraic form as the bit-rock law;
- the contact onset max(r - c, 0) is the C1 ramp of compact support: 0 for g = r - c <= -d,
  (g + d)^2 / (4 d) for |g| < d, g for g >= d, with d = ``CONTACT_SMOOTHING`` (1e-7 m, far
  below the clearance of 35 mm). Out of contact (r <= c - d) every contact force is exactly
  zero, so that the step may skip the contact law where no node can reach the wall
  (:func:`drillopt.dynamics.newmark.contact_free_bound`) and get the same bits; the radius is
  r = sqrt(v^2 + w^2 + r_0^2), r_0 = 1e-12 m, so that v / r stays defined at the axis.
"""

from __future__ import annotations

import numpy as np

#: speed (rad/s) of the regularised sign() of the rubbing torque
SIGN_SPEED = 0.01
#: width (m) of the smoothed contact onset
CONTACT_SMOOTHING = 1e-7
#: radius (m) that keeps v / r defined on the axis
AXIS_RADIUS = 1e-12
#: speed (rad/s) that keeps the bit-rock law's 1 / Z^2 finite at exactly zero bit speed
BIT_STOP_SPEED = 1e-8


def regularised_sign(w, e):
    """Z(w) = w / sqrt(w^2 + e^2), the seed's regularisation (|Z| < 1, Z ~ sign(w) for |w| >> e)."""
    return w / (w * w + e * e) ** 0.5


def _where(cond, a, b):
    """Elementwise choice that works on NumPy values and CasADi expressions."""
    if type(cond).__module__.startswith("casadi"):
        import casadi as ca

        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def smooth_ramp(g, d):
    """The C1 ramp of compact support, a smoothed max(g, 0) (module docstring).

    0 for g <= -d, (g + d)^2 / (4 d) for -d < g < d, g for g >= d: value and slope are
    continuous at g = -d (0, 0) and at g = d (d, 1), and the ramp is exactly zero for g <= -d.
    """
    inner = (g + d) * (g + d) / (4 * d)
    return _where(g >= d, g, _where(g > -d, inner, 0.0 * (g * g)))  # +0, NaN stays NaN


def bit_rock(rop, bit_speed, a1, a2, a3, a4, a5, e):
    """Force and torque of the rock on the bit, seed eq. 15 (docs/model.md section 6).

    Parameters
    ----------
    rop : float or array or casadi expression
        Bit axial speed u_bit' (m/s), positive downwards (drilling).
    bit_speed : same type
        Bit rotational speed w_bit (rad/s).
    a1, a2, a3, a4, a5, e : float
        Bit-rock constants (m/s, m/(N s), m/rad, N rad, N m) and the regularisation (rad/s).

    Returns
    -------
    f_bit, t_bit
        Axial force on the bit (N, positive down; WOB = -f_bit) and torque on the bit (N m):
        f_bit = -rop / (a2 Z^2) + a3 w / (a2 Z) - a1 / a2 and
        t_bit = -rop a4 Z^2 / w - a5 Z, with Z^2 / w = w / (w^2 + e^2) and
        w / Z = sqrt(w^2 + e^2), both regular at w = 0.
    """
    s = bit_speed * bit_speed + e * e
    z = bit_speed / s**0.5
    # 1 / Z^2 = (w^2 + e^2) / w^2 is infinite at w = 0 (a bit that does not turn does not
    # drill); BIT_STOP_SPEED keeps it finite there (relative change < 1e-8 for |w| > 1e-4 rad/s)
    w2 = bit_speed * bit_speed + BIT_STOP_SPEED * BIT_STOP_SPEED
    f_bit = -rop * s / (a2 * w2) + a3 * s**0.5 / a2 - a1 / a2
    t_bit = -rop * a4 * bit_speed / s - a5 * z
    return f_bit, t_bit


def steady_rop(weight_on_bit, bit_speed, a1, a2, a3, e):
    """The inverted law (docs/model.md section 6): ROP = Z^2 (a2 WOB - a1) + Z a3 w (m/s)."""
    z = regularised_sign(bit_speed, e)
    return z * z * (a2 * weight_on_bit - a1) + z * a3 * bit_speed


def contact(v, w, spin, clearance, stiffness, friction, outer_radius):
    """Borehole impact and rubbing at a node (docs/model.md section 6; seed's impact model).

    Parameters
    ----------
    v, w : lateral displacements (m).
    spin : rotational speed theta_x' of the node (rad/s).
    clearance : c = R_ch - R_o (m).
    stiffness, friction : k_ip (N/m), mu_ip (-).
    outer_radius : R_o (m).

    Returns
    -------
    f_y, f_z, t_x, f_n
        Contact forces (N), rubbing torque (N m), normal force magnitude (N):
        F = -k_ip (r - c)_+ (v, w) / r, T_x = -mu_ip F_n R_o sign(theta_x').
    """
    r = (v * v + w * w + AXIS_RADIUS * AXIS_RADIUS) ** 0.5
    pen = smooth_ramp(r - clearance, CONTACT_SMOOTHING)
    f_n = stiffness * pen
    f_y = -f_n * v / r
    f_z = -f_n * w / r
    t_x = -friction * f_n * outer_radius * regularised_sign(spin, SIGN_SPEED)
    return f_y, f_z, t_x, f_n
