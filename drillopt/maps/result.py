"""The result of an operating map: plain arrays over (WOB, rpm, run), the cells' figures, JSON.

:class:`MapResult` holds NumPy arrays only (no CasADi object): the grid, the hook loads drawn,
and every window metric of the engine for every run of every cell (run 0: the nominal hook load;
run k + 1: realisation k). :meth:`MapResult.cells` gives the figures a driller reads per cell:

- the nominal run's metrics, every one the engine returns (``stick_slip_severity``,
  ``mean_rop_m_per_s``, ``mean_rop_m_per_h``, ``max_top_drive_torque_n_m``,
  ``max_contact_force_n``, ...) and ``max_wob_over_critical`` = max WOB / f_c,cr(U_i), the
  buckling measure of docs/optimization.md "Limits"; with stresses (``MapStudy.stresses``) also
  those of ``simulate --stresses`` (``max_von_mises_pa``, ``max_von_mises_x_m``,
  ``fatigue_damage_per_hour``, ``fatigue_hot_spot_x_m``; a map without them has no such keys);
- with samples, over the realisations that ran to the end: ``expected_<metric>`` for every metric
  (the ``mean_`` of a time mean dropped: ``expected_rop_m_per_s`` is E[mean ROP]),
  ``p_stick_slip`` = P(severity > :data:`~drillopt.maps.study.STICK_SLIP_LEVEL`),
  ``p_buckling`` = P(max WOB / f_c,cr > :data:`~drillopt.maps.study.BUCKLING_LEVEL`), and the
  counts of completed and failed ones.

The levels are the default limits of a study file (docs/optimization.md "Limits"): stick-slip
severity 0.5 and WOBmax / f_c,cr = 1.

A result is saved and read back exactly: :meth:`to_dict` / :meth:`from_dict` (JSON-ready; NaN
as None), :meth:`save` (a JSON file) and :meth:`load` (that file, or the map's Zarr store).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.maps.study import BUCKLING_LEVEL, STICK_SLIP_LEVEL
from drillopt.uq.scenarios import STATUS

#: the arrays of a result besides the metrics: name -> dtype
ARRAYS = {
    "bit_force": "f8",
    "rotary_speed": "f8",
    "hook_load_deviation": "f8",
    "hook_load": "f8",
    "status": "i1",
    "failure_time": "f8",
    "row_compute_time": "f8",
}

__all__ = ["MapResult", "expected_name"]


def expected_name(metric: str) -> str:
    """The name of a metric's expectation over the samples: ``expected_`` and the metric, with
    the ``mean_`` of a time mean dropped (``mean_rop_m_per_s`` -> ``expected_rop_m_per_s``)."""
    return "expected_" + (metric[5:] if metric.startswith("mean_") else metric)


def _plain(x: Any) -> Any:
    """NumPy data as lists and numbers, NaN and infinities as None."""
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _array(x: Any, dtype: str) -> np.ndarray:
    """A list of :func:`_plain` back as an array (None -> NaN)."""
    if dtype.startswith("f"):
        return np.array(x, dtype=object).astype(float) if x != [] else np.array([], float)
    return np.array(x, dtype=dtype)


class MapResult:
    """An operating map's numbers (plain data).

    Parameters
    ----------
    spec : dict
        The map's spec (:meth:`drillopt.maps.study.MapStudy.spec`).
    critical_bit_force_n : float
        f_c,cr(U_i) of the model at the map's flow (N).
    arrays : dict
        The arrays of :data:`ARRAYS`.
    metrics : dict
        name -> (wob, rpm, run) array of each engine metric.
    wall_time_s : float
        Wall time of the last run on the map (s).
    store : str, optional
        The Zarr store the map lives in.
    """

    def __init__(
        self,
        spec: dict[str, Any],
        critical_bit_force_n: float,
        arrays: dict[str, np.ndarray],
        metrics: dict[str, np.ndarray],
        wall_time_s: float = float("nan"),
        store: str | None = None,
    ) -> None:
        self.spec = spec
        self.critical_bit_force_n = float(critical_bit_force_n)
        self.arrays = {k: np.asarray(arrays[k]).astype(d, copy=False) for k, d in ARRAYS.items()}
        self.metric_arrays = {k: np.asarray(v, float) for k, v in metrics.items()}
        self.wall_time_s = float(wall_time_s)
        self.store = store

    # -- reading -----------------------------------------------------------------------------
    @classmethod
    def from_group(cls, group, store: str | None = None) -> MapResult:
        """The map held by a Zarr group (:mod:`drillopt.maps.store`), read into memory."""
        spec = dict(group.attrs["drillopt_map"])
        return cls(
            spec,
            group.attrs["critical_bit_force_n"],
            {k: np.asarray(group[k][:]) for k in ARRAYS},
            {m: np.asarray(group[f"metric_{m}"][:]) for m in spec["metrics"]},
            group.attrs.get("last_wall_time_s", float("nan")),
            store,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MapResult:
        """A map from its Zarr store (a folder) or from a file written by :meth:`save`."""
        p = Path(path)
        if (p / "zarr.json").exists():
            import zarr

            group = zarr.open_group(store=str(p), mode="r")
            if "drillopt_map" not in group.attrs:
                raise ValueError(f"path: got {str(p)!r}, a Zarr store that holds no drillopt map")
            return cls.from_group(group, str(p))
        if not p.is_file():
            raise FileNotFoundError(
                f"path: got {str(p)!r}, expected a map's Zarr store or a JSON file of "
                "MapResult.save"
            )
        return cls.from_dict(json.loads(p.read_text()))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dict` as JSON (atomically, :func:`drillopt.io.atomic.write_atomic`)."""
        from drillopt.io.atomic import write_atomic

        text = json.dumps(self.to_dict(), allow_nan=False)
        return write_atomic(path, lambda tmp: tmp.write_text(text))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, numbers, None for NaN) that :meth:`from_dict` reads back exactly."""
        return {
            "spec": self.spec,
            "critical_bit_force_n": self.critical_bit_force_n,
            "arrays": {k: _plain(v) for k, v in self.arrays.items()},
            "metrics": {k: _plain(v) for k, v in self.metric_arrays.items()},
            "wall_time_s": _plain(self.wall_time_s),
            "store": self.store,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MapResult:
        spec = data["spec"]
        n_w, n_r = len(spec["bit_forces_n"]), len(spec["rotary_speeds_rad_per_s"])
        shapes = {
            "bit_force": (n_w,),
            "rotary_speed": (n_r,),
            "hook_load_deviation": (n_w, 1 + spec["samples"]),
            "hook_load": (n_w, 1 + spec["samples"]),
            "status": (n_w, n_r, 1 + spec["samples"]),
            "failure_time": (n_w, n_r, 1 + spec["samples"]),
            "row_compute_time": (n_w,),
        }
        arrays = {k: _array(data["arrays"][k], d).reshape(shapes[k]) for k, d in ARRAYS.items()}
        metrics = {k: _array(v, "f8").reshape(shapes["status"]) for k, v in data["metrics"].items()}
        wall = data.get("wall_time_s")
        return cls(
            spec,
            data["critical_bit_force_n"],
            arrays,
            metrics,
            float("nan") if wall is None else wall,
            data.get("store"),
        )

    # -- the grid ----------------------------------------------------------------------------
    @property
    def metric_names(self) -> tuple[str, ...]:
        return tuple(self.spec["metrics"])

    @property
    def bit_forces(self) -> np.ndarray:
        """(wob,) bit forces f_c (N)."""
        return self.arrays["bit_force"]

    @property
    def rotary_speeds(self) -> np.ndarray:
        """(rpm,) top-drive speeds Omega (rad/s)."""
        return self.arrays["rotary_speed"]

    @property
    def rpm(self) -> np.ndarray:
        """(rpm,) top-drive speeds in rpm."""
        from drillopt.io.units import to_unit

        return np.array([to_unit(float(w), "rad/s", "rpm") for w in self.rotary_speeds])

    @property
    def shape(self) -> tuple[int, int]:
        return self.bit_forces.size, self.rotary_speeds.size

    @property
    def seed(self) -> int:
        return int(self.spec["seed"])

    @property
    def samples(self) -> int:
        return int(self.spec["samples"])

    @property
    def status(self) -> np.ndarray:
        """(wob, rpm, run) status of every run (-1 not run, 0 ok, 1 diverged, 2 not converged)."""
        return self.arrays["status"]

    @property
    def complete(self) -> bool:
        return bool((self.status >= 0).all())

    def metric(self, name: str) -> np.ndarray:
        """(wob, rpm, run) values of an engine metric."""
        if name not in self.metric_arrays:
            raise KeyError(f"name: got {name!r}, expected one of {list(self.metric_arrays)}")
        return self.metric_arrays[name]

    def nominal(self, name: str) -> np.ndarray:
        """(wob, rpm) values of a metric, or of ``max_wob_over_critical``, at the nominal hook
        load (run 0)."""
        if name == "max_wob_over_critical":
            return self.metric("max_wob_n")[..., 0] / self.critical_bit_force_n
        return self.metric(name)[..., 0]

    def sampled(self, name: str) -> np.ndarray:
        """(wob, rpm, samples) values over the realisations (NaN for a failed one)."""
        if name == "max_wob_over_critical":
            return self.metric("max_wob_n")[..., 1:] / self.critical_bit_force_n
        return self.metric(name)[..., 1:]

    def probability(self, name: str, level: float) -> np.ndarray:
        """(wob, rpm) fraction of the completed realisations whose ``name`` exceeds ``level``
        (NaN where none completed)."""
        ok = self.status[..., 1:] == STATUS["ok"]
        above = (self.sampled(name) > level) & ok
        n = ok.sum(axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, above.sum(axis=-1) / n, np.nan)

    def expected(self, name: str) -> np.ndarray:
        """(wob, rpm) mean of ``name`` over the completed realisations (NaN where none)."""
        ok = self.status[..., 1:] == STATUS["ok"]
        v = np.where(ok, self.sampled(name), 0.0)
        n = ok.sum(axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, v.sum(axis=-1) / n, np.nan)

    # -- the cells ---------------------------------------------------------------------------
    def cells(self) -> list[dict[str, Any]]:
        """One dict per cell, WOB row by row (module docstring); NaN where a run failed or did
        not run yet."""
        rpm = self.rpm
        names = self.metric_names
        nominal = {m: self.nominal(m) for m in (*names, "max_wob_over_critical")}
        st = self.status
        fail = self.arrays["failure_time"]
        S = self.samples
        if S:
            ok = st[..., 1:] == STATUS["ok"]
            done = st[..., 1:] >= 0
            exp = {expected_name(m): self.expected(m) for m in (*names, "max_wob_over_critical")}
            p_ss = self.probability("stick_slip_severity", STICK_SLIP_LEVEL)
            p_bk = self.probability("max_wob_over_critical", BUCKLING_LEVEL)
        out = []
        for i, f_c in enumerate(self.bit_forces):
            for j, omega in enumerate(self.rotary_speeds):
                cell: dict[str, Any] = {
                    "wob_n": float(f_c),
                    "wob_kn": float(f_c) / 1e3,
                    "rpm": float(rpm[j]),
                    "rotary_speed_rad_per_s": float(omega),
                    "status": _status_name(int(st[i, j, 0])),
                    "failure_time_s": float(fail[i, j, 0]),
                }
                for m, v in nominal.items():
                    cell[m] = float(v[i, j])
                if S:
                    for m, v in exp.items():
                        cell[m] = float(v[i, j])
                    cell["p_stick_slip"] = float(p_ss[i, j])
                    cell["p_buckling"] = float(p_bk[i, j])
                    cell["samples_completed"] = int(ok[i, j].sum())
                    cell["samples_failed"] = int((done[i, j] & ~ok[i, j]).sum())
                out.append(cell)
        return out

    def summary(self) -> dict[str, Any]:
        """The plain data of ``drillopt map --json`` (NaN as None): the cells, the grid, the
        run's options (``top_drive``: "ideal", or the tuning of the controlled top drive), the
        seed and the timings."""
        from drillopt.io.casefile import load_case
        from drillopt.io.units import to_unit

        spec = self.spec
        opts = spec["options"]
        case = load_case(spec["case"])
        st = self.status
        u_in = spec["inlet_velocity_m_per_s"]
        flow = u_in * case.sections[0].inner_area
        nonlinear = opts["nonlinear"]
        if nonlinear is None:
            nonlinear = case.model.nonlinear_forces
        top_drive = opts.get("top_drive")  # None: the case's [top_drive]
        if top_drive is None:
            top_drive = case.top_drive.tuning if case.top_drive.controlled else "ideal"
        out = {
            "cells": self.cells(),
            "grid": {
                "shape": list(self.shape),
                "wob_n": self.bit_forces.tolist(),
                "rpm": self.rpm.tolist(),
                "rotary_speed_rad_per_s": self.rotary_speeds.tolist(),
                "inlet_velocity_m_per_s": u_in,
                "flow_rate_m3_per_s": flow,
                "flow_gpm": to_unit(flow, "m^3/s", "gpm"),
                "critical_bit_force_n": self.critical_bit_force_n,
                "stick_slip_level": STICK_SLIP_LEVEL,
                "buckling_level": BUCKLING_LEVEL,
            },
            "case": case.name,
            "seed": self.seed,
            "sigma_n": spec["sigma_n"],
            "samples": self.samples,
            "t_end_s": opts["t_end"],
            "dt_s": opts["dt"],
            "start": opts["start"],
            "window_s": spec["window"] or [0.0, opts["t_end"]],
            "nonlinear_forces": bool(nonlinear),
            "top_drive": top_drive,
            "metrics": list(self.metric_names),
            "runs": int(st.size),
            "completed": int((st == STATUS["ok"]).sum()),
            "failed": int((st > 0).sum()),
            "not_run": int((st < 0).sum()),
            "wall_time_s": self.wall_time_s,
            "compute_time_s": float(self.arrays["row_compute_time"].sum()),
            "store": self.store,
        }
        return _plain(out)

    def plot(
        self,
        directory: str | os.PathLike[str],
        rated_torque_n_m: float | None = None,
        rated_power_w: float | None = None,
    ) -> list[Path]:
        """The heat maps as PNGs in ``directory`` (:func:`drillopt.maps.plots.plot_map`)."""
        from drillopt.maps.plots import plot_map

        return plot_map(self, directory, rated_torque_n_m, rated_power_w)


def _status_name(code: int) -> str:
    return {v: k for k, v in STATUS.items()}.get(code, str(code))
