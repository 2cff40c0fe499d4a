"""The verbs of a case: :func:`load_case` (a built-in name, a case file, a Case) and
:func:`modes` (``drillopt modes``)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from drillopt.io.case import Case

if TYPE_CHECKING:  # the stages are imported on use: ``import drillopt`` stays light
    from drillopt.reduced.model import ModelSummary


def load_case(case: str | os.PathLike[str] | Case = "ritto2009", *, refine: int = 1) -> Case:
    """A case: a built-in name (``"ritto2009"``), a TOML file, or a :class:`Case` as it is.

    The bounds of the hook-load law's support a case file leaves out are computed from the
    model (:mod:`drillopt.reduced.setpoint`): w_2 = its weight with the bit off bottom,
    w_1 = max(0, w_2 - f_c,cr), at the case's flow.

    Parameters
    ----------
    case : str, path or Case
        Built-in case name, path of a case file, or a case.
    refine : int
        Multiply every section's element count by this factor.

    Returns
    -------
    Case
    """
    from drillopt.io.casefile import load_case as load
    from drillopt.reduced.setpoint import support_defaults

    def defaults(c: Case) -> tuple[float, float]:  # on the mesh of the refined case
        return support_defaults(c.refined(refine) if refine != 1 else c)

    out = case if isinstance(case, Case) else load(case, hook_load_defaults=defaults)
    return out.refined(refine) if refine != 1 else out


def modes(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    refine: int = 1,
    euler_bernoulli: bool = False,
    plot: str | os.PathLike[str] | None = None,
) -> ModelSummary:
    """The model of a case: its modes, weights, hook load, pump pressure and f_c,cr
    (``drillopt modes``).

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`).
    refine : int
        Element-count factor.
    euler_bernoulli : bool
        Euler-Bernoulli bending instead of Timoshenko.
    plot : path, optional
        Write a PNG of the spectrum and the first mode shapes.

    Returns
    -------
    ModelSummary
        Plain data; ``.to_dict()`` is the JSON of ``drillopt modes --json``.
    """
    from drillopt.reduced.model import build_model, summarize
    from drillopt.reduced.setpoint import CASE_NAMES, check_setpoint

    c = load_case(case, refine=refine)
    check_setpoint(c, names=CASE_NAMES)  # the case's own setpoint, below f_c,cr at its flow
    model = build_model(c, shear=not euler_bernoulli)
    summary = summarize(model)
    if plot is not None:
        from drillopt.reduced.plots import plot_modes

        plot_modes(
            model.modes,
            model.reduced,
            plot,
            title=f"{c.name}: {summary.n_elements} elements, {summary.n_modes} modes",
        )
    return summary


__all__ = ["load_case", "modes"]
