"""The robust (and the nominal) setpoint problem of a study, evaluated with exact derivatives.

Decision z = (f_c, U_in, Omega) in SI (the order of the model's parameter vector); the solvers
work on s = (z - lower) / (upper - lower) in [0, 1]^3. At z, :class:`ScenarioEvaluator` builds the
scenarios of the study's rule (:mod:`drillopt.optim.rules`; one scenario dW = 0 for the nominal
problem), runs them through the compiled quantity Function, or its forward sensitivities along
the three decisions, mapped over the scenarios (CasADi ``map``, one call per evaluation;
:mod:`drillopt.optim.quantities`) and returns an :class:`Evaluation`: per-scenario values and
their gradients w.r.t. z, the chain rule through p_k = (f_c, U_in, Omega, dW_k(f_c)) in the
sensitivities' seeds, and the weights with their gradients.

The per-scenario limit quantities g_k and the risk measures that constrain them are the
registries of :mod:`drillopt.optim.limits` and :mod:`drillopt.optim.risk`; an evaluation
computes each limit's arrays once (:meth:`Evaluation.limit`).

The model and the critical bit force f_c,cr(U_in) (:class:`CriticalBitForce`, fitted over
[0, 1.05 U_max], U_max the upper flow bound) are the study's own when its loading built them
(``study.model``, ``study.critical_bit_force``, shared with the study's validation), else built
here (:func:`study_model`, :func:`study_critical_bit_force`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from cachetools import FIFOCache

from drillopt.dynamics.compile import compiled
from drillopt.dynamics.newmark import build_functions
from drillopt.dynamics.system import N_PARAMETERS, reduced_system
from drillopt.fe.fluid import fluid_state
from drillopt.optim.lateralq import (
    LATERAL_QUANTITIES,
    LATERAL_SMOOTH,
    LateralSettings,
    stress_data,
)
from drillopt.optim.limits import (
    BUCKLING,
    CONTACT_FORCE,
    FATIGUE,
    STICK_SLIP,
    TOP_DRIVE_POWER,
    TOP_DRIVE_TORQUE,
    VON_MISES,
    LimitArrays,
    LimitKind,
    limit_kind,
)
from drillopt.optim.parallel import ScenarioPool, ScenarioSpec
from drillopt.optim.quantities import (
    QUANTITIES,
    SMOOTH,
    Window,
    quantity_function,
    sensitivity_function,
)
from drillopt.optim.rules import ScenarioSet, nominal_scenarios, scenario_rule
from drillopt.reduced.critical import CRITICAL_FLOW_MARGIN, CriticalBitForce
from drillopt.reduced.model import Model, build_model
from drillopt.uq.inputs import apply_inputs

if TYPE_CHECKING:
    from drillopt.optim.study import Study

#: evaluations kept per evaluator (the solvers revisit their last iterates), oldest out first
EVALUATION_CACHE = 64


def study_model(study: Study) -> Model:
    """The reduced model of the study's case: ``study.model`` if its loading built it for this
    case (a study changed since, ``dataclasses.replace(study, case=...)``, gets a new one)."""
    model = getattr(study, "model", None)
    return model if model is not None and model.case == study.case else build_model(study.case)


def study_critical_bit_force(study: Study, model: Model | None = None) -> CriticalBitForce:
    """f_c,cr(U_in) over [0, CRITICAL_FLOW_MARGIN U_max]: ``study.critical_bit_force`` if its
    loading built it for this case and flow range, else fitted on ``model`` (by default
    :func:`study_model`).

    A plain function given to the study's loading as its critical bit force (no derivative) is
    not used: the fit is built.
    """
    u_max = float(study.inlet_velocity.upper) * CRITICAL_FLOW_MARGIN
    crit = getattr(study, "critical_bit_force", None)
    if isinstance(crit, CriticalBitForce) and crit.case == study.case and crit.u_max == u_max:
        return crit
    if model is None:
        model = study_model(study)
    return CriticalBitForce(model, u_max)


def study_temperatures(study: Study) -> tuple[float, float, float, float]:
    """The smooth maxima's temperatures (tau_w rad/s, tau_f N, tau_T N m, tau_P W): each limit's
    ``smoothing`` in the study, else its kind's default."""
    out = []
    for kind in (STICK_SLIP, BUCKLING, TOP_DRIVE_TORQUE, TOP_DRIVE_POWER):
        try:
            tau = study.limit(kind.name).smoothing
        except KeyError:  # a study made in code with fewer limits
            tau = None
        out.append(float(tau or kind.smoothing))
    return tuple(out)


def study_lateral(study: Study, model: Model | None = None) -> LateralSettings | None:
    """The lateral quantities a study's enabled limits need (None: none; they then cost
    nothing): the contact-force maximum for ``contact_force``, the von Mises maximum with the
    limit's stress-concentration factor for ``von_mises`` (on ``model``, by default
    :func:`study_model`), each at its limit's ``smoothing`` or its kind's default."""
    on = {lim.name: lim for lim in study.enabled_limits()}
    contact, vm = on.get(CONTACT_FORCE.name), on.get(VON_MISES.name)
    if contact is None and vm is None:
        return None
    stress = None
    if vm is not None:
        stress = stress_data(model if model is not None else study_model(study), vm.scf or 1.0)
    return LateralSettings(
        contact=contact is not None,
        stress=stress,
        tau_contact=float((contact.smoothing if contact else None) or CONTACT_FORCE.smoothing),
        tau_stress=float((vm.smoothing if vm else None) or VON_MISES.smoothing),
    )


@dataclass
class Evaluation:
    """The problem's quantities at one decision z (plain data, SI).

    Attributes
    ----------
    z : numpy.ndarray
        (f_c, U_in, Omega) and the free gains (the study's decisions).
    scenarios : ScenarioSet
        dW_k, weights and their f_c-derivatives.
    values : dict
        name -> (K,) per-scenario values of :data:`QUANTITIES` (the lateral ones only when the
        evaluator computes them, :func:`study_lateral`).
    gradients : dict
        name -> (K, d) d value / d z for the smooth quantities (:data:`SMOOTH` and the lateral
        ones computed), when derivatives were asked for.
    critical_bit_force, critical_bit_force_grad : float
        f_c,cr(U_in) (N) and d f_c,cr / d U_in.
    flow_rate : float
        Q (m3/s).
    pump_pressure, pump_pressure_grad : float
        p_cte (Pa) and d p_cte / d U_in.
    a_bit, a_inner : float
        The hole's cross-section pi D_ch^2 / 4 and the top section's inner area (m2).
    wall_time_s : float
        Time of the evaluation.
    rated_torque, rated_power : float
        The rig's top-drive ratings (N m, W; ``[rig]`` of the case).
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
    rated_torque: float = float("nan")
    rated_power: float = float("nan")
    _limits: dict[str, LimitArrays] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def weights(self) -> np.ndarray:
        return self.scenarios.weights

    def weight_gradients(self) -> np.ndarray:
        """(K, d) d w_k / d z (only f_c moves the weights)."""
        g = np.zeros((self.weights.size, self.z.size))
        g[:, 0] = self.scenarios.d_weights
        return g

    def limit(self, kind: LimitKind | str) -> LimitArrays:
        """The per-scenario arrays of a limit kind (or of the kind registered under a name),
        computed once per evaluation (:mod:`drillopt.optim.limits`)."""
        if isinstance(kind, str):
            kind = limit_kind(kind)
        arrays = self._limits.get(kind.name)
        if arrays is None:
            arrays = self._limits[kind.name] = kind.evaluate(self)
        return arrays


@dataclass
class ScenarioEvaluator:
    """Compiled quantity Functions of a study and the evaluation of z (module docstring).

    Build with :meth:`from_study`. ``nominal=True`` gives the nominal problem (W_0 = w_0).
    Counts the simulations it ran (``simulations``, ``gradient_simulations``). ``fun`` and
    ``jac`` are the compiled Functions mapped over the scenarios, None when a ``pool`` of
    workers evaluates them.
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
    cache: FIFOCache = field(default_factory=lambda: FIFOCache(maxsize=EVALUATION_CACHE))
    #: workers that evaluate the scenarios (:mod:`drillopt.optim.parallel`); None: this process
    pool: ScenarioPool | None = None
    #: the lateral quantities computed (:func:`study_lateral`); None: none
    lateral: LateralSettings | None = None
    #: the runs with their states for the fatigue limit (:func:`fatigue_runner`); None: none
    fatigue: object = None

    @classmethod
    def from_study(
        cls,
        study: Study,
        nominal: bool = False,
        compiler: str | None = "auto",
        workers: int | None = None,
        executor: str = "processes",
        scheduler: str | None = None,
        derivatives: bool = True,
    ) -> ScenarioEvaluator:
        """Build (or load from the code cache) the compiled Functions of a study's problem.

        Parameters
        ----------
        study : drillopt.optim.study.Study
            The study; its ``model`` and ``critical_bit_force``, when its loading built them,
            are used as they are.
        nominal : bool
            The nominal problem (one scenario W_0 = w_0) instead of the study's rule.
        compiler : str or None
            The C compiler of :func:`drillopt.dynamics.compile.compiled` (None: CasADi's
            virtual machine).
        workers : int, optional
            More than 1 (or a Dask ``scheduler``): the scenarios of each evaluation run in
            parallel on that many workers (:class:`drillopt.optim.parallel.ScenarioPool`), with
            the same numbers as in this process.
        executor : {"processes", "dask"}
            Where the workers run.
        scheduler : str, optional
            Address of a running Dask scheduler (implies ``executor="dask"``).
        derivatives : bool
            Build the forward sensitivities too (False: values only, for the derivative-free
            solver; :meth:`evaluate` with derivatives then raises).
        """
        if workers is not None and (
            isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
        ):
            raise ValueError(f"workers: got {workers!r}, expected an integer >= 1")
        t0 = time.perf_counter()
        case = study.case
        model = study_model(study)
        opts = study.dynamics_options()
        rs = reduced_system(case, model.reduced, opts)
        sym = build_functions(rs)
        t_a, t_b = study.window
        win = Window(t_a, t_b, opts.dt)
        temps = study_temperatures(study)
        lat = study_lateral(study, model)
        rule = (
            (lambda fc: nominal_scenarios(fc, case.hook_load.maximum))
            if nominal
            else (scenario_rule(study))
        )
        K = rule(float(study.start_point()[0])).weights.size
        pool = fun_c = jac_c = None
        if scheduler is not None or (workers is not None and workers > 1):
            # the workers build and compile the single-scenario Functions; nothing here
            spec = ScenarioSpec(
                case, opts, (t_a, t_b), *temps[:2], compiler, *temps[2:], study.n_decisions, lat
            )
            pool = ScenarioPool(
                spec,
                "dask" if scheduler is not None else executor,
                workers if workers is not None else 2,
                scheduler,
                derivatives,
            )
        else:
            tau = dict(zip(("tau_torque", "tau_power"), temps[2:], strict=True))
            tau["lateral"] = lat
            fun = quantity_function(rs, sym, win, *temps[:2], **tau)
            # forward sensitivities along the decisions (the chain rule through
            # dW_k(f_c) is in the seeds: see evaluate)
            # mapped over the rule's K scenarios (one call per evaluation): the map of the
            # compiled single-scenario Function, so that every rule, the nominal problem and
            # the worker processes share one library (a compiled map of K was a library per K,
            # compiled again: about 13 s each for the seed study)
            fun_c = compiled(fun, compiler).function.map(K)
            if derivatives:
                d = study.n_decisions
                jac = sensitivity_function(rs, sym, win, *temps[:2], directions=d, **tau)
                jac_c = compiled(jac, compiler).function.map(K)
        crit = study_critical_bit_force(study, model)
        fl1 = fluid_state(case, model.fe.mesh, 1.0)
        fatigue = fatigue_runner(study, model, K, compiler)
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
            pool=pool,
            lateral=lat,
            fatigue=fatigue,
        )

    def evaluate(self, z: Sequence[float], derivatives: bool = True) -> Evaluation:
        """The quantities at z (SI; the study's :attr:`~drillopt.optim.study.Study.decisions`:
        f_c, U_in, Omega and the free gains), with gradients if asked."""
        z = np.asarray(z, float).copy()
        idx_p = self.study.parameter_indices()
        d = len(idx_p)
        if z.shape != (d,):
            names = ", ".join(dc.name for dc in self.study.decisions)
            raise ValueError(f"z: got shape {z.shape}, expected ({d},): {names}")
        key = (tuple(z.tolist()), bool(derivatives))
        if key in self.cache:
            return self.cache[key]
        t0 = time.perf_counter()
        sc = self.rule(float(z[0]))
        K = sc.weights.size
        P = np.empty((N_PARAMETERS, K))
        # the case's gains (unused if ideal) and model parameters
        P[:] = self.system.default_vector()[:, None]
        P[list(idx_p)] = z[:, None]
        P[3] = sc.deviations
        if self.study.inputs:  # the other uncertain inputs' values in each scenario
            P = apply_inputs(self.study.case, P.T, self.study.inputs, sc.values).T
        # the lateral quantities not computed (NaN) are left out of the evaluation
        skip = set(LATERAL_QUANTITIES) - set(self.lateral.names if self.lateral else ())
        smooth = SMOOTH + tuple(n for n in LATERAL_SMOOTH if n not in skip)
        grads = {n: np.empty((K, d)) for n in smooth}
        idx = {n: QUANTITIES.index(n) for n in grads}
        if derivatives:
            if self.pool is None and self.jac is None:
                raise ValueError(
                    "derivatives: this evaluator was built without sensitivities "
                    "(from_study(..., derivatives=False)); expected derivatives=False"
                )
            # scenario k's seeds: d p_k / d z, with dW_k depending on f_c
            seeds = np.zeros((N_PARAMETERS, d * K))
            for k in range(K):
                seeds[list(idx_p), d * k + np.arange(d)] = 1.0
                seeds[3, d * k] = sc.d_deviations[k]
            q, dq = self.pool.evaluate(P, seeds) if self.pool else self.jac(P, seeds)
            dq = np.array(dq)  # (len(QUANTITIES), d K): scenario k in columns d k .. d k + d - 1
            self.gradient_simulations += K
            for k in range(K):
                blk = dq[:, d * k : d * k + d]
                for n, i in idx.items():
                    grads[n][k] = blk[i].copy()
        else:
            q = self.pool.evaluate(P)[0] if self.pool else self.fun(P)
            self.simulations += K
        vals = np.array(q).T  # (K, len(QUANTITIES))
        values = {n: vals[:, i].copy() for i, n in enumerate(QUANTITIES) if n not in skip}
        if self.fatigue is not None:
            # the same scenarios again with their states (the limit's only source)
            values["fatigue_damage_per_hour"] = self.fatigue.run_vectors(P.T).metrics[
                "fatigue_damage_per_hour"
            ]
        u = float(z[1])
        ev = Evaluation(
            z=z,
            scenarios=sc,
            values=values,
            gradients=grads if derivatives else None,
            critical_bit_force=self.crit(u),
            critical_bit_force_grad=self.crit.derivative(u),
            flow_rate=u * self.a_inner,
            pump_pressure=self.pump_coefficient * u * u,
            pump_pressure_grad=2 * self.pump_coefficient * u,
            a_bit=self.a_bit,
            a_inner=self.a_inner,
            wall_time_s=time.perf_counter() - t0,
            rated_torque=float(self.study.case.rig.rated_torque),
            rated_power=float(self.study.case.rig.rated_power),
        )
        self.cache[key] = ev
        if derivatives:
            self.cache[(key[0], False)] = ev
        return ev


def fatigue_runner(study: Study, model: Model, batch: int, compiler: str | None = "auto"):
    """The runs of a study's scenarios with their states for its ``fatigue`` limit (None when
    it has none enabled): a :class:`~drillopt.uq.scenarios.ScenarioRunner` of the study's case
    and options over its window, ``batch`` scenarios per call, the limit's stress-concentration
    factor (1 unless given), counting the fatigue. A run that does not converge goes on, as the
    scenarios' Functions do (their iterations are capped, not stopped).

    The damage rates are those of ``drillopt simulate --stresses`` of each scenario's run
    (tests/test_optim_fatigue.py). The quantity Functions and these runs are two rollouts of
    the same scenario: equal to round-off, which an impacting, chaotic run can amplify over a
    long window (docs/optimization.md "Lateral limits").
    """
    on = {lim.name: lim for lim in study.enabled_limits()}
    lim = on.get(FATIGUE.name)
    if lim is None:
        return None
    from drillopt.uq.scenarios import ScenarioRunner

    runner = ScenarioRunner(
        study.case,
        study.dynamics_options(),
        batch=batch,
        compiler=compiler,
        model=model,
        window=study.window,
        fatigue=True,
        scf=float(lim.scf or 1.0),
    )
    runner.sim.stop_on_nonconvergence = False
    return runner


__all__ = [
    "Evaluation",
    "ScenarioEvaluator",
    "fatigue_runner",
    "study_critical_bit_force",
    "study_lateral",
    "study_temperatures",
    "study_model",
]
