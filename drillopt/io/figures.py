"""One way to make a figure: a Matplotlib ``Figure`` without pyplot's global state.

No backend is selected and no window opens, so figures can be drawn in worker processes,
threads and on machines without a display.
"""

from __future__ import annotations

from typing import Any


def new_figure(figsize: tuple[float, float] = (7.0, 4.0)) -> Any:
    """A new Matplotlib figure, detached from pyplot.

    Parameters
    ----------
    figsize : tuple of float
        Width and height, inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)
