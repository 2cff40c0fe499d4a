"""Figures of a run. Plotting never computes physics: it draws results handed to it."""

from __future__ import annotations

import os

import numpy as np

from drillopt.io.figures import new_figure


def plot_time_series(result, path: str | os.PathLike, title: str = "") -> None:
    """The seed's four panels: ROP (m/h), bit speed (rpm), torque-on-bit (kN m) and
    force-on-bit (kN) against time, written as a PNG."""
    t = result.time
    panels = [
        ("rop", 3600.0, "ROP (m/h)"),
        ("bit_speed", 60 / (2 * np.pi), "bit speed (rpm)"),
        ("torque_on_bit", 1e-3, "torque-on-bit (kN m)"),
        ("force_on_bit", 1e-3, "force-on-bit (kN)"),
    ]
    fig = new_figure((10, 9))
    axes = fig.subplots(4, 1, sharex=True)
    for ax, (name, scale, label) in zip(axes, panels, strict=True):
        ax.plot(t, result[name] * scale, lw=0.9)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    omega = result.attrs.get("rotary_speed_rad_per_s")
    if omega:
        axes[1].axhline(
            omega * 60 / (2 * np.pi), color="grey", ls="--", lw=0.8, label="top-drive speed"
        )
        axes[1].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
