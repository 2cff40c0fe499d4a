"""``drillopt simulate``: one run of the reduced nonlinear model at a setpoint."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from drillopt.cli.common import (
    add_case_arguments,
    add_model_arguments,
    add_setpoint_arguments,
    add_units_argument,
    load_case_arg,
    moved_basis_text,
    progress,
    read_times,
    support_line,
)
from drillopt.io import inputs
from drillopt.io.case import Case
from drillopt.io.jsondata import finite_or_none
from drillopt.io.reportunits import TextUnits, convert_report
from drillopt.io.units import to_unit

if TYPE_CHECKING:
    from drillopt.dynamics.results import Result

EPILOG = """\
values with units: --wob and --hook-load take a force ('100 kN', '22.5 klbf', '1e5 N'); --rpm a
plain number in rpm (120) or an angular speed ('2 rev/s', '12.6 rad/s'); --flow a flow rate
('500 gpm', '1900 L/min'), converted to the inlet velocity U_i = Q / A_i of the top section's bore,
or that velocity itself ('1.5 m/s'); --t-end and --dt seconds (0.5) or a time ('500 ms').
--hook-load H is the model's hook load: it sets the bit force f_c = W - H, with W the model's
weight with the bit off bottom at the run's flow (docs/model.md section 5; what 'drillopt modes'
reports as the weight). The report states that hook load (hook_load_n) and, apart from it, the
hook-load law of the random weight-on-hook (hook_load_law: its support w_1, w_2, where they
come from, and its mean w_0 = w_2 - f_c; docs/model.md section 8). The reported bit_force_n is
the setpoint f_c; mean_wob_n and max_wob_n are the weight-on-bit -f_bit of the run, positive
as drillers read it (the saved series force_on_bit and torque_on_bit keep the model's sign,
negative on bottom). --json prints each quantity once, in SI with its unit in the key
(mean_rop_m_per_s, rotary_speed_rad_per_s, flow_rate_m3_per_s); --units field gives the text
and the JSON in klbf, ft/h, rpm, gpm, psi and kft lbf (bit_force_klbf, mean_rop_ft_per_h).
A bit force at or above the critical bit force f_c,cr at the flow is refused before anything is
built; when the string is buckled at the case's own setpoint, the modal basis is built at the
run's setpoint instead.
Progress goes to stderr (--quiet turns it off); with --json stdout holds one JSON object only.
Exit status 2 on bad input or a diverged run (with --out, the steps computed before the
divergence are saved).
"""


def simulate_report(res: Result, case: Case, args: argparse.Namespace) -> dict:
    """Metrics, setpoint, run and timing figures of one run, flat, in SI: one key per quantity,
    its unit in the key (:func:`drillopt.io.reportunits.one_key_per_quantity`)."""
    import numpy as np

    from drillopt.io.reportunits import one_key_per_quantity

    a = res.attrs
    u_in = a["inlet_velocity_m_per_s"]
    opts = a["options"]
    out = {
        "case": a["case"],
        "n_elements": a["n_elements"],
        "n_modes": a["n_modes"],
        **res.metrics(),
        "bit_force_n": a["bit_force_n"],
        "rotary_speed_rad_per_s": a["rotary_speed_rad_per_s"],
        "inlet_velocity_m_per_s": u_in,
        "flow_rate_m3_per_s": u_in * case.sections[0].inner_area,
        "weight_n": a["weight_n"],
        # the model's hook load W - f_c (the series "hook_load" is the law's W_0)
        "hook_load_n": a["hook_load_n"],
        "hook_load_law": a["hook_load_law"],
        "t_end_s": res.t_end,
        "dt_s": opts["dt"],
        "steps": res.steps,
        "method": opts["method"],
        "start": opts["start"],
        # the resolved options of the run: the flag, else the case's [model] table
        "nonlinear_forces": bool(opts["nonlinear"]),
        "kinematics": opts["kinematics"],
        "top_drive": a["top_drive"],
        "rated_torque_n_m": a["rated_torque_n_m"],
        "rated_power_w": a["rated_power_w"],
        "unconverged_steps": int(np.count_nonzero(res["converged"] == 0)),
        "backend": a["backend"],
        "build_time_s": a.get("build_time_s"),
        "compile_time_s": a.get("compile_time_s"),
        "wall_time_s": a["wall_time_s"],
        "out": args.out,
        "plot": args.plot,
    }
    return one_key_per_quantity({k: finite_or_none(v) for k, v in out.items()})


def _top_drive_text(td: dict, u: TextUnits) -> str:
    if td["model"] == "ideal":
        return "ideal (the rotation imposed)"
    if u.system == "si":
        return (
            f"controlled, {td['tuning']} tuning: k_p {td['k_p_n_m_s_per_rad']:.4g} N m s/rad, "
            f"k_i {td['k_i_n_m_per_rad']:.4g} N m/rad, J {td['inertia_kg_m2']:g} kg m^2"
        )
    field = convert_report(td, "field")
    return (
        f"controlled, {td['tuning']} tuning: k_p {field['k_p_kft_lbf_s_per_rad']:.4g} "
        f"kft lbf s/rad, k_i {field['k_i_kft_lbf_per_rad']:.4g} kft lbf/rad, "
        f"J {field['inertia_lb_ft2']:.4g} lb ft^2"
    )


def simulate_text(r: dict, units: str = "si") -> str:
    """The report of :func:`simulate_report` (SI) as text in ``units`` ("si" or "field":
    :class:`drillopt.io.reportunits.TextUnits`)."""
    u = TextUnits(units)

    def q(v: float | None, quantity: str, fmt: str = "8.2f") -> str:
        if v is None:
            return "     n/a"
        return f"{u(v, quantity):{fmt}} {u.unit(quantity)}"

    law = r["hook_load_law"]
    neg = (
        f"{100 * r['negative_rop_fraction']:.1f} % of the run, first at "
        f"{r['first_negative_rop_s']:.3f} s (outside the bit-rock law's domain)"
        if r["first_negative_rop_s"] is not None
        else "never"
    )
    mse = r["mean_mse_pa"]
    small = "mm" if u.system == "si" else "in"  # a lateral displacement
    comp = r["compile_time_s"]
    lines = [
        f"case {r['case']}: {r['n_elements']} elements, {r['n_modes']} modes; "
        f"{r['t_end_s']:g} s in {r['steps']} steps of {r['dt_s']:g} s, method {r['method']}, "
        f"start {r['start']}; nonlinear forces f_ke, f_se "
        + (f"on ({r['kinematics']} kinematics)" if r["nonlinear_forces"] else "off"),
        f"setpoint: bit force {q(r['bit_force_n'], 'force', '.2f')}, "
        f"{q(r['rotary_speed_rad_per_s'], 'angular speed', '.1f')}, "
        f"flow {q(r['flow_rate_m3_per_s'], 'flow rate', '.0f')} (inlet velocity "
        f"{q(r['inlet_velocity_m_per_s'], 'velocity', '.4g')}), hook load "
        f"{q(r['hook_load_n'], 'force', '.1f')} (the model's: weight "
        f"{q(r['weight_n'], 'force', '.1f')} - f_c)",
        f"hook-load law (docs/model.md section 8): mean w_0 = w_2 - f_c = "
        f"{q(law['w0_n'], 'force', '.1f')}, support {support_line(law, u)}",
        "",
        f"mean ROP                   {q(r['mean_rop_m_per_s'], 'rate of penetration')}",
        f"stick-slip severity        {r['stick_slip_severity']:8.3f}  "
        "((max - min bit speed) / (2 Omega))",
        f"stick time fraction        {r['stick_time_fraction']:8.3f}  (bit speed < 0.1 Omega)",
        f"bit speed range            {u(r['min_bit_speed_rad_per_s'], 'angular speed'):8.1f} .. "
        f"{q(r['max_bit_speed_rad_per_s'], 'angular speed', '.1f')}",
        f"mean weight-on-bit         {q(r['mean_wob_n'], 'force')}",
        f"max weight-on-bit          {q(r['max_wob_n'], 'force')}",
        f"top drive                  {_top_drive_text(r['top_drive'], u)}",
        f"max top-drive torque       {q(r['max_top_drive_torque_n_m'], 'torque')} "
        f"(rated {q(r['rated_torque_n_m'], 'torque', '.1f')})",
        f"max top-drive power        {q(r['max_top_drive_power_w'], 'power', '8.1f')} "
        f"(rated {q(r['rated_power_w'], 'power', '.0f')})",
        "mean MSE (Teale)           "
        + (
            q(mse, "pressure", "8.1f" if u.system == "si" else "8.0f")
            if mse is not None
            else "     n/a (no positive mean ROP)"
        ),
        f"max lateral displacement   {to_unit(r['max_lateral_displacement_m'], 'm', small):8.3f} "
        f"{small}",
        f"max contact force          {q(r['max_contact_force_n'], 'force', '8.3f')}",
        f"negative ROP               {neg}",
        f"iterations per step        {r['mean_iterations']:.2f} mean, {r['max_iterations']} max; "
        f"{r['unconverged_steps']} steps not converged",
        "",
        f"backend {r['backend']}: build {r['build_time_s']:.2f} s, compile "
        + (f"{comp:.2f} s" if comp else "0 s (cached or virtual machine)")
        + f", run {r['wall_time_s']:.3f} s wall "
        f"({r['t_end_s'] / r['wall_time_s']:.1f} x real time)",
    ]
    if "max_von_mises_pa" in r:
        lines[-2:-2] = [
            f"max von Mises stress       {q(r['max_von_mises_pa'], 'pressure', '8.1f')} at "
            f"{q(r['max_von_mises_x_m'], 'length', '.0f')} from the top",
            f"fatigue damage rate        {r['fatigue_damage_per_hour']:8.2e} per hour, hot spot "
            f"{q(r['fatigue_hot_spot_x_m'], 'length', '.0f')} (Miner, {r['fatigue_sn_curve']})",
        ]
    if r["out"]:
        lines.append(f"result written to {r['out']}")
    if r["plot"]:
        lines.append(f"plot written to {r['plot']}")
    return "\n".join(lines)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run ``drillopt simulate``; the exit status (0, or 2 on bad input or a diverged run)."""
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.units import UnitError
    from drillopt.reduced.setpoint import CLI_NAMES, check_setpoint, hook_load_report

    # read and check every input before the (slow) build: the setpoint against the model
    case = load_case_arg(args.case, args.refine)
    if args.out and not args.out.endswith(".nc"):
        raise UnitError(f"--out: got {args.out!r}, expected a NetCDF file name ending in .nc")
    t_end, dt = read_times(args)
    if args.stress_nodes and not args.stresses:
        raise UnitError(
            f"--stress-nodes: got {','.join(map(str, args.stress_nodes))}, expected it with "
            "--stresses (the series are stresses of the run's states)"
        )
    from drillopt.io.casefile import mesh_nodes

    n_nodes = len(mesh_nodes(case.sections))
    if args.stress_nodes and max(args.stress_nodes) >= n_nodes:
        raise UnitError(
            f"--stress-nodes: got node {max(args.stress_nodes)}, expected a node index in "
            f"[0, {n_nodes}) (the mesh of {case.name})"
        )
    rotary_speed = None if args.rpm is None else inputs.rotary_speed(args.rpm, "--rpm")
    inlet_velocity = None if args.flow is None else inputs.inlet_velocity(args.flow, case, "--flow")
    sp = check_setpoint(
        case, wob=args.wob, hook_load=args.hook_load, inlet_velocity=inlet_velocity, names=CLI_NAMES
    )
    options = DynamicsOptions(
        dt=dt,
        t_end=t_end,
        method=args.method,
        start=args.start,
        nonlinear=args.nonlinear,
        kinematics=args.kinematics,
        top_drive=args.top_drive,
    )

    from drillopt.dynamics.simulation import SimulationError, simulate

    quiet = args.quiet
    if not quiet:
        if sp.basis_moved:
            print(f"drillopt simulate: {moved_basis_text(case, sp.case)}", file=sys.stderr)
        print(
            f"drillopt simulate: building the model of {case.name} and compiling its functions "
            f"({'CasADi virtual machine' if args.no_compile else 'C, cached per dt and method'})"
            "...",
            file=sys.stderr,
            flush=True,
        )
    # the model's hook load and the hook-load law, in the result's attrs
    hook_loads = hook_load_report(sp.case, sp.bit_force, sp.inlet_velocity)
    bar = progress(t_end, "s", desc="simulated", decimals=3, quiet=quiet)
    try:
        with bar:  # ends the bar's line before an error message, or on Ctrl-C
            model = None
            if args.stresses:  # the stresses need the model and the run's states
                from drillopt.reduced.model import build_model

                model = build_model(sp.case)
            res = simulate(
                sp.case,
                options,
                bit_force=sp.bit_force,
                rotary_speed=rotary_speed,
                inlet_velocity=sp.inlet_velocity,
                compiler=None if args.no_compile else "auto",
                progress=bar,
                stop_on_nonconvergence=not args.allow_unconverged,
                model=model,
                keep_states=bool(args.stresses),
            )
    except SimulationError as err:
        msg = f"drillopt simulate: error: {err}"
        if args.out and err.result is not None:
            err.result.attrs.update(hook_loads)
            err.result.attrs["error"] = str(err)
            err.result.save(args.out)
            msg += f"\npartial result ({err.result.steps} steps, to t = {err.result.t_end:g} s) "
            msg += f"written to {args.out}"
        print(msg, file=sys.stderr)
        return 2
    res.attrs.update(hook_loads)
    stresses = None
    if args.stresses:
        from drillopt.lateral.stress import run_stresses

        # the whole run, the case's [fatigue] k_t and S-N curve (docs/lateral.md 6-7); the
        # per-point maxima and the named nodes' series go into the saved result
        stresses = run_stresses(res, model, nodes=args.stress_nodes)
        extra = stresses.to_dataset()
        res.attrs.update(extra.attrs)
        extra.attrs = {}
        res.dataset = res.dataset.merge(extra)
    if args.out:
        from drillopt.io.atomic import write_result

        write_result(args.out, res.save, "the result")
    if args.plot:
        from drillopt.io.atomic import write_result
        from drillopt.io.units import to_unit

        a = res.attrs
        title = (
            f"{case.name}: f_c = {a['bit_force_n'] / 1e3:.1f} kN, "
            f"{to_unit(a['rotary_speed_rad_per_s'], 'rad/s', 'rpm'):.0f} rpm, "
            f"U_i = {a['inlet_velocity_m_per_s']:.3g} m/s"
        )
        write_result(args.plot, lambda path: res.plot(path, title=title), "the plot")
    report = simulate_report(res, case, args)
    if stresses is not None:
        report.update(stresses.summary())
        report["fatigue_sn_curve"] = stresses.curve
    from drillopt.cli.common import print_output  # a closed stdout: exit 141, quietly
    from drillopt.io.reportunits import report_in_units

    if args.json:
        print_output(json.dumps(report_in_units(report, args.units), indent=2, allow_nan=False))
    else:
        print_output(simulate_text(report, args.units))
    return 0


def node_list(text: str) -> tuple[int, ...]:
    """``--stress-nodes``: comma-separated node indices (integers >= 0)."""
    try:
        nodes = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        nodes = ()
    if not nodes or min(nodes) < 0:
        raise argparse.ArgumentTypeError(
            f"got {text!r}, expected node indices >= 0 separated by commas, e.g. 40,56"
        )
    return nodes


def add_parser(sub: Any) -> None:
    """Register ``simulate`` on the ``drillopt`` sub-parsers (what ``add_subparsers`` returned)."""
    from drillopt.dynamics.system import STARTS, DynamicsOptions

    d = DynamicsOptions()
    s = sub.add_parser(
        "simulate",
        help="one run of the nonlinear model: stick-slip metrics, plot, NetCDF result",
        description="Simulate one run of the reduced nonlinear model (docs/model.md sections 6-7) "
        "at a setpoint and report its drilling and stick-slip metrics.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_case_arguments(s)
    add_setpoint_arguments(s)
    s.add_argument(
        "--start",
        choices=STARTS,
        default=d.start,
        help=f"initial state (default {d.start}; docs/model.md section 6)",
    )
    add_model_arguments(s)
    s.add_argument(
        "--no-compile",
        action="store_true",
        help="evaluate on the CasADi virtual machine instead of compiled C",
    )
    s.add_argument(
        "--allow-unconverged",
        action="store_true",
        help="keep going past steps whose correction did not converge (default: stop, exit 2)",
    )
    s.add_argument(
        "--stresses",
        action="store_true",
        help="also the stresses along the string and their fatigue damage rate (docs/lateral.md "
        "sections 6-7; keeps the run's states: about 2 s more for a 20 s run)",
    )
    s.add_argument(
        "--stress-nodes",
        metavar="N1,N2,...",
        type=node_list,
        default=(),
        help="with --stresses: also keep the von Mises, bending and fibre stress series at "
        "these FE nodes (0 = the top) in the --out file",
    )
    s.add_argument("--out", metavar="FILE", help="save the Result as NetCDF (FILE.nc)")
    s.add_argument(
        "--plot",
        metavar="FILE",
        help="write a PNG of ROP, bit and top-drive speed, torque- and weight-on-bit, the "
        "top-drive torque and the MSE against time",
    )
    s.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (metrics, setpoint, timings; in SI, or --units field)",
    )
    add_units_argument(s)
    s.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    s.set_defaults(func=cmd_simulate)
