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

import itertools
import time
from typing import Any

import numpy as np

from drillopt.optim.formulation import Formulation, exact_report
from drillopt.optim.ipopt import SolveResult, solve_ipopt
from drillopt.optim.problem import ScenarioEvaluator

SOLVERS = ("ipopt", "scp")


def _rpm(omega: float) -> float:
    return float(omega * 30.0 / np.pi)


def setpoint_dict(z, case) -> dict[str, float]:
    """A setpoint in SI and in the units a driller reads."""
    from drillopt.io.units import to_unit

    f_c, u, omega = (float(v) for v in z)
    q = u * case.sections[0].inner_area
    return {
        "wob_n": f_c,
        "wob_kn": f_c / 1e3,
        "wob_klbf": to_unit(f_c, "N", "klbf"),
        "hook_load_n": case.hook_load.maximum - f_c,
        "inlet_velocity_m_per_s": u,
        "flow_m3_per_s": q,
        "flow_l_per_min": q * 60e3,
        "flow_gpm": to_unit(q, "m^3/s", "gpm"),
        "rotary_speed_rad_per_s": omega,
        "rpm": _rpm(omega),
    }


def optimize(
    study,
    nominal: bool = False,
    solver: str = "ipopt",
    evaluator: ScenarioEvaluator | None = None,
    z_start=None,
    compiler: str | None = "auto",
    verbose: bool = False,
) -> tuple[SolveResult, ScenarioEvaluator]:
    """Solve the study's nominal or robust problem; returns the result and the evaluator."""
    if solver not in SOLVERS:
        raise ValueError(f"solver: got {solver!r}, expected one of {SOLVERS}")
    if evaluator is None:
        evaluator = ScenarioEvaluator.from_study(study, nominal=nominal, compiler=compiler)
    lo, hi = study.bounds()
    z0 = study.start_point() if z_start is None else np.asarray(z_start, float)
    K = evaluator.rule(float(z0[0])).weights.size
    form = Formulation.from_study(study, K)
    s = study.solver
    if solver == "ipopt":
        res = solve_ipopt(
            evaluator, form, lo, hi, z0, s.ipopt_max_iter, s.ipopt_tol, 5 if verbose else 0
        )
    else:
        from drillopt.optim.scp import solve_scp

        res = solve_scp(
            evaluator, form, lo, hi, z0, s.scp_max_iter, s.scp_trust_region, s.scp_tol, verbose
        )
    res.report["setpoint"] = setpoint_dict(res.z, study.case)
    res.report["problem"] = "nominal" if nominal else "robust"
    return res, evaluator


def _feasible(rep: dict) -> bool:
    return all(v["satisfied"] for v in rep["limits"].values()) and rep["all_converged"]


def grid_verification(
    study, evaluator: ScenarioEvaluator, z_opt, grid=None, slice_=None, progress=None
) -> dict[str, Any]:
    """Coarse 3-D grid and 2-D slice at the optimum's flow, with the same scenarios."""
    lo, hi = study.bounds()
    grid = study.verification.grid if grid is None else grid
    slice_ = study.verification.slice if slice_ is None else slice_
    form_limits = tuple(study.enabled_limits())
    opt_rep = exact_report(evaluator.evaluate(z_opt, derivatives=False), form_limits)
    best_opt = opt_rep["expected_rop_m_per_s"]
    axes = [np.linspace(lo[i], hi[i], int(grid[i])) for i in range(3)]
    pts = list(itertools.product(*axes))
    f_ax = np.linspace(lo[0], hi[0], int(slice_[0]))
    w_ax = np.linspace(lo[2], hi[2], int(slice_[1]))
    slice_pts = [(f, float(z_opt[1]), w) for f in f_ax for w in w_ax]
    total = len(pts) + len(slice_pts)
    done = 0
    t0 = time.perf_counter()

    def run(points):
        nonlocal done
        out = []
        for z in points:
            rep = exact_report(evaluator.evaluate(np.array(z), derivatives=False), form_limits)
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

    def field(reps, name):
        lim = {
            "severity": ("stick_slip", "measure"),
            "buckling": ("buckling", "measure"),
        }[name]
        return np.array(
            [r["limits"][lim[0]][lim[1]] if lim[0] in r["limits"] else np.nan for r in reps]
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
        "slice_flow_m_per_s": float(z_opt[1]),
        "slice_bit_force_n": f_ax.tolist(),
        "slice_rotary_speed_rad_per_s": w_ax.tolist(),
        "slice_expected_rop_m_per_s": np.array([r["expected_rop_m_per_s"] for r in reps2])
        .reshape(shape2)
        .tolist(),
        "slice_stick_slip_measure": field(reps2, "severity").tolist(),
        "slice_buckling_measure": field(reps2, "buckling").tolist(),
        "slice_feasible": np.array([_feasible(r) for r in reps2]).reshape(shape2).tolist(),
        "slice_points_beating_optimum": b2,
        "any_grid_point_beats_optimum": bool(b3 or b2),
        "simulations": total * evaluator.rule(float(z_opt[0])).weights.size,
        "wall_time_s": time.perf_counter() - t0,
    }


def out_of_sample(
    study,
    z,
    samples: int | None = None,
    seed: int | None = None,
    workers: int | None = None,
    executor: str = "processes",
    crit=None,
    compiler: str | None = "auto",
) -> dict[str, Any]:
    """The setpoint z on a fresh Monte Carlo set (module docstring); plain data."""
    from drillopt.uq.montecarlo import MonteCarloStudy, run_montecarlo

    v = study.verification
    n = v.out_of_sample if samples is None else int(samples)
    sd = v.out_of_sample_seed if seed is None else int(seed)
    f_c, u, omega = (float(x) for x in z)
    sigma = study.sigma_at(f_c)
    mc = MonteCarloStudy(
        study.case,
        sigma=sigma,
        samples=n,
        seed=sd,
        options=study.dynamics_options(),
        bit_force=f_c,
        rotary_speed=omega,
        inlet_velocity=u,
        window=study.window,
    )
    t0 = time.perf_counter()
    res = run_montecarlo(mc, None, executor=executor, workers=workers, compiler=compiler)
    met = res.metrics()
    ok = res.ok
    rop = met["mean_rop_m_per_s"][ok]
    sev = met["stick_slip_severity"][ok]
    wob = met["max_wob_n"][ok]
    lim = {lm.name: lm for lm in study.limits}
    from drillopt.fe.fluid import fluid_state
    from drillopt.reduced.critical import CriticalBitForce
    from drillopt.reduced.model import build_model

    model = build_model(study.case)
    if crit is None:
        crit = CriticalBitForce(model, study.inlet_velocity.upper * 1.05)
    fcr = crit(u)
    a_bit = np.pi * study.case.borehole.diameter**2 / 4
    q = u * study.case.sections[0].inner_area
    conc = rop * a_bit / (rop * a_bit + q)
    pump = fluid_state(study.case, model.fe.mesh, u).pump_pressure
    return {
        "samples": n,
        "seed": sd,
        "completed": int(ok.sum()),
        "sigma_n": sigma,
        "expected_rop_m_per_s": float(rop.mean()),
        "expected_rop_m_per_h": float(rop.mean() * 3600),
        "rop_standard_error_m_per_s": float(rop.std(ddof=1) / np.sqrt(rop.size)),
        "p_stick_slip": float(np.mean(sev > lim["stick_slip"].max)),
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
            lim["hole_cleaning"].max
            - (conc.mean() if lim["hole_cleaning"].form == "expectation" else conc.max())
        ),
        "hole_cleaning_worst_margin": float(lim["hole_cleaning"].max - conc.max()),
        "pump_pressure_pa": float(pump),
        "pump_margin_pa": float(lim["pump"].max - pump),
        "rop_samples_m_per_s": rop.tolist(),
        "severity_samples": sev.tolist(),
        "wob_max_samples_n": wob.tolist(),
        "wall_time_s": time.perf_counter() - t0,
    }


def compare(
    study,
    solver: str = "ipopt",
    workers: int | None = None,
    verify: bool = True,
    log=None,
    compiler: str | None = "auto",
) -> dict[str, Any]:
    """Nominal and robust setpoints, out of sample and on the verification grid (plain data)."""

    def say(msg):
        if log is not None:
            log(msg)

    t0 = time.perf_counter()
    out: dict[str, Any] = {"study": study.name, "solver": solver}
    results = {}
    evaluators = {}
    for name, nominal in (("nominal", True), ("robust", False)):
        say(f"solving the {name} problem with {solver}...")
        res, ev = optimize(study, nominal=nominal, solver=solver, compiler=compiler)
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
        out[name] = {
            **res.report["setpoint"],
            "expected_rop_m_per_s": oos["expected_rop_m_per_s"],
            "expected_rop_m_per_h": oos["expected_rop_m_per_h"],
            "p_stick_slip": oos["p_stick_slip"],
            "p_buckling": oos["p_buckling"],
            "hole_cleaning_margin": oos["hole_cleaning_margin"],
            "pump_margin_pa": oos["pump_margin_pa"],
            "solver_status": res.status,
            "solver_success": res.success,
            "in_sample": res.report,
            "out_of_sample": oos,
            "solve": {k: v for k, v in res.to_dict().items() if k != "report"},
        }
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
    "out_of_sample",
    "setpoint_dict",
]
