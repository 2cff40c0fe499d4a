"""What a map worker process runs: a batch of one WOB row through the rollout engine.

Kept apart from :mod:`drillopt.maps.run` so that a worker imports only the dynamics. A worker
builds its engine once (:func:`engine`) and keeps it for the next batches: the lockstep kernel
of :mod:`drillopt.dynamics.kernel` for ``batch`` columns, with no per-step series (a map keeps
the window metrics of each run only).

With ``stresses`` the engine also returns every column's state at every step ((b, T, 3n)
doubles: 7.7 MB per 20 s run of the seed's 32 modes at dt = 2 ms, a batch of at most
:data:`drillopt.maps.study.MAX_STRESS_BATCH` runs); the worker turns each run's modal
coordinates into the four figures of ``simulate --stresses``
(:func:`drillopt.lateral.stress.modal_stresses` over the map's window, with the case's
``[fatigue]`` k_t and S-N curve; docs/lateral.md sections 6-7) and drops the states: four
numbers per run leave it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from drillopt.dynamics.engine import Engine, EngineRun
from drillopt.dynamics.simulation import Simulator, simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.lateral.stress import SUMMARY_KEYS, modal_stresses


@dataclass(frozen=True)
class MapRuntime:
    """What a worker needs to build its engine (picklable); ``key`` names its simulator (the
    case, the options and the compiler); ``stresses``: the engine keeps the states and each
    run gets the figures of :data:`~drillopt.lateral.stress.SUMMARY_KEYS` (module docstring)."""

    key: str
    case: Case
    options: DynamicsOptions
    batch: int
    window: tuple[float, float] | None
    compiler: str | None
    stresses: bool = False


@dataclass
class MapBatch:
    """The runs of one batch (plain NumPy data).

    Attributes
    ----------
    row : int
        The WOB row.
    columns : numpy.ndarray
        (b,) the row's column indices j (1 + S) + r.
    metrics : dict
        name -> (b,) window metrics of every run, as the engine returns them, and with
        stresses the figures of :data:`~drillopt.lateral.stress.SUMMARY_KEYS` (NaN for a run
        that failed).
    status : numpy.ndarray
        (b,) 0 ok, 1 diverged, 2 not converged (int8).
    failure_time : numpy.ndarray
        (b,) time of the failing step (s), NaN for a run that ran to the end.
    wall_time_s : float
        Wall time of the batch's runs (the engine's build on a worker's first batch left out).
    """

    row: int
    columns: np.ndarray
    metrics: dict[str, np.ndarray]
    status: np.ndarray
    failure_time: np.ndarray
    wall_time_s: float


#: this process' simulators (by the key of the case, options and compiler) and engines (by that
#: key, the batch size and whether they keep the states), built on first use; a few are kept (a
#: map resumed with another batch size reuses its simulator)
SIMULATORS: dict[str, Simulator] = {}
ENGINES: dict[tuple[str, int, bool], Engine] = {}
KEEP = 4


def engine(rt: MapRuntime) -> tuple[Simulator, Engine]:
    """This process' simulator and engine for ``rt`` (built on first use, then kept)."""
    if rt.key not in SIMULATORS:
        if len(SIMULATORS) >= KEEP:
            SIMULATORS.clear()
            ENGINES.clear()
        SIMULATORS[rt.key] = simulator(
            rt.case, rt.options, compiler=rt.compiler, compile_rollout=False
        )
    sim = SIMULATORS[rt.key]
    which = (rt.key, rt.batch, bool(rt.stresses))
    if which not in ENGINES:
        if len(ENGINES) >= KEEP:
            ENGINES.clear()
        series = ("state",) if rt.stresses else ()
        ENGINES[which] = Engine(
            sim.system, sim.symbolic, sim.setup, rt.batch, sim.chunk, series, rt.compiler
        )
    return sim, ENGINES[which]


def run_stress_figures(
    sim: Simulator, run: EngineRun, P: np.ndarray, window: tuple[float, float] | None
) -> dict[str, np.ndarray]:
    """The figures of ``simulate --stresses`` of every column of a batch run with its states.

    Parameters
    ----------
    sim : Simulator
        The worker's simulator (its model: the basis, the FE model and the prestress).
    run : EngineRun
        The batch's run, with the series ``state`` ((b, T, 3n), every step).
    P : numpy.ndarray
        (b, 4+) the columns' parameter rows (f_c, U_in, ...).
    window : tuple of float, optional
        The map's window (s); the whole run by default, as ``simulate --stresses``.

    Returns
    -------
    dict
        name -> (b,) for the names of :data:`~drillopt.lateral.stress.SUMMARY_KEYS`; NaN for a
        run that failed. Each column's numbers are those of
        :func:`drillopt.lateral.stress.run_stresses` of its Result: the same modal coordinates,
        times (step index times dt) and setpoint.
    """
    states = run.series["state"]
    b, steps = states.shape[:2]
    n = sim.system.n
    time = np.arange(steps) * sim.system.options.dt  # the Result's time (Simulator._result)
    out = {k: np.full(b, np.nan) for k in SUMMARY_KEYS}
    for c in range(b):
        if run.status[c] != 0:
            continue
        figures = modal_stresses(
            states[c, :, :n], time, sim.model, float(P[c, 0]), float(P[c, 1]), window
        ).summary()
        for k in SUMMARY_KEYS:
            out[k][c] = figures[k]
    return out


def init_map_worker(rt: MapRuntime) -> None:
    """Process-pool initializer: build the engine before the first batch arrives."""
    engine(rt)


def run_map_batch(
    rt: MapRuntime, b: int, job: tuple[int, np.ndarray, np.ndarray]
) -> tuple[int, MapBatch]:
    """Batch ``b``: ``job`` = (row, its columns, their parameter rows p = (f_c, U_in, Omega,
    dW), one per column, all with the row's f_c and U_in)."""
    row, columns, P = job
    sim, eng = engine(rt)
    t0 = time.perf_counter()  # the run, not the engine's build (on a worker's first batch)
    # each column's setpoint checked as simulate checks it (finite, f_c >= 0, hook load >= 0)
    P = np.stack(
        [
            sim.parameters(
                bit_force=p[0], inlet_velocity=p[1], rotary_speed=p[2], hook_load_deviation=p[3]
            )
            for p in np.atleast_2d(P)
        ]
    )
    run = eng.run(P, window=rt.window, stop_on_nonconvergence=sim.stop_on_nonconvergence)
    metrics = {k: np.asarray(v, float) for k, v in run.metrics.items()}
    if rt.stresses:
        metrics.update(run_stress_figures(sim, run, P, rt.window))  # the states stay here
    h = sim.system.options.dt
    return b, MapBatch(
        row=int(row),
        columns=np.asarray(columns),
        metrics=metrics,
        status=run.status.astype(np.int8),
        failure_time=np.where(run.failure_step >= 0, run.failure_step * h, np.nan),
        wall_time_s=time.perf_counter() - t0,
    )


__all__ = [
    "ENGINES",
    "SIMULATORS",
    "MapBatch",
    "MapRuntime",
    "engine",
    "init_map_worker",
    "run_map_batch",
    "run_stress_figures",
]
