"""Statistics of Monte Carlo ensembles of time series, read block by block along time.

A study of N realisations stores each quantity ("rop", "bit_speed", "torque_on_bit",
"force_on_bit", ...) as a 2-D array of shape (N, T) sampled on a common time grid ``time`` (T,).
The array may be a NumPy array or any object with ``.shape`` and NumPy-style slicing
``arr[:, a:b]`` (a ``zarr.Array`` for instance) that is too large for memory: every function here
reads ``arr[:, a:b]`` for consecutive blocks of ``block`` time samples and never the whole
array, so the memory used is of the order of N x ``block`` values per quantity.

Definitions (seed paper, Ritto, Soize and Sampaio 2009, as restated in docs/model.md section 9):

* 95 % envelope by the method of quantiles: the 2.5 % and 97.5 % quantiles over the realisations,
  per instant (any levels in [0, 1] can be asked for; ``numpy.quantile``'s default, linear,
  method).
* dispersion = standard deviation / |mean|, per instant.
* mean-square convergence: conv(N) = ((1/N) sum_{k=1..N} int ||y_k(t)||^2 dt)^(1/2).

Realisations of a study that is not finished can be left out with a boolean mask ``done`` (N,):
each block is read in full and its selected rows are kept.

Values are kept in the units and signs they are stored in (SI; force-on-bit negative when
compressive). Only the plots (:mod:`drillopt.uq.plots`) convert, with a scale and a unit name
per quantity.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EnsembleStatistics", "convergence_curve", "ensemble_statistics"]


# --------------------------------------------------------------------------------------------
# Result container
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class EnsembleStatistics:
    """Statistics of one quantity of an ensemble, per instant, and its dispersion over a window.

    Plain data: NumPy arrays and floats, in the units and sign the quantity is stored in.

    Attributes
    ----------
    name : str
        Name of the quantity (e.g. ``"rop"``); used by the plots to find labels and units.
    time : numpy.ndarray
        Time grid (T,), s.
    n : int
        Number of realisations used.
    mean : numpy.ndarray
        Mean over the realisations per instant (T,).
    std : numpy.ndarray
        Sample standard deviation over the realisations per instant (T,), with ``ddof=1``
        (divisor n - 1, the unbiased variance estimator).
    quantiles : dict of float to numpy.ndarray
        Quantile level -> quantile over the realisations per instant (T,), by
        ``numpy.quantile``'s default (linear) method.
    dispersion : numpy.ndarray
        ``std / |mean|`` per instant (T,). Where the mean is exactly zero the IEEE quotient is
        kept: ``inf`` where the standard deviation is positive, ``nan`` where it is zero too
        (0 / 0: no spread and no scale, the dispersion is undefined).
    mean_dispersion : float
        Time mean of ``dispersion`` over the time samples inside ``window``: the trapezoid-rule
        integral over those samples divided by the time between the first and the last of them.
        ``inf`` or ``nan`` if the window holds such values (they are not skipped).
    max_dispersion : float
        Maximum of ``dispersion`` over the time samples inside ``window`` (``nan`` if any is
        ``nan``).
    window : tuple of float
        ``(t_a, t_b)`` as asked for (the samples used are those with ``t_a <= t <= t_b``).
    """

    name: str
    time: np.ndarray
    n: int
    mean: np.ndarray
    std: np.ndarray
    quantiles: dict[float, np.ndarray] = field(default_factory=dict)
    dispersion: np.ndarray = field(default_factory=lambda: np.empty(0))
    mean_dispersion: float = math.nan
    max_dispersion: float = math.nan
    window: tuple[float, float] = (math.nan, math.nan)

    @property
    def levels(self) -> list[float]:
        """Quantile levels held, ascending."""
        return sorted(self.quantiles)

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (lists, floats, ints, str) for JSON.

        Returns
        -------
        dict
            The fields; arrays as lists of floats, the quantile levels as string keys
            (``repr`` of the float, read back exactly by :meth:`from_dict`). Non-finite
            dispersions stay ``inf``/``nan`` floats: :func:`json.dumps` writes them as
            ``Infinity``/``NaN`` (its default ``allow_nan=True``) and :func:`json.loads` reads
            them back.
        """
        return {
            "name": self.name,
            "time": np.asarray(self.time, dtype=float).tolist(),
            "n": int(self.n),
            "mean": np.asarray(self.mean, dtype=float).tolist(),
            "std": np.asarray(self.std, dtype=float).tolist(),
            "quantiles": {
                repr(float(level)): np.asarray(q, dtype=float).tolist()
                for level, q in sorted(self.quantiles.items())
            },
            "dispersion": np.asarray(self.dispersion, dtype=float).tolist(),
            "mean_dispersion": float(self.mean_dispersion),
            "max_dispersion": float(self.max_dispersion),
            "window": [float(self.window[0]), float(self.window[1])],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnsembleStatistics:
        """Rebuild from the output of :meth:`to_dict` (values are reproduced exactly).

        Parameters
        ----------
        data : mapping
            As returned by :meth:`to_dict` (possibly through JSON).

        Returns
        -------
        EnsembleStatistics
        """
        return cls(
            name=str(data["name"]),
            time=np.asarray(data["time"], dtype=float),
            n=int(data["n"]),
            mean=np.asarray(data["mean"], dtype=float),
            std=np.asarray(data["std"], dtype=float),
            quantiles={
                float(level): np.asarray(q, dtype=float) for level, q in data["quantiles"].items()
            },
            dispersion=np.asarray(data["dispersion"], dtype=float),
            mean_dispersion=float(data["mean_dispersion"]),
            max_dispersion=float(data["max_dispersion"]),
            window=(float(data["window"][0]), float(data["window"][1])),
        )


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _check_array(y: Any, field_name: str) -> tuple[int, int]:
    shape = getattr(y, "shape", None)
    if shape is None or len(shape) != 2:
        raise ValueError(f"{field_name}: got shape {shape}, expected a 2-D array (N, T)")
    return int(shape[0]), int(shape[1])


def _check_time(time: Any, n_time: int, field_name: str = "y") -> np.ndarray:
    t = np.asarray(time, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"time: got shape {t.shape}, expected a 1-D array (T,)")
    if t.size != n_time:
        raise ValueError(
            f"time: got {t.size} samples, expected {n_time} (the length of {field_name}.shape[1])"
        )
    if t.size < 2:
        raise ValueError(f"time: got {t.size} sample(s), expected at least 2")
    if not np.all(np.isfinite(t)):
        raise ValueError("time: got non-finite values, expected finite times")
    if not np.all(np.diff(t) > 0):
        raise ValueError("time: got values not strictly increasing, expected an increasing grid")
    return t


def _check_block(block: Any) -> int:
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
        raise ValueError(f"block: got {block!r}, expected a positive integer")
    return int(block)


def _check_done(done: Any, n_rows: int, minimum: int) -> np.ndarray | None:
    """Validate the mask; return it (or None for all rows) after checking the selected count."""
    if done is None:
        if n_rows < minimum:
            raise ValueError(f"y: got {n_rows} realisation(s), expected at least {minimum}")
        return None
    mask = np.asarray(done)
    if mask.dtype != bool:
        raise ValueError(f"done: got dtype {mask.dtype}, expected a boolean mask")
    if mask.shape != (n_rows,):
        raise ValueError(f"done: got shape {mask.shape}, expected ({n_rows},)")
    count = int(np.count_nonzero(mask))
    if count < minimum:
        raise ValueError(f"done: got {count} realisation(s) selected, expected at least {minimum}")
    return mask


def _check_levels(levels: Any) -> np.ndarray:
    try:
        lv = np.atleast_1d(np.asarray(levels, dtype=float))
    except (TypeError, ValueError):
        lv = np.array([np.nan])
    if lv.ndim != 1 or not np.all((lv >= 0.0) & (lv <= 1.0)):  # nan fails the test
        raise ValueError(f"levels: got {levels!r}, expected values in [0, 1]")
    return lv


def _check_window(window: Any, t: np.ndarray) -> tuple[float, float, np.ndarray]:
    t0, t1 = float(t[0]), float(t[-1])
    if window is None:
        return t0, t1, np.ones(t.size, dtype=bool)
    try:
        ta, tb = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(
            f"window: got {window!r}, expected (t_a, t_b) with t_a < t_b inside [{t0}, {t1}]"
        ) from None
    if not (t0 <= ta < tb <= t1):
        raise ValueError(
            f"window: got ({ta}, {tb}), expected t_a < t_b inside [t0, tT] = [{t0}, {t1}]"
        )
    sel = (t >= ta) & (t <= tb)
    if np.count_nonzero(sel) < 2:
        raise ValueError(
            f"window: got ({ta}, {tb}) holding {np.count_nonzero(sel)} time sample(s), "
            "expected at least 2"
        )
    return ta, tb, sel


def _read(y: Any, a: int, b: int, mask: np.ndarray | None) -> np.ndarray:
    """Block ``y[:, a:b]`` as float64, restricted to the selected rows."""
    blk = np.asarray(y[:, a:b], dtype=np.float64)
    if mask is not None:
        blk = blk[mask]
    return blk


def _trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Weights w with sum(w * f) the trapezoid rule of f on the grid t."""
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return w


# --------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------


def ensemble_statistics(
    y: Any,
    time: Any,
    name: str = "",
    levels: Sequence[float] = (0.025, 0.975),
    window: tuple[float, float] | None = None,
    done: Any = None,
    block: int = 2048,
) -> EnsembleStatistics:
    """Mean, standard deviation, quantiles and dispersion per instant of an ensemble.

    Parameters
    ----------
    y : array-like (N, T)
        Realisations (rows) sampled on ``time``: a NumPy array or any object with ``.shape`` and
        slicing ``y[:, a:b]`` (e.g. a ``zarr.Array``). Read block by block along time, never in
        full.
    time : array-like (T,)
        Strictly increasing time grid, s.
    name : str
        Name of the quantity, stored in the result.
    levels : sequence of float
        Quantile levels in [0, 1]; the default gives the 95 % envelope of the seed paper.
    window : (float, float), optional
        ``(t_a, t_b)`` with ``time[0] <= t_a < t_b <= time[-1]`` over which the mean and maximum
        dispersions are taken (samples with ``t_a <= t <= t_b``, at least 2). Default: the
        whole grid.
    done : array-like of bool (N,), optional
        Rows to use (e.g. the realisations finished so far). Default: all rows.
    block : int
        Time samples read at a time; memory is of the order of N x ``block`` values.

    Returns
    -------
    EnsembleStatistics
        With ``std`` the sample standard deviation (``ddof=1``), ``dispersion = std / |mean|``
        (``inf`` where the mean is 0 and the std is not, ``nan`` for 0 / 0), ``mean_dispersion``
        the trapezoid time mean over the window and ``max_dispersion`` its maximum.

    Raises
    ------
    ValueError
        If ``y`` is not 2-D, ``time`` does not match ``y.shape[1]`` or is not increasing,
        ``levels`` leave [0, 1], ``window`` is not inside the grid, ``done`` is not a boolean
        mask of length N, fewer than 2 realisations are selected or ``block`` is not positive.
    """
    n_rows, n_time = _check_array(y, "y")
    t = _check_time(time, n_time)
    lv = _check_levels(levels)
    ta, tb, sel = _check_window(window, t)
    mask = _check_done(done, n_rows, 2)
    blk_len = _check_block(block)
    n_used = n_rows if mask is None else int(np.count_nonzero(mask))

    mean = np.empty(n_time)
    std = np.empty(n_time)
    quant = np.empty((lv.size, n_time))
    for a in range(0, n_time, blk_len):
        b = min(a + blk_len, n_time)
        blk = _read(y, a, b, mask)
        mean[a:b] = np.mean(blk, axis=0)
        std[a:b] = np.std(blk, axis=0, ddof=1)
        if lv.size:
            quant[:, a:b] = np.quantile(blk, lv, axis=0)

    with np.errstate(divide="ignore", invalid="ignore"):
        dispersion = std / np.abs(mean)
    d_win, t_win = dispersion[sel], t[sel]
    with np.errstate(invalid="ignore"):
        mean_disp = float(np.trapezoid(d_win, t_win) / (t_win[-1] - t_win[0]))
    max_disp = float(np.max(d_win))

    return EnsembleStatistics(
        name=name,
        time=t,
        n=n_used,
        mean=mean,
        std=std,
        quantiles={float(level): quant[i].copy() for i, level in enumerate(lv)},
        dispersion=dispersion,
        mean_dispersion=mean_disp,
        max_dispersion=max_disp,
        window=(ta, tb),
    )


def convergence_curve(
    ys: Sequence[Any] | Mapping[str, Any],
    time: Any,
    done: Any = None,
    block: int = 2048,
    scales: Sequence[float] | Mapping[str, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean-square convergence of the ensemble against the number of realisations.

    conv(N) = ((1/N) sum_{k=1..N} int ||y_k(t)||^2 dt)^(1/2), with y_k(t) the vector of the
    components ``ys`` (divided by ``scales``) of realisation k, ||.|| the Euclidean norm over the
    components and the time integral by the trapezoid rule on ``time``.

    Components of different units (m/s, rad/s, N m, N) must be made comparable by the caller
    through ``scales`` (e.g. a typical magnitude of each): otherwise the largest numbers (forces
    in N) dominate the norm.

    Parameters
    ----------
    ys : sequence or mapping of array-like (N, T)
        The components, all of the same shape, each read block by block along time.
    time : array-like (T,)
        Strictly increasing time grid, s.
    done : array-like of bool (N,), optional
        Rows to use; the curve runs over them in row order. Default: all rows.
    block : int
        Time samples read at a time from each component.
    scales : sequence or mapping of float, optional
        Positive divisor of each component (same length as ``ys``; with a mapping ``ys``, a
        mapping with the same keys). Default: 1.

    Returns
    -------
    n : numpy.ndarray of int
        1, 2, ..., N_used.
    conv : numpy.ndarray of float
        conv(n) for each n, in the units of the scaled components times s^(1/2).

    Raises
    ------
    ValueError
        If ``ys`` is empty, the components differ in shape, ``time`` does not match, ``scales``
        do not match ``ys`` or are not positive, ``done`` is not a boolean mask of length N, no
        realisation is selected or ``block`` is not positive.
    """
    if isinstance(ys, Mapping):
        keys = list(ys)
        comps = [ys[k] for k in keys]
        if scales is None:
            sc = [1.0] * len(comps)
        elif isinstance(scales, Mapping):
            if set(scales) != set(keys):
                raise ValueError(
                    f"scales: got keys {sorted(scales)}, expected the keys of ys {sorted(keys)}"
                )
            sc = [float(scales[k]) for k in keys]
        else:
            raise ValueError(f"scales: got {scales!r}, expected a mapping with the keys of ys")
        names = [f"ys[{k!r}]" for k in keys]
    else:
        comps = list(ys)
        sc = [1.0] * len(comps) if scales is None else [float(s) for s in scales]
        if len(sc) != len(comps):
            raise ValueError(f"scales: got {len(sc)} values, expected {len(comps)} (one per ys)")
        names = [f"ys[{i}]" for i in range(len(comps))]
    if not comps:
        raise ValueError("ys: got no components, expected at least one array (N, T)")
    if not all(math.isfinite(s) and s > 0 for s in sc):
        raise ValueError(f"scales: got {sc}, expected positive finite values")

    shape = _check_array(comps[0], names[0])
    for c, nm in zip(comps[1:], names[1:], strict=True):
        other = _check_array(c, nm)
        if other != shape:
            raise ValueError(f"{nm}: got shape {other}, expected {shape} (the shape of {names[0]})")
    n_rows, n_time = shape
    t = _check_time(time, n_time, names[0])
    mask = _check_done(done, n_rows, 1)
    blk_len = _check_block(block)
    n_used = n_rows if mask is None else int(np.count_nonzero(mask))

    w = _trapezoid_weights(t)
    integral = np.zeros(n_used)
    for a in range(0, n_time, blk_len):
        b = min(a + blk_len, n_time)
        sq = np.zeros((n_used, b - a))
        for c, s in zip(comps, sc, strict=True):
            blk = _read(c, a, b, mask)
            if s != 1.0:
                blk = blk / s
            sq += blk * blk
        integral += sq @ w[a:b]

    n = np.arange(1, n_used + 1)
    conv = np.sqrt(np.cumsum(integral) / n)
    return n, conv
