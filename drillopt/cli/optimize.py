"""``drillopt optimize``: the robust (or nominal) setpoint of a study file."""

from __future__ import annotations

import argparse

from drillopt.cli.common import add_units_argument, emit, say_to_stderr
from drillopt.io.jsondata import json_clean
from drillopt.io.reportunits import one_key_per_quantity, report_in_units, report_unit
from drillopt.optim.studyfile import load_study


def solve_text(r: dict, units: str = "si") -> str:
    """A solve's report (:meth:`drillopt.optim.ipopt.SolveResult.to_dict`, SI, one key per
    quantity) as text in ``units`` ("si" or "field": :class:`drillopt.io.reportunits.TextUnits`)."""
    from drillopt.io.reportunits import TextUnits

    u = TextUnits(units)
    rep = r["report"]
    sp = rep["setpoint"]
    kn = u.unit("force")
    lines = [
        f"{rep['problem']} problem, {r['solver']}: {r['status']} "
        f"({'success' if r['success'] else 'FAILED'}), {r['iterations']} iterations, "
        f"{r['wall_time_s']:.1f} s, {r['simulations']} simulations + "
        f"{r['gradient_simulations']} with gradients",
        f"  bit force   {u(sp['bit_force_n'], 'force'):8.2f} {kn}, the model's hook load "
        f"{u(sp['hook_load_n'], 'force'):.1f} {kn} (hook-load law's mean w_0 = w_2 - f_c "
        f"{u(sp['hook_load_law']['w0_n'], 'force'):.1f} {kn})",
        f"  top drive   {u(sp['rotary_speed_rad_per_s'], 'angular speed'):8.1f} "
        f"{u.unit('angular speed')}",
        f"  flow        {u(sp['flow_rate_m3_per_s'], 'flow rate'):8.0f} {u.unit('flow rate')} "
        f"(U_i = {u(sp['inlet_velocity_m_per_s'], 'velocity'):.3f} {u.unit('velocity')})",
        f"  E[ROP]      {u(rep['expected_rop_m_per_s'], 'rate of penetration'):8.3f} "
        f"{u.unit('rate of penetration')} (in sample)",
    ]
    # the top drive's gains, when they are decisions
    for key, label in (("top_drive_kp_n_m_s_per_rad", "k_p"), ("top_drive_ki_n_m_per_rad", "k_i")):
        if key in sp:
            quantity = report_unit(key).quantity
            lines.insert(-1, f"  top drive {label} {u(sp[key], quantity):8.4g} {u.unit(quantity)}")
    for name, v in rep["limits"].items():
        # active: at its bound within 1e-3 (docs/optimization.md "Active limits")
        lines.append(
            f"  {name:12s} {v['form']:11s} {v['measure']:.4g} <= {v['bound']:.4g}: "
            f"{'ok' if v['satisfied'] else 'VIOLATED'}{', active' if v.get('active') else ''}"
        )
    if not r["success"] and r["best_feasible_z"] is not None:
        lines.append(f"  best feasible point seen (z, SI): {r['best_feasible_z']}")
    return "\n".join(lines)


def cmd_optimize(args: argparse.Namespace) -> int:
    from drillopt.optim.run import optimize

    study = load_study(args.study)
    say = say_to_stderr(args.quiet)
    nominal = bool(args.nominal)
    say(f"building and compiling the {'nominal' if nominal else 'robust'} problem of {study.name}")
    res, _ = optimize(
        study,
        nominal=nominal,
        solver=args.solver,
        verbose=args.verbose,
        compiler=None if args.no_compile else "auto",
        workers=args.workers,
    )
    report = one_key_per_quantity(json_clean(res.to_dict()))
    emit(report_in_units(report, args.units), args, lambda: solve_text(report, args.units))
    return 0 if res.success else 1


def add_parser(sub) -> None:
    """Register ``optimize`` on the ``drillopt`` sub-parsers."""
    o = sub.add_parser(
        "optimize",
        help="robust (or nominal) setpoint of a study file: max E[ROP] under limits",
        description="Solve a study's robust or nominal problem (docs/optimization.md).",
    )
    o.add_argument("study", help="study TOML file (e.g. studies/robust_vs_nominal.toml)")
    g = o.add_mutually_exclusive_group()
    g.add_argument("--nominal", action="store_true", help="W_0 = w_0 exactly (one scenario)")
    g.add_argument("--robust", action="store_true", help="the Beta hook load (default)")
    o.add_argument("--solver", choices=("ipopt", "scp", "cobyqa"), default="ipopt")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    add_units_argument(o)
    o.add_argument("--out", metavar="FILE", help="write the result as JSON")
    o.add_argument("--verbose", action="store_true", help="solver output")
    o.add_argument(
        "--workers",
        type=int,
        help="evaluate the scenarios on N local processes (N > 1; same numbers as serially)",
    )
    o.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    o.add_argument("--quiet", action="store_true", help="no progress on stderr")
    o.set_defaults(func=cmd_optimize)
