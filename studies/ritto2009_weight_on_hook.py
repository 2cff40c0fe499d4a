"""The seed's study: the random weight-on-hook of Ritto, Soize & Sampaio (2009), sigma = 1 and 5 kN.

Run: ``python studies/ritto2009_weight_on_hook.py [--samples 1000] [--out-dir DIR] [--resume]``

For each sigma (default 1 kN and 5 kN) it runs a Monte Carlo study of the seed case (20 s, the
setpoint of the case, W_0 ~ Beta on ]408, 1078[ kN with mean w_0 = w_2 - f_c = 978 kN; docs/model.md
sections 8-9), streams it to ``DIR/sigma_<k>kN.zarr`` (``--resume`` continues an interrupted
one), writes the seed's figures to ``DIR/sigma_<k>kN/`` (95 % envelopes of ROP, bit speed,
torque-on-bit and force-on-bit, Figs. 2-4; their dispersions, Fig. 5; the convergence curve; the
sampled hook loads), and prints

1. the table of mean and maximum dispersions beside the seed's (docs/model.md section 9);
2. the Gauss-Jacobi quadrature of the Beta law against the Monte Carlo mean: for n = 1 .. n_max
   nodes, E{mean ROP} and E{stick-slip severity}, and the smallest n from which the rule stays
   within one standard error of the Monte Carlo mean.

Everything printed also goes to ``DIR/report.md`` with the JSON summaries in
``DIR/summary.json``. The text that explains where our numbers differ from the seed's is in the
module's ``DISCUSSION`` (printed with the table); it was written from these runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # worker processes re-import this file: keep its top level light
    from drillopt.uq.montecarlo import MonteCarloResult, MonteCarloStudy

#: what the seed reports for sigma = 5 kN (docs/model.md section 9): (mean, max) dispersion,
#: None when the seed does not give it
SEED_5KN = {
    "rop": (0.043, 0.16),
    "bit_speed": (None, 0.26),
    "torque_on_bit": (None, 0.12),
    "force_on_bit": (None, 0.06),
}
LABELS = {
    "rop": "rate of penetration",
    "bit_speed": "bit speed",
    "torque_on_bit": "torque-on-bit",
    "force_on_bit": "force-on-bit",
}
GAUSS_METRICS = (
    ("mean_rop_m_per_s", "mean ROP (m/h)", 3600.0),
    ("stick_slip_severity", "severity", 1.0),
)

#: windows of the dispersion diagnostics (s)
WINDOWS = ((0.0, 2.5), (0.0, 5.0), (0.0, 10.0), (0.0, 20.0), (10.0, 20.0))
#: windows around the ROP minima of the stick-slip cycles of the seed run (s)
MINIMA = ((4.0, 6.0), (8.5, 10.5), (12.5, 15.0), (17.0, 19.5))

DISCUSSION = """\
### Where ours differ from the seed, and why (measured with seed 2009, N = 1000, 20 s)

- sigma = 1 kN changes the response only a little, as the seed says: mean dispersions of 1.0 %
  (force-on-bit) to 2.2 % (bit speed) over 0-20 s.
- In the first seconds the dispersions scale with sigma (ROP, 0-2.5 s: 1.8 % at 1 kN, 8.7 % at
  5 kN). At 5 kN our mean ROP dispersion is about twice the seed's (8.2 % over 0-5 s, 10.8 % over
  0-20 s, against 4.3 %), and our maxima are larger: ROP 78 % against 16 %, bit speed 63 % against
  26 %, torque-on-bit 59 % against 12 %, force-on-bit 16.5 % against 6 %.
- The maxima come from two mechanisms we can see in the runs (the tables below):
  1. The stick-slip cycle's phase drifts with W_0. The time of each ROP minimum (the stuck phase,
     where the mean ROP falls to 2-3 m/h) depends on the hook load with a slope that grows cycle
     by cycle (about +0.003, -0.006, -0.013, -0.019 s/kN at 5, 9.4, 13.8, 18.1 s), so its spread
     grows from 0.03 s to 0.10 s at 5 kN. The ROP falls from 18 to 2 m/h within about a second;
     a timing spread of 0.1 s there gives a standard deviation of about 2 m/h on a mean of
     2.7 m/h: the 78 % at 18.06 s. The dispersion is std / |mean| and the mean is small exactly
     where the realisations are out of phase. Over 10-20 s the maxima are higher than over
     0-10 s for that reason (ROP 78 % against 36 %).
  2. The hook-load deviation is a top force applied at t = 0 to a string prestressed for the mean
     w_0 (docs/model.md sections 7-8). The step reaches the bit with the axial wave (about 0.32 s
     for 1600 m) and gives the early peaks (ROP 27 %, force-on-bit 16.5 % before 2.5 s). After
     10 s the force-on-bit maximum is 8.5 %.
- We did not tune anything. Readings of the seed that would lower our numbers and that we cannot
  check from its text: a shorter run (our 0-5 s maxima are 27 % (ROP) and 30 % (bit speed)), an
  initial state in the static equilibrium of each W_0 (no step), or a less severe stick-slip
  (our deterministic run has severity 0.94, the stuck phases are where the dispersion peaks).
- Gauss-Jacobi quadrature: E{mean ROP} is nearly linear in W_0 (R^2 = 0.998 at 5 kN), so one
  node (the mean) is within one Monte Carlo standard error. The Monte Carlo mean is itself off by
  about -0.9 standard errors at both sigmas because the 1000 sampled hook loads have a sample mean
  0.027 sigma below w_0 (the same seed); corrected by the control variate W_0, the Monte Carlo
  mean agrees with the 8-node rule to 3e-6 (1 kN) and 7e-5 (5 kN) relative. The severity
  (a maximum minus a minimum over the run) is not smooth in W_0 and the rule converges slowly:
  within one standard error from 4 nodes on at 1 kN, only at even node counts up to 8 at 5 kN.
"""


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def dispersion_table(summaries: dict[float, dict]) -> str:
    sig = sorted(summaries)
    head = "| quantity | seed, 5 kN: mean | seed, 5 kN: max |"
    sep = "|---|---|---|"
    for s in sig:
        head += f" ours, {s / 1e3:g} kN: mean | ours, {s / 1e3:g} kN: max |"
        sep += "---|---|"
    lines = [head, sep]
    for name, label in LABELS.items():
        m, x = SEED_5KN[name]
        row = f"| {label} | {_pct(m)} | {_pct(x)} |"
        for s in sig:
            d = summaries[s][name]
            row += f" {_pct(d['mean_dispersion'])} | {_pct(d['max_dispersion'])} |"
        lines.append(row)
    return "\n".join(lines)


def gauss_table(study: MonteCarloStudy, mc: MonteCarloResult, n_max: int) -> tuple[str, dict]:
    from drillopt.uq.quadrature import gauss_expectation

    met = mc.metrics()
    ok = mc.ok
    found: dict[str, int | None] = {}
    values: dict[str, list] = {k: [] for k, _, _ in GAUSS_METRICS}
    for n in range(1, n_max + 1):
        g = gauss_expectation(study, n)
        for key, _, _ in GAUSS_METRICS:
            values[key].append(g.expectation[key])
    lines = [
        "| nodes | " + " | ".join(f"E[{lab}] | diff / SE" for _, lab, _ in GAUSS_METRICS) + " |",
        "|---|" + "---|---|" * len(GAUSS_METRICS),
    ]
    ref = {}
    for key, _, _ in GAUSS_METRICS:
        v = met[key][ok]
        ref[key] = (v.mean(), v.std(ddof=1) / np.sqrt(v.size))
    for i in range(n_max):
        row = f"| {i + 1} |"
        for key, _, scale in GAUSS_METRICS:
            mean, se = ref[key]
            e = values[key][i]
            row += f" {e * scale:.5f} | {(e - mean) / se:+.2f} |"
        lines.append(row)
    row = f"| MC, {int(ok.sum())} samples |"
    for key, _, scale in GAUSS_METRICS:
        mean, se = ref[key]
        row += f" {mean * scale:.5f} +- {se * scale:.5f} | |"
    lines.append(row)
    for key, _, _ in GAUSS_METRICS:
        mean, se = ref[key]
        within = [abs(values[key][i] - mean) <= se for i in range(n_max)]
        # the smallest n from which every larger n (up to n_max) stays within one SE
        first = None
        for i in range(n_max - 1, -1, -1):
            if within[i]:
                first = i + 1
            else:
                break
        found[key] = first
    return "\n".join(lines), {
        "nodes_within_se": found,
        "gauss": {k: v for k, v in values.items()},
        "monte_carlo": {k: {"mean": ref[k][0], "standard_error": ref[k][1]} for k in ref},
    }


def diagnostics(mc: MonteCarloResult) -> tuple[str, dict]:
    """Windowed dispersions, the timing of the ROP minima against W_0, and the control-variate
    estimate of the mean ROP (the numbers behind DISCUSSION)."""
    t = mc.time
    ok = mc.ok
    lines = ["| window (s) | " + " | ".join(f"{LABELS[q]}: mean / max" for q in LABELS) + " |"]
    lines.append("|---|" + "---|" * len(LABELS))
    out: dict = {"windows": {}, "minima": [], "control_variate": {}}
    for win in WINDOWS:
        if win[1] > t[-1] + 1e-9:
            continue
        row = f"| {win[0]:g}-{win[1]:g} |"
        out["windows"][f"{win[0]:g}-{win[1]:g}"] = {}
        for q in LABELS:
            st = mc.statistics(q, window=win)
            row += f" {_pct(st.mean_dispersion)} / {_pct(st.max_dispersion)} |"
            out["windows"][f"{win[0]:g}-{win[1]:g}"][q] = [st.mean_dispersion, st.max_dispersion]
        lines.append(row)
    w = mc.hook_load[ok]
    w0 = mc.study.hook_load_model().w0
    rop = np.asarray(mc.series("rop")[np.flatnonzero(ok), :])
    lines += ["", "| ROP minimum in (s) | mean time (s) | std (s) | d t / d W_0 (s/kN) |"]
    lines.append("|---|---|---|---|")
    for a, b in MINIMA:
        if b > t[-1] + 1e-9:
            continue
        sel = (t >= a) & (t <= b)
        tmin = t[sel][np.argmin(rop[:, sel], axis=1)]
        slope = float(np.polyfit(w - w0, tmin, 1)[0])
        lines.append(
            f"| {a:g}-{b:g} | {tmin.mean():.3f} | {tmin.std(ddof=1):.4f} | {slope * 1e3:+.4f} |"
        )
        out["minima"].append([a, b, float(tmin.mean()), float(tmin.std(ddof=1)), slope])
    met = mc.metrics()
    lines += ["", "| metric | MC mean | MC SE | control variate W_0 | its SE | R^2 |"]
    lines.append("|---|---|---|---|---|---|")
    for key, lab, scale in GAUSS_METRICS:
        y = met[key][ok]
        slope = np.polyfit(w - w0, y, 1)[0]
        res = y - slope * (w - w0)
        cv = float(y.mean() - slope * (w.mean() - w0))
        se_cv = float(res.std(ddof=2) / np.sqrt(y.size))
        se = float(y.std(ddof=1) / np.sqrt(y.size))
        r2 = float(1 - res.var() / y.var())
        lines.append(
            f"| {lab} | {y.mean() * scale:.6f} | {se * scale:.2g} | {cv * scale:.6f} | "
            f"{se_cv * scale:.2g} | {r2:.4f} |"
        )
        out["control_variate"][key] = {"mean": cv, "standard_error": se_cv, "r2": r2}
    out["hook_load_sample_mean_offset_sigma"] = float((w.mean() - w0) / mc.spec["sigma_n"])
    lines.append("")
    lines.append(
        f"sample mean of the hook loads: w_0 {out['hook_load_sample_mean_offset_sigma']:+.4f} sigma"
    )
    return "\n".join(lines), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--sigmas", nargs="+", type=float, default=[1e3, 5e3], help="N")
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=2009)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--gauss-max", type=int, default=8)
    ap.add_argument("--out-dir", default="ritto2009_weight_on_hook")
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args(argv)

    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case
    from drillopt.uq.montecarlo import MonteCarloStudy, run_montecarlo

    case = load_case("ritto2009")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    opts = DynamicsOptions(t_end=args.t_end)
    summaries: dict[float, dict] = {}
    report = [
        f"# ritto2009: random weight-on-hook, {args.samples} realisations of {args.t_end:g} s, "
        f"seed {args.seed}",
        "",
    ]
    gauss_parts = []
    diag_parts = []
    for sigma in args.sigmas:
        tag = f"sigma_{sigma / 1e3:g}kN"
        study = MonteCarloStudy(
            case,
            sigma=sigma,
            samples=args.samples,
            seed=args.seed,
            options=opts,
            batch=args.batch,
        )
        store = out / f"{tag}.zarr"
        t0 = time.perf_counter()

        def progress(done, total, elapsed, tag=tag):
            print(f"\r{tag}: {done}/{total} realisations, {elapsed:.0f} s", end="", file=sys.stderr)

        resume = args.resume and (store / "zarr.json").exists()
        mc = run_montecarlo(study, store, workers=args.workers, resume=resume, progress=progress)
        print(file=sys.stderr)
        wall = time.perf_counter() - t0
        s = mc.summary()
        s["wall_time_s"] = wall
        summaries[sigma] = s
        mc.plot(out / tag)
        law = study.hook_load_model()
        report.append(
            f"- sigma = {sigma / 1e3:g} kN: Beta(alpha = {law.alpha:.5g}, beta = {law.beta:.5g}), "
            f"{s['completed']} realisations completed, {s['failed']} failed; {wall:.0f} s wall "
            f"in this call, {s['compute_time_s']:.0f} s of batch compute in all; "
            f"store {store}; figures in {out / tag}"
        )
        text, diag = diagnostics(mc)
        s["diagnostics"] = diag
        diag_parts.append(f"### sigma = {sigma / 1e3:g} kN\n\n{text}")
        if args.gauss_max > 0:
            text, g = gauss_table(study, mc, args.gauss_max)
            s["gauss"] = g
            gauss_parts.append(
                f"### sigma = {sigma / 1e3:g} kN\n\n{text}\n\nnodes within one standard error "
                f"(from then on, up to {args.gauss_max}): "
                + ", ".join(f"{k}: {v}" for k, v in g["nodes_within_se"].items())
            )
    report += ["", "## Dispersions std / |mean| over 0-20 s (docs/model.md section 9)", ""]
    report.append(dispersion_table(summaries))
    report += ["", DISCUSSION, "## Diagnostics", "", *diag_parts, ""]
    if gauss_parts:
        report += ["## Gauss-Jacobi quadrature against Monte Carlo", "", *gauss_parts, ""]
    text = "\n".join(report)
    print(text)
    (out / "report.md").write_text(text + "\n")
    (out / "summary.json").write_text(
        json.dumps({f"{k:g}": v for k, v in summaries.items()}, indent=2, default=float)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
