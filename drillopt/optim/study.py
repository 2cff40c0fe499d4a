"""The study of the robust setpoint optimisation: its validated data (docs/optimization.md).

A :class:`Study` states the problem of docs/optimization.md: the case, the three decision
variables and their bounds, the uncertainty of the hook load, the simulation window, the rule of
the expectation over W_0, the objective, the limits, the solver settings and the verification of
an optimum, every value in SI units. Study files are read, checked and written by
:mod:`drillopt.optim.studyfile` (:func:`~drillopt.optim.studyfile.load_study`); their format is
described in ``docs/reference/study-file.md`` and ``studies/robust_vs_nominal.toml`` documents
every field.

Order of the decisions. Everywhere (bounds, start point, the verification grid) the decisions
are in the order of the model's parameter vector p = (f_c, U_in, Omega, ...) of
:data:`drillopt.dynamics.system.PARAMETERS`: bit force (N), inlet velocity (m/s), rotary speed
(rad/s); see :data:`DECISIONS`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from drillopt.dynamics.system import PARAMETERS, DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.casefile import case_to_dict
from drillopt.io.schema import SchemaError
from drillopt.optim.limits import LIMIT_KINDS, PROBABILISTIC_FORMS
from drillopt.uq.inputs import UncertainInput
from drillopt.uq.laws import HookLoadBeta

if TYPE_CHECKING:
    from drillopt.reduced.critical import CriticalBitForce
    from drillopt.reduced.model import Model

__all__ = [
    "DECISIONS",
    "GAIN_DECISIONS",
    "FORMS",
    "LIMITS",
    "LIMIT_DEFAULTS",
    "RULES",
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
]

#: Names of the decision variables, in the order of the model's parameter vector
#: p = (f_c, U_in, Omega, ...) (:data:`drillopt.dynamics.system.PARAMETERS`).
DECISIONS: tuple[str, str, str] = (PARAMETERS[0], PARAMETERS[1], PARAMETERS[2])
#: The optional decisions: a controlled top drive's gains k_p (N m s/rad) and k_i (N m/rad),
#: after :data:`DECISIONS` in this order when a study frees them (docs/optimization.md).
GAIN_DECISIONS: tuple[str, str] = (PARAMETERS[4], PARAMETERS[5])

#: Names of the limits, in the order of :attr:`Study.limits`: the registered limit kinds.
LIMITS: tuple[str, ...] = tuple(LIMIT_KINDS)

#: Default of each limit when its table (or a field of it) is absent: (enabled, form, max),
#: as its kind declares them (:class:`drillopt.optim.limits.LimitFile`).
LIMIT_DEFAULTS: dict[str, tuple[bool, str, float]] = {
    k.name: (k.file.enabled, k.file.form, k.file.max) for k in LIMIT_KINDS.values()
}

#: The forms of a probabilistic limit (a deterministic one, the pump's, is ``"deterministic"``).
FORMS: tuple[str, str, str] = PROBABILISTIC_FORMS

#: The rules of the expectation over W_0 (:class:`ScenarioRule`).
RULES: tuple[str, str] = ("gauss", "sample")


class StudyError(SchemaError):
    """A study is invalid. ``problems`` lists every problem found, one string each.

    Parameters
    ----------
    problems : list of str
        Each ``field.path: got VALUE, expected WHAT``.
    source : str
        Where the study came from (file name or ``"<dict>"``).
    """

    subject = "study"


# The study
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Decision:
    """One decision variable of the optimisation.

    See docs/optimization.md "Decision variables and bounds".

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
        equality of two decisions: :func:`drillopt.optim.studyfile.save_study` writes every
        decision in SI as ``bit_force`` and ``flow`` velocities, which load back to the same
        values.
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
    top_drive : str or None
        ``"ideal"``, ``"soft"`` or ``"stiff"``: overrides the case's ``[top_drive]`` (the
        ``top_drive`` option of :class:`~drillopt.dynamics.system.DynamicsOptions`); None: the
        case's.
    """

    t_end: float
    window_start: float
    dt: float
    start: str
    perturbation: float
    top_drive: str | None = None

    def controlled(self, case: Case) -> bool:
        """Whether the scenarios' top drive is a controlled one (its gains enter the model)."""
        if self.top_drive is None:
            return bool(case.top_drive.controlled)
        return self.top_drive != "ideal"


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
    scf : float or None
        The stress-concentration factor k_t >= 1 of the ``von_mises`` and ``fatigue`` limits
        (1: the plain tube); None for the other limits.
    """

    name: str
    enabled: bool
    form: str
    max: float
    beta: float | None = None
    eps: float | None = None
    smoothing: float | None = None
    scf: float | None = None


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
    cobyqa_max_evaluations : int
        Evaluation cap of the derivative-free solver (>= 1).
    cobyqa_radius_start, cobyqa_radius_end : float
        Its initial and final trust-region radius in the scaled decisions, in ]0, 1],
        end < start.
    """

    ipopt_max_iter: int
    ipopt_tol: float
    scp_max_iter: int
    scp_trust_region: float
    scp_tol: float
    cobyqa_max_evaluations: int = 60
    cobyqa_radius_start: float = 0.1
    cobyqa_radius_end: float = 1e-2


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
    """A validated study of the robust setpoint optimisation.

    Build it with :func:`drillopt.optim.studyfile.load_study`, which also attaches the model of
    the case and its critical bit force, the ones it checked the study against, for the
    evaluation to reuse.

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
    top_drive_kp, top_drive_ki : Decision or None
        The controlled top drive's gains as decisions (``[decision.top_drive_kp]``,
        ``[decision.top_drive_ki]``; None: fixed at the case's tuning).
    inputs : tuple of UncertainInput
        Other uncertain inputs (the file's ``[[uncertain]]`` tables, :mod:`drillopt.uq.inputs`):
        scenario variables beside the hook load (:func:`drillopt.optim.rules.scenario_rule`).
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
    model : drillopt.reduced.model.Model or None
        The built model of ``case`` (:func:`drillopt.reduced.model.build_model`); not compared,
        not written to files. Shared by the studies loaded with an equal case: do not modify it.
    critical_bit_force : drillopt.reduced.critical.CriticalBitForce or None
        f_c,cr(U_i) of ``model`` (N of m/s) on [0, CRITICAL_FLOW_MARGIN inlet_velocity.upper], the
        function the upper bit-force bound was checked against; not compared, not written to files.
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
    model: Model | None = field(default=None, compare=False, repr=False)
    critical_bit_force: CriticalBitForce | None = field(default=None, compare=False, repr=False)
    top_drive_kp: Decision | None = None
    top_drive_ki: Decision | None = None
    inputs: tuple[UncertainInput, ...] = ()

    @property
    def decisions(self) -> tuple[Decision, ...]:
        """The decisions: bit force, inlet velocity, Omega (:data:`DECISIONS`), then the top
        drive's gains that are free (:data:`GAIN_DECISIONS`, in that order)."""
        gains = tuple(d for d in (self.top_drive_kp, self.top_drive_ki) if d is not None)
        return (self.bit_force, self.inlet_velocity, self.rotary_speed, *gains)

    @property
    def n_decisions(self) -> int:
        """3, or up to 5 with the top drive's gains free."""
        return len(self.decisions)

    def parameter_indices(self) -> tuple[int, ...]:
        """Where each decision sits in the model's parameter vector p
        (:data:`drillopt.dynamics.system.PARAMETERS`)."""
        return tuple(PARAMETERS.index(d.name) for d in self.decisions)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (N, m/s, rad/s, then N m s/rad and N m/rad for free gains), in
        the order of :attr:`decisions`."""
        return (
            np.array([d.lower for d in self.decisions], dtype=float),
            np.array([d.upper for d in self.decisions], dtype=float),
        )

    def start_point(self) -> np.ndarray:
        """The solvers' start point (SI), in the order of :attr:`decisions`."""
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
        if s.top_drive is not None:
            settings["top_drive"] = s.top_drive
        if any(u.parameter == "eccentricity" for u in self.inputs):
            settings["eccentricity_input"] = True  # the unbalance term reads e from p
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
            "inputs": [u.to_dict() for u in self.inputs],
        }
