"""Expectations over the Beta hook load by Gauss-Jacobi quadrature (docs/model.md section 8).

W_0 is one-dimensional, so an n-point Gauss rule of the Beta law (exact for polynomials of degree
2n - 1 in W_0) reaches a given accuracy with far fewer runs than Monte Carlo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.uq.scenarios import ScenarioRunner
from drillopt.uq.study import MonteCarloStudy


@dataclass
class GaussExpectation:
    """E{metric(W_0)} by an n-point Gauss rule of the Beta law (plain data).

    Attributes
    ----------
    nodes : numpy.ndarray
        Hook loads W_0 of the rule (N).
    weights : numpy.ndarray
        Its weights (sum 1).
    metrics : dict
        name -> (n,) metric of each node's run.
    expectation : dict
        name -> sum_i weights_i metrics[name][i].
    status : numpy.ndarray
        Status of each node's run (:data:`drillopt.uq.scenarios.STATUS`).
    """

    nodes: np.ndarray
    weights: np.ndarray
    metrics: dict[str, np.ndarray]
    expectation: dict[str, float]
    status: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "nodes_n": self.nodes.tolist(),
            "weights": self.weights.tolist(),
            "metrics": {k: v.tolist() for k, v in self.metrics.items()},
            "expectation": dict(self.expectation),
            "status": self.status.tolist(),
        }


def gauss_expectation(
    study: MonteCarloStudy,
    n_nodes: int,
    runner: ScenarioRunner | None = None,
    compiler: str | None = "auto",
) -> GaussExpectation:
    """Expectations of the per-realisation metrics by Gauss-Jacobi quadrature of the Beta law.

    The n nodes and weights come from :meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes`
    (exact for polynomials of degree 2n - 1 in W_0); each node is one deterministic run at
    dW = node - w_0, evaluated by ``runner`` (built from ``study`` if not given). The study's
    ``samples`` and ``seed`` are not used.
    """
    law = study.hook_load_model()
    nodes, weights = law.gauss_nodes(n_nodes)
    if runner is None:
        runner = ScenarioRunner(
            study.case,
            study.options,
            batch=min(study.batch, n_nodes),
            compiler=compiler,
            save_every=study.save_every,
            window=study.window,
        )
    f_c, u_in, omega = study.setpoint
    out = runner.run(nodes - law.w0, bit_force=f_c, rotary_speed=omega, inlet_velocity=u_in)
    exp = {k: float(np.dot(weights, v)) for k, v in out.metrics.items()}
    return GaussExpectation(nodes, weights, out.metrics, exp, out.status)


__all__ = ["GaussExpectation", "gauss_expectation"]
