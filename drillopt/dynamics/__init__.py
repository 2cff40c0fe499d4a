"""Nonlinear reduced dynamics (docs/model.md sections 6-7): forces, the symbolic Newmark step,
the lockstep batch kernel and the rollout engine that drives it, the top drive (ideal or
controlled, docs/model.md section 11), the simulator and its results.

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
            "METRIC_NAMES",
            "MSE_ROP_FLOOR",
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
            "top_drive_attrs",
        ],
        "system": [
            "MATRIX_PARAMETERS",
            "METHODS",
            "MODEL_PARAMETERS",
            "N_PARAMETERS",
            "PARAMETERS",
            "P_INDEX",
            "SETPOINT_PARAMETERS",
            "SHARED_ENTRIES",
            "STARTS",
            "TOP_DRIVE_CHOICES",
            "DynamicsOptions",
            "ReducedSystem",
            "case_model_values",
            "reduced_system",
        ],
        "topdrive": [
            "SATURATION_KNEE",
            "TopDriveData",
            "held_top_frequency",
            "saturate",
            "top_drive_data",
        ],
    },
)
