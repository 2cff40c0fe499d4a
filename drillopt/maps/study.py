"""What defines an operating map: the case, the WOB x rpm grid, the flow, the run, the hook load.

A :class:`MapStudy` is plain data. Every cell (i, j) of the grid, bit force f_c,i and rotary
speed Omega_j, is simulated at the nominal hook load W_0 = w_0 = w_2 - f_c,i (run 0 of the cell,
the run of ``drillopt simulate`` at that setpoint) and, with a hook-load dispersion sigma, at
``samples`` random hook loads (runs 1..S): realisation k of every cell draws W_0 from the
maximum-entropy Beta law of its bit force (docs/model.md section 8) with the generator
``SeedSequence(seed, spawn_key=(k,))`` (:func:`drillopt.uq.laws.realisation_rng`), that is the
draws of realisation k of ``drillopt montecarlo --seed SEED`` at that setpoint. The cells share
their random numbers (common random numbers): the differences between two cells are those of
the setpoints, not of the draws, and a cell with samples is exactly a Monte Carlo study of the
same seed. The numbers depend on (seed, k) only, not on the batches or the workers.

The runs of one WOB row share the bit force, hence the matrices of the reduced model
(docs/model.md section 7): they advance in lockstep in the batch kernel of
:mod:`drillopt.dynamics.kernel`, each column with its own Omega and hook-load deviation. A row's
columns (rpm j, run r) are numbered j (1 + S) + r and cut into batches of ``batch`` columns.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.dynamics.engine import check_window
from drillopt.dynamics.kernel import initial_accumulators, window_metrics
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.casefile import case_to_dict, load_case
from drillopt.optim.limits import BUCKLING, STICK_SLIP
from drillopt.uq.laws import HookLoadBeta

#: format version of a map's store
MAP_STORE_VERSION = 1
#: stick-slip severity above which a run counts as in stick-slip: the default stick-slip limit of
#: a study file (docs/optimization.md "Limits")
STICK_SLIP_LEVEL = float(STICK_SLIP.file.max)
#: max WOB / f_c,cr above which a run counts as buckled: the default buckling limit of a study
#: file (docs/optimization.md "Limits")
BUCKLING_LEVEL = float(BUCKLING.file.max)
#: largest batch the default batching makes (a longer row is cut into equal batches)
MAX_AUTO_BATCH = 32
#: largest batch the default batching makes for a map with stresses: each run's states are kept
#: in the worker until the batch ends (3n doubles per step, 7.7 MB per 20 s run of the seed's
#: 32 modes at dt = 2 ms), and the post-processing, not the kernel, sets the time per run
MAX_STRESS_BATCH = 8


def engine_metric_names(dt: float) -> tuple[str, ...]:
    """The names of the window metrics the engine returns for every run
    (:func:`drillopt.dynamics.kernel.window_metrics`), in its order.

    Read from the kernel itself (its metrics of the start accumulators of one column), so that
    a metric added to the kernel is a column of the map without a change here.
    """
    names = window_metrics(initial_accumulators(1), np.ones(1), float(dt))
    return tuple(names)


def default_batch(columns: int, largest: int = MAX_AUTO_BATCH) -> int:
    """Columns per batch when none is given: a whole row of ``columns`` if it has at most
    ``largest`` (:data:`MAX_AUTO_BATCH`, or :data:`MAX_STRESS_BATCH` for a map with stresses),
    else the row cut into equal batches of at most that many."""
    parts = -(-columns // int(largest))
    return -(-columns // parts)


def map_metric_names(dt: float, stresses: bool = False) -> tuple[str, ...]:
    """The per-run figures of a map: the engine's window metrics (:func:`engine_metric_names`)
    and, with ``stresses``, those of ``simulate --stresses``
    (:data:`drillopt.lateral.stress.SUMMARY_KEYS`)."""
    from drillopt.lateral.stress import SUMMARY_KEYS

    return engine_metric_names(dt) + (tuple(SUMMARY_KEYS) if stresses else ())


@dataclass(frozen=True)
class MapStudy:
    """An operating map (plain data; the seed is part of it).

    Parameters
    ----------
    case : Case
        The drill-string case (its operating point is the modal basis' reference).
    bit_forces : tuple of float
        The WOB axis: bit forces f_c (N), increasing.
    rotary_speeds : tuple of float
        The rpm axis: top-drive speeds Omega (rad/s), increasing.
    options : DynamicsOptions
        Time step, end time, start, force options and top drive (``top_drive``) of every run;
        all part of :meth:`key` (a store of another top drive is not resumed).
    inlet_velocity : float, optional
        The flow as the inlet velocity U_i (m/s); default the case's.
    window : (float, float), optional
        Window of the metrics (s; default the whole run).
    sigma : float, optional
        Standard deviation of the hook load (N); None: the nominal runs only.
    samples : int
        Random hook loads per cell (with ``sigma``; 0 without).
    seed : int
        Seed of the draws (>= 0), stored with the results.
    batch : int, optional
        Columns per kernel batch (default :func:`default_batch` of a row). It does not change
        the numbers, so it is not part of :meth:`key`.
    stresses : bool
        Also the stresses and fatigue of every run (the figures of ``simulate --stresses``:
        max von Mises stress and where, the fatigue damage rate and its hot spot, over the
        window; docs/lateral.md sections 6-7). Part of :meth:`key` when True; a map without
        them has the spec (and the key) it had before the option existed.
    """

    case: Case
    bit_forces: tuple[float, ...]
    rotary_speeds: tuple[float, ...]
    options: DynamicsOptions = dataclasses.field(default_factory=DynamicsOptions)
    inlet_velocity: float | None = None
    window: tuple[float, float] | None = None
    sigma: float | None = None
    samples: int = 0
    seed: int = 0
    batch: int | None = None
    stresses: bool = False

    def __post_init__(self) -> None:
        for name in ("bit_forces", "rotary_speeds"):
            vals = tuple(float(v) for v in getattr(self, name))
            object.__setattr__(self, name, vals)
            if not vals:
                raise ValueError(f"{name}: got no values, expected at least one")
            if not all(math.isfinite(v) for v in vals):
                raise ValueError(f"{name}: got {list(vals)!r}, expected finite values")
            if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
                raise ValueError(f"{name}: got {list(vals)!r}, expected increasing values")
        if min(self.bit_forces) < 0:
            raise ValueError(f"bit_forces: got {min(self.bit_forces)!r} N, expected >= 0")
        if min(self.rotary_speeds) <= 0:
            raise ValueError(f"rotary_speeds: got {min(self.rotary_speeds)!r} rad/s, expected > 0")
        u = self.inlet_velocity
        if u is not None and not (math.isfinite(u) and u >= 0):
            raise ValueError(f"inlet_velocity: got {u!r} m/s, expected a finite value >= 0")
        for name in ("samples", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name}: got {v!r}, expected an integer >= 0")
        if self.sigma is None and self.samples:
            raise ValueError(
                f"samples: got {self.samples!r} without sigma, expected a hook-load sigma with "
                "the samples (or samples = 0)"
            )
        if self.sigma is not None:
            if self.samples < 1:
                raise ValueError(
                    f"samples: got {self.samples!r} with sigma, expected an integer >= 1"
                )
            for f_c in self.bit_forces:  # every row's law is valid (sigma, 0 < f_c < w2 - w1)
                self.hook_load_model(f_c)
        b = self.batch
        if b is not None and (isinstance(b, bool) or not isinstance(b, (int, np.integer)) or b < 1):
            raise ValueError(f"batch: got {b!r}, expected an integer >= 1")
        if self.window is not None:
            t_end = self.options.n_steps * self.options.dt
            object.__setattr__(self, "window", check_window(self.window, t_end))
        if not isinstance(self.stresses, (bool, np.bool_)):
            raise ValueError(f"stresses: got {self.stresses!r}, expected True or False")
        object.__setattr__(self, "stresses", bool(self.stresses))
        if self.stresses:
            self.check_stress_window()

    def check_stress_window(self) -> None:
        """The window of the stresses holds two saved steps at least (the rainflow count of
        :func:`drillopt.lateral.stress.modal_stresses` needs a history), checked before any run.

        Raises
        ------
        ValueError
            Naming ``window``, its ends and the time step.
        """
        o = self.options
        t = np.arange(o.n_steps + 1) * o.dt
        t_a, t_b = (float(t[0]), float(t[-1])) if self.window is None else self.window
        inside = int(((t >= t_a - 1e-12) & (t <= t_b + 1e-12)).sum())
        if inside < 2:
            raise ValueError(
                f"window: got [{t_a:g}, {t_b:g}] s with stresses, expected a window that holds "
                f"at least two steps of dt = {o.dt:g} s (it holds {inside}): the stresses' "
                "fatigue counts the cycles of a history"
            )

    # -- the grid ----------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(WOB values, rpm values)."""
        return len(self.bit_forces), len(self.rotary_speeds)

    @property
    def runs(self) -> int:
        """Runs per cell: the nominal one and the samples."""
        return 1 + int(self.samples)

    @property
    def flow(self) -> float:
        """The inlet velocity U_i of every run (m/s), the case's unless given."""
        fl = self.case.fluid.inlet_velocity
        return float(fl if self.inlet_velocity is None else self.inlet_velocity)

    @property
    def row_columns(self) -> int:
        """Columns (runs) of one WOB row: every rpm value times the runs per cell."""
        return len(self.rotary_speeds) * self.runs

    @property
    def batch_size(self) -> int:
        """Columns per batch (``batch`` or :func:`default_batch`, at most
        :data:`MAX_STRESS_BATCH` with stresses)."""
        if self.batch is not None:
            return int(self.batch)
        largest = MAX_STRESS_BATCH if self.stresses else MAX_AUTO_BATCH
        return default_batch(self.row_columns, largest)

    @property
    def metric_names(self) -> tuple[str, ...]:
        """The per-run figures stored for every run (:func:`map_metric_names`)."""
        return map_metric_names(self.options.dt, self.stresses)

    def batches(self) -> list[tuple[int, np.ndarray]]:
        """Every batch as (row i, the row's column indices): rows in order, each cut into
        consecutive batches of :attr:`batch_size` columns."""
        B, C = self.batch_size, self.row_columns
        return [
            (i, np.arange(s, min(s + B, C)))
            for i in range(len(self.bit_forces))
            for s in range(0, C, B)
        ]

    def column_cell(self, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rpm index j, run index r) of row columns c = j (1 + S) + r."""
        c = np.asarray(columns)
        return c // self.runs, c % self.runs

    # -- the hook load -----------------------------------------------------------------------
    def hook_load_model(self, bit_force: float) -> HookLoadBeta:
        """The Beta law of W_0 at bit force ``bit_force`` (mean w_0 = w_2 - f_c, this sigma)."""
        if self.sigma is None:
            raise ValueError("sigma: got None, expected a hook-load sigma for the law")
        return HookLoadBeta.from_case(self.case, sigma=self.sigma, bit_force=bit_force)

    def deviations(self) -> np.ndarray:
        """(WOB values, runs) hook-load deviations dW = W_0 - w_0 (N): 0 for run 0, and for run
        k + 1 realisation k of the row's law, drawn from ``SeedSequence(seed, spawn_key=(k,))``
        (the same draws as a Monte Carlo study with this seed at that bit force)."""
        out = np.zeros((len(self.bit_forces), self.runs))
        if self.samples:
            for i, f_c in enumerate(self.bit_forces):
                law = self.hook_load_model(f_c)
                out[i, 1:] = law.sample_realisations(self.seed, np.arange(self.samples)) - law.w0
        return out

    # -- identity ----------------------------------------------------------------------------
    def spec(self) -> dict[str, Any]:
        """The study as JSON-friendly plain data (:meth:`from_spec` inverts it); with the names
        of the per-run figures (the engine's metrics, and the stresses'), so that a store written
        by another engine is not resumed. ``stresses`` is there only when True (the spec of a
        map without them is that of the maps before the option)."""
        spec = {
            "map_store_version": MAP_STORE_VERSION,
            "case": case_to_dict(self.case),
            "bit_forces_n": list(self.bit_forces),
            "rotary_speeds_rad_per_s": list(self.rotary_speeds),
            "inlet_velocity_m_per_s": self.flow,
            "options": dataclasses.asdict(self.options),
            "window": None if self.window is None else [float(w) for w in self.window],
            "sigma_n": None if self.sigma is None else float(self.sigma),
            "samples": int(self.samples),
            "seed": int(self.seed),
            "metrics": list(self.metric_names),
        }
        if self.stresses:
            spec["stresses"] = True
        return spec

    @classmethod
    def from_spec(cls, spec: dict[str, Any], batch: int | None = None) -> MapStudy:
        return cls(
            case=load_case(spec["case"]),
            bit_forces=tuple(spec["bit_forces_n"]),
            rotary_speeds=tuple(spec["rotary_speeds_rad_per_s"]),
            options=DynamicsOptions(**spec["options"]),
            inlet_velocity=spec["inlet_velocity_m_per_s"],
            window=None if spec["window"] is None else tuple(spec["window"]),
            sigma=spec["sigma_n"],
            samples=spec["samples"],
            seed=spec["seed"],
            batch=batch,
            stresses=bool(spec.get("stresses", False)),
        )

    def key(self) -> str:
        """Hash of :meth:`spec`: two maps with the same key compute the same numbers."""
        text = json.dumps(self.spec(), sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]


def critical_bit_force(case: Case, inlet_velocity: float) -> float:
    """The critical bit force f_c,cr (N) of the case's model at the inlet velocity U_i: above it
    the string is buckled and its reduced model is not valid (docs/model.md section 5)."""
    from drillopt.fe.assembly import assemble
    from drillopt.reduced.prestress import critical_bit_force as f_cr

    fe = assemble(case)
    return float(f_cr(fe, fe.fluid(inlet_velocity)))


def check_bit_forces(study: MapStudy, f_cr: float, name: str = "wob") -> None:
    """Refuse a grid with a bit force at or above f_c,cr, naming every such value.

    Raises
    ------
    ValueError
        Naming ``name``, the values and the limit; nothing has been run.
    """
    bad = [f for f in study.bit_forces if not f < f_cr]
    if bad:
        vals = ", ".join(f"{f / 1e3:g} kN" for f in bad)
        raise ValueError(
            f"{name}: got {vals}, expected bit forces below the critical bit force f_c,cr = "
            f"{f_cr / 1e3:.4g} kN of the model at the flow U_i = {study.flow:.4g} m/s: above it "
            "the string is buckled and its reduced model is not valid (docs/model.md section "
            "5); no cell was run"
        )


__all__ = [
    "BUCKLING_LEVEL",
    "MAP_STORE_VERSION",
    "MAX_AUTO_BATCH",
    "MAX_STRESS_BATCH",
    "STICK_SLIP_LEVEL",
    "MapStudy",
    "check_bit_forces",
    "critical_bit_force",
    "default_batch",
    "engine_metric_names",
    "map_metric_names",
]
