"""The rollout engine: every run, alone or in a batch, goes through this loop.

:class:`Engine` holds the compiled lockstep kernel of one reduced system
(:mod:`drillopt.dynamics.kernel`) and drives it chunk by chunk: the setup of each column (its
initial state and hook-force deviation; the matrices are shared), one call of the kernel per
chunk, progress after each chunk, the series the caller asked for (every ``save_every``-th step)
and, at the end, the window metrics from the kernel's running reductions. A run of one setpoint
(:func:`drillopt.dynamics.simulation.simulate`) is a batch of one; the scenario batches of Monte
Carlo (:class:`drillopt.uq.scenarios.ScenarioRunner`) are batches of ``batch``. A batch that is
not full is padded with copies of its last column, whose results are dropped.

The same column gives the same bits whatever the batch it is in (tests/test_kernel.py).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.dynamics.compile import CompiledFunction, compiled, cpu_flags, find_compiler
from drillopt.dynamics.kernel import (
    ACCUMULATORS,
    DIVERGENCE_LIMIT,
    FAILURE,
    NODE_SERIES,
    batch_kernel,
    initial_accumulators,
    window_metrics,
    window_steps,
)
from drillopt.dynamics.lanekernel import lane_flags, lane_kernel_code
from drillopt.dynamics.newmark import CONSTANTS, SymbolicSystem
from drillopt.dynamics.system import PARAMETERS, SHARED_ENTRIES, ReducedSystem


def check_window(window: tuple[float, float] | None, t_end: float) -> tuple[float, float]:
    """The window (t_a, t_b) of the metrics, checked against the run: 0 <= t_a < t_b <= t_end
    (None: the whole run). The message names what is wrong, the start or the end."""
    if window is None:
        return 0.0, float(t_end)
    t_a, t_b = (float(w) for w in window)
    if not (np.isfinite(t_a) and np.isfinite(t_b)):
        raise ValueError(f"window: got ({t_a!r}, {t_b!r}), expected finite times in s")
    if t_b > t_end + 1e-12:
        raise ValueError(
            f"window: got the end {t_b:g} s, expected at most the run's end t_end = {t_end:g} s"
        )
    if not (0.0 <= t_a < t_b):
        raise ValueError(f"window: got ({t_a:g}, {t_b:g}) s, expected 0 <= start < end")
    return t_a, t_b


@dataclass
class EngineRun:
    """What a batch run returns (plain NumPy data).

    Attributes
    ----------
    steps : numpy.ndarray
        (T,) indices of the saved steps (every ``save_every``-th, from 0).
    series : dict
        name -> (b, T) arrays (node series (b, T, nodes), the state (b, T, 3n)); NaN from a
        column's failing step on. With every step kept they are views of the step-major
        buffers the kernel wrote (not C-contiguous).
    metrics : dict
        name -> (b,) window metrics (:func:`drillopt.dynamics.kernel.window_metrics`).
    status : numpy.ndarray
        (b,) 0 ok, 1 diverged, 2 not converged (:data:`drillopt.dynamics.kernel.FAILURE`).
    failure_step : numpy.ndarray
        (b,) the failing step, -1 when the column ran to the end.
    state : numpy.ndarray
        (b, 3n) each column's state at step ``state_step``: the last step for a column that ran
        to the end, the start of the chunk it failed in for one that failed.
    state_step : numpy.ndarray
        (b,) the step of ``state``.
    wall_time_s : float
    """

    steps: np.ndarray
    series: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    status: np.ndarray
    failure_step: np.ndarray
    state: np.ndarray
    state_step: np.ndarray
    wall_time_s: float


#: the most lanes the "auto" choice takes: one vector register of doubles, 8 with AVX-512
#: (x86's avx512f), else 4 (on an AMD EPYC with AVX2, 8 lanes, two registers' worth, took
#: 1.08-1.12 times as long per realisation in batches of 8 to 64;
#: `benchmarks/bench_throughput.py --lanes 4 8`)
LANES = 8 if "avx512f" in cpu_flags() else 4


def auto_lanes(batch: int) -> int:
    """The lanes of a batch: the smallest power of two >= ``batch``, at most :data:`LANES`."""
    lanes = 1
    while lanes < min(int(batch), LANES):
        lanes *= 2
    return lanes


class Engine:
    """The compiled batch kernel of a reduced system and the loop that drives it.

    Parameters
    ----------
    rs, sym : ReducedSystem, SymbolicSystem
        The reduced system and its Functions.
    setup : CompiledFunction
        The compiled setup Function (``sym.setup``).
    batch : int
        Columns per kernel call.
    chunk : int
        Steps per kernel call.
    series : tuple of str
        The per-step series the kernel returns (:data:`~drillopt.dynamics.kernel.SCALAR_SERIES`,
        :data:`~drillopt.dynamics.kernel.NODE_SERIES`, ``"state"``).
    compiler : str or None
        As in :func:`drillopt.dynamics.compile.compiled`.
    lanes : int or "auto" or None
        Lanes of the compiled kernel (:mod:`drillopt.dynamics.lanekernel`: the batch innermost,
        vectorised): "auto" takes the smallest power of two >= ``batch``, at most
        :data:`LANES` (None with the full nonlinear forces: the lane code would inline them
        twice); None compiles CasADi's generated code of the kernel instead (the reference the
        lane kernel is tested against), as "auto" does when the environment variable
        ``DRILLOPT_KERNEL`` is ``casadi``. Without a compiler the kernel runs on
        CasADi's virtual machine either way.
    """

    def __init__(
        self,
        rs: ReducedSystem,
        sym: SymbolicSystem,
        setup: CompiledFunction,
        batch: int,
        chunk: int,
        series: tuple[str, ...],
        compiler: str | None = "auto",
        lanes: int | str | None = "auto",
    ) -> None:
        self.system, self.symbolic, self.setup = rs, sym, setup
        self._setup_map: ca.Function | None = None  # the setup mapped over the batch
        self.batch, self.chunk = int(batch), int(chunk)
        self.series = tuple(series)
        t0 = time.perf_counter()
        self.kernel = batch_kernel(rs, sym, self.batch, self.chunk, self.series)
        if lanes == "auto" and os.environ.get("DRILLOPT_KERNEL", "") == "casadi":
            lanes = None  # CasADi's code of the kernel (the reference of the benchmarks)
        if lanes == "auto":
            # the full nonlinear forces expanded into the lane code make it 6 x CasADi's code
            # and its compile 40 x longer (seed case: 10.3 MB, 162 s against 1.7 MB, 3.7 s):
            # CasADi's code calls them as one function instead
            lanes = auto_lanes(self.batch) if sym.nonlinear is None else None
        self.lanes = lanes
        cc = find_compiler() if compiler == "auto" else compiler
        code = None
        if self.lanes is not None and cc is not None:
            code = lane_kernel_code(rs, sym, self.kernel, int(self.lanes))
        self.build_time_s = time.perf_counter() - t0
        if code is not None:
            self.compiled: CompiledFunction = compiled(
                self.kernel.chunk,
                cc,
                code,
                lane_flags(cc, int(self.lanes)),
                fallback="CasADi's code instead",
            )
            if self.compiled.backend != "compiled":  # CasADi's code, before the VM
                self.lanes = None
                self.compiled = compiled(self.kernel.chunk, cc)
        else:
            self.lanes = None
            self.compiled = compiled(self.kernel.chunk, cc)
        # the start (step 0 observed) runs once per run: -O1 compiles it in 0.8 s, not 1.05
        self.start: CompiledFunction = compiled(self.kernel.start, cc, flags=("-O1",))

    @property
    def backend(self) -> str:
        return self.compiled.backend

    @property
    def compile_time_s(self) -> float:
        return self.compiled.compile_time_s + self.start.compile_time_s

    def _setup(self, P: np.ndarray):
        """Per-column x0 and f_const, and the shared constants (checked shared)."""
        differ = [PARAMETERS[i] for i in SHARED_ENTRIES if not np.all(P[:, i] == P[0, i])]
        if differ:
            raise ValueError(
                f"p: got columns with different {', '.join(differ)}, expected one value per "
                "batch of each entry that enters the matrices ("
                + ", ".join(PARAMETERS[i] for i in SHARED_ENTRIES)
                + "; the other entries may differ)"
            )
        i_fc = CONSTANTS.index("f_const")
        fun = self.setup.function
        if self._setup_map is None:  # the batch's columns in one call (the same compiled code)
            self._setup_map = fun.map(self.batch)
        outs = self._setup_map(P.T)
        shared = {}
        for nm in self.kernel.shared:
            k = CONSTANTS.index(nm)
            first = outs[k][:, : fun.sparsity_out(k).size2()]  # column 0's block
            shared[nm] = np.array(first.nonzeros(), float)
        x0 = np.array(outs[-1].full(), float).T  # the initial states, one row per column
        f_const = np.array(outs[i_fc].full(), float).T  # dense, one row per column
        return np.ascontiguousarray(x0), np.ascontiguousarray(f_const), shared

    def _matrix_setup(self, P: np.ndarray, matrices):
        """x0, f_const and the shared constants of the columns P with the matrices (M, C, K)."""
        from drillopt.dynamics.reference import NumpyReference

        rs = self.system
        if not rs.options.random_matrices:
            raise ValueError(
                "matrices: got a run's own matrices, expected a system built with "
                "options.random_matrices = True (dense constants)"
            )
        if rs.top_drive is not None or rs.nonlinear is not None or not rs.options.bit_rock:
            raise ValueError(
                "matrices: got a run's own matrices, expected an ideal top drive, the linear "
                "forces and the bit-rock law (the NumPy setup of drillopt.dynamics.reference)"
            )
        n = rs.n
        mats = [np.asarray(a, float) for a in matrices]
        if len(mats) != 3 or any(a.shape != (n, n) for a in mats):
            raise ValueError(
                f"matrices: got shapes {[a.shape for a in mats]}, expected three {n} x {n} "
                "matrices (M, C, K)"
            )
        refs = [NumpyReference(rs, p, matrices=mats) for p in P]
        ref = refs[0]
        values = {
            "P": ref.P,
            "pc": ref.pc[:, None],
            "Pl": ref.Pl[None, :],
            "sc": np.atleast_2d(ref.sc),
            "C": ref.C,
            "K": ref.K,
            "PB": ref.PB,
            "G": ref.G,
        }
        sp = {nm: self.setup.function.sparsity_out(nm) for nm in self.kernel.shared}
        shared = {}
        for nm in self.kernel.shared:
            a = np.asarray(values[nm], float)
            if sp[nm].nnz() != a.size or sp[nm].shape != a.shape:
                raise ValueError(
                    f"matrices: the constant {nm} has {sp[nm].nnz()} structural entries of "
                    f"{a.size}, expected a dense one (options.random_matrices)"
                )
            shared[nm] = np.ascontiguousarray(a.ravel(order="F"))
        x0 = np.stack([r.initial_state() for r in refs])
        f_const = np.stack([r.f_const for r in refs])
        return x0, f_const, shared

    def _widths(self) -> dict[str, int]:
        """Values per column and step of each series."""
        rs = self.system
        n_nodes = rs.rows["v"].shape[0]
        return {
            s: n_nodes if s in NODE_SERIES else 3 * rs.n if s == "state" else 1 for s in self.series
        }

    def series_store(
        self, columns: int, n_steps: int | None = None, own: bool = False
    ) -> dict[str, np.ndarray] | None:
        """Buffers for the series of ``columns`` columns run batch by batch (``store`` of
        :meth:`run`): one step-major (rows, columns rounded up to the batch, width) array per
        series, every step kept; None when the kernel cannot write into them (CasADi's code of
        the kernel writes one batch's chunk only: :meth:`run` then stores each batch by
        itself). ``own``: the buffers of one batch (any kernel)."""
        if self.lanes is None and not own:
            return None
        n_steps = self.system.options.n_steps if n_steps is None else int(n_steps)
        rows = 1 + -(-n_steps // self.chunk) * self.chunk  # the last chunk's extra steps too
        width = -(-int(columns) // self.batch) * self.batch  # the last batch's padding too
        return {s: np.empty((rows, width, w)) for s, w in self._widths().items()}

    def _check_store(self, store, n_steps: int, save_every: int, column: int) -> None:
        """``store`` and ``column`` fit this engine, ``n_steps`` steps and every step kept."""
        if self.lanes is None:
            raise ValueError(
                "store: got buffers for the lane kernel, expected none with CasADi's code of "
                "the kernel (series_store returns None for it)"
            )
        if save_every != 1:
            raise ValueError(f"store: got save_every {save_every}, expected 1 (every step)")
        rows = 1 + -(-n_steps // self.chunk) * self.chunk
        for s, w in self._widths().items():
            a = store.get(s)
            ok = isinstance(a, np.ndarray) and a.flags.c_contiguous and a.ndim == 3
            if not (ok and a.shape[0] >= rows and a.shape[2] == w and a.dtype == float):
                raise ValueError(
                    f"store[{s!r}]: got {getattr(a, 'shape', a)!r}, expected a C-contiguous "
                    f"float array of (>= {rows}, columns, {w}) (Engine.series_store)"
                )
            if not (0 <= column and column + self.batch <= a.shape[1]):
                raise ValueError(
                    f"column: got {column}, expected 0 to {a.shape[1] - self.batch} (the "
                    f"store's {a.shape[1]} columns less a batch of {self.batch})"
                )

    def run(
        self,
        P: np.ndarray,
        n_steps: int | None = None,
        window: tuple[float, float] | None = None,
        stop_on_nonconvergence: bool = True,
        save_every: int = 1,
        progress: Callable[[float, float], None] | None = None,
        divergence_limit: float = DIVERGENCE_LIMIT,
        matrices: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        store: dict[str, np.ndarray] | None = None,
        column: int = 0,
    ) -> EngineRun:
        """Run the columns ``P`` (b parameter rows, b <= batch) for ``n_steps`` steps.

        Parameters
        ----------
        P : numpy.ndarray
            (b, 4) rows p = (f_c, U_in, Omega, W_0 - w_0), all with the same f_c and U_in, or
            (b, 6) rows with the top drive's gains (k_p, k_i) too, the same in every row (the
            default gains for (b, 4) rows).
        n_steps : int, optional
            Steps (default: the options' t_end / dt).
        window : (float, float), optional
            Window of the metrics (default: the whole run; checked by :func:`check_window`).
        stop_on_nonconvergence : bool
            A step whose correction did not converge stops its column (else it is flagged in
            the "converged" series and the column goes on).
        save_every : int
            Keep every ``save_every``-th step of the series.
        progress : callable, optional
            Called after each chunk with (simulated time, end time).
        divergence_limit : float
            A column whose sum of |modal displacements and velocities| exceeds this diverged.
        matrices : (M, C, K), optional
            The batch's own reduced matrices (n x n each; random matrices): the step's constants
            and the initial states are computed from them (NumPy,
            :class:`~drillopt.dynamics.reference.NumpyReference`). Needs a system built with
            ``options.random_matrices`` (dense constants), an ideal top drive and the linear
            forces.
        store : dict, optional
            Buffers of :meth:`series_store` shared by several batches: this batch's series are
            written into columns ``column`` to ``column + batch`` of them (by the kernel itself,
            no copy) and returned as views of them; every step kept (``save_every`` 1).
        column : int
            This batch's first column in ``store``.
        """
        t_wall = time.perf_counter()
        rs, B, m_chunk = self.system, self.batch, self.chunk
        h = rs.options.dt
        n_steps = rs.options.n_steps if n_steps is None else int(n_steps)
        P = rs.parameter_rows(P)
        b = P.shape[0]
        if not 1 <= b <= B:
            raise ValueError(f"P: got {b} rows, expected 1 to {B} (the batch size)")
        t_a, t_b = check_window(window, n_steps * h)
        j_a, j_b = window_steps(t_a, t_b, h)
        ctl = np.array([j_a, j_b, 1.0 if stop_on_nonconvergence else 0.0, divergence_limit])
        Pp = np.ascontiguousarray(np.concatenate([P, np.repeat(P[-1:], B - b, axis=0)]))
        if matrices is None:
            x0, f_const, shared = self._setup(Pp)
        else:
            x0, f_const, shared = self._matrix_setup(Pp, matrices)
        acc = np.ascontiguousarray(initial_accumulators(B).T)  # (B, A): an A x B matrix
        alive = np.ones(B)
        saved = np.arange(0, n_steps + 1, save_every)
        widths = self._widths()
        # every step kept: the kernel writes each chunk's series straight into the store,
        # held step-major (steps, columns, width) as the kernel lays out a chunk, so that a
        # chunk is one slice of it (no copy; the series returned are (b, T[, width]) views)
        direct = save_every == 1
        if store is not None:
            self._check_store(store, n_steps, save_every, column)
            buffers = store
        elif column != 0:
            raise ValueError(f"column: got {column}, expected 0 without a store")
        elif direct:
            buffers = self.series_store(B, n_steps, own=True)
        else:
            buffers = {s: np.full((saved.size, B, widths[s]), np.nan) for s in self.series}
        cols = slice(column, column + B)
        stride = next(iter(buffers.values())).shape[1] if buffers else B  # columns per step
        ctl = np.append(ctl, float(stride) if store is not None else 0.0)

        # step 0: the initial state observed
        nan, zero, one = np.full((1, B), np.nan), np.zeros((1, B)), np.ones((1, B))
        st_out = self.start.function.call([x0.T, Pp.T, ctl, acc.T, nan, zero, one, one, 0.0])
        alive = np.array(st_out[0].full(), float).ravel()
        acc = np.ascontiguousarray(np.array(st_out[1].full()).T)
        for s, val in zip(self.series, st_out[2:], strict=True):
            # width x B, column-major
            flat = np.array(val.full()).reshape(-1, order="F")
            buffers[s][0, cols] = flat.reshape(B, widths[s])

        # the chunks: zero-copy buffers (a C-ordered (B, k) array is a k x B CasADi matrix)
        x = np.ascontiguousarray(x0.copy())
        t_start = np.zeros(1)
        args = [x, acc, alive, t_start, Pp, ctl, np.ascontiguousarray(f_const)]
        args += [shared[nm] for nm in self.kernel.shared]
        res = [np.empty_like(x), np.empty_like(acc), np.empty_like(alive)]
        if not direct:
            res += [np.empty((m_chunk, B, widths[s])) for s in self.series]
        buf, trigger = self.compiled.function.buffer()
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        for i, r in enumerate(res):
            buf.set_res(i, memoryview(r))
        # a failed column's state at the start of the chunk it failed in, and that step
        restart = x.copy()
        restart_step = np.zeros(B, np.int64)
        done = 0
        while done < n_steps and alive[:b].any():
            t_start[0] = done * h
            if direct:  # the chunk's rows, from this batch's first column on
                for j, s in enumerate(self.series):
                    first = ((1 + done) * stride + column) * widths[s]
                    size = ((m_chunk - 1) * stride + B) * widths[s]
                    flat = buffers[s].reshape(-1)  # a view: the buffers are contiguous
                    buf.set_res(3 + j, memoryview(flat[first : first + size]))
            before = x.copy()
            trigger()
            newly = (alive > 0.5) & (res[2] < 0.5)
            restart[newly], restart_step[newly] = before[newly], done
            m = min(m_chunk, n_steps - done)  # the last chunk's extra steps are dropped
            if not direct:
                steps = np.arange(done + 1, done + 1 + m)
                keep = steps % save_every == 0
                kept = steps[keep] // save_every
                for s, r in zip(self.series, res[3:], strict=True):
                    buffers[s][kept] = r[:m][keep]
            x[:], acc[:], alive[:] = res[0], res[1], res[2]
            done += m
            if progress is not None and alive[:b].all():  # a failure ends the progress there
                progress(done * h, n_steps * h)
        store = {}
        for s in self.series:
            val = buffers[s][: saved.size, column : column + b]
            if direct:  # the steps after every column had failed
                val[1 + done :] = 0.0 if s == "iterations" else np.nan
            val = val.transpose(1, 0, 2)  # (b, T, width)
            if s == "iterations":  # NaN only where a kept step was not reached (0 iterations)
                it = val[..., 0] if direct else np.nan_to_num(val[..., 0], nan=0.0)
                store[s] = it.astype(np.int16)
            else:
                store[s] = val if (s in NODE_SERIES or s == "state") else val[..., 0]
        acc_b = acc[:b].T  # (A, b)
        kind = acc_b[ACCUMULATORS.index("failure_kind")].astype(np.int8)
        fail = acc_b[ACCUMULATORS.index("failure_step")].astype(np.int64)
        metrics = window_metrics(acc_b, P[:, 2], h, rs.bit_area)
        return EngineRun(
            steps=saved,
            series=store,
            metrics=metrics,
            status=kind,
            failure_step=fail,
            state=np.where((kind > 0)[:, None], restart[:b], x[:b]),
            state_step=np.where(kind > 0, restart_step[:b], done),
            wall_time_s=time.perf_counter() - t_wall,
        )


__all__ = ["FAILURE", "LANES", "Engine", "EngineRun", "auto_lanes", "check_window"]
