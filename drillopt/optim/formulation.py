"""Objective and limits of a study as functions of an :class:`~drillopt.optim.problem.Evaluation`.

Both solvers use this module, so they solve the same problem (docs/optimization.md "Objective",
"Limits"). Decision s in [0, 1]^3 (z = lower + s (upper - lower)); the auxiliary variables are
those of the limits' risk measures, one slice per limit (the CVaR's t_j and u_jk >= 0).

- objective (minimised): -(E[ROP] - lambda Std[ROP]) / ROP_SCALE, ROP_SCALE = 1e-3 m/s;
- rows (each <= 0): each limit's kind (:mod:`drillopt.optim.limits`) gives its per-scenario
  values, its risk measure (:mod:`drillopt.optim.risk`) the rows; a deterministic kind (the
  pump) is paired with the deterministic measure, the others with the measure of their form.

:meth:`Formulation.report` gives what the reports show: E[ROP] and, per limit, the exact
measure of the exact quantity (severity and WOB max, not their smooth versions) and whether it
holds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drillopt.optim.limits import LimitKind, limit_kind
from drillopt.optim.problem import Evaluation
from drillopt.optim.risk import DETERMINISTIC, RiskMeasure, Row, risk_measure

ROP_SCALE = 1e-3
#: relative tolerance of "satisfied" in the reports (the solvers' feasibility tolerance)
REPORT_TOL = 1e-6
#: a limit is active when the value the solvers constrain is within this of its bound
#: (docs/optimization.md "Active limits"): relative to the bound for the expectation, the CVaR
#: and a deterministic limit, in probability for a chance constraint
ACTIVE_TOL = 1e-3


@dataclass(frozen=True)
class Term:
    """One limit of the formulation: its settings, kind, risk measure and aux slice.

    Attributes
    ----------
    limit : drillopt.optim.study.Limit
        The settings (``name``, ``form``, ``max``, ``beta``, ``eps``).
    kind : LimitKind
        What is measured in each scenario.
    measure : RiskMeasure
        How the scenarios are combined into rows.
    aux : slice
        This limit's auxiliary variables in the aux vector.
    """

    limit: Any
    kind: LimitKind
    measure: RiskMeasure
    aux: slice


def pair(limit: Any) -> tuple[LimitKind, RiskMeasure]:
    """The registered kind of a limit and the risk measure that constrains it.

    Raises
    ------
    KeyError
        For an unregistered limit or form.
    ValueError
        For the deterministic measure on a quantity that varies with the scenario.
    """
    kind = limit_kind(limit.name)
    measure = DETERMINISTIC if kind.deterministic else risk_measure(limit.form)
    if measure.deterministic and not kind.deterministic:
        raise ValueError(
            f"form: got {limit.form!r} for {limit.name!r}, whose quantity varies with the "
            "scenario; expected a risk measure over the scenarios"
        )
    return kind, measure


@dataclass
class Formulation:
    """The limits and the objective of a study (nominal or robust) for K scenarios.

    Attributes
    ----------
    limits : tuple of drillopt.optim.study.Limit
        The enabled limits.
    risk_weight : float
        lambda of the objective.
    n_scenarios : int
        K.
    terms : tuple of Term
        Each limit paired with its kind and risk measure (built from ``limits``).
    n_aux : int
        Length of the aux vector.
    """

    limits: tuple
    risk_weight: float
    n_scenarios: int
    terms: tuple[Term, ...] = field(init=False, repr=False)
    n_aux: int = field(init=False)

    def __post_init__(self) -> None:
        terms, i = [], 0
        for lim in self.limits:
            kind, measure = pair(lim)
            n = measure.n_aux(self.n_scenarios)
            terms.append(Term(lim, kind, measure, slice(i, i + n)))
            i += n
        self.terms = tuple(terms)
        self.n_aux = i

    @classmethod
    def from_study(cls, study, n_scenarios: int) -> Formulation:
        """The formulation of a study's enabled limits and objective for ``n_scenarios``."""
        return cls(tuple(study.enabled_limits()), float(study.objective.risk_weight), n_scenarios)

    # -- auxiliary variables ---------------------------------------------------------------
    def aux_start(self, ev: Evaluation) -> np.ndarray:
        """Aux values that make the rows tight at ``ev`` (CVaR: t = VaR, u_k = (g_k - t)+)."""
        aux = np.zeros(self.n_aux)
        for t in self.terms:
            aux[t.aux] = t.measure.aux_start(t.limit, ev.limit(t.kind).value, ev.weights)
        return aux

    def aux_lower(self) -> np.ndarray:
        """Lower bounds of the aux variables (-inf: free)."""
        lo = np.zeros(self.n_aux)
        for t in self.terms:
            lo[t.aux] = t.measure.aux_lower(self.n_scenarios)
        return lo

    # -- objective -------------------------------------------------------------------------
    def objective(self, ev: Evaluation) -> tuple[float, np.ndarray | None]:
        """(value, gradient w.r.t. z) of -(E[ROP] - lambda Std[ROP]) / ROP_SCALE."""
        w, dw = ev.weights, ev.weight_gradients()
        r, dr = ev.values["rop"], ev.gradients["rop"] if ev.gradients is not None else None
        mean = float(w @ r)
        val = mean
        grad = None
        if dr is not None:
            grad = w @ dr + r @ dw
        if self.risk_weight > 0:
            var = float(w @ (r - mean) ** 2)
            std = np.sqrt(max(var, 0.0))
            val -= self.risk_weight * std
            if grad is not None and std > 0:
                dmean = grad.copy()
                dvar = (r - mean) ** 2 @ dw + 2 * (w * (r - mean)) @ (dr - dmean[None, :])
                grad = grad - self.risk_weight * dvar / (2 * std)
        return -val / ROP_SCALE, (None if grad is None else -grad / ROP_SCALE)

    # -- constraint rows -------------------------------------------------------------------
    def rows(self, ev: Evaluation, aux: np.ndarray) -> list[Row]:
        """Every constraint row at ``ev`` and ``aux`` (each must be <= 0).

        Raises
        ------
        ValueError
            If ``ev`` was made without derivatives.
        """
        if ev.gradients is None:
            raise ValueError("gradients: this evaluation was made without derivatives")
        out: list[Row] = []
        w, dw = ev.weights, ev.weight_gradients()
        for t in self.terms:
            for row in t.measure.rows(t.limit, ev.limit(t.kind), w, dw, aux[t.aux]):
                grad_aux = np.zeros(self.n_aux)
                grad_aux[t.aux] = row.grad_aux
                out.append(dataclasses.replace(row, grad_aux=grad_aux))
        return out

    def values(self, ev: Evaluation) -> np.ndarray:
        """One value per limit (each must be <= 0), no auxiliary variables and no gradients:
        ``RiskMeasure.smooth_value`` of the smooth per-scenario values (the derivative-free
        solver's constraints, :mod:`drillopt.optim.dfo`)."""
        w = ev.weights
        return np.array(
            [t.measure.smooth_value(t.limit, ev.limit(t.kind).value, w) for t in self.terms]
        )

    # -- reports ---------------------------------------------------------------------------
    def report(self, ev: Evaluation) -> dict:
        """E[ROP], Std[ROP] and each limit's exact measure and margin at ``ev`` (plain data).

        Each limit also states ``constraint_value``, the value the solvers constrain
        (:meth:`values`: ``RiskMeasure.smooth_value`` of the smooth per-scenario values, <= 0
        when met), and ``active``: ``constraint_value >= -ACTIVE_TOL`` (at its bound within
        the tolerance, or beyond it); ``active_limits`` lists the active ones' names in the
        order of the study's limits (docs/optimization.md "Active limits").
        """
        w = ev.weights
        r = ev.values["rop"]
        mean = float(w @ r)
        out = {
            "expected_rop_m_per_s": mean,
            "expected_rop_m_per_h": mean * 3600,
            "std_rop_m_per_s": float(np.sqrt(max(w @ (r - mean) ** 2, 0.0))),
            "limits": {},
            "all_converged": bool(np.all(ev.values["converged"] > 0.5)),
            "active_limits": [],
        }
        for t, c in zip(self.terms, self.values(ev), strict=True):
            lim = t.limit
            g = ev.limit(t.kind).exact
            m = t.measure.measure(lim, g, w)
            bound = t.measure.bound(lim)
            active = bool(c >= -ACTIVE_TOL)
            if active:
                out["active_limits"].append(lim.name)
            out["limits"][lim.name] = {
                "form": t.measure.name,
                "measure": m,
                "bound": bound,
                # the unit of measure and bound ("-": a ratio or a probability)
                "unit": t.measure.unit(t.kind.unit),
                # within the solvers' feasibility tolerance (1e-6 of the bound)
                "satisfied": bool(m <= bound * (1 + REPORT_TOL)),
                "expectation": float(w @ g),
                "probability_over_max": float(w @ (g > lim.max)),
                "constraint_value": float(c),
                "active": active,
            }
        return out


__all__ = ["ACTIVE_TOL", "Formulation", "REPORT_TOL", "ROP_SCALE", "Term", "pair"]
