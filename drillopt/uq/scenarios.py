"""Batches of scenarios: many runs of one setpoint that differ in the hook-load deviation.

A scenario is one realisation of the stochastic reduced equations (docs/model.md section 8): the
setpoint (f_c, U_in, Omega) is shared, the hook load W_0 = w_0 + dW differs, and the dynamics see
only dW (a hook load above its mean lifts the string). :class:`ScenarioRunner` evaluates them in
batches of ``batch`` scenarios that advance in lockstep through the rollout engine
(:class:`drillopt.dynamics.engine.Engine`, :mod:`drillopt.dynamics.kernel`): the state a 3n x B
block, the linear algebra matrix-matrix, and only the series kept and the window reductions
leaving the compiled kernel.

Every scenario's numbers are independent of the batch it is in: the kernel's arithmetic is the
same column by column, and a batch that is not full is padded with copies of its last
scenario, whose results are dropped. The same deviation therefore gives the same bits whatever
the batch, the executor or the number of workers (tests/test_montecarlo.py checks it), and the
same bits as :func:`drillopt.dynamics.simulation.simulate` (a batch of one of the same kernel).

A scenario that diverges (not finite, or a sum of |state entries| above
``drillopt.dynamics.kernel.DIVERGENCE_LIMIT``) or whose correction does not converge is stopped
there: its status says why and when, its series are NaN from that step on, and the other
scenarios of the batch go on.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from drillopt.dynamics.compile import CompiledFunction
from drillopt.dynamics.engine import Engine, check_window
from drillopt.dynamics.simulation import DEFAULT_CHUNK, Simulator, simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.reduced.model import Model
from drillopt.uq.inputs import UncertainInput, apply_inputs, realisation_matrices

#: time series kept per scenario (name -> unit); the per-node ones are reduced to their maximum
#: over the nodes at each instant
SERIES = {
    "rop": "m/s",
    "bit_speed": "rad/s",
    "torque_on_bit": "N m",
    "force_on_bit": "N",
    "top_drive_torque": "N m",
    "max_lateral_displacement": "m",
    "max_contact_force": "N",
}
#: scalar metrics per scenario (see :func:`drillopt.dynamics.results.series_metrics`)
METRICS = (
    "mean_rop_m_per_s",
    "stick_slip_severity",
    "stick_time_fraction",
    "mean_wob_n",
    "max_wob_n",
    "min_bit_speed_rad_per_s",
    "max_bit_speed_rad_per_s",
    "negative_rop_fraction",
    "max_top_drive_torque_n_m",
    "max_top_drive_power_w",
    "mean_mse_pa",
    "max_lateral_displacement_m",
    "max_contact_force_n",
    "max_iterations",
    "mean_iterations",
)
#: status codes of a scenario
STATUS = {"not run": -1, "ok": 0, "diverged": 1, "not converged": 2}


@dataclass
class ScenarioBatch:
    """Results of a batch of scenarios (plain NumPy data).

    Attributes
    ----------
    deviations : numpy.ndarray
        (b,) hook-load deviations dW = W_0 - w_0 (N).
    hook_load : numpy.ndarray
        (b,) hook loads W_0 = w_2 - f_c + dW (N).
    time : numpy.ndarray
        (T,) saved instants (s): every ``save_every``-th step.
    series : dict
        name -> (b, T) arrays of :data:`SERIES` at the saved instants.
    iterations : numpy.ndarray
        (b, T) correction iterations of the step that ends at each saved instant (int16).
    metrics : dict
        name -> (b,) arrays of :data:`METRICS` over the runner's window, from the series at every
        step (not only the saved ones); NaN for a scenario that failed.
    status : numpy.ndarray
        (b,) :data:`STATUS` codes (int8).
    failure_time : numpy.ndarray
        (b,) time of the first failed step (s), NaN when the scenario ran to the end.
    wall_time_s : float
        Wall time of the batch.
    """

    deviations: np.ndarray
    hook_load: np.ndarray
    time: np.ndarray
    series: dict[str, np.ndarray]
    iterations: np.ndarray
    metrics: dict[str, np.ndarray]
    status: np.ndarray
    failure_time: np.ndarray
    wall_time_s: float = 0.0
    messages: list[str] = field(default_factory=list)

    @property
    def size(self) -> int:
        return int(self.deviations.size)


def _check_positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name}: got {value!r}, expected an integer >= 1")
    return int(value)


class ScenarioRunner:
    """The compiled rollout of one case mapped over a batch of hook-load deviations.

    Parameters
    ----------
    case : Case
        The drill-string case (its operating point is the basis' reference and the default
        setpoint).
    options : DynamicsOptions, optional
        Time step, end time and force options (default :class:`DynamicsOptions`).
    batch : int
        Scenarios per call of the mapped rollout.
    compiler : str or None
        "auto" (compile to C, cached; the virtual machine when no compiler is found) or None.
    model : Model, optional
        The case's model, if already built.
    chunk : int
        Steps per call.
    save_every : int
        Keep every ``save_every``-th step of the series (metrics use every step).
    window : (float, float), optional
        Window of the metrics (default: the whole run).
    stresses : bool
        Also the metric ``max_von_mises_pa``: the largest von Mises stress along the string over
        the window (:func:`drillopt.lateral.stress.modal_stresses` on every step's modal
        coordinates, the case's stress-concentration factor; no fatigue counting).
    fatigue : bool
        Also (implies ``stresses``) the metrics ``fatigue_damage_per_hour`` and
        ``fatigue_hot_spot_x_m``: the largest Miner damage rate along the string over the window
        (rainflow counting of the fibre stress, the case's S-N curve and factor:
        :func:`drillopt.lateral.stress.modal_stresses`) and where it is.
    scf : float, optional
        The stress-concentration factor k_t >= 1 of those stresses (default: the case's
        ``[fatigue] scf``).
    """

    def __init__(
        self,
        case: Case,
        options: DynamicsOptions | None = None,
        batch: int = 16,
        compiler: str | None = "auto",
        model: Model | None = None,
        chunk: int = DEFAULT_CHUNK,
        save_every: int = 1,
        window: tuple[float, float] | None = None,
        stresses: bool = False,
        fatigue: bool = False,
        scf: float | None = None,
    ) -> None:
        self.batch = _check_positive_int("batch", batch)
        for name, flag in (("stresses", stresses), ("fatigue", fatigue)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"{name}: got {flag!r}, expected True or False")
        self.fatigue = bool(fatigue)
        finite = isinstance(scf, (int, float)) and np.isfinite(scf)
        if scf is not None and not (finite and scf >= 1):
            raise ValueError(f"scf: got {scf!r}, expected a stress-concentration factor >= 1")
        self.scf = None if scf is None else float(scf)
        self.stresses = bool(stresses) or self.fatigue
        self.save_every = _check_positive_int("save_every", save_every)
        t0 = time.perf_counter()
        self.sim: Simulator = simulator(
            case, options, model, compiler, chunk, compile_rollout=False
        )
        opts = self.sim.system.options
        self.window = None if window is None else check_window(window, opts.n_steps * opts.dt)
        # the lockstep kernel over the batch; only the series kept and the reductions leave it
        self.engine = Engine(
            self.sim.system,
            self.sim.symbolic,
            self.sim.setup,
            self.batch,
            self.sim.chunk,
            (*SERIES, "iterations", *(("state",) if self.stresses else ())),
            compiler,
        )
        self.mapped: CompiledFunction = self.engine.compiled
        self.build_time_s = time.perf_counter() - t0

    @property
    def case(self) -> Case:
        return self.sim.case

    @property
    def options(self) -> DynamicsOptions:
        return self.sim.system.options

    @property
    def backend(self) -> str:
        return self.mapped.backend

    def saved_time(self) -> np.ndarray:
        """Instants (s) of the saved series."""
        o = self.options
        return np.arange(0, o.n_steps + 1, self.save_every) * o.dt

    def run(
        self,
        deviations: Sequence[float] | np.ndarray,
        bit_force: float | None = None,
        rotary_speed: float | None = None,
        inlet_velocity: float | None = None,
        inputs: Sequence[UncertainInput] = (),
        values: np.ndarray | None = None,
    ) -> ScenarioBatch:
        """Run the scenarios of ``deviations`` (any number; cut into batches) at one setpoint.

        Parameters
        ----------
        deviations : array_like
            Hook-load deviations dW = W_0 - w_0 (N), one per scenario.
        bit_force, rotary_speed, inlet_velocity : float, optional
            The shared setpoint (N, rad/s, m/s); defaults from the case.
        inputs : sequence of UncertainInput
            Other uncertain inputs (:mod:`drillopt.uq.inputs`), their values in ``values``.
        values : numpy.ndarray, optional
            (scenarios, len(inputs)) values of the inputs in SI. An input that enters the
            matrices must have one value per batch of the runner (build it with ``batch=1``).

        Returns
        -------
        ScenarioBatch
        """
        dev = np.asarray(deviations, float).ravel()
        if dev.size == 0:
            raise ValueError("deviations: got an empty array, expected at least one scenario")
        m = len(inputs)
        vals = np.zeros((dev.size, 0)) if values is None else np.asarray(values, float)
        if vals.ndim != 2 or vals.shape != (dev.size, m):
            raise ValueError(
                f"values: got shape {vals.shape}, expected ({dev.size}, {m}): one row per "
                "scenario, one column per input"
            )
        store = self._store(dev.size)
        parts = [
            self._run_batch(
                dev[i : i + self.batch],
                bit_force,
                rotary_speed,
                inlet_velocity,
                i,
                tuple(inputs),
                vals[i : i + self.batch],
                store,
            )
            for i in range(0, dev.size, self.batch)
        ]
        return parts[0] if len(parts) == 1 else self._joined(dev, parts, store)

    def _store(self, count: int) -> dict[str, np.ndarray] | None:
        """The series buffers that ``count`` scenarios in several batches share (the kernel
        writes each batch into its columns: no joining copy), or None: one batch, the stresses'
        states (kept per batch), every ``save_every``-th step, or CasADi's code of the kernel."""
        if count <= self.batch or self.stresses or self.save_every != 1:
            return None
        return self.engine.series_store(count)

    @staticmethod
    def _joined(
        dev: np.ndarray, parts: list[ScenarioBatch], store: dict[str, np.ndarray] | None = None
    ) -> ScenarioBatch:
        """The batches ``parts`` of the scenarios ``dev`` as one ScenarioBatch (their series
        views of ``store`` when they share it)."""
        if store is not None:
            steps = parts[0].time.size
            series = {k: store[k][:steps, : dev.size, 0].T for k in SERIES}
        else:
            series = {k: np.concatenate([b.series[k] for b in parts]) for k in SERIES}
        return ScenarioBatch(
            deviations=dev,
            hook_load=np.concatenate([b.hook_load for b in parts]),
            time=parts[0].time,
            series=series,
            iterations=np.concatenate([b.iterations for b in parts]),
            metrics={k: np.concatenate([b.metrics[k] for b in parts]) for k in parts[0].metrics},
            status=np.concatenate([b.status for b in parts]),
            failure_time=np.concatenate([b.failure_time for b in parts]),
            wall_time_s=sum(b.wall_time_s for b in parts),
            messages=[m for b in parts for m in b.messages],
        )

    def _run_batch(
        self,
        dev,
        bit_force,
        rotary_speed,
        inlet_velocity,
        offset=0,
        inputs=(),
        values=None,
        store=None,
    ) -> ScenarioBatch:
        """One batch; ``offset`` is the index of its first scenario in the caller's list (and
        its first column in ``store``, the series buffers of :meth:`_store`)."""
        t_wall = time.perf_counter()
        sim, rs = self.sim, self.sim.system
        # every scenario's setpoint is checked (hook load >= 0) before any work
        P = np.stack([sim.parameters(bit_force, rotary_speed, inlet_velocity, d) for d in dev])
        if inputs:
            P = apply_inputs(self.case, P, inputs, values)
        matrices = None
        names = [u.parameter for u in inputs]
        if "model_matrices" in names:
            # the run's own random matrices around the nominal ones at its p
            from drillopt.dynamics.reference import NumpyReference

            if P.shape[0] != 1:
                raise ValueError(
                    f"batch: got {self.batch}, expected 1 with random matrices (model_matrices: "
                    "the matrices are shared by a batch)"
                )
            j = names.index("model_matrices")
            ref = NumpyReference(rs, P[0])
            matrices = realisation_matrices(values[0, j], inputs[j].deltas, ref.M, ref.C, ref.K)
        return self._run_rows(P, matrices, offset, t_wall, store)

    def run_vectors(self, P: np.ndarray) -> ScenarioBatch:
        """Run scenarios given as whole parameter vectors (cut into batches).

        Parameters
        ----------
        P : numpy.ndarray
            (scenarios, N_PARAMETERS) rows p in the order of
            :data:`drillopt.dynamics.system.PARAMETERS` (the setpoint, the top drive's gains,
            the hook-load deviation and the model parameters), as the optimiser builds them;
            the entries :data:`~drillopt.dynamics.system.SHARED_ENTRIES` must be the same in
            every row of a batch (the engine says which differ).

        Returns
        -------
        ScenarioBatch
            As :meth:`run`; the deviations are the rows' entry ``hook_load_deviation``.
        """
        from drillopt.dynamics.system import N_PARAMETERS

        P = np.asarray(P, float)
        if P.ndim != 2 or P.shape[1] != N_PARAMETERS or P.shape[0] == 0:
            raise ValueError(
                f"P: got shape {P.shape}, expected (scenarios, {N_PARAMETERS}): one parameter "
                "vector per row"
            )
        store = self._store(P.shape[0])
        parts = [
            self._run_rows(P[i : i + self.batch], None, i, time.perf_counter(), store)
            for i in range(0, P.shape[0], self.batch)
        ]
        return parts[0] if len(parts) == 1 else self._joined(P[:, 3].copy(), parts, store)

    def _run_rows(self, P, matrices, offset, t_wall, store=None) -> ScenarioBatch:
        """The rows P (one batch at most) on the engine; ``offset`` and ``store`` as in
        :meth:`_run_batch`."""
        sim, rs = self.sim, self.sim.system
        h = rs.options.dt
        dev = P[:, 3]
        run = self.engine.run(
            P,
            matrices=matrices,
            window=self.window,
            stop_on_nonconvergence=sim.stop_on_nonconvergence,
            save_every=self.save_every,
            store=store,
            column=offset if store is not None else 0,
        )
        fail_t = np.where(run.failure_step >= 0, run.failure_step * h, np.nan)
        messages = []
        for k in np.flatnonzero(run.status > 0):
            step = int(run.failure_step[k])
            what = (
                "diverged"
                if run.status[k] == STATUS["diverged"]
                else (f"did not converge ({rs.options.method})")
            )
            messages.append(
                f"scenario {offset + k} (dW = {dev[k]:g} N) {what} at t = {step * h:.6g} s "
                f"(step {step})"
            )
        metrics = {name: run.metrics[name].astype(float) for name in METRICS}
        if self.stresses:
            metrics.update(self._lateral_metrics(run, P))
        run.series.pop("state", None)  # the states stay here
        return ScenarioBatch(
            deviations=dev.copy(),
            hook_load=rs.hook_load_max - P[:, 0] + P[:, 3],
            time=run.steps * h,
            series={k: run.series[k] for k in SERIES},
            iterations=run.series["iterations"],
            metrics=metrics,
            status=run.status.astype(np.int8),
            failure_time=fail_t,
            wall_time_s=time.perf_counter() - t_wall,
            messages=messages,
        )

    def _lateral_metrics(self, run, P: np.ndarray) -> dict[str, np.ndarray]:
        """Each column's largest von Mises stress (Pa) over the window and, with ``fatigue``,
        its largest damage rate (1/h) and where it is (m); NaN where the run failed."""
        from drillopt.lateral.stress import modal_stresses

        states = run.series["state"]
        n = self.sim.system.n
        t = np.arange(states.shape[1]) * self.save_every * self.sim.system.options.dt
        names = ("max_von_mises_pa",) + (
            ("fatigue_damage_per_hour", "fatigue_hot_spot_x_m") if self.fatigue else ()
        )
        out = {name: np.full(states.shape[0], np.nan) for name in names}
        for c in range(states.shape[0]):
            # a failed run has no states from its failure on; one that did not converge but
            # went on (stop_on_nonconvergence False: the optimiser's fatigue runs) has them all
            stopped = self.sim.stop_on_nonconvergence
            went_on = run.status[c] == STATUS["not converged"] and not stopped
            if run.status[c] != 0 and not went_on:
                continue
            st = modal_stresses(
                states[c, :, :n],
                t,
                self.sim.model,
                float(P[c, 0]),
                float(P[c, 1]),
                self.window,
                scf=self.scf,
                fatigue=self.fatigue,
            )
            out["max_von_mises_pa"][c] = float(st.max_von_mises.max())
            if self.fatigue:
                j = int(np.argmax(st.damage_per_hour))
                out["fatigue_damage_per_hour"][c] = float(st.damage_per_hour[j])
                out["fatigue_hot_spot_x_m"][c] = float(st.x[j])
        return out


__all__ = ["METRICS", "SERIES", "STATUS", "ScenarioBatch", "ScenarioRunner"]
