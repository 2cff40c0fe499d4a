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

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "formulation": [
            "REPORT_TOL",
            "ROP_SCALE",
            "Formulation",
            "Term",
            "pair",
        ],
        "ipopt": [
            "FEASIBILITY_TOL",
            "SUCCESS",
            "SolveResult",
            "solve_ipopt",
        ],
        "limitfile": [
            "PROBABILISTIC_FORMS",
            "LimitFile",
        ],
        "limits": [
            "BUCKLING",
            "FATIGUE",
            "HOLE_CLEANING",
            "LIMIT_KINDS",
            "PUMP",
            "STICK_SLIP",
            "LimitArrays",
            "LimitKind",
            "cuttings_concentration",
            "limit_kind",
            "register_limit",
        ],
        "plots": [
            "plot_convergence",
            "plot_histograms",
            "plot_map",
            "write_figures",
        ],
        "report": [
            "compare_table",
        ],
        "problem": [
            "Evaluation",
            "ScenarioEvaluator",
            "fatigue_runner",
            "study_critical_bit_force",
            "study_model",
        ],
        "parallel": [
            "ScenarioPool",
            "ScenarioSpec",
        ],
        "quantities": [
            "QUANTITIES",
            "SMOOTH",
            "Window",
            "jacobian_function",
            "quantity_function",
            "sensitivity_function",
        ],
        "sensitivity": [
            "tangent_step",
        ],
        "risk": [
            "CHANCE",
            "CHANCE_WIDTH",
            "CVAR",
            "DETERMINISTIC",
            "EXPECTATION",
            "RISK_MEASURES",
            "RiskMeasure",
            "Row",
            "cvar",
            "register_risk_measure",
            "risk_measure",
            "value_at_risk",
        ],
        "rules": [
            "ScenarioSet",
            "common_uniforms",
            "gauss_scenarios",
            "nominal_scenarios",
            "sample_scenarios",
            "scenario_rule",
        ],
        "run": [
            "SOLVERS",
            "compare",
            "grid_verification",
            "optimize",
            "optimum_entry",
            "out_of_sample",
            "setpoint_dict",
        ],
        "scp": [
            "HESSIANS",
            "SOLVER_ORDER",
            "solve_scp",
        ],
        "study": [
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
        ],
        "studyfile": [
            "load_study",
            "save_study",
            "study_to_dict",
        ],
        "studyschema": [
            "STUDY_SCHEMA",
        ],
    },
)
