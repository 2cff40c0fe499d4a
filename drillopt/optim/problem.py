"""The robust (and the nominal) setpoint problem of a study, evaluated with exact derivatives.

Decision z = (f_c, U_in, Omega) in SI (the order of the model's parameter vector); the solvers
work on s = (z - lower) / (upper - lower) in [0, 1]^3. At z, :class:`ScenarioEvaluator` builds the
scenarios of the study's rule (:mod:`drillopt.optim.rules`; one scenario dW = 0 for the nominal
problem), runs them through the compiled quantity Function and its AD Jacobian mapped over
the scenarios (CasADi ``map``, one call per evaluation; :mod:`drillopt.optim.quantities`) and
returns an :class:`Evaluation`: per-scenario values and their gradients w.r.t. z, by the chain
rule through p_k = (f_c, U_in, Omega, dW_k(f_c)), and the weights with their gradients.

The per-scenario limit quantities g_k (docs/optimization.md "Limits"):

- stick_slip: the smooth severity (the exact one is reported beside it);
- buckling: WOBmax_k / f_c,cr(U_in), with the model's critical bit force as a function of the
  flow (:class:`CriticalBitForce`: f_c,cr is a smooth function of U_in^2, fitted by a polynomial
  of degree 3 in U_in^2 through 7 exact eigen-solves; the fit's error is reported);
- hole_cleaning: the cuttings concentration ROP A_bit / (ROP A_bit + Q), A_bit = pi D_ch^2 / 4,
  Q = U_in A_i (top section);
- pump: the pump pressure p_cte(U_in) = c_p U_in^2 (docs/model.md section 4; every term of p_cte is
  proportional to U_in^2, c_p from the model's fluid state at U_in = 1 m/s), deterministic.

Forms: "expectation" sum_k w_k g_k <= max; "cvar" by Rockafellar-Uryasev,
t + 1/(1 - beta) sum_k w_k u_k <= max with u_k >= g_k - t, u_k >= 0 (exact for the discrete
law of the scenarios); "chance" P(g > max) <= eps, with the indicator smoothed by a logistic
function of (g - max) / (0.02 max) for the solvers (the exact probability is reported).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from drillopt.dynamics.compile import compiled
from drillopt.dynamics.newmark import build_functions
from drillopt.dynamics.system import reduced_system
from drillopt.fe.fluid import fluid_state
from drillopt.optim.quantities import QUANTITIES, Window, jacobian_function, quantity_function
from drillopt.optim.rules import ScenarioSet, nominal_scenarios, scenario_rule
from drillopt.reduced.critical import CriticalBitForce
from drillopt.reduced.model import build_model

#: the per-scenario limit quantity of each limit (smooth for the solvers, exact for reports)
LIMIT_QUANTITY = {
    "stick_slip": ("severity_smooth", "severity"),
    "buckling": ("wob_max_smooth", "wob_max"),
    "hole_cleaning": ("rop", "rop"),
}
#: relative width of the logistic smoothing of a chance constraint's indicator
CHANCE_WIDTH = 0.02


@dataclass
class Evaluation:
    """The problem's quantities at one decision z (plain data, SI).

    Attributes
    ----------
    z : numpy.ndarray
        (f_c, U_in, Omega).
    scenarios : ScenarioSet
        dW_k, weights and their f_c-derivatives.
    values : dict
        name -> (K,) per-scenario values of :data:`QUANTITIES`.
    gradients : dict
        name -> (K, 3) d value / d z for the smooth quantities (``rop``, ``severity_smooth``,
        ``wob_max_smooth``), when derivatives were asked for.
    critical_bit_force, critical_bit_force_grad : float
        f_c,cr(U_in) (N) and d f_c,cr / d U_in.
    flow_rate : float
        Q (m3/s).
    pump_pressure, pump_pressure_grad : float
        p_cte (Pa) and d p_cte / d U_in.
    wall_time_s : float
        Time of the evaluation.
    """

    z: np.ndarray
    scenarios: ScenarioSet
    values: dict[str, np.ndarray]
    gradients: dict[str, np.ndarray] | None
    critical_bit_force: float
    critical_bit_force_grad: float
    flow_rate: float
    pump_pressure: float
    pump_pressure_grad: float
    a_bit: float
    a_inner: float
    wall_time_s: float = 0.0

    @property
    def weights(self) -> np.ndarray:
        return self.scenarios.weights

    def weight_gradients(self) -> np.ndarray:
        """(K, 3) d w_k / d z (only f_c moves the weights)."""
        g = np.zeros((self.weights.size, 3))
        g[:, 0] = self.scenarios.d_weights
        return g

    # -- per-scenario limit quantities g_k and their gradients ------------------------------
    def limit_values(self, name: str, exact: bool = False) -> np.ndarray:
        if name == "stick_slip":
            return self.values["severity" if exact else "severity_smooth"]
        if name == "buckling":
            return self.values["wob_max" if exact else "wob_max_smooth"] / self.critical_bit_force
        if name == "hole_cleaning":
            r = self.values["rop"] * self.a_bit
            return r / (r + self.flow_rate)
        if name == "pump":
            return np.full(self.weights.size, self.pump_pressure)
        raise KeyError(f"limit: got {name!r}, expected stick_slip, buckling, hole_cleaning, pump")

    def limit_gradients(self, name: str) -> np.ndarray:
        """(K, 3) gradients of the smooth limit quantities w.r.t. z."""
        if self.gradients is None:
            raise ValueError("gradients: this evaluation was made without derivatives")
        K = self.weights.size
        if name == "stick_slip":
            return self.gradients["severity_smooth"]
        if name == "buckling":
            w = self.values["wob_max_smooth"]
            g = self.gradients["wob_max_smooth"] / self.critical_bit_force
            g = g.copy()
            g[:, 1] -= w * self.critical_bit_force_grad / self.critical_bit_force**2
            return g
        if name == "hole_cleaning":
            rop = self.values["rop"]
            a = self.a_bit
            q = self.flow_rate
            denom = (rop * a + q) ** 2
            g = self.gradients["rop"] * (a * q / denom)[:, None]
            g = g.copy()
            g[:, 1] -= rop * a * self.a_inner / denom  # dQ/dU = A_i
            return g
        if name == "pump":
            g = np.zeros((K, 3))
            g[:, 1] = self.pump_pressure_grad
            return g
        raise KeyError(f"limit: got {name!r}, expected stick_slip, buckling, hole_cleaning, pump")

    def expected_rop(self) -> float:
        return float(self.weights @ self.values["rop"])

    def to_dict(self) -> dict:
        return {
            "z": self.z.tolist(),
            "deviations_n": self.scenarios.deviations.tolist(),
            "weights": self.weights.tolist(),
            "values": {k: v.tolist() for k, v in self.values.items()},
            "critical_bit_force_n": self.critical_bit_force,
            "flow_rate_m3_per_s": self.flow_rate,
            "pump_pressure_pa": self.pump_pressure,
            "expected_rop_m_per_s": self.expected_rop(),
        }


@dataclass
class ScenarioEvaluator:
    """Compiled quantity Functions of a study and the evaluation of z (module docstring).

    Build with :meth:`from_study`. ``nominal=True`` gives the nominal problem (W_0 = w_0).
    Counts the simulations it ran (``simulations``, ``gradient_simulations``).
    """

    study: object
    nominal: bool
    model: object
    system: object
    fun: object
    jac: object
    crit: CriticalBitForce
    rule: object
    pump_coefficient: float
    a_bit: float
    a_inner: float
    simulations: int = 0
    gradient_simulations: int = 0
    build_time_s: float = 0.0
    cache: dict = field(default_factory=dict)

    @classmethod
    def from_study(cls, study, nominal: bool = False, compiler: str | None = "auto"):
        t0 = time.perf_counter()
        case = study.case
        model = build_model(case)
        opts = study.dynamics_options()
        rs = reduced_system(case, model.reduced, opts)
        sym = build_functions(rs)
        t_a, t_b = study.window
        win = Window(t_a, t_b, opts.dt)
        sm = {lim.name: lim for lim in study.limits}
        tau_w = sm["stick_slip"].smoothing or 0.1
        tau_f = sm["buckling"].smoothing or 100.0
        fun = quantity_function(rs, sym, win, tau_w, tau_f)
        jac = jacobian_function(fun)
        rule = (
            (lambda fc: nominal_scenarios(fc, case.hook_load.maximum))
            if nominal
            else (scenario_rule(study))
        )
        # the scenarios' Functions mapped over the rule's K scenarios (one call per evaluation)
        K = rule(float(study.start_point()[0])).weights.size
        fun_c = compiled(fun.map(K), compiler).function
        jac_c = compiled(jac.map(K), compiler).function
        crit = CriticalBitForce(model, float(study.inlet_velocity.upper) * 1.05)
        fl1 = fluid_state(case, model.fe.mesh, 1.0)
        return cls(
            study=study,
            nominal=nominal,
            model=model,
            system=rs,
            fun=fun_c,
            jac=jac_c,
            crit=crit,
            rule=rule,
            pump_coefficient=float(fl1.pump_pressure),
            a_bit=math.pi * case.borehole.diameter**2 / 4,
            a_inner=float(case.sections[0].inner_area),
            build_time_s=time.perf_counter() - t0,
        )

    def evaluate(self, z, derivatives: bool = True) -> Evaluation:
        """The quantities at z = (f_c, U_in, Omega) (SI), with gradients if asked."""
        z = np.asarray(z, float).copy()
        key = (tuple(z.tolist()), bool(derivatives))
        if key in self.cache:
            return self.cache[key]
        t0 = time.perf_counter()
        sc = self.rule(float(z[0]))
        K = sc.weights.size
        P = np.empty((4, K))
        P[:3] = z[:, None]
        P[3] = sc.deviations
        grads = {n: np.empty((K, 3)) for n in ("rop", "severity_smooth", "wob_max_smooth")}
        idx = {n: QUANTITIES.index(n) for n in grads}
        if derivatives:
            q, dq = self.jac(P)
            dq = np.array(dq)  # (len(QUANTITIES), 4 K): scenario k in columns 4k .. 4k + 3
            self.gradient_simulations += K
            for k in range(K):
                blk = dq[:, 4 * k : 4 * k + 4]
                for n, i in idx.items():
                    g = blk[i, :3].copy()
                    g[0] += blk[i, 3] * sc.d_deviations[k]  # dW_k depends on f_c
                    grads[n][k] = g
        else:
            q = self.fun(P)
            self.simulations += K
        vals = np.array(q).T  # (K, len(QUANTITIES))
        u = float(z[1])
        ev = Evaluation(
            z=z,
            scenarios=sc,
            values={n: vals[:, i].copy() for i, n in enumerate(QUANTITIES)},
            gradients=grads if derivatives else None,
            critical_bit_force=self.crit(u),
            critical_bit_force_grad=self.crit.derivative(u),
            flow_rate=u * self.a_inner,
            pump_pressure=self.pump_coefficient * u * u,
            pump_pressure_grad=2 * self.pump_coefficient * u,
            a_bit=self.a_bit,
            a_inner=self.a_inner,
            wall_time_s=time.perf_counter() - t0,
        )
        self.cache[key] = ev
        if derivatives:
            self.cache[(key[0], False)] = ev
        if len(self.cache) > 64:
            self.cache.pop(next(iter(self.cache)))
        return ev


__all__ = ["CHANCE_WIDTH", "Evaluation", "LIMIT_QUANTITY", "ScenarioEvaluator"]
