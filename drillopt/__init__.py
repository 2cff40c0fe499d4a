"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints.

The verbs of the command line are functions here (:mod:`drillopt.api`): :func:`load_case`,
:func:`modes`, :func:`simulate`, :func:`montecarlo`, :func:`map`, :func:`campbell`,
:func:`load_study`, :func:`optimize` and :func:`compare`::

    import drillopt as do

    case = do.load_case("ritto2009")
    res = do.simulate(case, wob="100 kN", rpm=120)
    print(res.metrics()["stick_slip_severity"])
    diagram = do.campbell(case, rpm="0:250:51", orders="1,3")
    print(diagram.to_dict()["critical_speeds"][:3])

The stages are subpackages, each importing only from the ones before it: :mod:`drillopt.io`
(case data, case files, units), :mod:`drillopt.fe` (finite elements), :mod:`drillopt.reduced`
(prestress, modes, reduced model), :mod:`drillopt.dynamics` (the CasADi Newmark rollout and its
results), :mod:`drillopt.uq` (the random hook load, Monte Carlo), :mod:`drillopt.optim` (robust
setpoints), :mod:`drillopt.maps` (WOB x rpm operating maps), :mod:`drillopt.lateral` (the Campbell
diagram, stresses and fatigue) and :mod:`drillopt.cli` (the
``drillopt`` command). Names are loaded on first use, so
``import drillopt`` stays light (Monte Carlo worker processes import it too).
"""

import lazy_loader

__version__ = "0.1.0"

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "api": [
            "campbell",
            "compare",
            "load_case",
            "load_study",
            "map",
            "modes",
            "montecarlo",
            "optimize",
            "simulate",
        ],
        "io.case": ["Case"],
        "io.casefile": ["CaseError", "builtin_cases", "save_case"],
        "io.schema": ["SchemaError"],
        "io.units": ["UnitError", "ureg"],
        "reduced.model": ["build_model"],
        "dynamics.system": ["DynamicsOptions"],
        "dynamics.results": ["Result"],
        "dynamics.simulation": ["SimulationError"],
        "uq.laws": ["HookLoadBeta"],
        "uq.study": ["MonteCarloStudy"],
        "uq.result": ["MonteCarloResult"],
        "maps.result": ["MapResult"],
        "optim.study": ["Study", "StudyError"],
        "optim.studyfile": ["save_study"],
    },
)
__all__ += ["__version__"]
