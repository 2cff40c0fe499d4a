"""The lateral verb: :func:`campbell` (``drillopt campbell``), the natural frequencies of the
spinning string against rotary speed and its critical speeds (docs/lateral.md)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

from drillopt.api.cases import load_case
from drillopt.io.case import Case
from drillopt.io.inputs import QuantityLike

if TYPE_CHECKING:  # the stages are imported on use: ``import drillopt`` stays light
    from drillopt.lateral.diagram import CampbellDiagram


def campbell(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    rpm: str | QuantityLike | Sequence[QuantityLike] = "0:250:51",
    orders: str | int | Sequence[int] = (1,),
    refine: int = 1,
    wob: QuantityLike | None = None,
    hook_load: QuantityLike | None = None,
    flow: QuantityLike | None = None,
    top: str = "held",
    max_frequency: QuantityLike | None = None,
    euler_bernoulli: bool = False,
    plot: str | os.PathLike[str] | None = None,
) -> CampbellDiagram:
    """The Campbell diagram of a case (``drillopt campbell``): the natural frequencies of the
    prestressed string spinning at each rotary speed (forward and backward whirl told apart),
    the excitation lines of the orders asked and the critical speeds where they cross a mode
    (docs/lateral.md).

    The command line runs the same function
    (:func:`drillopt.lateral.request.campbell_request`): ``diagram.to_dict()`` is the JSON of
    ``drillopt campbell --json`` with the same inputs.

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`drillopt.api.load_case`).
    rpm : str, quantity or sequence
        Rotary speeds: a range ``"A:B:N"`` (``"0:250:51"``; ``"0:4 rev/s:41"``), one value, or
        a sequence of values; a plain number is rpm; each >= 0, increasing.
    orders : str, int or sequence of int
        Excitation orders, lines at k rpm / 60 Hz: ``"1,3"``, ``3`` or ``(1, 3)``; 1 for the
        mass unbalance, the bit's number of blades or cones; distinct integers >= 1.
    refine : int
        Multiply every section's element count by this factor.
    wob, hook_load : quantity, optional
        The bit force f_c (``"100 kN"``), or the model's hook load (f_c = W - hook load); at
        most one; default: the case's. A bit force at or above f_c,cr at the flow is refused.
    flow : quantity, optional
        Flow rate (``"500 gpm"``) or inlet velocity (``"1.5 m/s"``), with its unit.
    top : {"held", "free"}
        The top's torsion: held as the top drive holds it, or free as in the seed's modes.
    max_frequency : float or str, optional
        Highest frequency kept, Hz (default 1.25 times the highest excitation frequency).
    euler_bernoulli : bool
        Euler-Bernoulli bending instead of Timoshenko.
    plot : path, optional
        Write a PNG of the diagram.

    Returns
    -------
    CampbellDiagram
        Plain data (it pickles): ``.to_dict()`` ``{"rpm", "modes", "critical_speeds",
        "at_rest"}``, ``.curves()``, ``.plot(path)``.

    Raises
    ------
    UnitError
        On a bad input (a ValueError naming the argument, the value and what was expected).
    CaseError
        For an unknown case or an invalid case file.
    """
    from drillopt.lateral.request import API_NAMES, campbell_request

    diagram = campbell_request(
        load_case(case, refine=refine),
        rpm=rpm,
        orders=orders,
        wob=wob,
        hook_load=hook_load,
        flow=flow,
        top=top,
        max_frequency=max_frequency,
        shear=not euler_bernoulli,
        names=API_NAMES,
    )
    if plot is not None:
        diagram.plot(plot)
    return diagram


__all__ = ["campbell"]
