"""The verbs that run the dynamics: :func:`simulate` (one run), :func:`montecarlo` (the random
hook load) and :func:`map` (a WOB x rpm grid), their inputs read with units
(:mod:`drillopt.io.inputs`) and checked before anything is built."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from drillopt.api.cases import load_case
from drillopt.io.case import Case
from drillopt.io.inputs import (
    QuantityLike,
    hook_load_sigma,
    inlet_velocity,
    rotary_speed,
    seconds,
)
from drillopt.io.inputs import window as read_window
from drillopt.io.inputs import workers as read_workers

if TYPE_CHECKING:  # the stages are imported on use: ``import drillopt`` stays light
    from drillopt.dynamics.results import Result
    from drillopt.maps.result import MapResult
    from drillopt.uq.result import MonteCarloResult


def _run_end(options: Any) -> float:
    """The end of the run that the options make (whole steps), which a window must not pass."""
    return options.n_steps * options.dt


def _options(**given: Any):
    """DynamicsOptions from the given values (None: the default), times read with units."""
    from drillopt.dynamics.system import DynamicsOptions

    kw = {k: v for k, v in given.items() if v is not None}
    for name in ("t_end", "dt"):
        if name in kw:
            kw[name] = seconds(kw[name], name)
    return DynamicsOptions(**kw)


def simulate(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    refine: int = 1,
    wob: QuantityLike | None = None,
    hook_load: QuantityLike | None = None,
    rpm: QuantityLike | None = None,
    flow: QuantityLike | None = None,
    t_end: QuantityLike | None = None,
    dt: QuantityLike | None = None,
    method: str | None = None,
    start: str | None = None,
    nonlinear: bool | None = None,
    kinematics: str | None = None,
    top_drive: str | None = None,
    compile: bool = True,
    allow_unconverged: bool = False,
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """One run of the reduced nonlinear model at a setpoint (``drillopt simulate``).

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`); its setpoint is the default of each below.
    refine : int
        Multiply every section's element count by this factor.
    wob, hook_load : quantity, optional
        The bit force f_c (static weight-on-bit, ``"100 kN"``), or the model's hook load
        (f_c = W - hook load, W the model's weight with the bit off bottom at the flow, as
        :func:`modes` reports it); at most one. A bit force at or above f_c,cr at the flow is
        refused before anything is built; when the string is buckled at the case's own
        setpoint, the basis is built at this one (:mod:`drillopt.reduced.setpoint`).
    rpm : quantity, optional
        Top-drive speed: a plain number is rpm; or ``"2 rev/s"``, ``"12.6 rad/s"``.
    flow : quantity, optional
        Flow rate (``"500 gpm"``; U_i = Q / A_i of the top section) or inlet velocity
        (``"1.5 m/s"``), with its unit: a plain number would be ambiguous and is refused.
    t_end, dt : quantity, optional
        Simulated time and time step (``"20 s"``, ``"2 ms"``, or seconds).
    method : {"newton", "fixed-point"}, optional
        Correction of the nonlinear forces per step.
    start : {"seed", "steady"}, optional
        Initial state (docs/model.md section 6).
    nonlinear : bool, optional
        The full nonlinear forces f_ke, f_se (default: the case's ``[model]`` table).
    kinematics : {"consistent", "seed"}, optional
        Their kinematics (default: the case's).
    top_drive : {"ideal", "soft", "stiff"}, optional
        The top drive (default: the case's ``[top_drive]``; docs/model.md section 11).
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    allow_unconverged : bool
        Keep going past steps whose correction did not converge.
    progress : callable, optional
        Called with (simulated time, end time) during the run.

    Returns
    -------
    Result
        Time series and metrics (``res.metrics()``), saved with ``res.save("run.nc")``. Its
        attrs state the model's hook load ``hook_load_n`` and weight ``weight_n`` and, apart
        from them, the hook-load law ``hook_load_law`` (support, mean, where the bounds come
        from; :func:`drillopt.reduced.setpoint.hook_load_report`).

    Raises
    ------
    UnitError
        On a bad value (named, with what was expected).
    SimulationError
        If the run diverges or a step does not converge (unless ``allow_unconverged``).
    """
    from drillopt.dynamics.simulation import simulate as run
    from drillopt.reduced.setpoint import check_setpoint, hook_load_report

    # every input checked before the dynamics are built (the setpoint against the model)
    c = load_case(case, refine=refine)
    options = _options(
        t_end=t_end,
        dt=dt,
        method=method,
        start=start,
        nonlinear=nonlinear,
        kinematics=kinematics,
        top_drive=top_drive,
    )
    omega = None if rpm is None else rotary_speed(rpm)
    u_in = None if flow is None else inlet_velocity(flow, c)
    sp = check_setpoint(c, wob=wob, hook_load=hook_load, inlet_velocity=u_in)
    res = run(
        sp.case,
        options,
        bit_force=sp.bit_force,
        rotary_speed=omega,
        inlet_velocity=sp.inlet_velocity,
        compiler="auto" if compile else None,
        progress=progress,
        stop_on_nonconvergence=not allow_unconverged,
    )
    res.attrs.update(hook_load_report(sp.case, sp.bit_force, sp.inlet_velocity))
    return res


def montecarlo(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    refine: int = 1,
    samples: int,
    sigma: QuantityLike,
    seed: int = 0,
    wob: QuantityLike | None = None,
    hook_load: QuantityLike | None = None,
    rpm: QuantityLike | None = None,
    flow: QuantityLike | None = None,
    t_end: QuantityLike | None = None,
    dt: QuantityLike | None = None,
    method: str | None = None,
    nonlinear: bool | None = None,
    kinematics: str | None = None,
    top_drive: str | None = None,
    window: tuple[QuantityLike, QuantityLike] | None = None,
    batch: int = 16,
    save_every: int = 1,
    store: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: str = "processes",
    workers: int | None = None,
    scheduler: str | None = None,
    compile: bool = True,
    progress: Callable[[int, int, float], None] | None = None,
) -> MonteCarloResult:
    """A Monte Carlo study of the random weight-on-hook (``drillopt montecarlo``).

    Realisation k draws its hook load from ``SeedSequence(seed, spawn_key=(k,))``: the same
    seed gives the same numbers whatever the executor and the number of workers.

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`).
    refine : int
        Multiply every section's element count by this factor.
    samples : int
        Number of realisations.
    sigma : quantity
        Standard deviation of the hook load: ``"5 kN"``, ``"0.5 %"`` of the mean hook load,
        ``"delta=0.005"``, or N.
    seed : int
        Study seed, stored with the results.
    wob, hook_load, rpm, flow, t_end, dt, method, nonlinear, kinematics, top_drive
        As in :func:`simulate`.
    window : (quantity, quantity), optional
        Window of the metrics and dispersions (default: the whole run).
    batch : int
        Realisations per batch.
    save_every : int
        Keep every k-th step of the series.
    store : path, optional
        Zarr directory the results stream to (default: in memory).
    resume : bool
        Continue the study held by ``store``.
    executor : {"serial", "processes", "dask"}
        Where the batches run.
    workers : int, optional
        Worker processes (default: one per core).
    scheduler : str, optional
        Dask scheduler address (implies ``executor="dask"``).
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    progress : callable, optional
        Called with (realisations stored, samples, elapsed seconds) after each batch.

    Returns
    -------
    MonteCarloResult
    """
    from drillopt.reduced.setpoint import check_setpoint
    from drillopt.uq.montecarlo import run_montecarlo
    from drillopt.uq.study import MonteCarloStudy

    # every input checked before the dynamics are built (the setpoint against the model)
    c = load_case(case, refine=refine)
    options = _options(
        t_end=t_end,
        dt=dt,
        method=method,
        nonlinear=nonlinear,
        kinematics=kinematics,
        top_drive=top_drive,
    )
    workers = read_workers(workers)
    u_in = None if flow is None else inlet_velocity(flow, c)
    sp = check_setpoint(c, wob=wob, hook_load=hook_load, inlet_velocity=u_in)
    study = MonteCarloStudy(
        sp.case,
        sigma=hook_load_sigma(sigma, sp.case.hook_load.maximum - sp.bit_force),
        samples=samples,
        seed=seed,
        options=options,
        bit_force=sp.bit_force,
        rotary_speed=None if rpm is None else rotary_speed(rpm),
        inlet_velocity=u_in,
        batch=batch,
        save_every=save_every,
        window=None if window is None else read_window(window, t_end=_run_end(options)),
    )
    return run_montecarlo(
        study,
        store,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        compiler="auto" if compile else None,
        progress=progress,
    )


def map(  # the verb's name (``drillopt map``); this module does not use the builtin
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    wob: str | QuantityLike | Sequence[QuantityLike],
    rpm: str | QuantityLike | Sequence[QuantityLike],
    refine: int = 1,
    flow: QuantityLike | None = None,
    t_end: QuantityLike | None = None,
    dt: QuantityLike | None = None,
    window: tuple[QuantityLike, QuantityLike] | None = None,
    start: str | None = None,
    method: str | None = None,
    nonlinear: bool | None = None,
    kinematics: str | None = None,
    top_drive: str | None = None,
    sigma: QuantityLike | None = None,
    samples: int = 0,
    seed: int = 0,
    batch: int | None = None,
    stresses: bool = False,
    store: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: str = "processes",
    workers: int | None = None,
    scheduler: str | None = None,
    compile: bool = True,
    progress: Callable[[int, int, float], None] | None = None,
) -> MapResult:
    """The driller's operating map over a WOB x rpm grid (``drillopt map``).

    Every cell is run at its nominal hook load (the run of :func:`simulate` at that setpoint,
    bit for bit) and, with ``sigma`` and ``samples``, at random hook loads: realisation k of
    every cell draws from ``SeedSequence(seed, spawn_key=(k,))``, as :func:`montecarlo` does.
    Every bit force must be below f_c,cr at the flow (docs/model.md section 5), checked before
    any run.

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`).
    wob, rpm : str or sequence
        The axes: ranges ``"A:B:N"`` (``"60 kN:100 kN:5"``, ``"60:180:7"`` in rpm), one value,
        or a sequence of values (:func:`drillopt.maps.grid.parse_range`).
    refine : int
        Multiply every section's element count by this factor.
    flow, t_end, dt, start, method, nonlinear, kinematics, top_drive
        As in :func:`simulate`.
    window : (quantity, quantity), optional
        Window of the metrics (default: the whole run).
    sigma : quantity, optional
        Standard deviation of the hook load, a force (``"5 kN"``); with ``samples``.
    samples : int
        Random hook loads per cell.
    seed : int
        Seed of the draws, stored with the results.
    batch : int, optional
        Runs per batch (default: a WOB row, or equal parts of at most 32, at most 8 with
        ``stresses``); the numbers do not depend on it.
    stresses : bool
        Also every run's ``max_von_mises_pa``, ``max_von_mises_x_m``,
        ``fatigue_damage_per_hour`` and ``fatigue_hot_spot_x_m``: those of ``drillopt simulate
        --stresses`` at the setpoint, over the map's window (docs/lateral.md sections 6-7).
    store : path, optional
        Zarr directory the results stream to (default: in memory).
    resume : bool
        Continue the map held by ``store``.
    executor : {"serial", "processes", "dask"}
        Where the batches run.
    workers : int, optional
        Worker processes (default: one per core).
    scheduler : str, optional
        Dask scheduler address (implies ``executor="dask"``).
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    progress : callable, optional
        Called with (runs stored, runs of the map, elapsed seconds) after each batch.

    Returns
    -------
    MapResult
        Plain data: ``.cells()``, ``.summary()`` (the JSON of ``drillopt map --json``),
        ``.plot(directory)``, ``.save(path)``.
    """
    from drillopt.maps.grid import rpm_values, sigma_force, wob_values
    from drillopt.maps.run import run_map
    from drillopt.maps.study import MapStudy
    from drillopt.reduced.setpoint import map_case

    c = load_case(case, refine=refine)
    options = _options(
        t_end=t_end,
        dt=dt,
        method=method,
        start=start,
        nonlinear=nonlinear,
        kinematics=kinematics,
        top_drive=top_drive,
    )
    workers = read_workers(workers)
    bit_forces = wob_values(wob, "wob")
    u_in = None if flow is None else inlet_velocity(flow, c)
    study = MapStudy(
        map_case(c, bit_forces, u_in),
        bit_forces,
        rpm_values(rpm, "rpm"),
        options,
        inlet_velocity=u_in,
        window=None if window is None else read_window(window, t_end=_run_end(options)),
        sigma=None if sigma is None else sigma_force(sigma, "sigma"),
        samples=samples,
        seed=seed,
        batch=batch,
        stresses=stresses,
    )
    return run_map(
        study,
        store,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        compiler="auto" if compile else None,
        progress=progress,
    )


__all__ = ["map", "montecarlo", "simulate"]
