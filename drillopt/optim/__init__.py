"""Robust setpoint optimisation (docs/optimization.md).

The per-scenario quantities (:mod:`~drillopt.optim.quantities`) over the scenarios of the hook
load (:mod:`~drillopt.optim.rules`), evaluated with their gradients
(:mod:`~drillopt.optim.problem`); the registries of the limits (:mod:`~drillopt.optim.limits`)
and of the risk measures (:mod:`~drillopt.optim.risk`), paired into the objective and rows of
:mod:`~drillopt.optim.formulation`; the two solvers (:mod:`~drillopt.optim.ipopt`,
:mod:`~drillopt.optim.scp`); optimisation, verification and comparison
(:mod:`~drillopt.optim.run`) and their figures (:mod:`~drillopt.optim.plots`). A study
(:mod:`~drillopt.optim.study`) is read from its file by :mod:`~drillopt.optim.studyfile` against
the schema of :mod:`~drillopt.optim.studyschema`.
"""

from drillopt.optim.formulation import REPORT_TOL, ROP_SCALE, Formulation, Term, pair
from drillopt.optim.ipopt import FEASIBILITY_TOL, SUCCESS, SolveResult, solve_ipopt
from drillopt.optim.limits import (
    BUCKLING,
    HOLE_CLEANING,
    LIMIT_KINDS,
    PUMP,
    STICK_SLIP,
    LimitArrays,
    LimitKind,
    cuttings_concentration,
    limit_kind,
    register_limit,
)
from drillopt.optim.plots import plot_convergence, plot_histograms, plot_map, write_figures
from drillopt.optim.problem import (
    CRITICAL_FLOW_MARGIN,
    Evaluation,
    ScenarioEvaluator,
    study_critical_bit_force,
    study_model,
)
from drillopt.optim.quantities import (
    QUANTITIES,
    SMOOTH,
    Window,
    jacobian_function,
    quantity_function,
)
from drillopt.optim.risk import (
    CHANCE,
    CHANCE_WIDTH,
    CVAR,
    DETERMINISTIC,
    EXPECTATION,
    RISK_MEASURES,
    RiskMeasure,
    Row,
    cvar,
    register_risk_measure,
    risk_measure,
    value_at_risk,
)
from drillopt.optim.rules import (
    ScenarioSet,
    common_uniforms,
    gauss_scenarios,
    nominal_scenarios,
    sample_scenarios,
    scenario_rule,
)
from drillopt.optim.run import (
    SOLVERS,
    compare,
    grid_verification,
    optimize,
    out_of_sample,
    setpoint_dict,
)
from drillopt.optim.scp import HESSIANS, SOLVER_ORDER, solve_scp
from drillopt.optim.study import (
    DECISIONS,
    FORMS,
    LIMIT_DEFAULTS,
    LIMITS,
    RULES,
    Decision,
    Limit,
    Objective,
    ScenarioRule,
    SimulationSettings,
    SolverSettings,
    Study,
    StudyError,
    Uncertainty,
    Verification,
)
from drillopt.optim.studyfile import load_study, save_study, study_to_dict
from drillopt.optim.studyschema import STUDY_SCHEMA

__all__ = [
    "DECISIONS",
    "FORMS",
    "LIMIT_DEFAULTS",
    "LIMITS",
    "RULES",
    "Decision",
    "Limit",
    "Objective",
    "ScenarioRule",
    "SimulationSettings",
    "SolverSettings",
    "Study",
    "StudyError",
    "Uncertainty",
    "Verification",
    "load_study",
    "save_study",
    "study_to_dict",
    "STUDY_SCHEMA",
    "BUCKLING",
    "CHANCE",
    "CHANCE_WIDTH",
    "CRITICAL_FLOW_MARGIN",
    "CVAR",
    "DETERMINISTIC",
    "EXPECTATION",
    "FEASIBILITY_TOL",
    "HESSIANS",
    "HOLE_CLEANING",
    "LIMIT_KINDS",
    "PUMP",
    "QUANTITIES",
    "REPORT_TOL",
    "RISK_MEASURES",
    "ROP_SCALE",
    "SMOOTH",
    "SOLVERS",
    "SOLVER_ORDER",
    "STICK_SLIP",
    "SUCCESS",
    "Evaluation",
    "Formulation",
    "LimitArrays",
    "LimitKind",
    "RiskMeasure",
    "Row",
    "ScenarioEvaluator",
    "ScenarioSet",
    "SolveResult",
    "Term",
    "Window",
    "common_uniforms",
    "compare",
    "cuttings_concentration",
    "cvar",
    "gauss_scenarios",
    "grid_verification",
    "jacobian_function",
    "limit_kind",
    "nominal_scenarios",
    "optimize",
    "out_of_sample",
    "pair",
    "plot_convergence",
    "plot_histograms",
    "plot_map",
    "quantity_function",
    "register_limit",
    "register_risk_measure",
    "risk_measure",
    "sample_scenarios",
    "scenario_rule",
    "setpoint_dict",
    "solve_ipopt",
    "solve_scp",
    "study_critical_bit_force",
    "study_model",
    "value_at_risk",
    "write_figures",
]
