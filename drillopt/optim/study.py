"""Study files of the robust setpoint optimisation (TOML, validated on load).

A study file states the problem of docs/optimization.md: the case, the three decision variables and
their bounds, the uncertainty of the hook load, the simulation window, the rule of the
expectation over W_0, the objective, the limits, the solver settings and the verification of
an optimum. Quantities are strings with units (``"80 kN"``, ``"120 rpm"``, ``"500 gpm"``),
dimensionless values plain numbers. :func:`load_study` converts them to SI with
:mod:`drillopt.io.units`, checks every field (and the bounds against the case) and builds a
:class:`Study`; every problem found is reported at once in a single :class:`StudyError`, one
line per problem, in the form ``field.path: got VALUE, expected WHAT`` (as
:class:`drillopt.io.casefile.CaseError`). :func:`save_study` writes a study back with SI strings so
that it loads back to an equal study. ``studies/robust_vs_nominal.toml`` is the shipped study
of the seed case and documents every field.

Schema (defaults in parentheses; ``[decision]`` and ``[uncertainty]`` have no defaults):

- ``name`` (required), ``description`` (``""``): text.
- ``case`` (required): a built-in case name (:func:`drillopt.io.casefile.builtin_cases`), a path to
  a case file (a relative path is relative to the study file's directory, or to the working
  directory for a study given as a mapping) or an inline table in the case-file schema. Its
  problems are reported under ``case``.
- ``[decision.bit_force]`` or ``[decision.hook_load]`` (exactly one): ``lower``, ``upper``
  (forces) and ``start`` (default: the case's operating point, clipped into the bounds). A hook
  load decision gives the mean hook load w_0 and is stored as the bit-force decision
  f_c = w_2 - w_0 (its bounds swap). Both must keep w_0 strictly inside ]w_1, w_2[ of the case
  (docs/model.md section 8), i.e. 0 < f_c < w_2 - w_1.
- ``[decision.rotary_speed]``: Omega, a plain number is rpm, else an angular speed; > 0.
- ``[decision.flow]``: an inlet velocity U_i (``"1.5 m/s"``) or a flow rate Q (``"500 gpm"``),
  stored as U_i = Q / A_i of the top section (as ``drillopt simulate --flow``); >= 0.
- ``[uncertainty]``: exactly one of ``sigma`` (the standard deviation of W_0, a force) and
  ``delta`` (sigma = delta w_0, so sigma follows the setpoint; at the start point it is
  delta (w_2 - f_c,start)). sigma must keep the Beta law valid (alpha, beta > 2, docs/model.md
  section 8) over the whole bit-force range.
- ``[simulation]``: ``t_end`` (20 s), ``window_start`` (10 s; 0 <= window_start < t_end),
  ``dt`` (the default of :class:`drillopt.dynamics.system.DynamicsOptions`, 2 ms;
  < t_end - window_start), ``start`` (``"steady"`` or ``"seed"``; ``"steady"``, as
  docs/optimization.md "Start and window" asks), ``perturbation`` (0.01, the steady start's
  bit-speed perturbation as a fraction of Omega, in ]-1, 1[; only with ``start = "steady"``).
- ``[scenarios]``: ``rule`` (``"gauss"``: Gauss-Jacobi nodes of the Beta law, or ``"sample"``:
  sample average with common random numbers), ``n`` (5, nodes or draws, >= 1), ``seed`` (1,
  >= 0, used by ``"sample"``, stored in any case).
- ``[objective]``: ``risk_weight`` (0, >= 0): maximise E[ROP] - risk_weight Std[ROP].
- ``[limits.stick_slip]``, ``[limits.buckling]``, ``[limits.hole_cleaning]``,
  ``[limits.pump]``: see :class:`Limit` and :data:`LIMIT_DEFAULTS`. ``beta`` is only allowed
  with ``form = "cvar"`` and ``eps`` only with ``form = "chance"``; buckling takes only
  ``"cvar"`` or ``"chance"`` (docs/optimization.md "Limits").
- ``[solver]``: ``ipopt_max_iter`` (100), ``ipopt_tol`` (1e-6), ``scp_max_iter`` (50),
  ``scp_trust_region`` (0.2, in ]0, 1], in the decisions scaled to [0, 1] by their bounds),
  ``scp_tol`` (1e-4).
- ``[verification]``: ``grid`` ([5, 3, 5], points per decision in the order of
  :data:`DECISIONS`, each >= 2), ``slice`` ([21, 21], bit force x rotary speed at the optimal
  flow, each >= 2), ``out_of_sample`` (200, >= 1; docs/optimization.md asks for >= 200 draws, which
  the shipped study uses), ``out_of_sample_seed`` (2, >= 0, different from ``scenarios.seed``).

Order of the decisions. Everywhere in this module (bounds, start point, the verification grid)
the decisions are in the order of the model's parameter vector p = (f_c, U_in, Omega, ...) of
:data:`drillopt.dynamics.system.PARAMETERS`: bit force (N), inlet velocity (m/s), rotary speed
(rad/s); see :data:`DECISIONS`.

Critical bit force. The reduced model of the dynamics is built on the prestressed straight
string and is not valid for a buckled one, so the dynamics refuse a bit force above the model's
critical bit force f_c,cr(U_i) (docs/model.md section 5, about 103 kN for the seed case: 103.26 kN
at U_i = 0.5 m/s, 102.95 kN at 3 m/s). :func:`load_study` checks the upper bit-force bound
against it when it is given the function ``critical_bit_force`` (f_c,cr in N of U_i in m/s).
The optimiser itself keeps the dynamic weight-on-bit below f_c,cr through the buckling limit.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on python 3.10 only
    import tomli as tomllib

from drillopt.dynamics.system import PARAMETERS, DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.casefile import (  # the case files' message helpers, shared
    _ABSENT,
    CaseError,
    _fmt,
    _in_bounds,
    _join,
    _show,
    builtin_cases,
    case_to_dict,
    dumps_toml,
    load_case,
)
from drillopt.io.units import UnitError, describe_dimension, parse_quantity, to_unit
from drillopt.uq.laws import HookLoadBeta, max_sigma

__all__ = [
    "DECISIONS",
    "LIMITS",
    "LIMIT_DEFAULTS",
    "StudyError",
    "Decision",
    "Uncertainty",
    "SimulationSettings",
    "ScenarioRule",
    "Objective",
    "Limit",
    "SolverSettings",
    "Verification",
    "Study",
    "load_study",
    "study_to_dict",
    "save_study",
]

#: Names of the decision variables, in the order of the model's parameter vector
#: p = (f_c, U_in, Omega, ...) (:data:`drillopt.dynamics.system.PARAMETERS`).
DECISIONS: tuple[str, str, str] = (PARAMETERS[0], PARAMETERS[1], PARAMETERS[2])

#: Names of the limits, in the order of :attr:`Study.limits`.
LIMITS: tuple[str, str, str, str] = ("stick_slip", "buckling", "hole_cleaning", "pump")

#: Default of each limit when its table (or a field of it) is absent: (enabled, form, max).
LIMIT_DEFAULTS: dict[str, tuple[bool, str, float]] = {
    "stick_slip": (True, "cvar", 0.5),
    "buckling": (True, "cvar", 1.0),
    "hole_cleaning": (True, "expectation", 0.04),
    "pump": (False, "deterministic", 20e6),
}

_FORMS = ("expectation", "cvar", "chance")
_SI_UNITS = {"bit_force": "N", "inlet_velocity": "m/s", "rotary_speed": "rad/s"}
_FILE_KEYS = {"bit_force": "bit_force", "inlet_velocity": "flow", "rotary_speed": "rotary_speed"}


class StudyError(ValueError):
    """A study is invalid. ``problems`` lists every problem found, one string each.

    Parameters
    ----------
    problems : list of str
        Each ``field.path: got VALUE, expected WHAT``.
    source : str
        Where the study came from (file name or ``"<dict>"``).
    """

    def __init__(self, problems: list[str], source: str = "<dict>") -> None:
        self.problems = list(problems)
        self.source = source
        n = len(self.problems)
        head = f"invalid study {source} ({n} problem{'s' if n != 1 else ''}):"
        super().__init__("\n  ".join([head, *self.problems]))


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Decision:
    """One decision variable of the optimisation (docs/optimization.md "Decision variables").

    Attributes
    ----------
    name : str
        ``"bit_force"`` (f_c), ``"inlet_velocity"`` (U_i, the file's ``[decision.flow]``) or
        ``"rotary_speed"`` (Omega): the name of the model parameter (:data:`DECISIONS`).
    lower, upper : float
        Bounds in SI (N, m/s or rad/s), ``lower < upper``.
    start : float
        Start point of the solvers in SI, in ``[lower, upper]``.
    unit_label : str
        The SI unit of ``lower``, ``upper`` and ``start``: ``"N"``, ``"m/s"`` or ``"rad/s"``.
    given_as : str
        How the study file gave it, for reports: ``"bit_force"`` or ``"hook_load"`` (w_0, converted
        to f_c = w_2 - w_0) for the bit force, ``"inlet_velocity"`` or ``"flow_rate"`` (some value
        given as a flow rate Q = U_i A_i) for the flow, ``"rotary_speed"``. Not part of the
        equality of two decisions: :func:`save_study` writes every decision in SI as ``bit_force``
        and ``flow`` velocities, which load back to the same values.
    """

    name: str
    lower: float
    upper: float
    start: float
    unit_label: str
    given_as: str = field(default="", compare=False)

    def scale(self, value: float | np.ndarray) -> float | np.ndarray:
        """The value scaled to [0, 1] by the bounds: (value - lower) / (upper - lower)."""
        return (value - self.lower) / (self.upper - self.lower)

    def unscale(self, scaled: float | np.ndarray) -> float | np.ndarray:
        """Inverse of :meth:`scale`: lower + scaled (upper - lower)."""
        return self.lower + scaled * (self.upper - self.lower)


@dataclass(frozen=True)
class Uncertainty:
    """Dispersion of the hook load W_0 (docs/model.md section 8). Exactly one field is not None.

    Attributes
    ----------
    sigma : float or None
        Standard deviation of W_0 (N), the same at every setpoint.
    delta : float or None
        Dispersion sigma / w_0 (-): sigma = delta w_0 = delta (w_2 - f_c) follows the setpoint.
    """

    sigma: float | None = None
    delta: float | None = None


@dataclass(frozen=True)
class SimulationSettings:
    """Time integration and the window of the per-scenario quantities (docs/optimization.md).

    Attributes
    ----------
    t_end : float
        Simulated time of every scenario (s).
    window_start : float
        t_a (s): every per-scenario quantity (ROP, stick-slip severity, WOBmax, ...) is taken
        over the window [window_start, t_end]; 0 <= window_start < t_end.
    dt : float
        Time step (s), < t_end - window_start.
    start : str
        ``"steady"`` (the steady state of the setpoint plus a perturbation, docs/optimization.md
        "Start and window") or ``"seed"`` (the seed's start, no initial twist).
    perturbation : float
        Bit-speed perturbation of the steady start, a fraction of Omega (``steady_perturbation``
        of :class:`drillopt.dynamics.system.DynamicsOptions`).
    """

    t_end: float
    window_start: float
    dt: float
    start: str
    perturbation: float


@dataclass(frozen=True)
class ScenarioRule:
    """How the expectation over W_0 is computed (docs/optimization.md "Expectation over W_0").

    Attributes
    ----------
    rule : str
        ``"gauss"``: the n-point Gauss-Jacobi rule of the Beta law
        (:meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes`); ``"sample"``: the sample
        average over n draws with common random numbers.
    n : int
        Number of nodes or draws, >= 1.
    seed : int
        Seed of the draws of ``"sample"`` (>= 0); stored for ``"gauss"`` too.
    """

    rule: str
    n: int
    seed: int


@dataclass(frozen=True)
class Objective:
    """The objective max E[ROP] - risk_weight Std[ROP] (docs/optimization.md "Objective").

    Attributes
    ----------
    risk_weight : float
        lambda >= 0 (0: the expected rate of penetration alone).
    """

    risk_weight: float


@dataclass(frozen=True)
class Limit:
    """One limit of the optimisation (docs/optimization.md "Limits").

    The per-scenario quantity of each limit, bounded by ``max``:

    - ``stick_slip``: the severity (max - min bit speed) / (2 Omega) over the window (-).
    - ``buckling``: WOBmax / f_c,cr(U_i), the largest dynamic weight-on-bit over the window
      relative to the model's critical bit force (-).
    - ``hole_cleaning``: the cuttings concentration ROP A_bit / (ROP A_bit + Q),
      A_bit = pi D_ch^2 / 4 (-), in ]0, 1[.
    - ``pump``: the pump pressure from the model's pressure relations (Pa), deterministic.

    Attributes
    ----------
    name : str
        One of :data:`LIMITS`.
    enabled : bool
        Whether the optimiser imposes it.
    form : str
        ``"expectation"`` (E[q] <= max), ``"cvar"`` (CVaR_beta(q) <= max) or ``"chance"``
        (P(q > max) <= eps); ``"deterministic"`` for the pump.
    max : float
        The bound (-, or Pa for the pump), > 0.
    beta : float or None
        CVaR level in ]0, 1[ for ``form = "cvar"``, else None.
    eps : float or None
        Probability in ]0, 1[ for ``form = "chance"``, else None.
    smoothing : float or None
        Temperature of the smooth (log-sum-exp) max and min used by the gradient-based
        solvers: of the bit speed (rad/s) for stick-slip, of the weight-on-bit (N) for buckling;
        None for the other limits. Reports always show the exact quantity.
    """

    name: str
    enabled: bool
    form: str
    max: float
    beta: float | None = None
    eps: float | None = None
    smoothing: float | None = None


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the two solvers (docs/optimization.md "Solvers").

    Attributes
    ----------
    ipopt_max_iter : int
        Iteration cap of Ipopt (>= 1).
    ipopt_tol : float
        Ipopt's convergence tolerance (> 0).
    scp_max_iter : int
        Iteration cap of the sequential convex programming (>= 1).
    scp_trust_region : float
        Initial trust-region radius of the SCP in the scaled decisions (each scaled to [0, 1]
        by its bounds, :meth:`Decision.scale`), in ]0, 1].
    scp_tol : float
        Step and improvement tolerance of the SCP (> 0).
    """

    ipopt_max_iter: int
    ipopt_tol: float
    scp_max_iter: int
    scp_trust_region: float
    scp_tol: float


@dataclass(frozen=True)
class Verification:
    """Verification of an optimum (docs/optimization.md "Verification of an optimum").

    Attributes
    ----------
    grid : tuple of 3 int
        Points per decision of the coarse 3-D grid, in the order of :data:`DECISIONS` (bit
        force, inlet velocity, rotary speed), each >= 2.
    slice : tuple of 2 int
        Points of the finer 2-D slice (bit force, rotary speed) at the optimal flow, each >= 2.
    out_of_sample : int
        Fresh Monte Carlo draws of the out-of-sample comparison (>= 1; docs/optimization.md asks for
        >= 200, as the shipped study uses).
    out_of_sample_seed : int
        Seed of those draws (>= 0), different from the scenarios' seed.
    """

    grid: tuple[int, int, int]
    slice: tuple[int, int]
    out_of_sample: int
    out_of_sample_seed: int

    @property
    def grid_points(self) -> dict[str, int]:
        """``grid`` by decision name (:data:`DECISIONS`)."""
        return dict(zip(DECISIONS, self.grid, strict=True))


@dataclass(frozen=True)
class Study:
    """A validated study of the robust setpoint optimisation. Build it with :func:`load_study`.

    Every value is in SI units (N, m/s, rad/s, s, Pa).

    Attributes
    ----------
    name : str
        Study name.
    description : str
        Free text.
    case : drillopt.io.case.Case
        The loaded case (string, hole, fluid, bit, hook-load support ]w_1, w_2[).
    bit_force, inlet_velocity, rotary_speed : Decision
        The decisions (:attr:`decisions` gives them in the model's order).
    uncertainty : Uncertainty
        sigma or delta of the hook load.
    simulation : SimulationSettings
        Time integration, start and window.
    scenarios : ScenarioRule
        Rule of the expectation over W_0.
    objective : Objective
        The risk weight of the objective.
    limits : tuple of Limit
        All four limits (enabled or not), in the order of :data:`LIMITS`.
    solver : SolverSettings
        Ipopt and SCP settings.
    verification : Verification
        Grid search and out-of-sample settings.
    source : str
        Where the study came from (file name or ``"<dict>"``); not compared.
    toml_text : str or None
        The text of the study file (for a mapping, its TOML rendering when possible); not
        compared.
    """

    name: str
    description: str
    case: Case
    bit_force: Decision
    inlet_velocity: Decision
    rotary_speed: Decision
    uncertainty: Uncertainty
    simulation: SimulationSettings
    scenarios: ScenarioRule
    objective: Objective
    limits: tuple[Limit, ...]
    solver: SolverSettings
    verification: Verification
    source: str = field(default="<dict>", compare=False)
    toml_text: str | None = field(default=None, compare=False, repr=False)

    @property
    def decisions(self) -> tuple[Decision, Decision, Decision]:
        """The decisions in the order of :data:`DECISIONS` (bit force, inlet velocity, Omega)."""
        return (self.bit_force, self.inlet_velocity, self.rotary_speed)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (N, m/s, rad/s), each of shape (3,), order :data:`DECISIONS`."""
        return (
            np.array([d.lower for d in self.decisions], dtype=float),
            np.array([d.upper for d in self.decisions], dtype=float),
        )

    def start_point(self) -> np.ndarray:
        """The solvers' start point (N, m/s, rad/s), shape (3,), order :data:`DECISIONS`."""
        return np.array([d.start for d in self.decisions], dtype=float)

    @property
    def window(self) -> tuple[float, float]:
        """The window (window_start, t_end) of every per-scenario quantity (s)."""
        return (self.simulation.window_start, self.simulation.t_end)

    def sigma_at(self, bit_force: float) -> float:
        """Standard deviation of W_0 at a bit force (N).

        Parameters
        ----------
        bit_force : float
            f_c (N); the mean hook load is w_0 = w_2 - f_c.

        Returns
        -------
        float
            The study's sigma, or delta (w_2 - f_c) for a study given with delta.
        """
        if self.uncertainty.sigma is not None:
            return self.uncertainty.sigma
        return self.uncertainty.delta * (self.case.hook_load.maximum - bit_force)

    def hook_load_law(self, bit_force: float | None = None) -> HookLoadBeta:
        """The Beta law of W_0 at a bit force (docs/model.md section 8).

        Parameters
        ----------
        bit_force : float, optional
            f_c (N); the start point's by default.

        Returns
        -------
        HookLoadBeta
            Mean w_0 = w_2 - f_c, standard deviation :meth:`sigma_at` ``(f_c)``.
        """
        f_c = self.bit_force.start if bit_force is None else float(bit_force)
        return HookLoadBeta.from_case(self.case, sigma=self.sigma_at(f_c), bit_force=f_c)

    def dynamics_options(self, **overrides: Any) -> DynamicsOptions:
        """The options of every scenario's simulation.

        Parameters
        ----------
        **overrides
            Other fields of :class:`drillopt.dynamics.system.DynamicsOptions` (``method``,
            ``tol``, ...).

        Returns
        -------
        DynamicsOptions
            With the study's ``dt``, ``t_end``, ``start`` and ``steady_perturbation``.
        """
        s = self.simulation
        settings: dict[str, Any] = {
            "dt": s.dt,
            "t_end": s.t_end,
            "start": s.start,
            "steady_perturbation": s.perturbation,
        }
        settings.update(overrides)
        return DynamicsOptions(**settings)

    def limit(self, name: str) -> Limit:
        """The limit called ``name`` (one of :data:`LIMITS`)."""
        for lim in self.limits:
            if lim.name == name:
                return lim
        raise KeyError(f"limit: got {name!r}, expected one of {', '.join(LIMITS)}")

    def enabled_limits(self) -> tuple[Limit, ...]:
        """The enabled limits, in the order of :data:`LIMITS`."""
        return tuple(lim for lim in self.limits if lim.enabled)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-friendly data (str, float, int, bool, None, lists), every value in SI.

        Returns
        -------
        dict
            ``name``, ``description``, ``source``, ``case``
            (:func:`drillopt.io.casefile.case_to_dict`), ``decisions`` (name -> lower, upper,
            start, unit, given_as, in the order of
            :data:`DECISIONS`), ``uncertainty``, ``simulation``, ``scenarios``, ``objective``,
            ``limits`` (name -> fields), ``solver`` and ``verification``.
        """

        def plain(obj: Any) -> dict[str, Any]:
            out = dataclasses.asdict(obj)
            return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "case": case_to_dict(self.case),
            "decisions": {
                d.name: {
                    "lower": d.lower,
                    "upper": d.upper,
                    "start": d.start,
                    "unit": d.unit_label,
                    "given_as": d.given_as,
                }
                for d in self.decisions
            },
            "uncertainty": plain(self.uncertainty),
            "simulation": plain(self.simulation),
            "scenarios": plain(self.scenarios),
            "objective": plain(self.objective),
            "limits": {lim.name: plain(lim) for lim in self.limits},
            "solver": plain(self.solver),
            "verification": plain(self.verification),
        }


# --------------------------------------------------------------------------------------------
# Schema of the simple tables
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Field:
    """One leaf field of the study schema.

    ``kind`` is ``"quantity"`` (string with a unit, converted to ``dimension``), ``"number"``
    (plain number), ``"integer"``, ``"integers"`` (a list of ``length`` integers), ``"bool"``,
    ``"text"`` or ``"choice"`` (one of ``choices``). ``default`` is a raw (file) value used when
    the field is absent; None makes the field required.
    """

    kind: str
    dimension: str = "dimensionless"
    example: str = ""
    lower: float | None = None
    lower_open: bool = True
    upper: float | None = None
    upper_open: bool = True
    choices: tuple[str, ...] = ()
    length: int = 0
    default: Any = None
    note: str = ""


def _fraction(default: float) -> _Field:
    return _Field("number", example=repr(default), lower=0.0, upper=1.0, default=default)


_SIMULATION: dict[str, _Field] = {
    "t_end": _Field("quantity", "s", "20 s", lower=0.0, default="20 s"),
    "window_start": _Field("quantity", "s", "10 s", lower=0.0, lower_open=False, default="10 s"),
    "dt": _Field("quantity", "s", "2 ms", lower=0.0, default=f"{DynamicsOptions().dt!r} s"),
    "start": _Field("choice", example="'steady'", choices=("steady", "seed"), default="steady"),
    "perturbation": _Field("number", example="0.01", lower=-1.0, upper=1.0, default=0.01),
}
_SCENARIOS: dict[str, _Field] = {
    "rule": _Field("choice", example="'gauss'", choices=("gauss", "sample"), default="gauss"),
    "n": _Field("integer", example="5", lower=1, lower_open=False, default=5),
    "seed": _Field("integer", example="1", lower=0, lower_open=False, default=1),
}
_OBJECTIVE: dict[str, _Field] = {
    "risk_weight": _Field("number", example="0.0", lower=0.0, lower_open=False, default=0.0),
}
_SOLVER: dict[str, _Field] = {
    "ipopt_max_iter": _Field("integer", example="100", lower=1, lower_open=False, default=100),
    "ipopt_tol": _Field("number", example="1e-06", lower=0.0, default=1e-6),
    "scp_max_iter": _Field("integer", example="50", lower=1, lower_open=False, default=50),
    "scp_trust_region": _Field(
        "number", example="0.2", lower=0.0, upper=1.0, upper_open=False, default=0.2
    ),
    "scp_tol": _Field("number", example="0.0001", lower=0.0, default=1e-4),
}
_VERIFICATION: dict[str, _Field] = {
    "grid": _Field(
        "integers",
        example="[5, 3, 5]",
        lower=2,
        lower_open=False,
        length=3,
        default=[5, 3, 5],
        note=" (points per decision: bit force, flow, rotary speed)",
    ),
    "slice": _Field(
        "integers",
        example="[21, 21]",
        lower=2,
        lower_open=False,
        length=2,
        default=[21, 21],
        note=" (points of the slice: bit force, rotary speed)",
    ),
    "out_of_sample": _Field("integer", example="200", lower=1, lower_open=False, default=200),
    "out_of_sample_seed": _Field("integer", example="2", lower=0, lower_open=False, default=2),
}


def _limit_spec(name: str) -> dict[str, _Field]:
    enabled, form, max_default = LIMIT_DEFAULTS[name]
    spec: dict[str, _Field] = {"enabled": _Field("bool", example="true", default=enabled)}
    if name == "pump":
        spec["max"] = _Field("quantity", "Pa", "20 MPa", lower=0.0, default="20 MPa")
        return spec
    forms = ("cvar", "chance") if name == "buckling" else _FORMS
    note = ""
    if name == "buckling":
        note = " (docs/optimization.md: buckling as a CVaR or chance constraint)"
    spec["form"] = _Field("choice", example=repr(form), choices=forms, default=form, note=note)
    if name == "hole_cleaning":
        spec["max"] = _Field(
            "number",
            example="0.04",
            lower=0.0,
            upper=1.0,
            default=max_default,
            note=" (a cuttings concentration)",
        )
    else:
        spec["max"] = _Field("number", example=repr(max_default), lower=0.0, default=max_default)
    spec["beta"] = _fraction(0.9)
    spec["eps"] = _fraction(0.1)
    if name == "stick_slip":
        spec["smoothing"] = _Field("quantity", "rad/s", "0.1 rad/s", lower=0.0, default="0.1 rad/s")
    elif name == "buckling":
        spec["smoothing"] = _Field("quantity", "N", "100 N", lower=0.0, default="100 N")
    return spec


_LIMITS: dict[str, dict[str, _Field]] = {name: _limit_spec(name) for name in LIMITS}

_TOP_FIELDS = ("name", "description", "case")
_TOP_TABLES = (
    "decision",
    "uncertainty",
    "simulation",
    "scenarios",
    "objective",
    "limits",
    "solver",
    "verification",
)
_DECISION_TABLES = ("bit_force", "hook_load", "rotary_speed", "flow")
_BOUND_FIELDS = ("lower", "upper", "start")


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _kn(value: float) -> str:
    return f"{value / 1e3:.8g} kN"


def _rpm(value: float) -> str:
    return f"{to_unit(value, 'rad/s', 'rpm'):.8g} rpm"


def _ms(value: float) -> str:
    return f"{value:.8g} m/s"


def _bound_text(f: _Field) -> str:
    unit = f" {f.dimension}" if f.kind == "quantity" else ""
    word = "an integer" if f.kind in ("integer", "integers") else "a value"
    if f.lower is not None and f.upper is not None:
        lo = "]" if f.lower_open else "["
        hi = "[" if f.upper_open else "]"
        return f"{word} in {lo}{f.lower:g}, {f.upper:g}{hi}{unit}"
    parts = []
    if f.lower is not None:
        parts.append(f"{'>' if f.lower_open else '>='} {f.lower:g}{unit}")
    if f.upper is not None:
        parts.append(f"{'<' if f.upper_open else '<='} {f.upper:g}{unit}")
    return f"{word} {' and '.join(parts)}" if parts else word


def _choices_text(choices: tuple[str, ...]) -> str:
    quoted = [repr(c) for c in choices]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + f" or {quoted[-1]}"


def _what(f: _Field) -> str:
    """What a field holds, for the message of a missing field."""
    if f.kind == "quantity":
        what = f"a quantity with {describe_dimension(f.dimension)}, for example {f.example!r}"
    elif f.kind == "text":
        what = f"a string, for example {f.example!r}"
    else:
        what = f"a value, for example {f.example}"
    return what


class _Checker:
    """Collects every problem of a study while building it."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, path: str, got: str, expected: str) -> None:
        self.problems.append(f"{path}: got {got}, expected {expected}")

    # -- containers ------------------------------------------------------------------------

    def table(self, data: Any, path: str, known: tuple[str, ...]) -> Mapping[str, Any] | None:
        """Check that ``data`` is a table and report its unknown fields and tables."""
        if not isinstance(data, Mapping):
            self.add(path, _show(data), f"a table [{path}]")
            return None
        for key in data:
            if key in known:
                continue
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            sub = _join(path, str(key))
            value = data[key]
            got = (
                f"an unknown table [{sub}]"
                if isinstance(value, Mapping)
                else f"an unknown field {str(key)!r} = {_show(value)}"
            )
            self.add(sub, got, f"one of {', '.join(known)}{hint}")
        return data

    def fields(self, data: Mapping[str, Any], path: str, spec: dict[str, _Field]) -> dict[str, Any]:
        """Parse the fields of ``spec``, defaults for absent ones; a bad value gives None."""
        out: dict[str, Any] = {}
        for name, f in spec.items():
            p = _join(path, name)
            if name in data:
                out[name] = self.leaf(data[name], p, f)
            elif f.default is None:
                self.add(p, "nothing (missing field)", _what(f))
                out[name] = None
            else:
                out[name] = self.leaf(f.default, p, f)
        return out

    # -- leaves ----------------------------------------------------------------------------

    def leaf(self, raw: Any, path: str, f: _Field) -> Any:
        if f.kind == "text":
            if not isinstance(raw, str):
                self.add(path, _show(raw), f"a string, for example {f.example!r}")
                return None
            return raw
        if f.kind == "bool":
            if not isinstance(raw, bool):
                self.add(path, _show(raw), "a boolean, true or false (no quotes)")
                return None
            return raw
        if f.kind == "choice":
            if not isinstance(raw, str) or raw not in f.choices:
                self.add(path, _show(raw), f"one of {_choices_text(f.choices)}{f.note}")
                return None
            return raw
        if f.kind == "integer":
            return self.integer(raw, path, f)
        if f.kind == "integers":
            if not isinstance(raw, (list, tuple)) or len(raw) != f.length:
                self.add(
                    path,
                    _show(raw),
                    f"a list of {f.length} integers >= {f.lower:g}{f.note}, for example "
                    f"{f.example}",
                )
                return None
            items = [self.integer(x, f"{path}[{i}]", f) for i, x in enumerate(raw)]
            return None if any(x is None for x in items) else tuple(items)
        if f.kind == "number":
            if isinstance(raw, bool) or not isinstance(raw, Real):
                what = f"a plain number (no unit, no quotes), for example {f.example}"
                self.add(path, _show(raw), what)
                return None
            value = float(raw)
            if not math.isfinite(value):
                self.add(path, _show(raw), f"a finite number, for example {f.example}")
                return None
        else:
            try:
                value = parse_quantity(raw, f.dimension, path, example=f.example)
            except UnitError as exc:
                self.problems.append(str(exc))
                return None
        if not _in_bounds(f, value):
            self.add(path, _show(raw), _bound_text(f) + f.note)
            return None
        return value

    def integer(self, raw: Any, path: str, f: _Field) -> int | None:
        if isinstance(raw, bool) or not isinstance(raw, int):
            self.add(
                path, _show(raw), f"an integer (no quotes, no decimals), for example {f.example}"
            )
            return None
        if not _in_bounds(f, raw):
            self.add(path, _show(raw), _bound_text(f) + f.note)
            return None
        return raw

    # -- decision values ---------------------------------------------------------------------

    def force(self, raw: Any, path: str, what: str, example: str = "80 kN") -> float | None:
        """A force (N) > 0."""
        try:
            value = parse_quantity(raw, "N", path, example=example)
        except UnitError as exc:
            self.problems.append(str(exc))
            return None
        if not value > 0.0:
            self.add(path, _show(raw), f"{what} > 0 N, for example {example!r}")
            return None
        return value

    def rotary_speed(self, raw: Any, path: str) -> float | None:
        """Omega (rad/s) > 0; a plain number (or a string holding only a number) is rpm."""
        try:
            if isinstance(raw, Real) and not isinstance(raw, bool):
                value = parse_quantity(f"{raw!r} rpm", "rad/s", path, example="120 rpm")
            elif isinstance(raw, str) and _is_number(raw):
                value = parse_quantity(f"{raw} rpm", "rad/s", path, example="120 rpm")
            else:
                value = parse_quantity(raw, "rad/s", path, example="120 rpm")
        except UnitError as exc:
            self.problems.append(str(exc))
            return None
        if not value > 0.0:
            self.add(path, _show(raw), "a rotary speed > 0, for example 120 (rpm) or '120 rpm'")
            return None
        return value

    def flow(self, raw: Any, path: str) -> tuple[float, bool] | None:
        """A flow rate (m3/s) or an inlet velocity (m/s) >= 0, and whether it is a flow rate."""
        try:
            value, is_rate = parse_quantity(raw, "m^3/s", path, example="500 gpm"), True
        except UnitError as err_flow:
            try:
                value, is_rate = parse_quantity(raw, "m/s", path, example="1.5 m/s"), False
            except UnitError:
                self.problems.append(
                    f"{err_flow}; or an inlet velocity (units of m/s), for example '1.5 m/s'"
                )
                return None
        if not value >= 0.0:
            self.add(path, _show(raw), "a flow >= 0, for example '1.5 m/s' (U_i) or '500 gpm' (Q)")
            return None
        return value, is_rate


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _ok(values: Mapping[str, Any]) -> bool:
    return all(v is not None for v in values.values())


def _load_case(ck: _Checker, raw: Any, base: Path) -> Case | None:
    """The study's case; its problems are reported under ``case``."""
    names = builtin_cases()
    expected = (
        f"a built-in case name ({', '.join(names)}), a path to a case file (relative to the "
        f"study's directory {str(base)!r}) or an inline table [case]"
    )
    if isinstance(raw, Mapping):
        try:
            return load_case(raw)
        except CaseError as exc:
            ck.problems.extend(f"case.{p}" for p in exc.problems)
            return None
    if not isinstance(raw, str) or not raw:
        ck.add("case", _show(raw), expected)
        return None
    path = Path(raw)
    if not path.is_absolute():
        path = base / path
    if path.is_file():
        try:
            return load_case(path)
        except CaseError as exc:
            ck.problems.extend(f"case.{p} (in the case file {str(path)!r})" for p in exc.problems)
            return None
    if raw in names:
        try:
            return load_case(raw)
        except CaseError as exc:  # pragma: no cover - the built-in cases are valid
            ck.problems.extend(f"case.{p}" for p in exc.problems)
            return None
    close = difflib.get_close_matches(raw, names, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    ck.add("case", _show(raw), f"{expected}; no such file or built-in case{hint}")
    return None


def _bounds_table(
    ck: _Checker, raw: Any, path: str, parse: Callable[[Any, str], Any], example: str
) -> tuple[dict[str, Any], Mapping[str, Any]] | None:
    """Parse lower, upper and start (optional) of a decision table; None if not a table.

    Returns the parsed values (None when bad, ``_ABSENT`` for an absent start) and the table.
    """
    table = ck.table(raw, path, _BOUND_FIELDS)
    if table is None:
        return None
    values: dict[str, Any] = {}
    for key in _BOUND_FIELDS:
        p = f"{path}.{key}"
        if key in table:
            values[key] = parse(table[key], p)
        elif key == "start":
            values[key] = _ABSENT
        else:
            ck.add(
                p, "nothing (missing field)", f"the {key} bound of {path}, for example {example}"
            )
            values[key] = None
    return values, table


def _check_order(
    ck: _Checker,
    values: dict[str, Any],
    table: Mapping[str, Any],
    path: str,
    show: Callable[[float], str],
) -> bool:
    """lower < upper and lower <= start <= upper, in the units of the file's values."""
    lo, hi, start = values["lower"], values["upper"], values["start"]
    if lo is None or hi is None:
        return False
    if not lo < hi:
        ck.add(
            f"{path}.lower",
            _show(table["lower"]),
            f"a value < {path}.upper = {show(hi)} (got {show(lo)})",
        )
        return False
    if start is not None and start is not _ABSENT and not lo <= start <= hi:
        ck.add(
            f"{path}.start",
            _show(table["start"]),
            f"a value in [{path}.lower, {path}.upper] = [{show(lo)}, {show(hi)}] "
            f"(got {show(start)})",
        )
        return False
    return start is not None


def _clip(value: float, lo: float, hi: float) -> float:
    return min(max(float(value), lo), hi)


def _force_parser(ck: _Checker, key: str) -> Callable[[Any, str], float | None]:
    """The parser of the bounds of [decision.bit_force] or [decision.hook_load]."""
    if key == "bit_force":
        return lambda raw, path: ck.force(raw, path, "a bit force", "80 kN")
    return lambda raw, path: ck.force(raw, path, "a hook load", "998 kN")


def _force_decision(ck: _Checker, dec: Mapping[str, Any], case: Case | None) -> Decision | None:
    """[decision.bit_force] or [decision.hook_load], as the bit-force decision."""
    has_bf, has_hl = "bit_force" in dec, "hook_load" in dec
    if has_bf and has_hl:
        ck.add(
            "decision.hook_load",
            "a table [decision.hook_load] as well as [decision.bit_force]",
            "exactly one of them (the bit force f_c, or the mean hook load w_0 = w_2 - f_c)",
        )
        for key in ("bit_force", "hook_load"):  # report the problems of both tables too
            example = "'80 kN'" if key == "bit_force" else "'998 kN'"
            _bounds_table(ck, dec[key], f"decision.{key}", _force_parser(ck, key), example)
        return None
    if not (has_bf or has_hl):
        ck.add(
            "decision.bit_force",
            "nothing (missing table)",
            "exactly one of [decision.bit_force] (the bit force f_c, for example lower = "
            "'40 kN', upper = '100 kN') and [decision.hook_load] (the mean hook load "
            "w_0 = w_2 - f_c)",
        )
        return None
    key = "bit_force" if has_bf else "hook_load"
    path = f"decision.{key}"
    example = "'80 kN'" if has_bf else "'998 kN'"
    parsed = _bounds_table(ck, dec[key], path, _force_parser(ck, key), example)
    if parsed is None:
        return None
    values, table = parsed
    ok = True
    if case is not None:
        w1, w2 = case.hook_load.minimum, case.hook_load.maximum
        for name in _BOUND_FIELDS:
            v = values[name]
            if v is None or v is _ABSENT:
                continue
            if has_bf and not v < w2 - w1:
                ck.add(
                    f"{path}.{name}",
                    _show(table[name]),
                    f"a bit force < w_2 - w_1 = {_kn(w2 - w1)} so that the mean hook load "
                    f"w_0 = w_2 - f_c stays inside ]w_1, w_2[ = ]{_kn(w1)}, {_kn(w2)}[ of the "
                    "case (docs/model.md section 8)",
                )
                ok = False
            elif has_hl and not w1 < v < w2:
                ck.add(
                    f"{path}.{name}",
                    _show(table[name]),
                    f"a hook load inside ]w_1, w_2[ = ]{_kn(w1)}, {_kn(w2)}[ of the case "
                    "(docs/model.md section 8)",
                )
                ok = False
    ok = _check_order(ck, values, table, path, _kn) and ok
    if not ok or case is None:
        return None
    w2 = case.hook_load.maximum
    if has_bf:
        lo, hi, start = values["lower"], values["upper"], values["start"]
    else:  # f_c = w_2 - w_0: the bounds swap
        lo, hi = w2 - values["upper"], w2 - values["lower"]
        start = values["start"] if values["start"] is _ABSENT else w2 - values["start"]
    if start is _ABSENT:
        start = _clip(case.operating_point.bit_force, lo, hi)
    return Decision("bit_force", lo, hi, start, "N", given_as=key)


def _speed_decision(ck: _Checker, dec: Mapping[str, Any], case: Case | None) -> Decision | None:
    path = "decision.rotary_speed"
    if "rotary_speed" not in dec:
        ck.add(
            path,
            "nothing (missing table)",
            f"a table [{path}] with lower and upper (and optionally start), for example "
            "lower = '60 rpm', upper = '200 rpm'",
        )
        return None
    parsed = _bounds_table(ck, dec["rotary_speed"], path, ck.rotary_speed, "'120 rpm'")
    if parsed is None:
        return None
    values, table = parsed
    if not _check_order(ck, values, table, path, _rpm) or case is None:
        return None
    lo, hi, start = values["lower"], values["upper"], values["start"]
    if start is _ABSENT:
        start = _clip(case.operating_point.rotary_speed, lo, hi)
    return Decision("rotary_speed", lo, hi, start, "rad/s", given_as="rotary_speed")


def _flow_decision(ck: _Checker, dec: Mapping[str, Any], case: Case | None) -> Decision | None:
    path = "decision.flow"
    if "flow" not in dec:
        ck.add(
            path,
            "nothing (missing table)",
            f"a table [{path}] with lower and upper (and optionally start), inlet velocities "
            "or flow rates, for example lower = '0.5 m/s', upper = '3 m/s'",
        )
        return None
    parsed = _bounds_table(ck, dec["flow"], path, ck.flow, "'1.5 m/s'")
    if parsed is None:
        return None
    raw_values, table = parsed
    if case is None:
        return None
    area = case.sections[0].inner_area
    values: dict[str, Any] = {}
    any_rate = False
    for name, v in raw_values.items():
        if v is None or v is _ABSENT:
            values[name] = v
        else:
            value, is_rate = v
            any_rate = any_rate or is_rate
            values[name] = value / area if is_rate else value  # U_i = Q / A_i
    if not _check_order(ck, values, table, path, _ms):
        return None
    lo, hi, start = values["lower"], values["upper"], values["start"]
    if start is _ABSENT:
        start = _clip(case.fluid.inlet_velocity, lo, hi)
    given_as = "flow_rate" if any_rate else "inlet_velocity"
    return Decision("inlet_velocity", lo, hi, start, "m/s", given_as=given_as)


def _uncertainty(ck: _Checker, raw: Any) -> Uncertainty | None:
    path = "uncertainty"
    table = ck.table(raw, path, ("sigma", "delta"))
    if table is None:
        return None
    if ("sigma" in table) == ("delta" in table):
        got = (
            f"both sigma = {_show(table['sigma'])} and delta = {_show(table['delta'])}"
            if "sigma" in table
            else "nothing (missing field)"
        )
        ck.add(
            "uncertainty.sigma",
            got,
            "exactly one of uncertainty.sigma (the standard deviation of the hook load, for "
            "example '5 kN') and uncertainty.delta (sigma / w_0, for example 0.005)",
        )
        return None
    if "sigma" in table:
        sigma = ck.force(table["sigma"], "uncertainty.sigma", "a standard deviation", "5 kN")
        return None if sigma is None else Uncertainty(sigma=sigma)
    delta = ck.leaf(table["delta"], "uncertainty.delta", _Field("number", example="0.005"))
    if delta is None:
        return None
    if not delta > 0.0:
        ck.add("uncertainty.delta", _show(table["delta"]), "a dispersion > 0, for example 0.005")
        return None
    return Uncertainty(delta=delta)


def _check_sigma(ck: _Checker, unc: Uncertainty, raw: Mapping[str, Any], bf: Decision, case: Case):
    """sigma (or delta w_0) admissible for the Beta law over the whole bit-force range.

    max_sigma is log-concave in w_0 (the minimum of two log-concave functions, docs/model.md section
    8), so over an interval its minimum is at an end: for a constant sigma the two ends of the
    bit-force range suffice. For delta the bound on delta is max_sigma(w_0) / w_0, checked at
    the ends and on 65 points between them.
    """
    w1, w2 = case.hook_load.minimum, case.hook_load.maximum
    ends = np.array([bf.lower, bf.upper])
    forces = ends if unc.sigma is not None else np.concatenate([ends, np.linspace(*ends, 65)])
    limits = [max_sigma(w1, w2, w2 - f) for f in forces]
    rng = f"[{_kn(bf.lower)}, {_kn(bf.upper)}]"
    if unc.sigma is not None:
        k = int(np.argmin(limits))
        smax = limits[k]
        if not unc.sigma < smax:
            f = forces[k]
            ck.add(
                "uncertainty.sigma",
                _show(raw["sigma"]),
                f"a standard deviation < {_kn(smax)} ({_fmt(smax)} N), the largest admissible "
                f"sigma of the Beta law of the hook load (alpha, beta > 2, docs/model.md "
                f"section 8) over the bit-force range {rng}, reached at f_c = {_kn(f)} "
                f"(w_0 = {_kn(w2 - f)})",
            )
        return
    ratios = [s / (w2 - f) for s, f in zip(limits, forces, strict=True)]
    k = int(np.argmin(ratios))
    dmax = ratios[k]
    if not unc.delta < dmax:
        f = forces[k]
        ck.add(
            "uncertainty.delta",
            _show(raw["delta"]),
            f"a dispersion < {_fmt(dmax)} (sigma = delta w_0 < {_kn(limits[k])} at f_c = "
            f"{_kn(f)}, w_0 = {_kn(w2 - f)}), the largest admissible for the Beta law of the hook "
            f"load (alpha, beta > 2, docs/model.md section 8) over the bit-force range {rng}",
        )


def _check_critical(
    ck: _Checker,
    bf: Decision,
    flow: Decision,
    case: Case,
    critical_bit_force: Callable[[float], float],
    dec: Mapping[str, Any],
) -> None:
    """The bit-force upper bound below min f_c,cr(U_i) over the flow bounds (and midpoint)."""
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
            ck.add(path, _show(raw), f"a critical bit force f_c,cr(U_i = {_ms(u)}) ({exc})")
            return
        if not math.isfinite(f_cr) and f_cr != math.inf:
            ck.add(path, _show(raw), f"a finite critical bit force at U_i = {_ms(u)}, not {f_cr}")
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
            _show(raw),
            f"a hook load > w_2 - f_c,cr = {_kn(w2 - f_min)}, so that the bit force "
            f"f_c = w_2 - w_0 (here up to {_kn(bf.upper)}) stays below {_kn(f_min)}, {reason}",
        )
    else:
        ck.add(path, _show(raw), f"a bit force < {_kn(f_min)} (got {_kn(bf.upper)}), {reason}")


def _limits(ck: _Checker, raw: Any) -> tuple[Limit, ...] | None:
    table = ck.table(raw, "limits", LIMITS) if raw is not _ABSENT else {}
    if table is None:
        return None
    out: list[Limit] = []
    for name in LIMITS:
        path = f"limits.{name}"
        spec = _LIMITS[name]
        sub = ck.table(table[name], path, tuple(spec)) if name in table else {}
        if sub is None:
            continue
        v = ck.fields(sub, path, spec)
        form = v.get("form", "deterministic")
        if form is not None:
            for key, used_by in (("beta", "cvar"), ("eps", "chance")):
                if key not in spec:
                    continue
                if form != used_by:
                    if key in sub:
                        ck.add(
                            f"{path}.{key}",
                            _show(sub[key]),
                            f"no {key}: {key} is only used by form = {used_by!r} "
                            f"({path}.form is {form!r})",
                        )
                    v[key] = _ABSENT
        if not _ok(v):
            continue
        out.append(
            Limit(
                name=name,
                enabled=v["enabled"],
                form=form,
                max=v["max"],
                beta=None if v.get("beta", _ABSENT) is _ABSENT else v["beta"],
                eps=None if v.get("eps", _ABSENT) is _ABSENT else v["eps"],
                smoothing=v.get("smoothing"),
            )
        )
    return tuple(out) if len(out) == len(LIMITS) else None


def _simple(ck: _Checker, top: Mapping[str, Any], name: str, spec: dict[str, _Field]):
    """Fields of an optional table whose every field has a default; None if bad."""
    table = ck.table(top[name], name, tuple(spec)) if name in top else {}
    if table is None:
        return None, {}
    return ck.fields(table, name, spec), table


def _build(
    data: Any,
    source: str,
    base: Path,
    text: str | None,
    critical_bit_force: Callable[[float], float] | None,
) -> Study:
    if not isinstance(data, Mapping):
        raise StudyError([f"study: got {_show(data)}, expected a table (a TOML document)"], source)
    ck = _Checker()
    top = ck.table(data, "", (*_TOP_FIELDS, *_TOP_TABLES))
    assert top is not None

    head = ck.fields(
        top,
        "",
        {
            "name": _Field("text", example="robust_vs_nominal"),
            "description": _Field("text", example="...", default=""),
        },
    )
    case: Case | None = None
    if "case" in top:
        case = _load_case(ck, top["case"], base)
    else:
        ck.add(
            "case",
            "nothing (missing field)",
            f"a built-in case name ({', '.join(builtin_cases())}) or a path to a case file, "
            "for example case = 'ritto2009'",
        )

    # Decisions.
    bf = flow = speed = None
    if "decision" not in top:
        ck.add(
            "decision",
            "nothing (missing table)",
            "a table [decision] with [decision.bit_force] (or [decision.hook_load]), "
            "[decision.rotary_speed] and [decision.flow]",
        )
        dec: Mapping[str, Any] | None = None
    else:
        dec = ck.table(top["decision"], "decision", _DECISION_TABLES)
    if dec is not None:
        bf = _force_decision(ck, dec, case)
        speed = _speed_decision(ck, dec, case)
        flow = _flow_decision(ck, dec, case)

    # Uncertainty.
    unc: Uncertainty | None = None
    if "uncertainty" not in top:
        ck.add(
            "uncertainty",
            "nothing (missing table)",
            "a table [uncertainty] with sigma (for example '5 kN') or delta (for example 0.005)",
        )
    else:
        unc = _uncertainty(ck, top["uncertainty"])
    if unc is not None and bf is not None and case is not None:
        _check_sigma(ck, unc, top["uncertainty"], bf, case)
    if critical_bit_force is not None and bf is not None and flow is not None and dec is not None:
        _check_critical(ck, bf, flow, case, critical_bit_force, dec)

    # Simulation.
    sim, sim_table = _simple(ck, top, "simulation", _SIMULATION)
    if sim is not None:
        t_end, t_a, dt = sim["t_end"], sim["window_start"], sim["dt"]
        if t_end is not None and t_a is not None and not t_a < t_end:
            ck.add(
                "simulation.window_start",
                _show(sim_table.get("window_start", _SIMULATION["window_start"].default)),
                f"a time < simulation.t_end = {_fmt(t_end)} s (the window [window_start, t_end] "
                "must not be empty)",
            )
            sim["window_start"] = None
        elif t_end is not None and t_a is not None and dt is not None and not dt < t_end - t_a:
            ck.add(
                "simulation.dt",
                _show(sim_table.get("dt", _SIMULATION["dt"].default)),
                f"a time step < t_end - window_start = {_fmt(t_end - t_a)} s (the window must "
                "hold several steps)",
            )
            sim["dt"] = None
        if sim["start"] == "seed" and "perturbation" in sim_table:
            ck.add(
                "simulation.perturbation",
                _show(sim_table["perturbation"]),
                "no perturbation: it is only used by start = 'steady' (simulation.start is 'seed')",
            )
            sim["perturbation"] = None

    scen, _ = _simple(ck, top, "scenarios", _SCENARIOS)
    obj, _ = _simple(ck, top, "objective", _OBJECTIVE)
    limits = _limits(ck, top.get("limits", _ABSENT))
    solver, _ = _simple(ck, top, "solver", _SOLVER)
    ver, ver_table = _simple(ck, top, "verification", _VERIFICATION)
    if ver is not None and scen is not None:
        seed, oos = scen["seed"], ver["out_of_sample_seed"]
        if seed is not None and oos is not None and seed == oos:
            ck.add(
                "verification.out_of_sample_seed",
                _show(ver_table.get("out_of_sample_seed", oos)),
                f"a seed different from scenarios.seed = {seed} (the out-of-sample draws must be "
                "fresh)",
            )
            ver["out_of_sample_seed"] = None

    if ck.problems:
        raise StudyError(ck.problems, source)
    assert case is not None and bf is not None and flow is not None and speed is not None
    assert unc is not None and limits is not None
    assert sim is not None and scen is not None and obj is not None
    assert solver is not None and ver is not None
    return Study(
        name=head["name"],
        description=head["description"],
        case=case,
        bit_force=bf,
        inlet_velocity=flow,
        rotary_speed=speed,
        uncertainty=unc,
        simulation=SimulationSettings(**sim),
        scenarios=ScenarioRule(**scen),
        objective=Objective(**obj),
        limits=limits,
        solver=SolverSettings(**solver),
        verification=Verification(**ver),
        source=source,
        toml_text=text,
    )


# --------------------------------------------------------------------------------------------
# Loading and writing
# --------------------------------------------------------------------------------------------


def load_study(
    study: str | os.PathLike[str] | Mapping[str, Any],
    critical_bit_force: Callable[[float], float] | None = None,
) -> Study:
    """Load and validate a study.

    Parameters
    ----------
    study : str, path-like or mapping
        A path to a TOML study file, or an already-parsed TOML mapping (a relative case path
        in it is then relative to the working directory).
    critical_bit_force : callable, optional
        f_c,cr(U_i): the model's critical bit force (N) as a function of the inlet velocity
        (m/s). When given, the upper bit-force bound must be below its smallest value at the
        two flow bounds and their midpoint: the dynamics refuse a bit force above f_c,cr (the
        reduced model of a buckled string is not valid; about 103 kN for the seed case).

    Returns
    -------
    Study
        The study, every value in SI units.

    Raises
    ------
    StudyError
        If the file cannot be read or any value is invalid. ``problems`` lists every problem as
        ``field.path: got VALUE, expected WHAT``.
    """
    if isinstance(study, Mapping):
        try:
            text: str | None = dumps_toml(study)
        except TypeError:
            text = None
        return _build(study, "<dict>", Path.cwd(), text, critical_bit_force)
    if isinstance(study, (str, os.PathLike)):
        path = Path(study)
        if not path.is_file():
            raise StudyError(
                [f"study: got {str(study)!r}, expected a path to an existing study file (TOML)"],
                str(study),
            )
        text = path.read_text(encoding="utf-8")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise StudyError(
                [f"file: got invalid TOML, expected a TOML document ({exc})"], str(path)
            ) from exc
        return _build(data, str(path), path.parent, text, critical_bit_force)
    raise StudyError(
        [f"study: got {_show(study)}, expected a path to a TOML study file or a mapping"],
        "<unknown>",
    )


def _si(value: float, unit: str) -> str:
    return f"{float(value)!r} {unit}"


def _case_entry(case: Case) -> str | dict[str, Any]:
    """The built-in name of a case equal to a built-in one, else the case as a table."""
    if case.name in builtin_cases() and load_case(case.name) == case:
        return case.name
    return case_to_dict(case)


def study_to_dict(study: Study) -> dict[str, Any]:
    """A study as a TOML-able mapping in the study-file schema, quantities as SI strings.

    The bit force is written as ``[decision.bit_force]`` (N) and the flow as inlet velocities
    (m/s), whatever the file gave; a case equal to a built-in case is written by its name, any
    other case inline as a ``[case]`` table. Floats are written with ``repr``, so
    :func:`load_study` on the result gives back an equal study.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    dict
        Mapping in the study-file schema.
    """

    def bounds(d: Decision) -> dict[str, str]:
        return {k: _si(getattr(d, k), d.unit_label) for k in _BOUND_FIELDS}

    sim = study.simulation
    simulation: dict[str, Any] = {
        "t_end": _si(sim.t_end, "s"),
        "window_start": _si(sim.window_start, "s"),
        "dt": _si(sim.dt, "s"),
        "start": sim.start,
    }
    if sim.start == "steady":
        simulation["perturbation"] = float(sim.perturbation)
    unc = study.uncertainty
    uncertainty = (
        {"sigma": _si(unc.sigma, "N")} if unc.sigma is not None else {"delta": float(unc.delta)}
    )
    limits: dict[str, Any] = {}
    for lim in study.limits:
        entry: dict[str, Any] = {"enabled": bool(lim.enabled)}
        if lim.name == "pump":
            entry["max"] = _si(lim.max, "Pa")
        else:
            entry["form"] = lim.form
            entry["max"] = float(lim.max)
            if lim.beta is not None:
                entry["beta"] = float(lim.beta)
            if lim.eps is not None:
                entry["eps"] = float(lim.eps)
            if lim.smoothing is not None:
                unit = "rad/s" if lim.name == "stick_slip" else "N"
                entry["smoothing"] = _si(lim.smoothing, unit)
        limits[lim.name] = entry
    ver = study.verification
    return {
        "name": study.name,
        "description": study.description,
        "case": _case_entry(study.case),
        "decision": {_FILE_KEYS[d.name]: bounds(d) for d in study.decisions},
        "uncertainty": uncertainty,
        "simulation": simulation,
        "scenarios": dataclasses.asdict(study.scenarios),
        "objective": {"risk_weight": float(study.objective.risk_weight)},
        "limits": limits,
        "solver": dataclasses.asdict(study.solver),
        "verification": {
            "grid": list(ver.grid),
            "slice": list(ver.slice),
            "out_of_sample": ver.out_of_sample,
            "out_of_sample_seed": ver.out_of_sample_seed,
        },
    }


def save_study(study: Study, path: str | os.PathLike[str]) -> Path:
    """Write a study to a TOML file with SI strings (see :func:`study_to_dict`).

    Parameters
    ----------
    study : Study
        The study.
    path : str or path-like
        File to write (overwritten).

    Returns
    -------
    Path
        The path written; :func:`load_study` on it gives a study equal to ``study``.
    """
    path = Path(path)
    header = (
        f"# drillopt study {study.name!r}, written by drillopt.optim.study.save_study.\n"
        "# All quantities are in SI units; see studies/robust_vs_nominal.toml for the meaning.\n"
    )
    path.write_text(header + dumps_toml(study_to_dict(study)), encoding="utf-8")
    return path
