"""The registry of risk measures: how a limit's per-scenario values become constraint rows.

A risk measure (docs/optimization.md "Limits") takes the per-scenario values g_k of a limit
(:class:`~drillopt.optim.limits.LimitArrays`), the scenario weights w_k and their gradients, and
gives its auxiliary variables, its constraint rows (each <= 0, divided by the limit's level so
that they are of order one, with their gradients w.r.t. z and the auxiliary variables) and its
exact value for the reports. With ``max`` the limit's level:

- ``expectation``: (sum_k w_k g_k - max) / max;
- ``cvar`` (Rockafellar-Uryasev, exact for the discrete law of the scenarios): auxiliary
  variables t (free) and u_k >= 0, the rows (g_k - t - u_k) / max for every k (``hard``: u_k
  can always absorb them) and (t + sum_k w_k u_k / (1 - beta) - max) / max;
- ``chance``: sum_k w_k sigma((g_k - max) / (CHANCE_WIDTH max)) - eps, sigma the logistic
  function (a scenario exactly at the limit counts 1/2); the reports give the exact
  probability P(g > max);
- ``deterministic``: (g - max) / max, for a quantity that is the same in every scenario.

Each measure is registered once by name (:func:`register_risk_measure`); the formulation looks
a limit's form up once (:func:`risk_measure`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.optim.limits import LimitArrays
from drillopt.optim.registry import Registry

#: relative width of the logistic smoothing of a chance constraint's indicator
CHANCE_WIDTH = 0.02


@dataclass(frozen=True)
class Row:
    """One constraint row r(z, aux) <= 0 with its gradients w.r.t. z (SI) and the aux vector.

    Attributes
    ----------
    name : str
        ``"LIMIT:MEASURE"`` (a CVaR's excess rows ``"LIMIT:cvar_excess_K"``).
    value : float
        r at the evaluation.
    grad_z, grad_aux : numpy.ndarray
        d r / d z (3,) and d r / d aux.
    hard : bool
        The row can always be met through the auxiliary variables alone: a solver may impose
        it without a slack (the SCP's subproblem does).
    """

    name: str
    value: float
    grad_z: np.ndarray
    grad_aux: np.ndarray
    hard: bool = False


def value_at_risk(g: np.ndarray, w: np.ndarray, beta: float) -> float:
    """The beta-quantile (value at risk) of the discrete law (g_k, w_k)."""
    order = np.argsort(g)
    cw = np.cumsum(w[order])
    i = int(np.searchsorted(cw, beta - 1e-12))
    return float(g[order][min(i, g.size - 1)])


def cvar(g: np.ndarray, w: np.ndarray, beta: float) -> float:
    """CVaR_beta of the discrete law (g_k, w_k): min_t t + sum_k w_k (g_k - t)+ / (1 - beta)."""
    t = value_at_risk(g, w, beta)
    return float(t + w @ np.maximum(g - t, 0.0) / (1 - beta))


@dataclass(frozen=True)
class RiskMeasure:
    """One risk measure: auxiliary variables, rows and exact value (module docstring).

    ``limit`` arguments are :class:`drillopt.optim.study.Limit` settings (``name``, ``max``,
    ``beta``, ``eps``); ``w`` (K,) the scenario weights, ``dw`` (K, d) their gradients w.r.t. z;
    ``aux`` this measure's own slice of the auxiliary vector.

    Attributes
    ----------
    name : str
        The ``form`` of a limit in a study file.
    description : str
        What the measure constrains.
    deterministic : bool
        Only for quantities that are the same in every scenario (it reads the first one).
    """

    name: str
    description: str
    deterministic: bool = False

    def n_aux(self, n_scenarios: int) -> int:
        """Number of auxiliary variables for ``n_scenarios`` scenarios."""
        return 0

    def aux_lower(self, n_scenarios: int) -> np.ndarray:
        """Lower bounds of the auxiliary variables (-inf: free)."""
        return np.zeros(self.n_aux(n_scenarios))

    def aux_start(self, limit: Any, g: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Auxiliary values that make the rows tight at the values g_k."""
        return np.zeros(0)

    def rows(
        self, limit: Any, arrays: LimitArrays, w: np.ndarray, dw: np.ndarray, aux: np.ndarray
    ) -> list[Row]:
        """The rows (each <= 0); ``arrays.gradient`` must be given."""
        raise NotImplementedError

    def measure(self, limit: Any, g: np.ndarray, w: np.ndarray) -> float:
        """The exact value of the measure of the values g_k (reports)."""
        raise NotImplementedError

    def bound(self, limit: Any) -> float:
        """What :meth:`measure` is compared with."""
        return float(limit.max)

    def unit(self, quantity_unit: str) -> str:
        """The unit of :meth:`measure` and :meth:`bound` for a quantity in ``quantity_unit``
        (the quantity's own; a probability's is "-", as a ratio's)."""
        return quantity_unit

    def smooth_value(self, limit: Any, g: np.ndarray, w: np.ndarray) -> float:
        """One constraint value (<= 0) without auxiliary variables, for the derivative-free
        solver: (measure - bound) / bound of the smooth values g_k."""
        b = self.bound(limit)
        return (self.measure(limit, g, w) - b) / b


@dataclass(frozen=True)
class Expectation(RiskMeasure):
    """E[g] = sum_k w_k g_k <= max."""

    def rows(self, limit, arrays, w, dw, aux):
        lvl = float(limit.max)
        g, dg = arrays.value, arrays.gradient
        val = (w @ g - lvl) / lvl
        grad = (w @ dg + g @ dw) / lvl
        return [Row(f"{limit.name}:{self.name}", float(val), grad, np.zeros(0))]

    def measure(self, limit, g, w):
        return float(w @ g)


@dataclass(frozen=True)
class ConditionalValueAtRisk(RiskMeasure):
    """CVaR_beta(g) <= max by Rockafellar-Uryasev; aux = (t, u_1 .. u_K)."""

    def n_aux(self, n_scenarios):
        return 1 + n_scenarios

    def aux_lower(self, n_scenarios):
        lo = np.zeros(self.n_aux(n_scenarios))
        lo[0] = -np.inf  # t is free
        return lo

    def aux_start(self, limit, g, w):
        """t = VaR_beta, u_k = (g_k - t)+."""
        t = value_at_risk(g, w, limit.beta)
        return np.concatenate([[t], np.maximum(g - t, 0.0)])

    def rows(self, limit, arrays, w, dw, aux):
        lvl = float(limit.max)
        g, dg = arrays.value, arrays.gradient
        na = aux.size
        t, u = aux[0], aux[1:]
        out = []
        for k in range(g.size):
            ga = np.zeros(na)
            ga[0] = -1.0 / lvl
            ga[1 + k] = -1.0 / lvl
            val = (g[k] - t - u[k]) / lvl
            out.append(
                Row(f"{limit.name}:{self.name}_excess_{k}", float(val), dg[k] / lvl, ga, True)
            )
        ga = np.zeros(na)
        ga[0] = 1.0 / lvl
        ga[1:] = w / ((1 - limit.beta) * lvl)
        val = (t + w @ u / (1 - limit.beta) - lvl) / lvl
        gz = (u @ dw) / ((1 - limit.beta) * lvl)
        out.append(Row(f"{limit.name}:{self.name}", float(val), gz, ga))
        return out

    def measure(self, limit, g, w):
        return cvar(g, w, limit.beta)


@dataclass(frozen=True)
class Chance(RiskMeasure):
    """P(g > max) <= eps, the indicator smoothed by the logistic function for the rows."""

    def rows(self, limit, arrays, w, dw, aux):
        lvl = float(limit.max)
        g, dg = arrays.value, arrays.gradient
        width = CHANCE_WIDTH * lvl
        x = (g - lvl) / width
        sig = 1.0 / (1.0 + np.exp(-x))
        dsig = sig * (1 - sig) / width
        val = w @ sig - limit.eps
        grad = (w * dsig) @ dg + sig @ dw
        return [Row(f"{limit.name}:{self.name}", float(val), grad, np.zeros(0))]

    def measure(self, limit, g, w):
        return float(w @ (g > limit.max))

    def smooth_value(self, limit, g, w):
        # the rows' logistic smoothing of the indicator (a step is no model for COBYQA)
        lvl = float(limit.max)
        sig = 1.0 / (1.0 + np.exp(-(g - lvl) / (CHANCE_WIDTH * lvl)))
        return float(w @ sig - limit.eps)

    def bound(self, limit):
        return float(limit.eps)

    def unit(self, quantity_unit):
        return "-"  # a probability


@dataclass(frozen=True)
class Deterministic(RiskMeasure):
    """g <= max for a quantity that is the same in every scenario."""

    def rows(self, limit, arrays, w, dw, aux):
        lvl = float(limit.max)
        val = (arrays.value[0] - lvl) / lvl
        return [Row(f"{limit.name}:{self.name}", float(val), arrays.gradient[0] / lvl, np.zeros(0))]

    def measure(self, limit, g, w):
        return float(g[0])


#: the registered risk measures, by name (:func:`register_risk_measure`)
RISK_MEASURES: Registry[RiskMeasure] = Registry("risk measure", "form")


def register_risk_measure(measure: RiskMeasure) -> RiskMeasure:
    """Register a risk measure under its name (once; ValueError otherwise) and return it."""
    return RISK_MEASURES.register(measure)


def risk_measure(name: str) -> RiskMeasure:
    """The registered risk measure called ``name``, a limit's ``form`` (KeyError listing the
    registered ones)."""
    return RISK_MEASURES.lookup(name)


EXPECTATION = register_risk_measure(Expectation("expectation", "E[g] <= max"))
CVAR = register_risk_measure(
    ConditionalValueAtRisk("cvar", "CVaR_beta(g) <= max (Rockafellar-Uryasev)")
)
CHANCE = register_risk_measure(Chance("chance", "P(g > max) <= eps (smoothed indicator)"))
DETERMINISTIC = register_risk_measure(
    Deterministic("deterministic", "g <= max, g the same in every scenario", deterministic=True)
)

__all__ = [
    "CHANCE",
    "CHANCE_WIDTH",
    "CVAR",
    "DETERMINISTIC",
    "EXPECTATION",
    "RISK_MEASURES",
    "Chance",
    "ConditionalValueAtRisk",
    "Deterministic",
    "Expectation",
    "RiskMeasure",
    "Row",
    "cvar",
    "register_risk_measure",
    "risk_measure",
    "value_at_risk",
]
