"""Figures of a comparison (:func:`drillopt.optim.run.compare`): histograms, map, convergence."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from drillopt.optim.limits import BUCKLING, STICK_SLIP


def _fig(w=7.0, h=4.0):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h))


def plot_histograms(cmp: dict, path: str | os.PathLike) -> Path:
    """Out-of-sample ROP (m/h) and stick-slip severity of both setpoints."""
    fig = _fig(10, 4)
    ax1, ax2 = fig.subplots(1, 2)
    for name, color in (("nominal", "tab:red"), ("robust", "tab:blue")):
        oos = cmp[name]["out_of_sample"]
        rop = np.asarray(oos["rop_samples_m_per_s"]) * 3600
        sev = np.asarray(oos["severity_samples"])
        lab = (
            f"{name}: {cmp[name]['wob_kn']:.1f} kN, {cmp[name]['rpm']:.0f} rpm "
            f"(E[ROP] {rop.mean():.2f} m/h)"
        )
        ax1.hist(rop, bins=30, alpha=0.5, color=color, label=lab)
        ax2.hist(
            sev,
            bins=30,
            alpha=0.5,
            color=color,
            label=f"{name}: P(SS > limit) = {oos['p_stick_slip']:.3f}",
        )
    ax1.set_xlabel("ROP over the window (m/h)")
    ax2.set_xlabel("stick-slip severity (max - min bit speed) / (2 Omega)")
    for ax in (ax1, ax2):
        ax.set_ylabel("realisations")
        ax.legend(fontsize=7)
    n = cmp["robust"]["out_of_sample"]["samples"]
    fig.suptitle(f"out of sample: {n} draws, seed {cmp['robust']['out_of_sample']['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return Path(path)


def plot_map(cmp: dict, path: str | os.PathLike, ss_max: float, buckling_max: float) -> Path:
    """E[ROP] over bit force x rpm at the robust optimum's flow, with the stick-slip and buckling
    limit contours and both setpoints."""
    v = cmp["verification"]
    f = np.asarray(v["slice_bit_force_n"]) / 1e3
    w = np.asarray(v["slice_rotary_speed_rad_per_s"]) * 30 / np.pi
    rop = np.asarray(v["slice_expected_rop_m_per_s"]) * 3600
    ss = np.asarray(v["slice_stick_slip_measure"], float)
    bk = np.asarray(v["slice_buckling_measure"], float)
    fig = _fig(7, 5)
    ax = fig.add_subplot()
    cs = ax.contourf(w, f, rop, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="E[ROP] (m/h)")
    if np.isfinite(ss).any():
        c1 = ax.contour(w, f, ss, levels=[ss_max], colors="w", linewidths=2)
        ax.clabel(c1, fmt={ss_max: f"stick-slip limit {ss_max:g}"}, fontsize=7)
        ax.contourf(
            w, f, ss, levels=[ss_max, max(np.nanmax(ss), ss_max) + 1], colors="none", hatches=["//"]
        )
    if np.isfinite(bk).any():
        c2 = ax.contour(w, f, bk, levels=[buckling_max], colors="r", linewidths=2)
        ax.clabel(c2, fmt={buckling_max: "buckling limit"}, fontsize=7)
    for name, mk in (("nominal", "s"), ("robust", "o")):
        ax.plot(
            cmp[name]["rpm"],
            cmp[name]["wob_kn"],
            mk,
            color="k",
            ms=9,
            mfc="none",
            mew=2,
            label=name,
        )
    ax.set_xlabel("top-drive speed (rpm)")
    ax.set_ylabel("bit force f_c (kN)")
    ax.set_title(
        f"map at inlet velocity {v['slice_inlet_velocity_m_per_s']:.3g} m/s "
        "(same scenarios as the robust problem)",
        fontsize=9,
    )
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return Path(path)


def plot_convergence(cmp: dict, path: str | os.PathLike) -> Path:
    """Objective per solver iteration, both problems."""
    fig = _fig(6, 4)
    ax = fig.add_subplot()
    for name in ("nominal", "robust"):
        hist = cmp[name]["solve"]["history"]
        obj = [-h["objective"] for h in hist if h.get("objective") is not None]
        if obj:
            ax.plot(np.arange(len(obj)), np.asarray(obj) * 3.6, "o-", label=name)
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective E[ROP] (m/h)")
    ax.set_title(f"solver: {cmp['solver']}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return Path(path)


def write_figures(cmp: dict, directory: str | os.PathLike, study) -> list[Path]:
    """The figures of a comparison in ``directory`` (created if needed).

    Parameters
    ----------
    cmp : dict
        The plain data of :func:`drillopt.optim.run.compare`.
    directory : str or os.PathLike
        Where to write ``histograms.png``, ``convergence.png`` and, with a verification grid,
        ``map.png``.
    study : drillopt.optim.study.Study
        The study (its stick-slip and buckling levels draw the map's limit contours).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = [plot_histograms(cmp, d / "histograms.png"), plot_convergence(cmp, d / "convergence.png")]
    if "verification" in cmp:
        ss, bk = study.limit(STICK_SLIP.name).max, study.limit(BUCKLING.name).max
        out.append(plot_map(cmp, d / "map.png", ss, bk))
    return out


__all__ = ["plot_convergence", "plot_histograms", "plot_map", "write_figures"]
