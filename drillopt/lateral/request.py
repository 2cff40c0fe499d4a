"""The Campbell diagram as ``drillopt campbell`` and :func:`drillopt.campbell` ask for it: the
inputs read with their units and checked, naming the option or argument they came from, then
the diagram at the setpoint they state (:func:`campbell_request`).

The command line and the API call the same function here; they differ only in the names of
their inputs in messages (:data:`API_NAMES`, :data:`CLI_NAMES`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral

import numpy as np

from drillopt.io.case import Case
from drillopt.io.inputs import QuantityLike, inlet_velocity
from drillopt.io.units import UnitError
from drillopt.lateral.diagram import CampbellDiagram, campbell, read_rpm
from drillopt.lateral.spectrum import TOPS
from drillopt.maps.grid import parse_range
from drillopt.reduced.setpoint import API_NAMES as SETPOINT_API_NAMES
from drillopt.reduced.setpoint import CLI_NAMES as SETPOINT_CLI_NAMES
from drillopt.reduced.setpoint import check_setpoint

#: the default grid of rotary speeds (rpm): 0 to 250 rpm every 5 rpm
DEFAULT_RPM = "0:250:51"
#: the default excitation orders: the mass unbalance (1x)
DEFAULT_ORDERS = "1"

#: the names of the inputs in messages: the API's arguments
API_NAMES = {
    **SETPOINT_API_NAMES,
    "rpm": "rpm",
    "orders": "orders",
    "top": "top",
    "max_frequency": "max_frequency",
}
#: ... and the command line's options
CLI_NAMES = {
    **SETPOINT_CLI_NAMES,
    "rpm": "--rpm",
    "orders": "--orders",
    "top": "--top",
    "max_frequency": "--max-frequency",
}


def read_orders(value: str | int | Sequence[int], name: str = "orders") -> tuple[int, ...]:
    """Excitation orders: text ``"1,3"``, one integer, or a sequence of integers; distinct
    integers >= 1 (1 for the mass unbalance, the bit's number of blades or cones).

    Parameters
    ----------
    value : str, int or sequence of int
        The orders.
    name : str
        The option or argument to name in messages (``"--orders"``).

    Returns
    -------
    tuple of int

    Raises
    ------
    UnitError
        Naming ``name``, the value and what was expected.
    """
    vals: tuple = ()
    if isinstance(value, str):
        try:
            vals = tuple(int(p.strip()) for p in value.split(","))
        except ValueError:
            vals = ()
    elif isinstance(value, Integral) and not isinstance(value, bool):
        vals = (int(value),)
    elif isinstance(value, (Sequence, np.ndarray)):
        vals = tuple(value)
    bad = (
        not vals
        or any(isinstance(k, bool) or not isinstance(k, Integral) or k < 1 for k in vals)
        or len(set(vals)) != len(vals)
    )
    if bad:
        how = "separated by commas" if isinstance(value, str) else "(text '1,3', or a sequence)"
        raise UnitError(
            f"{name}: got {value!r}, expected distinct integers >= 1 {how} (1 for the mass "
            "unbalance, the bit's number of blades or cones), for example '1,3'"
        )
    return tuple(int(k) for k in vals)


def read_rpm_grid(
    value: str | QuantityLike | Sequence[QuantityLike] | np.ndarray, name: str = "rpm"
) -> tuple[float, ...]:
    """Rotary speeds (rpm) of a range ``"A:B:N"`` (``"0:250:51"``, ``"0:4 rev/s:41"``), one
    value, or a sequence of values: each >= 0 (a plain number is rpm), increasing.

    Raises
    ------
    UnitError
        Naming ``name``, the value and what was expected
        (:func:`drillopt.maps.grid.parse_range`).
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return parse_range(value, name, read_rpm, "", DEFAULT_RPM)


def read_max_frequency(value: QuantityLike | None, name: str = "max_frequency") -> float | None:
    """The highest frequency kept, Hz (> 0, finite; a plain number or text); None: the
    default of :func:`drillopt.lateral.diagram.campbell`."""
    if value is None:
        return None
    try:
        out = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        out = math.nan
    if not 0 < out < math.inf:
        raise UnitError(f"{name}: got {value!r}, expected a frequency > 0 in Hz, for example 15")
    return out


def campbell_request(
    case: Case,
    *,
    rpm: str | QuantityLike | Sequence[QuantityLike] | np.ndarray = DEFAULT_RPM,
    orders: str | int | Sequence[int] = DEFAULT_ORDERS,
    wob: QuantityLike | None = None,
    hook_load: QuantityLike | None = None,
    flow: QuantityLike | None = None,
    top: str = "held",
    max_frequency: QuantityLike | None = None,
    shear: bool = True,
    names: dict[str, str] = API_NAMES,
) -> CampbellDiagram:
    """The Campbell diagram of a case at a setpoint, from the inputs as given
    (:func:`drillopt.lateral.diagram.campbell`); every input is checked before anything is
    solved, the setpoint below f_c,cr at its flow as the other verbs check it
    (:func:`drillopt.reduced.setpoint.check_setpoint`).

    Parameters
    ----------
    case : Case
        The case; its bit force and flow are the defaults of the setpoint.
    rpm : str, quantity or sequence
        Rotary speeds: ``"A:B:N"``, one value or a sequence (:func:`read_rpm_grid`).
    orders : str, int or sequence of int
        Excitation orders (:func:`read_orders`).
    wob, hook_load : quantity, optional
        The bit force, or the model's hook load (f_c = W - hook load); at most one.
    flow : quantity, optional
        Flow rate or inlet velocity, with its unit.
    top : {"held", "free"}
        The top's torsion.
    max_frequency : float or str, optional
        Highest frequency kept, Hz (default: 1.25 times the highest excitation frequency).
    shear : bool
        Timoshenko (True) or Euler-Bernoulli (False) elements.
    names : dict
        The inputs' names in messages (:data:`API_NAMES` or :data:`CLI_NAMES`).

    Returns
    -------
    CampbellDiagram

    Raises
    ------
    UnitError
        On a bad input, naming it, the value and what was expected.
    """
    grid = read_rpm_grid(rpm, names["rpm"])
    ks = read_orders(orders, names["orders"])
    if top not in TOPS:
        raise UnitError(
            f"{names['top']}: got {top!r}, expected one of {', '.join(map(repr, TOPS))} (held "
            "as the top drive holds it, free as in the seed's modes)"
        )
    f_max = read_max_frequency(max_frequency, names["max_frequency"])
    if f_max is None and grid[-1] == 0.0:
        raise UnitError(
            f"{names['max_frequency']}: required when every rotary speed ({names['rpm']}) is "
            "0 rpm, expected a frequency > 0 in Hz (the default range follows the highest "
            "excitation line)"
        )
    u_i = None if flow is None else inlet_velocity(flow, case, names["flow"])
    sp = check_setpoint(case, wob=wob, hook_load=hook_load, inlet_velocity=u_i, names=names)
    return campbell(
        case,
        grid,
        ks,
        sp.bit_force,
        sp.inlet_velocity,
        top=top,
        max_frequency_hz=f_max,
        shear=shear,
    )


__all__ = [
    "API_NAMES",
    "CLI_NAMES",
    "DEFAULT_ORDERS",
    "DEFAULT_RPM",
    "campbell_request",
    "read_max_frequency",
    "read_orders",
    "read_rpm_grid",
]
