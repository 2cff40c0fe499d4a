"""Heat maps of an operating map: a quantity over WOB x rpm with its limit contours drawn.

Every map (:func:`heat_map`) is a colour per cell (the cell's value at its centre; rpm across,
bit force up) with:

- the stick-slip boundary: the contour severity = :data:`drillopt.maps.study.STICK_SLIP_LEVEL`
  of the nominal runs (white), the same level as a study file's default stick-slip limit
  (docs/optimization.md "Limits");
- the buckling limit: the contour max WOB / f_c,cr(U_i) = 1 (red; docs/model.md section 5);
- a rating: the contour of a quantity at a rated value, when one is given (the rated top-drive
  torque on the top-drive torque, the rated power on the top-drive power if the engine reports
  it), dashed black.

A contour is interpolated between the cell centres, so it needs two values along each axis; a
level that no cell reaches, or a grid too small, is said in the legend instead.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drillopt.io.figures import new_figure
from drillopt.maps.study import BUCKLING_LEVEL, STICK_SLIP_LEVEL

if TYPE_CHECKING:
    from drillopt.maps.result import MapResult

__all__ = ["heat_map", "plot_map"]

#: (line colour, line style) of the contours: stick-slip, buckling, ratings
STYLES = {"stick_slip": ("w", "-"), "buckling": ("r", "-"), "rating": ("k", "--")}


def _contour(ax, x, y, z, level: float, label: str, style: tuple[str, str], handles: list):
    """Draw the contour z = level if the grid and the values allow it; a legend entry either
    way (what was drawn, or why not)."""
    from matplotlib.lines import Line2D

    z = np.asarray(z, float)
    finite = z[np.isfinite(z)]
    colour, ls = style
    if min(z.shape) < 2:
        text = f"{label}: not drawn (a contour needs 2 values on each axis)"
    elif finite.size == 0:
        text = f"{label}: not drawn (no value)"
    elif finite.max() < level:
        text = f"{label}: not reached (all cells below)"
    elif finite.min() > level:
        text = f"{label}: exceeded in every cell"
    else:
        zm = np.ma.masked_invalid(z)
        ax.contour(x, y, zm, levels=[level], colors=colour, linestyles=ls, linewidths=2)
        text = label
    handles.append(Line2D([], [], color=colour, ls=ls, lw=2, label=text))


def heat_map(
    rpm: np.ndarray,
    wob_kn: np.ndarray,
    values: np.ndarray,
    *,
    label: str,
    title: str = "",
    severity: np.ndarray | None = None,
    wob_over_critical: np.ndarray | None = None,
    ratings: tuple[tuple[str, np.ndarray, float], ...] = (),
    cmap: str = "viridis",
) -> Any:
    """A heat map of ``values`` (wob, rpm) with the limit contours.

    Parameters
    ----------
    rpm, wob_kn : numpy.ndarray
        The axes: top-drive speeds (rpm) and bit forces (kN).
    values : numpy.ndarray
        (wob, rpm) the quantity shown.
    label : str
        Its name and unit (the colour bar's label).
    title : str
        The figure's title.
    severity, wob_over_critical : numpy.ndarray, optional
        (wob, rpm) stick-slip severity and max WOB / f_c,cr: their boundaries are drawn.
    ratings : tuple of (str, numpy.ndarray, float)
        (label, field, rated value): the contour field = rated value is drawn.
    cmap : str
        Matplotlib colour map.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure((7.0, 5.0))
    ax = fig.add_subplot()
    v = np.ma.masked_invalid(np.asarray(values, float))
    mesh = ax.pcolormesh(rpm, wob_kn, v, shading="nearest", cmap=cmap)
    fig.colorbar(mesh, ax=ax, label=label)
    handles: list = []
    if severity is not None:
        text = f"stick-slip boundary (severity = {STICK_SLIP_LEVEL:g})"
        _contour(ax, rpm, wob_kn, severity, STICK_SLIP_LEVEL, text, STYLES["stick_slip"], handles)
    if wob_over_critical is not None:
        text = f"buckling limit (max WOB / f_c,cr = {BUCKLING_LEVEL:g})"
        ratio = wob_over_critical
        _contour(ax, rpm, wob_kn, ratio, BUCKLING_LEVEL, text, STYLES["buckling"], handles)
    for name, field, level in ratings:
        _contour(ax, rpm, wob_kn, field, float(level), name, STYLES["rating"], handles)
    if handles:
        leg = ax.legend(handles=handles, fontsize=7, loc="upper left", framealpha=0.8)
        leg.get_frame().set_facecolor("0.85")
    ax.set_xlabel("top-drive speed (rpm)")
    ax.set_ylabel("bit force f_c (kN)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def plot_map(
    result: MapResult,
    directory: str | os.PathLike[str],
    rated_torque_n_m: float | None = None,
    rated_power_w: float | None = None,
) -> list[Path]:
    """Write the heat maps of a map to ``directory`` and return their paths.

    ``severity.png``, ``rop.png`` (mean ROP, m/h), ``wob_over_critical.png`` and
    ``top_drive_torque.png`` (kN m) of the nominal runs; ``top_drive_power.png`` (kW) if the
    engine reports ``max_top_drive_power_w``; with stresses ``von_mises.png`` (max von Mises
    stress, MPa) and ``damage_rate.png`` (log10 of the fatigue damage rate per hour; a rate of 0
    is left blank); with samples ``expected_rop.png`` (E[ROP], m/h) and
    ``p_stick_slip.png`` (P(severity > level)). A rated torque (N m) or power (W) draws its
    contour on the torque or power map (and on the others, as a limit of the operating area).
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    rpm, wob = result.rpm, result.bit_forces / 1e3
    sev = result.nominal("stick_slip_severity")
    ratio = result.nominal("max_wob_over_critical")
    names = result.metric_names
    ratings: list[tuple[str, np.ndarray, float]] = []
    if rated_torque_n_m is not None:
        ratings.append(
            (
                f"rated torque {rated_torque_n_m / 1e3:g} kN m",
                result.nominal("max_top_drive_torque_n_m"),
                rated_torque_n_m,
            )
        )
    if rated_power_w is not None and "max_top_drive_power_w" in names:
        ratings.append(
            (
                f"rated power {rated_power_w / 1e3:g} kW",
                result.nominal("max_top_drive_power_w"),
                rated_power_w,
            )
        )
    spec = result.spec
    what = f"{spec['options']['t_end']:g} s runs, U_i = {spec['inlet_velocity_m_per_s']:.3g} m/s"
    if result.samples:
        what += f"; sigma = {spec['sigma_n'] / 1e3:g} kN, {result.samples} samples"
    figures = [
        ("severity", sev, "stick-slip severity (-)", "magma"),
        ("rop", result.nominal("mean_rop_m_per_h"), "mean ROP (m/h)", "viridis"),
        ("wob_over_critical", ratio, "max WOB / f_c,cr (-)", "cividis"),
        (
            "top_drive_torque",
            result.nominal("max_top_drive_torque_n_m") / 1e3,
            "max top-drive torque (kN m)",
            "plasma",
        ),
    ]
    if "max_top_drive_power_w" in names:
        figures.append(
            (
                "top_drive_power",
                result.nominal("max_top_drive_power_w") / 1e3,
                "max top-drive power (kW)",
                "plasma",
            )
        )
    if "max_von_mises_pa" in names:
        vm = result.nominal("max_von_mises_pa") / 1e6
        figures.append(("von_mises", vm, "max von Mises stress (MPa)", "inferno"))
        rate = result.nominal("fatigue_damage_per_hour")
        with np.errstate(divide="ignore", invalid="ignore"):
            log_rate = np.where(rate > 0, np.log10(np.where(rate > 0, rate, 1.0)), np.nan)
        label = "log10 fatigue damage rate (1/h)"
        figures.append(("damage_rate", log_rate, label, "inferno"))
    if result.samples:
        figures.append(
            ("expected_rop", result.expected("mean_rop_m_per_h"), "E[ROP] (m/h)", "viridis")
        )
        figures.append(
            (
                "p_stick_slip",
                result.probability("stick_slip_severity", STICK_SLIP_LEVEL),
                f"P(severity > {STICK_SLIP_LEVEL:g}) (-)",
                "magma",
            )
        )
    written = []
    for name, values, label, cmap in figures:
        fig = heat_map(
            rpm,
            wob,
            values,
            label=label,
            title=f"{label}, nominal hook load; {what}"
            if not name.startswith(("expected", "p_"))
            else f"{label}; {what}",
            severity=sev,
            wob_over_critical=ratio,
            ratings=tuple(ratings),
            cmap=cmap,
        )
        path = d / f"{name}.png"
        fig.savefig(path, dpi=120)
        written.append(path)
    return written
