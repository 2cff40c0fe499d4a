"""The axes of an operating map: ranges ``A:B:N`` of weight-on-bit and rotary speed, read into SI.

A range is written ``A:B:N``: N >= 1 values from A to B (A <= B) evenly spaced, both ends
included. A and B are values as the other verbs read them (:mod:`drillopt.io.inputs`): for the
weight-on-bit a force (``"60 kN:100 kN:5"``; a plain number is N), for the rotary speed a plain
number in rpm or an angular speed (``"60:180:5"``, ``"1 rev/s:3 rev/s:5"``). A unit written once
after N applies to both ends (``"60:100:5 kN"``). A single value (``"100 kN"``) is a range of one.
A sequence of values (the Python API) is read value by value and must be increasing.

When both ends are plain numbers in the unit of the option (or share the unit written after N),
the values are spaced in that unit and each is read as the option reads a single value, so that
the cell at 120 rpm has the rotary speed of ``drillopt simulate --rpm 120``, bit for bit.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence

import numpy as np

from drillopt.io.inputs import QuantityLike, force, hook_load_sigma, rotary_speed
from drillopt.io.units import UnitError

__all__ = ["parse_range", "rpm_values", "sigma_force", "wob_values"]

#: a plain number (int, decimal, exponent)
_NUMBER = re.compile(r"^\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*$")


def _is_plain(text: str) -> bool:
    return bool(_NUMBER.match(text))


def parse_range(
    value: str | QuantityLike | Sequence[QuantityLike],
    name: str,
    reader: Callable[[QuantityLike, str], float],
    plain_unit: str,
    example: str,
) -> tuple[float, ...]:
    """The SI values of a range ``A:B:N``, a single value or a sequence of values.

    Parameters
    ----------
    value : str, quantity or sequence
        ``"A:B:N"``, ``"A:B:N UNIT"``, one value, or (API) a sequence of values.
    name : str
        The option or argument to name in error messages (``"--wob"``).
    reader : callable
        ``reader(value, name)`` reads one value into SI and checks it
        (:func:`drillopt.io.inputs.force`, :func:`drillopt.io.inputs.rotary_speed`).
    plain_unit : str
        What a plain number means for this option (``"N"``, ``"rpm"``): the unit in which the
        values between two plain ends are spaced.
    example : str
        A valid range, for the error messages.

    Returns
    -------
    tuple of float
        Increasing SI values.

    Raises
    ------
    UnitError
        Naming ``name``, the value and what was expected.
    """
    expected = f"expected A:B:N (N >= 1 values from A to B, A <= B), for example {example!r}"
    if not isinstance(value, str):
        if isinstance(value, Sequence):
            vals = tuple(reader(v, name) for v in value)
            if not vals:
                raise UnitError(f"{name}: got an empty list, expected at least one value")
            if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
                raise UnitError(f"{name}: got {list(value)!r}, expected increasing values")
            return vals
        return (reader(value, name),)
    parts = value.split(":")
    if len(parts) == 1:
        return (reader(value, name),)
    if len(parts) != 3:
        raise UnitError(f"{name}: got {value!r}, {expected}")
    a_text, b_text, n_text = (p.strip() for p in parts)
    n_words = n_text.split(None, 1)
    if not n_words:
        raise UnitError(f"{name}: got {value!r}, {expected}")
    unit = n_words[1].strip() if len(n_words) == 2 else None
    try:
        n = int(n_words[0])
    except ValueError:
        n = None
    if n is None or n < 1 or not re.fullmatch(r"[+]?\d+", n_words[0]):
        raise UnitError(
            f"{name}: got {value!r}, expected the number of values N after the second colon to "
            f"be an integer >= 1 (got {n_words[0]!r}); {expected}"
        )
    plain = _is_plain(a_text) and _is_plain(b_text)
    if unit is not None and not plain:
        raise UnitError(
            f"{name}: got {value!r}, expected the unit either after N for plain ends "
            f"('60:100:5 kN') or with each end ('60 kN:100 kN:5'), not both"
        )
    if plain:
        # spaced in the unit the ends are written in; each value read as a single one
        a, b = float(a_text), float(b_text)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise UnitError(f"{name}: got {value!r}, expected finite ends; {expected}")
        if a > b:
            raise UnitError(f"{name}: got {value!r}, expected A <= B; {expected}")
        if n == 1 and a != b:
            raise UnitError(f"{name}: got {value!r}, expected A = B for N = 1; {expected}")
        mags = np.linspace(a, b, n)
        suffix = f" {unit}" if unit is not None else (f" {plain_unit}" if plain_unit else "")
        vals = tuple(reader(f"{float(m)!r}{suffix}", name) for m in mags)
    else:
        lo, hi = reader(a_text, name), reader(b_text, name)
        if lo > hi:
            raise UnitError(f"{name}: got {value!r}, expected A <= B; {expected}")
        if n == 1 and lo != hi:
            raise UnitError(f"{name}: got {value!r}, expected A = B for N = 1; {expected}")
        vals = tuple(float(v) for v in np.linspace(lo, hi, n))
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise UnitError(f"{name}: got {value!r}, expected distinct values (A < B for N > 1)")
    return vals


def wob_values(value: str | QuantityLike | Sequence[QuantityLike], name: str = "wob"):
    """The bit forces f_c (N, >= 0) of a weight-on-bit range (:func:`parse_range`)."""
    return parse_range(value, name, lambda v, nm: force(v, nm, "100 kN"), "N", "60 kN:100 kN:5")


def rpm_values(value: str | QuantityLike | Sequence[QuantityLike], name: str = "rpm"):
    """The rotary speeds Omega (rad/s, > 0) of a rotary-speed range (:func:`parse_range`); a
    plain number is rpm."""
    return parse_range(value, name, rotary_speed, "", "60:180:5")


def sigma_force(value: QuantityLike, name: str = "sigma") -> float:
    """The hook load's standard deviation of a map (N, > 0): a force (``"5 kN"``) or N. A share
    of the mean hook load (``"0.5 %"``, ``"delta=0.005"``) is refused: the WOB rows of a map have
    different mean hook loads w_0 = w_2 - f_c."""
    if isinstance(value, str) and (value.strip().endswith("%") or "delta=" in value):
        raise UnitError(
            f"{name}: got {value!r}, expected a force ('5 kN'): a share of the mean hook load "
            "is not one value on a map, whose WOB rows have different mean hook loads"
        )
    return hook_load_sigma(value, float("nan"), name)
