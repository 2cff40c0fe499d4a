"""Fatigue of the string: rainflow counting, S-N curves and Miner's rule (docs/lateral.md).

A stress history (the bending stress at a point of the string, Pa) is reduced to cycles by
rainflow counting (ASTM E1049-85, "Standard Practices for Cycle Counting in Fatigue Analysis",
section 5.4.4; the maintained ``rainflow`` package implements it), each cycle (a full cycle
counts 1, a half cycle 1/2) of stress range S_i is charged 1 / N(S_i) of the life, and the
damage is Miner's sum D = sum_i n_i / N(S_i) (Miner 1945); D = 1 is failure.

The S-N curve is a two-slope Basquin curve N = a_1 S^-m_1 above the knee (N <= N_knee) and
N = a_2 S^-m_2 below it, S the stress range in MPa. The default is DNV-RP-C203 (2016), Table 2-1,
curve B1 in air: log10 a_1 = 15.117, m_1 = 4, log10 a_2 = 17.146, m_2 = 5, knee at 1e7 cycles
(S = 106.97 MPa), a curve for plain material with machined surfaces, as a drill-pipe body is;
connections are rated by the stress-concentration factor applied to the stresses
(:mod:`drillopt.lateral.stress`). No mean-stress correction (DNV-RP-C203 uses ranges only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rainflow

from drillopt.io.case import Fatigue

#: the default curve's numbers: a case's [fatigue] defaults (DNV-RP-C203 B1 in air)
_DEFAULT = Fatigue()


@dataclass(frozen=True)
class SNCurve:
    """A two-slope S-N curve N = a S^-m (S the stress range in MPa; module docstring).

    Attributes
    ----------
    log_a1, m1 : float
        log10 a_1 and m_1 of the branch above the knee (N <= ``n_knee``).
    log_a2, m2 : float
        log10 a_2 and m_2 of the branch below it.
    n_knee : float
        Cycles at the knee.
    name : str
        Where the curve comes from.
    """

    log_a1: float = _DEFAULT.log_a1
    m1: float = _DEFAULT.m1
    log_a2: float = _DEFAULT.log_a2
    m2: float = _DEFAULT.m2
    n_knee: float = _DEFAULT.knee_cycles
    name: str = _DEFAULT.curve

    def __post_init__(self) -> None:
        for field in ("log_a1", "m1", "log_a2", "m2", "n_knee"):
            v = getattr(self, field)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{field}: got {v!r}, expected a finite number > 0")

    @property
    def knee_range_pa(self) -> float:
        """The stress range at the knee (Pa): S with a_1 S^-m_1 = N_knee."""
        return 1e6 * 10 ** ((self.log_a1 - math.log10(self.n_knee)) / self.m1)

    def cycles(self, stress_range_pa: np.ndarray | float) -> np.ndarray:
        """N(S): cycles to failure at stress ranges S (Pa); inf at S = 0."""
        s = np.abs(np.asarray(stress_range_pa, float)) / 1e6
        with np.errstate(divide="ignore"):
            upper = 10**self.log_a1 * s ** (-self.m1)
            lower = 10**self.log_a2 * s ** (-self.m2)
        return np.where(s * 1e6 >= self.knee_range_pa, upper, lower)


def turning_points(signal: np.ndarray) -> np.ndarray:
    """The history without the samples inside strictly monotone runs: the same reversals.

    Sample i (not the first nor the last) is dropped when y[i-1] < y[i] < y[i+1] or
    y[i-1] > y[i] > y[i+1]: between two kept samples the history is then strictly monotone, so
    the sign changes of its slope, the reversals that rainflow counting reads (ASTM E1049-85
    section 5.4.4; ``rainflow.reversals``), and their values are those of the whole history.
    Plateaus are kept as they are. The counting of the shorter history gives the same cycles
    (tests/test_fatigue.py); it is done in NumPy, where the rainflow package walks the history
    sample by sample in Python (a 20 s run at 2 ms: 10 000 samples, of which a rotating
    bending stress has a few hundred turning points).

    Parameters
    ----------
    signal : numpy.ndarray
        (T,) a history.

    Returns
    -------
    numpy.ndarray
        The kept samples, in order (the first and the last always).
    """
    y = np.asarray(signal, float).ravel()
    if y.size < 3:
        return y.copy()
    d = np.diff(y)
    keep = np.ones(y.size, bool)
    keep[1:-1] = d[:-1] * d[1:] <= 0
    return y[keep]


def rainflow_cycles(signal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ranges, means and counts (1 or 0.5) of the rainflow cycles of a signal (ASTM E1049-85),
    counted on its :func:`turning_points`.

    Parameters
    ----------
    signal : numpy.ndarray
        (T,) a history, finite.

    Returns
    -------
    ranges, means, counts : numpy.ndarray
        One entry per cycle or half cycle.
    """
    y = np.asarray(signal, float).ravel()
    if not np.all(np.isfinite(y)):
        raise ValueError("signal: got values that are not finite, expected a finite history")
    cyc = list(rainflow.extract_cycles(turning_points(y)))
    if not cyc:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    arr = np.array([c[:3] for c in cyc], float)
    return arr[:, 0], arr[:, 1], arr[:, 2]


def miner_damage(signal: np.ndarray, curve: SNCurve | None = None, scf: float = 1.0) -> float:
    """Miner's damage D = sum n_i / N(k_t S_i) of a stress history (Pa; module docstring).

    Parameters
    ----------
    signal : numpy.ndarray
        (T,) stress history (Pa).
    curve : SNCurve, optional
        The S-N curve (default: DNV-RP-C203 B1 in air).
    scf : float
        Stress-concentration factor k_t >= 1 on the ranges.
    """
    if not (math.isfinite(scf) and scf >= 1.0):
        raise ValueError(f"scf: got {scf!r}, expected a stress-concentration factor >= 1")
    curve = SNCurve() if curve is None else curve
    ranges, _, counts = rainflow_cycles(signal)
    if ranges.size == 0:
        return 0.0
    return float(np.sum(counts / curve.cycles(scf * ranges)))


def damage_rate_per_hour(
    signal: np.ndarray, duration_s: float, curve: SNCurve | None = None, scf: float = 1.0
) -> float:
    """Miner's damage of a history of ``duration_s`` seconds, per hour of the same loading."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s: got {duration_s!r}, expected a duration > 0 s")
    return miner_damage(signal, curve, scf) * 3600.0 / duration_s


__all__ = [
    "SNCurve",
    "damage_rate_per_hour",
    "miner_damage",
    "rainflow_cycles",
    "turning_points",
]
