"""Results of simulations: plain data (an xarray Dataset), saved and reloaded exactly.

A :class:`Result` holds time series at the bit and the top (ROP, bit speed, torque-on-bit,
force-on-bit, top-drive torque, hook load), per-node series (lateral displacement, contact force),
the iterations of every step, and its metadata (setpoints, options, timings) as plain values.
NetCDF files (``.nc``, written with SciPy's NetCDF-3 backend, float64) reload bit for bit.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

#: Units of the data variables (stored as attributes).
UNITS = {
    "rop": "m/s",
    "bit_speed": "rad/s",
    "torque_on_bit": "N m",
    "force_on_bit": "N",
    "top_drive_torque": "N m",
    "top_drive_speed": "rad/s",
    "top_drive_power": "W",
    "mse": "Pa",
    "hook_load": "N",
    "lateral_displacement": "m",
    "contact_force": "N",
    "iterations": "1",
    "converged": "1",
    "q": "modal",
    "v": "modal",
}


@dataclass
class Result:
    """One simulation run.

    Attributes
    ----------
    dataset : xarray.Dataset
        Coordinates ``time`` (s) and ``node_x`` (m); variables as in :data:`UNITS`.
    attrs : dict
        Setpoints (SI), options, backend, timings: JSON-serialisable values only.
    """

    dataset: xr.Dataset
    attrs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_arrays(
        cls,
        *,
        time: np.ndarray,
        node_x: np.ndarray,
        attrs: dict[str, Any],
        states: dict[str, np.ndarray] | None = None,
        **series: np.ndarray,
    ) -> Result:
        """Build from arrays: 1-D series over time, 2-D (time, node) for per-node ones."""
        data = {}
        for name, arr in series.items():
            arr = np.asarray(arr)
            dims = ("time",) if arr.ndim == 1 else ("time", "node_x")
            if name == "converged":
                arr = arr.astype(np.int8)
            elif arr.dtype.kind in "iu":
                # NetCDF-3 (the scipy engine) has no 64-bit integers: store int32 so that a
                # saved and reloaded Result has the same dtypes
                arr = arr.astype(np.int32)
            data[name] = xr.Variable(dims, arr, {"units": UNITS.get(name, "")})
        for name, arr in (states or {}).items():
            data[name] = xr.Variable(("time", "mode"), np.asarray(arr), {"units": "modal"})
        ds = xr.Dataset(
            data,
            coords={
                "time": ("time", np.asarray(time), {"units": "s"}),
                "node_x": ("node_x", np.asarray(node_x), {"units": "m"}),
            },
        )
        return cls(ds, json.loads(json.dumps(attrs)))

    # -- access ------------------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        return self.dataset[name].values

    @property
    def time(self) -> np.ndarray:
        return self.dataset["time"].values

    @property
    def t_end(self) -> float:
        return float(self.time[-1])

    @property
    def steps(self) -> int:
        return int(self.time.size - 1)

    # -- save / load -------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write NetCDF (``.nc``); the metadata goes in the attribute ``drillopt`` as JSON."""
        path = Path(path)
        if path.suffix != ".nc":
            raise ValueError(f"path: got {str(path)!r}, expected a NetCDF file name ending in .nc")
        ds = self.dataset.copy()
        ds.attrs = {"drillopt": json.dumps(self.attrs), "title": "drillopt simulation result"}
        ds.to_netcdf(path, engine="scipy", format="NETCDF3_64BIT")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Result:
        """Read a file written by :meth:`save`."""
        with xr.open_dataset(path, engine="scipy") as ds:
            ds = ds.load()
        attrs = json.loads(ds.attrs.pop("drillopt", "{}"))
        ds.attrs = {}
        return cls(ds, attrs)

    # -- metrics -----------------------------------------------------------------------------
    def metrics(
        self, window: tuple[float, float] | None = None, stick_speed: float | None = None
    ) -> dict[str, float]:
        """Stick-slip and drilling metrics over a window; see :func:`stick_slip_metrics`."""
        return stick_slip_metrics(self, window, stick_speed)

    def plot(self, path: str | os.PathLike, title: str = "") -> None:
        """The time series (ROP, bit and top-drive speed, torque- and weight-on-bit, the top
        drive's torque, the MSE) as a PNG (:func:`drillopt.dynamics.plots.plot_time_series`)."""
        from drillopt.dynamics.plots import plot_time_series

        plot_time_series(self, path, title=title)


def stick_slip_metrics(
    result: Result,
    window: tuple[float, float] | None = None,
    stick_speed: float | None = None,
) -> dict[str, float]:
    """Metrics of a run over the window [t_a, t_b] (default: the whole run).

    Parameters
    ----------
    result : Result
        A simulation result.
    window : (float, float), optional
        Start and end time (s).
    stick_speed : float, optional
        Bit speed (rad/s) below which the bit counts as stuck; default a tenth of the top-drive
        speed Omega (the regularised law never stops the bit exactly).

    Returns
    -------
    dict
        ``stick_slip_severity`` (max - min bit speed) / (2 Omega) (docs/optimization.md),
        ``stick_time_fraction``, ``mean_rop_m_per_s`` (time means with trapezoid weights),
        ``mean_rop_m_per_h``, ``mean_wob_n`` (mean of -f_bit), ``max_wob_n``,
        ``min_bit_speed_rad_per_s``, ``max_bit_speed_rad_per_s``,
        ``negative_rop_fraction`` and ``first_negative_rop_s`` (docs/model.md section 6: the law's
        domain; NaN when ROP stays >= 0), ``max_top_drive_torque_n_m``, ``max_iterations``,
        ``mean_iterations``, ``max_lateral_displacement_m``, ``max_contact_force_n``,
        ``max_top_drive_power_w``, ``mean_mse_pa`` (docs/model.md section 11), ``window_start_s``,
        ``window_end_s``.
    """
    omega = float(result.attrs.get("rotary_speed_rad_per_s", np.nan))
    return series_metrics(
        result.time,
        {name: result[name] for name in METRIC_SERIES if name in result.dataset},
        omega,
        window,
        stick_speed,
        float(result.attrs.get("bit_area_m2", np.nan)),
    )


#: the series :func:`series_metrics` reads
METRIC_SERIES = (
    "rop",
    "bit_speed",
    "force_on_bit",
    "top_drive_torque",
    "top_drive_power",
    "torque_on_bit",
    "iterations",
    "lateral_displacement",
    "contact_force",
)


def series_metrics(
    t: np.ndarray,
    series: Mapping[str, np.ndarray],
    omega: float,
    window: tuple[float, float] | None = None,
    stick_speed: float | None = None,
    bit_area: float = float("nan"),
) -> dict[str, float]:
    """:func:`stick_slip_metrics` on plain arrays.

    Parameters
    ----------
    t : numpy.ndarray
        Time samples (s).
    series : mapping
        The arrays of :data:`METRIC_SERIES` over ``t`` (per-node ones may be (time, node) or
        already reduced to their maximum over the nodes).
    omega : float
        Top-drive speed Omega (rad/s).
    window, stick_speed
        As in :func:`stick_slip_metrics`.
    bit_area : float
        A_bit (m^2) of the MSE; NaN (and the series ``top_drive_power``, ``torque_on_bit``
        absent: a result saved before they existed) gives NaN for the metrics that need them.
    """
    t_a, t_b = (t[0], t[-1]) if window is None else window
    if not (t[0] - 1e-12 <= t_a < t_b <= t[-1] + 1e-12):
        raise ValueError(
            f"window: got ({t_a!r}, {t_b!r}), expected t_a < t_b inside [{t[0]}, {t[-1]}] s"
        )
    sel = (t >= t_a - 1e-12) & (t <= t_b + 1e-12)
    w = series["bit_speed"][sel]
    rop = series["rop"][sel]
    stick = 0.1 * omega if stick_speed is None else stick_speed
    neg = rop < 0
    ts = t[sel]
    # trapezoid weights: time averages converge at the integrator's order (a plain sample mean
    # of both window ends is only first order in dt)
    wts = np.zeros(ts.size)
    if ts.size > 1:
        dts = np.diff(ts)
        wts[:-1] += dts / 2
        wts[1:] += dts / 2
        wts /= wts.sum()
    else:
        wts[:] = 1.0

    def tmean(x: np.ndarray) -> float:
        return float(np.dot(wts, x))

    f_bit = series["force_on_bit"][sel]
    its = series["iterations"][sel]
    nan = float("nan")
    power = series.get("top_drive_power")
    t_bit = series.get("torque_on_bit")
    mean_rop = tmean(rop)
    mse = nan
    if t_bit is not None and mean_rop > 0:
        # the energy delivered at the bit per volume drilled (kernel.window_metrics)
        mse = (tmean(-f_bit * rop) + tmean(-t_bit[sel] * w)) / (bit_area * mean_rop)
    return {
        "stick_slip_severity": float((w.max() - w.min()) / (2 * omega)) if omega else np.nan,
        "stick_time_fraction": tmean(w < stick),
        "mean_rop_m_per_s": tmean(rop),
        "mean_rop_m_per_h": tmean(rop) * 3600,
        "mean_wob_n": -tmean(f_bit),
        "max_wob_n": float(-f_bit.min()),
        "min_bit_speed_rad_per_s": float(w.min()),
        "max_bit_speed_rad_per_s": float(w.max()),
        "negative_rop_fraction": tmean(neg),
        "first_negative_rop_s": float(ts[neg][0]) if neg.any() else float("nan"),
        "max_top_drive_torque_n_m": float(np.nanmax(np.abs(series["top_drive_torque"][sel]))),
        "max_iterations": int(its.max()),
        "mean_iterations": float(its[ts > t[0]].mean()) if (ts > t[0]).any() else 0.0,
        "max_lateral_displacement_m": float(series["lateral_displacement"][sel].max()),
        "max_contact_force_n": float(series["contact_force"][sel].max()),
        "max_top_drive_power_w": nan if power is None else float(np.nanmax(np.abs(power[sel]))),
        "mean_mse_pa": float(mse),
        "window_start_s": float(t_a),
        "window_end_s": float(t_b),
    }
