"""``drillopt montecarlo``: a Monte Carlo study of the random weight-on-hook from the shell."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from drillopt.cli.common import (
    add_case_arguments,
    add_model_arguments,
    add_setpoint_arguments,
    add_units_argument,
    load_case_arg,
    moved_basis_text,
    print_output,
    progress,
    read_times,
    read_window,
    support_line,
)
from drillopt.io import inputs
from drillopt.io.jsondata import json_clean

EPILOG = """\
examples:
  drillopt montecarlo --samples 200 --sigma "5 kN" --seed 1 --store mc.zarr --plot-dir figs
  drillopt montecarlo --samples 200 --sigma "5 kN" --seed 1 --store mc.zarr --resume
  drillopt montecarlo --samples 1000 --sigma 1kN --scheduler tcp://10.0.0.5:8786 --store big.zarr

Realisation k draws its hook load with SeedSequence(seed, spawn_key=(k,)): the same seed gives
the same numbers whatever --workers or --scheduler. Batches stream to --store as they finish;
after Ctrl-C or a killed process, the same command with --resume computes only what is missing.
SIGINT (Ctrl-C) and SIGTERM stop the study in order: the finished batches are kept, the worker
processes end with it, and the exit status is 130 (SIGINT) or 143 (SIGTERM). A closed stdout
(drillopt montecarlo ... --json | head) ends quietly with exit status 141.
"""


#: the option of each MonteCarloStudy / HookLoadBeta field named in an error message
OPTION_OF = {
    "sigma": "--sigma",
    "samples": "--samples",
    "seed": "--seed",
    "batch": "--batch",
    "save_every": "--save-every",
    "window": "--window",
    "bit_force": "--wob/--hook-load",
    "w0": "--wob/--hook-load",
}


def text_report(r: dict, units: str = "si") -> str:
    """The summary of a study (``MonteCarloResult.summary``, SI) as text in ``units`` ("si" or
    "field": :class:`drillopt.io.reportunits.TextUnits`)."""
    from drillopt.io.reportunits import TextUnits

    u = TextUnits(units)
    kn, force = u.unit("force"), "force"
    law = r["hook_load_law"]
    lines = [
        f"Monte Carlo: {r['completed']} of {r['samples']} realisations completed "
        f"({r['failed']} failed), seed {r['seed']}, sigma = {u(r['sigma_n'], force):g} {kn}",
        f"setpoint: f_c = {u(r['bit_force_n'], force):g} {kn}, "
        f"{u(r['rotary_speed_rad_per_s'], 'angular speed'):g} {u.unit('angular speed')}, "
        f"U_i = {u(r['inlet_velocity_m_per_s'], 'velocity'):.4g} {u.unit('velocity')}; "
        f"{r['t_end_s']:g} s runs, dt = {r['dt_s']:g} s; nonlinear forces f_ke, f_se "
        + (f"on ({r['kinematics']} kinematics)" if r["nonlinear_forces"] else "off"),
        f"hook load {u(r['hook_load_n'], force):.3f} {kn} at the setpoint (the model's: weight "
        f"{u(r['weight_n'], force):.3f} {kn} - f_c; a draw adds W_0 - w_0)",
        "hook-load law W_0 (docs/model.md section 8):",
        f"  support {support_line(law, u)}",
        f"  mean w_0 = w_2 - f_c = {u(law['w0_n'], force):.3f} {kn}; sample mean "
        f"{u(law['sample_mean_n'], force):.3f} {kn}, sample std "
        f"{u(law['sample_std_n'], force):.3f} {kn}",
        "",
        "dispersion std/|mean| over the window   mean      max",
    ]
    for name, label in (
        ("rop", "rate of penetration"),
        ("bit_speed", "bit speed"),
        ("torque_on_bit", "torque-on-bit"),
        ("force_on_bit", "force-on-bit"),
    ):
        if name in r:
            d = r[name]
            lines.append(
                f"  {label:36s} {100 * d['mean_dispersion']:6.2f} %  "
                f"{100 * d['max_dispersion']:6.2f} %"
            )
    met = r.get("metrics", {})
    if met:
        lines.append("")
        lines.append("per-realisation metrics              mean     std    std. error")
        for key, label, quantity in (
            ("mean_rop_m_per_s", "mean ROP", "rate of penetration"),
            ("stick_slip_severity", "stick-slip severity", None),
            ("stick_time_fraction", "stick time fraction", None),
            ("mean_wob_n", "mean WOB", force),
            ("max_wob_n", "max WOB", force),
        ):
            if key in met:
                m = met[key]
                scale = 1.0 if quantity is None else u(1.0, quantity)
                unit = f" ({u.unit(quantity)})" if quantity else ""
                lines.append(
                    f"  {label + unit:32s} {m['mean'] * scale:9.4f} "
                    f"{m['std'] * scale:8.4f} {m['standard_error'] * scale:9.5f}"
                )
    lines.append("")
    lines.append(
        f"wall time {r['wall_time_s']:.1f} s (compute {r['compute_time_s']:.1f} s in batches)"
        + (f"; store {r['store']}" if r["store"] else "")
    )
    return "\n".join(lines)


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """Run ``drillopt montecarlo``; the exit status: 0, 2 on bad input, 130 on SIGINT (Ctrl-C,
    to the process group or to this process alone), 143 on SIGTERM.

    A stop signal stops the study in order (:mod:`drillopt.uq.executors`): the finished batches
    stay in the store, the workers (and the resource tracker of multiprocessing) end with this
    process, and one line on stderr says how many realisations are stored.
    """
    from drillopt.uq.executors import interrupt_status, signal_name, stop_on_signals

    with stop_on_signals(stop_tracker=True):
        try:
            return _montecarlo(args)
        except KeyboardInterrupt as err:  # before the study started or after it ended
            print(
                f"drillopt montecarlo: interrupted by {signal_name(getattr(err, 'signum', 2))}",
                file=sys.stderr,
            )
            return interrupt_status(err)


def _montecarlo(args: argparse.Namespace) -> int:
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.reportunits import one_key_per_quantity, report_in_units
    from drillopt.io.units import UnitError
    from drillopt.reduced.setpoint import CLI_NAMES, check_setpoint

    # every input read and checked before the (slow) build: the setpoint against the model
    case = load_case_arg(args.case, args.refine)
    t_end, dt = read_times(args)
    inputs.workers(args.workers, "--workers")
    rotary_speed = None if args.rpm is None else inputs.rotary_speed(args.rpm, "--rpm")
    inlet_velocity = None if args.flow is None else inputs.inlet_velocity(args.flow, case, "--flow")
    window = read_window(args, t_end, dt)
    if args.resume and not args.store:
        raise UnitError("--resume: got no --store, expected the store of the study to resume")
    sp = check_setpoint(
        case, wob=args.wob, hook_load=args.hook_load, inlet_velocity=inlet_velocity, names=CLI_NAMES
    )
    bit_force = sp.bit_force
    w0 = sp.case.hook_load.maximum - bit_force  # the hook-load law's mean
    sigma = inputs.hook_load_sigma(args.sigma, w0, "--sigma")
    options = DynamicsOptions(
        dt=dt,
        t_end=t_end,
        method=args.method,
        nonlinear=args.nonlinear,
        kinematics=args.kinematics,
        top_drive=args.top_drive,
    )

    from drillopt.uq.executors import WorkerLost, interrupt_status
    from drillopt.uq.inputs import case_inputs, merged_inputs
    from drillopt.uq.montecarlo import MonteCarloStudy, StudyInterrupted, run_montecarlo

    declared = case_inputs(sp.case)
    if args.inputs:
        declared = merged_inputs(declared, read_inputs(args.inputs))

    try:
        study = MonteCarloStudy(
            sp.case,
            sigma=sigma,
            samples=args.samples,
            seed=args.seed,
            options=options,
            bit_force=bit_force,
            rotary_speed=rotary_speed,
            inlet_velocity=inlet_velocity,
            batch=args.batch,
            save_every=args.save_every,
            window=window,
            inputs=declared,
        )
    except ValueError as err:
        # name the command-line option of the field the study refused
        msg = str(err)
        for field, option in OPTION_OF.items():
            if msg.startswith(f"{field}: "):
                msg = f"{option}: " + msg[len(field) + 2 :]
                break
        raise UnitError(msg) from err
    executor = args.executor
    if args.scheduler:
        executor = "dask"
    if not args.quiet:
        if sp.basis_moved:
            print(f"drillopt montecarlo: {moved_basis_text(case, sp.case)}", file=sys.stderr)
        law = study.hook_load_model()
        print(
            f"drillopt montecarlo: {args.samples} realisations of {t_end:g} s, hook-load law "
            f"W_0 ~ Beta("
            f"{law.alpha:.4g}, {law.beta:.4g}) on ]{law.w1 / 1e3:g}, {law.w2 / 1e3:g}[ kN, "
            f"mean {law.w0 / 1e3:g} kN, sigma {sigma / 1e3:g} kN; executor {executor}"
            + (f" at {args.scheduler}" if args.scheduler else f", {args.workers or 'all'} workers")
            + "; building and compiling...",
            file=sys.stderr,
            flush=True,
        )
        for u in declared:
            lo, hi = u.law.support
            print(
                f"drillopt montecarlo: uncertain {u.parameter}: {type(u.law).__name__} on "
                f"[{lo:.6g}, {hi:.6g}], mean {u.law.mean:.6g}, std {u.law.std:.6g} (SI)",
                file=sys.stderr,
            )
    start_done = 0
    if args.resume and args.store:
        from pathlib import Path

        if (Path(args.store) / "zarr.json").exists():
            import zarr

            start_done = int((zarr.open_group(args.store, mode="r")["status"][:] >= 0).sum())
    bar = progress(
        args.samples, "realisations", desc="Monte Carlo", initial=start_done, quiet=args.quiet
    )
    try:
        with bar:  # ends the bar's line before an error message, or on Ctrl-C
            res = run_montecarlo(
                study,
                args.store,
                executor=executor,
                workers=args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
                compiler=None if args.no_compile else "auto",
                progress=bar,
            )
    except StudyInterrupted as err:
        print(f"drillopt montecarlo: {err}", file=sys.stderr)
        return interrupt_status(err)
    except WorkerLost as err:
        print(f"drillopt montecarlo: error: {err}", file=sys.stderr)
        return 1
    except FileExistsError as err:
        print(f"drillopt montecarlo: error: {err}", file=sys.stderr)
        return 2
    report = res.summary()
    if args.plot_dir:
        report["plots"] = [str(p) for p in res.plot(args.plot_dir)]
    failed = res.done & ~res.ok
    if failed.any() and not args.quiet:
        print(
            f"drillopt montecarlo: {int(failed.sum())} realisations failed (status in the store)",
            file=sys.stderr,
        )
    report = one_key_per_quantity(json_clean(report))
    if args.json:
        print_output(json.dumps(report_in_units(report, args.units), indent=2, allow_nan=False))
    else:
        print_output(
            text_report(report, args.units)
            + (f"\nfigures written to {args.plot_dir}" if args.plot_dir else "")
        )
    return 0


def read_inputs(path: str) -> tuple:
    """The ``[[uncertain]]`` entries of a TOML file (a sensitivity study file, or a file of
    those entries alone), read into uncertain inputs (:mod:`drillopt.uq.inputs`)."""
    from drillopt.io.units import UnitError
    from drillopt.uq.gsa import read_toml
    from drillopt.uq.inputs import uncertain_inputs

    data = read_toml(path, "--inputs", "a TOML file with [[uncertain]] tables")
    entries = data.get("uncertain")
    if not isinstance(entries, list) or not entries:
        raise UnitError(f"--inputs: {path}: expected [[uncertain]] tables, found none")
    try:
        return uncertain_inputs(entries)
    except ValueError as err:
        raise UnitError(f"--inputs: {path}: {err}") from None


def add_parser(sub: Any) -> None:
    """Register ``montecarlo`` on the sub-parsers (what ``add_subparsers`` returned)."""
    s = sub.add_parser(
        "montecarlo",
        help="Monte Carlo study of the random weight-on-hook: envelopes, dispersions, store",
        description="N realisations of the stochastic reduced model with a maximum-entropy "
        "(Beta) hook load (docs/model.md sections 8-9), streamed to a Zarr store.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_case_arguments(s)
    s.add_argument("--samples", type=int, required=True, metavar="N", help="realisations")
    s.add_argument(
        "--sigma",
        required=True,
        metavar="VALUE",
        help="standard deviation of the hook load: a force ('5 kN', '1.1 klbf') or a share "
        "of the mean hook load ('0.5 %%', 'delta=0.005')",
    )
    s.add_argument("--seed", type=int, default=0, metavar="S", help="study seed (default 0)")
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
        "--inputs",
        metavar="FILE",
        help="other uncertain inputs: the [[uncertain]] tables of a TOML file (a sensitivity "
        "study file, say; docs/uncertainty.md), beside the case's own (a file's input replaces "
        "the case's of the same parameter); realisation k draws each from its own stream",
    )
    s.add_argument("--store", metavar="PATH", help="Zarr directory the results stream to")
    s.add_argument("--resume", action="store_true", help="continue the study in --store")
    add_setpoint_arguments(s, run="simulated time per run")
    add_model_arguments(s)
    s.add_argument("--batch", type=int, default=16, metavar="B", help="realisations per batch")
    s.add_argument(
        "--save-every", type=int, default=1, metavar="K", help="store every K-th step (default 1)"
    )
    s.add_argument(
        "--window",
        nargs=2,
        metavar=("T_A", "T_B"),
        help="window of the metrics and dispersions, s (default: the whole run)",
    )
    s.add_argument("--plot-dir", metavar="DIR", help="write the seed's figures (PNG) there")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    add_units_argument(s)
    s.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=cmd_montecarlo)
