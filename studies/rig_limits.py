"""The rig's limits set the rotary speed: nominal vs robust setpoints of the unbalanced string on
a light rig (issue 13 item 7; docs/optimization.md, "The rig's limits set the speed").

Run: ``python studies/rig_limits.py [--study studies/rig_limits.toml] [--out out/rig_limits]
[--workers 2] [--solver cobyqa] [--quick] [--grid] [--no-map] [--no-campbell] [--no-nonlinear]
[--no-gains]``

1. The comparison of ``drillopt compare`` (:func:`drillopt.optim.run.compare`): the nominal
   (W_0 = w_0) and the robust (Beta hook load, the study's Gauss nodes) problems of
   ``studies/rig_limits.toml`` solved with the study's derivative-free solver (COBYQA: the
   collars whirl against the wall and the exact gradients are chaotic), both optima checked out
   of sample on the study's fresh Monte Carlo set; each optimum's ``active_limits``.
2. Why the rotary speed ends where it does: at each optimum's bit force and flow, its own problem
   evaluated along the rotary speed (E[ROP] and every limit's constraint value, and the speed
   where each limit reaches its bound), and at the robust optimum the marginal rates by central
   differences: E[ROP] and each limit per kN of bit force and per rpm, and the ROP each buys per
   kW of the top drive's rated power; and the robust problem on a slice bit force x rotary
   speed at its optimum's flow (:func:`drillopt.optim.run.grid_verification`, ``--slice-shape``,
   default 7 x 8, with a 2 x 2 x 2 grid): does a feasible point beat COBYQA's?
3. Linear against the full nonlinear forces (``[model] nonlinear_forces``): the nominal
   optimum's run at the nominal hook load and the robust optimum's run at every Gauss node,
   with and without them: ROP, severity, top-drive torque and power, WOBmax, the largest
   contact force and von Mises stress (:func:`drillopt.lateral.stress.run_stresses`), and the
   robust optimum's CVaRs and E[ROP] from those runs.
4. The map of the decision space's slice (``drillopt.map``: bit force x rotary speed at the
   robust flow, nominal hook load, the study's start and window): mean ROP, the top-drive power
   against its rating, the largest contact force, the stick-slip and buckling boundaries, both
   optima marked.
5. The Campbell diagram (``drillopt.campbell``) at the robust setpoint, 0-250 rpm, with both
   optima's speeds marked and the 1x critical speeds nearest to them.
6. The robust problem with a soft-speed top drive (``[simulation] top_drive = "soft"``), its PI
   gains fixed at the soft tuning and free (the bounds of ``studies/soft_torque.toml``), each
   out of sample (``--no-gains`` skips it): the power limit bounds the largest power over the
   window, and a top drive that smooths the torque could buy speed.

``--quick`` (the fast test, tests/test_rig_limits_study.py): 1.5 s runs with the window
[0.5, 1.5] s, 2 Gauss nodes, 6 COBYQA evaluations, 4 out-of-sample draws, a 2 x 2 map of 1 s runs,
a coarse Campbell diagram, on CasADi's virtual machine, no nonlinear check and no gains part:
its numbers check the plumbing, not the physics.

Outputs in ``--out`` (default ``out/rig_limits``, checked writable before any work):
summary.json (plain data: the comparison, the rpm lines, the marginal rates, the nonlinear
check, the map's slice, the critical speeds, the wall times), table.md, map.png, rpm_line.png,
campbell.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

STUDY_FILE = Path(__file__).with_suffix(".toml")

# the parts that draw and tabulate, beside this script
sys.path.insert(0, str(Path(__file__).resolve().parent))
from rig_limits_parts import (  # noqa: E402
    PROBLEMS,
    RPM,
    gains_part,
    gains_table,
    limit_table,
    log,
    make_campbell,
    make_map,
    plot_rpm_lines,
    quick_study,
    table,
    write_outputs,
)

#: a limit this close to its bound (constraint value, relative) counts as "near" in the text:
#: the window maxima of the impacting runs scatter by 1-3 % between setpoints 1 kN and 2 rpm
#: apart (COBYQA's last evaluations, docs/optimization.md "The rig's limits set the speed")
NEAR_TOL = 0.03


# -- 1. the comparison -------------------------------------------------------------------------
def run_compare(study, solver: str, workers: int, compiler, verify: bool) -> tuple[dict, dict]:
    """:func:`drillopt.optim.run.compare`'s steps and plain data (the same keys), keeping the
    two problems' evaluators (their worker pools and compiled Functions) for parts 2 and 3."""
    from drillopt.optim.run import grid_verification, optimize, optimum_entry, out_of_sample

    t0 = time.perf_counter()
    pool = workers if workers > 1 else None
    executor = "processes" if workers > 1 else "serial"
    out: dict = {"study": study.name, "solver": solver}
    results, evaluators = {}, {}
    for name in PROBLEMS:
        log(f"solving the {name} problem with {solver}...")
        res, ev = optimize(
            study, nominal=name == "nominal", solver=solver, compiler=compiler, workers=pool
        )
        results[name], evaluators[name] = res, ev
        sp = res.report["setpoint"]
        log(
            f"  {res.status} after {res.iterations} evaluations, {res.wall_time_s:.0f} s: "
            f"{sp['wob_kn']:.2f} kN, {sp['rpm']:.1f} rpm, U_i {sp['inlet_velocity_m_per_s']:.3f} "
            f"m/s; active: {', '.join(res.report['active_limits']) or 'none'}"
        )
    crit = evaluators["robust"].crit
    for name, res in results.items():
        log(f"out-of-sample Monte Carlo of the {name} setpoint...")
        oos = out_of_sample(
            study, res.z, workers=workers, executor=executor, crit=crit, compiler=compiler
        )
        out[name] = optimum_entry(res, oos)  # what drillopt compare reports of an optimum
    if verify:
        log("verification grid (same scenarios as the robust problem)...")
        out["verification"] = grid_verification(study, evaluators["robust"], results["robust"].z)
    out["wall_time_s"] = time.perf_counter() - t0
    return out, evaluators


# -- 2. why the speed ends where it does -------------------------------------------------------
def rpm_line(ev, form, z, rpms) -> dict:
    """The problem of ``ev`` along the rotary speed at z's bit force and flow."""
    rows = []
    for r in rpms:
        zz = np.array(z, float)
        zz[2] = r / RPM
        rep = form.report(ev.evaluate(zz, derivatives=False))
        rows.append(rep)
    names = list(rows[0]["limits"])
    cv = {n: [r["limits"][n]["constraint_value"] for r in rows] for n in names}
    crossing = {}
    for n, c in cv.items():
        # the speed where the constraint value crosses 0 upwards for the last time (from there
        # on the limit is exceeded; the power also crosses in the stick-slip at low speed)
        c = np.asarray(c)
        hit = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))
        if hit.size:
            i = int(hit[-1])
            crossing[n] = float(rpms[i] + (rpms[i + 1] - rpms[i]) * -c[i] / (c[i + 1] - c[i]))
        else:
            crossing[n] = None
    return {
        "rpm": [float(r) for r in rpms],
        "expected_rop_m_per_h": [r["expected_rop_m_per_h"] for r in rows],
        "constraint_values": cv,
        "measures": {n: [r["limits"][n]["measure"] for r in rows] for n in names},
        "bound_reached_at_rpm": crossing,
        "bit_force_n": float(z[0]),
        "inlet_velocity_m_per_s": float(z[1]),
    }


def marginals(ev, form, z, rating_w: float, h_f: float = 1e3, h_rpm: float = 2.0) -> dict:
    """Central differences at z: E[ROP] (m/h) and every limit's measure per kN of bit force and
    per rpm, and the ROP per kW of the top drive's power each buys (the power's CVaR is a
    fraction of the rating: times the rating, kW)."""
    z = np.asarray(z, float)

    def at(dz):
        return form.report(ev.evaluate(z + dz, derivatives=False))

    out: dict = {"step_kn": h_f / 1e3, "step_rpm": h_rpm}
    for key, i, h, step in (
        ("per_kn_of_bit_force", 0, h_f, 2 * h_f / 1e3),
        ("per_rpm", 2, h_rpm / RPM, 2 * h_rpm),
    ):
        d = np.zeros(z.size)
        d[i] = h
        up, down = at(d), at(-d)
        rop = (up["expected_rop_m_per_h"] - down["expected_rop_m_per_h"]) / step
        lims = {
            n: (up["limits"][n]["measure"] - down["limits"][n]["measure"]) / step
            for n in up["limits"]
        }
        entry: dict = {"rop_m_per_h": rop, "limits": lims}
        if lims.get("top_drive_power"):
            kw = lims["top_drive_power"] * rating_w / 1e3
            entry["power_kw"] = kw
            entry["rop_m_per_h_per_kw"] = rop / kw
        out[key] = entry
    return out


def why_rpm(name: str, z, study, report: dict, line: dict, history: list) -> str:
    """One sentence: where the rotary speed ends and which limit puts it there (an active one,
    or one within NEAR_TOL of its bound: the window maxima of an impacting run are noisy)."""
    from drillopt.optim.formulation import ACTIVE_TOL as ACTIVE

    rows = np.array([h["max_row"] for h in history[-10:]])
    noise = float(rows.std()) if rows.size > 1 else float("nan")
    lo, hi = study.bounds()
    rpm = z[2] * RPM
    span = (hi[2] - lo[2]) * RPM
    act = report["active_limits"]
    rop = np.asarray(line["expected_rop_m_per_h"])
    rising = bool(rop[-1] > rop[0])
    if rpm >= hi[2] * RPM - 0.01 * span:
        return (
            f"{name}: {rpm:.1f} rpm, on the upper bound: E[ROP] "
            f"{'rises' if rising else 'does not rise'} with the speed and no limit reaches its "
            "bound below it"
        )
    if rpm <= lo[2] * RPM + 0.01 * span:
        return f"{name}: {rpm:.1f} rpm, on the lower bound"
    # the active limits whose constraint value grows with the speed at this bit force and flow
    binding = []
    for n in act:
        c = np.asarray(line["constraint_values"][n])
        if c[-1] > c[0]:
            at = line["bound_reached_at_rpm"].get(n)
            binding.append(f"{n} (reaches its bound at {at:.1f} rpm on the line)" if at else n)
    if binding:
        return (
            f"{name}: {rpm:.1f} rpm, inside the bounds: E[ROP] rises with the speed "
            f"({(rop[-1] - rop[0]) / (line['rpm'][-1] - line['rpm'][0]):+.4f} m/h per rpm on the "
            f"line) until {', '.join(binding)} stops it"
        )
    # none within ACTIVE_TOL: the limits within NEAR_TOL of their bound that rise with the speed
    near = []
    for n, c in line["constraint_values"].items():
        here = report["limits"][n]["constraint_value"]
        if here >= -NEAR_TOL and c[-1] > c[0]:
            at = line["bound_reached_at_rpm"].get(n)
            near.append(
                f"{n} ({100 * here:+.1f} % of its bound"
                + (f"; on the line it reaches it at {at:.1f} rpm" if at else "")
                + ")"
            )
    spread = f"; COBYQA's last 10 evaluations' largest row scatters by {noise:.3f} (std)"
    if near:
        return (
            f"{name}: {rpm:.1f} rpm, inside the bounds, no limit within {ACTIVE:g} of its bound, "
            f"but {', '.join(near)} is within {NEAR_TOL:.0%} and rises with the speed: the speed "
            f"ends where that limit is reached, to within its noise{spread}"
        )
    return f"{name}: {rpm:.1f} rpm, inside the bounds, no limit near its bound rises with the speed"


# -- 3. linear against nonlinear forces --------------------------------------------------------
def nonlinear_check(study, points: dict, compiler) -> dict:
    """Runs at the given (label -> (z, dW)) with and without the full nonlinear forces."""
    from drillopt.dynamics.simulation import simulate
    from drillopt.lateral.stress import run_stresses
    from drillopt.optim.problem import study_model

    model = study_model(study)
    t_a, t_b = study.window
    scf = study.limit("von_mises").scf or 1.0
    keys = (
        "mean_rop_m_per_s",
        "stick_slip_severity",
        "max_top_drive_torque_n_m",
        "max_top_drive_power_w",
        "max_contact_force_n",
        "max_lateral_displacement_m",
        "max_wob_n",
    )
    out = {}
    for label, (z, dw) in points.items():
        row = {"bit_force_n": float(z[0]), "rpm": float(z[2] * RPM), "hook_load_deviation_n": dw}
        for tag, nl in (("linear", False), ("nonlinear", True)):
            t0 = time.perf_counter()
            res = simulate(
                study.case,
                study.dynamics_options(nonlinear=nl),
                bit_force=float(z[0]),
                inlet_velocity=float(z[1]),
                rotary_speed=float(z[2]),
                hook_load_deviation=float(dw),
                model=model,
                compiler=compiler,
                keep_states=True,
            )
            m = res.metrics(window=(t_a, t_b))
            vm = run_stresses(res, model, window=(t_a, t_b), scf=scf).summary()
            row[tag] = {k: float(m[k]) for k in keys} | {
                "max_von_mises_pa": float(vm["max_von_mises_pa"]),
                "max_von_mises_x_m": float(vm["max_von_mises_x_m"]),
                "wall_time_s": time.perf_counter() - t0,
            }
        lin, nl = row["linear"], row["nonlinear"]
        row["relative_change"] = {
            k: (nl[k] - lin[k]) / abs(lin[k]) if lin[k] else None
            for k in (*keys, "max_von_mises_pa")
        }
        out[label] = row
        log(
            f"  {label}: nonlinear/linear - 1: "
            + ", ".join(f"{k} {v:+.3%}" for k, v in row["relative_change"].items() if v is not None)
        )
    return out


def nonlinear_cvars(study, check: dict, rule, crit, u_in: float) -> dict:
    """The robust optimum's limits and E[ROP] from the runs of every Gauss node, with and without
    the nonlinear forces: CVaR_beta of the largest power and torque over the ratings and of
    WOBmax / f_c,cr, with the scenarios' weights (the linear ones are the in-sample report's,
    a check of this computation)."""
    from drillopt.optim.risk import cvar

    rig = study.case.rig
    w = np.asarray(rule.weights, float)
    out = {}
    for tag in ("linear", "nonlinear"):
        rows = [check[f"robust optimum, Gauss node {k + 1}"][tag] for k in range(w.size)]

        def g(key, rows=rows):
            return np.array([r[key] for r in rows])

        out[tag] = {
            "expected_rop_m_per_h": float(w @ g("mean_rop_m_per_s")) * 3600,
            "top_drive_power": cvar(g("max_top_drive_power_w") / rig.rated_power, w, 0.9),
            "top_drive_torque": cvar(g("max_top_drive_torque_n_m") / rig.rated_torque, w, 0.9),
            "buckling": cvar(g("max_wob_n") / crit(u_in), w, 0.9),
            "stick_slip": cvar(g("stick_slip_severity"), w, 0.9),
            "von_mises_pa": cvar(g("max_von_mises_pa"), w, 0.9),
            "contact_force_n": cvar(g("max_contact_force_n"), w, 0.9),
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(STUDY_FILE), help="the study file")
    ap.add_argument("--out", default="out/rig_limits", help="output folder")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (scenarios, maps)")
    ap.add_argument("--solver", default=None, help="ipopt, scp or cobyqa (default: cobyqa)")
    ap.add_argument("--quick", action="store_true", help="the tiny version of the fast test")
    ap.add_argument("--grid", action="store_true", help="also compare's verification grid")
    ap.add_argument("--no-map", action="store_true")
    ap.add_argument("--no-campbell", action="store_true")
    ap.add_argument("--no-nonlinear", action="store_true", help="skip the nonlinear check")
    ap.add_argument("--no-gains", action="store_true", help="skip the soft top drive's part")
    ap.add_argument("--no-slice", action="store_true", help="skip the robust slice check")
    ap.add_argument("--slice-shape", default=None, help="slice points, bit force x rpm: 7x8")
    ap.add_argument("--line-points", type=int, default=None, help="rpm points of the lines")
    ap.add_argument("--map-wob", default=None, help="map bit forces A:B:N")
    ap.add_argument("--map-rpm", default=None, help="map rotary speeds A:B:N (rpm)")
    ap.add_argument("--campbell-rpm", default=None, help="Campbell speeds A:B:N (rpm)")
    ap.add_argument("--campbell-max-hz", type=float, default=None)
    args = ap.parse_args(argv)

    from drillopt.cli.common import check_output

    out = check_output(args.out, "--out", "folder")  # before any work
    t_all = time.perf_counter()
    from drillopt.optim.formulation import Formulation
    from drillopt.optim.studyfile import load_study

    quick = args.quick
    solver = args.solver or "cobyqa"
    compiler = None if quick else "auto"
    args.map_wob = args.map_wob or ("90 kN:100 kN:2" if quick else "70 kN:100 kN:7")
    args.map_rpm = args.map_rpm or ("150:200:2" if quick else "60:200:8")
    args.campbell_rpm = args.campbell_rpm or ("0:200:3" if quick else "0:250:51")
    if quick and args.campbell_max_hz is None:
        args.campbell_max_hz = 0.5
    n_line = args.line_points or (3 if quick else 8)
    args.slice_shape = args.slice_shape or ("2x2" if quick else "7x8")
    workers = 1 if quick else args.workers
    args.workers = workers
    walls: dict[str, float] = {}

    study = load_study(args.study)
    if quick:
        study = quick_study(study)
    log(f"{study.name}: compare (nominal and robust, {solver}, {workers} worker(s))...")
    t0 = time.perf_counter()
    cmp, evaluators = run_compare(study, solver, workers, compiler, args.grid)
    walls["compare_s"] = time.perf_counter() - t0
    z_opt = {p: np.asarray(cmp[p]["solve"]["z"], float) for p in PROBLEMS}
    summary: dict = {
        "study": study.name,
        "study_file": str(args.study),
        "quick": quick,
        "solver": solver,
        "workers": workers,
        "case": study.case.name,
        "rig": dataclasses.asdict(study.case.rig),
        "compare": cmp,
        "active_limits": {p: cmp[p]["active_limits"] for p in PROBLEMS},
        "limits": {p: limit_table(cmp[p]["in_sample"], study.case) for p in PROBLEMS},
    }

    log("the speed: each problem along the rotary speed at its optimum's bit force and flow...")
    t0 = time.perf_counter()
    lo, hi = study.bounds()
    lines, evs = {}, {}
    for p in PROBLEMS:
        ev = evaluators[p]
        form = Formulation.from_study(study, ev.rule(float(z_opt[p][0])).weights.size)
        evs[p] = (ev, form)
        rpms = np.unique(np.r_[np.linspace(lo[2] * RPM, hi[2] * RPM, n_line), z_opt[p][2] * RPM])
        lines[p] = rpm_line(ev, form, z_opt[p], rpms)
    ev, form = evs["robust"]
    summary["rpm_lines"] = lines
    rated = study.case.rig.rated_power
    summary["marginal_rates_robust"] = marginals(ev, form, z_opt["robust"], rated)
    summary["why_rpm"] = {
        p: why_rpm(p, z_opt[p], study, cmp[p]["in_sample"], lines[p], cmp[p]["solve"]["history"])
        for p in PROBLEMS
    }
    plot_rpm_lines(lines, out)
    if not (args.no_slice or quick):
        from drillopt.optim.run import grid_verification

        log(f"verification: {args.slice_shape} slice of the robust problem at its flow...")
        t1 = time.perf_counter()
        shape = [int(v) for v in args.slice_shape.split("x")]
        ver = grid_verification(study, ev, z_opt["robust"], grid=(2, 2, 2), slice_=shape)
        best = None
        for i, f in enumerate(ver["slice_bit_force_n"]):
            for j, w in enumerate(ver["slice_rotary_speed_rad_per_s"]):
                r = ver["slice_expected_rop_m_per_s"][i][j]
                if ver["slice_feasible"][i][j] and (best is None or r > best[0]):
                    best = (r, f, w)
        ver["slice_best_feasible"] = (
            None
            if best is None
            else {"expected_rop_m_per_h": best[0] * 3600, "wob_kn": best[1] / 1e3,
                  "rpm": best[2] * RPM}
        )  # fmt: skip
        summary["slice_check_robust"] = ver
        walls["slice_check_s"] = time.perf_counter() - t1
    for e, _ in evs.values():  # the scenario workers are done: free the cores for the map
        if e.pool is not None:
            e.pool.close()
    walls["rpm_lines_s"] = time.perf_counter() - t0

    if not (args.no_nonlinear or quick):
        log("linear against the full nonlinear forces at the optima...")
        t0 = time.perf_counter()
        rule = ev.rule(float(z_opt["robust"][0]))
        points = {"nominal optimum, nominal hook load": (z_opt["nominal"], 0.0)}
        for k, dw in enumerate(rule.deviations):  # every node of the robust problem
            points[f"robust optimum, Gauss node {k + 1}"] = (z_opt["robust"], float(dw))
        summary["nonlinear_check"] = nonlinear_check(study, points, compiler)
        summary["nonlinear_robust_limits"] = nonlinear_cvars(
            study, summary["nonlinear_check"], rule, ev.crit, float(z_opt["robust"][1])
        )
        walls["nonlinear_check_s"] = time.perf_counter() - t0
    else:
        summary["nonlinear_check"] = None
    if not args.no_map:
        log(f"map {args.map_wob} x {args.map_rpm} rpm at the robust flow...")
        summary["map"] = make_map(study, z_opt, args, out)
        walls["map_s"] = summary["map"]["wall_time_s"]
    if not args.no_campbell:
        log(f"Campbell diagram {args.campbell_rpm} rpm...")
        summary["campbell"] = make_campbell(study, z_opt, args, out)
        walls["campbell_s"] = summary["campbell"]["wall_time_s"]
    if not (args.no_gains or quick):
        t0 = time.perf_counter()
        summary["top_drive_gains"] = gains_part(args.study, solver, workers, compiler)
        walls["top_drive_gains_s"] = time.perf_counter() - t0
    else:
        summary["top_drive_gains"] = None
    walls["total_s"] = time.perf_counter() - t_all
    text = table(summary)
    if summary["top_drive_gains"]:
        text += "\n\n" + gains_table(summary)
    write_outputs(out, text, summary, walls)
    return 0


if __name__ == "__main__":
    sys.exit(main())
