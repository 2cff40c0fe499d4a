"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints.

The verbs mirror the API (``drillopt.modes``, ``drillopt.simulate``, ``drillopt.montecarlo``,
``drillopt.optimize``, ``drillopt.compare``); each lives in a module of this package. Values
with units are read with :func:`drillopt.io.units.parse_quantity` (``--wob '100 kN'``,
``--flow '500 gpm'``).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from drillopt.cli import compare, modes, montecarlo, optimize, simulate
from drillopt.cli.common import check_outputs
from drillopt.io.atomic import ResultNotWritten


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
        check_outputs(
            args
        )  # before any work: a result is not lost to a path that cannot be written
        return int(args.func(args))
    except ValueError as err:  # CaseError, UnitError and input errors: message, no traceback
        print(f"drillopt {args.command}: error: {err}", file=sys.stderr)
        return 2
    except ResultNotWritten as err:  # the work is done; where its result went is said
        print(f"drillopt {args.command}: error: {err}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader of stdout went away (``drillopt ... | head``): end quietly; stdout is
        # pointed at devnull so that the interpreter's last flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a writer cut off by its pipe


if __name__ == "__main__":
    sys.exit(main())
