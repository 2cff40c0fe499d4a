"""Time of one 20 s run of the seed case: build, compile, compiled / virtual machine / NumPy runs.

Run: ``python benchmarks/bench_simulate.py [--repeat N] [--t-end S] [--reference-steps N]``

For the built-in case ``ritto2009`` (56 elements, 32 modes) at the default time step of
:class:`~drillopt.dynamics.system.DynamicsOptions`, prints a table of

- build: the model (:func:`drillopt.reduced.model.build_model`) and the CasADi Functions (reduced
  system, setup, step and the rollout of one chunk);
- compile: first (a fresh temporary ``DRILLOPT_CACHE_DIR``) and cached (a second
  :func:`~drillopt.dynamics.compile.compiled` call: code generation, hash and load, no compiler);
- the run (:meth:`~drillopt.dynamics.simulation.Simulator.run`) compiled (best of N), the compiled
  rollout kernel alone (its calls, without converting the outputs to NumPy or post-processing),
  the same run on CasADi's virtual machine (``compiler=None``) and the NumPy reference
  (:meth:`~drillopt.dynamics.reference.NumpyReference.run`, scaled from ``--reference-steps`` when
  that is shorter, and then said so);
- one :func:`~drillopt.dynamics.simulation.simulate` call end to end (model, Functions, loading the
  cached libraries and the run);
- the floating-point rate of the compiled run against this machine's dense matrix-multiply rate
  (numpy float64 1000 x 1000 matmul, BLAS limited to one thread through the environment);
- the same 20 s seed run with the full nonlinear forces f_ke + f_se on (target at most
  30 s on one core, the seed needed about 60 minutes): building its Functions, its first
  compile, the compiled run (best of N) and its ratio to the run without them measured in this
  same benchmark, the virtual machine's run, and a run with a lateral excitation (collar
  eccentricity 5 mm) where the lateral motion, the contacts and the nonlinear coupling are
  active (``--no-nonlinear`` skips this part).

FLOPs are a static count of the symbolic step, not a hardware counter: every arithmetic
instruction of the SX correction body (+, -, *, /, negation, square, sqrt, fabs, fmax, ...; each
counts 1, comparisons and selects are listed apart and not counted) times the mean iterations per
step of the run, plus the MX part of the step outside the body (2 nnz(A) for each sparse
matrix-vector product A x, nnz of the result for elementwise operations, 2 n for a dot product).
The body counted is the one the run takes: without the contact law when the run never touches
the wall (the seed run), with it otherwise. This counts the single-column step of
drillopt.dynamics.newmark, which the batch kernel's column computes bit for bit. The per-run
setup (the bordered inverse, once per run) is left out. Nothing is asserted.
"""

from __future__ import annotations

import os

# one BLAS thread for the matmul reference and the NumPy baseline (before numpy is imported)
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _var in _THREAD_VARS:
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from tables import best, print_table  # noqa: E402

from drillopt.dynamics.compile import compiled, find_compiler  # noqa: E402
from drillopt.dynamics.engine import Engine  # noqa: E402
from drillopt.dynamics.kernel import batch_kernel  # noqa: E402
from drillopt.dynamics.newmark import build_functions  # noqa: E402
from drillopt.dynamics.reference import NumpyReference  # noqa: E402
from drillopt.dynamics.simulation import (  # noqa: E402
    DEFAULT_CHUNK,
    SIMULATE_SERIES,
    simulate,
    simulator,
)
from drillopt.dynamics.system import DynamicsOptions, reduced_system  # noqa: E402
from drillopt.io.casefile import load_case  # noqa: E402
from drillopt.reduced.model import build_model  # noqa: E402

TARGET_S = 0.25
TARGET_NONLINEAR_S = 30.0

_SX_FLOPS = {
    ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV,
    ca.OP_SQRT, ca.OP_FABS, ca.OP_FMAX, ca.OP_FMIN, ca.OP_EXP, ca.OP_LOG, ca.OP_POW,
    ca.OP_CONSTPOW, ca.OP_TANH, ca.OP_SIN, ca.OP_COS, ca.OP_ATAN2, ca.OP_SIGN, ca.OP_FMOD,
    ca.OP_HYPOT, ca.OP_COPYSIGN, ca.OP_ERF, ca.OP_LOG1P, ca.OP_EXPM1,
}  # fmt: skip
_SX_OTHER = {ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND, ca.OP_OR,
             ca.OP_IF_ELSE_ZERO}  # fmt: skip
_MX_ELEMENTWISE = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_NEG, ca.OP_SQ, ca.OP_SQRT,
                   ca.OP_FABS, ca.OP_FMAX, ca.OP_FMIN, ca.OP_TWICE, ca.OP_INV}  # fmt: skip
_NO_DATA = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}


def sx_flops(fun: ca.Function) -> tuple[int, int]:
    """(arithmetic instructions, comparisons and selects) of an SX Function."""
    ids = [fun.instruction_id(k) for k in range(fun.n_instructions())]
    return sum(i in _SX_FLOPS for i in ids), sum(i in _SX_OTHER for i in ids)


def step_flops(step: ca.Function, mean_iterations: float) -> dict[str, float]:
    """Static FLOP count of one Newmark step (see the module docstring)."""
    body = step.find_function("body")
    body_flops, body_other = sx_flops(body)
    try:
        free_flops, _ = sx_flops(step.find_function("body_free"))
    except RuntimeError:  # no contact law: one body
        free_flops = body_flops
    outer, calls, other = 0, 0, 0
    for k in range(step.n_instructions()):
        op = step.instruction_id(k)
        if op in _NO_DATA:
            continue
        if op == ca.OP_CALL:
            calls += 1
            continue
        x = step.instruction_MX(k)
        if op == ca.OP_MTIMES:  # z + A y with A sparse, y dense
            outer += 2 * x.dep(1).nnz() * x.dep(2).size2()
        elif op == ca.OP_DOT:
            outer += 2 * x.dep(0).nnz()
        elif op in _MX_ELEMENTWISE:
            outer += x.nnz()
        elif op in (ca.OP_LT, ca.OP_LE, ca.OP_OR, ca.OP_AND, ca.OP_NOT):
            other += x.nnz()
    return {
        "body_flops": body_flops,
        "body_compare_select": body_other,
        "outer_flops": outer,
        "outer_compare": other,
        "body_calls_unrolled": calls,
        "flops_per_step": outer + mean_iterations * body_flops,
        "free_body_flops": free_flops,
        "flops_per_step_free": outer + mean_iterations * free_flops,
    }


def matmul_rate(n: int = 1000, repeat: int = 5) -> float:
    """FLOP/s of numpy's float64 n x n matmul (2 n^3 per product), best of ``repeat``."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    a @ b
    t, _ = best(lambda: a @ b, repeat)
    return 2.0 * n**3 / t


def kernel_time(sim, p, repeat: int) -> float:
    """Wall time of the engine with one series (the ROP) kept: the kernel calls and the loop,
    without the per-node series and the Result of Simulator.run."""
    eng = Engine(sim.system, sim.symbolic, sim.setup, 1, sim.chunk, ("rop",))
    P = np.asarray(p, float)[None, :]
    eng.run(P)
    t, _ = best(lambda: eng.run(P), repeat)
    return t


def _nonlinear_rows(row, case, model, opts, p, t_run, res, repeat: int) -> None:
    """The full-nonlinear part of the table (module docstring); same cache, same process."""
    import dataclasses

    nl = dataclasses.replace(opts, nonlinear=True)
    t0 = time.perf_counter()
    sim = simulator(case, nl, model=model)
    t_build = time.perf_counter() - t0
    row(
        "nonlinear: build + compile",
        f"{t_build:.3f} s",
        f"f_ke + f_se on; first compile: rollout {sim.rollout.compile_time_s:.2f} s, "
        f"setup {sim.setup.compile_time_s:.2f} s ({sim.rollout.backend})",
    )
    t_nl, res_nl = best(lambda: sim.run(p), repeat)
    t_kern = kernel_time(sim, p, repeat)
    its, its_lin = res_nl["iterations"][1:], res["iterations"][1:]
    verdict = "meets" if t_nl <= TARGET_NONLINEAR_S else "misses"
    row(
        f"nonlinear: run, {sim.rollout.backend}",
        f"{t_nl:.3f} s",
        f"best of {repeat}, one thread; {verdict} the {TARGET_NONLINEAR_S:g} s target; "
        f"{t_nl / t_run:.1f} x the run without them (same benchmark); the seed: ~3600 s",
    )
    row(
        "  kernel, one series",
        f"{t_kern:.3f} s",
        f"mean iterations per step {its.mean():.3f} (without them {its_lin.mean():.3f}), "
        f"max {its.max()}",
    )
    d = max(
        np.max(np.abs(res_nl[k] - res[k])) / np.max(np.abs(res[k]))
        for k in ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
    )
    row("  change of the bit series", f"{d:.1e}", "max relative, against the run without them")
    vm = simulator(case, nl, model=model, compiler=None)
    t0 = time.perf_counter()
    vm.run(p)
    t_vm = time.perf_counter() - t0
    row(
        "nonlinear: run, virtual machine",
        f"{t_vm:.3f} s",
        f"compiler=None, once; {t_vm / t_nl:.1f} x the compiled nonlinear run",
    )
    for on in (False, True):
        ex = dataclasses.replace(opts, nonlinear=on, eccentricity=5e-3)
        s2 = simulator(case, ex, model=model)
        t_ex, r_ex = best(lambda s2=s2: s2.run(p), repeat)
        label = "nonlinear" if on else "linear"
        row(
            f"{label}, eccentricity 5 mm: run",
            f"{t_ex:.3f} s",
            f"best of {repeat}; mean iterations {r_ex['iterations'][1:].mean():.3f}; "
            f"max contact force {r_ex['contact_force'].max() / 1e3:.1f} kN",
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N for the runs (default 3)")
    ap.add_argument("--t-end", type=float, default=20.0, help="simulated time, s (default 20)")
    ap.add_argument(
        "--reference-steps",
        type=int,
        default=0,
        help="steps of the NumPy reference (default 0: the whole run; fewer: scaled)",
    )
    ap.add_argument("--no-nonlinear", action="store_true", help="skip the full-nonlinear runs")
    args = ap.parse_args()

    case = load_case("ritto2009")
    opts = DynamicsOptions(t_end=args.t_end)
    rows: list[tuple[str, str, str]] = []

    def row(name: str, value: str, note: str = "") -> None:
        rows.append((name, value, note))

    # -- build ---------------------------------------------------------------------------------
    t_model, model = best(lambda: build_model(case), args.repeat)
    chunk = max(1, min(DEFAULT_CHUNK, opts.n_steps))

    def functions():
        rs = reduced_system(case, model.reduced, opts)
        sym = build_functions(rs)
        return rs, sym, batch_kernel(rs, sym, 1, chunk, SIMULATE_SERIES).chunk

    t_fun, (rs, sym, roll) = best(functions, args.repeat)
    n_el, n_modes = model.fe.mesh.n_elements, rs.n
    row("case", f"{case.name}", f"{n_el} elements, {n_modes} modes")
    row(
        "run",
        f"{opts.t_end:g} s",
        f"dt = {opts.dt:g} s, {opts.n_steps} steps, {opts.method}, chunk {chunk} steps",
    )
    row("build model", f"{t_model:.3f} s", f"best of {args.repeat}")
    row(
        "build CasADi Functions",
        f"{t_fun:.3f} s",
        "reduced system, setup, step, batch kernel (B = 1)",
    )

    cc = find_compiler()
    saved_cache = os.environ.get("DRILLOPT_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="drillopt-bench-") as tmp:
        os.environ["DRILLOPT_CACHE_DIR"] = tmp
        try:
            # -- compile ---------------------------------------------------------------------------
            t0 = time.perf_counter()
            c_setup, c_roll = compiled(sym.setup), compiled(roll)
            t_first = time.perf_counter() - t0
            t0 = time.perf_counter()
            k_setup, k_roll = compiled(sym.setup), compiled(roll)
            t_cached = time.perf_counter() - t0
            if c_roll.backend == "compiled":
                row(
                    "compile, first",
                    f"{t_first:.3f} s",
                    f"fresh cache; {cc}; rollout {c_roll.compile_time_s:.2f} s, "
                    f"setup {c_setup.compile_time_s:.2f} s",
                )
                row(
                    "compile, cached",
                    f"{t_cached:.3f} s",
                    f"second compiled() call: code generation, hash, load "
                    f"(cached: {k_roll.cached and k_setup.cached})",
                )
            else:
                row("compile", "n/a", f"virtual machine only: {c_roll.reason}")

            # -- runs ------------------------------------------------------------------------------
            sim = simulator(case, opts, model=model)
            p = sim.parameters()
            t_run, res = best(lambda: sim.run(p), args.repeat)
            t_kernel = kernel_time(sim, p, args.repeat)
            verdict = "meets" if t_run <= TARGET_S else "misses"
            row(
                f"run, {sim.rollout.backend}",
                f"{t_run:.3f} s",
                f"Simulator.run, best of {args.repeat}; {verdict} the {TARGET_S} s target; "
                f"{opts.t_end / t_run:.0f} x real time",
            )
            row(
                "  kernel, one series",
                f"{t_kernel:.3f} s",
                f"the engine keeping the ROP only; the other {t_run - t_kernel:.3f} s: the "
                "per-node series and the Result",
            )

            vm = simulator(case, opts, model=model, compiler=None)
            t_vm, res_vm = best(lambda: vm.run(p), args.repeat)
            row(
                "run, CasADi virtual machine",
                f"{t_vm:.3f} s",
                f"compiler=None, best of {args.repeat}; {t_vm / t_run:.1f} x the compiled run",
            )

            ref = NumpyReference(sim.system, p)
            n_ref = (
                opts.n_steps
                if args.reference_steps <= 0
                else min(args.reference_steps, opts.n_steps)
            )
            t0 = time.perf_counter()
            X_ref, _, _, _ = ref.run(n_ref)
            t_ref = time.perf_counter() - t0
            t_ref_full = t_ref * opts.n_steps / n_ref
            note = (
                "once, whole run"
                if n_ref == opts.n_steps
                else (f"SCALED from {n_ref} steps ({t_ref:.3f} s) to {opts.n_steps}")
            )
            row(
                "run, NumPy reference",
                f"{t_ref_full:.3f} s",
                f"{note}; {t_ref_full / t_run:.0f} x the compiled run",
            )

            rop_c = res["rop"][1 : n_ref + 1]
            rop_r = X_ref[:, n_modes : 2 * n_modes] @ sim.system.rows["bit_axial"]
            diff_vm = np.max(np.abs(res["rop"] - res_vm["rop"])) / np.max(np.abs(res["rop"]))
            diff_ref = np.max(np.abs(rop_c - rop_r)) / np.max(np.abs(rop_c))
            row(
                "  ROP agreement",
                f"{diff_vm:.1e} / {diff_ref:.1e}",
                "max relative difference compiled vs VM / vs NumPy (same steps)",
            )

            if not args.no_nonlinear:
                _nonlinear_rows(row, case, model, opts, p, t_run, res, args.repeat)

            t0 = time.perf_counter()
            res_e2e = simulate(case, opts)
            t_e2e = time.perf_counter() - t0
            a = res_e2e.attrs
            row(
                "simulate() end to end",
                f"{t_e2e:.3f} s",
                f"warm cache: build {a['build_time_s']:.2f} s, compile/load "
                f"{a['compile_time_s']:.2f} s, run {a['wall_time_s']:.3f} s",
            )
        finally:
            if saved_cache is None:
                os.environ.pop("DRILLOPT_CACHE_DIR", None)
            else:
                os.environ["DRILLOPT_CACHE_DIR"] = saved_cache

    # -- floating-point rate -------------------------------------------------------------------
    its = res["iterations"][1:]
    fl = step_flops(sym.step, float(its.mean()))
    # out of contact (the seed run) every iteration takes the body without the contact law
    in_contact = float(res["contact_force"].max()) > 0
    per_step = fl["flops_per_step"] if in_contact else fl["flops_per_step_free"]
    total = per_step * opts.n_steps
    peak = matmul_rate()
    threads = ", ".join(f"{v}={os.environ.get(v)}" for v in _THREAD_VARS)
    row(
        "FLOPs per step",
        f"{per_step:.0f}",
        f"static count: body {fl['body_flops'] if in_contact else fl['free_body_flops']} "
        f"({'with' if in_contact else 'without'} the contact law: the run "
        f"{'touches' if in_contact else 'never touches'} the wall; with it "
        f"{fl['body_flops']}) x {its.mean():.2f} mean iterations + outer "
        f"{fl['outer_flops']} ({fl['body_compare_select']} compare/select in the body and the "
        f"{fl['body_calls_unrolled']} unrolled Switch calls not counted)",
    )
    row("FLOPs of the run", f"{total:.3e}", f"{opts.n_steps} steps")
    row(
        "matmul rate (1 thread)",
        f"{peak / 1e9:.1f} GFLOP/s",
        f"numpy float64 1000 x 1000, best of 5; {threads}; threadpoolctl not used; "
        f"{len(os.sched_getaffinity(0))} CPUs visible",
    )
    for label, t in (("compiled run", t_run), ("rollout kernel", t_kernel)):
        rate = total / t
        row(
            f"achieved, {label}",
            f"{rate / 1e9:.2f} GFLOP/s",
            f"{100 * rate / peak:.1f} % of the matmul rate",
        )

    print_table(rows, rule=True)


if __name__ == "__main__":
    main()
