"""Figures of Sobol' indices (:class:`~drillopt.uq.sobol.SobolResult`): first and total indices
with their confidence intervals, and their convergence with the number of base points.

Figures are bare Matplotlib figures (:func:`drillopt.io.figures.new_figure`, no pyplot state),
rendered by Agg when saved as PNG, like the other figures of :mod:`drillopt.uq`.
``drillopt.uq`` exports them as ``plot_sobol_indices`` and ``plot_sobol_convergence``
(``drillopt.uq.plot_convergence`` is the Monte Carlo one).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from drillopt.io.figures import new_figure
from drillopt.uq.sobol import SobolResult

__all__ = ["plot_convergence", "plot_indices", "plot_sobol_convergence", "plot_sobol_indices"]

_PNG_DPI = 120


def _output(result: SobolResult, output: str) -> None:
    if not isinstance(result, SobolResult):
        raise ValueError(f"result: got {type(result).__name__}, expected a SobolResult")
    if output not in result.outputs:
        raise ValueError(f"output: got {output!r}, expected one of {sorted(result.outputs)}")


def _save(fig: Any, path: str | os.PathLike | None) -> None:
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=_PNG_DPI)


def plot_indices(result: SobolResult, output: str, path: str | os.PathLike | None = None) -> Any:
    """Bar chart of the first and total indices of one output, with their confidence intervals.

    Parameters
    ----------
    result : SobolResult
        The indices.
    output : str
        One of ``result.outputs``.
    path : path-like, optional
        Write the figure as a PNG there.

    Returns
    -------
    matplotlib.figure.Figure
        The parameters are in the order of :meth:`SobolResult.ranking` (largest total first).
    """
    _output(result, output)
    names = result.ranking(output)
    idx = result.outputs[output]
    x = np.arange(len(names))
    fig = new_figure((max(4.0, 1.2 * len(names) + 2.0), 4.0))
    ax = fig.add_subplot()
    for shift, key, label in ((-0.2, "first", "first order"), (0.2, "total", "total")):
        ax.bar(
            x + shift,
            [idx[p][key] for p in names],
            width=0.4,
            yerr=[idx[p][key + "_ci"] for p in names],
            capsize=3,
            label=label,
        )
    ax.set_xticks(x, names)
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_ylabel("Sobol index")
    ax.set_title(
        f"{output}: N = {result.base_samples}, {result.samples} runs, "
        f"{100 * result.conf_level:g} % intervals",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_convergence(
    result: SobolResult, output: str, path: str | os.PathLike | None = None
) -> Any:
    """First (left) and total (right) indices of one output against the base points N, on the
    nested prefixes of the design, with their confidence intervals.

    Parameters
    ----------
    result : SobolResult
        The indices.
    output : str
        One of ``result.outputs``.
    path : path-like, optional
        Write the figure as a PNG there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _output(result, output)
    curve = result.convergence[output]
    n = np.asarray(curve["base_samples"], dtype=float)
    fig = new_figure((9.0, 4.0))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, key, title in zip(axes, ("first", "total"), ("first order", "total"), strict=True):
        for p in result.ranking(output):
            v = np.asarray(curve["indices"][p][key])
            ci = np.asarray(curve["indices"][p][key + "_ci"])
            (line,) = ax.plot(n, v, marker="o", label=p)
            ax.fill_between(n, v - ci, v + ci, color=line.get_color(), alpha=0.15)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("base points N")
        ax.set_title(f"{output}: {title}", fontsize=9)
    axes[0].set_ylabel("Sobol index")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    return fig


#: The names ``drillopt.uq`` exports.
plot_sobol_indices = plot_indices
plot_sobol_convergence = plot_convergence
