"""``drillopt map``: the driller's operating map, every cell of a WOB x rpm grid simulated."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from drillopt.cli.common import (
    add_case_arguments,
    add_model_arguments,
    add_units_argument,
    load_case_arg,
    moved_basis_text,
    print_output,
    progress,
    read_times,
    read_window,
)
from drillopt.io import inputs
from drillopt.io.jsondata import json_clean

EPILOG = """\
examples:
  drillopt map --wob "60 kN:100 kN:5" --rpm 60:180:7 --plot-dir map
  drillopt map --wob 60:100:5kN --rpm 60:180:7 --t-end 30 --window 20 30 --start steady --json
  drillopt map --wob "60 kN:100 kN:5" --rpm 60:180:7 --sigma "5 kN" --samples 32 --seed 1 \\
      --store map.zarr --plot-dir map
  drillopt map --wob "60 kN:100 kN:5" --rpm 60:180:7 --sigma "5 kN" --samples 32 --seed 1 \\
      --store map.zarr --resume                                  # after Ctrl-C

ranges: A:B:N is N values from A to B (A <= B, both included), each end a value as --wob or
--rpm of 'drillopt simulate' reads it ('60 kN:100 kN:5', '60:180:7' in rpm, '1 rev/s:3 rev/s:5'),
or plain ends with one unit after N ('60:100:5 kN'); a single value is a range of one. Every
bit force must be below the critical bit force f_c,cr of the model at the flow (docs/model.md
section 5): a grid that reaches it is refused before anything runs. The modal basis is that of
the case's setpoint; a case buckled there gets it at the middle of the grid's bit forces.

per cell: its setpoint (bit_force_n, rotary_speed_rad_per_s), the run at the nominal hook load
(the run of 'drillopt simulate' at that setpoint, bit for bit): every window metric of the
engine (stick_slip_severity, mean_rop_m_per_s, max_top_drive_torque_n_m, max_contact_force_n,
...) and max_wob_over_critical = max WOB / f_c,cr. With --sigma and --samples, realisation k
of every cell draws its hook load with SeedSequence(seed, spawn_key=(k,)), as 'drillopt
montecarlo --seed' does (common random numbers across the cells): expected_<metric>
(expected_rop_m_per_s, ...), p_stick_slip = P(severity > 0.5) and p_buckling = P(max WOB /
f_c,cr > 1) over the completed realisations.
With --stresses every run also gets the four figures of 'drillopt simulate --stresses' over the
window (docs/lateral.md sections 6-7): max_von_mises_pa, max_von_mises_x_m (where, from the
top), fatigue_damage_per_hour and fatigue_hot_spot_x_m (with samples their expected_ values);
each run's states are kept in its worker for this (at most 8 runs per batch by default) and
post-processed there, about 0.1 s per simulated second of the window (the rainflow counts),
against a few ms per run without.
The same seed gives the same numbers whatever --workers, --executor or --batch. The JSON holds
each quantity once, in SI with its unit in the key; --units field gives the tables and the JSON
in klbf, ft/h, rpm, gpm, psi and kft lbf (bit_force_klbf, mean_rop_ft_per_h,
max_von_mises_psi, max_von_mises_x_ft, ...).

heat maps (--plot-dir): severity.png, rop.png, wob_over_critical.png, top_drive_torque.png (and
expected_rop.png, p_stick_slip.png with samples; von_mises.png, damage_rate.png with
--stresses), each with the stick-slip boundary
(severity = 0.5) and the buckling limit (max WOB / f_c,cr = 1) drawn.

Batches stream to --store as they finish; after Ctrl-C or a killed process the same command
with --resume computes only what is missing. SIGINT (Ctrl-C) and SIGTERM stop the map in order:
the finished batches are kept, the worker processes end with it, and the exit status is 130
(SIGINT) or 143 (SIGTERM); 2 on bad input. A closed stdout (drillopt map ... --json | head)
ends quietly with exit status 141.
"""

#: the option of each MapStudy field named in an error message
OPTION_OF = {
    "bit_forces": "--wob",
    "bit_force": "--wob",
    "rotary_speeds": "--rpm",
    "inlet_velocity": "--flow",
    "window": "--window",
    "sigma": "--sigma",
    "samples": "--samples",
    "seed": "--seed",
    "batch": "--batch",
    "wob": "--wob",
    "stresses": "--stresses",
}


def option_message(err: Exception) -> str:
    """An error of the study with the field it names replaced by its option."""
    msg = str(err)
    for field, option in OPTION_OF.items():
        if msg.startswith(f"{field}: "):
            return f"{option}: " + msg[len(field) + 2 :]
    return msg


def map_report(summary: dict) -> dict:
    """The map's summary (:meth:`drillopt.maps.result.MapResult.summary`) with one key per
    quantity (:func:`drillopt.io.reportunits.one_key_per_quantity`), its list of metric names
    too."""
    from drillopt.io.reportunits import REPEATED_KEYS, one_key_per_quantity

    out = one_key_per_quantity(summary)
    names = out["metrics"]
    out["metrics"] = [m for m in names if REPEATED_KEYS.get(m) not in names]
    return out


def map_json(report: dict, units: str) -> dict:
    """The JSON of ``drillopt map`` of :func:`map_report`'s report in ``units``; in field units
    the metric names of ``metrics`` are those of the cells (``mean_rop_ft_per_h``)."""
    from drillopt.io.reportunits import report_in_units, report_key

    out = report_in_units(report, units)
    if units != "si":
        out["metrics"] = [report_key(m, units, "si") for m in report["metrics"]]
    return out


def text_report(r: dict, units: str = "si") -> str:
    """The map's report (:func:`map_report`, SI) as tables in ``units`` ("si" or "field":
    :class:`drillopt.io.reportunits.TextUnits`)."""
    from drillopt.io.reportunits import TextUnits

    u = TextUnits(units)
    g = r["grid"]
    speed = u.unit("angular speed")
    rpm = [u(w, "angular speed") for w in g["rotary_speed_rad_per_s"]]
    cells = r["cells"]
    n_w, n_r = g["shape"]
    lines = [
        f"operating map of {r['case']}: {n_w} WOB x {n_r} {speed} values, {r['t_end_s']:g} s "
        f"runs (dt {r['dt_s']:g} s, start {r['start']}, window {r['window_s'][0]:g}-"
        f"{r['window_s'][1]:g} s), flow {u(g['flow_rate_m3_per_s'], 'flow rate'):.0f} "
        f"{u.unit('flow rate')} (U_i = {u(g['inlet_velocity_m_per_s'], 'velocity'):.4g} "
        f"{u.unit('velocity')}), f_c,cr = {u(g['critical_bit_force_n'], 'force'):.2f} "
        f"{u.unit('force')}; top drive {r['top_drive']}",
    ]
    if r["samples"]:
        lines.append(
            f"hook load: sigma = {u(r['sigma_n'], 'force'):g} {u.unit('force')}, "
            f"{r['samples']} samples per cell, seed {r['seed']}"
        )

    def table(title: str, key: str, quantity: str | None = None, fmt: str = "{:7.3f}") -> None:
        scale = 1.0 if quantity is None else u(1.0, quantity)
        lines.append("")
        lines.append(
            f"{title}{', ' + u.unit(quantity) if quantity else ''} (rows: WOB "
            f"{u.unit('force')}, columns: {speed})"
        )
        corner = f"{u.unit('force')} \\ {speed}"
        lines.append(f"{corner:>10} " + "".join(f"{w:8.1f}" for w in rpm))
        for i in range(n_w):
            row = cells[i * n_r : (i + 1) * n_r]
            vals = []
            for c in row:
                v = c.get(key)
                vals.append(" " * 8 if v is None else " " + fmt.format(v * scale))
            lines.append(f"  {u(row[0]['bit_force_n'], 'force'):8.1f} " + "".join(vals))

    table("stick-slip severity", "stick_slip_severity")
    table("mean ROP", "mean_rop_m_per_s", "rate of penetration", "{:7.2f}")
    table("max WOB / f_c,cr", "max_wob_over_critical")
    table("max top-drive torque", "max_top_drive_torque_n_m", "torque", "{:7.2f}")
    if "max_top_drive_power_w" in r["metrics"]:
        table("max top-drive power", "max_top_drive_power_w", "power", "{:7.1f}")
    if "mean_mse_pa" in r["metrics"]:
        table("mean MSE", "mean_mse_pa", "pressure", "{:7.1f}" if u.system == "si" else "{:7.0f}")
    if "max_von_mises_pa" in r["metrics"]:
        fmt = "{:7.1f}" if u.system == "si" else "{:7.0f}"  # MPa or psi
        table("max von Mises stress", "max_von_mises_pa", "pressure", fmt)
        table("fatigue damage rate, 1/h", "fatigue_damage_per_hour", None, "{:7.1e}")
    if r["samples"]:
        table("E[ROP]", "expected_rop_m_per_s", "rate of penetration", "{:7.2f}")
        table(f"P(severity > {g['stick_slip_level']:g})", "p_stick_slip")
    lines.append("")
    lines.append(
        f"{r['completed']} of {r['runs']} runs completed ({r['failed']} failed); wall time "
        f"{r['wall_time_s']:.1f} s (compute {r['compute_time_s']:.1f} s in batches)"
        + (f"; store {r['store']}" if r["store"] else "")
    )
    return "\n".join(lines)


def cmd_map(args: argparse.Namespace) -> int:
    """Run ``drillopt map``; the exit status: 0, 1 if a worker process was lost, 2 on bad input,
    130 on SIGINT (Ctrl-C, to the process group or to this process alone), 143 on SIGTERM.

    A stop signal stops the map in order (:mod:`drillopt.uq.executors`): the finished batches
    stay in the store, the workers (and the resource tracker of multiprocessing) end with this
    process, and one line on stderr says how many runs are stored.
    """
    from drillopt.uq.executors import interrupt_status, signal_name, stop_on_signals

    with stop_on_signals(stop_tracker=True):
        try:
            return _map(args)
        except KeyboardInterrupt as err:  # before the map started or after it ended
            print(
                f"drillopt map: interrupted by {signal_name(getattr(err, 'signum', 2))}",
                file=sys.stderr,
            )
            return interrupt_status(err)


def _map(args: argparse.Namespace) -> int:
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.units import UnitError
    from drillopt.maps.grid import rpm_values, sigma_force, wob_values
    from drillopt.maps.study import MapStudy, check_bit_forces, critical_bit_force
    from drillopt.reduced.setpoint import map_case

    # every input read and checked before the (slow) build
    case = load_case_arg(args.case, args.refine)
    t_end, dt = read_times(args)
    inputs.workers(args.workers, "--workers")
    wob = wob_values(args.wob, "--wob")
    rpm = rpm_values(args.rpm, "--rpm")
    u_in = None if args.flow is None else inputs.inlet_velocity(args.flow, case, "--flow")
    window = read_window(args, t_end, dt)
    sigma = None if args.sigma is None else sigma_force(args.sigma, "--sigma")
    if (sigma is None) != (args.samples is None):
        given, missing = ("--sigma", "--samples") if sigma is not None else ("--samples", "--sigma")
        raise UnitError(f"{given}: got it without {missing}, expected both or neither")
    if args.resume and not args.store:
        raise UnitError("--resume: got no --store, expected the store of the map to resume")
    try:
        options = DynamicsOptions(
            dt=dt,
            t_end=t_end,
            method=args.method,
            start=args.start,
            nonlinear=args.nonlinear,
            kinematics=args.kinematics,
            top_drive=args.top_drive,
        )
        basis = map_case(case, wob, u_in)  # the case's setpoint, unless buckled there
        study = MapStudy(
            basis,
            wob,
            rpm,
            options,
            inlet_velocity=u_in,
            window=window,
            sigma=sigma,
            samples=args.samples or 0,
            seed=args.seed,
            batch=args.batch,
            stresses=args.stresses,
        )
    except ValueError as err:
        raise UnitError(option_message(err)) from err
    # the buckling limit before any run (and before the store is made)
    f_cr = critical_bit_force(case, study.flow)
    check_bit_forces(study, f_cr, "--wob")

    from drillopt.maps.run import run_map
    from drillopt.uq.executors import WorkerLost, interrupt_status
    from drillopt.uq.study import StudyInterrupted

    executor = "dask" if args.scheduler else args.executor
    if not args.quiet:
        if basis is not case:
            print(f"drillopt map: {moved_basis_text(case, basis)}", file=sys.stderr)
        n_w, n_r = study.shape
        print(
            f"drillopt map: {n_w} x {n_r} cells x {study.runs} runs of {t_end:g} s, "
            f"{len(study.batches())} batches of up to {study.batch_size} runs; executor "
            f"{executor}"
            + (f" at {args.scheduler}" if args.scheduler else f", {args.workers or 'all'} workers")
            + "; building and compiling...",
            file=sys.stderr,
            flush=True,
        )
    total = study.shape[0] * study.shape[1] * study.runs
    bar = progress(total, "runs", desc="map", quiet=args.quiet)
    try:
        with bar:
            res = run_map(
                study,
                args.store,
                executor=executor,
                workers=1 if executor == "serial" else args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
                compiler=None if args.no_compile else "auto",
                progress=bar,
                critical=f_cr,
            )
    except StudyInterrupted as err:
        print(f"drillopt map: {err}", file=sys.stderr)
        return interrupt_status(err)
    except WorkerLost as err:  # a worker killed, or crashed in compiled code
        print(f"drillopt map: error: {err}", file=sys.stderr)
        return 1
    except FileExistsError as err:
        print(f"drillopt map: error: {err}", file=sys.stderr)
        return 2
    report = res.summary()
    report["rated_torque_n_m"] = case.rig.rated_torque  # the case's [rig], for the reader
    report["rated_power_w"] = case.rig.rated_power
    if args.plot_dir:
        from drillopt.io.atomic import ResultNotWritten

        try:
            # the case's [rig] ratings drawn as contours on the top drive's maps
            plots = res.plot(args.plot_dir, case.rig.rated_torque, case.rig.rated_power)
            report["plots"] = [str(p) for p in plots]
        except OSError as err:  # the numbers are in the report (and the store) all the same
            raise ResultNotWritten(f"the heat maps could not be written ({err})", None) from err
    report = map_report(json_clean(report))
    if args.json:
        print_output(json.dumps(map_json(report, args.units), indent=2, allow_nan=False))
    else:
        print_output(
            text_report(report, args.units)
            + (f"\nheat maps written to {args.plot_dir}" if args.plot_dir else "")
        )
    return 0


def add_parser(sub: Any) -> None:
    """Register ``map`` on the ``drillopt`` sub-parsers (what ``add_subparsers`` returned)."""
    from drillopt.dynamics.system import METHODS, STARTS, DynamicsOptions

    d = DynamicsOptions()
    s = sub.add_parser(
        "map",
        help="operating map: stick-slip, ROP, torque and buckling over a WOB x rpm grid",
        description="The driller's operating map: every cell of a WOB x rpm grid simulated "
        "(the reduced nonlinear model, docs/model.md sections 6-7), per cell the stick-slip "
        "severity, mean ROP, max WOB / f_c,cr, max top-drive torque and lateral contact force "
        "(with --stresses the max von Mises stress and fatigue damage rate); with a random hook "
        "load (docs/model.md section 8) their expectations and P(severity > 0.5).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_case_arguments(s)
    s.add_argument(
        "--wob",
        required=True,
        metavar="A:B:N",
        help="bit forces f_c: N values from A to B, forces ('60 kN:100 kN:5', '60:100:5 kN')",
    )
    s.add_argument(
        "--rpm",
        required=True,
        metavar="A:B:N",
        help="top-drive speeds: N values from A to B, plain numbers in rpm ('60:180:7') or "
        "angular speeds ('1 rev/s:3 rev/s:5')",
    )
    s.add_argument(
        "--flow",
        metavar="VALUE",
        help="flow rate ('500 gpm'; U_i = Q / A_i of the top section) or inlet velocity "
        "('1.5 m/s') of every cell (default: the case's)",
    )
    s.add_argument("--t-end", metavar="S", help=f"simulated time per run, s (default {d.t_end:g})")
    s.add_argument("--dt", metavar="S", help=f"time step, s (default {d.dt:g})")
    s.add_argument(
        "--window",
        nargs=2,
        metavar=("T_A", "T_B"),
        help="window of the metrics, s (default: the whole run)",
    )
    s.add_argument(
        "--start",
        choices=STARTS,
        default=d.start,
        help=f"initial state (default {d.start}; docs/model.md section 6)",
    )
    s.add_argument(
        "--method",
        choices=METHODS,
        default=d.method,
        help=f"correction of the nonlinear forces per step (default {d.method})",
    )
    add_model_arguments(s)  # --nonlinear, --kinematics, --top-drive (of every cell)
    s.add_argument(
        "--sigma",
        metavar="VALUE",
        help="standard deviation of the hook load, a force ('5 kN'); with --samples",
    )
    s.add_argument(
        "--samples", type=int, metavar="N", help="random hook loads per cell; with --sigma"
    )
    s.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the draws (default 0)")
    s.add_argument(
        "--stresses",
        action="store_true",
        help="also every run's max von Mises stress and fatigue damage rate, and where "
        "(those of 'drillopt simulate --stresses', over --window; docs/lateral.md sections 6-7)",
    )
    s.add_argument("--store", metavar="PATH", help="Zarr directory the results stream to")
    s.add_argument("--resume", action="store_true", help="continue the map in --store")
    s.add_argument("--plot-dir", metavar="DIR", help="write the heat maps (PNG) there")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    add_units_argument(s)
    where = s.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, metavar="K", help="local worker processes (default: one per core)"
    )
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address tcp://HOST:PORT")
    s.add_argument(
        "--executor",
        choices=("serial", "processes", "dask"),
        default="processes",
        help="serial, local processes (default) or Dask (a LocalCluster of --workers unless "
        "--scheduler is given)",
    )
    s.add_argument(
        "--batch",
        type=int,
        metavar="B",
        help="runs per batch (default: a WOB row, cut into equal batches of at most 32); it "
        "does not change the numbers",
    )
    s.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=cmd_map)
