"""Batches of scenarios: many runs of one setpoint that differ in the hook-load deviation.

A scenario is one realisation of the stochastic reduced equations (docs/model.md section 8): the
setpoint (f_c, U_in, Omega) is shared, the hook load W_0 = w_0 + dW differs, and the dynamics see
only dW (a hook load above its mean lifts the string). :class:`ScenarioRunner` evaluates them in
batches of ``batch`` scenarios per call of the compiled rollout mapped over the batch (CasADi
``map``), so that the per-call overhead is paid once per batch, not once per run.

Every scenario's numbers are independent of the batch it is in: the mapped Function evaluates
the same code column by column, and a batch that is not full is padded with copies of its last
scenario, whose results are dropped. The same deviation therefore gives the same bits whatever
the batch, the executor or the number of workers (tests/test_montecarlo.py checks it).

A scenario that diverges (a state entry above ``DIVERGENCE_LIMIT`` or not finite) or whose
correction does not converge is stopped there: its status says why and when, its series are NaN
from that step on, and the other scenarios of the batch go on.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from drillopt.dynamics.compile import CompiledFunction, compiled
from drillopt.dynamics.newmark import CONSTANTS
from drillopt.dynamics.results import series_metrics
from drillopt.dynamics.simulation import (
    DEFAULT_CHUNK,
    DIVERGENCE_LIMIT,
    Simulator,
    simulator,
    state_series,
)
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.reduced.model import Model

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
    ) -> None:
        self.batch = _check_positive_int("batch", batch)
        self.save_every = _check_positive_int("save_every", save_every)
        t0 = time.perf_counter()
        self.sim: Simulator = simulator(
            case, options, model, compiler, chunk, compile_rollout=False
        )
        opts = self.sim.system.options
        if window is not None:
            t_a, t_b = (float(w) for w in window)
            if not (0.0 <= t_a < t_b <= opts.n_steps * opts.dt + 1e-12):
                raise ValueError(
                    f"window: got ({t_a!r}, {t_b!r}), expected 0 <= t_a < t_b <= t_end = "
                    f"{opts.n_steps * opts.dt:g} s"
                )
            window = (t_a, t_b)
        self.window = window
        roll = self.sim.symbolic.rollout(self.sim.chunk)
        # inputs (x0, t0, p, *CONSTANTS): x0, p and f_const (it holds dW) differ per scenario,
        # the rest depends on the shared setpoint only and is passed once
        per_scenario = {0, 2, 3 + CONSTANTS.index("f_const")}
        self._shared = [i for i in range(roll.n_in()) if i not in per_scenario]
        mapped = roll.map(f"{roll.name()}_x{self.batch}", "serial", self.batch, self._shared, [])
        self.mapped: CompiledFunction = compiled(mapped, compiler)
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
    ) -> ScenarioBatch:
        """Run the scenarios of ``deviations`` (any number; cut into batches) at one setpoint.

        Parameters
        ----------
        deviations : array_like
            Hook-load deviations dW = W_0 - w_0 (N), one per scenario.
        bit_force, rotary_speed, inlet_velocity : float, optional
            The shared setpoint (N, rad/s, m/s); defaults from the case.

        Returns
        -------
        ScenarioBatch
        """
        dev = np.asarray(deviations, float).ravel()
        if dev.size == 0:
            raise ValueError("deviations: got an empty array, expected at least one scenario")
        parts = [
            self._run_batch(dev[i : i + self.batch], bit_force, rotary_speed, inlet_velocity, i)
            for i in range(0, dev.size, self.batch)
        ]
        if len(parts) == 1:
            return parts[0]
        return ScenarioBatch(
            deviations=dev,
            hook_load=np.concatenate([b.hook_load for b in parts]),
            time=parts[0].time,
            series={k: np.concatenate([b.series[k] for b in parts]) for k in SERIES},
            iterations=np.concatenate([b.iterations for b in parts]),
            metrics={k: np.concatenate([b.metrics[k] for b in parts]) for k in METRICS},
            status=np.concatenate([b.status for b in parts]),
            failure_time=np.concatenate([b.failure_time for b in parts]),
            wall_time_s=sum(b.wall_time_s for b in parts),
            messages=[m for b in parts for m in b.messages],
        )

    def _run_batch(
        self, dev, bit_force, rotary_speed, inlet_velocity, offset: int = 0
    ) -> ScenarioBatch:
        """One batch; ``offset`` is the index of its first scenario in the caller's list."""
        t_wall = time.perf_counter()
        sim, rs = self.sim, self.sim.system
        n, B, b = rs.n, self.batch, dev.size
        opts = rs.options
        n_steps, h, chunk = opts.n_steps, opts.dt, sim.chunk
        # every scenario's setpoint is checked (hook load >= 0) before any work
        P = np.stack([sim.parameters(bit_force, rotary_speed, inlet_velocity, d) for d in dev])
        P = np.concatenate([P, np.repeat(P[-1:], B - b, axis=0)])  # pad with the last scenario
        i_fc = CONSTANTS.index("f_const")
        outs = [sim.setup.function(p) for p in P]
        consts = [np.array(c.nonzeros(), float) for c in outs[0][:-1]]
        x = np.stack([np.array(o[-1].nonzeros(), float) for o in outs])  # (B, 3n)
        x_start = x.copy()
        f_const = np.stack([np.array(o[i_fc].nonzeros(), float) for o in outs])
        t_start = np.zeros(1)
        args = {0: x, 1: t_start, 2: np.ascontiguousarray(P), 3 + i_fc: f_const}
        for i in self._shared:
            if i >= 3:
                args[i] = consts[i - 3]
        # zero-copy buffers (a C-ordered (B m, k) array is a k x (B m) CasADi matrix; map
        # concatenates the scenarios' outputs horizontally)
        X = np.empty((B * chunk, 3 * n))
        lam = np.empty(B * chunk)
        its = np.empty(B * chunk)
        conv = np.empty(B * chunk)
        buf, trigger = self.mapped.function.buffer()
        for i, a in args.items():
            buf.set_arg(i, memoryview(a))
        for i, r in enumerate((X, lam, its, conv)):
            buf.set_res(i, memoryview(r))
        Xv, lamv = X.reshape(B, chunk, 3 * n), lam.reshape(B, chunk)
        itsv, convv = its.reshape(B, chunk), conv.reshape(B, chunk)

        full = {k: np.full((b, n_steps + 1), np.nan) for k in SERIES}
        iters = np.zeros((b, n_steps + 1), np.int16)
        status = np.zeros(b, np.int8)
        fail_t = np.full(b, np.nan)
        messages: list[str] = []
        alive = np.ones(b, bool)
        self._post(x[:b, None, :], np.full((b, 1), np.nan), P[:b], full, 0)
        done = 0
        while done < n_steps:
            t_start[0] = done * h
            trigger()
            m = min(chunk, n_steps - done)
            Xc = Xv[:b, :m]
            bad = ~np.isfinite(Xc).all(axis=2) | (np.abs(Xc).max(axis=2) > DIVERGENCE_LIMIT)
            unconv = convv[:b, :m] < 0.5
            if sim.stop_on_nonconvergence:
                bad_any = bad | unconv
            else:
                bad_any = bad
            # steps kept: those of scenarios alive at the chunk's start, up to a failure
            valid = np.repeat(alive[:, None], m, axis=1)
            for k in np.flatnonzero(alive & bad_any.any(axis=1)):
                j = int(np.argmax(bad_any[k]))
                step = done + 1 + j
                diverged = bool(bad[k, j])
                status[k] = STATUS["diverged" if diverged else "not converged"]
                fail_t[k] = step * h
                messages.append(
                    f"scenario {offset + k} (dW = {dev[k]:g} N) "
                    + ("diverged" if diverged else f"did not converge ({opts.method})")
                    + f" at t = {step * h:.6g} s (step {step})"
                )
                valid[k, j:] = False
                alive[k] = False
            self._post(Xc, lamv[:b, :m], P[:b], full, done + 1, valid)
            iters[:, done + 1 : done + 1 + m] = np.where(valid, itsv[:b, :m], 0)
            done += m
            x[:] = Xv[:, m - 1]
            # a stopped scenario restarts from its initial state (finite, cheap); ignored
            x[:b][~alive] = x_start[:b][~alive]
        t = np.arange(n_steps + 1) * h
        metrics = {k: np.full(b, np.nan) for k in METRICS}
        for k in np.flatnonzero(alive):
            met = series_metrics(
                t,
                {
                    "rop": full["rop"][k],
                    "bit_speed": full["bit_speed"][k],
                    "force_on_bit": full["force_on_bit"][k],
                    "top_drive_torque": full["top_drive_torque"][k],
                    "iterations": iters[k],
                    "lateral_displacement": full["max_lateral_displacement"][k],
                    "contact_force": full["max_contact_force"][k],
                },
                float(P[k, 2]),
                self.window,
            )
            for name in METRICS:
                metrics[name][k] = met[name]
        keep = slice(0, n_steps + 1, self.save_every)
        return ScenarioBatch(
            deviations=dev.copy(),
            hook_load=rs.hook_load_max - P[:b, 0] + P[:b, 3],
            time=t[keep],
            series={k: np.ascontiguousarray(v[:, keep]) for k, v in full.items()},
            iterations=np.ascontiguousarray(iters[:, keep]),
            metrics=metrics,
            status=status,
            failure_time=fail_t,
            wall_time_s=time.perf_counter() - t_wall,
            messages=messages,
        )

    def _post(self, Xc, lamc, P, full, start, valid=None) -> None:
        """Series of the states Xc (b, m, 3n) into ``full[...][:, start:start + m]``."""
        rs = self.sim.system
        n = rs.n
        m = Xc.shape[1]
        out = state_series(rs, Xc[..., :n], Xc[..., n : 2 * n])
        vals = {
            "rop": out["rop"],
            "bit_speed": out["bit_speed"],
            "torque_on_bit": out["t_bit"],
            "force_on_bit": out["f_bit"],
            "top_drive_torque": lamc,
            "max_lateral_displacement": np.hypot(out["v_nodes"], out["w_nodes"]).max(axis=-1),
            "max_contact_force": out["f_n"].max(axis=-1),
        }
        for k, v in vals.items():
            if valid is not None:
                v = np.where(valid, v, np.nan)
            full[k][:, start : start + m] = v


__all__ = ["METRICS", "SERIES", "STATUS", "ScenarioBatch", "ScenarioRunner"]
