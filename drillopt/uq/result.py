"""The result of a Monte Carlo study: its store read back as plain arrays, statistics, figures."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.reduced.setpoint import hook_load_report
from drillopt.uq.scenarios import METRICS, SERIES, STATUS
from drillopt.uq.study import MonteCarloStudy

#: the quantities of the seed's figures (Figs. 2-5)
QUANTITIES = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")


class MonteCarloResult:
    """A Monte Carlo study's store: plain arrays, with the study's spec and seed.

    Open a saved one with :meth:`load`. Series are read lazily (``result.series("rop")`` is a
    Zarr array; slice it, or use :meth:`statistics`, which reads blocks of time).
    """

    def __init__(self, group, path: str | None = None) -> None:
        self.group = group
        self.path = path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MonteCarloResult:
        import zarr

        p = Path(path)
        if not (p / "zarr.json").exists():
            raise FileNotFoundError(f"path: got {str(p)!r}, expected a drillopt Zarr store")
        return cls(zarr.open_group(store=str(p), mode="r"), str(p))

    @property
    def spec(self) -> dict[str, Any]:
        return dict(self.group.attrs["drillopt_study"])

    @property
    def study(self) -> MonteCarloStudy:
        return MonteCarloStudy.from_spec(self.spec)

    @property
    def seed(self) -> int:
        return int(self.spec["seed"])

    @property
    def samples(self) -> int:
        return int(self.spec["samples"])

    @property
    def time(self) -> np.ndarray:
        return np.asarray(self.group["time"][:])

    @property
    def status(self) -> np.ndarray:
        return np.asarray(self.group["status"][:])

    @property
    def done(self) -> np.ndarray:
        """Realisations stored (whatever their status)."""
        return self.status >= 0

    @property
    def ok(self) -> np.ndarray:
        """Realisations stored that ran to the end."""
        return self.status == STATUS["ok"]

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    @property
    def hook_load(self) -> np.ndarray:
        return np.asarray(self.group["hook_load"][:])

    @property
    def hook_load_deviation(self) -> np.ndarray:
        return np.asarray(self.group["hook_load_deviation"][:])

    def series(self, name: str):
        if name not in SERIES and name != "iterations":
            raise KeyError(f"name: got {name!r}, expected one of {(*SERIES, 'iterations')}")
        return self.group[name]

    def metrics(self) -> dict[str, np.ndarray]:
        """name -> (N,) per-realisation metrics (:data:`~drillopt.uq.scenarios.METRICS`, and
        ``max_von_mises_pa`` when the study computed the stresses, ``fatigue_damage_per_hour``
        and ``fatigue_hot_spot_x_m`` when it counted the fatigue)."""
        lateral = ("max_von_mises_pa", "fatigue_damage_per_hour", "fatigue_hot_spot_x_m")
        names = (*METRICS, *(n for n in lateral if f"metric_{n}" in self.group))
        return {name: np.asarray(self.group[f"metric_{name}"][:]) for name in names}

    def statistics(
        self,
        name: str,
        levels: tuple[float, ...] = (0.025, 0.975),
        window: tuple[float, float] | None = None,
    ):
        """Mean, standard deviation, quantile envelopes and dispersion of one series over the
        realisations that ran to the end (:func:`drillopt.uq.ensemble.ensemble_statistics`)."""
        from drillopt.uq.ensemble import ensemble_statistics

        if window is None and self.spec["window"] is not None:
            window = tuple(self.spec["window"])
        return ensemble_statistics(
            self.series(name), self.time, name=name, levels=levels, window=window, done=self.ok
        )

    def convergence(
        self, names: tuple[str, ...] = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
    ):
        """conv(N) of the vector of ``names``, each scaled by its RMS over the ensemble."""
        from drillopt.uq.ensemble import convergence_curve

        ys = [self.series(n) for n in names]
        ok = self.ok
        scales = []
        for y in ys:
            first = np.asarray(y[np.flatnonzero(ok)[: min(50, int(ok.sum()))], :])
            scales.append(float(np.sqrt(np.nanmean(first**2))) or 1.0)
        return convergence_curve(ys, self.time, done=ok, scales=scales)

    def summary(
        self,
        names: tuple[str, ...] = QUANTITIES,
        levels: tuple[float, ...] = (0.025, 0.975),
    ) -> dict[str, Any]:
        """Plain-data summary: the study, dispersions of ``names`` (docs/model.md section 9) and the
        ensemble mean, standard deviation and standard error of every metric.

        The hook load is stated as every output states it
        (:func:`drillopt.reduced.setpoint.hook_load_report`): ``hook_load_n`` the model's at
        the setpoint (a realisation's is ``hook_load_n`` + W_0 - w_0), and ``hook_load_law``
        the law the realisations W_0 were drawn from, with their sample mean and standard
        deviation (``sample_mean_n``, ``sample_std_n``)."""
        spec = self.spec
        study = MonteCarloStudy.from_spec(spec)
        ok = self.ok
        out: dict[str, Any] = {
            "samples": self.samples,
            "seed": self.seed,
            "stored": int(self.done.sum()),
            "completed": int(ok.sum()),
            "failed": int((self.done & ~ok).sum()),
            "sigma_n": spec["sigma_n"],
            "bit_force_n": spec["bit_force_n"],
            "rotary_speed_rad_per_s": spec["rotary_speed_rad_per_s"],
            "inlet_velocity_m_per_s": spec["inlet_velocity_m_per_s"],
            "t_end_s": spec["options"]["t_end"],
            "dt_s": spec["options"]["dt"],
            "nonlinear_forces": study.nonlinear_forces,
            "kinematics": study.kinematics,
            "wall_time_s": self.wall_time_s(),
            "compute_time_s": float(np.nansum(self.group["batch_wall_time"][:])),
            "store": self.path,
        }
        # the model's hook load at the setpoint, and apart from it the hook-load law, whose
        # draws W_0 the store's "hook_load" holds (docs/model.md section 8)
        f_c, u_in = spec["bit_force_n"], spec["inlet_velocity_m_per_s"]
        out.update(hook_load_report(study.case, f_c, u_in))
        hook = self.hook_load[self.done]
        out["hook_load_law"]["sample_mean_n"] = float(hook.mean()) if hook.size else float("nan")
        out["hook_load_law"]["sample_std_n"] = (
            float(hook.std(ddof=1)) if hook.size > 1 else float("nan")
        )
        # the other uncertain inputs (drillopt.uq.inputs): each law and its draws' statistics
        # (SI: the unit of each parameter, drillopt.uq.inputs.INPUT_UNITS)
        if study.inputs:  # a hook-load-only study's summary is unchanged
            out["inputs"] = {}
        for u in study.inputs:
            x = np.asarray(self.group[f"input_{u.parameter}"][:])[self.done]
            out["inputs"][u.parameter] = {
                "law": u.law.to_dict(),
                "sample_mean": float(x.mean()) if x.size else float("nan"),
                "sample_std": float(x.std(ddof=1)) if x.size > 1 else float("nan"),
            }
        if ok.sum() >= 2:
            for name in names:
                st = self.statistics(name, levels=levels)
                out[name] = {
                    "mean_dispersion": float(st.mean_dispersion),
                    "max_dispersion": float(st.max_dispersion),
                    "window_s": [float(w) for w in st.window],
                }
        met = self.metrics()
        out["metrics"] = {}
        for name, v in met.items():
            v = v[ok]
            if v.size >= 2:
                out["metrics"][name] = {
                    "mean": float(v.mean()),
                    "std": float(v.std(ddof=1)),
                    "standard_error": float(v.std(ddof=1) / np.sqrt(v.size)),
                    "min": float(v.min()),
                    "max": float(v.max()),
                }
        return out

    def plot(self, directory: str | os.PathLike[str], levels=(0.025, 0.975)) -> list[Path]:
        """The seed's figures (Figs. 2-5) and the convergence curve, as PNGs in ``directory``:
        ``envelope_<quantity>.png`` (mean and 95 % band, with five sample paths),
        ``dispersion.png``, ``convergence.png``, ``hook_load.png`` (sampled W_0 against the
        Beta density)."""
        from drillopt.uq.plots import plot_convergence, plot_dispersion, plot_envelope

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        written = []
        stats = []
        ok_idx = np.flatnonzero(self.ok)
        sigma = self.spec["sigma_n"]
        for name in QUANTITIES:
            st = self.statistics(name, levels=levels)
            stats.append(st)
            path = d / f"envelope_{name}.png"
            fig = plot_envelope(st, samples=np.asarray(self.series(name)[ok_idx[:5], :]))
            fig.axes[0].set_title(
                f"{len(ok_idx)} realisations, sigma = {sigma / 1e3:g} kN: mean and "
                f"{100 * (levels[-1] - levels[0]):g} % envelope"
            )
            fig.savefig(path, dpi=120)
            written.append(path)
        fig = plot_dispersion(stats)
        fig.axes[0].set_title(f"dispersion std / |mean|, sigma = {sigma / 1e3:g} kN")
        fig.savefig(d / "dispersion.png", dpi=120)
        written.append(d / "dispersion.png")
        n, conv = self.convergence()
        fig = plot_convergence(n, conv, ylabel="conv(N) (scaled ROP, bit speed, TOB, FOB)")
        fig.savefig(d / "convergence.png", dpi=120)
        written.append(d / "convergence.png")
        written.append(self._plot_hook_load(d / "hook_load.png"))
        return written

    def _plot_hook_load(self, path: Path) -> Path:
        from matplotlib.figure import Figure

        law = self.study.hook_load_model()
        w = self.hook_load[self.done]
        fig = Figure(figsize=(6, 3.5))
        ax = fig.add_subplot()
        lo, hi = law.quantile(1e-4), law.quantile(1 - 1e-4)
        grid = np.linspace(lo, hi, 400)
        ax.hist(
            w / 1e3,
            bins=max(10, int(np.sqrt(w.size))),
            density=True,
            alpha=0.5,
            label=f"{w.size} samples",
        )
        ax.plot(
            grid / 1e3,
            law.pdf(grid) * 1e3,
            "k",
            label=(f"Beta(alpha = {law.alpha:.4g}, beta = {law.beta:.4g}) on ]w1, w2["),
        )
        ax.set_xlabel("hook load W_0 (kN)")
        ax.set_ylabel("density (1/kN)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        return path

    def wall_time_s(self) -> float:
        """Wall time of the last run_montecarlo call on this store (s)."""
        return float(self.group.attrs.get("last_wall_time_s", float("nan")))

    def to_xarray(self):
        """The store as an xarray Dataset (lazy)."""
        import xarray as xr

        if self.path is None:
            raise ValueError("to_xarray: this result lives in memory; give run_montecarlo a store")
        return xr.open_zarr(self.path, consolidated=False)


__all__ = ["QUANTITIES", "MonteCarloResult"]
