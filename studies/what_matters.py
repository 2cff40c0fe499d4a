"""What matters most: the seed's closing question, answered with Sobol indices.

Run: ``python studies/what_matters.py [--samples N] [--out-dir DIR] [--workers K] [--resume]
[--points seed,robust] [--stresses]``

The seed ends: "there are many sources of uncertainties in this problem, so more stochastic
analysis should be done to identify the uncertainties that affect the most the performance of the
system." This study ranks them. With the uncertain inputs of ``studies/what_matters.toml`` (the
hook load, sigma 5 kN; the five bit-rock constants +-10 %; the borehole friction; the two Rayleigh
coefficients +-50 %; the collar eccentricity) it estimates the first-order and total Sobol
indices (Saltelli's design, SALib's estimators, 95 % bootstrap intervals; docs/uncertainty.md) of
the mean ROP, the stick-slip severity, P(severity > 0.5), max WOB / f_c,cr, the largest top-drive
torque and the largest contact force at two setpoints:

1. the seed point (100 kN, 100 rpm, the case's flow);
2. the shipped robust optimum of ``studies/robust_vs_nominal.toml`` (94.24 kN, 200 rpm,
   1.141 m/s; docs/optimization.md).

For the smooth outputs (mean ROP, max WOB / f_c,cr, top-drive torque) a polynomial-chaos
surrogate of order 2 and 3 fitted on the same runs (:func:`drillopt.uq.pce.pce_from_design`,
the uniform germ)
gives the indices again, with its leave-one-out error, beside the sampled ones.

It writes ``DIR/<point>.zarr`` (the runs; ``--resume`` continues them), ``DIR/<point>/`` (bar
charts and convergence of the indices), ``DIR/summary.json`` and ``DIR/report.md``, and prints the
ranking table of each output (inputs by total index).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the shipped robust optimum (docs/optimization.md, "The shipped study: robust versus nominal"):
#: f_c, rpm, U_i
ROBUST_OPTIMUM = (94.24e3, 200.0, 1.141)


def ranking_lines(name: str, d: dict) -> list[str]:
    """The markdown table of one setpoint: per output, the inputs ranked by total index."""
    lines = [f"### {name}", ""]
    for out, table in d["outputs"].items():
        lines += [
            f"**{out}**",
            "",
            "| rank | input | first (95 % CI) | total (95 % CI) |",
            "|---|---|---|---|",
        ]
        for k, (inp, v) in enumerate(
            sorted(table.items(), key=lambda kv: -kv[1]["total"]), start=1
        ):
            lines.append(
                f"| {k} | {inp} | {v['first']:.3f} +- {v['first_ci']:.3f} | "
                f"{v['total']:.3f} +- {v['total_ci']:.3f} |"
            )
        lines.append("")
    for out, val in d["constant_outputs"].items():
        lines.append(f"**{out}**: the same in every run ({val:g}), no indices.")
        lines.append("")
    lines.append(
        f"{d['samples']} runs ({d['failed_runs']} failed) in {d['wall_time_s']:.1f} s wall time."
    )
    lines.append("")
    return lines


#: outputs whose response is smooth in the inputs (the PCE comparison)
SMOOTH = ("mean_rop_m_per_h", "max_wob_over_critical", "max_top_drive_torque_n_m")


def pce_comparison(study, store: Path, orders=(2, 3)) -> dict:
    """The PCE indices of the smooth outputs from the study's stored runs, per order."""
    from drillopt.uq.gsa import design_rows, output_values
    from drillopt.uq.montecarlo import run_montecarlo
    from drillopt.uq.pce import pce_from_design
    from drillopt.uq.sobol import sobol_design

    laws = study.laws()
    design = sobol_design(laws, study.samples, study.seed)
    mc = study.montecarlo_study(design=design_rows(study, design.points, list(laws)))
    res = run_montecarlo(mc, store, resume=True, executor="serial")  # all stored: a read
    vals = output_values(study, res)
    out = {}
    for order in orders:
        smooth = {k: vals[k] for k in SMOOTH if k in vals}
        # the uniform germ (U_j = F_j(X_j), shifted Legendre): chaospy's Beta of the hook
        # load's law (alpha = 1939, beta = 340 at the seed point) gives NaN polynomials
        r = pce_from_design(design, smooth, order, germ="uniform")
        out[order] = {"outputs": r.outputs, "loo_error": r.loo_error, "terms": r.terms}
    return out


def pce_lines(sob: dict, pce: dict) -> list[str]:
    lines = ["PCE (order: leave-one-out error) against the sampled total indices:", ""]
    for out in SMOOTH:
        if out not in sob["outputs"]:
            continue
        orders = sorted(pce)
        head = " | ".join(f"PCE {o} total" for o in orders)
        lines += [
            f"**{out}** (LOO error: "
            + ", ".join(f"order {o}: {pce[o]['loo_error'][out]:.2e}" for o in orders)
            + ")",
            "",
            f"| input | sampled total | {head} |",
            "|---|---|" + "---|" * len(orders),
        ]
        table = sob["outputs"][out]
        for inp, v in sorted(table.items(), key=lambda kv: -kv[1]["total"])[:5]:
            cells = " | ".join(f"{pce[o]['outputs'][out][inp]['total']:.3f}" for o in orders)
            lines.append(f"| {inp} | {v['total']:.3f} +- {v['total_ci']:.3f} | {cells} |")
        lines.append("")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, help="base sample size N (default: the file's)")
    ap.add_argument("--out-dir", default="what_matters_out", help="output folder")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--resume", action="store_true", help="continue the stores in --out-dir")
    ap.add_argument("--study", default=str(HERE / "what_matters.toml"), help="study file")
    ap.add_argument(
        "--points", default="seed,robust", help="setpoints to study: seed, robust (default both)"
    )
    ap.add_argument(
        "--stresses",
        action="store_true",
        help="also the largest von Mises stress along the string (the runs keep their states: "
        "about 0.3 s more per 20 s run)",
    )
    args = ap.parse_args(argv)

    from drillopt.uq.gsa import load_sensitivity_study, run_sensitivity
    from drillopt.uq.sobolplots import plot_convergence, plot_indices

    base = load_sensitivity_study(args.study)
    if args.samples:
        base = dataclasses.replace(base, samples=args.samples)
    if args.stresses and "max_von_mises_pa" not in base.outputs:
        base = dataclasses.replace(base, outputs=(*base.outputs, "max_von_mises_pa"))
    f_c, rpm, u_in = ROBUST_OPTIMUM
    import math

    points = {
        "seed": base,
        "robust": dataclasses.replace(
            base, bit_force=f_c, rotary_speed=rpm * 2 * math.pi / 60, inlet_velocity=u_in
        ),
    }
    chosen = [p.strip() for p in args.points.split(",") if p.strip()]
    for p in chosen:
        if p not in points:
            ap.error(f"--points: got {p!r}, expected seed and/or robust")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {}
    report = [
        "# What matters most",
        "",
        f"Study file {Path(args.study).name}, N = {base.samples}, seed {base.seed}; "
        f"inputs: {', '.join(base.laws())}.",
        "",
    ]
    for name in chosen:
        study = points[name]
        t0 = time.perf_counter()
        print(f"{name}: {study.samples * (len(study.laws()) + 2)} runs...", file=sys.stderr)
        res = run_sensitivity(study, out / f"{name}.zarr", workers=args.workers, resume=args.resume)
        d = res.to_dict()
        d["wall_time_s"] = time.perf_counter() - t0
        figs = out / name
        figs.mkdir(exist_ok=True)
        if res.indices is not None:
            for o in res.indices.outputs:
                plot_indices(res.indices, o, figs / f"indices_{o}.png")
                plot_convergence(res.indices, o, figs / f"convergence_{o}.png")
        d.pop("study")
        pce = pce_comparison(study, out / f"{name}.zarr")
        d["pce"] = {str(k): v for k, v in pce.items()}
        summary[name] = d
        lines = ranking_lines(f"{name} point", d) + pce_lines(d, pce)
        report += lines
        print("\n".join(lines))
    (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=True))
    (out / "report.md").write_text("\n".join(report))
    print(f"written: {out / 'report.md'}, {out / 'summary.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
