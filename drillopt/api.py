"""The public API: the command line's verbs as functions, with quantities in units.

``import drillopt as do`` gives these functions at the top level::

    case = do.load_case("ritto2009")
    summary = do.modes(case)                       # modes, weights, hook load, f_c,cr
    res = do.simulate(case, wob="100 kN", rpm=120)  # a Result (time series, metrics)
    mc = do.montecarlo(case, samples=64, sigma="5 kN", seed=1)
    study = do.load_study("studies/robust_vs_nominal.toml")
    sol = do.optimize(study, robust=True)
    table = do.compare(study)

Values with units are accepted where a quantity is asked for: a string (``"100 kN"``,
``"22.5 klbf"``, ``"500 gpm"``, ``"2 rev/s"``), a pint quantity, or a plain number in SI (N,
m^3/s, s; for ``rpm`` a plain number is revolutions per minute, as a driller reads it).
Everything is converted to SI once, here; the stages below work in SI only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from numbers import Real
from typing import TYPE_CHECKING, Any

from drillopt.io.case import Case
from drillopt.io.units import Quantity, UnitError, describe_dimension, parse_quantity

if TYPE_CHECKING:  # the stages are imported on use: ``import drillopt`` stays light
    from drillopt.dynamics.results import Result
    from drillopt.optim.ipopt import SolveResult
    from drillopt.optim.study import Study
    from drillopt.reduced.model import ModelSummary
    from drillopt.uq.result import MonteCarloResult

#: what a quantity argument may be
QuantityLike = str | Real | Quantity


def as_si(value: QuantityLike, dimension: str, name: str, example: str) -> float:
    """The SI magnitude of a quantity given as text, a pint quantity or a plain SI number.

    Parameters
    ----------
    value : str, pint.Quantity or float
        ``"100 kN"``, ``ureg.Quantity(100, "kN")`` or ``1e5``.
    dimension : str
        The SI unit of the result (``"N"``, ``"m^3/s"``, ``"rad/s"``, ``"s"``).
    name : str
        The argument's name, for error messages.
    example : str
        An example of a valid value, for error messages.

    Returns
    -------
    float

    Raises
    ------
    UnitError
        On a value of the wrong kind or dimension, or not finite.
    """
    if isinstance(value, Quantity):
        try:
            out = float(value.to(dimension).magnitude)
        except Exception as exc:  # pint's DimensionalityError and friends
            raise UnitError(
                f"{name}: got {value!r}, expected a quantity with "
                f"{describe_dimension(dimension)}, for example {example!r}"
            ) from exc
    elif isinstance(value, Real) and not isinstance(value, bool):
        out = float(value)
    elif isinstance(value, str):
        out = parse_quantity(value, dimension, name, example=example)
    else:
        raise UnitError(
            f"{name}: got {value!r}, expected a quantity ({example!r}) or a number in {dimension}"
        )
    if not math.isfinite(out):
        raise UnitError(f"{name}: got {value!r}, expected a finite value, for example {example!r}")
    return out


def _non_negative(value: float, given: Any, name: str, example: str) -> float:
    if value < 0:
        raise UnitError(f"{name}: got {given!r}, expected a value >= 0, for example {example!r}")
    return value


def _positive(value: float, given: Any, name: str, example: str) -> float:
    if not value > 0:
        raise UnitError(f"{name}: got {given!r}, expected a value > 0, for example {example!r}")
    return value


def rotary_speed(rpm: QuantityLike) -> float:
    """Top-drive speed in rad/s: a plain number is rpm; text or a quantity any angular speed."""
    if isinstance(rpm, Real) and not isinstance(rpm, bool):
        # through the unit registry, as the command line reads ``--rpm 120``: the same bits
        value = parse_quantity(f"{float(rpm)!r} rpm", "rad/s", "rpm", example="120")
    else:
        value = as_si(rpm, "rad/s", "rpm", "120 rpm")
    return _positive(value, rpm, "rpm", "120")


def inlet_velocity(flow: QuantityLike, case: Case) -> float:
    """Inlet velocity U_i (m/s) of a flow rate (U_i = Q / A_i of the top section's bore) or of
    a velocity given with its unit (``"1.5 m/s"``); a plain number is a flow rate in m^3/s."""
    area = case.sections[0].inner_area
    try:
        value = as_si(flow, "m^3/s", "flow", "500 gpm") / area
    except UnitError as err_flow:
        try:
            value = as_si(flow, "m/s", "flow", "1.5 m/s")
        except UnitError:
            raise UnitError(
                f"{err_flow}; or an inlet velocity (units of m/s), for example '1.5 m/s'"
            ) from None
    return _non_negative(value, flow, "flow", "500 gpm")


def bit_force(
    case: Case, wob: QuantityLike | None = None, hook_load: QuantityLike | None = None
) -> float | None:
    """The bit force f_c (N) from a weight-on-bit or a mean hook load (f_c = w_2 - hook load,
    docs/model.md section 8); None when neither is given (the case's)."""
    if wob is not None and hook_load is not None:
        raise UnitError(
            f"wob and hook_load: got both ({wob!r}, {hook_load!r}), expected one of them"
        )
    if wob is not None:
        return _non_negative(as_si(wob, "N", "wob", "100 kN"), wob, "wob", "100 kN")
    if hook_load is not None:
        hook = _non_negative(
            as_si(hook_load, "N", "hook_load", "978 kN"), hook_load, "hook_load", "978 kN"
        )
        w2 = case.hook_load.maximum
        if hook > w2:
            raise UnitError(
                f"hook_load: got {hook_load!r}, expected at most w_2 = {w2 / 1e3:g} kN "
                "(hook_load.maximum of the case): the bit force f_c = w_2 - hook load would "
                "be negative"
            )
        return w2 - hook
    return None


def load_case(case: str | os.PathLike[str] | Case = "ritto2009", *, refine: int = 1) -> Case:
    """A case: a built-in name (``"ritto2009"``), a TOML file, or a :class:`Case` as it is.

    Parameters
    ----------
    case : str, path or Case
        Built-in case name, path of a case file, or a case.
    refine : int
        Multiply every section's element count by this factor.

    Returns
    -------
    Case
    """
    from drillopt.io.casefile import load_case as load

    out = case if isinstance(case, Case) else load(case)
    return out.refined(refine) if refine != 1 else out


def modes(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
    refine: int = 1,
    euler_bernoulli: bool = False,
    plot: str | os.PathLike[str] | None = None,
) -> ModelSummary:
    """The model of a case: its modes, weights, hook load, pump pressure and f_c,cr
    (``drillopt modes``).

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`).
    refine : int
        Element-count factor.
    euler_bernoulli : bool
        Euler-Bernoulli bending instead of Timoshenko.
    plot : path, optional
        Write a PNG of the spectrum and the first mode shapes.

    Returns
    -------
    ModelSummary
        Plain data; ``.to_dict()`` is the JSON of ``drillopt modes --json``.
    """
    from drillopt.reduced.model import build_model, summarize

    c = load_case(case, refine=refine)
    model = build_model(c, shear=not euler_bernoulli)
    summary = summarize(model)
    if plot is not None:
        from drillopt.reduced.plots import plot_modes

        plot_modes(
            model.modes,
            model.reduced,
            plot,
            title=f"{c.name}: {summary.n_elements} elements, {summary.n_modes} modes",
        )
    return summary


def _options(**given: Any):
    """DynamicsOptions from the given values (None: the default), times read with units."""
    from drillopt.dynamics.system import DynamicsOptions

    kw = {k: v for k, v in given.items() if v is not None}
    for name in ("t_end", "dt"):
        if name in kw:
            kw[name] = _positive(as_si(kw[name], "s", name, "0.5 s"), kw[name], name, "0.5 s")
    return DynamicsOptions(**kw)


def simulate(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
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
    compile: bool = True,
    allow_unconverged: bool = False,
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """One run of the reduced nonlinear model at a setpoint (``drillopt simulate``).

    Parameters
    ----------
    case : str, path or Case
        The case (see :func:`load_case`); its setpoint is the default of each below.
    wob, hook_load : quantity, optional
        The bit force f_c (static weight-on-bit, ``"100 kN"``), or the mean hook load
        (f_c = w_2 - hook load); at most one.
    rpm : quantity, optional
        Top-drive speed: a plain number is rpm; or ``"2 rev/s"``, ``"12.6 rad/s"``.
    flow : quantity, optional
        Flow rate (``"500 gpm"``; U_i = Q / A_i of the top section) or inlet velocity
        (``"1.5 m/s"``).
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
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    allow_unconverged : bool
        Keep going past steps whose correction did not converge.
    progress : callable, optional
        Called with (simulated time, end time) during the run.

    Returns
    -------
    Result
        Time series and metrics (``res.metrics()``), saved with ``res.save("run.nc")``.

    Raises
    ------
    UnitError
        On a bad value (named, with what was expected).
    SimulationError
        If the run diverges or a step does not converge (unless ``allow_unconverged``).
    """
    from drillopt.dynamics.simulation import simulator

    c = load_case(case)
    f_c = bit_force(c, wob, hook_load)
    omega = None if rpm is None else rotary_speed(rpm)
    u_in = None if flow is None else inlet_velocity(flow, c)
    options = _options(
        t_end=t_end, dt=dt, method=method, start=start, nonlinear=nonlinear, kinematics=kinematics
    )
    sim = simulator(c, options, compiler="auto" if compile else None)
    sim.stop_on_nonconvergence = not allow_unconverged
    res = sim.run(sim.parameters(f_c, omega, u_in), progress=progress)
    res.attrs["build_time_s"] = sim.build_time_s
    res.attrs["compile_time_s"] = sim.rollout.compile_time_s + sim.setup.compile_time_s
    return res


def hook_load_sigma(sigma: QuantityLike, w0: float) -> float:
    """The hook load's standard deviation (N): a force (``"5 kN"``), a share of the mean hook
    load w_0 (``"0.5 %"``, ``"delta=0.005"``) or a number in N."""
    if isinstance(sigma, str):
        t = sigma.strip()
        try:
            if t.endswith("%"):
                return float(t[:-1]) / 100.0 * w0
            if t.startswith("delta="):
                return float(t[6:]) * w0
        except ValueError as err:
            raise UnitError(
                f"sigma: got {sigma!r}, expected a force ('5 kN'), a share of the mean hook "
                "load ('0.5 %') or 'delta=0.005'"
            ) from err
    return _non_negative(as_si(sigma, "N", "sigma", "5 kN"), sigma, "sigma", "5 kN")


def montecarlo(
    case: str | os.PathLike[str] | Case = "ritto2009",
    *,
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
    samples : int
        Number of realisations.
    sigma : quantity
        Standard deviation of the hook load: ``"5 kN"``, ``"0.5 %"`` of the mean hook load,
        ``"delta=0.005"``, or N.
    seed : int
        Study seed, stored with the results.
    wob, hook_load, rpm, flow, t_end, dt, method, nonlinear, kinematics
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
    from drillopt.uq.montecarlo import run_montecarlo
    from drillopt.uq.study import MonteCarloStudy

    c = load_case(case)
    f_c = bit_force(c, wob, hook_load)
    f_c = c.operating_point.bit_force if f_c is None else f_c
    study = MonteCarloStudy(
        c,
        sigma=hook_load_sigma(sigma, c.hook_load.maximum - f_c),
        samples=samples,
        seed=seed,
        options=_options(
            t_end=t_end, dt=dt, method=method, nonlinear=nonlinear, kinematics=kinematics
        ),
        bit_force=f_c,
        rotary_speed=None if rpm is None else rotary_speed(rpm),
        inlet_velocity=None if flow is None else inlet_velocity(flow, c),
        batch=batch,
        save_every=save_every,
        window=None if window is None else tuple(as_si(w, "s", "window", "10 s") for w in window),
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


def load_study(study: str | os.PathLike[str] | Study) -> Study:
    """A robust-setpoint study: a study file (TOML), or a :class:`Study` as it is.

    The file format is described in ``docs/reference/study-file.md``.
    """
    from drillopt.optim.study import Study
    from drillopt.optim.studyfile import load_study as load

    return study if isinstance(study, Study) else load(study)


def optimize(
    study: str | os.PathLike[str] | Study,
    *,
    robust: bool = True,
    solver: str = "ipopt",
    compile: bool = True,
    verbose: bool = False,
) -> SolveResult:
    """The robust (or, with ``robust=False``, the nominal) setpoint of a study
    (``drillopt optimize``): max E[ROP] under its limits (docs/optimization.md).

    Parameters
    ----------
    study : str, path or Study
        The study (see :func:`load_study`).
    robust : bool
        The Beta hook load (True) or W_0 = w_0 exactly (False).
    solver : {"ipopt", "scp"}
        Ipopt through CasADi, or sequential convex programming with cvxpy.
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    verbose : bool
        Solver output.

    Returns
    -------
    SolveResult
        Plain data; ``.to_dict()`` is the JSON of ``drillopt optimize --json``.
    """
    from drillopt.optim.run import optimize as solve

    res, _ = solve(
        load_study(study),
        nominal=not robust,
        solver=solver,
        compiler="auto" if compile else None,
        verbose=verbose,
    )
    return res


def compare(
    study: str | os.PathLike[str] | Study,
    *,
    solver: str = "ipopt",
    workers: int | None = None,
    grid: bool = True,
    compile: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Nominal against robust setpoints (``drillopt compare``): both solved, evaluated on a
    fresh Monte Carlo set and checked on the verification grid (docs/optimization.md,
    "Verification of an optimum").

    Parameters
    ----------
    study : str, path or Study
        The study (see :func:`load_study`).
    solver : {"ipopt", "scp"}
        The solver of both problems.
    workers : int, optional
        Worker processes of the Monte Carlo sets.
    grid : bool
        Run the verification grid.
    compile : bool
        Compile to C (cached); False: CasADi's virtual machine.
    log : callable, optional
        Called with progress messages.

    Returns
    -------
    dict
        Plain data: the JSON of ``drillopt compare --json``.
    """
    from drillopt.optim.run import compare as run

    return run(
        load_study(study),
        solver=solver,
        workers=workers,
        verify=grid,
        log=log,
        compiler="auto" if compile else None,
    )


__all__ = [
    "QuantityLike",
    "as_si",
    "bit_force",
    "compare",
    "hook_load_sigma",
    "inlet_velocity",
    "load_case",
    "load_study",
    "modes",
    "montecarlo",
    "optimize",
    "rotary_speed",
    "simulate",
]
