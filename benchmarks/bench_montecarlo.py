"""Monte Carlo at scale: 200 realisations of the 20 s seed case with 1 and 2 local workers.

Run: ``python benchmarks/bench_montecarlo.py [--samples 200] [--big 1000] [--batch 16]``

Prints, in one run (same machine state, warm code cache):

- the single-run time: :meth:`~drillopt.dynamics.simulation.Simulator.run` of one 20 s seed run,
  best of 5 (compiled, one BLAS thread as in the workers), and ``samples`` times it, the
  ideal serial cost;
- for 1 and 2 local worker processes ("processes" executor, streaming to a Zarr store in a
  temporary directory): wall time, realisations per second, parallel efficiency
  T(1) / (2 T(2)), and the overhead against ``samples`` x the single-run time (start-up of the
  workers, batching, post-processing of the series, writing the store), with the peak resident
  memory of this process and of the largest worker;
- with ``--big N``: the same with 2 workers for N realisations (target: 1000 in at most
  3 minutes) and its resident memory along the run (memory bounded by the batch, not by N);
  with ``--big-serial`` also with 1 worker, for the parallel efficiency at that size.

Nothing is asserted; the figures go in the issue's closing note.
"""

from __future__ import annotations

import os

# one BLAS thread in this process, as in the workers (before numpy is imported)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

# drillopt is imported inside the functions: the workers (spawned) re-import this script's
# top level, and a light one keeps their start-up what a user of the command line sees

TARGET_BIG_S = 180.0
TARGET_EFFICIENCY = 0.85


def _maxrss_mb(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux: kB


def _reset_peak() -> None:
    """Reset this process' peak resident memory (Linux: VmHWM), so that each run's is its own."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def _rss_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _peak_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return _maxrss_mb(resource.RUSAGE_SELF)


def _run(study, workers: int, root: str, tag: str) -> dict:
    from drillopt.uq.montecarlo import run_montecarlo

    store = os.path.join(root, f"{tag}.zarr")
    shutil.rmtree(store, ignore_errors=True)
    _reset_peak()
    trend: list[tuple[int, float]] = []
    t0 = time.perf_counter()
    res = run_montecarlo(
        study,
        store,
        executor="processes",
        workers=workers,
        progress=lambda done, total, elapsed: trend.append((done, _rss_mb())),
    )
    wall = time.perf_counter() - t0
    peak = _peak_mb()
    _reset_peak()
    t1 = time.perf_counter()
    summary = res.summary()
    stats_wall = time.perf_counter() - t1
    stats_peak = _peak_mb()
    du = sum(f.stat().st_size for f in __import__("pathlib").Path(store).rglob("*") if f.is_file())
    return {
        "wall": wall,
        "rate": study.samples / wall,
        "compute": summary["compute_time_s"],
        "stats_wall": stats_wall,
        "stats_peak_mb": stats_peak,
        "ok": int(res.ok.sum()),
        "store_mb": du / 2**20,
        "peak_mb": peak,
        "trend": trend,
        "result": res,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--big", type=int, default=0, help="also run N realisations, 2 workers")
    ap.add_argument(
        "--big-serial",
        action="store_true",
        help="also run the --big study with 1 worker (its parallel efficiency)",
    )
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--sigma", type=float, default=5e3)
    args = ap.parse_args()

    from drillopt.dynamics.simulation import simulator
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case
    from drillopt.uq.montecarlo import MonteCarloStudy

    case = load_case("ritto2009")
    opts = DynamicsOptions(t_end=args.t_end)
    sim = simulator(case, opts)
    sim.run()
    single = min(_timed(sim.run) for _ in range(5))
    ideal = args.samples * single
    cores = os.cpu_count()
    print(
        f"# bench_montecarlo: ritto2009, {args.t_end:g} s runs, dt = {opts.dt:g} s, "
        f"sigma = {args.sigma:g} N, batch {args.batch}, {cores} CPUs"
    )
    rows = [("single run (Simulator.run, compiled, best of 5)", f"{single:.3f} s", "")]
    rows.append((f"{args.samples} x single run", f"{ideal:.2f} s", "ideal serial cost"))
    study = MonteCarloStudy(
        case, sigma=args.sigma, samples=args.samples, seed=2026, options=opts, batch=args.batch
    )
    root = tempfile.mkdtemp(prefix="bench_mc_")
    try:
        r1 = _run(study, 1, root, "w1")
        rss_1 = _maxrss_mb(resource.RUSAGE_CHILDREN)
        r2 = _run(study, 2, root, "w2")
        rss_children = _maxrss_mb(resource.RUSAGE_CHILDREN)
        same = all(
            np.array_equal(
                np.asarray(r1["result"].series(k)[:]),
                np.asarray(r2["result"].series(k)[:]),
                equal_nan=True,
            )
            for k in ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
        )
        eff = r1["wall"] / (2 * r2["wall"])
        for w, r in ((1, r1), (2, r2)):
            rows.append(
                (
                    f"{args.samples} realisations, {w} worker{'s' if w > 1 else ''}",
                    f"{r['wall']:.2f} s",
                    f"{r['rate']:.2f} realisations/s; overhead vs {args.samples} x single: "
                    f"{r['wall'] * w / ideal - 1:+.1%} of worker time "
                    f"(batches computed in {r['compute']:.1f} s); {r['ok']} ok",
                )
            )
        rows.append(
            (
                "parallel efficiency T1 / (2 T2)",
                f"{eff:.3f}",
                f"target >= {TARGET_EFFICIENCY}: {'met' if eff >= TARGET_EFFICIENCY else 'NOT met'}"
                f"; stores identical: {same}",
            )
        )
        rows.append(
            (
                "peak memory",
                f"{r2['peak_mb']:.0f} MB",
                f"this process during the 2-worker run; largest worker {rss_children:.0f} MB "
                f"(after the 1-worker run {rss_1:.0f} MB); store {r2['store_mb']:.0f} MB; "
                f"statistics of the store (summary) {r2['stats_wall']:.1f} s, peak "
                f"{r2['stats_peak_mb']:.0f} MB",
            )
        )
        if args.big:
            big = MonteCarloStudy(
                case, sigma=args.sigma, samples=args.big, seed=2027, options=opts, batch=args.batch
            )
            rb = _run(big, 2, root, "big")
            rss_big = _maxrss_mb(resource.RUSAGE_CHILDREN)
            rows.append(
                (
                    f"{args.big} realisations, 2 workers",
                    f"{rb['wall']:.1f} s",
                    f"{rb['rate']:.2f} realisations/s; target <= {TARGET_BIG_S:g} s: "
                    f"{'met' if rb['wall'] <= TARGET_BIG_S else 'NOT met'}; {rb['ok']} ok",
                )
            )
            if args.big_serial:
                rb1 = _run(big, 1, root, "big1")
                eff_big = rb1["wall"] / (2 * rb["wall"])
                rows.append(
                    (
                        f"{args.big} realisations, 1 worker",
                        f"{rb1['wall']:.1f} s",
                        f"{rb1['rate']:.2f} realisations/s; parallel efficiency T1 / (2 T2) = "
                        f"{eff_big:.3f} (target >= {TARGET_EFFICIENCY}: "
                        f"{'met' if eff_big >= TARGET_EFFICIENCY else 'NOT met'})",
                    )
                )
            tr = rb["trend"]
            q = [tr[int(i)] for i in np.linspace(0, len(tr) - 1, 5)]
            rows.append(
                (
                    "resident memory during the big run",
                    f"{max(r for _, r in tr):.0f} MB",
                    "max at the batch ends; at "
                    + ", ".join(f"{d} done: {r:.0f} MB" for d, r in q)
                    + " (flat: bounded by the batch, not by N)",
                )
            )
            rows.append(
                (
                    "peak memory, big run",
                    f"{rb['peak_mb']:.0f} MB",
                    f"this process during the big run; largest worker so far {rss_big:.0f} MB; "
                    f"store {rb['store_mb']:.0f} MB; statistics {rb['stats_wall']:.1f} s, peak "
                    f"{rb['stats_peak_mb']:.0f} MB (per-instant quantiles need all N values "
                    "of a block of instants)",
                )
            )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    w = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{w}}  {value:>10}  {note}")


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
