"""``drillopt campbell``: natural frequencies against rotary speed and the critical speeds."""

from __future__ import annotations

import argparse
import json

from drillopt.cli.common import (
    add_case_arguments,
    add_units_argument,
    load_case_arg,
    print_output,
)

#: lateral modes at rest listed in the text output
LISTED_AT_REST = 10


def cmd_campbell(args: argparse.Namespace) -> int:
    """Run ``drillopt campbell`` (:func:`drillopt.lateral.request.campbell_request`, as
    :func:`drillopt.api.campbell` does); the exit status."""
    from drillopt.io.reportunits import TextUnits, report_in_units
    from drillopt.lateral.request import CLI_NAMES, campbell_request

    case = load_case_arg(args.case, args.refine)
    diagram = campbell_request(
        case,
        rpm=args.rpm,
        orders=args.orders,
        wob=args.wob,
        hook_load=args.hook_load,
        flow=args.flow,
        top=args.top,
        max_frequency=args.max_frequency,
        shear=not args.euler_bernoulli,
        names=CLI_NAMES,
    )
    if args.plot:
        diagram.plot(args.plot)
    if args.json:
        # rotary speeds in rpm and frequencies in Hz in both unit systems: the same JSON
        print_output(json.dumps(report_in_units(diagram.to_dict(), args.units), indent=2))
        return 0
    u = TextUnits(args.units)
    out = [
        f"case {diagram.case}: Campbell diagram at {len(diagram.rpm)} rotary speeds from "
        f"{diagram.rpm[0]:g} to {diagram.rpm[-1]:g} rpm, orders "
        + ", ".join(f"{k}x" for k in diagram.orders),
        f"setpoint: bit force {u(diagram.bit_force_n, 'force'):.4g} {u.unit('force')}, inlet "
        f"velocity {u(diagram.inlet_velocity_m_per_s, 'velocity'):.3g} {u.unit('velocity')}; "
        f"top torsion {diagram.top}; frequencies up to {diagram.max_frequency_hz:.4g} Hz",
        "",
        "modes at rest (Hz):",
    ]
    for top in ("held", "free"):
        rest = diagram.at_rest[top]
        for kind in ("torsional", "axial"):
            freqs = [m.frequency_hz for m in rest if m.type == kind][:5]
            out.append(
                f"  {kind + ',':<11} top {top + ':':<6} " + " ".join(f"{f:.4g}" for f in freqs)
            )
    lateral = [m.frequency_hz for m in diagram.at_rest["held"] if m.type == "lateral"][::2]
    out.append("  lateral (pairs): " + " ".join(f"{f:.4g}" for f in lateral[:LISTED_AT_REST]))
    out += [
        "",
        f"critical speeds ({len(diagram.critical_speeds)}):",
        f"{'rpm':>9}  {'order':>5}  {'mode':<28} {'frequency (Hz)':>14}",
    ]
    for c in diagram.critical_speeds:
        mode = f"{c.type} {c.whirl} {c.index}" if c.whirl else f"{c.type} {c.index}"
        out.append(f"{c.rpm:9.3f}  {c.order:>4}x  {mode:<28} {c.order * c.rpm / 60:14.4f}")
    if args.plot:
        out += ["", f"plot written to {args.plot}"]
    print_output("\n".join(out))
    return 0


def add_parser(sub) -> None:
    """Register ``campbell`` on the ``drillopt`` sub-parsers."""
    from drillopt.lateral.request import DEFAULT_ORDERS, DEFAULT_RPM
    from drillopt.lateral.spectrum import TOPS

    c = sub.add_parser(
        "campbell",
        help="natural frequencies against rotary speed (whirl), excitation lines, critical speeds",
    )
    add_case_arguments(c)
    c.add_argument(
        "--rpm",
        metavar="A:B:N",
        default=DEFAULT_RPM,
        help="rotary speeds: N values from A to B rpm (a plain number is rpm; '0:4 rev/s:41' "
        f"also reads) (default {DEFAULT_RPM})",
    )
    c.add_argument(
        "--orders",
        metavar="K,K",
        default=DEFAULT_ORDERS,
        help="excitation orders, lines at K rpm / 60 Hz: 1 for the mass unbalance, the bit's "
        f"number of blades or cones (default {DEFAULT_ORDERS})",
    )
    wob = c.add_mutually_exclusive_group()
    wob.add_argument(
        "--wob", metavar="VALUE", help="bit force f_c, a force ('100 kN') (default: the case's)"
    )
    wob.add_argument(
        "--hook-load",
        metavar="VALUE",
        help="the model's hook load, a force ('885 kN'): sets f_c = W - hook load (W: the "
        "model's weight with the bit off bottom at the flow)",
    )
    c.add_argument(
        "--flow",
        metavar="VALUE",
        help="flow rate ('500 gpm') or inlet velocity ('1.5 m/s') (default: the case's)",
    )
    c.add_argument(
        "--top",
        choices=TOPS,
        default="held",
        help="the top's torsion: held, as the top drive holds it, or free, as in the seed's "
        "modes (default held)",
    )
    c.add_argument(
        "--max-frequency",
        metavar="HZ",
        help="highest frequency kept, Hz (default 1.25 times the highest excitation frequency)",
    )
    c.add_argument(
        "--euler-bernoulli",
        action="store_true",
        help="Euler-Bernoulli bending instead of Timoshenko",
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    add_units_argument(c)
    c.add_argument("--plot", metavar="FILE", help="write a PNG of the Campbell diagram")
    c.set_defaults(func=cmd_campbell)
