"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints.

The verbs of the command line are functions here (:mod:`drillopt.api`)::

    import drillopt as do

    case = do.load_case("ritto2009")
    res = do.simulate(case, wob="100 kN", rpm=120)
    print(res.metrics()["stick_slip_severity"])

The stages are subpackages, each importing only from the ones before it: :mod:`drillopt.io`
(case data, case files, units), :mod:`drillopt.fe` (finite elements), :mod:`drillopt.reduced`
(prestress, modes, reduced model), :mod:`drillopt.dynamics` (the CasADi Newmark rollout and its
results), :mod:`drillopt.uq` (the random hook load, Monte Carlo), :mod:`drillopt.optim` (robust
setpoints) and :mod:`drillopt.cli` (the ``drillopt`` command). Names are loaded on first use, so
``import drillopt`` stays light (Monte Carlo worker processes import it too).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    "load_case": "drillopt.api",
    "modes": "drillopt.api",
    "simulate": "drillopt.api",
    "montecarlo": "drillopt.api",
    "load_study": "drillopt.api",
    "optimize": "drillopt.api",
    "compare": "drillopt.api",
    "Case": "drillopt.io.case",
    "save_case": "drillopt.io.casefile",
    "builtin_cases": "drillopt.io.casefile",
    "CaseError": "drillopt.io.casefile",
    "UnitError": "drillopt.io.units",
    "ureg": "drillopt.io.units",
    "build_model": "drillopt.reduced.model",
    "DynamicsOptions": "drillopt.dynamics.system",
    "Result": "drillopt.dynamics.results",
    "SimulationError": "drillopt.dynamics.simulation",
    "MonteCarloStudy": "drillopt.uq.study",
    "MonteCarloResult": "drillopt.uq.result",
    "HookLoadBeta": "drillopt.uq.laws",
    "Study": "drillopt.optim.study",
    "save_study": "drillopt.optim.studyfile",
}

__all__ = [
    "__version__",
    "load_case",
    "modes",
    "simulate",
    "montecarlo",
    "load_study",
    "optimize",
    "compare",
    "Case",
    "save_case",
    "builtin_cases",
    "CaseError",
    "UnitError",
    "ureg",
    "build_model",
    "DynamicsOptions",
    "Result",
    "SimulationError",
    "MonteCarloStudy",
    "MonteCarloResult",
    "HookLoadBeta",
    "Study",
    "save_study",
]

if TYPE_CHECKING:
    from drillopt.api import compare, load_case, load_study, modes, montecarlo, optimize, simulate
    from drillopt.dynamics.results import Result
    from drillopt.dynamics.simulation import SimulationError
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.case import Case
    from drillopt.io.casefile import CaseError, builtin_cases, save_case
    from drillopt.io.units import UnitError, ureg
    from drillopt.optim.study import Study
    from drillopt.optim.studyfile import save_study
    from drillopt.reduced.model import build_model
    from drillopt.uq.laws import HookLoadBeta
    from drillopt.uq.result import MonteCarloResult
    from drillopt.uq.study import MonteCarloStudy


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drillopt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
