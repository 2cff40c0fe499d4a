"""What defines a Monte Carlo study of the random weight-on-hook (docs/model.md sections 8-9).

A :class:`MonteCarloStudy` is plain data: the case, the hook-load dispersion sigma, the number of
realisations, the seed, the dynamics options, the setpoint, the batch size, the saved steps and
the window of the statistics. Realisation k draws its hook load from
``numpy.random.SeedSequence(seed, spawn_key=(k,))`` alone, so the numbers do not depend on how the
realisations are split among batches and workers. :meth:`MonteCarloStudy.key` hashes the study:
a store holds the study whose key it carries.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import signal
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.io.casefile import case_to_dict, load_case
from drillopt.uq.inputs import UncertainInput, check_inputs, needs_single_batches
from drillopt.uq.laws import HookLoadBeta

#: format version of the store (2: the metrics max_top_drive_power_w and mean_mse_pa)
STORE_VERSION = 2


class StudyInterrupted(RuntimeError):
    """A study stopped before its end (Ctrl-C, SIGINT or SIGTERM); the store keeps every
    finished batch.

    Parameters
    ----------
    message : str
        What happened and what is stored (one line).
    done, total : int
        Runs stored, and runs of the study.
    store : str or None
        The store's path (None: in memory).
    signum : int, optional
        The signal that stopped the study (``signal.SIGINT`` for Ctrl-C and a plain
        KeyboardInterrupt, the default when None); a verb exits with 128 + ``signum``
        (:func:`drillopt.uq.executors.interrupt_status`).
    """

    def __init__(
        self,
        message: str,
        done: int,
        total: int,
        store: str | None,
        *,
        signum: int | None = None,
    ) -> None:
        super().__init__(message)
        self.done, self.total, self.store = done, total, store
        self.signum = int(signal.SIGINT if signum is None else signum)


@dataclass(frozen=True)
class MonteCarloStudy:
    """What defines a Monte Carlo study (plain data; the seed is part of it).

    Parameters
    ----------
    case : Case
        The drill-string case.
    sigma : float
        Standard deviation of the hook load (N); 0 keeps the hook load at its mean w_0.
    samples : int
        Number of realisations N.
    seed : int
        Study seed (>= 0); realisation k uses ``SeedSequence(seed, spawn_key=(k,))``.
    options : DynamicsOptions
        Time step, end time and force options.
    bit_force, rotary_speed, inlet_velocity : float, optional
        Setpoint in SI (N, rad/s, m/s); defaults from the case. The mean hook load is
        w_0 = w_2 - f_c.
    batch : int
        Realisations per batch.
    save_every : int
        Keep every ``save_every``-th step of the series.
    window : (float, float), optional
        Window of the per-realisation metrics and of the dispersion statistics (default: the
        whole run).
    inputs : tuple of UncertainInput
        Other uncertain inputs (:mod:`drillopt.uq.inputs`); realisation k draws input j from
        ``SeedSequence(seed, spawn_key=(k, inputs[j].spawn_key()))``. With an eccentricity among
        them the options get ``eccentricity_input=True``.
    stresses : bool
        Also each realisation's largest von Mises stress along the string
        (``metric_max_von_mises_pa``; the runs keep their states for it: slower).
    fatigue : bool
        Also (implies ``stresses``) each realisation's largest fatigue damage rate along the
        string over the window and where it is (``metric_fatigue_damage_per_hour``,
        ``metric_fatigue_hot_spot_x_m``; rainflow counting and Miner's rule on the case's S-N
        curve: about 0.5-1 s more per realisation).
    design : tuple of tuples, optional
        Explicit realisations instead of random draws (a sensitivity design): row k is
        (W_0, value of each input) in SI; ``samples`` must be its number of rows. The seed is
        then only a label.
    """

    case: Case
    sigma: float
    samples: int
    seed: int = 0
    options: DynamicsOptions = dataclasses.field(default_factory=DynamicsOptions)
    bit_force: float | None = None
    rotary_speed: float | None = None
    inlet_velocity: float | None = None
    batch: int = 16
    save_every: int = 1
    window: tuple[float, float] | None = None
    inputs: tuple[UncertainInput, ...] = ()
    design: tuple[tuple[float, ...], ...] | None = None
    stresses: bool = False
    fatigue: bool = False

    def __post_init__(self) -> None:
        for name in ("stresses", "fatigue"):
            flag = getattr(self, name)
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"{name}: got {flag!r}, expected True or False")
        if self.fatigue and not self.stresses:
            object.__setattr__(self, "stresses", True)
        for name in ("samples", "batch", "save_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}: got {v!r}, expected an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"seed: got {self.seed!r}, expected an integer >= 0")
        if self.seed < 0:
            raise ValueError(f"seed: got {self.seed!r}, expected an integer >= 0")
        if self.window is not None:
            t_end = self.options.n_steps * self.options.dt
            try:
                t_a, t_b = (float(w) for w in self.window)
            except (TypeError, ValueError):
                raise ValueError(
                    f"window: got {self.window!r}, expected two times (t_a, t_b) in s"
                ) from None
            if not (0.0 <= t_a < t_b <= t_end + 1e-12):
                raise ValueError(
                    f"window: got ({t_a!r}, {t_b!r}), expected 0 <= t_a < t_b <= t_end = "
                    f"{t_end:g} s"
                )
        if not (isinstance(self.sigma, (int, float, np.floating)) and self.sigma >= 0):
            raise ValueError(f"sigma: got {self.sigma!r}, expected a standard deviation >= 0 N")
        if self.sigma > 0:
            self.hook_load_model()  # validates sigma against the Beta law's limits
        object.__setattr__(self, "inputs", tuple(self.inputs))
        for i, u in enumerate(self.inputs):
            if not isinstance(u, UncertainInput):
                raise ValueError(f"inputs[{i}]: got {u!r}, expected an UncertainInput")
        check_inputs(self.inputs, self.case)
        names = [u.parameter for u in self.inputs]
        if len(set(names)) != len(names):
            raise ValueError(f"inputs: got {names}, expected each parameter once")
        if "eccentricity" in names and not self.options.eccentricity_input:
            object.__setattr__(
                self, "options", dataclasses.replace(self.options, eccentricity_input=True)
            )
        if "model_matrices" in names and not self.options.random_matrices:
            object.__setattr__(
                self, "options", dataclasses.replace(self.options, random_matrices=True)
            )
        if self.design is not None:
            rows = tuple(tuple(float(x) for x in r) for r in self.design)
            width = 1 + len(self.inputs)
            bad = [k for k, r in enumerate(rows) if len(r) != width or not all(map(np.isfinite, r))]
            if bad:
                raise ValueError(
                    f"design[{bad[0]}]: got {rows[bad[0]]!r}, expected {width} finite values "
                    "(W_0 in N, then each input)"
                )
            if len(rows) != self.samples:
                raise ValueError(
                    f"samples: got {self.samples}, expected the design's {len(rows)} rows"
                )
            object.__setattr__(self, "design", rows)

    @property
    def setpoint(self) -> tuple[float, float, float]:
        """(f_c, U_in, Omega) with the case's defaults filled in."""
        op, fl = self.case.operating_point, self.case.fluid
        return (
            float(op.bit_force if self.bit_force is None else self.bit_force),
            float(fl.inlet_velocity if self.inlet_velocity is None else self.inlet_velocity),
            float(op.rotary_speed if self.rotary_speed is None else self.rotary_speed),
        )

    def hook_load_model(self) -> HookLoadBeta:
        """The Beta law of W_0 on ]w_1, w_2[ with mean w_0 = w_2 - f_c and this sigma."""
        return HookLoadBeta.from_case(self.case, sigma=self.sigma, bit_force=self.setpoint[0])

    @property
    def mean_hook_load(self) -> float:
        """w_0 = w_2 - f_c (N), the mean of W_0 (docs/model.md section 8)."""
        return float(self.case.hook_load.maximum - self.setpoint[0])

    @property
    def single_batches(self) -> bool:
        """Whether an input enters the matrices: the kernel then runs batches of one."""
        return needs_single_batches(self.inputs)

    def input_values(self, indices: np.ndarray | None = None) -> np.ndarray:
        """(len(indices), len(inputs)) values of the inputs of realisations ``indices``."""
        idx = np.arange(self.samples) if indices is None else np.asarray(indices)
        if self.design is not None:
            return np.asarray(self.design, float)[idx][:, 1:].reshape(idx.size, len(self.inputs))
        cols = [u.sample(self.seed, idx) for u in self.inputs]
        return np.column_stack(cols) if cols else np.zeros((idx.size, 0))

    @property
    def nonlinear_forces(self) -> bool:
        """Whether the full nonlinear forces f_ke, f_se are on: ``options.nonlinear``, or the
        case's ``model.nonlinear_forces`` when it is None (as in
        :func:`drillopt.dynamics.system.reduced_system`)."""
        on = self.options.nonlinear
        return bool(self.case.model.nonlinear_forces if on is None else on)

    @property
    def kinematics(self) -> str:
        """Kinematics of the nonlinear forces: ``options.kinematics`` or the case's."""
        k = self.options.kinematics
        return self.case.model.kinematics if k is None else k

    @property
    def n_batches(self) -> int:
        return -(-self.samples // self.batch)

    def batch_indices(self, b: int) -> np.ndarray:
        return np.arange(b * self.batch, min((b + 1) * self.batch, self.samples))

    def hook_loads(self, indices: np.ndarray | None = None) -> np.ndarray:
        """W_0,k of realisations ``indices`` (default all), from the study seed."""
        idx = np.arange(self.samples) if indices is None else np.asarray(indices)
        if self.design is not None:
            return np.asarray(self.design, float)[idx, 0]
        if self.sigma == 0:
            return np.full(idx.size, self.mean_hook_load)
        return self.hook_load_model().sample_realisations(self.seed, idx)

    def spec(self) -> dict[str, Any]:
        """The study as JSON-friendly plain data (:meth:`from_spec` inverts it)."""
        f_c, u_in, omega = self.setpoint
        return {
            "store_version": STORE_VERSION,
            "case": case_to_dict(self.case),
            "sigma_n": float(self.sigma),
            "samples": int(self.samples),
            "seed": int(self.seed),
            "options": dataclasses.asdict(self.options),
            "bit_force_n": f_c,
            "inlet_velocity_m_per_s": u_in,
            "rotary_speed_rad_per_s": omega,
            "batch": int(self.batch),
            "save_every": int(self.save_every),
            "window": None if self.window is None else [float(w) for w in self.window],
            "inputs": [u.to_dict() for u in self.inputs],
            "design": None if self.design is None else [list(r) for r in self.design],
            "stresses": bool(self.stresses),
            # only when asked: the keys (and stores) of the studies without it are unchanged
            **({"fatigue": True} if self.fatigue else {}),
        }

    @classmethod
    def from_spec(cls, spec: dict[str, Any]) -> MonteCarloStudy:
        return cls(
            case=load_case(spec["case"]),
            sigma=spec["sigma_n"],
            samples=spec["samples"],
            seed=spec["seed"],
            options=DynamicsOptions(**spec["options"]),
            bit_force=spec["bit_force_n"],
            inlet_velocity=spec["inlet_velocity_m_per_s"],
            rotary_speed=spec["rotary_speed_rad_per_s"],
            batch=spec["batch"],
            save_every=spec["save_every"],
            window=None if spec["window"] is None else tuple(spec["window"]),
            inputs=tuple(UncertainInput.from_dict(u) for u in spec.get("inputs", [])),
            design=None if spec.get("design") is None else tuple(map(tuple, spec["design"])),
            stresses=bool(spec.get("stresses", False)),
            fatigue=bool(spec.get("fatigue", False)),
        )

    def key(self) -> str:
        """Hash of :meth:`spec`: two studies with the same key compute the same numbers."""
        text = json.dumps(self.spec(), sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]


__all__ = ["STORE_VERSION", "MonteCarloStudy", "StudyInterrupted"]
