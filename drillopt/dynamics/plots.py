"""Figures of a run. Plotting never computes physics: it draws results handed to it."""

from __future__ import annotations

import os

import numpy as np

from drillopt.io.figures import new_figure


def plot_time_series(result, path: str | os.PathLike, title: str = "") -> None:
    """ROP (m/h), bit speed (rpm; the top drive's speed beside it), torque-on-bit and
    weight-on-bit (kN m, kN; positive when they resist the drilling, as drillers read them:
    the Result keeps the model's signs, docs/model.md section 6), the top drive's torque (kN m)
    with its rating and the mechanical specific energy (MPa, docs/model.md section 11) against
    time, written as a PNG. Results saved before the top-drive series existed get the seed's
    four panels."""
    t = result.time
    ds = result.dataset
    panels = [
        ("rop", 3600.0, "ROP (m/h)"),
        ("bit_speed", 60 / (2 * np.pi), "bit speed (rpm)"),
        ("torque_on_bit", -1e-3, "torque-on-bit (kN m)"),
        ("force_on_bit", -1e-3, "weight-on-bit (kN)"),
    ]
    if "top_drive_torque" in ds and "mse" in ds:
        panels += [
            ("top_drive_torque", 1e-3, "top-drive torque (kN m)"),
            ("mse", 1e-6, "MSE (MPa)"),
        ]
    fig = new_figure((10, 2.25 * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True)
    for ax, (name, scale, label) in zip(axes, panels, strict=True):
        ax.plot(t, result[name] * scale, lw=0.9)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    rpm = 60 / (2 * np.pi)
    if "top_drive_speed" in ds:
        axes[1].plot(t, result["top_drive_speed"] * rpm, color="grey", lw=0.8, label="top drive")
        axes[1].legend(fontsize=8)
    elif result.attrs.get("rotary_speed_rad_per_s"):
        axes[1].axhline(
            result.attrs["rotary_speed_rad_per_s"] * rpm,
            color="grey",
            ls="--",
            lw=0.8,
            label="top-drive speed",
        )
        axes[1].legend(fontsize=8)
    rated = result.attrs.get("rated_torque_n_m")
    if len(panels) > 4 and rated:
        axes[4].axhline(rated / 1e3, color="red", ls="--", lw=0.8, label="rated torque")
        axes[4].legend(fontsize=8)
    if len(panels) > 4:
        mse = result["mse"] / 1e6
        finite = mse[np.isfinite(mse)]
        if finite.size:  # the floored series spikes where the ROP nears 0: show its bulk
            axes[5].set_ylim(0, 2 * np.percentile(finite, 95))
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
