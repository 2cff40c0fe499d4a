"""Where the batches of a Monte Carlo study run.

- "serial": in this process;
- "processes" (default): a pool of local processes (spawned), one per core unless ``workers``
  says;
- "dask": a Dask distributed cluster, at ``scheduler`` ("tcp://HOST:PORT") or a LocalCluster of
  ``workers`` processes.

Each executor hands the finished batches, in any order, to a ``finished(b, batch)`` callback of
the calling process (which alone writes the store). At most two batches per worker are in
flight, so memory is bounded by the batch size. Worker processes get one BLAS thread each.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator

from drillopt.uq.scenarios import ScenarioBatch
from drillopt.uq.worker import Runtime, init_worker, run_batch

EXECUTORS = ("serial", "processes", "dask")


def run_serial(rt: Runtime, jobs, finished: Callable[[int, ScenarioBatch], None]) -> None:
    """Run the jobs ``(b, deviations)`` one after another in this process."""
    for b, dev in jobs:
        finished(*run_batch(rt, b, dev))


_SINGLE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children() -> Iterator[dict[str, str]]:
    """Child processes get one BLAS thread each (one worker per core, no oversubscription)."""
    old = {k: os.environ.get(k) for k in _SINGLE_THREAD}
    for k in _SINGLE_THREAD:
        os.environ[k] = "1"
    try:
        yield {k: "1" for k in _SINGLE_THREAD}
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_processes(rt: Runtime, jobs, workers: int, finished) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    with single_threaded_children():
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=init_worker, initargs=(rt,)
        )
        try:
            pending: set = set()
            queue = list(jobs)
            # at most two batches per worker in flight: memory is bounded by the batch
            while queue or pending:
                while queue and len(pending) < 2 * workers:
                    b, dev = queue.pop(0)
                    pending.add(pool.submit(run_batch, rt, b, dev))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: f.result()[0]):
                    finished(*fut.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def run_dask(rt: Runtime, jobs, workers: int, scheduler: str | None, finished) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(
            "executor 'dask' needs the 'distributed' package: pip install 'drillopt[dask]'"
        ) from err
    cluster = None
    with single_threaded_children() as env:
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                env=env,
            )
        client = Client(scheduler if scheduler is not None else cluster)
    try:
        queue = list(jobs)
        n_workers = max(1, len(client.scheduler_info().get("workers", {})) or workers)
        first = [
            client.submit(run_batch, rt, b, dev, pure=False) for b, dev in queue[: 2 * n_workers]
        ]
        queue = queue[2 * n_workers :]
        ac = as_completed(first)
        for fut in ac:
            finished(*fut.result())
            fut.release()
            if queue:
                b, dev = queue.pop(0)
                ac.add(client.submit(run_batch, rt, b, dev, pure=False))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["EXECUTORS", "run_dask", "run_processes", "run_serial", "single_threaded_children"]
