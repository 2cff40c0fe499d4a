"""Drilling-fluid quantities along the string (docs/model.md section 4; seed eqs. 10-14).

Fluid flows down inside the string and up the annulus. With the inlet velocity U_in inside the
top section, continuity gives Q = U_in A_i,top and, in each section, U_i = Q / A_i and
U_o = Q / A_ch with A_ch = pi/4 (D_ch^2 - D_o^2).

Pressures (docs/model.md section 4):

- inside: p_i(x) = rho_f g x + p_cte (hydrostatic; the model has no friction inside);
- annulus: p_o(0) = 0 and dp_o/dx = rho_f g + F_fo / A_o in each section, continuous at the
  joints ("no loss at the pipe/collar joint"), with F_fo = 1/2 C_f rho_f D_o^2 U_o^2 / D_h,
  D_h = 4 A_ch / S_tot, S_tot = pi (D_ch + D_o);
- at the bit, Bernoulli from the bore to the annulus with the head loss
  h = (U_i - U_o)^2 / (2 g) fixes p_cte:
  p_i(L) + rho_f U_i^2 / 2 = p_o(L) + rho_f U_o^2 / 2 + rho_f g h.

So p_cte is the gauge pressure the pump delivers at the top of the string. Every velocity is
proportional to U_in, so F_fo, the drag and the Coriolis terms are polynomial in U_in: the
assembly uses that to split the fluid matrices into pieces (docs/model.md section 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drillopt.fe.mesh import Mesh
from drillopt.io.case import Case


@dataclass(frozen=True)
class FluidState:
    """Fluid velocities, coefficients and pressures for one inlet velocity.

    Per-section arrays have one entry per case section; per-node arrays one per mesh node.

    Attributes
    ----------
    inlet_velocity : float
        U_in (m/s).
    flow_rate : float
        Q (m3/s).
    u_inside, u_annulus : numpy.ndarray
        U_i and U_o per section (m/s).
    inner_mass : numpy.ndarray
        M_f = rho_f A_i, fluid mass per metre inside (kg/m), per section.
    chi : numpy.ndarray
        ((D_ch/D_o)^2 + 1) / ((D_ch/D_o)^2 - 1), per section.
    annulus_friction : numpy.ndarray
        F_fo (N/m), per section.
    drag : numpy.ndarray
        1/2 C_f rho_f D_o U_o^2 (N/m), the upward drag of the annular flow on the string,
        per section (the last term of f_f).
    p_inside, p_annulus : numpy.ndarray
        p_i and p_o at the nodes (Pa).
    pump_pressure : float
        p_cte = p_i(0) (Pa).
    """

    inlet_velocity: float
    flow_rate: float
    u_inside: np.ndarray
    u_annulus: np.ndarray
    inner_mass: np.ndarray
    chi: np.ndarray
    annulus_friction: np.ndarray
    drag: np.ndarray
    p_inside: np.ndarray
    p_annulus: np.ndarray
    pump_pressure: float


def annulus_area(case: Case) -> np.ndarray:
    """A_ch = pi/4 (D_ch^2 - D_o^2) per section (m2)."""
    dch = case.borehole.diameter
    return np.array([math.pi / 4 * (dch**2 - s.outer_diameter**2) for s in case.sections])


def fluid_state(case: Case, mesh: Mesh, inlet_velocity: float | None = None) -> FluidState:
    """Evaluate the fluid relations of docs/model.md section 4 at ``inlet_velocity`` (m/s).

    Parameters
    ----------
    case : Case
        The drill-string case (fluid density, C_f, geometry).
    mesh : Mesh
        The mesh whose nodes receive the pressures.
    inlet_velocity : float, optional
        U_in; default the case's ``fluid.inlet_velocity``.

    Returns
    -------
    FluidState
    """
    fl = case.fluid
    g = case.gravity
    rho_f = fl.density
    u_in = fl.inlet_velocity if inlet_velocity is None else float(inlet_velocity)
    secs = case.sections
    a_i = np.array([s.inner_area for s in secs])
    a_o = np.array([s.outer_area for s in secs])
    d_o = np.array([s.outer_diameter for s in secs])
    a_ch = annulus_area(case)
    d_ch = case.borehole.diameter
    q = u_in * a_i[0]
    u_i = q / a_i
    u_o = q / a_ch
    ratio2 = (d_ch / d_o) ** 2
    chi = (ratio2 + 1.0) / (ratio2 - 1.0)
    d_h = 4.0 * a_ch / (math.pi * (d_ch + d_o))
    f_fo = 0.5 * fl.drag_coefficient * rho_f * d_o**2 * u_o**2 / d_h
    drag = 0.5 * fl.drag_coefficient * rho_f * d_o * u_o**2

    # annulus pressure: piecewise linear, continuous, p_o(0) = 0
    x = mesh.x
    el_sec = mesh.element_section
    slope_el = rho_f * g + f_fo[el_sec] / a_o[el_sec]
    p_o = np.concatenate([[0.0], np.cumsum(slope_el * mesh.element_length)])
    # Bernoulli with head loss at the bit (last section)
    ui_b, uo_b = u_i[-1], u_o[-1]
    p_i_bit = p_o[-1] + 0.5 * rho_f * (uo_b**2 - ui_b**2) + 0.5 * rho_f * (ui_b - uo_b) ** 2
    p_cte = p_i_bit - rho_f * g * x[-1]
    p_i = rho_f * g * x + p_cte
    return FluidState(
        inlet_velocity=u_in,
        flow_rate=q,
        u_inside=u_i,
        u_annulus=u_o,
        inner_mass=rho_f * a_i,
        chi=chi,
        annulus_friction=f_fo,
        drag=drag,
        p_inside=p_i,
        p_annulus=p_o,
        pump_pressure=float(p_cte),
    )
