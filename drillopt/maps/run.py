"""Running an operating map: every cell of the WOB x rpm grid on the Monte Carlo executors.

:func:`run_map` checks the map (every bit force below f_c,cr(U_i), docs/model.md section 5)
before any work, opens its store (:mod:`drillopt.maps.store`; in memory by default), and runs
the batches not yet done, one WOB row (or a few equal parts of one) per batch, on the executor:
"serial", "processes" (local processes, one per core) or "dask", those of the Monte Carlo
studies (:mod:`drillopt.uq.executors`) with the map's task
(:func:`drillopt.maps.worker.run_map_batch`), so that a map stops as a study does on SIGINT and
SIGTERM (the finished batches kept, the workers ended). Each batch is written when it arrives
and marked done last, so an interrupted map (a signal, a killed process, ``max_batches``)
resumed with ``resume=True`` gives the same numbers, bit for bit, as an uninterrupted one: the
numbers of a run depend on its setpoint and its hook load only (the kernel's arithmetic is the
same column by column, whatever the batch), and the hook loads on (seed, realisation) only
(:mod:`drillopt.maps.study`).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
from collections.abc import Callable

import numpy as np

from drillopt.maps.result import MapResult
from drillopt.maps.store import open_map_store, write_map_batch
from drillopt.maps.study import MapStudy, check_bit_forces, critical_bit_force
from drillopt.maps.worker import MapBatch, MapRuntime, init_map_worker, run_map_batch
from drillopt.uq.executors import (
    EXECUTORS,
    run_dask,
    run_processes,
    run_serial,
    signal_name,
    stop_on_signals,
)
from drillopt.uq.study import StudyInterrupted

__all__ = ["run_jobs", "run_map", "runtime"]

Finished = Callable[[int, MapBatch], None]


def runtime(study: MapStudy, compiler: str | None) -> MapRuntime:
    """The workers' runtime of a map: its simulator depends on the case, the options and the
    compiler, its engine also on the batch size (not on the grid, the samples or the seed)."""
    spec = study.spec()
    keep = {k: spec[k] for k in ("case", "options")}
    keep["compiler"] = compiler
    key = hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:32]
    return MapRuntime(
        key,
        study.case,
        study.options,
        study.batch_size,
        study.window,
        compiler,
        study.stresses,
    )


def run_jobs(
    executor: str,
    rt: MapRuntime,
    jobs: list,
    finished: Finished,
    workers: int = 1,
    scheduler: str | None = None,
) -> None:
    """Run the map's ``jobs`` ``(b, (row, columns, parameters))`` on ``executor``.

    The executors of :mod:`drillopt.uq.executors` with the map's task
    (:func:`drillopt.maps.worker.run_map_batch`) and worker initializer
    (:func:`drillopt.maps.worker.init_map_worker`); ``finished(b, batch)`` is called in this
    process for each finished batch, in any order.

    Parameters
    ----------
    executor : {"serial", "processes", "dask"}
        Where the batches run.
    rt : MapRuntime
        What a worker needs to build its engine.
    jobs : list
        The batches to run.
    finished : callable
        ``finished(b, batch)``, which stores a batch.
    workers : int
        Worker processes ("processes", or a Dask LocalCluster).
    scheduler : str, optional
        Address of a Dask scheduler.

    Raises
    ------
    drillopt.uq.executors.Interrupted
        On SIGINT or SIGTERM (a KeyboardInterrupt; the finished batches were handed to
        ``finished``).
    ValueError
        An unknown executor.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor: got {executor!r}, expected one of {EXECUTORS}")
    if not jobs:
        return
    if executor == "serial":
        run_serial(rt, jobs, finished, task=run_map_batch)
    elif executor == "processes":
        run_processes(rt, jobs, workers, finished, task=run_map_batch, initializer=init_map_worker)
    else:
        run_dask(rt, jobs, workers, scheduler, finished, task=run_map_batch)


def run_map(
    study: MapStudy,
    store: str | os.PathLike[str] | None = None,
    *,
    executor: str = "processes",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    compiler: str | None = "auto",
    progress: Callable[[int, int, float], None] | None = None,
    max_batches: int | None = None,
    critical: float | None = None,
) -> MapResult:
    """Run (or resume) an operating map and return its result.

    Parameters
    ----------
    study : MapStudy
        The map.
    store : path, optional
        Zarr directory the results stream to (default: in memory).
    executor : {"serial", "processes", "dask"}
        Where the batches run.
    workers : int, optional
        Worker processes (default: the number of cores; ignored by "serial" and by a Dask
        ``scheduler`` address).
    scheduler : str, optional
        Address of a Dask scheduler ("tcp://HOST:PORT"); implies ``executor="dask"``.
    resume : bool
        Continue the map held by ``store``.
    compiler : str or None
        "auto" or None (CasADi's virtual machine).
    progress : callable, optional
        Called with (runs stored, runs of the map, elapsed seconds) after each batch.
    max_batches : int, optional
        Stop after computing this many batches in this call (a partial map, resumable).
    critical : float, optional
        f_c,cr(U_i) of the case at the map's flow (N), if already computed
        (:func:`drillopt.maps.study.critical_bit_force`).

    Returns
    -------
    MapResult

    Raises
    ------
    ValueError
        A bit force of the grid at or above f_c,cr (before any work), or a bad option.
    StudyInterrupted
        On Ctrl-C, or SIGINT or SIGTERM to this process (the executors stop their workers,
        :mod:`drillopt.uq.executors`); what was finished is in the store. Its ``signum`` is the
        signal (SIGINT for Ctrl-C).
    drillopt.uq.executors.WorkerLost
        A worker process ended while it held batches (killed, or crashed in compiled code);
        the finished batches are stored.
    """
    if scheduler is not None:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ValueError(f"executor: got {executor!r}, expected one of {EXECUTORS}")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers: got {workers!r}, expected an integer >= 1")
    t0 = time.perf_counter()
    f_cr = critical_bit_force(study.case, study.flow) if critical is None else float(critical)
    check_bit_forces(study, f_cr)
    group = open_map_store(store, study, resume, f_cr)
    status = np.asarray(group["status"][:])
    deviations = np.asarray(group["hook_load_deviation"][:])
    jobs = []
    for b, (i, cols) in enumerate(study.batches()):
        j, r = study.column_cell(cols)
        if (status[i, j, r] >= 0).all():
            continue
        P = np.column_stack(
            [
                np.full(cols.size, study.bit_forces[i]),
                np.full(cols.size, study.flow),
                np.asarray(study.rotary_speeds)[j],
                deviations[i, r],
            ]
        )
        jobs.append((b, (i, cols, P)))
    if max_batches is not None:
        jobs = jobs[: max(0, int(max_batches))]
    total = int(status.size)
    state = {"done": int((status >= 0).sum())}

    def finished(b: int, out: MapBatch) -> None:
        j, r = study.column_cell(out.columns)
        fresh = int((status[out.row, j, r] < 0).sum())
        write_map_batch(group, study, out)
        status[out.row, j, r] = out.status
        state["done"] += fresh
        if progress is not None:
            progress(state["done"], total, time.perf_counter() - t0)

    try:
        with stop_on_signals():
            run_jobs(executor, runtime(study, compiler), jobs, finished, workers, scheduler)
    except KeyboardInterrupt as err:
        # Ctrl-C, or SIGINT/SIGTERM turned into executors.Interrupted (which knows its signal)
        signum = int(getattr(err, "signum", signal.SIGINT))
        raise StudyInterrupted(
            f"interrupted by {signal_name(signum)}: {state['done']} of {total} runs of the map "
            "are stored"
            + (f" in {str(store)!r}; run again with resume=True (--resume)" if store else ""),
            state["done"],
            total,
            None if store is None else str(store),
            signum=signum,
        ) from None
    wall = time.perf_counter() - t0
    group.attrs.update({"last_wall_time_s": wall})
    return MapResult.from_group(group, None if store is None else str(store))
