"""Operating maps (``drillopt map``): every cell of a WOB x rpm grid simulated, with the
stick-slip severity, ROP, top-drive torque, buckling measure and contact force of each (with
``stresses`` also its max von Mises stress and fatigue damage rate), and with a
random hook load their expectations and the probability of stick-slip; the grid's axes, the map
(study, store, workers, run on the executors of :mod:`drillopt.uq.executors`), its result and
its heat maps.
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "grid": [
            "parse_range",
            "rpm_values",
            "wob_values",
        ],
        "plots": [
            "heat_map",
            "plot_map",
        ],
        "result": [
            "MapResult",
            "expected_name",
        ],
        "run": [
            "run_map",
        ],
        "study": [
            "BUCKLING_LEVEL",
            "STICK_SLIP_LEVEL",
            "MapStudy",
            "check_bit_forces",
            "critical_bit_force",
            "default_batch",
            "engine_metric_names",
            "map_metric_names",
        ],
        "worker": [
            "MapBatch",
            "MapRuntime",
        ],
    },
)
