"""Figures of the reduced model: the spectrum by type and the mode shapes.

Plotting never computes physics: it draws results handed to it."""

from __future__ import annotations

import os

import numpy as np

from drillopt.fe.mesh import DOF
from drillopt.io.figures import new_figure
from drillopt.reduced.modes import ModeSet, ReducedModel

_COLOURS = {
    "rigid": "black",
    "axial": "tab:blue",
    "torsional": "tab:orange",
    "lateral": "tab:green",
}


def plot_modes(
    modes: ModeSet,
    reduced: ReducedModel,
    path: str | os.PathLike,
    n_shapes: int = 3,
    title: str = "",
) -> None:
    """Spectrum by type and the first mode shapes of each type, written as a PNG.

    Parameters
    ----------
    modes : ModeSet
        All computed modes (the spectrum panel shows those up to the highest selected frequency).
    reduced : ReducedModel
        The selected basis (its modes are drawn filled, the others hollow).
    path : path-like
        Output PNG file.
    n_shapes : int
        Mode shapes drawn per type.
    title : str
        Figure title.
    """
    fig = new_figure((15, 5.5))
    axes = fig.subplots(1, 4, gridspec_kw={"width_ratios": [1.4, 1, 1, 1]})
    fmax = float(np.max(reduced.frequencies_hz)) * 1.05
    ax = axes[0]
    sel = set(np.round(reduced.frequencies_hz, 9))
    for t, colour in _COLOURS.items():
        idx = [i for i, ty in enumerate(modes.types) if ty == t and modes.frequencies_hz[i] <= fmax]
        if not idx:
            continue
        f = modes.frequencies_hz[idx]
        chosen = np.array([round(v, 9) in sel for v in f])
        ax.scatter(np.array(idx)[chosen], f[chosen], c=colour, s=18, label=f"{t} (in basis)")
        if (~chosen).any():
            ax.scatter(
                np.array(idx)[~chosen],
                f[~chosen],
                facecolors="none",
                edgecolors=colour,
                s=18,
                label=f"{t} (not kept)",
            )
    ax.set_xlabel("mode number (all modes, by frequency)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("spectrum by type")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    x = reduced.node_x
    n_nodes = x.size
    comps = {"axial": DOF.U, "torsional": DOF.TX, "lateral": DOF.V}
    for ax, (t, comp) in zip(axes[1:], comps.items(), strict=True):
        idx: list[int] = []
        for j, ty in enumerate(reduced.types):
            f = reduced.frequencies_hz[j]
            # one of each degenerate pair (the same lateral mode in the x-y and x-z planes)
            if ty == t and not any(abs(f - reduced.frequencies_hz[k]) <= 1e-9 * f for k in idx):
                idx.append(j)
        idx = idx[:n_shapes]
        for j in idx:
            shape = reduced.phi[comp::6, j][:n_nodes]
            if t == "lateral" and np.abs(shape).max() < 1e-12:
                shape = reduced.phi[DOF.W :: 6, j][:n_nodes]
            shape = shape / np.abs(shape).max()
            ax.plot(shape, x, label=f"{reduced.frequencies_hz[j]:.3f} Hz")
        ax.invert_yaxis()
        ax.set_xlabel(
            {"axial": "u", "torsional": "theta_x", "lateral": "v or w"}[t] + " (normalised)"
        )
        ax.set_title(f"first {t} modes")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[1].set_ylabel("depth x (m)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
