"""What a Monte Carlo worker process runs (kept apart from :mod:`drillopt.uq.montecarlo` so that a
worker imports only the dynamics: about 0.5 s instead of 1.5 s of imports per process)."""

from __future__ import annotations

import signal
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.uq.inputs import UncertainInput, needs_single_batches
from drillopt.uq.scenarios import ScenarioBatch, ScenarioRunner


@dataclass(frozen=True)
class Runtime:
    """What a worker needs to build its runner (picklable)."""

    key: str
    case: Case
    options: DynamicsOptions
    batch: int
    save_every: int
    window: tuple[float, float] | None
    setpoint: tuple[float, float, float]
    compiler: str | None
    inputs: tuple[UncertainInput, ...] = ()
    stresses: bool = False
    fatigue: bool = False


RUNNERS: dict[str, ScenarioRunner] = {}


def runner(rt: Runtime) -> ScenarioRunner:
    """This process' runner for ``rt`` (built on first use, kept for the next batches)."""
    if rt.key not in RUNNERS:
        RUNNERS.clear()
        RUNNERS[rt.key] = ScenarioRunner(
            rt.case,
            rt.options,
            # an input that enters the matrices: one realisation per kernel call
            batch=1 if needs_single_batches(rt.inputs) else rt.batch,
            compiler=rt.compiler,
            save_every=rt.save_every,
            window=rt.window,
            stresses=rt.stresses,
            fatigue=rt.fatigue,
        )
    return RUNNERS[rt.key]


def init_worker(rt: Runtime) -> None:
    """Process-pool initializer: build the runner before the first batch arrives."""
    runner(rt)


def run_batch(rt: Runtime, b: int, data: np.ndarray) -> tuple[int, ScenarioBatch]:
    """Batch ``b`` of a study at the study's setpoint: ``data`` holds the hook-load deviations
    (b,), or (b, 1 + len(rt.inputs)) rows of the deviation and the inputs' values."""
    f_c, u_in, omega = rt.setpoint
    data = np.asarray(data, float)
    dev = data if data.ndim == 1 else data[:, 0]
    values = None if data.ndim == 1 else data[:, 1:]
    out = runner(rt).run(
        dev,
        bit_force=f_c,
        rotary_speed=omega,
        inlet_velocity=u_in,
        inputs=rt.inputs if values is not None else (),
        values=values,
    )
    return b, out


def ignore_interrupts() -> None:
    """Ignore SIGINT in this (worker) process: the parent decides when a study stops.

    A worker is started with SIGINT blocked (by the executors, :mod:`drillopt.uq.executors`),
    so that a Ctrl-C to the process group during its start is held back; ignoring the signal
    discards what is pending, then it is unblocked. SIGTERM keeps its default action: the
    parent ends a worker that does not stop in time with it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def dask_setup(worker: Any) -> None:
    """Dask preload hook (``LocalCluster(preload=["drillopt.uq.worker"])``): the worker process
    ignores SIGINT (:func:`ignore_interrupts`), as the workers of a process pool do, and SIGTERM.

    SIGTERM to the whole process group (a batch scheduler) would otherwise end the Dask workers
    while the study stops: their nannies, in the calling process, start new ones, whose start
    the cluster's close then cancels (errors with tracebacks on stderr, semaphores left to the
    resource tracker). The calling process, which receives the signal too, closes the cluster;
    the nannies and :func:`drillopt.uq.executors.run_dask` end the workers that do not stop
    with SIGKILL.
    """
    import threading

    if threading.current_thread() is threading.main_thread():
        ignore_interrupts()
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _portable(err: BaseException) -> BaseException:
    """``err`` if it survives pickling, else a RuntimeError with its text (sent to the parent)."""
    import pickle

    try:
        pickle.loads(pickle.dumps(err))
        return err
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err}")


def serve(
    conn: Any,
    task: Callable[..., tuple[int, Any]],
    initializer: Callable[[Any], None] | None,
    rt: Any,
) -> None:
    """The loop of a worker of :func:`drillopt.uq.executors.run_processes`.

    Builds what the batches need (``initializer(rt)``), then answers each job ``(b, data)``
    received on ``conn`` with ``("done", task(rt, b, data))`` or ``("error", b, exception,
    traceback text)``, until it receives None (then the jobs received before it and not
    started are dropped) or the parent's end of the pipe closes.

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
        This worker's end of its pipe to the parent.
    task : callable
        ``task(rt, b, data) -> (b, batch)``, e.g. :func:`run_batch`.
    initializer : callable or None
        ``initializer(rt)``, e.g. :func:`init_worker`.
    rt : object
        What the task needs (picklable), e.g. a :class:`Runtime`.
    """
    ignore_interrupts()
    b = None
    inbox: deque = deque()
    try:
        if initializer is not None:
            initializer(rt)
        while True:
            try:
                if not inbox:
                    inbox.append(conn.recv())
                while conn.poll():  # a stop sent after a queued job: the job is not started
                    inbox.append(conn.recv())
            except (EOFError, OSError):  # the parent is gone
                return
            if any(job is None for job in inbox):
                return
            b, data = inbox.popleft()
            conn.send(("done", task(rt, b, data)))
            b = None
    except Exception as err:
        try:
            conn.send(("error", b, _portable(err), traceback.format_exc()))
        except (OSError, ValueError):  # the parent is gone
            pass
    finally:
        conn.close()
