"""The lateral side of the string: the Campbell diagram and its critical speeds, stresses and
fatigue (docs/lateral.md).

:func:`campbell` gives the natural frequencies of the prestressed string spinning at each rotary
speed of a grid (the gyroscopic matrix of the FE model, forward and backward whirl told apart),
the excitation lines of the orders asked and the critical speeds where they cross a mode;
:mod:`drillopt.lateral.spectrum` solves the eigenproblem at one speed and
:func:`plot_campbell` draws the diagram; :func:`run_stresses` gives the stresses along the
string over a run's window (axial, bending, torsional shear, von Mises; :mod:`.stress`) and their
fatigue damage (rainflow counting and Miner's rule on an S-N curve; :mod:`.fatigue`);
:func:`basis_check` compares the reduced model's lateral frequencies with the full FE ones at
each rotary speed (:mod:`.basis`); :func:`campbell_request` reads the inputs of ``drillopt
campbell`` and :func:`drillopt.campbell` and gives their diagram (:mod:`.request`).
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "basis": [
            "BasisCheck",
            "FrequencyMatch",
            "basis_check",
        ],
        "fatigue": [
            "SNCurve",
            "damage_rate_per_hour",
            "miner_damage",
            "rainflow_cycles",
            "turning_points",
        ],
        "diagram": [
            "CampbellDiagram",
            "CriticalSpeed",
            "campbell",
            "crossings",
            "read_rpm",
            "track_curves",
        ],
        "plots": [
            "plot_campbell",
        ],
        "request": [
            "campbell_request",
            "read_max_frequency",
            "read_orders",
            "read_rpm_grid",
        ],
        "stress": [
            "FATIGUE_ANGLES",
            "STRAINS",
            "SUMMARY_KEYS",
            "StressPoints",
            "StringStresses",
            "case_curve",
            "modal_stresses",
            "point_stresses",
            "reduced_rows",
            "run_stresses",
            "section_stresses",
            "stress_points",
        ],
        "spectrum": [
            "TOPS",
            "SpectrumMode",
            "SpinningString",
            "modes_at",
            "spinning_string",
        ],
    },
)
