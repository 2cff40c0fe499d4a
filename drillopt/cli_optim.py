"""``drillopt optimize`` and ``drillopt compare``: robust setpoints from the shell."""

from __future__ import annotations

import argparse
import json
import math
import sys


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


def _load(path: str):
    from drillopt.model import build_model
    from drillopt.optstudy import load_study

    study = load_study(path)
    # the dynamics refuse buckled setpoints: check the bit-force bound against the model's
    from drillopt.optim.problem import CriticalBitForce

    crit = CriticalBitForce(build_model(study.case), study.inlet_velocity.upper * 1.05)
    return load_study(path, critical_bit_force=crit)


def _say(quiet: bool):
    def say(msg: str) -> None:
        if not quiet:
            print(f"drillopt: {msg}", file=sys.stderr, flush=True)

    return say


def _solve_text(res) -> str:
    sp = res.report["setpoint"]
    lines = [
        f"{res.report['problem']} problem, {res.solver}: {res.status} "
        f"({'success' if res.success else 'FAILED'}), {res.iterations} iterations, "
        f"{res.wall_time_s:.1f} s, {res.simulations} simulations + "
        f"{res.gradient_simulations} with gradients",
        f"  bit force   {sp['wob_kn']:8.2f} kN ({sp['wob_klbf']:.2f} klbf), hook load "
        f"{sp['hook_load_n'] / 1e3:.1f} kN",
        f"  top drive   {sp['rpm']:8.1f} rpm",
        f"  flow        {sp['flow_l_per_min']:8.0f} L/min ({sp['flow_gpm']:.0f} gpm, "
        f"U_i = {sp['inlet_velocity_m_per_s']:.3f} m/s)",
        f"  E[ROP]      {res.report['expected_rop_m_per_h']:8.3f} m/h (in sample)",
    ]
    for name, v in res.report["limits"].items():
        lines.append(
            f"  {name:12s} {v['form']:11s} {v['measure']:.4g} <= {v['bound']:.4g}: "
            f"{'ok' if v['satisfied'] else 'VIOLATED'}"
        )
    if not res.success and res.best_feasible_z is not None:
        lines.append(f"  best feasible point seen: {res.best_feasible_z.tolist()}")
    return "\n".join(lines)


def cmd_optimize(args: argparse.Namespace) -> int:
    from drillopt.optim.run import optimize

    study = _load(args.study)
    say = _say(args.quiet)
    nominal = bool(args.nominal)
    say(f"building and compiling the {'nominal' if nominal else 'robust'} problem of {study.name}")
    res, _ = optimize(
        study,
        nominal=nominal,
        solver=args.solver,
        verbose=args.verbose,
        compiler=None if args.no_compile else "auto",
    )
    _emit(_clean(res.to_dict()), args, lambda: _solve_text(res))
    return 0 if res.success else 1


def _emit(data: dict, args: argparse.Namespace, text) -> None:
    """Write ``data`` to --out, print it with --json, else print ``text()``."""
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(data, fh, indent=2)
    print(json.dumps(data, indent=2) if args.json else text())


def cmd_compare(args: argparse.Namespace) -> int:
    from drillopt.optim.run import compare

    study = _load(args.study)
    say = _say(args.quiet)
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
    _emit(_clean(cmp), args, lambda: compare_table(cmp))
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


def add_parsers(sub) -> None:
    o = sub.add_parser(
        "optimize",
        help="robust (or nominal) setpoint of a study file: max E[ROP] under limits",
        description="Solve a study's robust or nominal problem (OPTIMIZATION.md).",
    )
    o.add_argument("study", help="study TOML file (e.g. studies/robust_vs_nominal.toml)")
    g = o.add_mutually_exclusive_group()
    g.add_argument("--nominal", action="store_true", help="W_0 = w_0 exactly (one scenario)")
    g.add_argument("--robust", action="store_true", help="the Beta hook load (default)")
    o.add_argument("--solver", choices=("ipopt", "scp"), default="ipopt")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--out", metavar="FILE", help="write the result as JSON")
    o.add_argument("--verbose", action="store_true", help="solver output")
    o.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    o.add_argument("--quiet", action="store_true", help="no progress on stderr")
    o.set_defaults(func=cmd_optimize)

    c = sub.add_parser(
        "compare",
        help="nominal vs robust setpoints: out-of-sample Monte Carlo and a verification grid",
        description="Solve both problems, evaluate both setpoints on a fresh Monte Carlo set and "
        "on the verification grid (OPTIMIZATION.md 'Verification of an optimum').",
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
