"""Monte Carlo studies of the random weight-on-hook (docs/model.md sections 8-9).

N realisations of the stochastic reduced equations: realisation k draws its hook load W_0,k from
the maximum-entropy Beta law (:class:`drillopt.uq.laws.HookLoadBeta`) with its own generator,
seeded from the study seed and k alone (``numpy.random.SeedSequence(seed, spawn_key=(k,))``), so
the draws do not depend on how the realisations are split among batches and workers. Batches of
``batch`` consecutive realisations are evaluated by :class:`drillopt.uq.scenarios.ScenarioRunner`
(one call of the compiled rollout mapped over the batch per chunk of steps) on an executor:

- "serial": in this process;
- "processes" (default): a pool of local processes, one per core unless ``workers`` says;
- "dask": a Dask distributed cluster, at ``scheduler`` ("tcp://HOST:PORT") or a LocalCluster of
  ``workers`` processes.

Only this process writes the store (:mod:`drillopt.uq.store`); each batch is written when it
arrives and marked done last (its ``status`` entries), so a study killed at any moment leaves a
store whose done batches are complete. ``resume=True`` reopens the store, checks that it holds the
same study, and computes the batches not marked done: the end result is the same, bit for bit, as
an uninterrupted run.

The store's layout: :mod:`drillopt.uq.store`.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
from collections.abc import Callable

import numpy as np

from drillopt.uq.executors import (
    EXECUTORS,
    run_dask,
    run_processes,
    run_serial,
    signal_name,
    stop_on_signals,
)
from drillopt.uq.result import MonteCarloResult
from drillopt.uq.scenarios import ScenarioBatch
from drillopt.uq.store import open_store, write_batch
from drillopt.uq.study import MonteCarloStudy, StudyInterrupted
from drillopt.uq.worker import Runtime


def run_montecarlo(
    study: MonteCarloStudy,
    store: str | os.PathLike[str] | None = None,
    *,
    executor: str = "processes",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    compiler: str | None = "auto",
    progress: Callable[[int, int, float], None] | None = None,
    max_batches: int | None = None,
) -> MonteCarloResult:
    """Run (or resume) a Monte Carlo study and return its result.

    Parameters
    ----------
    study : MonteCarloStudy
        The study.
    store : path, optional
        Zarr directory the results stream to (default: in memory).
    executor : {"serial", "processes", "dask"}
        Where the batches run (module docstring).
    workers : int, optional
        Worker processes (default: the number of cores; ignored by "serial" and by a Dask
        ``scheduler`` address).
    scheduler : str, optional
        Address of a Dask scheduler ("tcp://HOST:PORT"); implies ``executor="dask"``.
    resume : bool
        Continue the study held by ``store``.
    compiler : str or None
        "auto" or None (CasADi virtual machine).
    progress : callable, optional
        Called with (realisations stored, N, elapsed seconds) after each batch.
    max_batches : int, optional
        Stop after computing this many batches in this call (a partial study, resumable).

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    StudyInterrupted
        On Ctrl-C, or SIGINT or SIGTERM to this process (the executors stop their workers,
        :mod:`drillopt.uq.executors`); what was finished is in the store. Its ``signum`` is the
        signal (SIGINT for Ctrl-C).
    """
    if scheduler is not None:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ValueError(f"executor: got {executor!r}, expected one of {EXECUTORS}")
    n_cores = os.cpu_count() or 1
    if workers is None:
        workers = n_cores
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers: got {workers!r}, expected an integer >= 1")
    t0 = time.perf_counter()
    group = open_store(store, study, resume)
    status = np.asarray(group["status"][:])
    todo = [b for b in range(study.n_batches) if (status[study.batch_indices(b)] < 0).any()]
    if max_batches is not None:
        todo = todo[: max(0, int(max_batches))]
    deviations = np.asarray(group["hook_load_deviation"][:])
    f_c, u_in, omega = study.setpoint
    # the runner depends on the model and options, not on the samples, seed or sigma
    runner_spec = {
        k: v
        for k, v in study.spec().items()
        if k not in ("samples", "seed", "sigma_n", "inputs", "design")
    }
    runner_spec["inputs"] = [u.parameter for u in study.inputs]
    runner_spec["compiler"] = compiler
    runner_key = hashlib.sha256(
        json.dumps(runner_spec, sort_keys=True, allow_nan=True).encode()
    ).hexdigest()[:32]
    rt = Runtime(
        runner_key,
        study.case,
        study.options,
        study.batch,
        study.save_every,
        study.window,
        (f_c, u_in, omega),
        compiler,
        study.inputs,
        study.stresses,
        study.fatigue,
    )
    n_done = int(np.count_nonzero(status >= 0))
    state = {"done": n_done}
    arrays: dict = {}  # the store's arrays, opened once

    def finished(b: int, out: ScenarioBatch) -> None:
        write_batch(group, study, b, out, arrays)
        state["done"] += out.size
        if progress is not None:
            progress(state["done"], study.samples, time.perf_counter() - t0)

    if study.inputs:
        data = np.column_stack(
            [deviations, *(np.asarray(group[f"input_{u.parameter}"][:]) for u in study.inputs)]
        )
    else:
        data = deviations
    jobs = [(b, data[study.batch_indices(b)]) for b in todo]
    try:
        with stop_on_signals():
            if not jobs:
                pass
            elif executor == "serial":
                run_serial(rt, jobs, finished)
            elif executor == "processes":
                run_processes(rt, jobs, workers, finished)
            else:
                run_dask(rt, jobs, workers, scheduler, finished)
    except KeyboardInterrupt as err:
        # Ctrl-C, or SIGINT/SIGTERM turned into executors.Interrupted (which knows its signal)
        signum = int(getattr(err, "signum", signal.SIGINT))
        raise StudyInterrupted(
            f"interrupted by {signal_name(signum)}: {state['done']} of {study.samples} "
            "realisations are stored"
            + (f" in {str(store)!r}; run again with resume=True (--resume)" if store else ""),
            state["done"],
            study.samples,
            None if store is None else str(store),
            signum=signum,  # the exit status of a verb: 128 + signum
        ) from None
    group.attrs.update({"last_wall_time_s": time.perf_counter() - t0})
    return MonteCarloResult(group, path=None if store is None else str(store))


__all__ = ["MonteCarloResult", "MonteCarloStudy", "StudyInterrupted", "run_montecarlo"]
