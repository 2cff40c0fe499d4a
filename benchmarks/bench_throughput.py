"""Throughput of the rollout engine: one run against a realisation inside a lockstep batch.

Run: ``python benchmarks/bench_throughput.py [--batches 1 4 8 16 32 64] [--draws 64]
[--kernels lanes casadi] [--lanes 4 8]``

Prints, in one run (same process, warm code cache, one BLAS thread, one core), for each kernel
asked (``lanes``: the lane kernel of :mod:`drillopt.dynamics.lanekernel`, the default;
``casadi``: CasADi's generated code of the same kernel, the engine before the lane kernel,
``DRILLOPT_KERNEL=casadi``):

- a single 20 s seed run (:meth:`~drillopt.dynamics.simulation.Simulator.run`, a batch of one
  through the engine, all series of a Result), best of ``--repeat`` (at least 5);
- for each batch size B: the wall time per realisation of ``--draws`` hook-load draws
  (sigma 5 kN) through :class:`~drillopt.uq.scenarios.ScenarioRunner` (the lockstep kernel, the
  series of a Monte Carlo store and the window metrics: post-processing included), best of
  ``--repeat`` (at least 5; the repeats go round the single run and every batch size in turn),
  its ratio to the single run measured above, the build time (Functions + compile
  or cache) and whether every series and metric equals the B = 1 batch bit for bit;
- with ``--lanes``, a table of the lane kernel for each most-lanes setting (the engine's
  :data:`~drillopt.dynamics.engine.LANES`, by default one vector register of doubles: 4 with
  AVX2, 8 with AVX-512), to choose it by measurement;
- the targets of the throughput issue: <= 25 ms per realisation (<= 0.25 x a single run) and
  <= 60 ms per single run.

Nothing is asserted; the figures go in the issue's closing note.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from tables import best, print_table  # noqa: E402

TARGET_BATCH_S = 0.025
TARGET_SINGLE_S = 0.060
#: per realisation in a batch against a single run
TARGET_RATIO = 0.25


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 4, 8, 16, 32, 64])
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--sigma", type=float, default=5e3)
    ap.add_argument("--eccentricity", type=float, default=0.0, help="collar eccentricity, m")
    ap.add_argument("--kernels", nargs="+", default=["lanes"], choices=["lanes", "casadi"])
    ap.add_argument(
        "--lanes",
        type=int,
        nargs="+",
        default=None,
        help="the lane kernel's most lanes, one table each (default: the engine's LANES)",
    )
    args = ap.parse_args()
    import drillopt.dynamics.engine as engine

    for kernel in args.kernels:
        os.environ["DRILLOPT_KERNEL"] = kernel
        for lanes in (args.lanes or [engine.LANES]) if kernel == "lanes" else [None]:
            if lanes is not None:
                engine.LANES = lanes
            measure(args, kernel, lanes)


def measure(args: argparse.Namespace, kernel: str, lanes: int | None = None) -> None:
    """The table of one kernel."""
    from drillopt.dynamics.simulation import simulator
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case
    from drillopt.reduced.model import build_model
    from drillopt.uq.scenarios import ScenarioRunner

    case = load_case("ritto2009")
    model = build_model(case)
    opts = DynamicsOptions(t_end=args.t_end, eccentricity=args.eccentricity)
    rows: list[tuple[str, str, str]] = []

    sim = simulator(case, opts, model=model)
    p = sim.parameters()
    dev = np.random.default_rng(2026).normal(0.0, args.sigma, args.draws)
    runners, builds = {}, {}
    for B in args.batches:
        t0 = time.perf_counter()
        runners[B] = ScenarioRunner(case, opts, batch=B, model=model)
        builds[B] = time.perf_counter() - t0
    # the repeats round-robin over the single run and the batch sizes, so that a slow spell of
    # the machine weighs on all of them alike (the ratios are measured side by side)
    t_single, t_batch, outs = float("inf"), dict.fromkeys(args.batches, float("inf")), {}
    reps = max(args.repeat, 5)
    for _ in range(reps):
        t, res = best(lambda: sim.run(p), 1)
        t_single = min(t_single, t)
        for B, runner in runners.items():
            t, outs[B] = best(lambda r=runner: r.run(dev), 1)
            t_batch[B] = min(t_batch[B], t)
    verdict = "meets" if t_single <= TARGET_SINGLE_S else "misses"
    rows.append(
        (
            "single run",
            f"{1e3 * t_single:.1f} ms",
            f"Simulator.run, best of {reps}, {sim.rollout.backend}; {verdict} the "
            f"{1e3 * TARGET_SINGLE_S:.0f} ms target; mean iterations "
            f"{res['iterations'][1:].mean():.3f}",
        )
    )
    ref = outs[args.batches[0]]
    for B, runner in runners.items():
        out, per = outs[B], t_batch[B] / dev.size
        if B == args.batches[0]:
            same = "reference"
        else:
            eq = all(
                np.array_equal(out.series[k], ref.series[k], equal_nan=True) for k in out.series
            ) and all(
                np.array_equal(out.metrics[k], ref.metrics[k], equal_nan=True) for k in out.metrics
            )
            same = f"bit-identical to B = {args.batches[0]}: {eq}"
        verdict = "meets" if per <= TARGET_BATCH_S else "misses"
        ratio = "meets" if per <= TARGET_RATIO * t_single else "misses"
        rows.append(
            (
                f"batch of {B}",
                f"{1e3 * per:.1f} ms",
                f"per realisation, {dev.size} draws, best of {reps}; "
                f"{per / t_single:.3f} x the single run ({ratio} {TARGET_RATIO:g} x); {verdict} "
                f"{1e3 * TARGET_BATCH_S:.0f} ms; build {builds[B]:.1f} s ({runner.backend}); "
                f"{same}",
            )
        )

    most = f" (at most {lanes} lanes)" if lanes is not None else ""
    print(
        f"# bench_throughput, {kernel} kernel{most}: ritto2009, {args.t_end:g} s runs, "
        f"dt = {opts.dt} s, one core"
    )
    print_table(rows)


if __name__ == "__main__":
    main()
