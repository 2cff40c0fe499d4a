"""Uncertainty quantification (docs/model.md sections 8-9): the maximum-entropy law of the hook
load, scenario batches, Monte Carlo studies (study, store, executors, workers, result), ensemble
statistics and Gauss quadrature over the law; maximum-entropy laws of other uncertain inputs and
random matrices for model uncertainty, where they enter the model, and global sensitivity
studies over them (docs/uncertainty.md).
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "ensemble": [
            "EnsembleStatistics",
            "convergence_curve",
            "ensemble_statistics",
        ],
        "executors": [
            "EXECUTORS",
        ],
        "laws": [
            "HookLoadBeta",
            "beta_parameters",
            "max_sigma",
            "realisation_rng",
        ],
        "maxent": [
            "LAW_KINDS",
            "BetaLaw",
            "GammaLaw",
            "MaxEntLaw",
            "TruncatedExponentialLaw",
            "UniformLaw",
            "law_from_dict",
            "maxent_law",
            "truncexp_rate",
        ],
        "montecarlo": [
            "run_montecarlo",
        ],
        "pce": [
            "PCEResult",
            "pce_from_design",
            "pce_indices",
        ],
        "plots": [
            "DISPLAY_UNITS",
            "plot_convergence",
            "plot_dispersion",
            "plot_envelope",
        ],
        "quadrature": [
            "GaussExpectation",
            "gauss_expectation",
        ],
        "randmat": [
            "RandomMatrix",
            "SGPlus",
            "max_dispersion",
        ],
        "result": [
            "QUANTITIES",
            "MonteCarloResult",
        ],
        "scenarios": [
            "METRICS",
            "SERIES",
            "STATUS",
            "ScenarioBatch",
            "ScenarioRunner",
        ],
        "gsa": [
            "OUTPUTS",
            "SensitivityResult",
            "SensitivityStudy",
            "load_sensitivity_study",
            "run_sensitivity",
        ],
        "inputs": [
            "INPUT_UNITS",
            "UncertainInput",
            "apply_inputs",
            "realisation_matrices",
            "uncertain_input",
            "uncertain_inputs",
        ],
        "sobol": [
            "SobolDesign",
            "SobolResult",
            "map_unit",
            "sobol_design",
            "sobol_indices",
        ],
        "sobolplots": [
            "plot_sobol_convergence",
            "plot_sobol_indices",
        ],
        "study": [
            "MonteCarloStudy",
            "StudyInterrupted",
        ],
    },
)
