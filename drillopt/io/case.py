"""Drill-string case: validated data of one string, its hole, fluid, bit and operating point.

All values are stored in SI units (m, kg, s, N, Pa, rad). Field units (rpm, in, klbf, gpm)
appear only in case files and reports, converted by :mod:`drillopt.io.units`.

The data of the seed paper (Ritto, Soize and Sampaio 2009; docs/model.md section 1) ships as the
built-in case ``ritto2009``; see :func:`drillopt.io.casefile.load_case`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from drillopt.io.schema import choice_problem


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material of a string section.

    Attributes
    ----------
    youngs_modulus : float
        E (Pa).
    density : float
        rho (kg/m3).
    poisson_ratio : float
        nu (-).
    shear_factor : float
        Timoshenko shear correction factor k_s (-); 6/7 for the seed's tubes.
    """

    youngs_modulus: float
    density: float
    poisson_ratio: float
    shear_factor: float

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa), docs/model.md section 1."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class Section:
    """A tubular section of the string (drill pipe, heavy-weight pipe, collar, ...).

    Sections are listed from the top (x = 0) to the bit. Properties follow docs/model.md section 1.

    Attributes
    ----------
    name : str
        Label used in reports.
    length : float
        Length (m).
    outer_diameter, inner_diameter : float
        D_o and D_i (m), 0 < D_i < D_o.
    elements : int
        Number of finite elements of the section.
    material : Material
        Steel of the section.
    """

    name: str
    length: float
    outer_diameter: float
    inner_diameter: float
    elements: int
    material: Material

    @property
    def area(self) -> float:
        """Steel area A = pi/4 (D_o^2 - D_i^2) (m2)."""
        return math.pi / 4.0 * (self.outer_diameter**2 - self.inner_diameter**2)

    @property
    def inertia(self) -> float:
        """Second moment of area I = pi/64 (D_o^4 - D_i^4) (m4)."""
        return math.pi / 64.0 * (self.outer_diameter**4 - self.inner_diameter**4)

    @property
    def polar_inertia(self) -> float:
        """Polar moment I_p = 2 I (m4)."""
        return 2.0 * self.inertia

    @property
    def inner_area(self) -> float:
        """Bore area A_i = pi/4 D_i^2 (m2)."""
        return math.pi / 4.0 * self.inner_diameter**2

    @property
    def outer_area(self) -> float:
        """Outer area A_o = pi/4 D_o^2 (m2)."""
        return math.pi / 4.0 * self.outer_diameter**2


@dataclass(frozen=True)
class Borehole:
    """The hole (the seed's "channel"). ``diameter`` is D_ch (m)."""

    diameter: float


@dataclass(frozen=True)
class Stabilizer:
    """Lateral spring on v and w at ``position`` (m from the top); ``stiffness`` in N/m.

    Seed eq. 9; docs/model.md section 3.
    """

    position: float
    stiffness: float


@dataclass(frozen=True)
class Fluid:
    """Drilling fluid, docs/model.md section 4.

    Attributes
    ----------
    density : float
        rho_f (kg/m3).
    inlet_velocity : float
        U_i, mean velocity inside the first (top) section (m/s). The flow rate is
        Q = U_i A_i of the top section.
    drag_coefficient : float
        C_f, fluid viscous damping coefficient of the seed (-).
    viscous_damping : float
        k, the seed's second fluid damping coefficient (N s/m2, per metre of string).
    """

    density: float
    inlet_velocity: float
    drag_coefficient: float
    viscous_damping: float


@dataclass(frozen=True)
class BitRock:
    """Constants of the bit-rock law (seed eq. 15; docs/model.md section 6).

    Attributes
    ----------
    a1 : float
        m/s.
    a2 : float
        m/(N s).
    a3 : float
        m/rad.
    a4 : float
        N rad.
    a5 : float
        N m.
    regularisation : float
        e, the speed that regularises the law near zero bit speed (rad/s).
    """

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    regularisation: float


@dataclass(frozen=True)
class Contact:
    """Borehole impact and rubbing (docs/model.md section 6).

    ``stiffness`` is k_ip (N/m), ``friction`` is mu_ip (-).
    """

    stiffness: float
    friction: float


@dataclass(frozen=True)
class Damping:
    """Damping (docs/model.md sections 1 and 7).

    Attributes
    ----------
    rayleigh_mass : float
        alpha_R (1/s) in C = alpha_R (M + M_f) + beta_R (K + K_f + K_g).
    rayleigh_stiffness : float
        beta_R (s).
    rigid_axial : float
        c_1, viscous coefficient on the axial rigid-body motion (N s/m).
    rigid_torsional : float
        c_2, viscous coefficient on the torsional rigid-body motion (N m s/rad).
    """

    rayleigh_mass: float
    rayleigh_stiffness: float
    rigid_axial: float
    rigid_torsional: float


@dataclass(frozen=True)
class OperatingPoint:
    """Setpoints. ``rotary_speed`` Omega_x (rad/s), ``bit_force`` f_c (N, static WOB)."""

    rotary_speed: float
    bit_force: float


#: the bounds of the hook-load law's support a case may leave to the model
SUPPORT_BOUNDS = ("minimum", "maximum")


@dataclass(frozen=True)
class HookLoadSupport:
    """The support ]w_1, w_2[ of the hook-load law, the Beta law of the random weight-on-hook
    W_0 (docs/model.md section 8), in N.

    The law's support, not the model's hook load (the hook load at the top of the model at a
    bit force, docs/model.md section 5): the seed gives w_1 = 408 kN and w_2 = 1078 kN as literal
    inputs, while its model weighs 985.4 kN with the bit off bottom. A case that leaves a bound
    out gets it from the model when it is loaded with :func:`drillopt.api.load_case` (and by
    the ``drillopt`` command): w_2 = the model's weight with the bit off bottom and
    w_1 = max(0, w_2 - f_c,cr), both at the case's flow, so that the law's mean w_0 = w_2 - f_c
    lies in the support exactly when 0 < f_c < f_c,cr.

    Attributes
    ----------
    minimum, maximum : float
        w_1 and w_2 (N).
    from_model : tuple of str
        The bounds (of :data:`SUPPORT_BOUNDS`) that were computed from the model; empty when
        the case gives both, as the seed does.
    """

    minimum: float
    maximum: float
    from_model: tuple[str, ...] = ()

    def source(self, bound: str) -> str:
        """Where a bound (``"minimum"`` or ``"maximum"``) comes from: ``"model"`` or
        ``"case"`` (given in the case)."""
        return "model" if bound in self.from_model else "case"


@dataclass(frozen=True)
class Excitation:
    """Optional lateral excitation (docs/model.md section 7); both off (0) by default, as in the
    seed.

    Attributes
    ----------
    initial_deflection : float
        Amplitude (m) of an initial deflection in the first lateral mode of each plane.
    eccentricity : float
        Mass eccentricity (m) of the last section (the collars): a rotating unbalance force.
    """

    initial_deflection: float = 0.0
    eccentricity: float = 0.0


#: Top-drive models (docs/model.md section 11): "ideal" imposes the rotation (the seed),
#: "controlled" puts the top drive's inertia and a PI speed controller on the top node
TOP_DRIVE_MODELS = ("ideal", "controlled")
#: Named tunings of the controlled top drive's PI gains (docs/model.md section 11)
TOP_DRIVE_TUNINGS = ("soft", "stiff", "custom")


@dataclass(frozen=True)
class TopDrive:
    """The top drive (docs/model.md section 11); ideal by default, as in the seed.

    Attributes
    ----------
    model : {"ideal", "controlled"}
        "ideal": the top node's rotation is imposed (Omega t); "controlled": the top drive's
        rotary inertia on the top node's rotation and a PI controller on the top speed.
    tuning : {"soft", "stiff", "custom"}
        The controller's gains: "soft" (impedance matched at the first torsional frequency with
        the top held), "stiff" (the soft gains times :data:`STIFF_FACTOR`), "custom" (``k_p``,
        ``k_i`` as given).
    inertia : float
        J (kg m^2), the rotating parts of the top drive referred to the quill.
    k_p : float or None
        Proportional gain (N m s/rad), with ``tuning = "custom"``.
    k_i : float or None
        Integral gain (N m/rad), with ``tuning = "custom"``.
    """

    model: str = "ideal"
    tuning: str = "soft"
    inertia: float = 500.0
    k_p: float | None = None
    k_i: float | None = None

    @property
    def controlled(self) -> bool:
        return self.model == "controlled"


#: the "stiff" tuning's gains: the soft ones times this factor (an energy reflection of
#: ((50 - 1) / (50 + 1))^2 = 0.92 at the tuning frequency; docs/model.md section 11)
STIFF_FACTOR = 50.0


@dataclass(frozen=True)
class Rig:
    """The rig's ratings (docs/model.md section 11).

    Attributes
    ----------
    rated_torque : float
        The top drive's continuous torque rating (N m): the controlled motor torque saturates
        at it.
    rated_power : float
        The top drive's continuous power rating (W).
    hook_load_capacity : float
        The hoisting system's rated hook load (N).
    """

    rated_torque: float = 50.8e3
    rated_power: float = 597e3
    hook_load_capacity: float = 4448e3


@dataclass(frozen=True)
class Fatigue:
    """The stresses' connection factor and the S-N curve of the fatigue damage (docs/lateral.md
    sections 6-7): N = a S^-m cycles to failure at the stress range S (MPa), two slopes.

    Attributes
    ----------
    scf : float
        Stress-concentration factor k_t >= 1 of the connections, on every stress.
    log_a1, m1 : float
        log10 a and the slope m of the branch above the knee (N <= ``knee_cycles``).
    log_a2, m2 : float
        The same below the knee.
    knee_cycles : float
        Cycles at the knee.
    curve : str
        The curve's name (where it comes from).

    The defaults are DNV-RP-C203 (2016) Table 2-1, curve B1 in air (log a = 15.117, m = 4 up to
    1e7 cycles, then 17.146 and 5): the curve for plain steel tube without welds; a connection
    is taken into account by ``scf``.
    """

    scf: float = 1.0
    log_a1: float = 15.117
    m1: float = 4.0
    log_a2: float = 17.146
    m2: float = 5.0
    knee_cycles: float = 1e7
    curve: str = "DNV-RP-C203 (2016) B1, in air"


#: Kinematics of the full nonlinear forces (see drillopt.fe.nonlinear), the one declaration of the
#: choices: the case files, the dynamics options, the nonlinear forces and the command line use it.
KINEMATICS = ("consistent", "seed")


@dataclass(frozen=True)
class ModelOptions:
    """Which forces of the model are on (docs/model.md section 7).

    Attributes
    ----------
    nonlinear_forces : bool
        Switch on the full nonlinear forces f_ke and f_se (off by default, as in the seed's
        results; :mod:`drillopt.fe.nonlinear`).
    kinematics : str
        "consistent" (default) or "seed": the displacement field and angular velocity the
        nonlinear forces are derived from (see :mod:`drillopt.fe.nonlinear`).
    """

    nonlinear_forces: bool = False
    kinematics: str = "consistent"

    def __post_init__(self) -> None:
        problems = []
        if not isinstance(self.nonlinear_forces, bool):
            problems.append(
                f"model.nonlinear_forces: got {self.nonlinear_forces!r}, expected true or false"
            )
        bad_kinematics = choice_problem("model.kinematics", self.kinematics, KINEMATICS)
        if bad_kinematics is not None:
            problems.append(bad_kinematics)
        if problems:
            raise ValueError("; ".join(problems))


#: How the basis picks its lateral modes (docs/model.md section 7): the lowest ones, or the
#: lowest of those whose kinetic energy lies mostly in the last section (the collars).
LATERAL_SELECTIONS = ("lowest", "collars")


@dataclass(frozen=True)
class Basis:
    """How many normal modes of each type the reduced basis keeps (docs/model.md section 7),
    which lateral modes (``lateral_selection``, one of :data:`LATERAL_SELECTIONS`), and whether
    the top-torque attachment vector joins them (docs/model.md section 11)."""

    axial: int = 10
    torsional: int = 10
    lateral: int = 10
    rigid: int = 2
    top_attachment: bool = False
    lateral_selection: str = "lowest"

    def __post_init__(self) -> None:
        bad = choice_problem("basis.lateral_selection", self.lateral_selection, LATERAL_SELECTIONS)
        if bad is not None:
            raise ValueError(bad)


@dataclass(frozen=True)
class Case:
    """A complete drill-string case. Build it with :func:`drillopt.io.casefile.load_case`.

    Attributes
    ----------
    name : str
        Case name.
    sections : tuple of Section
        From the top to the bit.
    borehole, fluid, bit_rock, contact, damping, operating_point, hook_load, basis, excitation
        See the respective classes.
    model : ModelOptions
        Which forces are on (the ``[model]`` table of a case file).
    top_drive, rig : TopDrive, Rig
        The top drive and the rig's ratings (the ``[top_drive]`` and ``[rig]`` tables).
    fatigue : Fatigue
        The stress-concentration factor and the S-N curve (the ``[fatigue]`` table).
    stabilizers : tuple of Stabilizer
        Each must sit on a node of the mesh.
    gravity : float
        g (m/s2).
    description : str
        Free text.
    uncertain : tuple
        The uncertain inputs the case declares (its ``[[uncertain]]`` tables as written, each a
        tuple of (key, value) pairs); read into laws by :func:`drillopt.uq.inputs.case_inputs`
        (docs/uncertainty.md section 6).
    """

    name: str
    sections: tuple[Section, ...]
    borehole: Borehole
    fluid: Fluid
    bit_rock: BitRock
    contact: Contact
    damping: Damping
    operating_point: OperatingPoint
    hook_load: HookLoadSupport
    basis: Basis = field(default_factory=Basis)
    excitation: Excitation = field(default_factory=Excitation)
    model: ModelOptions = field(default_factory=ModelOptions)
    top_drive: TopDrive = field(default_factory=TopDrive)
    rig: Rig = field(default_factory=Rig)
    fatigue: Fatigue = field(default_factory=Fatigue)
    stabilizers: tuple[Stabilizer, ...] = ()
    gravity: float = 9.81
    description: str = ""
    uncertain: tuple[tuple[tuple[str, Any], ...], ...] = ()

    @property
    def length(self) -> float:
        """Total string length L (m)."""
        return sum(s.length for s in self.sections)

    @property
    def n_elements(self) -> int:
        """Total number of finite elements."""
        return sum(s.elements for s in self.sections)

    def refined(self, factor: int) -> Case:
        """The same case with every section's element count multiplied by ``factor``."""
        if not isinstance(factor, int) or factor < 1:
            raise ValueError(f"refine factor: got {factor!r}, expected an integer >= 1")
        secs = tuple(dataclasses.replace(s, elements=s.elements * factor) for s in self.sections)
        return dataclasses.replace(self, sections=secs)

    def with_operating_point(
        self,
        *,
        bit_force: float | None = None,
        rotary_speed: float | None = None,
        inlet_velocity: float | None = None,
    ) -> Case:
        """A copy with some setpoints changed (SI units)."""
        op = self.operating_point
        op = dataclasses.replace(
            op,
            bit_force=op.bit_force if bit_force is None else float(bit_force),
            rotary_speed=op.rotary_speed if rotary_speed is None else float(rotary_speed),
        )
        fl = self.fluid
        if inlet_velocity is not None:
            fl = dataclasses.replace(fl, inlet_velocity=float(inlet_velocity))
        return dataclasses.replace(self, operating_point=op, fluid=fl)

    def replace(self, **changes) -> Case:
        """``dataclasses.replace`` on the case."""
        return dataclasses.replace(self, **changes)
