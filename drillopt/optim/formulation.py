"""Objective and limits of a study as functions of an :class:`~drillopt.optim.problem.Evaluation`.

Both solvers use this module, so they solve the same problem (docs/optimization.md "Objective",
"Limits"). Decision s in [0, 1]^3 (z = lower + s (upper - lower)); auxiliary variables of the
CVaR limits (Rockafellar-Uryasev: t_j and u_jk >= 0 for each CVaR limit j and scenario k).

- objective (minimised): -(E[ROP] - lambda Std[ROP]) / ROP_SCALE, ROP_SCALE = 1e-3 m/s;
- rows (each <= 0, divided by the limit's level so that they are of order one):
  expectation: (sum_k w_k g_k - max) / max;
  cvar: (g_k - t - u_k) / max for every k, and (t + sum_k w_k u_k / (1 - beta) - max) / max;
  chance: sum_k w_k sigma((g_k - max) / (CHANCE_WIDTH max)) - eps (sigma the logistic function);
  deterministic (pump): (g - max) / max.

:func:`exact_report` gives what the reports show: E[ROP] and, per limit, the exact measure
(expectation, CVaR by sorting the scenarios, probability) of the exact quantity (severity and WOB
max, not their smooth versions) and whether it holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillopt.optim.problem import CHANCE_WIDTH, Evaluation

ROP_SCALE = 1e-3
#: relative tolerance of "satisfied" in the reports (the solvers' feasibility tolerance)
REPORT_TOL = 1e-6


@dataclass(frozen=True)
class Row:
    """One constraint row g(s, aux) <= 0: value and gradients w.r.t. z (SI) and the aux vector."""

    name: str
    value: float
    grad_z: np.ndarray
    grad_aux: np.ndarray


@dataclass
class Formulation:
    """The limits and the objective of a study (nominal or robust) for K scenarios."""

    limits: tuple
    risk_weight: float
    n_scenarios: int

    @classmethod
    def from_study(cls, study, n_scenarios: int) -> Formulation:
        return cls(tuple(study.enabled_limits()), float(study.objective.risk_weight), n_scenarios)

    # -- auxiliary variables ---------------------------------------------------------------
    def aux_layout(self) -> dict[str, slice]:
        """Slices of the aux vector for each CVaR limit: t then u_1 .. u_K."""
        out, i = {}, 0
        for lim in self.limits:
            if lim.form == "cvar" and lim.name != "pump":
                out[lim.name] = slice(i, i + 1 + self.n_scenarios)
                i += 1 + self.n_scenarios
        return out

    @property
    def n_aux(self) -> int:
        return sum(s.stop - s.start for s in self.aux_layout().values())

    def aux_start(self, ev: Evaluation) -> np.ndarray:
        """Aux values that make the CVaR rows tight at ``ev``: t = VaR, u_k = (g_k - t)+."""
        aux = np.zeros(self.n_aux)
        for lim in self.limits:
            sl = self.aux_layout().get(lim.name)
            if sl is None:
                continue
            g = ev.limit_values(lim.name)
            t = _var(g, ev.weights, lim.beta)
            aux[sl.start] = t
            aux[sl.start + 1 : sl.stop] = np.maximum(g - t, 0.0)
        return aux

    def aux_lower(self) -> np.ndarray:
        lo = np.zeros(self.n_aux)
        for sl in self.aux_layout().values():
            lo[sl.start] = -np.inf  # t is free
        return lo

    # -- objective -------------------------------------------------------------------------
    def objective(self, ev: Evaluation) -> tuple[float, np.ndarray]:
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
        """Every constraint row at ``ev`` and ``aux`` (each must be <= 0)."""
        out: list[Row] = []
        layout = self.aux_layout()
        w, dw = ev.weights, ev.weight_gradients()
        na = self.n_aux
        for lim in self.limits:
            lvl = float(lim.max)
            g = ev.limit_values(lim.name)
            dg = ev.limit_gradients(lim.name)
            if lim.name == "pump" or lim.form == "deterministic":
                out.append(Row("pump", (g[0] - lvl) / lvl, dg[0] / lvl, np.zeros(na)))
            elif lim.form == "expectation":
                val = (w @ g - lvl) / lvl
                grad = (w @ dg + g @ dw) / lvl
                out.append(Row(f"{lim.name}:expectation", float(val), grad, np.zeros(na)))
            elif lim.form == "cvar":
                sl = layout[lim.name]
                t, u = aux[sl.start], aux[sl.start + 1 : sl.stop]
                for k in range(g.size):
                    ga = np.zeros(na)
                    ga[sl.start] = -1.0 / lvl
                    ga[sl.start + 1 + k] = -1.0 / lvl
                    out.append(
                        Row(f"{lim.name}:cvar_excess_{k}", (g[k] - t - u[k]) / lvl, dg[k] / lvl, ga)
                    )
                ga = np.zeros(na)
                ga[sl.start] = 1.0 / lvl
                ga[sl.start + 1 : sl.stop] = w / ((1 - lim.beta) * lvl)
                val = (t + w @ u / (1 - lim.beta) - lvl) / lvl
                gz = (u @ dw) / ((1 - lim.beta) * lvl)
                out.append(Row(f"{lim.name}:cvar", float(val), gz, ga))
            elif lim.form == "chance":
                width = CHANCE_WIDTH * lvl
                x = (g - lvl) / width
                sig = 1.0 / (1.0 + np.exp(-x))
                dsig = sig * (1 - sig) / width
                val = w @ sig - lim.eps
                grad = (w * dsig) @ dg + sig @ dw
                out.append(Row(f"{lim.name}:chance", float(val), grad, np.zeros(na)))
            else:  # pragma: no cover - the study file refuses other forms
                raise ValueError(f"form: got {lim.form!r}")
        return out


def _var(g: np.ndarray, w: np.ndarray, beta: float) -> float:
    """The beta-quantile (value at risk) of the discrete law (g_k, w_k)."""
    order = np.argsort(g)
    cw = np.cumsum(w[order])
    i = int(np.searchsorted(cw, beta - 1e-12))
    return float(g[order][min(i, g.size - 1)])


def cvar(g: np.ndarray, w: np.ndarray, beta: float) -> float:
    """CVaR_beta of the discrete law (g_k, w_k): min_t t + sum_k w_k (g_k - t)+ / (1 - beta)."""
    t = _var(g, w, beta)
    return float(t + w @ np.maximum(g - t, 0.0) / (1 - beta))


def exact_report(ev: Evaluation, limits) -> dict:
    """E[ROP], Std[ROP] and each limit's exact measure and margin at ``ev`` (plain data)."""
    w = ev.weights
    r = ev.values["rop"]
    mean = float(w @ r)
    out = {
        "expected_rop_m_per_s": mean,
        "expected_rop_m_per_h": mean * 3600,
        "std_rop_m_per_s": float(np.sqrt(max(w @ (r - mean) ** 2, 0.0))),
        "limits": {},
        "all_converged": bool(np.all(ev.values["converged"] > 0.5)),
    }
    for lim in limits:
        g = ev.limit_values(lim.name, exact=True)
        if lim.name == "pump" or lim.form == "deterministic":
            m = float(g[0])
        elif lim.form == "expectation":
            m = float(w @ g)
        elif lim.form == "cvar":
            m = cvar(g, w, lim.beta)
        else:
            m = float(w @ (g > lim.max))
        bound = lim.eps if lim.form == "chance" else lim.max
        out["limits"][lim.name] = {
            "form": lim.form,
            "measure": m,
            "bound": float(bound),
            # within the solvers' feasibility tolerance (1e-6 of the bound)
            "satisfied": bool(m <= bound * (1 + REPORT_TOL)),
            "expectation": float(w @ g),
            "probability_over_max": float(w @ (g > lim.max)),
        }
    return out


__all__ = ["Formulation", "ROP_SCALE", "Row", "cvar", "exact_report"]
