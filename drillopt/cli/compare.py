"""``drillopt compare``: nominal against robust setpoints, out of sample and on a grid."""

from __future__ import annotations

import argparse

from drillopt.cli.common import emit, json_clean, load_study_arg, say_to_stderr


def cmd_compare(args: argparse.Namespace) -> int:
    from drillopt.optim.run import compare

    study = load_study_arg(args.study)
    say = say_to_stderr(args.quiet)
    cmp = compare(
        study,
        solver=args.solver,
        workers=args.workers,
        verify=not args.no_grid,
        log=say,
        compiler=None if args.no_compile else "auto",
    )
    if args.plot_dir:
        from drillopt.optim.plots import write_figures

        cmp["plots"] = [str(p) for p in write_figures(cmp, args.plot_dir, study)]
    emit(json_clean(cmp), args, lambda: compare_table(cmp))
    ok = cmp["nominal"]["solver_success"] and cmp["robust"]["solver_success"]
    return 0 if ok else 1


def compare_table(cmp: dict) -> str:
    rows = [
        ("bit force (kN)", "wob_kn", "{:.2f}"),
        ("top drive (rpm)", "rpm", "{:.1f}"),
        ("flow (L/min)", "flow_l_per_min", "{:.0f}"),
        ("E[ROP] out of sample (m/h)", "expected_rop_m_per_h", "{:.3f}"),
        ("P(severity > limit)", "p_stick_slip", "{:.3f}"),
        ("P(WOBmax > f_c,cr)", "p_buckling", "{:.3f}"),
        ("hole-cleaning margin", "hole_cleaning_margin", "{:.4f}"),
        ("pump margin (MPa)", "pump_margin_pa", "{:.3f}"),
        ("solver status", "solver_status", "{}"),
    ]
    oos = cmp["robust"]["out_of_sample"]
    lines = [
        f"{cmp['study']}: nominal vs robust ({cmp['solver']}), out of sample on "
        f"{oos['samples']} draws, seed {oos['seed']}",
        "| quantity | nominal | robust |",
        "|---|---|---|",
    ]
    for label, key, fmt in rows:
        a, b = cmp["nominal"][key], cmp["robust"][key]
        if key == "pump_margin_pa":
            a, b = a / 1e6, b / 1e6
        lines.append(f"| {label} | {fmt.format(a)} | {fmt.format(b)} |")
    if "verification" in cmp:
        v = cmp["verification"]
        lines.append("")
        lines.append(
            f"verification: {v['grid_shape']} grid + {v['slice_shape']} slice, "
            f"{v['simulations']} simulations: "
            + (
                "a grid point beats the optimum"
                if v["any_grid_point_beats_optimum"]
                else "no grid point beats the robust optimum"
            )
        )
    return "\n".join(lines)


def add_parser(sub) -> None:
    """Register ``compare`` on the ``drillopt`` sub-parsers."""
    c = sub.add_parser(
        "compare",
        help="nominal vs robust setpoints: out-of-sample Monte Carlo and a verification grid",
        description="Solve both problems, evaluate both setpoints on a fresh Monte Carlo set and "
        "on the verification grid (docs/optimization.md 'Verification of an optimum').",
    )
    c.add_argument("study", help="study TOML file")
    c.add_argument("--solver", choices=("ipopt", "scp"), default="ipopt")
    c.add_argument("--workers", type=int, help="worker processes of the Monte Carlo sets")
    c.add_argument("--no-grid", action="store_true", help="skip the verification grid")
    c.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    c.add_argument("--plot-dir", metavar="DIR", help="histograms, map, solver convergence")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--out", metavar="FILE", help="write the comparison as JSON")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    c.set_defaults(func=cmd_compare)
