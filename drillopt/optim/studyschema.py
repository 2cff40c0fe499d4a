"""The schema of the study files (:mod:`drillopt.io.schema`): every table and field of a study.

:func:`drillopt.optim.studyfile.load_study` reads a study against :data:`STUDY_SCHEMA`;
``docs/reference/study-file.md`` is generated from it (``docs/gen_reference.py``). The meaning
of the values is in docs/optimization.md; ``studies/robust_vs_nominal.toml`` is the shipped
study of the seed case.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from drillopt.dynamics.system import STARTS, TOP_DRIVE_CHOICES, DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.schema import NON_NEGATIVE, POSITIVE, Checker, Field, Table, show
from drillopt.optim.limits import LIMIT_KINDS, LimitKind
from drillopt.optim.study import RULES, Decision, Uncertainty
from drillopt.uq.laws import max_sigma

__all__ = ["STUDY_SCHEMA", "check_critical", "check_sigma"]


def _opt(kind: str, example: str, default: Any, description: str, **kw: Any) -> Field:
    """An optional field with a default."""
    return Field(
        kind, example=example, required=False, default=default, description=description, **kw
    )


def _bounds(
    name: str, what: str, start: str, description: str, required: bool = False, **kw: Any
) -> Table:
    """A decision table: lower and upper bounds and the start point of the solvers."""
    return Table(
        name,
        {
            "lower": Field("quantity", description=f"the lower bound of {what}", **kw),
            "upper": Field("quantity", description=f"the upper bound of {what}", **kw),
            "start": Field(
                "quantity",
                required=False,
                description=f"the start point of the solvers (default: {start}, clipped into "
                "the bounds)",
                **kw,
            ),
        },
        description,
        required=required,
    )


_FORCE = {"dimension": "N", **POSITIVE}
_DECISION = Table(
    "decision",
    description='The decision variables and their bounds (docs/optimization.md "Decision '
    'variables and bounds"), in SI in the order (bit force, inlet velocity, rotary speed).',
    tables=(
        _bounds(
            "bit_force",
            "the bit force f_c",
            "the case's bit force",
            "The nominal weight-on-bit f_c.",
            example="80 kN",
            noun="a bit force",
            note=", for example '80 kN'",
            **_FORCE,
        ),
        _bounds(
            "hook_load",
            "the mean hook load w_0",
            "w_2 minus the case's bit force",
            "The mean hook load w_0 = w_2 - f_c, instead of `[decision.bit_force]`; stored as the "
            "bit-force decision (its bounds swap).",
            example="998 kN",
            noun="a hook load",
            note=", for example '998 kN'",
            **_FORCE,
        ),
        _bounds(
            "flow",
            "the flow",
            "the case's inlet velocity",
            "The flow: inlet velocities U_i in the top section or flow rates Q, stored as "
            "U_i = Q / A_i of the top section.",
            required=True,
            dimension="m^3/s",
            example="500 gpm",
            also=(("m/s", "1.5 m/s"),),
            noun="a flow",
            note=", for example '1.5 m/s' (U_i) or '500 gpm' (Q)",
            **NON_NEGATIVE,
        ),
        _bounds(
            "rotary_speed",
            "the rotary speed Omega",
            "the case's rotary speed",
            "The top-drive speed Omega: a plain number is rpm.",
            required=True,
            dimension="rad/s",
            example="120 rpm",
            plain_unit="rpm",
            noun="a rotary speed",
            note=", for example 120 (rpm) or '120 rpm'",
            **POSITIVE,
        ),
        _bounds(
            "top_drive_kp",
            "the top drive's proportional gain k_p",
            "the case's k_p",
            "Optional: the controlled top drive's proportional gain k_p (N m s/rad) as a "
            "decision; without this table it stays at the case's tuning.",
            dimension="N*m*s",
            example="12 kN*m*s",
            noun="a proportional gain",
            note=", for example '12 kN*m*s' (N m s/rad)",
            **NON_NEGATIVE,
        ),
        _bounds(
            "top_drive_ki",
            "the top drive's integral gain k_i",
            "the case's k_i",
            "Optional: the controlled top drive's integral gain k_i (N m/rad) as a decision; "
            "without this table it stays at the case's tuning.",
            dimension="N*m",
            example="30 kN*m",
            noun="an integral gain",
            note=", for example '30 kN*m' (N m/rad)",
            **NON_NEGATIVE,
        ),
    ),
    rules=(
        "Exactly one of `[decision.bit_force]` and `[decision.hook_load]`; "
        "`[decision.flow]` and `[decision.rotary_speed]` are required.",
        "`[decision.top_drive_kp]` and `[decision.top_drive_ki]` (optional) need a case with "
        '`[top_drive] model = "controlled"`.',
        "lower < upper and lower <= start <= upper.",
        "The bounds keep the mean hook load w_0 = w_2 - f_c strictly inside ]w_1, w_2[ of the "
        "case (docs/model.md section 8): 0 < f_c < w_2 - w_1.",
        "The largest bit force is below the model's critical bit force f_c,cr(U_i) at the two "
        "flow bounds and their midpoint (docs/model.md section 5; about 103 kN for the seed).",
    ),
)

_UNCERTAINTY = Table(
    "uncertainty",
    {
        "sigma": Field(
            "quantity",
            "N",
            "5 kN",
            required=False,
            noun="a standard deviation",
            note=", for example '5 kN'",
            description="the standard deviation sigma of W_0, the same at every setpoint",
            **POSITIVE,
        ),
        "delta": Field(
            "number",
            example="0.005",
            required=False,
            noun="a dispersion",
            note=", for example 0.005",
            description="sigma / w_0: sigma = delta (w_2 - f_c) follows the setpoint",
            **POSITIVE,
        ),
    },
    "The random hook load W_0: a Beta law on ]w_1, w_2[ with mean w_0 = w_2 - f_c "
    "(docs/model.md section 8).",
    rules=(
        "Exactly one of sigma and delta.",
        "sigma keeps the Beta law valid (alpha, beta > 2) over the whole bit-force range.",
    ),
)

_SIMULATION = Table(
    "simulation",
    {
        "t_end": _opt("quantity", "20 s", "20 s", "the simulated time", dimension="s", **POSITIVE),
        "window_start": _opt(
            "quantity",
            "10 s",
            "10 s",
            "t_a: every per-scenario quantity is taken over [window_start, t_end]",
            dimension="s",
            **NON_NEGATIVE,
        ),
        "dt": _opt(
            "quantity",
            "2 ms",
            f"{DynamicsOptions().dt!r} s",
            "the time step",
            dimension="s",
            **POSITIVE,
        ),
        "start": _opt(
            "text",
            "steady",
            "steady",
            '"steady": the steady state of the setpoint plus a perturbation '
            '(docs/optimization.md "Start and window"), or "seed": no initial twist',
            choices=STARTS,
        ),
        "perturbation": _opt(
            "number",
            "0.01",
            0.01,
            "the bit-speed perturbation of the steady start, a fraction of Omega",
            lower=-1.0,
            upper=1.0,
        ),
        "top_drive": _opt(
            "text",
            "soft",
            None,
            "the top drive of every scenario, overriding the case's [top_drive] (as the CLI's "
            "--top-drive): ideal, soft or stiff (docs/model.md section 11); default: the case's",
            choices=TOP_DRIVE_CHOICES,
        ),
    },
    "Time integration and the window of every per-scenario quantity.",
    required=False,
    rules=(
        "window_start < t_end and dt < t_end - window_start.",
        'perturbation only with start = "steady".',
    ),
)

_SCENARIOS = Table(
    "scenarios",
    {
        "rule": _opt(
            "text",
            "gauss",
            "gauss",
            '"gauss": Gauss-Jacobi nodes of the Beta law; "sample": sample average with common '
            "random numbers",
            choices=RULES,
        ),
        "n": _opt("integer", "5", 5, "the number of nodes or draws", lower=1, lower_open=False),
        "seed": _opt(
            "integer", "1", 1, 'the seed of the draws of "sample"', lower=0, lower_open=False
        ),
    },
    'The expectation over W_0 (docs/optimization.md "Expectation over W_0").',
    required=False,
)

_OBJECTIVE = Table(
    "objective",
    {
        "risk_weight": _opt(
            "number", "0.0", 0.0, "lambda in max E[ROP] - lambda Std[ROP]", **NON_NEGATIVE
        )
    },
    'The objective (docs/optimization.md "Objective").',
    required=False,
)

_SOLVER = Table(
    "solver",
    {
        "ipopt_max_iter": _opt(
            "integer", "100", 100, "Ipopt's iteration cap", lower=1, lower_open=False
        ),
        "ipopt_tol": _opt("number", "1e-06", 1e-6, "Ipopt's convergence tolerance", **POSITIVE),
        "scp_max_iter": _opt(
            "integer", "50", 50, "the SCP iteration cap", lower=1, lower_open=False
        ),
        "scp_trust_region": _opt(
            "number",
            "0.2",
            0.2,
            "the initial SCP trust-region radius in the decisions scaled to [0, 1] by their bounds",
            lower=0.0,
            upper=1.0,
            upper_open=False,
        ),
        "scp_tol": _opt(
            "number", "0.0001", 1e-4, "the SCP step and improvement tolerance", **POSITIVE
        ),
        "cobyqa_max_evaluations": _opt(
            "integer",
            "60",
            60,
            "the derivative-free solver's evaluation cap",
            lower=1,
            lower_open=False,
        ),
        "cobyqa_radius_start": _opt(
            "number",
            "0.1",
            0.1,
            "the derivative-free solver's initial trust-region radius in the scaled decisions",
            lower=0.0,
            upper=1.0,
            upper_open=False,
        ),
        "cobyqa_radius_end": _opt(
            "number",
            "0.01",
            1e-2,
            "its final trust-region radius (below the initial one; finer is below the noise "
            "of a chaotic run's window means)",
            lower=0.0,
            upper=1.0,
            upper_open=False,
        ),
    },
    'The solvers (docs/optimization.md "Solvers").',
    required=False,
)

_VERIFICATION = Table(
    "verification",
    {
        "grid": _opt(
            "integers",
            "[5, 3, 5]",
            [5, 3, 5],
            "the points per decision of the coarse 3-D grid (bit force, flow, rotary speed)",
            lower=2,
            lower_open=False,
            length=3,
            note=" (points per decision: bit force, flow, rotary speed)",
        ),
        "slice": _opt(
            "integers",
            "[21, 21]",
            [21, 21],
            "the points of the finer 2-D slice (bit force, rotary speed) at the optimal flow",
            lower=2,
            lower_open=False,
            length=2,
            note=" (points of the slice: bit force, rotary speed)",
        ),
        "out_of_sample": _opt(
            "integer",
            "200",
            200,
            "the fresh Monte Carlo draws of the out-of-sample comparison",
            lower=1,
            lower_open=False,
        ),
        "out_of_sample_seed": _opt(
            "integer", "2", 2, "the seed of those draws", lower=0, lower_open=False
        ),
    },
    'The verification of an optimum (docs/optimization.md "Verification of an optimum").',
    required=False,
    rules=("out_of_sample_seed differs from scenarios.seed (the draws are fresh).",),
)


def _limit_table(kind: LimitKind) -> Table:
    """The ``[limits.NAME]`` table of a limit kind, from what the kind declares of its file."""
    f = kind.file
    spec = {"enabled": _opt("boolean", "true", f.enabled, "whether the optimiser imposes it")}
    rules: tuple[str, ...] = ()
    if kind.deterministic:
        spec["max"] = _opt(
            "quantity",
            f.max_example,
            f.max_example,
            f.max_description,
            dimension=f.max_dimension,
            **POSITIVE,
        )
    else:
        spec["form"] = _opt(
            "text",
            f.form,
            f.form,
            '"expectation": E[q] <= max; "cvar": CVaR_beta(q) <= max; "chance": P(q > max) <= eps',
            choices=f.forms,
            note=f.forms_note,
        )
        kw = {"upper": f.max_upper, "note": f.max_note} if f.max_upper is not None else {}
        if f.max_dimension is not None:  # a bound with a unit (the MSE's, Pa)
            spec["max"] = _opt(
                "quantity",
                f.max_example,
                f.max_example,
                f.max_description,
                dimension=f.max_dimension,
                **POSITIVE,
                **kw,
            )
        else:
            spec["max"] = _opt("number", repr(f.max), f.max, f.max_description, **POSITIVE, **kw)
        spec["beta"] = _opt("number", "0.9", 0.9, "the CVaR level", lower=0.0, upper=1.0)
        spec["eps"] = _opt(
            "number", "0.1", 0.1, "the probability of the chance constraint", lower=0.0, upper=1.0
        )
        rules = ('beta only with form = "cvar", eps only with form = "chance".',)
    if f.scf:
        spec["scf"] = _opt(
            "number",
            "1.0",
            1.0,
            "the stress-concentration factor k_t of the connections, on every stress "
            "(docs/lateral.md section 6); 1: the plain tube",
            lower=1.0,
            lower_open=False,
        )
    if f.smoothing_dimension is not None:
        smooth = (
            "the temperature of the smooth (log-sum-exp) max and min of the gradient-based solvers"
        )
        default = f"{kind.smoothing:g} {f.smoothing_dimension}"
        spec["smoothing"] = _opt(
            "quantity",
            default,
            default,
            f"{smooth}, {f.smoothing_of}",
            dimension=f.smoothing_dimension,
            **POSITIVE,
        )
    return Table(kind.name, spec, f.text, required=False, rules=rules)


_LIMITS = Table(
    "limits",
    description='The limits (docs/optimization.md "Limits"), each bounding a per-scenario '
    "quantity q by max.",
    required=False,
    tables=tuple(_limit_table(kind) for kind in LIMIT_KINDS.values()),
)

#: The schema of a study file.
STUDY_SCHEMA = Table(
    "",
    {
        "name": Field("text", example="robust_vs_nominal", description="the study name"),
        "description": _opt("text", "...", "", "free text"),
        "case": Field(
            "text",
            example="ritto2009",
            description="a built-in case name, a path to a case file (relative to the study "
            "file's directory, or to the working directory for a study given as a mapping) or "
            "an inline `[case]` table in the case-file schema",
        ),
    },
    tables=(
        _DECISION,
        _UNCERTAINTY,
        _SIMULATION,
        _SCENARIOS,
        _OBJECTIVE,
        _LIMITS,
        _SOLVER,
        _VERIFICATION,
    ),
)


# -- Rules against the case and its model -----------------------------------------------------


def _kn(value: float) -> str:
    return f"{value / 1e3:.8g} kN"


def _ms(value: float) -> str:
    return f"{value:.8g} m/s"


def check_sigma(
    ck: Checker, unc: Uncertainty, raw: Mapping[str, Any], bf: Decision, case: Case
) -> None:
    """sigma (or delta w_0) admissible for the Beta law over the whole bit-force range.

    max_sigma is log-concave in w_0 (the minimum of two log-concave functions, docs/model.md
    section 8), so over an interval its minimum is at an end: for a constant sigma the two ends
    of the bit-force range suffice. For delta the bound on delta is max_sigma(w_0) / w_0,
    checked at the ends and on 65 points between them.

    Parameters
    ----------
    ck : Checker
        Collects the problem (on ``uncertainty.sigma`` or ``uncertainty.delta``).
    unc : Uncertainty
        The study's sigma or delta.
    raw : mapping
        The raw ``[uncertainty]`` table, for the value shown.
    bf : Decision
        The bit-force decision (N).
    case : Case
        The study's case (its support ]w_1, w_2[).
    """
    w1, w2 = case.hook_load.minimum, case.hook_load.maximum
    ends = np.array([bf.lower, bf.upper])
    forces = ends if unc.sigma is not None else np.concatenate([ends, np.linspace(*ends, 65)])
    limits = [max_sigma(w1, w2, w2 - f) for f in forces]
    rng = f"[{_kn(bf.lower)}, {_kn(bf.upper)}]"
    if unc.sigma is not None:
        k = int(np.argmin(limits))
        smax, f = limits[k], forces[k]
        ck.below(
            "uncertainty.sigma",
            raw["sigma"],
            unc.sigma,
            smax,
            f"a standard deviation < {_kn(smax)} ({{}} N), the largest admissible sigma of the "
            "Beta law of the hook load (alpha, beta > 2, docs/model.md section 8) over the "
            f"bit-force range {rng}, reached at f_c = {_kn(f)} (w_0 = {_kn(w2 - f)})",
        )
        return
    ratios = [s / (w2 - f) for s, f in zip(limits, forces, strict=True)]
    k = int(np.argmin(ratios))
    f = forces[k]
    ck.below(
        "uncertainty.delta",
        raw["delta"],
        unc.delta,
        ratios[k],
        f"a dispersion < {{}} (sigma = delta w_0 < {_kn(limits[k])} at f_c = {_kn(f)}, "
        f"w_0 = {_kn(w2 - f)}), the largest admissible for the Beta law of the hook load (alpha, "
        f"beta > 2, docs/model.md section 8) over the bit-force range {rng}",
    )


def check_critical(
    ck: Checker,
    bf: Decision,
    flow: Decision,
    case: Case,
    critical_bit_force: Callable[[float], float],
    dec: Mapping[str, Any],
) -> None:
    """Check the largest bit force below min f_c,cr(U_i) over the flow bounds and midpoint.

    Parameters
    ----------
    ck : Checker
        Collects the problem, reported on the bound that gives the largest bit force
        (``decision.bit_force.upper`` or ``decision.hook_load.lower``).
    bf, flow : Decision
        The bit-force and flow decisions (SI).
    case : Case
        The study's case (its w_2 for a hook-load decision).
    critical_bit_force : callable
        f_c,cr(U_i) in N of the inlet velocity in m/s.
    dec : mapping
        The raw ``[decision]`` table, for the value shown.
    """
    if bf.given_as == "hook_load":
        path, raw = "decision.hook_load.lower", dec["hook_load"]["lower"]
    else:
        path, raw = "decision.bit_force.upper", dec["bit_force"]["upper"]
    speeds = (flow.lower, 0.5 * (flow.lower + flow.upper), flow.upper)
    values = []
    for u in speeds:
        try:
            f_cr = float(critical_bit_force(u))
        except ValueError as exc:
            ck.add(path, show(raw), f"a critical bit force f_c,cr(U_i = {_ms(u)}) ({exc})")
            return
        if not math.isfinite(f_cr) and f_cr != math.inf:
            ck.add(path, show(raw), f"a finite critical bit force at U_i = {_ms(u)}, not {f_cr}")
            return
        values.append(f_cr)
    k = int(np.argmin(values))
    f_min = values[k]
    if bf.upper < f_min:
        return
    reason = (
        f"the smallest critical bit force f_c,cr(U_i) of the model over the flow bounds "
        f"(at U_i = {_ms(speeds[k])}); above it the string is buckled and its reduced model is "
        "not valid (docs/model.md section 5)"
    )
    if bf.given_as == "hook_load":
        w2 = case.hook_load.maximum
        ck.add(
            path,
            show(raw),
            f"a hook load > w_2 - f_c,cr = {_kn(w2 - f_min)}, so that the bit force "
            f"f_c = w_2 - w_0 (here up to {_kn(bf.upper)}) stays below {_kn(f_min)}, {reason}",
        )
    else:
        ck.add(path, show(raw), f"a bit force < {_kn(f_min)} (got {_kn(bf.upper)}), {reason}")
