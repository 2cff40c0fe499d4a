"""Robust setpoints under the uncertainties that matter most, against the hook-load-only ones.

Run: ``python studies/robust_uncertain.py [--study studies/robust_uncertain.toml] [--out-dir DIR]
[--workers 2] [--samples 200]``

``studies/what_matters.py`` ranks the bit-rock constants a2 and a1 (+-10 %) first and third,
with the hook load (sigma 5 kN) second, for the mean ROP, the stick-slip severity and the
top-drive torque at the seed point. This study solves the robust problem of
``studies/robust_uncertain.toml`` (the shipped robust study with a2 and a1 as scenario variables:
the Gauss tensor rule of 3 nodes per input, 27 scenarios; docs/uncertainty.md "The optimiser over
the inputs") and the same problem with the hook load alone (the same 3 Gauss nodes), with Ipopt
and exact gradients through the scenarios, and evaluates both optima on one fresh Monte Carlo set
of all three inputs (``--samples`` draws, the study's verification seed). It prints and writes
(``DIR/report.md``, ``DIR/summary.json``) the setpoints, E[ROP] in and out of sample, the
probabilities of stick-slip and buckling out of sample, the active limits and the wall times.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(HERE / "robust_uncertain.toml"))
    ap.add_argument("--out-dir", default="robust_uncertain_out")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--samples", type=int, default=200, help="out-of-sample draws")
    args = ap.parse_args(argv)

    from drillopt.optim.run import optimize, out_of_sample
    from drillopt.optim.studyfile import load_study

    ranked = load_study(args.study)
    hook_only = dataclasses.replace(ranked, inputs=(), name=f"{ranked.name}_hook_load_only")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = {}
    for label, study in (("hook load only", hook_only), ("hook load, a2, a1", ranked)):
        t0 = time.perf_counter()
        res, _ = optimize(study, solver="ipopt", workers=args.workers)
        t_solve = time.perf_counter() - t0
        z = res.z
        # both optima on the same fresh set of all three inputs
        oos = out_of_sample(ranked, z, samples=args.samples, workers=args.workers)
        rows[label] = {
            "setpoint": res.report["setpoint"],
            "in_sample_expected_rop_m_per_h": res.report["expected_rop_m_per_h"],
            "iterations": res.iterations,
            "out_of_sample": oos,
            "active_limits": list(res.report["active_limits"]),
            "solver_status": res.status,
            "solve_wall_time_s": t_solve,
        }
        print(f"{label}: {res.status}, z = {z}, {t_solve:.1f} s", file=sys.stderr)
    lines = [
        "# Robust setpoints under the ranked uncertainties",
        "",
        f"Study {Path(args.study).name}; out of sample: {args.samples} draws of the hook load, "
        "a2 and a1 (seed of the study's verification).",
        "",
        "| problem | bit force (kN) | rpm | U_i (m/s) | E[ROP] in sample (m/h) | "
        "E[ROP] out of sample (m/h) | P(stick-slip) | P(buckling) | active limits | solve (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in rows.items():
        sp, o = r["setpoint"], r["out_of_sample"]
        lines.append(
            f"| {label} | {sp['wob_kn']:.2f} | {sp['rpm']:.1f} | "
            f"{sp['inlet_velocity_m_per_s']:.3f} | {r['in_sample_expected_rop_m_per_h']:.3f} | "
            f"{o['expected_rop_m_per_h']:.3f} +- "
            f"{o['rop_standard_error_m_per_s'] * 3600:.3f} | {o['p_stick_slip']:.3f} | "
            f"{o['p_buckling']:.3f} | {', '.join(r['active_limits']) or '-'} | "
            f"{r['solve_wall_time_s']:.0f} |"
        )
    text = "\n".join(lines)
    print(text)
    (out / "report.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
