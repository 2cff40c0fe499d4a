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
#: After them, the model parameters that a realisation may vary (:data:`MODEL_PARAMETERS`), the
#: case's values by default.
SETPOINT_PARAMETERS = (
    "bit_force",
    "inlet_velocity",
    "rotary_speed",
    "hook_load_deviation",
    "top_drive_kp",
    "top_drive_ki",
)
#: The model parameters in p (name -> unit), docs/uncertainty.md "Where each input enters": the
#: bit-rock constants a1..a5 (seed eq. 15), the borehole friction mu_ip, the collar eccentricity
#: (the rotating unbalance), the Rayleigh coefficients alpha_R, beta_R and a factor on the
#: stabilizers' stiffness (1: the case's). They enter the step as Function inputs on the fixed
#: basis: the first five per column; the last three (:data:`MATRIX_PARAMETERS`) through the
#: matrices C and K, shared by a batch.
MODEL_PARAMETERS = {
    "bit_rock_a1": "m/s",
    "bit_rock_a2": "m/(N s)",
    "bit_rock_a3": "m/rad",
    "bit_rock_a4": "N rad",
    "bit_rock_a5": "N m",
    "contact_friction": "1",
    "eccentricity": "m",
    "rayleigh_mass": "1/s",
    "rayleigh_stiffness": "s",
    "stabilizer_stiffness_factor": "1",
}
#: the model parameters that enter the matrices: one value per batch (as f_c, U_in and the gains)
MATRIX_PARAMETERS = ("rayleigh_mass", "rayleigh_stiffness", "stabilizer_stiffness_factor")
PARAMETERS = (*SETPOINT_PARAMETERS, *MODEL_PARAMETERS)
#: the number of entries of p
N_PARAMETERS = len(PARAMETERS)
#: entry of each parameter in p
P_INDEX = {name: i for i, name in enumerate(PARAMETERS)}
#: the entries of p shared by the columns of a batch (they enter the matrices)
SHARED_ENTRIES = (0, 1, 4, 5, *(P_INDEX[nm] for nm in MATRIX_PARAMETERS))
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
    eccentricity_input : bool
        Build the unbalance term even when the eccentricity is 0, so that a run may set its
        eccentricity in p (entry "eccentricity", :data:`MODEL_PARAMETERS`): a random
        eccentricity. Without it the term exists only when the eccentricity is > 0.
    random_matrices : bool
        Dense reduced matrices, so that a run may take its own M, C, K (random matrices,
        :mod:`drillopt.uq.inputs`: ``Engine.run(..., matrices=...)``); the step's constants are
        then dense (slower) and a run without its own matrices takes the nominal ones.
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
    eccentricity_input: bool = False
    random_matrices: bool = False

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
    unbalance_shape : numpy.ndarray
        rho A l per node of the collars (kg): ``unbalance`` per metre of eccentricity; the
        step's unbalance force is unbalance_shape * e * Omega^2 with e from p.
    model_values : tuple of float
        The case's values of :data:`MODEL_PARAMETERS` (the defaults of p's last entries).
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
    unbalance_shape: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    model_values: tuple[float, ...] = ()

    @property
    def n(self) -> int:
        return self.reduced.n_modes

    @property
    def has_unbalance(self) -> bool:
        """Whether the step has the unbalance term (an eccentricity > 0, or an input)."""
        return bool(np.any(self.unbalance) or self.options.eccentricity_input)

    def model_value(self, p, name: str):
        """Entry ``name`` of :data:`MODEL_PARAMETERS` of p (a NumPy or CasADi vector)."""
        return p[P_INDEX[name]]

    def bit_rock_constants(self, p) -> tuple:
        """(a1, a2, a3, a4, a5, e) of a run: a1..a5 from p, the regularisation e the case's."""
        return (*(p[P_INDEX[f"bit_rock_a{i}"]] for i in range(1, 6)), self.bit_rock[5])

    @property
    def gains(self) -> tuple[float, float]:
        """The top drive's default (k_p, k_i); (0, 0) for an ideal top drive (unused)."""
        td = self.top_drive
        return (0.0, 0.0) if td is None else (td.k_p, td.k_i)

    def parameters(
        self, bit_force: float, inlet_velocity: float, rotary_speed: float, deviation: float = 0.0
    ) -> np.ndarray:
        """p (:data:`PARAMETERS`) of a setpoint with the top drive's default gains and the
        case's model parameters."""
        return np.array(
            [bit_force, inlet_velocity, rotary_speed, deviation, *self.gains, *self.model_values]
        )

    def default_vector(self) -> np.ndarray:
        """p's defaults: zeros for the setpoint's four entries, then the default gains and the
        case's model parameters."""
        return self.parameters(0.0, 0.0, 0.0)

    def parameter_rows(self, P: np.ndarray) -> np.ndarray:
        """(b, 4) rows (f_c, U_in, Omega, W_0 - w_0) or (b, 6) rows with the gains, completed
        with the defaults (:meth:`default_vector`); full rows are returned as they are."""
        P = np.atleast_2d(np.asarray(P, float))
        if P.shape[1] == N_PARAMETERS:
            return P
        if P.shape[1] not in (4, len(SETPOINT_PARAMETERS)):
            raise ValueError(
                f"P: got rows of {P.shape[1]} entries, expected 4 (f_c, U_in, Omega, dW), "
                f"{len(SETPOINT_PARAMETERS)} (with the gains) or {N_PARAMETERS} "
                f"({', '.join(PARAMETERS)})"
            )
        out = np.tile(self.default_vector(), (P.shape[0], 1))
        out[:, : P.shape[1]] = P
        return out

    def default_parameters(self, case: Case) -> np.ndarray:
        """p of the case's operating point (deviation 0, the top drive's default gains)."""
        return self.parameters(
            case.operating_point.bit_force,
            case.fluid.inlet_velocity,
            case.operating_point.rotary_speed,
        )


def case_model_values(case: Case, eccentricity: float | None = None) -> tuple[float, ...]:
    """The case's values of :data:`MODEL_PARAMETERS` (p's last entries): the bit-rock
    constants, the friction, the eccentricity (``eccentricity``, default the case's), the
    Rayleigh coefficients and the stabilizers' stiffness factor 1."""
    br, dmp = case.bit_rock, case.damping
    e = case.excitation.eccentricity if eccentricity is None else eccentricity
    return (
        br.a1,
        br.a2,
        br.a3,
        br.a4,
        br.a5,
        case.contact.friction,
        float(e),
        dmp.rayleigh_mass,
        dmp.rayleigh_stiffness,
        1.0,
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
    # the collars' (last section's) lumped masses: the unbalance per metre of eccentricity
    last = secs[-1]
    m_node = last.material.density * last.area * (last.length / last.elements)
    idx = np.flatnonzero(x >= bounds[-2] - 1e-9 * bounds[-1])
    shape = np.zeros(n_nodes)
    shape[idx] = m_node
    shape[idx[0]] *= 0.5
    shape[idx[-1]] *= 0.5
    if options.eccentricity > 0:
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
        unbalance_shape=shape,
        model_values=case_model_values(case, options.eccentricity),
    )
