"""Sobol' global sensitivity indices of a model's outputs to its uncertain inputs, with SALib.

The inputs are independent, each with a maximum-entropy law (:mod:`drillopt.uq.maxent`). The
design is Saltelli's cross-sampling of two scrambled Sobol' matrices A and B on the unit cube
(``SALib.sample.sobol.sample``, ``calc_second_order=False``), mapped to the inputs through
each law's quantile. The estimators are SALib's (``SALib.analyze.sobol.analyze``): the first
order index of Saltelli et al. (2010, Comput. Phys. Commun. 181, 259, their table 2 (b)) and
the total index of Jansen (1999, Comput. Phys. Commun. 117, 35; Saltelli et al. 2010 table 2
(f)), both divided by the variance of the A and B outputs. The confidence intervals are SALib's
bootstrap over the base points, with a normal approximation. See docs/uncertainty.md, "Global
sensitivity: Sobol indices".

Figures: :mod:`drillopt.uq.sobolplots`. A polynomial-chaos surrogate giving the same indices:
:mod:`drillopt.uq.pce`.
"""

from __future__ import annotations

import json
import numbers
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

__all__ = [
    "ESTIMATOR",
    "INDEX_KEYS",
    "MIN_BLOCKS",
    "UNIT_EPS",
    "SobolDesign",
    "SobolResult",
    "check_laws",
    "map_unit",
    "sobol_design",
    "sobol_indices",
]

#: Unit points are clipped to [UNIT_EPS, 1 - UNIT_EPS] before a law's quantile, so that the
#: quantile of an unbounded law (a Gamma) stays finite. Far below the 2**-30 resolution of the
#: Sobol' points: only a point exactly at 0 or 1 moves.
UNIT_EPS = 1e-12

#: The fewest base points (blocks without a failed evaluation) :func:`sobol_indices` accepts.
MIN_BLOCKS = 8

#: The keys of one parameter's indices in :attr:`SobolResult.outputs`.
INDEX_KEYS = ("first", "first_ci", "total", "total_ci")

#: What :func:`sobol_indices` estimates, as recorded in :class:`SobolResult`.
ESTIMATOR = (
    "SALib.analyze.sobol: first order Saltelli et al. 2010, total order Jansen 1999, "
    "normalised by the variance of the A and B outputs; *_ci = half-width of the normal "
    "bootstrap interval (z(conf_level) x std of the bootstrap replicates over base points)"
)

_DOC = "docs/uncertainty.md, 'Global sensitivity: Sobol indices'"


def _int(label: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{label}: got {value!r}, expected an integer >= {low} ({_DOC})")
    return int(value)


def _power_of_two(label: str, value: Any, low: int) -> int:
    ok = not isinstance(value, bool) and isinstance(value, numbers.Integral)
    if not (ok and value >= low and value & (value - 1) == 0):
        raise ValueError(
            f"{label}: got {value!r}, expected a power of two >= {low} (the number N of base "
            f"points; the design has N (D + 2) rows; {_DOC})"
        )
    return int(value)


def check_laws(laws: Mapping[str, Any]) -> tuple[tuple[str, ...], dict[str, dict[str, Any]]]:
    """The parameter names and the laws as dicts (``to_dict``), checked.

    Parameters
    ----------
    laws : mapping of str to law
        Parameter name -> law with ``quantile`` and ``to_dict`` (a
        :data:`~drillopt.uq.maxent.MaxEntLaw`, or a :class:`~drillopt.uq.laws.HookLoadBeta`).

    Returns
    -------
    names : tuple of str
        In the mapping's order: the columns of the designs.
    dicts : dict of str to dict
        ``law.to_dict()`` by name, reloadable with :func:`~drillopt.uq.maxent.law_from_dict`.

    Raises
    ------
    ValueError
        If ``laws`` is not a non-empty mapping of non-empty names to laws.
    """
    if not isinstance(laws, Mapping) or not laws:
        raise ValueError(
            f"laws: got {laws!r}, expected a non-empty mapping of parameter name -> law "
            f"(D >= 1; drillopt.uq.maxent_law)"
        )
    for name, law in laws.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"laws: got the name {name!r}, expected a non-empty string")
        if not (
            callable(getattr(law, "quantile", None)) and callable(getattr(law, "to_dict", None))
        ):
            raise ValueError(
                f"laws[{name!r}]: got {type(law).__name__} {law!r}, expected a law with "
                f"quantile and to_dict (drillopt.uq.maxent_law)"
            )
    return tuple(laws), {name: law.to_dict() for name, law in laws.items()}


def map_unit(laws: Mapping[str, Any], unit: np.ndarray) -> np.ndarray:
    """Unit-cube points mapped to the inputs: column j through the j-th law's quantile.

    The points are clipped to [:data:`UNIT_EPS`, 1 - :data:`UNIT_EPS`] first, so an unbounded
    law (a Gamma) gives finite values.

    Parameters
    ----------
    laws : mapping of str to law
        As for :func:`check_laws`; the order of the columns.
    unit : array (n, D)
        Points in [0, 1]^D.

    Returns
    -------
    numpy.ndarray (n, D)
    """
    names, _ = check_laws(laws)
    u = np.asarray(unit, dtype=float)
    if u.ndim != 2 or u.shape[1] != len(names) or not np.all((u >= 0.0) & (u <= 1.0)):
        raise ValueError(
            f"unit: got an array of shape {u.shape}, expected (n, {len(names)}) points in [0, 1]"
        )
    u = np.clip(u, UNIT_EPS, 1.0 - UNIT_EPS)
    return np.column_stack(
        [np.asarray(laws[n].quantile(u[:, j]), float) for j, n in enumerate(names)]
    )


@dataclass(frozen=True, eq=False)
class SobolDesign:
    """Saltelli's design for first and total Sobol' indices: plain data.

    Base point i (i = 0..N-1) owns the block of D + 2 rows i (D + 2) .. (i + 1)(D + 2) - 1,
    in SALib's order: A_i, then A_i with column j taken from B_i (j = 1..D), then B_i. The
    first n blocks of a design are the design of n base points of the same seed
    (:meth:`prefix`): the scrambled Sobol' sequence does not depend on its length. Designs
    compare by identity (they hold arrays).

    Attributes
    ----------
    names : tuple of str
        The D parameters, the columns.
    laws : dict of str to dict
        Each parameter's law, ``to_dict()`` (:func:`~drillopt.uq.maxent.law_from_dict` reloads
        it; :meth:`law_objects`).
    samples : int
        N, the number of base points (a power of two).
    seed : int
        Seed of the scrambling.
    unit : numpy.ndarray (N (D + 2), D)
        The points on the unit cube (read-only).
    points : numpy.ndarray (N (D + 2), D)
        The same through each law's quantile, after clipping to [UNIT_EPS, 1 - UNIT_EPS]: the
        physical values at which to run the model (read-only).
    """

    names: tuple[str, ...]
    laws: dict[str, dict[str, Any]]
    samples: int
    seed: int
    unit: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        shape = (self.samples * (len(self.names) + 2), len(self.names))
        for f in ("unit", "points"):
            a = np.array(getattr(self, f), dtype=float)
            if a.shape != shape:
                raise ValueError(f"{f}: got shape {a.shape}, expected {shape}")
            a.flags.writeable = False
            object.__setattr__(self, f, a)

    @property
    def dimension(self) -> int:
        """D, the number of parameters."""
        return len(self.names)

    @property
    def block(self) -> int:
        """D + 2, the rows (model evaluations) of one base point."""
        return len(self.names) + 2

    @property
    def evaluations(self) -> int:
        """N (D + 2), the model evaluations of the design."""
        return self.samples * self.block

    def law_objects(self) -> dict[str, Any]:
        """The laws, reloaded from :attr:`laws` by :func:`~drillopt.uq.maxent.law_from_dict`."""
        from drillopt.uq.maxent import law_from_dict

        return {name: law_from_dict(d) for name, d in self.laws.items()}

    def inputs(self) -> dict[str, np.ndarray]:
        """The physical points by parameter name: ``{name: points[:, j]}``."""
        return {name: self.points[:, j] for j, name in enumerate(self.names)}

    def prefix(self, n: int) -> SobolDesign:
        """The design of the first n base points (the first n (D + 2) rows).

        Parameters
        ----------
        n : int
            A power of two, 1 <= n <= :attr:`samples`.
        """
        n = _power_of_two("n", n, 1)
        if n > self.samples:
            raise ValueError(f"n: got {n}, expected <= samples = {self.samples}")
        rows = n * self.block
        return SobolDesign(
            self.names, dict(self.laws), n, self.seed, self.unit[:rows], self.points[:rows]
        )


def sobol_design(laws: Mapping[str, Any], samples: int, seed: int) -> SobolDesign:
    """Saltelli's design on the laws: ``SALib.sample.sobol.sample`` on the unit cube, mapped
    through each law's quantile.

    The unit points are clipped to [:data:`UNIT_EPS`, 1 - :data:`UNIT_EPS`] before the
    quantile, so unbounded laws (a Gamma) stay finite (:attr:`SobolDesign.unit` itself is not
    clipped).

    Parameters
    ----------
    laws : mapping of str to law
        Parameter name -> law (``drillopt.uq.maxent_law``); D = len(laws) >= 1, in this order.
    samples : int
        N, the number of base points: a power of two >= :data:`MIN_BLOCKS` (the balance of the
        Sobol' sequence).
    seed : int
        >= 0, seeds the scrambling (``scramble=True``).

    Returns
    -------
    SobolDesign
        N (D + 2) rows (``calc_second_order=False``).

    Raises
    ------
    ValueError
        Naming the field and the value: no laws, N not a power of two >= 8, a negative seed.
    """
    names, dicts = check_laws(laws)
    n = _power_of_two("samples", samples, MIN_BLOCKS)
    seed = _int("seed", seed, 0)
    from SALib.sample import sobol as salib_sample

    problem = {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}
    unit = salib_sample.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)
    return SobolDesign(names, dicts, n, seed, unit, map_unit(laws, unit))


@dataclass(frozen=True)
class SobolResult:
    """First and total Sobol' indices with confidence intervals: plain data.

    Attributes
    ----------
    names : tuple of str
        The parameters.
    outputs : dict
        ``{output: {parameter: {"first", "first_ci", "total", "total_ci"}}}``; ``*_ci`` is the
        half-width of the confidence interval at :attr:`conf_level`: the index lies in
        ``first +- first_ci`` (``total +- total_ci``) with that confidence.
    samples : int
        Model evaluations of the design, N (D + 2) (the dropped blocks included).
    base_samples : int
        N, the base points.
    seed : int
        The design's seed.
    bootstrap_seed : int
        Seed of the bootstrap of the intervals.
    conf_level : float
        Confidence level of the intervals.
    num_resamples : int
        Bootstrap replicates.
    dropped_blocks : dict of str to int
        Per output, the base points dropped because an evaluation of their block was not finite.
    convergence : dict
        Per output, the indices on the nested prefixes of the design:
        ``{"base_samples": [n, ...], "kept_blocks": [...], "indices": {parameter: {key:
        [...]}}}`` with the keys of :data:`INDEX_KEYS`. The last entry (n = N) is ``outputs``.
    wall_time_s : float
        Time of the analysis (not of the model runs; ``dataclasses.replace`` it to record
        those).
    laws : dict
        Each parameter's law, ``to_dict()``.
    estimator : str
        What was estimated (:data:`ESTIMATOR`).
    """

    names: tuple[str, ...]
    outputs: dict[str, dict[str, dict[str, float]]]
    samples: int
    base_samples: int
    seed: int
    bootstrap_seed: int
    conf_level: float
    num_resamples: int
    dropped_blocks: dict[str, int]
    convergence: dict[str, dict[str, Any]]
    wall_time_s: float
    laws: dict[str, dict[str, Any]] = field(default_factory=dict)
    estimator: str = ESTIMATOR

    def ranking(self, output: str) -> list[str]:
        """The parameters by decreasing total index of ``output`` (ties in :attr:`names` order)."""
        if output not in self.outputs:
            raise ValueError(f"output: got {output!r}, expected one of {sorted(self.outputs)}")
        return sorted(self.names, key=lambda p: -self.outputs[output][p]["total"])

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: ``{"outputs": {OUTPUT: {PARAM: {"first", "first_ci", "total",
        "total_ci"}}}, "samples", "wall_time_s", ...}`` with the other attributes."""
        return json.loads(self.to_json())

    def to_json(self, indent: int | None = 1) -> str:
        """:meth:`to_dict` as JSON text (floats written exactly)."""
        return json.dumps(
            asdict(self) | {"names": list(self.names)}, indent=indent, allow_nan=False
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SobolResult:
        """The result stored by :meth:`to_dict` (or ``json.loads`` of :meth:`to_json`), exactly."""
        if not isinstance(data, Mapping):
            raise ValueError(f"data: got {type(data).__name__}, expected a mapping")
        d = json.loads(json.dumps(data))
        missing = [f.name for f in fields(cls) if f.name not in d]
        if missing:
            raise ValueError(f"{missing[0]}: missing, expected the keys of SobolResult.to_dict")
        kwargs = {f.name: d[f.name] for f in fields(cls)} | {"names": tuple(d["names"])}
        keys = set(INDEX_KEYS)
        for o, idx in kwargs["outputs"].items():
            if set(idx) != set(kwargs["names"]) or any(set(v) != keys for v in idx.values()):
                raise ValueError(
                    f"outputs[{o!r}]: got {idx!r}, expected the keys {list(INDEX_KEYS)} for each "
                    f"of the parameters {list(kwargs['names'])}"
                )
        return cls(**kwargs)


def _analyze(
    names: tuple[str, ...], y: np.ndarray, conf_level: float, num_resamples: int, seed: int
) -> dict[str, dict[str, float]]:
    """SALib's first and total indices of the outputs ``y`` (n blocks of D + 2), as floats."""
    from SALib.analyze import sobol as salib_analyze

    d = len(names)
    problem = {"num_vars": d, "names": list(names), "bounds": [[0.0, 1.0]] * d}
    # SALib seeds the bootstrap only when ``seed`` is truthy: 0 would draw from the global RNG
    s = salib_analyze.analyze(
        problem,
        y,
        calc_second_order=False,
        num_resamples=num_resamples,
        conf_level=conf_level,
        seed=seed + 1,
    )
    keys = dict(zip(INDEX_KEYS, ("S1", "S1_conf", "ST", "ST_conf"), strict=True))
    return {p: {k: float(s[v][j]) for k, v in keys.items()} for j, p in enumerate(names)}


def _kept(blocks: np.ndarray) -> np.ndarray:
    """The blocks (rows) whose evaluations are all finite, flattened back to outputs."""
    return blocks[np.all(np.isfinite(blocks), axis=1)].ravel()


def sobol_indices(
    design: SobolDesign,
    outputs: Mapping[str, Any],
    conf_level: float = 0.95,
    seed: int | None = None,
    num_resamples: int = 100,
) -> SobolResult:
    """First and total Sobol' indices of each output, with confidence intervals (SALib).

    For each output, ``SALib.analyze.sobol.analyze`` (``calc_second_order=False``) gives the
    first order index (Saltelli et al. 2010) and the total index (Jansen 1999), and their
    confidence intervals at ``conf_level``: z x the standard deviation of ``num_resamples``
    bootstrap replicates over the base points (z the normal quantile of (1 + conf_level)/2).
    With the Sobol' points the true error is usually well inside the interval.

    A failed realisation gives a NaN (any non-finite value counts): every base-point block with
    a non-finite value of an output is dropped for that output, and the indices are estimated
    on the remaining blocks. This is unbiased only if the failures do not depend on the inputs.

    The convergence is the same estimate on the nested prefixes of N/16, N/8, N/4, N/2 and N
    base points (those with at least :data:`MIN_BLOCKS` blocks left), with the same bootstrap
    seed.

    Parameters
    ----------
    design : SobolDesign
        The design the model was run on (:func:`sobol_design`).
    outputs : mapping of str to array (N (D + 2),)
        Output name -> the model's values on ``design.points``, row by row.
    conf_level : float
        0 < conf_level < 1.
    seed : int, optional
        >= 0, seeds the bootstrap (SALib is given seed + 1, as it treats 0 as "unseeded");
        default the design's seed.
    num_resamples : int
        Bootstrap replicates, >= 2.

    Returns
    -------
    SobolResult

    Raises
    ------
    ValueError
        Naming the field and the value: no outputs, an output of the wrong shape, fewer than
        :data:`MIN_BLOCKS` blocks without a NaN, a constant output, a bad conf_level, seed or
        num_resamples.
    """
    start = time.perf_counter()
    if not isinstance(design, SobolDesign):
        raise ValueError(f"design: got {type(design).__name__}, expected a SobolDesign")
    if not isinstance(outputs, Mapping) or not outputs:
        raise ValueError(f"outputs: got {outputs!r}, expected a mapping of name -> values")
    real = not isinstance(conf_level, bool) and isinstance(conf_level, numbers.Real)
    if not (real and 0.0 < conf_level < 1.0):
        raise ValueError(f"conf_level: got {conf_level!r}, expected 0 < conf_level < 1")
    seed = design.seed if seed is None else _int("seed", seed, 0)
    num_resamples = _int("num_resamples", num_resamples, 2)
    blocks = {}
    for name, values in outputs.items():
        if not isinstance(name, str):
            raise ValueError(f"outputs: got the name {name!r}, expected a string")
        try:
            y = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"outputs[{name!r}]: got {values!r}, expected real numbers") from None
        if y.shape != (design.evaluations,):
            raise ValueError(
                f"outputs[{name!r}]: got shape {y.shape}, expected ({design.evaluations},): one "
                f"value per row of the design (N (D + 2) = {design.samples} x {design.block})"
            )
        blocks[name] = y.reshape(design.samples, design.block)
        kept = _kept(blocks[name])
        if kept.size < MIN_BLOCKS * design.block:
            raise ValueError(
                f"outputs[{name!r}]: got {kept.size // design.block} base points without a NaN "
                f"of {design.samples}, expected at least {MIN_BLOCKS} (a block of D + 2 = "
                f"{design.block} evaluations is dropped when one is not finite; {_DOC})"
            )
        if np.ptp(kept) == 0.0:
            raise ValueError(
                f"outputs[{name!r}]: got the constant {float(kept[0])!r}, expected a varying "
                "output (the indices of a constant are undefined)"
            )
    result: dict[str, dict[str, dict[str, float]]] = {}
    dropped: dict[str, int] = {}
    convergence: dict[str, dict[str, Any]] = {}
    levels = [design.samples // k for k in (16, 8, 4, 2, 1) if design.samples // k >= MIN_BLOCKS]
    for name, b in blocks.items():
        curve: dict[str, Any] = {
            "base_samples": [],
            "kept_blocks": [],
            "indices": {p: {k: [] for k in INDEX_KEYS} for p in design.names},
        }
        for n in levels:
            kept = _kept(b[:n])
            if kept.size < MIN_BLOCKS * design.block or np.ptp(kept) == 0.0:
                continue
            idx = _analyze(design.names, kept, conf_level, num_resamples, seed)
            curve["base_samples"].append(n)
            curve["kept_blocks"].append(kept.size // design.block)
            for p in design.names:
                for k in INDEX_KEYS:
                    curve["indices"][p][k].append(idx[p][k])
        result[name] = idx  # n = N comes last and is never skipped (checked above)
        dropped[name] = design.samples - curve["kept_blocks"][-1]
        convergence[name] = curve
    return SobolResult(
        names=design.names,
        outputs=result,
        samples=design.evaluations,
        base_samples=design.samples,
        seed=design.seed,
        bootstrap_seed=seed,
        conf_level=float(conf_level),
        num_resamples=num_resamples,
        dropped_blocks=dropped,
        convergence=convergence,
        wall_time_s=time.perf_counter() - start,
        laws=dict(design.laws),
        estimator=ESTIMATOR,
    )
