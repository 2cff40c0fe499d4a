"""The verbs of a robust-setpoint study: :func:`load_study`, :func:`optimize` (``drillopt
optimize``) and :func:`compare` (``drillopt compare``)."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the stages are imported on use: ``import drillopt`` stays light
    from drillopt.optim.ipopt import SolveResult
    from drillopt.optim.study import Study


def load_study(study: str | os.PathLike[str] | Study) -> Study:
    """A robust-setpoint study: a study file (TOML), or a :class:`Study` as it is.

    The file format is described in ``docs/reference/study-file.md``.
    """
    from drillopt.optim.study import Study
    from drillopt.optim.studyfile import load_study as load

    return study if isinstance(study, Study) else load(study)


def optimize(
    study: str | os.PathLike[str] | Study,
    *,
    nominal: bool = False,
    solver: str = "ipopt",
    compile: bool = True,
    verbose: bool = False,
    workers: int | None = None,
) -> SolveResult:
    """The robust (or, with ``nominal=True``, the nominal) setpoint of a study
    (``drillopt optimize``): max E[ROP] under its limits (docs/optimization.md).

    Parameters
    ----------
    study : str, path or Study
        The study (see :func:`load_study`).
    nominal : bool
        W_0 = w_0 exactly (True), or the Beta hook load (False, the default).
    solver : {"ipopt", "scp", "cobyqa"}
        Ipopt through CasADi, or sequential convex programming with cvxpy.
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    verbose : bool
        Solver output.
    workers : int, optional
        More than 1: the scenarios of each evaluation on that many local processes (the same
        numbers as in this process).

    Returns
    -------
    SolveResult
        Plain data; ``.to_dict()`` is the JSON of ``drillopt optimize --json``.
    """
    from drillopt.optim.run import optimize as solve

    res, _ = solve(
        load_study(study),
        nominal=nominal,
        solver=solver,
        compiler="auto" if compile else None,
        verbose=verbose,
        workers=workers,
    )
    return res


def compare(
    study: str | os.PathLike[str] | Study,
    *,
    solver: str = "ipopt",
    workers: int | None = None,
    verify: bool = True,
    compile: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Nominal against robust setpoints (``drillopt compare``): both solved, evaluated on a
    fresh Monte Carlo set and checked on the verification grid (docs/optimization.md,
    "Verification of an optimum").

    Parameters
    ----------
    study : str, path or Study
        The study (see :func:`load_study`).
    solver : {"ipopt", "scp", "cobyqa"}
        The solver of both problems.
    workers : int, optional
        Worker processes of the Monte Carlo sets (default one per core) and, when more than
        1, of the optimiser's scenarios (default: in this process).
    verify : bool
        Run the verification grid.
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    log : callable, optional
        Called with progress messages.

    Returns
    -------
    dict
        Plain data: the JSON of ``drillopt compare --json``.
    """
    from drillopt.optim.run import compare as run

    return run(
        load_study(study),
        solver=solver,
        workers=workers,
        verify=verify,
        log=log,
        compiler="auto" if compile else None,
    )


__all__ = ["compare", "load_study", "optimize"]
