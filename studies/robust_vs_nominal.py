"""Robust versus nominal setpoints on the seed case (docs/optimization.md): the table and the
figures.

Run: ``python studies/robust_vs_nominal.py [--study studies/robust_vs_nominal.toml]
[--out-dir DIR] [--no-grid] [--no-scp]``

1. Solves the nominal (W_0 = w_0) and the robust (Beta hook load, the study's scenario rule)
   problems with Ipopt, evaluates both setpoints out of sample on a fresh Monte Carlo set (the
   study's ``verification.out_of_sample`` draws and seed) and on the verification grid
   (:func:`drillopt.optim.run.compare`);
2. solves the robust problem again with SCP and reports how far the two solvers are apart;
3. checks the window: the robust optimum evaluated with the window doubled (t_end + length,
   same start of the window) and how much E[ROP] and the limit measures move;
4. prints the comparison table (with the seed of each Monte Carlo set) and writes
   ``DIR/compare.json``, ``DIR/report.md`` and the figures: ROP and severity histograms of both
   setpoints, the stick-slip / buckling map with both points, the solver convergence.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(Path(__file__).with_suffix(".toml")))
    ap.add_argument("--out-dir", default="robust_vs_nominal")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-grid", action="store_true")
    ap.add_argument("--no-scp", action="store_true")
    args = ap.parse_args(argv)

    import dataclasses

    from drillopt.io.jsondata import json_clean
    from drillopt.optim.formulation import Formulation
    from drillopt.optim.plots import write_figures
    from drillopt.optim.problem import ScenarioEvaluator
    from drillopt.optim.report import compare_table
    from drillopt.optim.run import compare, optimize
    from drillopt.optim.studyfile import load_study

    def log(msg):
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    study = load_study(args.study)
    cmp = compare(study, workers=args.workers, verify=not args.no_grid, log=log)
    report = [compare_table(cmp), ""]
    sc = study.scenarios
    report.append(
        f"in-sample scenarios: rule {sc.rule}, n = {sc.n}"
        + (f", seed {sc.seed}" if sc.rule == "sample" else " (deterministic nodes)")
        + f"; out-of-sample Monte Carlo: {study.verification.out_of_sample} draws, seed "
        f"{study.verification.out_of_sample_seed}"
    )
    if not args.no_scp:
        log("robust problem with SCP...")
        scp, _ = optimize(study, nominal=False, solver="scp")
        ip = cmp["robust"]["in_sample"]["expected_rop_m_per_s"]
        sp = scp.report["expected_rop_m_per_s"]
        cmp["scp_robust"] = json_clean(scp.to_dict())
        report.append(
            f"SCP on the robust problem: {scp.status} after {scp.iterations} iterations, "
            f"{scp.wall_time_s:.0f} s; E[ROP] {sp * 3600:.4f} m/h against Ipopt's "
            f"{ip * 3600:.4f} m/h ({100 * (sp - ip) / ip:+.3f} %); setpoint "
            f"{scp.z[0] / 1e3:.2f} kN, {scp.z[2] * 30 / 3.141592653589793:.1f} rpm, "
            f"U_i {scp.z[1]:.3f} m/s"
        )
    # the window: doubled length, same start
    t_a, t_b = study.window
    longer = dataclasses.replace(
        study, simulation=dataclasses.replace(study.simulation, t_end=t_b + (t_b - t_a))
    )
    log("robust optimum with the window doubled...")
    ev2 = ScenarioEvaluator.from_study(longer, nominal=False)
    z = cmp["robust"]["solve"]["z"]
    form2 = Formulation.from_study(longer, ev2.rule(float(z[0])).weights.size)
    r2 = form2.report(ev2.evaluate(z, derivatives=False))
    r1 = cmp["robust"]["in_sample"]
    cmp["window_check"] = {
        "window": [t_a, t_b],
        "doubled": [t_a, longer.simulation.t_end],
        "report": r2,
    }
    report.append(
        f"window [{t_a:g}, {t_b:g}] s -> [{t_a:g}, {longer.simulation.t_end:g}] s at the robust "
        f"optimum: E[ROP] {r1['expected_rop_m_per_h']:.4f} -> {r2['expected_rop_m_per_h']:.4f} "
        f"m/h ({100 * (r2['expected_rop_m_per_s'] / r1['expected_rop_m_per_s'] - 1):+.3f} %)"
        + "".join(
            f"; {k} {r1['limits'][k]['measure']:.4g} -> {r2['limits'][k]['measure']:.4g}"
            for k in r1["limits"]
        )
    )
    cmp["plots"] = [str(p) for p in write_figures(cmp, out, study)]
    text = "\n".join(report)
    print(text)
    (out / "report.md").write_text(text + "\n")
    (out / "compare.json").write_text(json.dumps(json_clean(cmp), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
