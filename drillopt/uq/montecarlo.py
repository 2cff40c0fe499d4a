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

Only this process writes the store; each batch is written when it arrives and marked done last
(its ``status`` entries), so a study killed at any moment leaves a store whose done batches are
complete. ``resume=True`` reopens the store, checks that it holds the same study, and computes the
batches not marked done: the end result is the same, bit for bit, as an uninterrupted run.

Store layout (Zarr v3 group, readable with ``xarray.open_zarr``): attrs ``drillopt_study`` (the
study's plain-data spec) and ``study_key`` (its hash); arrays ``time`` (T), ``hook_load``,
``hook_load_deviation``, ``status``, ``failure_time`` (N), one (N, T) array per series of
:data:`drillopt.uq.scenarios.SERIES` plus ``iterations``, one (N,) array per metric of
:data:`drillopt.uq.scenarios.METRICS` (prefixed ``metric_``), and ``batch_wall_time`` (batches).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.casefile import case_to_dict, load_case
from drillopt.uq.laws import HookLoadBeta
from drillopt.uq.scenarios import METRICS, SERIES, STATUS, ScenarioBatch, ScenarioRunner
from drillopt.uq.worker import Runtime as _Runtime
from drillopt.uq.worker import init_worker as _init_worker
from drillopt.uq.worker import run_batch as _run_batch
from drillopt.uq.worker import runner as _runner  # noqa: F401

#: format version of the store
STORE_VERSION = 1
EXECUTORS = ("serial", "processes", "dask")
#: the quantities of the seed's figures (Figs. 2-5)
QUANTITIES = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
#: time samples per chunk of the (N, T) arrays
TIME_CHUNK = 4096


class StudyInterrupted(RuntimeError):
    """A study stopped before its end (Ctrl-C); the store keeps every finished batch."""

    def __init__(self, message: str, done: int, total: int, store: str | None) -> None:
        super().__init__(message)
        self.done, self.total, self.store = done, total, store


@dataclass(frozen=True)
class MonteCarloStudy:
    """What defines a Monte Carlo study (plain data; the seed is part of it).

    Parameters
    ----------
    case : Case
        The drill-string case.
    sigma : float
        Standard deviation of the hook load (N).
    samples : int
        Number of realisations N.
    seed : int
        Study seed (>= 0); realisation k uses ``SeedSequence(seed, spawn_key=(k,))``.
    options : DynamicsOptions
        Time step, end time and force options.
    bit_force, rotary_speed, inlet_velocity : float, optional
        Setpoint in SI (N, rad/s, m/s); defaults from the case. The mean hook load is
        w_0 = w_2 - f_c.
    batch : int
        Realisations per batch.
    save_every : int
        Keep every ``save_every``-th step of the series.
    window : (float, float), optional
        Window of the per-realisation metrics and of the dispersion statistics (default: the
        whole run).
    """

    case: Case
    sigma: float
    samples: int
    seed: int = 0
    options: DynamicsOptions = dataclasses.field(default_factory=DynamicsOptions)
    bit_force: float | None = None
    rotary_speed: float | None = None
    inlet_velocity: float | None = None
    batch: int = 16
    save_every: int = 1
    window: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("samples", "batch", "save_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}: got {v!r}, expected an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"seed: got {self.seed!r}, expected an integer >= 0")
        if self.seed < 0:
            raise ValueError(f"seed: got {self.seed!r}, expected an integer >= 0")
        if self.window is not None:
            t_end = self.options.n_steps * self.options.dt
            try:
                t_a, t_b = (float(w) for w in self.window)
            except (TypeError, ValueError):
                raise ValueError(
                    f"window: got {self.window!r}, expected two times (t_a, t_b) in s"
                ) from None
            if not (0.0 <= t_a < t_b <= t_end + 1e-12):
                raise ValueError(
                    f"window: got ({t_a!r}, {t_b!r}), expected 0 <= t_a < t_b <= t_end = "
                    f"{t_end:g} s"
                )
        self.hook_load_model()  # validates sigma against the Beta law's limits

    @property
    def setpoint(self) -> tuple[float, float, float]:
        """(f_c, U_in, Omega) with the case's defaults filled in."""
        op, fl = self.case.operating_point, self.case.fluid
        return (
            float(op.bit_force if self.bit_force is None else self.bit_force),
            float(fl.inlet_velocity if self.inlet_velocity is None else self.inlet_velocity),
            float(op.rotary_speed if self.rotary_speed is None else self.rotary_speed),
        )

    def hook_load_model(self) -> HookLoadBeta:
        """The Beta law of W_0 on ]w_1, w_2[ with mean w_0 = w_2 - f_c and this sigma."""
        return HookLoadBeta.from_case(self.case, sigma=self.sigma, bit_force=self.setpoint[0])

    @property
    def nonlinear_forces(self) -> bool:
        """Whether the full nonlinear forces f_ke, f_se are on: ``options.nonlinear``, or the
        case's ``model.nonlinear_forces`` when it is None (as in
        :func:`drillopt.dynamics.system.reduced_system`)."""
        on = self.options.nonlinear
        return bool(self.case.model.nonlinear_forces if on is None else on)

    @property
    def kinematics(self) -> str:
        """Kinematics of the nonlinear forces: ``options.kinematics`` or the case's."""
        k = self.options.kinematics
        return self.case.model.kinematics if k is None else k

    @property
    def n_batches(self) -> int:
        return -(-self.samples // self.batch)

    def batch_indices(self, b: int) -> np.ndarray:
        return np.arange(b * self.batch, min((b + 1) * self.batch, self.samples))

    def hook_loads(self, indices: np.ndarray | None = None) -> np.ndarray:
        """W_0,k of realisations ``indices`` (default all), from the study seed."""
        idx = np.arange(self.samples) if indices is None else np.asarray(indices)
        return self.hook_load_model().sample_realisations(self.seed, idx)

    def spec(self) -> dict[str, Any]:
        """The study as JSON-friendly plain data (:meth:`from_spec` inverts it)."""
        f_c, u_in, omega = self.setpoint
        return {
            "store_version": STORE_VERSION,
            "case": case_to_dict(self.case),
            "sigma_n": float(self.sigma),
            "samples": int(self.samples),
            "seed": int(self.seed),
            "options": dataclasses.asdict(self.options),
            "bit_force_n": f_c,
            "inlet_velocity_m_per_s": u_in,
            "rotary_speed_rad_per_s": omega,
            "batch": int(self.batch),
            "save_every": int(self.save_every),
            "window": None if self.window is None else [float(w) for w in self.window],
        }

    @classmethod
    def from_spec(cls, spec: dict[str, Any]) -> MonteCarloStudy:
        return cls(
            case=load_case(spec["case"]),
            sigma=spec["sigma_n"],
            samples=spec["samples"],
            seed=spec["seed"],
            options=DynamicsOptions(**spec["options"]),
            bit_force=spec["bit_force_n"],
            inlet_velocity=spec["inlet_velocity_m_per_s"],
            rotary_speed=spec["rotary_speed_rad_per_s"],
            batch=spec["batch"],
            save_every=spec["save_every"],
            window=None if spec["window"] is None else tuple(spec["window"]),
        )

    def key(self) -> str:
        """Hash of :meth:`spec`: two studies with the same key compute the same numbers."""
        text = json.dumps(self.spec(), sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]


# ------------------------------------------------------------------------------------------------
# workers
# ------------------------------------------------------------------------------------------------


_SINGLE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[dict[str, str]]:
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


# ------------------------------------------------------------------------------------------------
# the store
# ------------------------------------------------------------------------------------------------


def _open_store(path: str | os.PathLike[str] | None, study: MonteCarloStudy, resume: bool):
    import zarr

    key = study.key()
    if path is None:
        group = zarr.open_group(store=zarr.storage.MemoryStore(), mode="w")
    else:
        path = Path(path)
        exists = (path / "zarr.json").exists()
        if exists and not resume:
            raise FileExistsError(
                f"store: got {str(path)!r}, which already holds a study; pass resume=True "
                "(--resume) to continue it, or choose another path"
            )
        if resume and exists:
            group = zarr.open_group(store=str(path), mode="r+")
            old_key = group.attrs.get("study_key")
            if old_key != key:
                old = dict(group.attrs.get("drillopt_study", {}))
                normal = _normalised_spec(old)
                # a store written before fields with defaults were added (to the options, say)
                # holds the same study if its spec, read back with those defaults, is this one
                if normal is not None and normal == study.spec():
                    return group
                diff = _differing_fields(old if normal is None else normal, study.spec())
                raise ValueError(
                    f"resume: the store {str(path)!r} holds another study (key {old_key}, "
                    f"expected {key}); differing fields: {', '.join(diff) or 'case details'}"
                )
            return group
        if path.exists() and any(path.iterdir()):
            raise FileExistsError(
                f"store: got {str(path)!r}, expected a new or empty directory (it is not a "
                "drillopt store)"
            )
        group = zarr.open_group(store=str(path), mode="w")
    _create_arrays(group, study)
    group.attrs.update(
        {
            "drillopt_study": study.spec(),
            "study_key": key,
            # resolved from the options and the case (the spec keeps None = "the case's")
            "nonlinear_forces": study.nonlinear_forces,
            "kinematics": study.kinematics,
        }
    )
    return group


def _normalised_spec(spec: dict[str, Any]) -> dict[str, Any] | None:
    """``spec`` read back as a study and written again (missing fields get their defaults);
    None if it is not a readable study of this store version."""
    if spec.get("store_version") != STORE_VERSION:
        return None
    try:
        return MonteCarloStudy.from_spec(spec).spec()
    except (KeyError, TypeError, ValueError):
        return None


def _differing_fields(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Top-level fields of two specs that differ, with the differing keys of a table
    ("options.nonlinear", "case.model")."""
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            sub = sorted(s for s in set(a) | set(b) if a.get(s) != b.get(s))
            out.extend(f"{k}.{s}" for s in sub)
        else:
            out.append(k)
    return out


def _create_arrays(group, study: MonteCarloStudy) -> None:
    o = study.options
    t = np.arange(0, o.n_steps + 1, study.save_every) * o.dt
    N, B, T = study.samples, study.batch, t.size
    tc = min(T, TIME_CHUNK)

    def arr(name, shape, chunks, dtype, fill, dims, units="", compressors="auto"):
        return group.create_array(
            name,
            shape=shape,
            chunks=chunks,
            dtype=dtype,
            fill_value=fill,
            dimension_names=dims,
            attributes={"units": units},
            compressors=compressors,
        )

    arr("time", (T,), (T,), "f8", np.nan, ("time",), "s")[:] = t
    arr("realisation", (N,), (B,), "i8", -1, ("realisation",))[:] = np.arange(N)
    hook = study.hook_loads()
    arr("hook_load", (N,), (B,), "f8", np.nan, ("realisation",), "N")[:] = hook
    dev = hook - study.hook_load_model().w0
    arr("hook_load_deviation", (N,), (B,), "f8", np.nan, ("realisation",), "N")[:] = dev
    arr("status", (N,), (B,), "i1", STATUS["not run"], ("realisation",))
    arr("failure_time", (N,), (B,), "f8", np.nan, ("realisation",), "s")
    for name, unit in SERIES.items():
        # float series barely compress (to about 64 %) and compressing them costs the writing
        # process CPU time that the workers need: stored raw
        arr(name, (N, T), (B, tc), "f8", np.nan, ("realisation", "time"), unit, None)
    arr("iterations", (N, T), (B, tc), "i2", 0, ("realisation", "time"))
    for name in METRICS:
        arr(f"metric_{name}", (N,), (B,), "f8", np.nan, ("realisation",))
    nb = study.n_batches
    arr("batch_wall_time", (nb,), (nb,), "f8", np.nan, ("batch",), "s")


def _write_batch(group, study: MonteCarloStudy, b: int, out: ScenarioBatch) -> None:
    sl = slice(b * study.batch, b * study.batch + out.size)
    for name in SERIES:
        group[name][sl, :] = out.series[name]
    group["iterations"][sl, :] = out.iterations
    for name in METRICS:
        group[f"metric_{name}"][sl] = out.metrics[name]
    group["failure_time"][sl] = out.failure_time
    wall = group["batch_wall_time"]
    wall[b] = out.wall_time_s
    group["status"][sl] = out.status  # last: marks the batch done


# ------------------------------------------------------------------------------------------------
# the study
# ------------------------------------------------------------------------------------------------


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
        On Ctrl-C; what was finished is in the store.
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
    group = _open_store(store, study, resume)
    status = np.asarray(group["status"][:])
    todo = [b for b in range(study.n_batches) if (status[study.batch_indices(b)] < 0).any()]
    if max_batches is not None:
        todo = todo[: max(0, int(max_batches))]
    deviations = np.asarray(group["hook_load_deviation"][:])
    f_c, u_in, omega = study.setpoint
    # the runner depends on the model and options, not on the samples, seed or sigma
    runner_spec = {k: v for k, v in study.spec().items() if k not in ("samples", "seed", "sigma_n")}
    runner_spec["compiler"] = compiler
    runner_key = hashlib.sha256(
        json.dumps(runner_spec, sort_keys=True, allow_nan=True).encode()
    ).hexdigest()[:32]
    rt = _Runtime(
        runner_key,
        study.case,
        study.options,
        study.batch,
        study.save_every,
        study.window,
        (f_c, u_in, omega),
        compiler,
    )
    n_done = int(np.count_nonzero(status >= 0))
    state = {"done": n_done}

    def finished(b: int, out: ScenarioBatch) -> None:
        _write_batch(group, study, b, out)
        state["done"] += out.size
        if progress is not None:
            progress(state["done"], study.samples, time.perf_counter() - t0)

    jobs = [(b, deviations[study.batch_indices(b)]) for b in todo]
    try:
        if not jobs:
            pass
        elif executor == "serial":
            for b, dev in jobs:
                finished(*_run_batch(rt, b, dev))
        elif executor == "processes":
            _run_processes(rt, jobs, workers, finished)
        else:
            _run_dask(rt, jobs, workers, scheduler, finished)
    except KeyboardInterrupt:
        raise StudyInterrupted(
            f"interrupted: {state['done']} of {study.samples} realisations are stored"
            + (f" in {str(store)!r}; run again with resume=True (--resume)" if store else ""),
            state["done"],
            study.samples,
            None if store is None else str(store),
        ) from None
    group.attrs.update({"last_wall_time_s": time.perf_counter() - t0})
    return MonteCarloResult(group, path=None if store is None else str(store))


def _run_processes(rt: _Runtime, jobs, workers: int, finished) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    with _single_threaded_children():
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(rt,)
        )
        try:
            pending: set = set()
            queue = list(jobs)
            # at most two batches per worker in flight: memory is bounded by the batch
            while queue or pending:
                while queue and len(pending) < 2 * workers:
                    b, dev = queue.pop(0)
                    pending.add(pool.submit(_run_batch, rt, b, dev))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: f.result()[0]):
                    finished(*fut.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def _run_dask(rt: _Runtime, jobs, workers: int, scheduler: str | None, finished) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(
            "executor 'dask' needs the 'distributed' package: pip install 'drillopt[dask]'"
        ) from err
    cluster = None
    with _single_threaded_children() as env:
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
            client.submit(_run_batch, rt, b, dev, pure=False) for b, dev in queue[: 2 * n_workers]
        ]
        queue = queue[2 * n_workers :]
        ac = as_completed(first)
        for fut in ac:
            finished(*fut.result())
            fut.release()
            if queue:
                b, dev = queue.pop(0)
                ac.add(client.submit(_run_batch, rt, b, dev, pure=False))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------------------------------------
# Gauss quadrature over the Beta law
# ------------------------------------------------------------------------------------------------


@dataclass
class GaussExpectation:
    """E{metric(W_0)} by an n-point Gauss rule of the Beta law (plain data).

    Attributes
    ----------
    nodes : numpy.ndarray
        Hook loads W_0 of the rule (N).
    weights : numpy.ndarray
        Its weights (sum 1).
    metrics : dict
        name -> (n,) metric of each node's run.
    expectation : dict
        name -> sum_i weights_i metrics[name][i].
    status : numpy.ndarray
        Status of each node's run (:data:`drillopt.uq.scenarios.STATUS`).
    """

    nodes: np.ndarray
    weights: np.ndarray
    metrics: dict[str, np.ndarray]
    expectation: dict[str, float]
    status: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "nodes_n": self.nodes.tolist(),
            "weights": self.weights.tolist(),
            "metrics": {k: v.tolist() for k, v in self.metrics.items()},
            "expectation": dict(self.expectation),
            "status": self.status.tolist(),
        }


def gauss_expectation(
    study: MonteCarloStudy,
    n_nodes: int,
    runner: ScenarioRunner | None = None,
    compiler: str | None = "auto",
) -> GaussExpectation:
    """Expectations of the per-realisation metrics by Gauss-Jacobi quadrature of the Beta law.

    The n nodes and weights come from :meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes`
    (exact for polynomials of degree 2n - 1 in W_0); each node is one deterministic run at
    dW = node - w_0, evaluated by ``runner`` (built from ``study`` if not given). The study's
    ``samples`` and ``seed`` are not used.
    """
    law = study.hook_load_model()
    nodes, weights = law.gauss_nodes(n_nodes)
    if runner is None:
        runner = ScenarioRunner(
            study.case,
            study.options,
            batch=min(study.batch, n_nodes),
            compiler=compiler,
            save_every=study.save_every,
            window=study.window,
        )
    f_c, u_in, omega = study.setpoint
    out = runner.run(nodes - law.w0, bit_force=f_c, rotary_speed=omega, inlet_velocity=u_in)
    exp = {k: float(np.dot(weights, v)) for k, v in out.metrics.items()}
    return GaussExpectation(nodes, weights, out.metrics, exp, out.status)


# ------------------------------------------------------------------------------------------------
# results
# ------------------------------------------------------------------------------------------------


class MonteCarloResult:
    """A Monte Carlo study's store: plain arrays, with the study's spec and seed.

    Open a saved one with :meth:`load`. Series are read lazily (``result.series("rop")`` is a
    Zarr array; slice it, or use :meth:`statistics`, which reads blocks of time).
    """

    def __init__(self, group, path: str | None = None) -> None:
        self.group = group
        self.path = path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MonteCarloResult:
        import zarr

        p = Path(path)
        if not (p / "zarr.json").exists():
            raise FileNotFoundError(f"path: got {str(p)!r}, expected a drillopt Zarr store")
        return cls(zarr.open_group(store=str(p), mode="r"), str(p))

    @property
    def spec(self) -> dict[str, Any]:
        return dict(self.group.attrs["drillopt_study"])

    @property
    def study(self) -> MonteCarloStudy:
        return MonteCarloStudy.from_spec(self.spec)

    @property
    def seed(self) -> int:
        return int(self.spec["seed"])

    @property
    def samples(self) -> int:
        return int(self.spec["samples"])

    @property
    def time(self) -> np.ndarray:
        return np.asarray(self.group["time"][:])

    @property
    def status(self) -> np.ndarray:
        return np.asarray(self.group["status"][:])

    @property
    def done(self) -> np.ndarray:
        """Realisations stored (whatever their status)."""
        return self.status >= 0

    @property
    def ok(self) -> np.ndarray:
        """Realisations stored that ran to the end."""
        return self.status == STATUS["ok"]

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    @property
    def hook_load(self) -> np.ndarray:
        return np.asarray(self.group["hook_load"][:])

    @property
    def hook_load_deviation(self) -> np.ndarray:
        return np.asarray(self.group["hook_load_deviation"][:])

    def series(self, name: str):
        if name not in SERIES and name != "iterations":
            raise KeyError(f"name: got {name!r}, expected one of {(*SERIES, 'iterations')}")
        return self.group[name]

    def metrics(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(self.group[f"metric_{name}"][:]) for name in METRICS}

    def statistics(
        self,
        name: str,
        levels: tuple[float, ...] = (0.025, 0.975),
        window: tuple[float, float] | None = None,
    ):
        """Mean, standard deviation, quantile envelopes and dispersion of one series over the
        realisations that ran to the end (:func:`drillopt.uq.ensemble.ensemble_statistics`)."""
        from drillopt.uq.ensemble import ensemble_statistics

        if window is None and self.spec["window"] is not None:
            window = tuple(self.spec["window"])
        return ensemble_statistics(
            self.series(name), self.time, name=name, levels=levels, window=window, done=self.ok
        )

    def convergence(
        self, names: tuple[str, ...] = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
    ):
        """conv(N) of the vector of ``names``, each scaled by its RMS over the ensemble."""
        from drillopt.uq.ensemble import convergence_curve

        ys = [self.series(n) for n in names]
        ok = self.ok
        scales = []
        for y in ys:
            first = np.asarray(y[np.flatnonzero(ok)[: min(50, int(ok.sum()))], :])
            scales.append(float(np.sqrt(np.nanmean(first**2))) or 1.0)
        return convergence_curve(ys, self.time, done=ok, scales=scales)

    def summary(
        self,
        names: tuple[str, ...] = QUANTITIES,
        levels: tuple[float, ...] = (0.025, 0.975),
    ) -> dict[str, Any]:
        """Plain-data summary: the study, dispersions of ``names`` (docs/model.md section 9) and the
        ensemble mean, standard deviation and standard error of every metric."""
        spec = self.spec
        study = MonteCarloStudy.from_spec(spec)
        ok = self.ok
        out: dict[str, Any] = {
            "samples": self.samples,
            "seed": self.seed,
            "stored": int(self.done.sum()),
            "completed": int(ok.sum()),
            "failed": int((self.done & ~ok).sum()),
            "sigma_n": spec["sigma_n"],
            "bit_force_n": spec["bit_force_n"],
            "rotary_speed_rad_per_s": spec["rotary_speed_rad_per_s"],
            "inlet_velocity_m_per_s": spec["inlet_velocity_m_per_s"],
            "t_end_s": spec["options"]["t_end"],
            "dt_s": spec["options"]["dt"],
            "nonlinear_forces": study.nonlinear_forces,
            "kinematics": study.kinematics,
            "wall_time_s": self.wall_time_s(),
            "compute_time_s": float(np.nansum(self.group["batch_wall_time"][:])),
            "store": self.path,
        }
        hook = self.hook_load[self.done]
        out["hook_load_mean_n"] = float(hook.mean()) if hook.size else float("nan")
        out["hook_load_std_n"] = float(hook.std(ddof=1)) if hook.size > 1 else float("nan")
        if ok.sum() >= 2:
            for name in names:
                st = self.statistics(name, levels=levels)
                out[name] = {
                    "mean_dispersion": float(st.mean_dispersion),
                    "max_dispersion": float(st.max_dispersion),
                    "window_s": [float(w) for w in st.window],
                }
        met = self.metrics()
        out["metrics"] = {}
        for name, v in met.items():
            v = v[ok]
            if v.size >= 2:
                out["metrics"][name] = {
                    "mean": float(v.mean()),
                    "std": float(v.std(ddof=1)),
                    "standard_error": float(v.std(ddof=1) / np.sqrt(v.size)),
                    "min": float(v.min()),
                    "max": float(v.max()),
                }
        return out

    def plot(self, directory: str | os.PathLike[str], levels=(0.025, 0.975)) -> list[Path]:
        """The seed's figures (Figs. 2-5) and the convergence curve, as PNGs in ``directory``:
        ``envelope_<quantity>.png`` (mean and 95 % band, with five sample paths),
        ``dispersion.png``, ``convergence.png``, ``hook_load.png`` (sampled W_0 against the
        Beta density)."""
        from drillopt.uq.ensemble import plot_convergence, plot_dispersion, plot_envelope

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        written = []
        stats = []
        ok_idx = np.flatnonzero(self.ok)
        sigma = self.spec["sigma_n"]
        for name in QUANTITIES:
            st = self.statistics(name, levels=levels)
            stats.append(st)
            path = d / f"envelope_{name}.png"
            fig = plot_envelope(st, samples=np.asarray(self.series(name)[ok_idx[:5], :]))
            fig.axes[0].set_title(
                f"{len(ok_idx)} realisations, sigma = {sigma / 1e3:g} kN: mean and "
                f"{100 * (levels[-1] - levels[0]):g} % envelope"
            )
            fig.savefig(path, dpi=120)
            written.append(path)
        fig = plot_dispersion(stats)
        fig.axes[0].set_title(f"dispersion std / |mean|, sigma = {sigma / 1e3:g} kN")
        fig.savefig(d / "dispersion.png", dpi=120)
        written.append(d / "dispersion.png")
        n, conv = self.convergence()
        fig = plot_convergence(n, conv, ylabel="conv(N) (scaled ROP, bit speed, TOB, FOB)")
        fig.savefig(d / "convergence.png", dpi=120)
        written.append(d / "convergence.png")
        written.append(self._plot_hook_load(d / "hook_load.png"))
        return written

    def _plot_hook_load(self, path: Path) -> Path:
        from matplotlib.figure import Figure

        law = self.study.hook_load_model()
        w = self.hook_load[self.done]
        fig = Figure(figsize=(6, 3.5))
        ax = fig.add_subplot()
        lo, hi = law.quantile(1e-4), law.quantile(1 - 1e-4)
        grid = np.linspace(lo, hi, 400)
        ax.hist(
            w / 1e3,
            bins=max(10, int(np.sqrt(w.size))),
            density=True,
            alpha=0.5,
            label=f"{w.size} samples",
        )
        ax.plot(
            grid / 1e3,
            law.pdf(grid) * 1e3,
            "k",
            label=(f"Beta(alpha = {law.alpha:.4g}, beta = {law.beta:.4g}) on ]w1, w2["),
        )
        ax.set_xlabel("hook load W_0 (kN)")
        ax.set_ylabel("density (1/kN)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        return path

    def wall_time_s(self) -> float:
        """Wall time of the last run_montecarlo call on this store (s)."""
        return float(self.group.attrs.get("last_wall_time_s", float("nan")))

    def to_xarray(self):
        """The store as an xarray Dataset (lazy)."""
        import xarray as xr

        if self.path is None:
            raise ValueError("to_xarray: this result lives in memory; give run_montecarlo a store")
        return xr.open_zarr(self.path, consolidated=False)


__all__ = [
    "EXECUTORS",
    "GaussExpectation",
    "gauss_expectation",
    "MonteCarloResult",
    "MonteCarloStudy",
    "StudyInterrupted",
    "run_montecarlo",
]
