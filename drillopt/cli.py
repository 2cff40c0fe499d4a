"""Command line: ``drillopt modes`` (the model) and ``drillopt simulate`` (one run).

The verbs mirror the API: ``modes`` runs :func:`drillopt.model.build_model` and
:func:`drillopt.model.summarize`; ``simulate`` runs :func:`drillopt.dynamics.simulate.simulator`
and :meth:`~drillopt.dynamics.simulate.Simulator.run` and reports
:meth:`drillopt.results.Result.metrics`. Values with units are read with
:func:`drillopt.units.parse_quantity` (``--wob '100 kN'``, ``--flow '500 gpm'``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence

from drillopt.case import Case


def _load(case_arg: str, refine: int) -> Case:
    from drillopt.caseio import load_case

    case = load_case(case_arg)
    return case.refined(refine) if refine != 1 else case


def _cmd_modes(args: argparse.Namespace) -> int:
    from drillopt.model import build_model, summarize
    from drillopt.units import to_unit

    case = _load(args.case, args.refine)
    model = build_model(case, shear=not args.euler_bernoulli)
    summary = summarize(model)
    if args.plot:
        from drillopt.plotting import plot_modes

        plot_modes(
            model.modes,
            model.reduced,
            args.plot,
            title=f"{case.name}: {summary.n_elements} elements, {summary.n_modes} modes",
        )
    if args.json:
        print(json.dumps(summary.to_dict(), indent=2))
        return 0

    def kn(v: float) -> str:
        return f"{v / 1e3:10.1f} kN {to_unit(v, 'N', 'klbf'):8.1f} klbf"

    out = [
        f"case {summary.case}: {summary.n_elements} elements, {summary.n_dofs} DOFs, "
        f"{summary.n_modes} modes in the basis",
        "",
        f"{'index':>5}  {'type':<10} {'frequency (Hz)':>14}",
    ]
    for m in summary.modes:
        label = m.type if m.type != "rigid" else f"rigid ({m.direction})"
        out.append(f"{m.index:5d}  {label:<18} {m.frequency_hz:10.5f}")
    rpm = to_unit(case.operating_point.rotary_speed, "rad/s", "rpm")
    gpm = to_unit(summary.flow_rate_m3_per_s, "m^3/s", "gpm")
    out += [
        "",
        f"setpoint: bit force {summary.bit_force_n / 1e3:.1f} kN, {rpm:.1f} rpm, "
        f"inlet velocity {summary.inlet_velocity_m_per_s:.3g} m/s ({gpm:.0f} gpm)",
        f"steel weight in air          {kn(summary.steel_weight_n)}",
        f"weight (bit off bottom)      {kn(summary.weight_n)}",
        f"weight, no flow              {kn(summary.weight_no_flow_n)}",
        f"hook load at the bit force   {kn(summary.hook_load_n)}",
        f"critical bit force           {kn(summary.critical_bit_force_n)}",
        f"critical bit force, no flow  {kn(summary.critical_bit_force_no_flow_n)}",
        f"hook-load support (w1, w2)   {summary.hook_load_min_n / 1e3:.1f} kN, "
        f"{summary.hook_load_max_n / 1e3:.1f} kN (case inputs)",
        f"pump pressure                {summary.pump_pressure_pa / 1e3:10.2f} kPa",
    ]
    if args.plot:
        out.append(f"plot written to {args.plot}")
    print("\n".join(out))
    return 0


# -- simulate -------------------------------------------------------------------------------------

_SIMULATE_EPILOG = """\
values with units: --wob and --hook-load take a force ('100 kN', '22.5 klbf', '1e5 N'); --rpm a
plain number in rpm (120) or an angular speed ('2 rev/s', '12.6 rad/s'); --flow a flow rate
('500 gpm', '1900 L/min'), converted to the inlet velocity U_i = Q / A_i of the top section's bore,
or that velocity itself ('1.5 m/s'); --t-end and --dt seconds (0.5) or a time ('500 ms').
--hook-load H sets the bit force f_c = w_2 - H, with w_2 = hook_load.maximum of the case
(MODEL.md section 8: the mean hook load is w_0 = w_2 - f_c). The reported wob_kn is this setpoint
f_c; mean_wob_n is the mean weight-on-bit -f_bit of the run. Progress goes to stderr (--quiet
turns it off); with --json stdout holds one JSON object only. Exit status 2 on bad input or a
diverged run (with --out, the steps computed before the divergence are saved).
"""


def _seconds(text: str, option: str) -> float:
    """A time in seconds: a plain number, or a quantity with a time unit."""
    from drillopt.units import UnitError, parse_quantity

    try:
        value = float(text)
    except ValueError:
        value = parse_quantity(text, "s", option, example="0.5 s")
    if not (math.isfinite(value) and value > 0):
        raise UnitError(f"{option}: got {text!r}, expected a time > 0 s, for example 0.5")
    return value


def _force(text: str, option: str) -> float:
    from drillopt.units import UnitError, parse_quantity

    value = parse_quantity(text, "N", option, example="100 kN")
    if value < 0:
        raise UnitError(f"{option}: got {text!r}, expected a force >= 0, for example '100 kN'")
    return value


def _rotary_speed(text: str) -> float:
    """--rpm: a plain number is rpm; otherwise any angular speed."""
    from drillopt.units import UnitError, parse_quantity

    try:
        float(text)
    except ValueError:
        value = parse_quantity(text, "rad/s", "--rpm", example="120 rpm")
    else:
        value = parse_quantity(f"{text} rpm", "rad/s", "--rpm", example="120")
    if not value > 0:
        raise UnitError(f"--rpm: got {text!r}, expected a rotary speed > 0, for example 120")
    return value


def _inlet_velocity(text: str, case: Case) -> float:
    """--flow: a volumetric flow rate (U_i = Q / A_i of the top section) or a velocity."""
    from drillopt.units import UnitError, parse_quantity

    area = case.sections[0].inner_area
    try:
        value = parse_quantity(text, "m^3/s", "--flow", example="500 gpm") / area
    except UnitError as err_flow:
        try:
            value = parse_quantity(text, "m/s", "--flow", example="1.5 m/s")
        except UnitError:
            raise UnitError(
                f"{err_flow}; or an inlet velocity (units of m/s), for example '1.5 m/s'"
            ) from None
    if value < 0:
        raise UnitError(f"--flow: got {text!r}, expected a flow rate >= 0, for example '500 gpm'")
    return value


class _Progress:
    """Simulated time, share and wall rate on stderr: one updated line on a terminal, a line
    every few seconds otherwise; silent for runs shorter than ``delay`` seconds of wall time."""

    def __init__(self, stream, delay: float = 0.5) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.delay = delay
        self.interval = 0.2 if self.tty else 5.0
        self.last = None
        self.shown = False

    def __call__(self, t: float, t_end: float) -> None:
        now = time.perf_counter()
        wall = now - self.start
        done = t >= t_end * (1 - 1e-12)
        if wall < self.delay and not (done and self.shown):
            return
        if self.last is not None and now - self.last < self.interval and not done:
            return
        self.last = now
        rate = t / wall if wall > 0 else float("inf")
        line = (
            f"simulated {t:8.3f} / {t_end:g} s ({100 * t / t_end:5.1f} %), "
            f"{rate:8.2f} simulated s per wall s, {wall:6.1f} s wall"
        )
        if self.tty:
            self.stream.write("\r" + line + ("\n" if done else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End an unfinished terminal line (after an error)."""
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _simulate_report(res, case: Case, args: argparse.Namespace) -> dict:
    """Metrics, setpoint (SI and driller units), run and timing figures of one run, flat."""
    import numpy as np

    from drillopt.units import to_unit

    a = res.attrs
    m = res.metrics()
    f_c = a["bit_force_n"]
    omega = a["rotary_speed_rad_per_s"]
    u_in = a["inlet_velocity_m_per_s"]
    flow = u_in * case.sections[0].inner_area
    hook = float(res["hook_load"][0])
    opts = a["options"]
    out = {
        "case": a["case"],
        "n_elements": a["n_elements"],
        "n_modes": a["n_modes"],
        **m,
        "rop_m_per_h": m["mean_rop_m_per_s"] * 3600.0,
        "mean_wob_kn": m["mean_wob_n"] / 1e3,
        "bit_force_n": f_c,
        "wob_kn": f_c / 1e3,
        "wob_klbf": to_unit(f_c, "N", "klbf"),
        "rotary_speed_rad_per_s": omega,
        "rpm": to_unit(omega, "rad/s", "rpm"),
        "inlet_velocity_m_per_s": u_in,
        "flow_rate_m3_per_s": flow,
        "flow_gpm": to_unit(flow, "m^3/s", "gpm"),
        "hook_load_n": hook,
        "hook_load_kn": hook / 1e3,
        "hook_load_max_n": case.hook_load.maximum,
        "t_end_s": res.t_end,
        "dt_s": opts["dt"],
        "steps": res.steps,
        "method": opts["method"],
        "start": opts["start"],
        # the resolved options of the run: the flag, else the case's [model] table
        "nonlinear_forces": bool(opts["nonlinear"]),
        "kinematics": opts["kinematics"],
        "unconverged_steps": int(np.count_nonzero(res["converged"] == 0)),
        "backend": a["backend"],
        "build_time_s": a.get("build_time_s"),
        "compile_time_s": a.get("compile_time_s"),
        "wall_time_s": a["wall_time_s"],
        "out": args.out,
        "plot": args.plot,
    }
    return {k: _finite_or_none(v) for k, v in out.items()}


def _simulate_text(r: dict) -> str:
    from drillopt.units import to_unit

    def kn(v: float) -> str:
        return f"{v / 1e3:8.2f} kN ({to_unit(v, 'N', 'klbf'):6.2f} klbf)"

    rpm = 60 / (2 * math.pi)
    neg = (
        f"{100 * r['negative_rop_fraction']:.1f} % of the run, first at "
        f"{r['first_negative_rop_s']:.3f} s (outside the bit-rock law's domain)"
        if r["first_negative_rop_s"] is not None
        else "never"
    )
    comp = r["compile_time_s"]
    lines = [
        f"case {r['case']}: {r['n_elements']} elements, {r['n_modes']} modes; "
        f"{r['t_end_s']:g} s in {r['steps']} steps of {r['dt_s']:g} s, method {r['method']}, "
        f"start {r['start']}; nonlinear forces f_ke, f_se "
        + (f"on ({r['kinematics']} kinematics)" if r["nonlinear_forces"] else "off"),
        f"setpoint: bit force {kn(r['bit_force_n'])}, {r['rpm']:.1f} rpm, "
        f"flow {r['flow_gpm']:.0f} gpm (inlet velocity {r['inlet_velocity_m_per_s']:.4g} m/s), "
        f"hook load {r['hook_load_kn']:.1f} kN",
        "",
        f"mean ROP                   {r['rop_m_per_h']:8.2f} m/h "
        f"({to_unit(r['mean_rop_m_per_s'], 'm/s', 'ft/h'):.1f} ft/h)",
        f"stick-slip severity        {r['stick_slip_severity']:8.3f}  "
        "((max - min bit speed) / (2 Omega))",
        f"stick time fraction        {r['stick_time_fraction']:8.3f}  (bit speed < 0.1 Omega)",
        f"bit speed range            {r['min_bit_speed_rad_per_s'] * rpm:8.1f} .. "
        f"{r['max_bit_speed_rad_per_s'] * rpm:.1f} rpm",
        f"mean weight-on-bit         {kn(r['mean_wob_n'])}",
        f"max weight-on-bit          {kn(r['max_wob_n'])}",
        f"max top-drive torque       {r['max_top_drive_torque_n_m'] / 1e3:8.2f} kN m",
        f"max lateral displacement   {r['max_lateral_displacement_m'] * 1e3:8.3f} mm",
        f"max contact force          {r['max_contact_force_n'] / 1e3:8.3f} kN",
        f"negative ROP               {neg}",
        f"iterations per step        {r['mean_iterations']:.2f} mean, {r['max_iterations']} max; "
        f"{r['unconverged_steps']} steps not converged",
        "",
        f"backend {r['backend']}: build {r['build_time_s']:.2f} s, compile "
        + (f"{comp:.2f} s" if comp else "0 s (cached or virtual machine)")
        + f", run {r['wall_time_s']:.3f} s wall "
        f"({r['t_end_s'] / r['wall_time_s']:.1f} x real time)",
    ]
    if r["out"]:
        lines.append(f"result written to {r['out']}")
    if r["plot"]:
        lines.append(f"plot written to {r['plot']}")
    return "\n".join(lines)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.units import UnitError

    # read and check every input before the (slow) build
    case = _load(args.case, args.refine)
    if args.out and not args.out.endswith(".nc"):
        raise UnitError(f"--out: got {args.out!r}, expected a NetCDF file name ending in .nc")
    defaults = DynamicsOptions()
    t_end = defaults.t_end if args.t_end is None else _seconds(args.t_end, "--t-end")
    dt = defaults.dt if args.dt is None else _seconds(args.dt, "--dt")
    bit_force = None if args.wob is None else _force(args.wob, "--wob")
    if args.hook_load is not None:
        hook = _force(args.hook_load, "--hook-load")
        w2 = case.hook_load.maximum
        if hook > w2:
            raise UnitError(
                f"--hook-load: got {args.hook_load!r}, expected at most w_2 = {w2 / 1e3:g} kN "
                f"(hook_load.maximum of the case): the bit force f_c = w_2 - hook load would be "
                f"negative"
            )
        bit_force = w2 - hook
    rotary_speed = None if args.rpm is None else _rotary_speed(args.rpm)
    inlet_velocity = None if args.flow is None else _inlet_velocity(args.flow, case)
    options = DynamicsOptions(
        dt=dt,
        t_end=t_end,
        method=args.method,
        start=args.start,
        nonlinear=args.nonlinear,
        kinematics=args.kinematics,
    )

    from drillopt.dynamics.simulate import SimulationError, simulator

    quiet = args.quiet
    if not quiet:
        print(
            f"drillopt simulate: building the model of {case.name} and compiling its functions "
            f"({'CasADi virtual machine' if args.no_compile else 'C, cached per dt and method'})"
            "...",
            file=sys.stderr,
            flush=True,
        )
    sim = simulator(case, options, compiler=None if args.no_compile else "auto")
    sim.stop_on_nonconvergence = not args.allow_unconverged
    p = sim.parameters(bit_force, rotary_speed, inlet_velocity)
    progress = None if quiet else _Progress(sys.stderr)
    try:
        res = sim.run(p, progress=progress)
    except SimulationError as err:
        if progress is not None:
            progress.close()
        msg = f"drillopt simulate: error: {err}"
        if args.out and err.result is not None:
            err.result.attrs["build_time_s"] = sim.build_time_s
            err.result.attrs["error"] = str(err)
            err.result.save(args.out)
            msg += f"\npartial result ({err.result.steps} steps, to t = {err.result.t_end:g} s) "
            msg += f"written to {args.out}"
        print(msg, file=sys.stderr)
        return 2
    res.attrs["build_time_s"] = sim.build_time_s
    res.attrs["compile_time_s"] = sim.rollout.compile_time_s + sim.setup.compile_time_s
    if args.out:
        res.save(args.out)
    if args.plot:
        from drillopt.units import to_unit

        res.plot(
            args.plot,
            title=f"{case.name}: f_c = {p[0] / 1e3:.1f} kN, "
            f"{to_unit(p[2], 'rad/s', 'rpm'):.0f} rpm, U_i = {p[1]:.3g} m/s",
        )
    report = _simulate_report(res, case, args)
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False))
    else:
        print(_simulate_text(report))
    return 0


def _add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--nonlinear/--no-nonlinear and --kinematics (default None: the case's [model] table)."""
    from drillopt.fe.nonlinear import KINEMATICS

    parser.add_argument(
        "--nonlinear",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="switch on (--no-nonlinear: off) the full nonlinear forces f_ke and f_se "
        "(default: the case's model.nonlinear_forces)",
    )
    parser.add_argument(
        "--kinematics",
        choices=KINEMATICS,
        default=None,
        help="kinematics of the nonlinear forces (default the case's model.kinematics; see "
        "drillopt.fe.nonlinear)",
    )


def _add_case_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "case",
        nargs="?",
        default="ritto2009",
        help="built-in case name or path to a case TOML file (default ritto2009)",
    )
    parser.add_argument(
        "--refine",
        type=int,
        default=1,
        metavar="K",
        help="multiply every section's element count by K",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``drillopt`` console script."""
    p = argparse.ArgumentParser(prog="drillopt", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("modes", help="modal basis, weight, hook load and buckling limit")
    m.add_argument(
        "case",
        nargs="?",
        default="ritto2009",
        help="built-in case name or path to a case TOML file (default ritto2009)",
    )
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", metavar="FILE", help="write a PNG of the spectrum and mode shapes")
    m.add_argument(
        "--refine",
        type=int,
        default=1,
        metavar="K",
        help="multiply every section's element count by K",
    )
    m.add_argument(
        "--euler-bernoulli",
        action="store_true",
        help="Euler-Bernoulli bending instead of Timoshenko",
    )
    m.set_defaults(func=_cmd_modes)

    from drillopt.dynamics.system import DynamicsOptions

    d = DynamicsOptions()
    s = sub.add_parser(
        "simulate",
        help="one run of the nonlinear model: stick-slip metrics, plot, NetCDF result",
        description="Simulate one run of the reduced nonlinear model (MODEL.md sections 6-7) "
        "at a setpoint and report its drilling and stick-slip metrics.",
        epilog=_SIMULATE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_case_arguments(s)
    s.add_argument("--t-end", metavar="S", help=f"simulated time, s (default {d.t_end:g})")
    s.add_argument("--dt", metavar="S", help=f"time step, s (default {d.dt:g})")
    wob = s.add_mutually_exclusive_group()
    wob.add_argument(
        "--wob",
        metavar="VALUE",
        help="bit force f_c (static weight-on-bit), a force: '100 kN', '22.5 klbf' "
        "(default: the case's)",
    )
    wob.add_argument(
        "--hook-load",
        metavar="VALUE",
        help="hook load, a force ('978 kN'): sets f_c = w_2 - hook load (w_2: the case's "
        "hook_load.maximum)",
    )
    s.add_argument(
        "--rpm",
        metavar="VALUE",
        help="top-drive speed: a plain number is rpm (120); or an angular speed with its unit "
        "('2 rev/s', '12.6 rad/s') (default: the case's)",
    )
    s.add_argument(
        "--flow",
        metavar="VALUE",
        help="flow rate ('500 gpm', '1900 L/min'; U_i = Q / A_i of the top section) or inlet "
        "velocity ('1.5 m/s') (default: the case's)",
    )
    s.add_argument(
        "--method",
        choices=("newton", "fixed-point"),
        default=d.method,
        help=f"correction of the nonlinear forces per step (default {d.method})",
    )
    s.add_argument(
        "--start",
        choices=("seed", "steady"),
        default=d.start,
        help=f"initial state (default {d.start}; MODEL.md section 6)",
    )
    _add_model_arguments(s)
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
    s.add_argument("--out", metavar="FILE", help="save the Result as NetCDF (FILE.nc)")
    s.add_argument(
        "--plot",
        metavar="FILE",
        help="write a PNG of ROP, bit speed, torque-on-bit and force-on-bit against time",
    )
    s.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (metrics, setpoint in SI and driller units, timings)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    s.set_defaults(func=_cmd_simulate)

    from drillopt.cli_montecarlo import add_parser as add_montecarlo

    add_montecarlo(sub)

    from drillopt.cli_optim import add_parsers as add_optim

    add_optim(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drillopt`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "refine", 1) < 1:
        parser.error(f"--refine: got {args.refine}, expected an integer >= 1")
    try:
        return int(args.func(args))
    except ValueError as err:  # CaseError, UnitError and input errors: message, no traceback
        print(f"drillopt {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
