"""The optimiser's scenarios in parallel, on the executors of Monte Carlo.

An evaluation of the robust problem runs K scenarios at one setpoint (values, or values and
forward sensitivities). :class:`ScenarioPool` cuts the K columns into one contiguous part per
worker and evaluates the parts on local processes (``"processes"``, spawned, one BLAS thread
each) or on a Dask cluster (``"dask"``); each worker builds the scenario Functions of the
study once (:func:`scenario_functions`: compiled, or loaded from the code cache) and evaluates
its columns one by one with the single-scenario Functions. A scenario's numbers are those of
the same Function whatever the worker and the number of workers, and the same as the serial
evaluator's mapped Function, column by column (tests/test_parallel_optim.py).
"""

from __future__ import annotations

import hashlib
import pickle
import weakref
from dataclasses import dataclass

import numpy as np

from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.optim.lateralq import LateralSettings
from drillopt.optim.limits import TAU_POWER, TAU_TORQUE

#: where the scenarios of an evaluation run
POOL_EXECUTORS = ("processes", "dask")


@dataclass(frozen=True)
class ScenarioSpec:
    """What a worker needs to build the scenario Functions of a study (plain, picklable data)."""

    case: Case
    options: DynamicsOptions
    window: tuple[float, float]
    tau_speed: float
    tau_force: float
    compiler: str | None = "auto"
    tau_torque: float = TAU_TORQUE
    tau_power: float = TAU_POWER
    #: the decisions: the sensitivities' directions
    directions: int = 3
    #: the lateral quantities (:class:`drillopt.optim.lateralq.LateralSettings`); None: none
    lateral: LateralSettings | None = None

    def key(self) -> str:
        return hashlib.sha256(pickle.dumps(self)).hexdigest()


#: per process: the scenario Functions of each spec built here ("fun", and "sen" once asked)
_BUILT: dict[str, dict] = {}


def scenario_functions(spec: ScenarioSpec, derivatives: bool = True):
    """(quantities p -> q, sensitivities (p, p_dot (6 x 3)) -> (q, dq)) of one scenario,
    compiled (cached), built once per process and spec; the sensitivities only when
    ``derivatives`` (None otherwise, unless built already)."""
    key = spec.key()
    from drillopt.dynamics.compile import compiled
    from drillopt.optim.quantities import Window, quantity_function, sensitivity_function

    if key not in _BUILT:
        from drillopt.dynamics.newmark import build_functions
        from drillopt.dynamics.system import reduced_system
        from drillopt.reduced.model import build_model

        model = build_model(spec.case)
        rs = reduced_system(spec.case, model.reduced, spec.options)
        sym = build_functions(rs)
        win = Window(spec.window[0], spec.window[1], spec.options.dt)
        tau = {"tau_torque": spec.tau_torque, "tau_power": spec.tau_power}
        tau["lateral"] = spec.lateral
        fun = quantity_function(rs, sym, win, spec.tau_speed, spec.tau_force, **tau)
        _BUILT[key] = {
            "parts": (rs, sym, win, tau),
            "fun": compiled(fun, spec.compiler).function,
        }
    built = _BUILT[key]
    if derivatives and "sen" not in built:
        rs, sym, win, tau = built["parts"]
        sen = sensitivity_function(
            rs, sym, win, spec.tau_speed, spec.tau_force, directions=spec.directions, **tau
        )
        built["sen"] = compiled(sen, spec.compiler).function
    return built["fun"], built.get("sen")


def evaluate_columns(
    spec: ScenarioSpec, P: np.ndarray, seeds: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Scenarios P (6 x k) one by one: q (Q x k), and dq (Q x d k) when ``seeds`` (6 x d k),
    d = ``spec.directions``."""
    fun, sen = scenario_functions(spec, derivatives=seeds is not None)
    k, d = P.shape[1], spec.directions
    if seeds is None:
        return np.hstack([np.array(fun(P[:, j])) for j in range(k)]), None
    outs = [sen(P[:, j], seeds[:, d * j : d * j + d]) for j in range(k)]
    q = np.hstack([np.array(o[0]) for o in outs])
    dq = np.hstack([np.array(o[1]) for o in outs])
    return q, dq


def _warm(spec: ScenarioSpec, derivatives: bool) -> None:
    scenario_functions(spec, derivatives)


class ScenarioPool:
    """Workers that evaluate the columns of an evaluation (module docstring).

    Parameters
    ----------
    spec : ScenarioSpec
        The study's scenario Functions.
    executor : {"processes", "dask"}
        Local processes, or a Dask cluster.
    workers : int
        Processes (for "dask" without ``scheduler``: a LocalCluster of that many).
    scheduler : str, optional
        Address of a running Dask scheduler.
    derivatives : bool
        Build the sensitivities when the workers start (False: on the first evaluation that
        asks for them).
    """

    def __init__(
        self,
        spec: ScenarioSpec,
        executor: str = "processes",
        workers: int = 2,
        scheduler: str | None = None,
        derivatives: bool = True,
    ) -> None:
        if executor not in POOL_EXECUTORS:
            raise ValueError(f"executor: got {executor!r}, expected one of {POOL_EXECUTORS}")
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers: got {workers!r}, expected an integer >= 1")
        self.spec, self.executor, self.workers = spec, executor, int(workers)
        self._cluster = None
        if executor == "processes":
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            from drillopt.uq.executors import single_threaded_children

            with single_threaded_children():
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_warm,
                    initargs=(spec, bool(derivatives)),
                )
            self._finalizer = weakref.finalize(self, self._pool.shutdown, wait=True)
        else:
            try:
                from distributed import Client, LocalCluster
            except ImportError as err:  # pragma: no cover - depends on the installation
                raise ImportError(
                    "executor 'dask' needs the 'distributed' package: pip install 'drillopt[dask]'"
                ) from err
            if scheduler is None:
                from drillopt.uq.executors import single_threaded_children

                with single_threaded_children() as env:
                    self._cluster = LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        # a free port: with None the scheduler still serves HTTP on 8787, and
                        # a second study running at the same time printed a port warning
                        dashboard_address=":0",
                        env=env,
                    )
            self._pool = Client(scheduler if scheduler is not None else self._cluster)
            self._finalizer = weakref.finalize(self, _close_dask, self._pool, self._cluster)

    def evaluate(
        self, P: np.ndarray, seeds: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The K columns of P (6 x K) in parts, one per worker; results in column order."""
        P = np.asarray(P, float)
        K = P.shape[1]
        parts = [c for c in np.array_split(np.arange(K), min(self.workers, K)) if c.size]
        futures = []
        for cols in parts:
            d = self.spec.directions
            sd = None if seeds is None else seeds[:, d * cols[0] : d * cols[-1] + d]
            args = (evaluate_columns, self.spec, P[:, cols], sd)
            if self.executor == "processes":
                futures.append(self._pool.submit(*args))
            else:
                futures.append(self._pool.submit(*args, pure=False))
        results = [f.result() for f in futures]
        q = np.hstack([r[0] for r in results])
        dq = None if seeds is None else np.hstack([r[1] for r in results])
        return q, dq

    def close(self) -> None:
        """Shut the workers down (also done when the pool is garbage-collected)."""
        self._finalizer()


def _close_dask(client, cluster) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


__all__ = [
    "POOL_EXECUTORS",
    "ScenarioPool",
    "ScenarioSpec",
    "evaluate_columns",
    "scenario_functions",
]
