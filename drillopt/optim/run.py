"""Optimise a study, verify the optimum, compare the robust and nominal setpoints.

- :func:`optimize`: the nominal (W_0 = w_0) or robust problem of a study with Ipopt or SCP.
- :func:`grid_verification`: a coarse 3-D grid and a finer 2-D slice (bit force x rotary speed
  at the optimum's flow) evaluated with the same scenarios; says whether a feasible grid point
  beats the optimum (exact limits, E[ROP] above the optimum's by more than 1e-9 relative). The
  slice also gives the stick-slip / buckling map.
- :func:`out_of_sample`: a setpoint evaluated on a fresh Monte Carlo set (the study's
  ``verification.out_of_sample`` draws, seed ``verification.out_of_sample_seed``) with the study's
  start and window: expected ROP, P(severity > limit), P(WOBmax > f_c,cr), hole-cleaning and
  pump margins.
- :func:`compare`: both setpoints, both checks, as plain data (``drillopt compare``).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from drillopt.optim.formulation import Formulation
from drillopt.optim.ipopt import SolveResult, solve_ipopt
from drillopt.optim.limits import (
    BUCKLING,
    FATIGUE,
    HOLE_CLEANING,
    PUMP,
    STICK_SLIP,
    TOP_DRIVE_POWER,
    TOP_DRIVE_TORQUE,
    VON_MISES,
    cuttings_concentration,
    limit_kind,
)
from drillopt.optim.problem import ScenarioEvaluator, study_critical_bit_force, study_model
from drillopt.optim.risk import EXPECTATION
from drillopt.optim.study import GAIN_DECISIONS

if TYPE_CHECKING:
    from drillopt.io.case import Case
    from drillopt.optim.study import Study
    from drillopt.reduced.critical import CriticalBitForce

SOLVERS = ("ipopt", "scp", "cobyqa")


def _rpm(omega: float) -> float:
    return float(omega * 30.0 / np.pi)


#: the unit part of a free gain's key in a setpoint (:func:`setpoint_dict`)
GAIN_UNIT_KEYS = {"top_drive_kp": "n_m_s_per_rad", "top_drive_ki": "n_m_per_rad"}


def setpoint_dict(z: Sequence[float], case: Case, names: Sequence[str] = ()) -> dict[str, float]:
    """A setpoint in SI and in the units a driller reads.

    Parameters
    ----------
    z : sequence of float
        (f_c N, U_in m/s, Omega rad/s), then the free gains of the study's decisions
        (``names``).
    case : drillopt.io.case.Case
        The case (its hook-load support and top-section bore).
    names : sequence of str, optional
        The names of z's entries after the third (``"top_drive_kp"``, ``"top_drive_ki"``).

    Returns
    -------
    dict
        Bit force (N, kN, klbf), the model's weight with the bit off bottom and hook load W - f_c
        at the flow (``weight_n``, ``hook_load_n``) and the hook-load law's support and mean
        (``hook_load_law``), inlet velocity (m/s), flow (m3/s, L/min, gpm) and rotary speed
        (rad/s, rpm); the free gains as ``top_drive_kp_n_m_s_per_rad`` and
        ``top_drive_ki_n_m_per_rad``.
    """
    from drillopt.io.units import to_unit

    z = [float(v) for v in z]
    names = tuple(names)
    if len(z) != 3 + len(names):
        raise ValueError(f"z: got {len(z)} values, expected 3 + {len(names)} ({names})")
    from drillopt.reduced.setpoint import hook_load_report

    f_c, u, omega = z[:3]
    q = u * case.sections[0].inner_area
    return {
        "wob_n": f_c,
        "wob_kn": f_c / 1e3,
        "wob_klbf": to_unit(f_c, "N", "klbf"),
        # the model's hook load W - f_c at the flow, and apart the hook-load law's support and
        # mean w_0 = w_2 - f_c (docs/model.md sections 5 and 8)
        **hook_load_report(case, f_c, u),
        "inlet_velocity_m_per_s": u,
        "flow_m3_per_s": q,
        "flow_l_per_min": q * 60e3,
        "flow_gpm": to_unit(q, "m^3/s", "gpm"),
        "rotary_speed_rad_per_s": omega,
        "rpm": _rpm(omega),
        **{f"{nm}_{GAIN_UNIT_KEYS[nm]}": v for nm, v in zip(names, z[3:], strict=True)},
    }


def optimize(
    study: Study,
    nominal: bool = False,
    solver: str = "ipopt",
    evaluator: ScenarioEvaluator | None = None,
    z_start: Sequence[float] | None = None,
    compiler: str | None = "auto",
    verbose: bool = False,
    workers: int | None = None,
) -> tuple[SolveResult, ScenarioEvaluator]:
    """Solve the study's nominal or robust problem.

    Parameters
    ----------
    study : drillopt.optim.study.Study
        The study.
    nominal : bool
        The nominal problem (W_0 = w_0) instead of the robust one.
    solver : {"ipopt", "scp", "cobyqa"}
        The solver (docs/optimization.md "Solvers"); "cobyqa" is derivative-free (for chaotic,
        impacting runs whose exact gradients are useless) and builds no sensitivities.
    evaluator : ScenarioEvaluator, optional
        The compiled problem, built from the study when not given.
    z_start : sequence of float, optional
        Start (N, m/s, rad/s); the study's start point by default.
    compiler : str or None
        C compiler of the Functions (None: CasADi's virtual machine).
    verbose : bool
        Solver output.
    workers : int, optional
        More than 1: each evaluation's scenarios on that many local processes
        (:class:`drillopt.optim.parallel.ScenarioPool`; the same numbers as serially).

    Returns
    -------
    result : SolveResult
        The solve, its report with the setpoint and the problem's name.
    evaluator : ScenarioEvaluator
        The evaluator used (to evaluate more points with the same Functions).
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver: got {solver!r}, expected one of {SOLVERS}")
    if solver != "cobyqa":
        on = study.enabled_limits()
        rough = [lim.name for lim in on if not limit_kind(lim.name).differentiable]
        if rough:
            raise ValueError(
                f"solver: got {solver!r}, expected 'cobyqa' (derivative-free): the limits "
                f"{', '.join(f'[limits.{n}]' for n in rough)} have no gradient"
            )
    if evaluator is None:
        evaluator = ScenarioEvaluator.from_study(
            study,
            nominal=nominal,
            compiler=compiler,
            workers=workers,
            derivatives=solver != "cobyqa",
        )
    lo, hi = study.bounds()
    z0 = study.start_point() if z_start is None else np.asarray(z_start, float)
    K = evaluator.rule(float(z0[0])).weights.size
    form = Formulation.from_study(study, K)
    s = study.solver
    if solver == "ipopt":
        res = solve_ipopt(
            evaluator, form, lo, hi, z0, s.ipopt_max_iter, s.ipopt_tol, 5 if verbose else 0
        )
    elif solver == "cobyqa":
        from drillopt.optim.dfo import solve_cobyqa

        res = solve_cobyqa(
            evaluator,
            form,
            lo,
            hi,
            z0,
            s.cobyqa_max_evaluations,
            s.cobyqa_radius_start,
            s.cobyqa_radius_end,
            verbose,
        )
    else:
        from drillopt.optim.scp import solve_scp

        res = solve_scp(
            evaluator, form, lo, hi, z0, s.scp_max_iter, s.scp_trust_region, s.scp_tol, verbose
        )
    gains = [d.name for d in study.decisions[3:]]
    res.report["setpoint"] = setpoint_dict(res.z, study.case, gains)
    res.report["problem"] = "nominal" if nominal else "robust"
    return res, evaluator


def _feasible(rep: dict) -> bool:
    return all(v["satisfied"] for v in rep["limits"].values()) and rep["all_converged"]


def grid_verification(
    study: Study,
    evaluator: ScenarioEvaluator,
    z_opt: Sequence[float],
    grid: Sequence[int] | None = None,
    slice_: Sequence[int] | None = None,
    progress: Callable[[int, int, float], None] | None = None,
) -> dict[str, Any]:
    """Coarse 3-D grid and 2-D slice at the optimum's flow, with the same scenarios (the top
    drive's gains, when they are decisions, at the optimum's).

    Parameters
    ----------
    study : drillopt.optim.study.Study
        The study (bounds, limits, verification settings).
    evaluator : ScenarioEvaluator
        The problem whose optimum is checked.
    z_opt : sequence of float
        The optimum (N, m/s, rad/s).
    grid, slice_ : sequence of int, optional
        Points per decision of the grid (3) and of the slice (bit force, rotary speed); the
        study's by default.
    progress : callable, optional
        Called with (points done, points in all, seconds) after each point.

    Returns
    -------
    dict
        Plain data: the optimum's E[ROP] and feasibility, the grid's best feasible point, the
        points that beat the optimum, the slice's E[ROP], limit measures and feasibility.
    """
    lo, hi = study.bounds()
    grid = study.verification.grid if grid is None else grid
    slice_ = study.verification.slice if slice_ is None else slice_
    form = Formulation.from_study(study, evaluator.rule(float(z_opt[0])).weights.size)
    opt_rep = form.report(evaluator.evaluate(z_opt, derivatives=False))
    best_opt = opt_rep["expected_rop_m_per_s"]
    axes = [np.linspace(lo[i], hi[i], int(grid[i])) for i in range(3)]
    gains = tuple(float(v) for v in z_opt[3:])  # free gains stay at the optimum's
    pts = [(*p, *gains) for p in itertools.product(*axes)]
    f_ax = np.linspace(lo[0], hi[0], int(slice_[0]))
    w_ax = np.linspace(lo[2], hi[2], int(slice_[1]))
    slice_pts = [(f, float(z_opt[1]), w, *gains) for f in f_ax for w in w_ax]
    total = len(pts) + len(slice_pts)
    done = 0
    t0 = time.perf_counter()

    def run(points):
        nonlocal done
        out = []
        for z in points:
            rep = form.report(evaluator.evaluate(np.array(z), derivatives=False))
            out.append(rep)
            done += 1
            if progress is not None:
                progress(done, total, time.perf_counter() - t0)
        return out

    reps3 = run(pts)
    reps2 = run(slice_pts)

    def beats(reps, points):
        better = []
        for z, r in zip(points, reps, strict=True):
            if _feasible(r) and r["expected_rop_m_per_s"] > best_opt * (1 + 1e-9):
                better.append(
                    {"z": [float(v) for v in z], "expected_rop_m_per_s": r["expected_rop_m_per_s"]}
                )
        return better

    b3, b2 = beats(reps3, pts), beats(reps2, slice_pts)
    shape2 = (len(f_ax), len(w_ax))

    def measures(reps, name):
        return np.array(
            [r["limits"][name]["measure"] if name in r["limits"] else np.nan for r in reps]
        ).reshape(shape2)

    resolution = [float((hi[i] - lo[i]) / (int(grid[i]) - 1)) for i in range(3)]
    return {
        "optimum_z": [float(v) for v in z_opt],
        "optimum_expected_rop_m_per_s": best_opt,
        "optimum_feasible": _feasible(opt_rep),
        "grid_shape": [int(g) for g in grid],
        "grid_resolution": resolution,
        "grid_best_feasible_rop_m_per_s": max(
            (r["expected_rop_m_per_s"] for r in reps3 if _feasible(r)), default=None
        ),
        "grid_points_beating_optimum": b3,
        "slice_shape": list(shape2),
        "slice_inlet_velocity_m_per_s": float(z_opt[1]),
        "slice_bit_force_n": f_ax.tolist(),
        "slice_rotary_speed_rad_per_s": w_ax.tolist(),
        "slice_expected_rop_m_per_s": np.array([r["expected_rop_m_per_s"] for r in reps2])
        .reshape(shape2)
        .tolist(),
        "slice_stick_slip_measure": measures(reps2, STICK_SLIP.name).tolist(),
        "slice_buckling_measure": measures(reps2, BUCKLING.name).tolist(),
        "slice_feasible": np.array([_feasible(r) for r in reps2]).reshape(shape2).tolist(),
        "slice_points_beating_optimum": b2,
        "any_grid_point_beats_optimum": bool(b3 or b2),
        "simulations": total * evaluator.rule(float(z_opt[0])).weights.size,
        "wall_time_s": time.perf_counter() - t0,
    }


def case_with_gains(study: Study, z: Sequence[float]) -> Case:
    """The study's case with the top drive's gains of z when they are decisions: a controlled
    top drive with a "custom" tuning (a gain that is not a decision keeps the value of the
    scenarios' tuning: the case's, or ``[simulation] top_drive``'s), to be simulated without a
    ``top_drive`` override; else the case itself."""
    names = [d.name for d in study.decisions[3:]]
    if not names:
        return study.case
    from drillopt.dynamics.system import reduced_system

    rs = reduced_system(study.case, study_model(study).reduced, study.dynamics_options())
    gains = dict(zip(GAIN_DECISIONS, rs.gains, strict=True))
    gains.update(zip(names, (float(v) for v in z[3:]), strict=True))
    td = dataclasses.replace(
        study.case.top_drive,
        model="controlled",
        tuning="custom",
        k_p=gains["top_drive_kp"],
        k_i=gains["top_drive_ki"],
    )
    return dataclasses.replace(study.case, top_drive=td)


def out_of_sample(
    study: Study,
    z: Sequence[float],
    samples: int | None = None,
    seed: int | None = None,
    workers: int | None = None,
    executor: str = "processes",
    crit: CriticalBitForce | None = None,
    compiler: str | None = "auto",
) -> dict[str, Any]:
    """The setpoint z on a fresh Monte Carlo set (module docstring).

    Parameters
    ----------
    study : drillopt.optim.study.Study
        The study (start, window, dispersion, limits); its ``model`` and
        ``critical_bit_force`` are used when its loading built them.
    z : sequence of float
        The setpoint (N, m/s, rad/s).
    samples, seed : int, optional
        Draws and seed of the set; the study's ``verification`` settings by default.
    workers : int, optional
        Worker processes.
    executor : str
        The Monte Carlo executor.
    crit : CriticalBitForce, optional
        f_c,cr(U_in); the study's (or a new fit) by default.
    compiler : str or None
        C compiler of the simulator (None: CasADi's virtual machine).

    Returns
    -------
    dict
        Plain data: E[ROP] and its standard error, P(severity > limit), P(WOBmax > f_c,cr), the
        hole-cleaning and pump margins, the largest top-drive torque and power and the
        probability that they exceed their limits' bounds times the rig's ratings, the mean
        MSE, the largest contact force and the probability that it exceeds the
        ``contact_force`` limit's bound, and the samples. With a ``von_mises`` or ``fatigue``
        limit enabled, the runs keep their states for the largest von Mises stress
        (``max_von_mises_pa``, ``p_von_mises``, times the limit's factor) and, with
        ``fatigue``, the largest damage rate along the string (``mean_`` and
        ``max_fatigue_damage_per_hour``, ``p_fatigue`` against the bound, the hot spots).
    """
    from drillopt.uq.montecarlo import MonteCarloStudy, run_montecarlo

    v = study.verification
    n = v.out_of_sample if samples is None else int(samples)
    sd = v.out_of_sample_seed if seed is None else int(seed)
    f_c, u, omega = (float(x) for x in z[:3])
    sigma = study.sigma_at(f_c)
    gains_free = study.n_decisions > 3
    on = {lim.name: lim for lim in study.enabled_limits()}
    vm_lim, fat_lim = on.get(VON_MISES.name), on.get(FATIGUE.name)
    case = case_with_gains(study, z)
    # the stresses at the fatigue limit's factor (a rate is not proportional to it), else at
    # the von Mises limit's; the von Mises stress is proportional to the factor
    scf = float((fat_lim or vm_lim).scf or 1.0) if (fat_lim or vm_lim) else 1.0
    if fat_lim or vm_lim:
        case = dataclasses.replace(case, fatigue=dataclasses.replace(case.fatigue, scf=scf))
    mc = MonteCarloStudy(
        case,
        sigma=sigma,
        samples=n,
        seed=sd,
        # free gains: the case's custom tuning, not the study's top-drive override
        options=study.dynamics_options(top_drive=None) if gains_free else study.dynamics_options(),
        bit_force=f_c,
        rotary_speed=omega,
        inlet_velocity=u,
        window=study.window,
        inputs=study.inputs,  # fresh draws of the other uncertain inputs too
        stresses=vm_lim is not None or fat_lim is not None,
        fatigue=fat_lim is not None,
    )
    t0 = time.perf_counter()
    res = run_montecarlo(mc, None, executor=executor, workers=workers, compiler=compiler)
    met = res.metrics()
    ok = res.ok
    rop = met["mean_rop_m_per_s"][ok]
    sev = met["stick_slip_severity"][ok]
    wob = met["max_wob_n"][ok]
    torque = met["max_top_drive_torque_n_m"][ok]
    power = met["max_top_drive_power_w"][ok]
    mse = met["mean_mse_pa"][ok]
    contact = met["max_contact_force_n"][ok]
    rig = study.case.rig
    lateral = {}
    if vm_lim is not None:
        vm = met["max_von_mises_pa"][ok] * float(vm_lim.scf or 1.0) / scf
        lateral["max_von_mises_pa"] = float(vm.max())
        lateral["p_von_mises"] = float(np.mean(vm > vm_lim.max))
    if fat_lim is not None:
        dmg = met["fatigue_damage_per_hour"][ok]
        lateral["mean_fatigue_damage_per_hour"] = float(dmg.mean())
        lateral["max_fatigue_damage_per_hour"] = float(dmg.max())
        lateral["p_fatigue"] = float(np.mean(dmg / 3600.0 > fat_lim.max))
        spots = met["fatigue_hot_spot_x_m"][ok]
        lateral["fatigue_hot_spot_x_m"] = float(spots[int(np.argmax(dmg))])
        lateral["fatigue_damage_samples_per_hour"] = dmg.tolist()
    from drillopt.fe.fluid import fluid_state

    model = study_model(study)
    if crit is None:
        crit = study_critical_bit_force(study, model)
    fcr = crit(u)
    a_bit = np.pi * study.case.borehole.diameter**2 / 4
    q = u * study.case.sections[0].inner_area
    conc = cuttings_concentration(rop, a_bit, q)
    pump = fluid_state(study.case, model.fe.mesh, u).pump_pressure
    ss, hc, pp, tq, pw = (
        study.limit(k.name)
        for k in (STICK_SLIP, HOLE_CLEANING, PUMP, TOP_DRIVE_TORQUE, TOP_DRIVE_POWER)
    )
    return {
        "samples": n,
        "seed": sd,
        "completed": int(ok.sum()),
        "sigma_n": sigma,
        "expected_rop_m_per_s": float(rop.mean()),
        "expected_rop_m_per_h": float(rop.mean() * 3600),
        "rop_standard_error_m_per_s": float(rop.std(ddof=1) / np.sqrt(rop.size)),
        "p_stick_slip": float(np.mean(sev > ss.max)),
        "mean_severity": float(sev.mean()),
        "max_severity": float(sev.max()),
        "p_buckling": float(np.mean(wob > fcr)),
        "max_wob_n": float(wob.max()),
        "critical_bit_force_n": fcr,
        "buckling_margin_n": float(fcr - wob.max()),
        "mean_cuttings_concentration": float(conc.mean()),
        "max_cuttings_concentration": float(conc.max()),
        # the margin of the study's form: against E[c] for an expectation limit, else the worst
        "hole_cleaning_margin": float(
            hc.max - (conc.mean() if hc.form == EXPECTATION.name else conc.max())
        ),
        "hole_cleaning_worst_margin": float(hc.max - conc.max()),
        "pump_pressure_pa": float(pump),
        "pump_margin_pa": float(pp.max - pump),
        "max_top_drive_torque_n_m": float(torque.max()),
        "p_top_drive_torque": float(np.mean(torque > tq.max * rig.rated_torque)),
        "max_top_drive_power_w": float(power.max()),
        "p_top_drive_power": float(np.mean(power > pw.max * rig.rated_power)),
        "mean_mse_pa": float(mse.mean()),
        "max_contact_force_n": float(contact.max()),
        "p_contact_force": _p_over(study, "contact_force", contact),
        **lateral,
        "rop_samples_m_per_s": rop.tolist(),
        "severity_samples": sev.tolist(),
        "wob_max_samples_n": wob.tolist(),
        "wall_time_s": time.perf_counter() - t0,
    }


def _p_over(study: Study, name: str, samples: np.ndarray) -> float | None:
    """P(sample > the study's bound of limit ``name``); None if the study has no such limit."""
    try:
        bound = study.limit(name).max
    except KeyError:  # a study made in code with fewer limits
        return None
    return float(np.mean(samples > bound))


def optimum_entry(res: SolveResult, oos: dict) -> dict:
    """One optimum of :func:`compare`: its setpoint, the out-of-sample figures a driller reads
    (from :func:`out_of_sample`), the active limits, the solver's status, and the in-sample
    report, out-of-sample record and solve in full (plain data)."""
    return {
        **res.report["setpoint"],
        "expected_rop_m_per_s": oos["expected_rop_m_per_s"],
        "expected_rop_m_per_h": oos["expected_rop_m_per_h"],
        "p_stick_slip": oos["p_stick_slip"],
        "p_buckling": oos["p_buckling"],
        "hole_cleaning_margin": oos["hole_cleaning_margin"],
        "pump_margin_pa": oos["pump_margin_pa"],
        "max_top_drive_torque_n_m": oos["max_top_drive_torque_n_m"],
        "mean_mse_pa": oos["mean_mse_pa"],
        # the limits at their bounds at the optimum (Formulation.report)
        "active_limits": list(res.report["active_limits"]),
        "solver_status": res.status,
        "solver_success": res.success,
        "in_sample": res.report,
        "out_of_sample": oos,
        "solve": {k: v for k, v in res.to_dict().items() if k != "report"},
    }


def compare(
    study: Study,
    solver: str = "ipopt",
    workers: int | None = None,
    verify: bool = True,
    log: Callable[[str], None] | None = None,
    compiler: str | None = "auto",
) -> dict[str, Any]:
    """Nominal and robust setpoints, out of sample and on the verification grid.

    Parameters
    ----------
    study : drillopt.optim.study.Study
        The study.
    solver : {"ipopt", "scp", "cobyqa"}
        The solver of both problems.
    workers : int, optional
        Worker processes of the Monte Carlo sets (default one per core) and, when more than
        1, of the optimiser's scenarios (default: in this process).
    verify : bool
        Run the verification grid.
    log : callable, optional
        Receives one line of progress at each stage.
    compiler : str or None
        C compiler of the Functions (None: CasADi's virtual machine).

    Returns
    -------
    dict
        Plain data (``drillopt compare --json``): per setpoint its report, out-of-sample
        check and solve, and the verification grid.
    """

    def say(msg):
        if log is not None:
            log(msg)

    t0 = time.perf_counter()
    out: dict[str, Any] = {"study": study.name, "solver": solver}
    results = {}
    evaluators = {}
    for name, nominal in (("nominal", True), ("robust", False)):
        say(f"solving the {name} problem with {solver}...")
        res, ev = optimize(
            study, nominal=nominal, solver=solver, compiler=compiler, workers=workers
        )
        results[name], evaluators[name] = res, ev
        say(
            f"  {res.status} after {res.iterations} iterations, {res.wall_time_s:.0f} s: "
            f"{res.report['setpoint']['wob_kn']:.2f} kN, {res.report['setpoint']['rpm']:.1f} rpm, "
            f"{res.report['setpoint']['flow_gpm']:.0f} gpm"
        )
    crit = evaluators["robust"].crit
    for name, res in results.items():
        say(f"out-of-sample Monte Carlo of the {name} setpoint...")
        oos = out_of_sample(study, res.z, workers=workers, crit=crit, compiler=compiler)
        out[name] = optimum_entry(res, oos)
    if verify:
        say("verification grid (same scenarios as the robust problem)...")
        out["verification"] = grid_verification(study, evaluators["robust"], results["robust"].z)
    out["wall_time_s"] = time.perf_counter() - t0
    return out


__all__ = [
    "SOLVERS",
    "compare",
    "grid_verification",
    "optimize",
    "optimum_entry",
    "out_of_sample",
    "case_with_gains",
    "setpoint_dict",
]
