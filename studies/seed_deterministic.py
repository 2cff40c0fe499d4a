"""The seed case's deterministic run: 20 s at 100 kN, 100 rpm, 1.5 m/s; stick-slip metrics.

Run: ``python studies/seed_deterministic.py [--plot-dir DIR] [--out FILE.nc] [--dt-study]``

Simulates the built-in case ``ritto2009`` from the seed's initial state (docs/model.md section 6)
over ``--t-end`` (20 s), writes the four panels (ROP, bit speed, torque-on-bit, force-on-bit against
time) as a PNG into ``--plot-dir`` (default ``./out``), saves the Result as NetCDF, and prints the
stick-slip and drilling metrics over the whole run and over its last 10 s (the part after the
start transient) as a table. With ``--dt-study`` it also runs dt, dt/2 and dt/4 (dt default from
:class:`~drillopt.dynamics.system.DynamicsOptions`) and prints the mean ROP and the stick-slip
severity of each, their relative change from the previous step size and from the finest, and the
observed order of convergence log2(|X(dt) - X(dt/2)| / |X(dt/2) - X(dt/4)|). Beside the metrics'
mean ROP (the mean of the samples, both ends included) it reports the trapezoidal time average,
which does not carry the O(dt) weight of the end samples.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import time

import numpy as np

from drillopt.dynamics.results import Result
from drillopt.dynamics.simulation import simulate
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model

RPM = 60 / (2 * math.pi)

#: (metric key, label, scale to the printed unit, format)
ROWS = (
    ("mean_rop_m_per_s", "mean ROP (m/h)", 3600.0, "{:.3f}"),
    ("stick_slip_severity", "stick-slip severity (max-min)/(2 Omega)", 1.0, "{:.4f}"),
    ("stick_time_fraction", "stick time fraction (w_bit < 0.1 Omega)", 1.0, "{:.4f}"),
    ("min_bit_speed_rad_per_s", "min bit speed (rpm)", RPM, "{:.2f}"),
    ("max_bit_speed_rad_per_s", "max bit speed (rpm)", RPM, "{:.2f}"),
    ("mean_wob_n", "mean WOB (kN)", 1e-3, "{:.3f}"),
    ("max_wob_n", "max WOB (kN)", 1e-3, "{:.3f}"),
    ("max_top_drive_torque_n_m", "max top-drive torque (kN m)", 1e-3, "{:.3f}"),
    ("negative_rop_fraction", "share of time with ROP < 0", 1.0, "{:.4f}"),
    ("max_lateral_displacement_m", "max lateral displacement (mm)", 1e3, "{:.3f}"),
    ("mean_iterations", "mean iterations per step", 1.0, "{:.2f}"),
    ("max_iterations", "max iterations per step", 1.0, "{:.0f}"),
)


def metrics_table(result: Result, last: float = 10.0) -> str:
    """Markdown table of the metrics over the whole run and over its last ``last`` seconds."""
    t_end = result.t_end
    windows = [(0.0, t_end)]
    if t_end > last:
        windows.append((t_end - last, t_end))
    cols = [result.metrics(window=w) for w in windows]
    head = "| metric | " + " | ".join(f"{a:g}-{b:g} s" for a, b in windows) + " |"
    lines = [head, "|---|" + "---|" * len(cols)]
    for key, label, scale, fmt in ROWS:
        lines.append(f"| {label} | " + " | ".join(fmt.format(c[key] * scale) for c in cols) + " |")
    neg = [c["first_negative_rop_s"] for c in cols]
    cells = " | ".join("never" if math.isnan(v) else f"{v:.3f}" for v in neg)
    lines.append(f"| first time with ROP < 0 (s) | {cells} |")
    return "\n".join(lines)


def dt_study(case, model, dt: float, t_end: float, compiler) -> list[dict]:
    """Mean ROP and stick-slip severity (whole run) at dt, dt/2, dt/4."""
    rows = []
    for k in (1, 2, 4):
        opts = DynamicsOptions(dt=dt / k, t_end=t_end)
        res = simulate(case, opts, model=model, compiler=compiler)
        m = res.metrics()
        rows.append(
            {
                "dt_s": dt / k,
                "steps": res.steps,
                "mean_rop_m_per_s": m["mean_rop_m_per_s"],
                "stick_slip_severity": m["stick_slip_severity"],
                # the time average by the trapezoidal rule, beside the metrics' sample mean
                "time_average_rop_m_per_s": float(
                    np.trapezoid(res["rop"], res.time) / (res.time[-1] - res.time[0])
                ),
                "max_iterations": m["max_iterations"],
                "wall_time_s": res.attrs["wall_time_s"],
                "compile_time_s": res.attrs["compile_time_s"],
            }
        )
    return rows


def format_dt_study(rows: list[dict]) -> str:
    """Markdown table of :func:`dt_study` with relative changes and the observed order."""

    def rel(a: float, b: float) -> str:
        return f"{(a - b) / abs(b):+.3e}" if b else "n/a"

    lines = [
        "| dt (s) | steps | mean ROP (m/h) | change from previous | change from finest "
        "| severity | change from previous | change from finest "
        "| time-average ROP, trapezoid (m/h) | change from finest | max iter. | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    fine = rows[-1]
    for i, r in enumerate(rows):
        prev = rows[i - 1] if i else None
        rop, sev = r["mean_rop_m_per_s"], r["stick_slip_severity"]
        lines.append(
            f"| {r['dt_s']:g} | {r['steps']} | {rop * 3600:.5f} | "
            f"{rel(rop, prev['mean_rop_m_per_s']) if prev else '-'} | "
            f"{rel(rop, fine['mean_rop_m_per_s'])} | {sev:.5f} | "
            f"{rel(sev, prev['stick_slip_severity']) if prev else '-'} | "
            f"{rel(sev, fine['stick_slip_severity'])} | "
            f"{r['time_average_rop_m_per_s'] * 3600:.6f} | "
            f"{rel(r['time_average_rop_m_per_s'], fine['time_average_rop_m_per_s'])} | "
            f"{r['max_iterations']} | "
            f"{r['wall_time_s']:.3f} |"
        )
    for key, label in (
        ("mean_rop_m_per_s", "mean ROP (sample mean, Result.metrics)"),
        ("stick_slip_severity", "severity"),
        ("time_average_rop_m_per_s", "time-average ROP (trapezoid)"),
    ):
        d1 = abs(rows[0][key] - rows[1][key])
        d2 = abs(rows[1][key] - rows[2][key])
        order = math.log2(d1 / d2) if d1 > 0 and d2 > 0 else float("nan")
        lines.append(f"observed order of convergence of the {label}: {order:.2f}")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--plot-dir",
        type=pathlib.Path,
        default=pathlib.Path("out"),
        help="where the PNG goes (default ./out)",
    )
    p.add_argument(
        "--out",
        type=pathlib.Path,
        help="NetCDF file of the result (default PLOT_DIR/seed_deterministic.nc)",
    )
    p.add_argument("--t-end", type=float, default=20.0, help="simulated time, s (default 20)")
    p.add_argument(
        "--dt",
        type=float,
        default=DynamicsOptions().dt,
        help=f"time step, s (default DynamicsOptions().dt = {DynamicsOptions().dt:g})",
    )
    p.add_argument("--dt-study", action="store_true", help="also run dt, dt/2 and dt/4")
    p.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    args = p.parse_args()
    compiler = None if args.no_compile else "auto"

    case = load_case("ritto2009")
    t0 = time.perf_counter()
    model = build_model(case)
    opts = DynamicsOptions(dt=args.dt, t_end=args.t_end)
    res = simulate(case, opts, model=model, compiler=compiler)
    a = res.attrs
    op = case.operating_point
    print(
        f"# {case.name}: f_c = {op.bit_force / 1e3:g} kN, {op.rotary_speed * RPM:g} rpm, "
        f"U_i = {case.fluid.inlet_velocity:g} m/s; {res.t_end:g} s, dt = {opts.dt:g} s, "
        f"{res.steps} steps, method {opts.method}, start {opts.start}"
    )
    print(
        f"# backend {a['backend']}: build {a['build_time_s']:.2f} s, compile "
        f"{a['compile_time_s']:.2f} s, run {a['wall_time_s']:.3f} s wall "
        f"(total {time.perf_counter() - t0:.1f} s with the model)"
    )
    print()
    print(metrics_table(res))

    args.plot_dir.mkdir(parents=True, exist_ok=True)
    png = args.plot_dir / "seed_deterministic.png"
    res.plot(
        png,
        title=f"{case.name}: f_c = {op.bit_force / 1e3:g} kN, "
        f"{op.rotary_speed * RPM:g} rpm, dt = {opts.dt:g} s",
    )
    nc = args.out or args.plot_dir / "seed_deterministic.nc"
    nc.parent.mkdir(parents=True, exist_ok=True)
    res.save(nc)
    print()
    print(f"wrote {png}")
    print(f"wrote {nc}")

    if args.dt_study:
        print()
        print(f"# time-step study, {args.t_end:g} s (metrics over the whole run)")
        print(format_dt_study(dt_study(case, model, args.dt, args.t_end, compiler)))


if __name__ == "__main__":
    main()
