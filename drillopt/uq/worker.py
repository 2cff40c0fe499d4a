"""What a Monte Carlo worker process runs (kept apart from :mod:`drillopt.uq.montecarlo` so that a
worker imports only the dynamics: about 0.5 s instead of 1.5 s of imports per process)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Case
from drillopt.uq.scenarios import ScenarioBatch, ScenarioRunner


@dataclass(frozen=True)
class Runtime:
    """What a worker needs to build its runner (picklable)."""

    key: str
    case: Case
    options: DynamicsOptions
    batch: int
    save_every: int
    window: tuple[float, float] | None
    setpoint: tuple[float, float, float]
    compiler: str | None


RUNNERS: dict[str, ScenarioRunner] = {}


def runner(rt: Runtime) -> ScenarioRunner:
    """This process' runner for ``rt`` (built on first use, kept for the next batches)."""
    if rt.key not in RUNNERS:
        RUNNERS.clear()
        RUNNERS[rt.key] = ScenarioRunner(
            rt.case,
            rt.options,
            batch=rt.batch,
            compiler=rt.compiler,
            save_every=rt.save_every,
            window=rt.window,
        )
    return RUNNERS[rt.key]


def init_worker(rt: Runtime) -> None:
    """Process-pool initializer: build the runner before the first batch arrives."""
    runner(rt)


def run_batch(rt: Runtime, b: int, deviations: np.ndarray) -> tuple[int, ScenarioBatch]:
    """Batch ``b`` of a study: the scenarios of ``deviations`` at the study's setpoint."""
    f_c, u_in, omega = rt.setpoint
    out = runner(rt).run(deviations, bit_force=f_c, rotary_speed=omega, inlet_velocity=u_in)
    return b, out
