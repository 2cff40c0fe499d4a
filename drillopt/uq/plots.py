"""Figures of Monte Carlo ensembles: envelopes, dispersion, mean-square convergence.

Plotting never computes physics: it draws :class:`~drillopt.uq.ensemble.EnsembleStatistics`
handed to it, converting the stored SI values to a driller's units (:data:`DISPLAY_UNITS`).
Figures are bare Matplotlib figures (no pyplot state).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from drillopt.uq.ensemble import EnsembleStatistics

__all__ = ["DISPLAY_UNITS", "LABELS", "plot_convergence", "plot_dispersion", "plot_envelope"]

#: Scale factor and unit name for showing a stored (SI) quantity to a driller:
#: ``displayed = unit_scale * stored``. Force-on-bit is stored negative (compressive) and shown
#: as a positive force in kN, hence the negative scale.
DISPLAY_UNITS: dict[str, tuple[float, str]] = {
    "rop": (3600.0, "m/h"),
    "bit_speed": (60.0 / (2.0 * math.pi), "rpm"),
    "torque_on_bit": (1e-3, "kN m"),
    "force_on_bit": (-1e-3, "kN"),
}

#: Names of the quantities as written on figures.
LABELS: dict[str, str] = {
    "rop": "rate of penetration",
    "bit_speed": "bit speed",
    "torque_on_bit": "torque-on-bit",
    "force_on_bit": "force-on-bit",
}

_PNG_DPI = 120


# --------------------------------------------------------------------------------------------
# Plots
# --------------------------------------------------------------------------------------------


def _new_axes(ax: Any, figsize: tuple[float, float]) -> tuple[Any, Any]:
    """The figure and axes to draw on: those of ``ax``, or a new figure (no pyplot state)."""
    if ax is not None:
        return ax.figure, ax
    # A bare Figure (not pyplot's): no global state and no interactive backend is touched;
    # savefig renders it with Agg.
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _save(fig: Any, path: str | os.PathLike | None) -> None:
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=_PNG_DPI)


def _display(name: str, unit_scale: float | None, unit: str | None) -> tuple[float, str]:
    default_scale, default_unit = DISPLAY_UNITS.get(name, (1.0, ""))
    return (
        default_scale if unit_scale is None else float(unit_scale),
        default_unit if unit is None else unit,
    )


def plot_envelope(
    stats: EnsembleStatistics,
    ax: Any = None,
    path: str | os.PathLike | None = None,
    label: str | None = None,
    unit_scale: float | None = None,
    unit: str | None = None,
    samples: Any = None,
    band: tuple[float, float] | None = None,
) -> Any:
    """Mean and quantile band of one quantity against time, with optional sample paths.

    Parameters
    ----------
    stats : EnsembleStatistics
        The statistics to draw.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.
    path : path-like, optional
        Write the figure as a PNG there.
    label : str, optional
        Name of the quantity on the y axis; default ``LABELS[stats.name]`` (or the name).
    unit_scale : float, optional
        Displayed value = ``unit_scale`` x stored value; default from :data:`DISPLAY_UNITS`
        for ``stats.name`` (1 for an unknown name).
    unit : str, optional
        Unit name of the displayed values; default from :data:`DISPLAY_UNITS` (none).
    samples : array-like (m, T) or (T,), optional
        A few realisations in stored units, drawn as thin lines.
    band : (float, float), optional
        Quantile levels bounding the shaded band; default the lowest and highest levels held.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if band is None:
        if len(stats.quantiles) < 2:
            raise ValueError(
                f"stats.quantiles: got levels {stats.levels}, expected at least 2 for a band"
            )
        lo_level, hi_level = stats.levels[0], stats.levels[-1]
    else:
        lo_level, hi_level = (float(b) for b in band)
        missing = [lv for lv in (lo_level, hi_level) if lv not in stats.quantiles]
        if missing:
            raise ValueError(f"band: got levels {missing} not held, expected among {stats.levels}")
    scale, unit_name = _display(stats.name, unit_scale, unit)
    text = label if label is not None else LABELS.get(stats.name, stats.name)

    fig, ax = _new_axes(ax, (8.0, 4.5))
    t = stats.time
    if samples is not None:
        paths = np.atleast_2d(np.asarray(samples, dtype=float))
        if paths.shape[1] != t.size:
            raise ValueError(
                f"samples: got shape {paths.shape}, expected (m, {t.size}) on the time grid"
            )
        for i, p in enumerate(paths):
            ax.plot(
                t,
                scale * p,
                color="0.45",
                lw=0.6,
                alpha=0.8,
                label="realisations" if i == 0 else None,
            )
    ax.fill_between(
        t,
        scale * stats.quantiles[lo_level],
        scale * stats.quantiles[hi_level],
        color="tab:blue",
        alpha=0.3,
        lw=0,
        label=f"{100 * lo_level:g} %-{100 * hi_level:g} % quantiles",
    )
    ax.plot(t, scale * stats.mean, color="tab:blue", lw=1.2, label=f"mean (n = {stats.n})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{text} ({unit_name})" if unit_name else text)
    ax.legend(loc="best", fontsize="small")
    _save(fig, path)
    return fig


def plot_dispersion(
    stats_list: Sequence[EnsembleStatistics],
    path: str | os.PathLike | None = None,
    ax: Any = None,
) -> Any:
    """Dispersion (std / |mean|, in percent) of several quantities against time, on one axes.

    Parameters
    ----------
    stats_list : sequence of EnsembleStatistics
        One per quantity; each is labelled by ``LABELS`` (or its name) with its maximum over
        its window.
    path : path-like, optional
        Write the figure as a PNG there.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_axes(ax, (8.0, 4.5))
    for s in stats_list:
        text = LABELS.get(s.name, s.name) or "quantity"
        ax.plot(
            s.time,
            100.0 * s.dispersion,
            lw=1.0,
            label=f"{text} (max {100 * s.max_dispersion:.3g} %)",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("dispersion std/|mean| (%)")
    if len(stats_list):
        ax.legend(loc="best", fontsize="small")
    _save(fig, path)
    return fig


def plot_convergence(
    n: Any,
    conv: Any,
    path: str | os.PathLike | None = None,
    ax: Any = None,
    ylabel: str = "conv(N)",
) -> Any:
    """Mean-square convergence conv(N) against the number of realisations N.

    Parameters
    ----------
    n, conv : array-like
        As returned by :func:`convergence_curve`.
    path : path-like, optional
        Write the figure as a PNG there.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.
    ylabel : str
        Label of the y axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_axes(ax, (6.0, 4.0))
    ax.plot(np.asarray(n), np.asarray(conv), color="tab:blue", lw=1.2)
    ax.set_xlabel("number of realisations N")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    _save(fig, path)
    return fig
