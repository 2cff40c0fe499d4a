"""Nonlinear reduced dynamics (docs/model.md sections 6-7): forces, the symbolic Newmark step,
the compiled rollout, the simulator and its results.

:func:`simulate` runs a case at a setpoint and returns a :class:`Result` (xarray, NetCDF);
:func:`simulator` builds the reusable :class:`Simulator` (its setpoints are Function inputs).
"""

from drillopt.dynamics.compile import CompiledFunction, cache_dir, compiled, find_compiler
from drillopt.dynamics.forces import bit_rock, contact, steady_rop
from drillopt.dynamics.newmark import SymbolicSystem, build_functions
from drillopt.dynamics.plots import plot_time_series
from drillopt.dynamics.reference import NumpyReference
from drillopt.dynamics.results import Result, series_metrics, stick_slip_metrics
from drillopt.dynamics.simulation import SimulationError, Simulator, simulate, simulator
from drillopt.dynamics.system import (
    METHODS,
    PARAMETERS,
    STARTS,
    DynamicsOptions,
    ReducedSystem,
    reduced_system,
)

__all__ = [
    "METHODS",
    "PARAMETERS",
    "STARTS",
    "CompiledFunction",
    "DynamicsOptions",
    "NumpyReference",
    "ReducedSystem",
    "Result",
    "SimulationError",
    "Simulator",
    "SymbolicSystem",
    "bit_rock",
    "build_functions",
    "cache_dir",
    "compiled",
    "contact",
    "find_compiler",
    "plot_time_series",
    "reduced_system",
    "series_metrics",
    "simulate",
    "simulator",
    "steady_rop",
    "stick_slip_metrics",
]
