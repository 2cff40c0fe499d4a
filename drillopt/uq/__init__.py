"""Uncertainty quantification (docs/model.md sections 8-9): the maximum-entropy law of the hook
load, scenario batches, Monte Carlo studies (study, store, executors, workers, result), ensemble
statistics and Gauss quadrature over the law.
"""

from drillopt.uq.ensemble import EnsembleStatistics, convergence_curve, ensemble_statistics
from drillopt.uq.executors import EXECUTORS
from drillopt.uq.laws import HookLoadBeta, beta_parameters, max_sigma, realisation_rng
from drillopt.uq.montecarlo import run_montecarlo
from drillopt.uq.plots import DISPLAY_UNITS, plot_convergence, plot_dispersion, plot_envelope
from drillopt.uq.quadrature import GaussExpectation, gauss_expectation
from drillopt.uq.result import QUANTITIES, MonteCarloResult
from drillopt.uq.scenarios import METRICS, SERIES, STATUS, ScenarioBatch, ScenarioRunner
from drillopt.uq.study import MonteCarloStudy, StudyInterrupted

__all__ = [
    "DISPLAY_UNITS",
    "EXECUTORS",
    "METRICS",
    "QUANTITIES",
    "SERIES",
    "STATUS",
    "EnsembleStatistics",
    "GaussExpectation",
    "HookLoadBeta",
    "MonteCarloResult",
    "MonteCarloStudy",
    "ScenarioBatch",
    "ScenarioRunner",
    "StudyInterrupted",
    "beta_parameters",
    "convergence_curve",
    "ensemble_statistics",
    "gauss_expectation",
    "max_sigma",
    "plot_convergence",
    "plot_dispersion",
    "plot_envelope",
    "realisation_rng",
    "run_montecarlo",
]
