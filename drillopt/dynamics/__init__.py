"""Nonlinear reduced dynamics (docs/model.md sections 6-7): forces, the symbolic Newmark step,
the lockstep batch kernel and the rollout engine that drives it, the simulator and its results.

:func:`simulate` runs a case at a setpoint and returns a :class:`Result` (xarray, NetCDF);
:func:`simulator` builds the reusable :class:`Simulator` (its setpoints are Function inputs).
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "compile": [
            "CompiledFunction",
            "cache_dir",
            "compiled",
            "find_compiler",
        ],
        "engine": [
            "Engine",
            "EngineRun",
            "check_window",
        ],
        "forces": [
            "bit_rock",
            "contact",
            "steady_rop",
        ],
        "kernel": [
            "BatchKernel",
            "batch_kernel",
            "window_metrics",
        ],
        "newmark": [
            "ContactFreeBound",
            "SymbolicSystem",
            "build_functions",
            "contact_free_bound",
        ],
        "plots": [
            "plot_time_series",
        ],
        "reference": [
            "NumpyReference",
        ],
        "results": [
            "Result",
            "series_metrics",
            "stick_slip_metrics",
        ],
        "simulation": [
            "SimulationError",
            "Simulator",
            "simulate",
            "simulator",
        ],
        "system": [
            "METHODS",
            "PARAMETERS",
            "STARTS",
            "DynamicsOptions",
            "ReducedSystem",
            "reduced_system",
        ],
    },
)
