"""The schema of the case files (:mod:`drillopt.io.schema`): every table and field of a case.

:func:`drillopt.io.casefile.load_case` reads a case against :data:`CASE_SCHEMA`;
``docs/reference/case-file.md`` is generated from it (``docs/gen_reference.py``). The meaning
of the values is in docs/model.md (section 1 for the seed case's data).
"""

from __future__ import annotations

from typing import Any

from drillopt.io.case import (
    KINEMATICS,
    LATERAL_SELECTIONS,
    TOP_DRIVE_MODELS,
    TOP_DRIVE_TUNINGS,
    Basis,
    Fatigue,
    Rig,
    TopDrive,
)
from drillopt.io.schema import NON_NEGATIVE, POSITIVE, Field, Table

__all__ = ["CASE_SCHEMA"]


def _q(dimension: str, example: str, description: str, **kw: Any) -> Field:
    return Field("quantity", dimension, example, description=description, **kw)


def _n(example: str, description: str, **kw: Any) -> Field:
    return Field("number", example=example, description=description, **kw)


_MATERIAL = Table(
    "material",
    {
        "youngs_modulus": _q("Pa", "210 GPa", "Young's modulus E", **POSITIVE),
        "density": _q("kg/m^3", "7850 kg/m^3", "the steel density rho", **POSITIVE),
        "poisson_ratio": _n(
            "0.29", "Poisson's ratio nu (G = E / (2 (1 + nu)))", lower=-1.0, upper=0.5
        ),
        "shear_factor": _n(
            "0.8571428571428571",
            "the Timoshenko shear correction factor k_s (6/7 for a tube)",
            lower=0.0,
            upper=1.0,
            upper_open=False,
        ),
    },
    "The steel of every section; a section's own `[sections.material]` table overrides it.",
    required=False,
    rules=("Required unless every section has its own `[sections.material]` table.",),
)

_SECTIONS = Table(
    "sections",
    {
        "name": Field(
            "text",
            example="drill pipe",
            required=False,
            description="the label of the section in reports (default: section i)",
        ),
        "length": _q("m", "1400 m", "the length of the section", **POSITIVE),
        "outer_diameter": _q("m", "0.127 m", "the outer diameter D_o", **POSITIVE),
        "inner_diameter": _q(
            "m",
            "0.095 m",
            "the inner diameter D_i (the drilling fluid flows down the bore)",
            note=" (the drilling fluid flows down the bore, so every section must be hollow)",
            **POSITIVE,
        ),
        "elements": Field(
            "integer",
            example="42",
            lower=1,
            lower_open=False,
            description="the number of finite elements of the section (equal elements)",
        ),
    },
    "The tubular sections of the string, from the top (x = 0) to the bit.",
    array=True,
    tables=(
        Table(
            "material",
            _MATERIAL.fields,
            "The steel of this section, instead of the top-level `[material]`.",
            required=False,
        ),
    ),
    rules=(
        "At least one section.",
        "inner_diameter < outer_diameter < borehole.diameter (the string fits in the hole).",
    ),
)

_BOREHOLE = Table(
    "borehole",
    {"diameter": _q("m", "0.3 m", "the borehole (channel) diameter D_ch", **POSITIVE)},
    "The hole.",
)

_STABILIZERS = Table(
    "stabilizers",
    {
        "position": _q("m", "1400 m", "the position x_stab, from the top"),
        "stiffness": _q("N/m", "17.5 MN/m", "the lateral stiffness k_stab", **POSITIVE),
    },
    "Lateral springs on v and w (docs/model.md section 3).",
    required=False,
    array=True,
    rules=(
        "position is inside the string (0 < x < L) and on a node of the mesh (each section is "
        "split into `elements` equal elements; a position within 1e-6 L of a node snaps to it).",
        "At most one stabilizer per node.",
    ),
)

_FLUID = Table(
    "fluid",
    {
        "density": _q("kg/m^3", "1200 kg/m^3", "the drilling-fluid density rho_f", **POSITIVE),
        "inlet_velocity": _q(
            "m/s",
            "1.5 m/s",
            "the mean fluid velocity U_i inside the top section",
            required=False,
            **NON_NEGATIVE,
        ),
        "flow_rate": _q(
            "m^3/s",
            "500 gpm",
            "the flow rate Q, stored as U_i = Q / A_i of the top section",
            required=False,
            **NON_NEGATIVE,
        ),
        "drag_coefficient": _n(
            "0.0125", "the fluid viscous damping coefficient C_f", **NON_NEGATIVE
        ),
        "viscous_damping": _q(
            "N*s/m^2",
            "0 N*s/m^2",
            "the second fluid damping coefficient k, per metre of string",
            **NON_NEGATIVE,
        ),
    },
    "The drilling fluid (docs/model.md section 4).",
    rules=("Exactly one of inlet_velocity and flow_rate.",),
)

_BIT_ROCK = Table(
    "bit_rock",
    {
        "a1": _q("m/s", "3.429e-3 m/s", "the constant a1 of the law", **NON_NEGATIVE),
        "a2": _q("m/(N*s)", "5.672e-8 m/(N*s)", "the constant a2 of the law", **POSITIVE),
        "a3": _q("m/rad", "1.374e-4 m/rad", "the constant a3 of the law", **NON_NEGATIVE),
        "a4": _q("N*rad", "9.537e6 N*rad", "the constant a4 of the law", **NON_NEGATIVE),
        "a5": _q("N*m", "1.475e3 N*m", "the constant a5 of the law", **NON_NEGATIVE),
        "regularisation": _q(
            "rad/s", "2 rad/s", "the speed e that regularises the law near zero", **POSITIVE
        ),
    },
    "The bit-rock law (docs/model.md section 6): ROP = Z^2 (a2 WOB - a1) + Z a3 w_bit, "
    "Z = w / sqrt(w^2 + e^2).",
)

_CONTACT = Table(
    "contact",
    {
        "stiffness": _q("N/m", "1e8 N/m", "the impact stiffness k_ip", **POSITIVE),
        "friction": _n("0.0005", "the string-wall friction coefficient mu_ip", **NON_NEGATIVE),
    },
    "Borehole impact and rubbing (docs/model.md section 6).",
)

_DAMPING = Table(
    "damping",
    {
        "rayleigh_mass": _q(
            "1/s",
            "0.01 1/s",
            "alpha_R in C = alpha_R (M + M_f) + beta_R (K + K_f + K_g)",
            **NON_NEGATIVE,
        ),
        "rayleigh_stiffness": _q("s", "0.0003 s", "beta_R", **NON_NEGATIVE),
        "rigid_axial": _q(
            "N*s/m", "0.05 N*s/m", "c_1, on the axial rigid-body mode", **NON_NEGATIVE
        ),
        "rigid_torsional": _q(
            "N*m*s", "0.05 N*m*s", "c_2, on the torsional rigid-body mode", **NON_NEGATIVE
        ),
    },
    "Damping (docs/model.md sections 1 and 7).",
)

_OPERATING_POINT = Table(
    "operating_point",
    {
        "rotary_speed": _q(
            "rad/s", "100 rpm", "the rotary speed Omega_x imposed at the top", **POSITIVE
        ),
        "bit_force": _q("N", "100 kN", "the static weight on bit f_c", **NON_NEGATIVE),
    },
    "The setpoints.",
)

_HOOK_LOAD = Table(
    "hook_load",
    {
        "minimum": _q(
            "N",
            "408 kN",
            "w_1, the lower end of the hook-load law's support (default: w_2 - f_c,cr at the "
            "case's flow, or 0 when f_c,cr > w_2)",
            required=False,
            **NON_NEGATIVE,
        ),
        "maximum": _q(
            "N",
            "1078 kN",
            "w_2, the upper end of the hook-load law's support (default: the model's weight "
            "with the bit off bottom at the case's flow)",
            required=False,
            **POSITIVE,
        ),
        "from_model": Field(
            "text",
            example="both",
            choices=("minimum", "maximum", "both"),
            required=False,
            description="the bounds drillopt computed from the model: it writes this field "
            "when it saves a case whose support it completed, so that reports keep saying "
            "where the bounds come from (a bound given here without its value is computed)",
        ),
    },
    "The support ]w_1, w_2[ of the hook-load law, the Beta law of the random weight-on-hook "
    "(docs/model.md section 8); its mean is w_0 = w_2 - f_c. It is the law's support, not the "
    "model's hook load (the model's weight with the bit off bottom minus f_c, docs/model.md "
    "section 5). A bound left out is computed from the model when the case is loaded by "
    "`drillopt` or `drillopt.load_case`: w_2 = the model's weight with the bit off bottom and "
    "w_1 = max(0, w_2 - f_c,cr), both at the case's flow, so that w_0 lies in the support "
    "exactly when 0 < f_c < f_c,cr. The seed gives both bounds (its literal 408 kN and 1078 kN).",
    required=False,
    rules=("minimum < maximum (after the defaults).",),
)

_BASIS_DEFAULTS = Basis()
_BASIS = Table(
    "basis",
    {
        **{
            name: Field(
                "integer",
                example=str(getattr(_BASIS_DEFAULTS, name)),
                lower=0,
                lower_open=False,
                required=False,
                default=getattr(_BASIS_DEFAULTS, name),
                description=f"the number of {name} modes",
            )
            for name in ("axial", "torsional", "lateral")
        },
        "rigid": Field(
            "integer",
            example="2",
            choices=(0, 1, 2),
            required=False,
            default=_BASIS_DEFAULTS.rigid,
            description="the number of rigid-body modes (axial, then torsional)",
        ),
        "top_attachment": Field(
            "boolean",
            example="true",
            required=False,
            default=False,
            description=(
                "whether the static response to a torque at the top (an attachment vector) "
                "joins the modes: the string's residual compliance seen by a controlled top drive"
            ),
        ),
        "lateral_selection": Field(
            "text",
            example="collars",
            choices=LATERAL_SELECTIONS,
            required=False,
            default=_BASIS_DEFAULTS.lateral_selection,
            description=(
                'which lateral modes the basis keeps: the `lateral` lowest ("lowest"), or the '
                "`lateral` lowest of those with more than half of their kinetic energy in the "
                'last section, the collars ("collars")'
            ),
        ),
    },
    "The normal modes kept in the reduced basis, by type (docs/model.md section 7).",
    required=False,
)

_EXCITATION = Table(
    "excitation",
    {
        "initial_deflection": _q(
            "m",
            "0.01 m",
            "the amplitude of an initial deflection in the first lateral mode of each plane",
            required=False,
            default="0 m",
            **NON_NEGATIVE,
        ),
        "eccentricity": _q(
            "m",
            "0.005 m",
            "the mass eccentricity of the last section (a rotating unbalance force)",
            required=False,
            default="0 m",
            **NON_NEGATIVE,
        ),
    },
    "Optional lateral excitation (docs/model.md section 7), off as in the seed.",
    required=False,
)

_MODEL = Table(
    "model",
    {
        "nonlinear_forces": Field(
            "boolean",
            example="true",
            required=False,
            default=False,
            description="whether the full nonlinear forces f_ke and f_se are on",
        ),
        "kinematics": Field(
            "text",
            example="consistent",
            choices=KINEMATICS,
            required=False,
            default="consistent",
            description="the displacement field the nonlinear forces are derived from",
        ),
    },
    "Which forces of the model are on (docs/model.md section 7).",
    required=False,
)

_TOP_DRIVE_DEFAULTS = TopDrive()
_RIG_DEFAULTS = Rig()

_TOP_DRIVE = Table(
    "top_drive",
    {
        "model": Field(
            "text",
            example="controlled",
            choices=TOP_DRIVE_MODELS,
            required=False,
            default=_TOP_DRIVE_DEFAULTS.model,
            description=(
                "ideal (the rotation imposed, as in the seed) or controlled (the top drive's "
                "inertia and a PI speed controller on the top node)"
            ),
        ),
        "tuning": Field(
            "text",
            example="soft",
            choices=TOP_DRIVE_TUNINGS,
            required=False,
            default=_TOP_DRIVE_DEFAULTS.tuning,
            description=(
                "the PI gains of a controlled top drive: soft (impedance matched, the soft-speed "
                "tuning), stiff (50 x the soft gains) or custom (k_p and k_i given)"
            ),
        ),
        "inertia": _q(
            "kg*m^2",
            "500 kg*m^2",
            "the top drive's rotary inertia referred to the quill (a controlled top drive)",
            required=False,
            default="500 kg*m^2",
            **POSITIVE,
        ),
        "k_p": _q(
            "N*m*s",
            "12 kN*m*s",
            "the proportional gain in N m s/rad (tuning = custom)",
            required=False,
            default=None,
            **NON_NEGATIVE,
        ),
        "k_i": _q(
            "N*m",
            "30 kN*m",
            "the integral gain in N m/rad (tuning = custom)",
            required=False,
            default=None,
            **NON_NEGATIVE,
        ),
    },
    "The top drive (docs/model.md section 11); ideal, as in the seed, by default.",
    required=False,
    rules=('`k_p` and `k_i` are given together, and only with `tuning = "custom"`.',),
)

_RIG = Table(
    "rig",
    {
        "rated_torque": _q(
            "N*m",
            "50.8 kN*m",
            "the top drive's continuous torque rating (a controlled motor torque saturates at it)",
            required=False,
            default="50.8 kN*m",
            **POSITIVE,
        ),
        "rated_power": _q(
            "W",
            "597 kW",
            "the top drive's continuous power rating",
            required=False,
            default="597 kW",
            **POSITIVE,
        ),
        "hook_load_capacity": _q(
            "N",
            "4448 kN",
            "the hoisting system's rated hook load",
            required=False,
            default="4448 kN",
            **POSITIVE,
        ),
    },
    "The rig's ratings (docs/model.md section 11); defaults of a 500 short ton, 800 hp top drive.",
    required=False,
)

_FATIGUE_DEFAULTS = Fatigue()

_FATIGUE = Table(
    "fatigue",
    {
        "scf": _n(
            "1.5",
            "the stress-concentration factor k_t of the connections, on every stress",
            required=False,
            default=_FATIGUE_DEFAULTS.scf,
            lower=1.0,
            lower_open=False,
        ),
        "log_a1": _n(
            "15.117",
            "log10 a of the S-N curve N = a S^-m (S in MPa) above the knee",
            required=False,
            default=_FATIGUE_DEFAULTS.log_a1,
            **POSITIVE,
        ),
        "m1": _n(
            "4",
            "the slope m above the knee",
            required=False,
            default=_FATIGUE_DEFAULTS.m1,
            **POSITIVE,
        ),
        "log_a2": _n(
            "17.146",
            "log10 a below the knee",
            required=False,
            default=_FATIGUE_DEFAULTS.log_a2,
            **POSITIVE,
        ),
        "m2": _n(
            "5",
            "the slope m below the knee",
            required=False,
            default=_FATIGUE_DEFAULTS.m2,
            **POSITIVE,
        ),
        "knee_cycles": _n(
            "1e7",
            "the cycles at the knee of the curve",
            required=False,
            default=_FATIGUE_DEFAULTS.knee_cycles,
            **POSITIVE,
        ),
        "curve": Field(
            "text",
            example="DNV-RP-C203 (2016) B1, in air",
            required=False,
            default=_FATIGUE_DEFAULTS.curve,
            description="the S-N curve's name (where it comes from)",
        ),
    },
    "The stresses' connection factor and the fatigue S-N curve (docs/lateral.md sections 6-7); "
    "defaults: k_t = 1 and DNV-RP-C203 (2016) curve B1 in air.",
    required=False,
)

#: The schema of a case file.
CASE_SCHEMA = Table(
    "",
    {
        "name": Field("text", example="ritto2009", description="the case name"),
        "description": Field(
            "text", example="...", required=False, default="", description="free text"
        ),
        "gravity": _q(
            "m/s^2",
            "9.81 m/s^2",
            "the acceleration of gravity g",
            required=False,
            default="9.81 m/s^2",
            **NON_NEGATIVE,
        ),
    },
    tables=(
        _MATERIAL,
        _SECTIONS,
        _BOREHOLE,
        _STABILIZERS,
        _FLUID,
        _BIT_ROCK,
        _CONTACT,
        _DAMPING,
        _OPERATING_POINT,
        _HOOK_LOAD,
        _BASIS,
        _EXCITATION,
        _MODEL,
        _TOP_DRIVE,
        _RIG,
        _FATIGUE,
    ),
)
