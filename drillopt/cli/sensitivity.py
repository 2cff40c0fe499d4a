"""``drillopt sensitivity``: Sobol indices of drilling outputs over uncertain inputs."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from drillopt.cli.common import print_output, progress
from drillopt.io.jsondata import json_clean

EPILOG = """\
examples:
  drillopt sensitivity studies/what_matters.toml --samples 64 --json
  drillopt sensitivity studies/what_matters.toml --store wm.zarr --plot-dir figs
  drillopt sensitivity studies/what_matters.toml --store wm.zarr --resume

The study file names the case, the setpoint, the run, the hook load's sigma and the other
uncertain inputs ([[uncertain]] tables: parameter, support, mean, std or cv; docs/uncertainty.md).
The Saltelli design of N base points takes N (D + 2) runs of D inputs; they stream to --store
batch by batch, and the same command with --resume computes only what is missing. SIGINT
(Ctrl-C) and SIGTERM keep the finished batches (exit status 130, 143).
"""


def text_report(d: dict[str, Any]) -> str:
    """The indices as a table per output, the inputs ranked by their total index."""
    lines = [
        f"Sobol indices of study {d['study']['name']!r}: {d['samples']} runs "
        f"({d['failed_runs']} failed), confidence intervals at "
        f"{100 * d.get('conf_level', 0.95):g} % (half-widths)",
        "",
    ]
    for out, table in d["outputs"].items():
        lines.append(f"{out}:")
        lines.append(f"  {'input':28s} {'first':>8s} {'+-':>7s} {'total':>8s} {'+-':>7s}")
        rank = sorted(table, key=lambda k: -table[k]["total"])
        for name in rank:
            v = table[name]
            lines.append(
                f"  {name:28s} {v['first']:8.3f} {v['first_ci']:7.3f} {v['total']:8.3f} "
                f"{v['total_ci']:7.3f}"
            )
        lines.append("")
    for out, val in d["constant_outputs"].items():
        lines.append(f"{out}: the same in every run ({val:g}): no indices")
    lines.append(f"wall time {d['wall_time_s']:.1f} s")
    return "\n".join(lines)


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """Run ``drillopt sensitivity``; the exit status (0; 2 bad input; 130/143 on a signal)."""
    from drillopt.uq.executors import interrupt_status, signal_name, stop_on_signals

    with stop_on_signals(stop_tracker=True):
        try:
            return _sensitivity(args)
        except KeyboardInterrupt as err:
            print(
                f"drillopt sensitivity: interrupted by {signal_name(getattr(err, 'signum', 2))}",
                file=sys.stderr,
            )
            return interrupt_status(err)


def _sensitivity(args: argparse.Namespace) -> int:
    import dataclasses

    from drillopt.io import inputs
    from drillopt.io.units import UnitError
    from drillopt.uq.gsa import load_sensitivity_study, run_sensitivity

    study = load_sensitivity_study(args.study)
    if args.samples is not None:
        try:
            study = dataclasses.replace(study, samples=args.samples)
        except ValueError as err:
            raise UnitError(f"--samples: {err}") from None
    inputs.workers(args.workers, "--workers")
    if args.resume and not args.store:
        raise UnitError("--resume: got no --store, expected the store of the study to resume")
    from drillopt.uq.executors import WorkerLost, interrupt_status
    from drillopt.uq.sobol import check_laws
    from drillopt.uq.study import StudyInterrupted

    laws = study.laws()
    check_laws(laws)
    runs = study.samples * (len(laws) + 2)
    if study.samples < 8 or study.samples & (study.samples - 1):
        raise UnitError(f"--samples: got {study.samples}, expected a power of two >= 8")
    if not args.quiet:
        print(
            f"drillopt sensitivity: {len(laws)} inputs ({', '.join(laws)}), N = "
            f"{study.samples}: {runs} runs of {study.options.t_end:g} s; building and compiling...",
            file=sys.stderr,
            flush=True,
        )
    bar = progress(runs, "runs", desc="sensitivity", quiet=args.quiet)
    try:
        with bar:
            res = run_sensitivity(
                study,
                args.store,
                executor=args.executor,
                workers=args.workers,
                resume=args.resume,
                compiler=None if args.no_compile else "auto",
                progress=bar,
            )
    except StudyInterrupted as err:
        print(f"drillopt sensitivity: {err}", file=sys.stderr)
        return interrupt_status(err)
    except WorkerLost as err:
        print(f"drillopt sensitivity: error: {err}", file=sys.stderr)
        return 1
    except FileExistsError as err:
        print(f"drillopt sensitivity: error: {err}", file=sys.stderr)
        return 2
    report = res.to_dict()
    if args.plot_dir and res.indices is not None:
        from pathlib import Path

        from drillopt.uq.sobolplots import plot_convergence, plot_indices

        d = Path(args.plot_dir)
        d.mkdir(parents=True, exist_ok=True)
        report["plots"] = []
        for out in res.indices.outputs:
            for fn, stem in ((plot_indices, "indices"), (plot_convergence, "convergence")):
                path = d / f"{stem}_{out}.png"
                fn(res.indices, out, path)
                report["plots"].append(str(path))
    report = json_clean(report)
    if args.json:
        slim = {k: v for k, v in report.items() if k != "study"}
        slim["study"] = {"name": report["study"]["name"]}
        print_output(json.dumps(slim, indent=2, allow_nan=False))
    else:
        print_output(
            text_report(report) + (f"\nfigures written to {args.plot_dir}" if args.plot_dir else "")
        )
    return 0


def add_parser(sub: Any) -> None:
    """Register ``sensitivity`` on the sub-parsers."""
    s = sub.add_parser(
        "sensitivity",
        help="Sobol indices of ROP, stick-slip, WOB, torque and contact over uncertain inputs",
        description="Global sensitivity (first-order and total Sobol indices with confidence "
        "intervals, Saltelli's design) of the drilling outputs over the uncertain inputs of a "
        "study file (docs/uncertainty.md).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("study", metavar="STUDY", help="sensitivity study file (TOML)")
    s.add_argument(
        "--samples",
        type=int,
        metavar="N",
        help="base sample size N, a power of two >= 8 (default: the study file's)",
    )
    s.add_argument("--workers", type=int, metavar="K", help="local worker processes")
    s.add_argument(
        "--executor",
        choices=("serial", "processes", "dask"),
        default="processes",
        help="serial, local processes (default) or a Dask LocalCluster",
    )
    s.add_argument("--store", metavar="PATH", help="Zarr directory the runs stream to")
    s.add_argument("--resume", action="store_true", help="continue the study in --store")
    s.add_argument("--plot-dir", metavar="DIR", help="bar charts and convergence plots (PNG)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--no-compile", action="store_true", help="CasADi virtual machine")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=cmd_sensitivity)
