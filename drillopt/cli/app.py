"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints.

The verbs mirror the API (``drillopt.modes``, ``drillopt.simulate``, ``drillopt.montecarlo``,
``drillopt.optimize``, ``drillopt.compare``); each lives in a module of this package. Values
with units are read with :func:`drillopt.io.units.parse_quantity` (``--wob '100 kN'``,
``--flow '500 gpm'``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from drillopt.cli import compare, modes, montecarlo, optimize, simulate


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``drillopt`` console script."""
    p = argparse.ArgumentParser(prog="drillopt", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for verb in (modes, simulate, montecarlo, optimize, compare):
        verb.add_parser(sub)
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
