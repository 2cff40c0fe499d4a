"""The reduced nonlinear system in plain NumPy data (docs/model.md sections 6-7).

:class:`ReducedSystem` gathers everything the time integration needs from a case and its
:class:`~drillopt.reduced.modes.ReducedModel`: the matrix pieces, the rows of the basis at the bit,
the top and every node, the bit-rock and contact constants, and the options that shape the
equations. It holds no CasADi object, so it pickles and is shared by the symbolic step
(:mod:`drillopt.dynamics.newmark`) and the NumPy reference (:mod:`drillopt.dynamics.reference`).

Equations (seed eqs. 19-23, docs/model.md section 7), in deviations from the prestressed state, with
f_ke = f_se = 0 unless ``options.nonlinear`` (then phi^T (f_ke + f_se) is added to the
right-hand side, :mod:`drillopt.fe.nonlinear`):

    M_r q'' + C_r(z) q' + K_r(z) q = phi_bit,u (f_bit + f_c) + phi_bit,x t_bit
        - phi_top,u (W_0 - w_0) + sum_nodes (phi_v F_y + phi_w F_z + phi_x T_x) + b lambda,
    b^T q = Omega t   (b = phi_top,x: the imposed top rotation; lambda is the top-drive torque),

with z = (f_c, U_in, Omega) the setpoints and W_0 - w_0 the hook-load deviation; with a
controlled top drive the constraint gives way to the top drive's inertia and its PI torque
(docs/model.md section 11).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from drillopt.dynamics.topdrive import TopDriveData, top_drive_data
from drillopt.fe.mesh import DOF
from drillopt.fe.nonlinear import NonlinearData, nonlinear_data
from drillopt.io.case import KINEMATICS, Case
from drillopt.io.schema import choice_problem
from drillopt.reduced.modes import ReducedModel

#: Order of the parameter vector p of every dynamics Function: the setpoints, the hook-load
#: deviation and the gains of a controlled top drive (unused by an ideal one).
PARAMETERS = (
    "bit_force",
    "inlet_velocity",
    "rotary_speed",
    "hook_load_deviation",
    "top_drive_kp",
    "top_drive_ki",
)
#: the number of entries of p
N_PARAMETERS = len(PARAMETERS)
#: the ``top_drive`` option: the case's top drive (None), or one of these
TOP_DRIVE_CHOICES = ("ideal", "soft", "stiff")

STARTS = ("seed", "steady")
METHODS = ("newton", "fixed-point")


@dataclass(frozen=True)
class DynamicsOptions:
    """Options of the time integration and of the forces.

    Attributes
    ----------
    dt : float
        Time step (s).
    t_end : float
        Simulated time (s).
    method : {"newton", "fixed-point"}
        Correction of the nonlinear forces in each Newmark step: "newton" solves the bit-rock law
        (the stiff force) by Newton's method on the bit's two speeds and the contact forces by
        fixed point; "fixed-point" evaluates every force at the previous iterate.
    tol : float
        Convergence of the correction: the change of the modal velocities, relative to their
        largest entry.
    max_iter : int
        Iteration cap per step.
    bit_rock, contact, damping : bool
        Switch the bit-rock law, the borehole contacts and all damping on or off.
    start : {"seed", "steady"}
        "seed": the prestressed configuration rotating rigidly at Omega with the steady ROP
        (docs/model.md section 6); "steady": the steady twisted state of the setpoint plus a
        bit-speed perturbation ``steady_perturbation`` (fraction of Omega) in the first torsional
        mode (combined with the rigid torsional mode so that the top speed stays Omega).
    steady_perturbation : float
        See ``start``.
    initial_deflection : float or None
        Amplitude (m) of an initial deflection in the first lateral mode of each plane (0: off);
        None takes the case's ``excitation.initial_deflection``.
    eccentricity : float or None
        Mass eccentricity (m) of the collars (last section): a rotating unbalance force
        rho A l e Omega^2 at its nodes (0: off, as in the seed); None takes the case's
        ``excitation.eccentricity``.
    initial_twist : float
        Initial twist (rad) of the bit relative to the top, in the first torsional mode combined
        with the rigid torsional mode so that the top angle is unchanged (0: off).
    nonlinear : bool or None
        Full nonlinear forces f_ke and f_se (:mod:`drillopt.fe.nonlinear`), corrected by fixed
        point with the contact forces; None takes the case's ``model.nonlinear_forces``.
    kinematics : str or None
        "consistent" or "seed" (:mod:`drillopt.fe.nonlinear`); None takes the case's
        ``model.kinematics``.
    top_drive : {"ideal", "soft", "stiff"} or None
        The top drive: None takes the case's ``[top_drive]``; "ideal" imposes the rotation;
        "soft" and "stiff" a controlled top drive with those tunings (docs/model.md section 11).
    """

    dt: float = 2e-3
    t_end: float = 20.0
    method: str = "newton"
    tol: float = 1e-10
    max_iter: int = 30
    bit_rock: bool = True
    contact: bool = True
    damping: bool = True
    start: str = "seed"
    steady_perturbation: float = 0.01
    initial_deflection: float | None = None
    eccentricity: float | None = None
    initial_twist: float = 0.0
    nonlinear: bool | None = None
    kinematics: str | None = None
    top_drive: str | None = None

    def __post_init__(self) -> None:
        problems = []
        if not (self.dt > 0):
            problems.append(f"dt: got {self.dt!r}, expected a time step > 0 s")
        if not (self.t_end > 0):
            problems.append(f"t_end: got {self.t_end!r}, expected a duration > 0 s")
        elif self.dt > 0 and self.t_end < self.dt:
            problems.append(f"t_end: got {self.t_end!r}, expected at least one step dt = {self.dt}")
        if self.method not in METHODS:
            problems.append(f"method: got {self.method!r}, expected one of {METHODS}")
        if self.start not in STARTS:
            problems.append(f"start: got {self.start!r}, expected one of {STARTS}")
        if not (self.tol > 0):
            problems.append(f"tol: got {self.tol!r}, expected > 0")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            problems.append(f"max_iter: got {self.max_iter!r}, expected an integer >= 1")
        if not np.isfinite(self.steady_perturbation):
            problems.append(
                f"steady_perturbation: got {self.steady_perturbation!r}, expected a finite "
                "fraction of the rotary speed"
            )
        for name in ("initial_deflection", "eccentricity"):
            val = getattr(self, name)
            if val is not None and not (val >= 0):
                problems.append(f"{name}: got {val!r}, expected a length >= 0 m or None")
        if not np.isfinite(self.initial_twist):
            problems.append(
                f"initial_twist: got {self.initial_twist!r}, expected a finite angle (rad)"
            )
        if self.nonlinear is not None and not isinstance(self.nonlinear, bool):
            problems.append(f"nonlinear: got {self.nonlinear!r}, expected True, False or None")
        bad_kinematics = choice_problem("kinematics", self.kinematics, (*KINEMATICS, None))
        if bad_kinematics is not None:
            problems.append(bad_kinematics)
        bad_top = choice_problem("top_drive", self.top_drive, (*TOP_DRIVE_CHOICES, None))
        if bad_top is not None:
            problems.append(bad_top)
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end / self.dt))


@dataclass(frozen=True)
class ReducedSystem:
    """Everything the integrators need, as NumPy data (see the module docstring).

    Attributes
    ----------
    reduced : ReducedModel
        Matrix pieces on the fixed basis.
    options : DynamicsOptions
        Integration and force options.
    bit_rock : tuple of float
        (a1, a2, a3, a4, a5, e).
    contact_stiffness, contact_friction : float
        k_ip (N/m), mu_ip.
    clearance, outer_radius : numpy.ndarray
        R_ch - R_o and R_o at every node (m); a node at a joint takes the larger pipe.
    unbalance : numpy.ndarray
        rho A l e per node (kg m): the unbalance force is unbalance * Omega^2.
    hook_load_max : float
        w_2, the case's upper end of the hook-load support (N); the mean hook load of a
        setpoint is w_0 = w_2 - f_c (docs/model.md section 8).
    rows : dict
        "bit_axial", "bit_torsion", "top_axial", "top_torsion" (n,), "v", "w", "torsion"
        (n_nodes, n): rows of phi.
    nonlinear : NonlinearData or None
        Data of the full nonlinear forces on the basis, when ``options.nonlinear``.
    top_drive : TopDriveData or None
        The controlled top drive; None for an ideal one (the rotation imposed).
    bit_area : float
        A_bit = pi D_hole^2 / 4 (m^2), for the mechanical specific energy.
    rated_power : float
        The top drive's power rating (W), for reports.
    """

    reduced: ReducedModel
    options: DynamicsOptions
    bit_rock: tuple[float, float, float, float, float, float]
    contact_stiffness: float
    contact_friction: float
    clearance: np.ndarray
    outer_radius: np.ndarray
    unbalance: np.ndarray
    hook_load_max: float
    rows: dict[str, np.ndarray] = field(repr=False)
    rigid_axial: int = -1
    rigid_torsional: int = -1
    first_torsional: int = -1
    first_lateral: tuple[int, ...] = ()
    nonlinear: NonlinearData | None = field(default=None, repr=False)
    top_drive: TopDriveData | None = None
    bit_area: float = float("nan")
    rated_power: float = float("nan")

    @property
    def n(self) -> int:
        return self.reduced.n_modes

    @property
    def gains(self) -> tuple[float, float]:
        """The top drive's default (k_p, k_i); (0, 0) for an ideal top drive (unused)."""
        td = self.top_drive
        return (0.0, 0.0) if td is None else (td.k_p, td.k_i)

    def parameters(
        self, bit_force: float, inlet_velocity: float, rotary_speed: float, deviation: float = 0.0
    ) -> np.ndarray:
        """p (:data:`PARAMETERS`) of a setpoint with the top drive's default gains."""
        return np.array([bit_force, inlet_velocity, rotary_speed, deviation, *self.gains])

    def parameter_rows(self, P: np.ndarray) -> np.ndarray:
        """(b, 4) rows (f_c, U_in, Omega, W_0 - w_0) completed with the default gains; (b, 6)
        rows are returned as they are."""
        P = np.atleast_2d(np.asarray(P, float))
        if P.shape[1] == N_PARAMETERS:
            return P
        if P.shape[1] != 4:
            raise ValueError(
                f"P: got rows of {P.shape[1]} entries, expected 4 (f_c, U_in, Omega, dW) or "
                f"{N_PARAMETERS} ({', '.join(PARAMETERS)})"
            )
        return np.hstack([P, np.tile(self.gains, (P.shape[0], 1))])

    def default_parameters(self, case: Case) -> np.ndarray:
        """p of the case's operating point (deviation 0, the top drive's default gains)."""
        return self.parameters(
            case.operating_point.bit_force,
            case.fluid.inlet_velocity,
            case.operating_point.rotary_speed,
        )


def reduced_system(case: Case, reduced: ReducedModel, options: DynamicsOptions) -> ReducedSystem:
    """Collect the data of :class:`ReducedSystem` from a case and its reduced model.

    Options left at None (the lateral excitation, the nonlinear forces) take the case's values.
    """
    exc = case.excitation
    options = dataclasses.replace(
        options,
        initial_deflection=exc.initial_deflection
        if options.initial_deflection is None
        else options.initial_deflection,
        eccentricity=exc.eccentricity if options.eccentricity is None else options.eccentricity,
        nonlinear=case.model.nonlinear_forces if options.nonlinear is None else options.nonlinear,
        kinematics=case.model.kinematics if options.kinematics is None else options.kinematics,
    )
    br = case.bit_rock
    phi = reduced.phi
    n_nodes = reduced.node_x.size
    # node geometry: outer radius of the adjacent section with the larger pipe
    x = reduced.node_x
    secs = case.sections
    bounds = np.cumsum([0.0] + [s.length for s in secs])
    r_o = np.zeros(n_nodes)
    unb = np.zeros(n_nodes)
    for k, s in enumerate(secs):
        inside = (x >= bounds[k] - 1e-9 * bounds[-1]) & (x <= bounds[k + 1] + 1e-9 * bounds[-1])
        r_o[inside] = np.maximum(r_o[inside], s.outer_diameter / 2)
    if options.eccentricity > 0:
        last = secs[-1]
        le = last.length / last.elements
        m_node = last.material.density * last.area * le
        idx = np.flatnonzero(x >= bounds[-2] - 1e-9 * bounds[-1])
        unb[idx] = m_node * options.eccentricity
        unb[idx[0]] *= 0.5
        unb[idx[-1]] *= 0.5
    rows = {
        "bit_axial": phi[6 * (n_nodes - 1) + DOF.U].copy(),
        "bit_torsion": phi[6 * (n_nodes - 1) + DOF.TX].copy(),
        "top_axial": phi[DOF.U].copy(),
        "top_torsion": phi[DOF.TX].copy(),
        "v": phi[DOF.V :: 6].copy(),
        "w": phi[DOF.W :: 6].copy(),
        "torsion": phi[DOF.TX :: 6].copy(),
    }
    types, dirs = reduced.types, reduced.directions
    pairs = list(zip(types, dirs, strict=True))
    rigid_ax = next((i for i, td in enumerate(pairs) if td == ("rigid", "axial")), -1)
    rigid_t = next((i for i, td in enumerate(pairs) if td == ("rigid", "torsional")), -1)
    first_t = next((i for i, t in enumerate(types) if t == "torsional"), -1)
    lat = [i for i, t in enumerate(types) if t == "lateral"]
    first_lat: list[int] = []
    for plane in ("v", "w"):
        for i in lat:
            if np.abs(rows[plane][:, i]).max() > 0:
                first_lat.append(i)
                break
    return ReducedSystem(
        reduced=reduced,
        options=options,
        bit_rock=(br.a1, br.a2, br.a3, br.a4, br.a5, br.regularisation),
        contact_stiffness=case.contact.stiffness,
        contact_friction=case.contact.friction,
        clearance=case.borehole.diameter / 2 - r_o,
        outer_radius=r_o,
        unbalance=unb,
        hook_load_max=case.hook_load.maximum,
        rows=rows,
        rigid_axial=rigid_ax,
        rigid_torsional=rigid_t,
        first_torsional=first_t,
        first_lateral=tuple(first_lat),
        nonlinear=nonlinear_data(case, phi, shear=reduced.shear, kinematics=options.kinematics)
        if options.nonlinear
        else None,
        top_drive=top_drive_data(case, reduced, rows, options.top_drive),
        bit_area=float(np.pi * case.borehole.diameter**2 / 4),
        rated_power=float(case.rig.rated_power),
    )
