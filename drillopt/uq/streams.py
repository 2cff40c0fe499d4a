"""Random streams of a study's realisations.

A realisation k of a study drawn with seed s uses the generator :func:`realisation_rng` ``(s, k)``,
whose first draw is that realisation's hook load
(:meth:`drillopt.uq.laws.HookLoadBeta.sample_realisations`); the value therefore does not depend
on which batch or worker computes realisation k.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

__all__ = ["nonneg_int", "realisation_rng"]


def realisation_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of realisation ``index`` of a study seeded with ``seed``.

    ``np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))``: the streams of
    different indices are independent, and realisation k gets the same stream whatever batch or
    worker computes it. The first draw of the stream is the realisation's hook load
    (:meth:`drillopt.uq.laws.HookLoadBeta.sample_realisations`).

    Parameters
    ----------
    seed : int
        Study seed, >= 0.
    index : int
        Realisation index k, >= 0.

    Returns
    -------
    numpy.random.Generator
    """
    seed = nonneg_int("seed", seed)
    index = nonneg_int("index", index)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def nonneg_int(name: str, value: Any) -> int:
    """``value`` as an int, refused (TypeError naming ``name``) unless an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise TypeError(f"{name}: got {value!r}, expected an integer >= 0")
    return int(value)
