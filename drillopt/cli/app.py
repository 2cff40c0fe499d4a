"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints.

The verbs mirror the API (``drillopt.modes``, ``drillopt.simulate``, ``drillopt.montecarlo``,
``drillopt.optimize``, ``drillopt.compare``); each lives in a module of this package. Values
with units are read with :func:`drillopt.io.units.parse_quantity` (``--wob '100 kN'``,
``--flow '500 gpm'``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Sequence

from drillopt.cli import (
    campbell,
    compare,
    map,
    modes,
    montecarlo,
    optimize,
    sensitivity,
    simulate,
)
from drillopt.cli.common import check_outputs
from drillopt.io.atomic import ResultNotWritten


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``drillopt`` console script."""
    from drillopt import __version__

    p = argparse.ArgumentParser(prog="drillopt", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"drillopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for verb in (modes, simulate, montecarlo, map, optimize, compare, campbell, sensitivity):
        verb.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drillopt`` console script; the exit status.

    Besides each verb's own: 2 on bad input (one line, no traceback), 1 when a finished
    result could not be written, 130 on a Ctrl-C that comes before a verb handles stops itself
    (one line), 141 when the reader of stdout went away (nothing on stderr).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "refine", 1) < 1:
        parser.error(f"--refine: got {args.refine}, expected an integer >= 1")
    try:
        # the outputs checked before any work: a result is not lost to a path that cannot be
        # written
        check_outputs(args)
        code = int(args.func(args))
        # what a verb printed without flushing fails here, not at the interpreter's exit
        sys.stdout.flush()
        return code
    except KeyboardInterrupt as err:  # a signal before a verb installs its handlers
        # (what drillopt.uq.executors.interrupt_status says, without importing the dynamics)
        signum = int(getattr(err, "signum", signal.SIGINT))
        print(
            f"drillopt {args.command}: interrupted by {signal.Signals(signum).name}",
            file=sys.stderr,
        )
        return 128 + signum
    except ValueError as err:  # CaseError, UnitError and input errors: message, no traceback
        print(f"drillopt {args.command}: error: {err}", file=sys.stderr)
        return 2
    except ResultNotWritten as err:  # the work is done; where its result went is said
        print(f"drillopt {args.command}: error: {err}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader of stdout went away (``drillopt ... | head``): end quietly; stdout is
        # pointed at devnull so that the interpreter's last flush does not fail again
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        return 141  # 128 + SIGPIPE, as a shell reports a writer cut off by its pipe


if __name__ == "__main__":
    sys.exit(main())
