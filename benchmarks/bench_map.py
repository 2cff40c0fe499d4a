"""An operating map against single runs: a 9 x 9 WOB x rpm map of 30 s runs on 2 cores.

Run: ``python benchmarks/bench_map.py [--n 9] [--t-end 30] [--workers 2] [--sampled]``

Prints, in one run (same machine state, warm code cache: the kernels are compiled by a short
warm-up first, outside the timings):

- the map (:func:`drillopt.maps.run.run_map`, "processes" executor, ``--workers`` local
  processes, one WOB row per batch): wall time, including the workers' start-up and model build;
- the same n x n setpoints as single runs in this process, measured in the same run: n^2 calls of
  ``drillopt.simulate`` (each builds the model, as a script calling the API does), and n^2
  :meth:`~drillopt.dynamics.simulation.Simulator.run` on one simulator built once (the run
  alone); the ratio of each to the map's wall time, and the largest difference of the stick-slip
  severity between a map cell and its single run (0: the same bits);
- with ``--sampled``: the map with ``--sigma`` (5 kN) and ``--samples`` (32) random hook loads
  per cell, its wall time and runs per second (long: n^2 (1 + samples) runs).

The runs start from the steady state of their setpoint and the metrics are taken over the last
third of the run (as the shipped robust study does, docs/optimization.md "Start and window").
Nothing is asserted; the figures go in the issue's closing note.
"""

from __future__ import annotations

import os

# one BLAS thread in this process, as in the workers (before numpy is imported)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

# drillopt is imported inside the functions: the workers (spawned) re-import this script's
# top level


def main() -> None:
    import drillopt as do
    from drillopt.dynamics.simulation import simulator
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.maps.grid import rpm_values, wob_values
    from drillopt.maps.run import run_map
    from drillopt.maps.study import MapStudy

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=9, help="values per axis (default 9)")
    p.add_argument("--t-end", type=float, default=30.0, help="simulated time per run, s")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the map")
    p.add_argument("--wob", default="60 kN:100 kN", help="WOB range A:B (the n values)")
    p.add_argument("--rpm", default="60:180", help="rpm range A:B (the n values)")
    p.add_argument("--sampled", action="store_true", help="also the map with random hook loads")
    p.add_argument("--sigma", default="5 kN", help="hook-load sigma of --sampled")
    p.add_argument("--samples", type=int, default=32, help="samples per cell of --sampled")
    args = p.parse_args()

    case = do.load_case("ritto2009")
    n, t_end = args.n, args.t_end
    window = (2.0 * t_end / 3.0, t_end)
    options = DynamicsOptions(t_end=t_end, start="steady")
    wob, rpm = wob_values(f"{args.wob}:{n}"), rpm_values(f"{args.rpm}:{n}")

    def study(t: float = t_end, rows=wob, **kw) -> MapStudy:
        opts = DynamicsOptions(t_end=t, start="steady")
        win = window if t == t_end else None
        return MapStudy(case, rows, rpm, opts, window=win, **kw)

    # warm-up: compile (or load) the map's kernel and simulate's, outside the timings
    t0 = time.perf_counter()
    run_map(study(0.1, wob[:1]), executor="serial")
    if args.sampled:  # its batches have another size: another kernel
        run_map(study(0.1, wob[:1], sigma=5e3, samples=args.samples), executor="serial")
    do.simulate(case, t_end=0.1)
    print(f"warm-up (compile or load the kernels): {time.perf_counter() - t0:.1f} s")

    t0 = time.perf_counter()
    res = run_map(study(), executor="processes", workers=args.workers)
    t_map = time.perf_counter() - t0
    print(
        f"map {n} x {n} of {t_end:g} s runs, {args.workers} worker processes: {t_map:.2f} s wall "
        f"({res.summary()['compute_time_s']:.2f} s in batches)"
    )

    t0 = time.perf_counter()
    sev_api = np.empty((n, n))
    for i, f_c in enumerate(wob):
        for j, omega in enumerate(rpm):
            r = do.simulate(
                case, wob=f_c, rpm=f"{omega!r} rad/s", t_end=t_end, start="steady"
            ).metrics(window=window)
            sev_api[i, j] = r["stick_slip_severity"]
    t_api = time.perf_counter() - t0
    print(
        f"{n * n} calls of drillopt.simulate (one process): {t_api:.2f} s, "
        f"{t_api / t_map:.1f} x the map's wall time"
    )

    sim = simulator(case, options)
    t0 = time.perf_counter()
    sev_run = np.empty((n, n))
    for i, f_c in enumerate(wob):
        for j, omega in enumerate(rpm):
            r = sim.run(sim.parameters(f_c, omega, None, 0.0)).metrics(window=window)
            sev_run[i, j] = r["stick_slip_severity"]
    t_run = time.perf_counter() - t0
    print(
        f"{n * n} Simulator.run on one simulator (one process): {t_run:.2f} s, "
        f"{t_run / t_map:.2f} x the map's wall time"
    )
    sev_map = res.nominal("stick_slip_severity")
    print(
        "largest |severity(map cell) - severity(single run)|: "
        f"{np.max(np.abs(sev_map - sev_api)):.3g} (drillopt.simulate), "
        f"{np.max(np.abs(sev_map - sev_run)):.3g} (Simulator.run); "
        f"cells in stick-slip (severity > 0.5): {int((sev_map > 0.5).sum())} of {n * n}"
    )

    if args.sampled:
        from drillopt.maps.grid import sigma_force

        sampled = study(sigma=sigma_force(args.sigma), samples=args.samples, seed=1)
        t0 = time.perf_counter()
        res_s = run_map(sampled, executor="processes", workers=args.workers)
        t_s = time.perf_counter() - t0
        runs = n * n * sampled.runs
        p_ss = res_s.probability("stick_slip_severity", 0.5)
        print(
            f"sampled map ({args.sigma}, {args.samples} samples per cell: {runs} runs in "
            f"{len(sampled.batches())} batches of up to {sampled.batch_size}): {t_s:.1f} s wall, "
            f"{runs / t_s:.1f} runs/s; cells with P(severity > 0.5) > 0: "
            f"{int((p_ss > 0).sum())} of {n * n}"
        )


if __name__ == "__main__":
    main()
