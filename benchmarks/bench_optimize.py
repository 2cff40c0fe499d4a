"""The shipped robust study: each solver's wall time and simulations, and the cost of a gradient.

Run: ``python benchmarks/bench_optimize.py [--study studies/robust_vs_nominal.toml]
[--solvers ipopt scp cobyqa] [--nominal | --problems nominal robust] [--cold] [--workers N]
[--nonlinear] [--eccentricity E]`` (with ``--solvers cobyqa`` alone, the derivative-free solver,
no sensitivities are built or timed). ``--problems nominal robust --cold`` measures the shipped
study's target in one run: both problems built (from an empty code cache: ``--cold``, a fresh
temporary ``DRILLOPT_CACHE_DIR``) and solved, one after the other in one process.

Prints, in one run: the build time of the problem (model, CasADi Functions, compiling the
quantity Function and its forward sensitivities, or loading them from the cache; with
``--workers`` the start of the worker processes too), the wall time of one objective evaluation
(all scenarios, values only) and of one objective-plus-gradient evaluation (values and the
forward sensitivities of every scenario along the three decisions, chain rule through the Beta
scenarios) at the start point, best of 3 at fresh points, and their ratio; then for each
solver: status, iterations, wall time, simulations (values only) and simulations with
gradients, and the E[ROP] found, with the relative difference between the solvers (target:
within 1 %) and the total against the 10-minute target; with several problems, the total of
their builds and solves against the 60 s target of the shipped study. Nothing is asserted.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

TARGET_S = 600.0
#: the shipped study: build + nominal + robust solves
TARGET_STUDY_S = 60.0


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(root / "studies" / "robust_vs_nominal.toml"))
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "scp"])
    ap.add_argument("--nominal", action="store_true", help="the nominal problem instead")
    ap.add_argument(
        "--problems",
        nargs="+",
        choices=["nominal", "robust"],
        default=None,
        help="the problems, in this order, in one process (default: robust, or --nominal)",
    )
    ap.add_argument(
        "--cold", action="store_true", help="an empty code cache (a fresh temporary folder)"
    )
    ap.add_argument(
        "--workers", type=int, default=None, help="the scenarios on N local processes (N > 1)"
    )
    ap.add_argument(
        "--nonlinear", action="store_true", help="the full nonlinear forces on (f_ke + f_se)"
    )
    ap.add_argument(
        "--eccentricity", type=float, default=0.0, help="collar mass eccentricity, m (default 0)"
    )
    args = ap.parse_args()
    if args.cold:
        import tempfile

        os.environ["DRILLOPT_CACHE_DIR"] = tempfile.mkdtemp(prefix="drillopt-bench-cache-")
    problems = args.problems or (["nominal"] if args.nominal else ["robust"])

    import dataclasses

    from drillopt.optim.studyfile import load_study

    study = load_study(args.study)
    if args.nonlinear or args.eccentricity:
        case = study.case
        case = dataclasses.replace(
            case,
            model=dataclasses.replace(case.model, nonlinear_forces=bool(args.nonlinear)),
            excitation=dataclasses.replace(case.excitation, eccentricity=args.eccentricity),
        )
        study = dataclasses.replace(study, case=case)
    grand = 0.0
    for problem in problems:
        grand += bench_problem(study, args, problem == "nominal")
    if len(problems) > 1:
        print(
            f"# {' + '.join(problems)}: builds and solves {grand:.1f} s in total; target "
            f"<= {TARGET_STUDY_S:g} s (the shipped study): "
            f"{'met' if grand <= TARGET_STUDY_S else 'missed'}"
            + ("; empty code cache at the start" if args.cold else "")
        )


def bench_problem(study, args: argparse.Namespace, nominal: bool) -> float:
    """One problem's table (build, evaluations, each solver); returns its build + solves (s)."""
    from drillopt.optim.problem import ScenarioEvaluator
    from drillopt.optim.run import optimize

    t0 = time.perf_counter()
    # the derivative-free solver needs no sensitivities: not built, nor timed, when it is alone
    grads = any(s != "cobyqa" for s in args.solvers)
    ev = ScenarioEvaluator.from_study(
        study, nominal=nominal, workers=args.workers, derivatives=grads
    )
    build = time.perf_counter() - t0
    z0 = study.start_point()
    K = ev.rule(float(z0[0])).weights.size
    t_val, t_grad = [], []
    for k in range(3):
        z = z0 * (1 + 1e-6 * (k + 1))  # a fresh point: nothing cached
        t = time.perf_counter()
        ev.evaluate(z, derivatives=False)
        t_val.append(time.perf_counter() - t)
        if grads:
            t = time.perf_counter()
            ev.evaluate(z * (1 + 1e-7), derivatives=True)
            t_grad.append(time.perf_counter() - t)
    tv, tg = min(t_val), (min(t_grad) if grads else float("nan"))
    problem = "nominal" if nominal else "robust"
    t_a, t_b = study.window
    print(
        f"# bench_optimize: {study.name}, {problem} problem, {K} scenario(s) "
        f"({study.scenarios.rule}), runs of {study.simulation.t_end:g} s, window "
        f"[{t_a:g}, {t_b:g}] s, dt {study.simulation.dt:g} s; full nonlinear forces "
        f"{'on' if ev.system.nonlinear is not None else 'off'}, eccentricity "
        f"{1e3 * ev.system.options.eccentricity:g} mm, workers {args.workers or 1}"
    )
    rows = [
        ("build (model, Functions, compile or cache)", f"{build:.1f} s", ""),
        ("one objective evaluation", f"{tv:.3f} s", f"{K} simulations, best of 3"),
        (
            "one objective + gradient evaluation",
            f"{tg:.3f} s",
            f"{K} simulations with forward sensitivities; ratio {tg / tv:.1f} x the objective "
            "alone",
        ),
    ]
    found = {}
    total = build
    for solver in args.solvers:
        ev.cache.clear()
        res, _ = optimize(study, nominal=nominal, solver=solver, evaluator=ev)
        total += res.wall_time_s
        found[solver] = res.report["expected_rop_m_per_s"]
        sp = res.report["setpoint"]
        rows.append(
            (
                f"{solver}",
                f"{res.wall_time_s:.1f} s",
                f"{res.status}; {res.iterations} iterations; {res.simulations} simulations + "
                f"{res.gradient_simulations} with gradients; E[ROP] "
                f"{res.report['expected_rop_m_per_h']:.4f} m/h at {sp['wob_kn']:.2f} kN, "
                f"{sp['rpm']:.1f} rpm, U_i {sp['inlet_velocity_m_per_s']:.3f} m/s",
            )
        )
    if len(found) == 2:
        a, b = found.values()
        rel = abs(a - b) / max(abs(a), abs(b))
        rows.append(
            (
                "solvers' E[ROP] difference",
                f"{100 * rel:.3f} %",
                f"target <= 1 %: {'met' if rel <= 0.01 else 'NOT met'}",
            )
        )
    rows.append(
        (
            "build + all solves",
            f"{total:.1f} s",
            f"target <= {TARGET_S:g} s per solve: "
            f"{'met' if total <= TARGET_S else 'see the rows above'}",
        )
    )
    w = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{w}}  {value:>10}  {note}")
    return total


if __name__ == "__main__":
    main()
