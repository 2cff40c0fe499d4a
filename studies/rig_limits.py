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
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

STUDY_FILE = Path(__file__).with_suffix(".toml")
RPM = 30.0 / math.pi  # rpm per rad/s
#: per limit: (label, unit, scale of the measure to the unit, multiply by the rig's rating)
LIMIT_UNITS = {
    "stick_slip": ("stick-slip CVaR_0.9(SS)", "-", 1.0, None),
    "buckling": ("buckling CVaR_0.9(WOBmax / f_c,cr)", "-", 1.0, None),
    "hole_cleaning": ("hole cleaning E[c]", "-", 1.0, None),
    "pump": ("pump pressure", "MPa", 1e-6, None),
    "top_drive_torque": ("top-drive torque CVaR_0.9(max T)", "kN m", 1e-3, "rated_torque"),
    "top_drive_power": ("top-drive power CVaR_0.9(max P)", "kW", 1e-3, "rated_power"),
    "mse": ("MSE", "MPa", 1e-6, None),
    "contact_force": ("contact force CVaR_0.9(max F)", "kN", 1e-3, None),
    "von_mises": ("von Mises CVaR_0.9(max sigma)", "MPa", 1e-6, None),
    "fatigue": ("fatigue CVaR_0.9(max damage rate)", "1/h", 3600.0, None),
}
PROBLEMS = ("nominal", "robust")
#: a limit this close to its bound (constraint value, relative) counts as "near" in the text:
#: the window maxima of the impacting runs scatter by 1-3 % between setpoints 1 kN and 2 rpm
#: apart (COBYQA's last evaluations, docs/optimization.md "The rig's limits set the speed")
NEAR_TOL = 0.03


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# -- the study and its quick version -----------------------------------------------------------
def quick_study(study):
    """The study cut down for the fast test: short runs, 2 nodes, few evaluations."""
    sim = dataclasses.replace(study.simulation, t_end=1.5, window_start=0.5)
    return dataclasses.replace(
        study,
        simulation=sim,
        scenarios=dataclasses.replace(study.scenarios, n=2),
        solver=dataclasses.replace(
            study.solver, cobyqa_max_evaluations=6, cobyqa_radius_start=0.3, cobyqa_radius_end=0.1
        ),
        verification=dataclasses.replace(study.verification, out_of_sample=4),
    )


def limit_table(report: dict, case) -> dict:
    """Each limit of an in-sample report in its unit: measure, bound, constraint value, active."""
    out = {}
    for name, lim in report["limits"].items():
        label, unit, scale, rating = LIMIT_UNITS.get(name, (name, "-", 1.0, None))
        k = scale * (getattr(case.rig, rating) if rating else 1.0)
        out[name] = {
            "label": label,
            "unit": unit,
            "value": lim["measure"] * k,
            "bound": lim["bound"] * k,
            "constraint_value": lim["constraint_value"],
            "active": lim["active"],
            "satisfied": lim["satisfied"],
        }
    return out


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


# -- 4. the map --------------------------------------------------------------------------------
def make_map(study, z_opt: dict, args, out: Path) -> dict:
    import drillopt
    from drillopt.io.figures import new_figure

    zr = z_opt["robust"]
    t_a, t_b = study.window
    t0 = time.perf_counter()
    mp = drillopt.map(
        study.case,
        wob=args.map_wob,
        rpm=args.map_rpm,
        flow=f"{zr[1]} m/s",
        t_end=study.simulation.t_end,
        dt=study.simulation.dt,
        window=(t_a, t_b),
        start=study.simulation.start,
        workers=args.workers,
        executor="serial" if args.quick else "processes",
        compile=not args.quick,
    )
    wall = time.perf_counter() - t0
    rig = study.case.rig
    wob_kn, rpm = mp.bit_forces / 1e3, mp.rpm
    rop = mp.nominal("mean_rop_m_per_s") * 3600
    power = mp.nominal("max_top_drive_power_w") / rig.rated_power
    contact = mp.nominal("max_contact_force_n") / 1e3
    sev = mp.nominal("stick_slip_severity")
    buck = mp.nominal("max_wob_over_critical")
    fig = new_figure((13, 9))
    axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
    panels = (
        (rop, "mean ROP (m/h)"),
        (power, "max top-drive power / rated (-)"),
        (contact, "max contact force (kN)"),
        (sev, "stick-slip severity (-)"),
    )
    for ax, (v, title) in zip(axes, panels, strict=True):
        im = ax.pcolormesh(rpm, wob_kn, v, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, shrink=0.85)
        # the power rating (white), buckling (red) and stick-slip (orange) boundaries
        for field, lev, color in ((power, 1.0, "white"), (buck, 1.0, "red"), (sev, 0.5, "orange")):
            if min(field.shape) > 1 and np.nanmin(field) < lev < np.nanmax(field):
                ax.contour(rpm, wob_kn, field, levels=[lev], colors=color, linewidths=1.4)
        for name, marker in (("nominal", "x"), ("robust", "o")):
            z = z_opt[name]
            ax.scatter(
                [z[2] * RPM], [z[0] / 1e3], marker=marker, s=60, color="red",
                facecolors="none" if marker == "o" else None, label=f"{name} optimum",
            )  # fmt: skip
        ax.set_title(title, fontsize=10)
    axes[0].legend(fontsize=8, loc="lower left")
    for ax in axes[2:]:
        ax.set_xlabel("rotary speed (rpm)")
    for ax in axes[::2]:
        ax.set_ylabel("bit force (kN)")
    fig.suptitle(
        f"{study.case.name}: nominal hook load, U_i = {zr[1]:.3f} m/s (the robust flow), window "
        f"[{t_a:g}, {t_b:g}] s; white: power = rating, red: WOBmax = f_c,cr, orange: severity 0.5",
        fontsize=10,
    )
    fig.savefig(out / "map.png", dpi=110)
    return {
        "wall_time_s": wall,
        "runs": int(mp.shape[0] * mp.shape[1]),
        "flow_m_per_s": float(zr[1]),
        "bit_force_kn": wob_kn.tolist(),
        "rpm": rpm.tolist(),
        "mean_rop_m_per_h": rop.tolist(),
        "max_top_drive_power_over_rated": power.tolist(),
        "max_top_drive_torque_kn_m": (mp.nominal("max_top_drive_torque_n_m") / 1e3).tolist(),
        "max_contact_force_kn": contact.tolist(),
        "stick_slip_severity": sev.tolist(),
        "max_wob_over_critical": buck.tolist(),
    }


# -- 5. the Campbell diagram -------------------------------------------------------------------
def make_campbell(study, z_opt: dict, args, out: Path) -> dict:
    import drillopt
    from drillopt.io.figures import new_figure
    from drillopt.lateral.plots import LABELS, STYLES

    zr = z_opt["robust"]
    t0 = time.perf_counter()
    dg = drillopt.campbell(
        study.case,
        rpm=args.campbell_rpm,
        orders=(1,),
        wob=f"{zr[0]} N",
        flow=f"{zr[1]} m/s",
        max_frequency=args.campbell_max_hz,
    )
    wall = time.perf_counter() - t0
    fig = new_figure((9, 6))
    ax = fig.subplots()
    x = np.asarray(dg.rpm, float)
    seen = set()
    for (t, w, _), f in dg.curves().items():
        lab = None if (t, w) in seen else LABELS.get((t, w), t)
        seen.add((t, w))
        ax.plot(x, f, lw=0.8, label=lab, **STYLES.get((t, w), {"color": "grey"}))
    ax.plot(x, x / 60.0, color="0.3", lw=1.5, label="1x (the unbalance)")
    if dg.critical_speeds:
        cr = np.array([c.rpm for c in dg.critical_speeds])
        ax.scatter(cr, cr / 60.0, s=14, facecolors="none", edgecolors="black", zorder=4)
    nearest = {}
    for name, ls in (("nominal", ":"), ("robust", "--")):
        r = z_opt[name][2] * RPM
        ax.axvline(r, color="red", ls=ls, lw=1.2, label=f"{name} optimum, {r:.1f} rpm")
        ones = sorted((c for c in dg.critical_speeds if c.order == 1), key=lambda c: abs(c.rpm - r))
        nearest[name] = [c.to_dict() for c in ones[:3]]
    # the mesh resolves the lateral spectrum to 1 % only up to 1.29 Hz (docs/lateral.md section 5)
    ax.axhline(1.29, color="0.6", lw=0.8, ls="-.", label="1.29 Hz: the mesh's 1 % limit")
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(0, dg.max_frequency_hz)
    ax.set_xlabel("rotary speed (rpm)")
    ax.set_ylabel("natural frequency (Hz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(
        f"Campbell diagram at the robust setpoint ({zr[0] / 1e3:.1f} kN, U_i {zr[1]:.3f} m/s)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(out / "campbell.png", dpi=110)
    one = [c.rpm for c in dg.critical_speeds if c.order == 1]
    return {
        "wall_time_s": wall,
        "rpm": list(dg.rpm),
        "critical_speeds_1x_rpm": one,
        "nearest_1x_critical_speeds": nearest,
    }


def plot_rpm_lines(lines: dict, out: Path) -> None:
    from drillopt.io.figures import new_figure

    fig = new_figure((10, 7))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for name, ls in (("nominal", ":"), ("robust", "-")):
        ln = lines[name]
        ax1.plot(ln["rpm"], ln["expected_rop_m_per_h"], ls=ls, marker=".", label=name)
        for n, c in ln["constraint_values"].items():
            ax2.plot(ln["rpm"], c, ls=ls, marker=".", label=f"{name}: {n}")
    ax1.set_ylabel("E[ROP] (m/h)")
    ax1.legend(fontsize=8)
    ax2.axhline(0, color="black", lw=0.8)
    ax2.set_ylabel("constraint value (<= 0 met)")
    ax2.set_xlabel("rotary speed (rpm) at the optimum's bit force and flow")
    ax2.set_ylim(-1.05, 0.5)
    ax2.legend(fontsize=6, ncol=2)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "rpm_line.png", dpi=110)


# -- 6. the top drive's gains -------------------------------------------------------------------
#: the soft_torque study's gain bounds: a fifth to five times the soft tuning of the seed string
GAIN_BOUNDS = {
    "top_drive_kp": {"lower": "0.1 kN*m*s", "upper": "2.2 kN*m*s"},
    "top_drive_ki": {"lower": "0.1 kN*m", "upper": "10 kN*m"},
}


def gains_part(study_file: str, solver: str, workers: int, compiler) -> dict:
    """The robust problem with every scenario's top drive a soft-speed one, its PI gains fixed
    at the soft tuning and free (the soft_torque study's bounds), each out of sample: the
    power limit bounds the largest power over the window, so a top drive that smooths the
    torque could buy speed."""
    import tomllib

    from drillopt.optim.run import optimize, out_of_sample
    from drillopt.optim.studyfile import load_study

    raw = tomllib.loads(Path(study_file).read_text())
    raw["simulation"]["top_drive"] = "soft"
    out = {}
    for label, free in (("soft_gains_fixed", False), ("soft_gains_free", True)):
        if free:
            raw["decision"].update({k: dict(v) for k, v in GAIN_BOUNDS.items()})
        study = load_study(raw)
        log(f"robust problem, soft top drive, gains {'free' if free else 'fixed'}...")
        t0 = time.perf_counter()
        res, ev = optimize(
            study, solver=solver, compiler=compiler, workers=workers if workers > 1 else None
        )
        wall = time.perf_counter() - t0
        if ev.pool is not None:
            ev.pool.close()
        oos = out_of_sample(study, res.z, workers=workers, compiler=compiler)
        sp = res.report["setpoint"]
        log(
            f"  {res.status} after {res.iterations} evaluations, {wall:.0f} s: "
            f"{sp['wob_kn']:.2f} kN, {sp['rpm']:.1f} rpm; E[ROP] "
            f"{res.report['expected_rop_m_per_h']:.3f} m/h; active: "
            f"{', '.join(res.report['active_limits']) or 'none'}"
        )
        out[label] = {
            "setpoint": sp,
            "z": res.z.tolist(),
            "status": res.status,
            "success": res.success,
            "evaluations": res.iterations,
            "wall_time_s": wall,
            "in_sample": res.report,
            "limits": limit_table(res.report, study.case),
            "active_limits": list(res.report["active_limits"]),
            "out_of_sample": {k: v for k, v in oos.items() if "samples" not in k},
        }
    return out


# -- the table ---------------------------------------------------------------------------------
def table(summary: dict) -> str:
    cmp = summary["compare"]
    lim = summary["limits"]
    lines = ["| quantity | nominal | robust |", "|---|---|---|"]

    def add(label, fmt, get):
        vals = []
        for p in PROBLEMS:
            try:
                v = get(p)
                vals.append(fmt.format(v) if v is not None else "-")
            except (KeyError, TypeError):
                vals.append("-")
        lines.append(f"| {label} | {vals[0]} | {vals[1]} |")

    add("bit force (kN)", "{:.2f}", lambda p: cmp[p]["wob_kn"])
    add("rotary speed (rpm)", "{:.1f}", lambda p: cmp[p]["rpm"])
    add("U_i (m/s)", "{:.3f}", lambda p: cmp[p]["inlet_velocity_m_per_s"])
    add("flow (L/min)", "{:.0f}", lambda p: cmp[p]["flow_l_per_min"])
    add("E[ROP] in sample (m/h)", "{:.3f}", lambda p: cmp[p]["in_sample"]["expected_rop_m_per_h"])
    add("E[ROP] out of sample (m/h)", "{:.3f}", lambda p: cmp[p]["expected_rop_m_per_h"])
    for n, entry in lim["robust"].items():
        add(
            f"{entry['label']} ({entry['unit']}), bound {entry['bound']:.4g}",
            "{}",
            lambda p, n=n: (
                f"{lim[p][n]['value']:.4g}" + (" **active**" if lim[p][n]["active"] else "")
            ),
        )
    oos = lambda p: cmp[p]["out_of_sample"]  # noqa: E731
    add("P(severity > 0.5) out of sample", "{:.3f}", lambda p: oos(p)["p_stick_slip"])
    add("P(WOBmax > f_c,cr) out of sample", "{:.3f}", lambda p: oos(p)["p_buckling"])
    add("hole-cleaning margin out of sample", "{:.4f}", lambda p: oos(p)["hole_cleaning_margin"])
    add(
        "max top-drive torque out of sample (kN m)",
        "{:.2f}",
        lambda p: oos(p)["max_top_drive_torque_n_m"] / 1e3,
    )
    add(
        "max top-drive power out of sample (kW)",
        "{:.1f}",
        lambda p: oos(p)["max_top_drive_power_w"] / 1e3,
    )
    add("P(power > rating) out of sample", "{:.3f}", lambda p: oos(p)["p_top_drive_power"])
    add(
        "max contact force out of sample (kN)",
        "{:.0f}",
        lambda p: oos(p)["max_contact_force_n"] / 1e3,
    )
    add("max von Mises out of sample (MPa)", "{:.1f}", lambda p: oos(p)["max_von_mises_pa"] / 1e6)
    add("P(von Mises > allowable) out of sample", "{:.3f}", lambda p: oos(p)["p_von_mises"])
    add(
        "mean / max damage rate out of sample (1/h)",
        "{}",
        lambda p: (
            f"{oos(p)['mean_fatigue_damage_per_hour']:.3g} / "
            f"{oos(p)['max_fatigue_damage_per_hour']:.3g}"
        ),
    )
    add("P(damage rate > bound) out of sample", "{:.3f}", lambda p: oos(p)["p_fatigue"])
    add("active limits", "{}", lambda p: ", ".join(cmp[p]["active_limits"]) or "none")
    add("solver status", "{}", lambda p: cmp[p]["solver_status"])
    add(
        "evaluations, wall time (s)",
        "{}",
        lambda p: f"{cmp[p]['solve']['iterations']}, {cmp[p]['solve']['wall_time_s']:.0f}",
    )
    text = "\n".join(lines)
    text += "\n\nWhy the rotary speed ends where it does:\n" + "\n".join(
        f"- {summary['why_rpm'][p]}" for p in PROBLEMS
    )
    return text


def gains_table(summary: dict) -> str:
    """The robust optimum with the ideal top drive against the soft one, gains fixed and free."""
    g = summary["top_drive_gains"]
    cols = {"ideal": summary["compare"]["robust"]} | g
    lines = ["| robust optimum | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]

    def add(label, get):
        lines.append(f"| {label} | " + " | ".join(get(c) for c in cols.values()) + " |")

    def sp(c):
        return c["setpoint"] if "setpoint" in c else c

    add(
        "setpoint",
        lambda c: (
            f"{sp(c)['wob_kn']:.2f} kN, {sp(c)['rpm']:.1f} rpm, "
            f"{sp(c)['inlet_velocity_m_per_s']:.3f} m/s"
        ),
    )
    add(
        "k_p (N m s/rad), k_i (N m/rad)",
        lambda c: (
            f"{sp(c)['top_drive_kp_n_m_s_per_rad']:.0f}, {sp(c)['top_drive_ki_n_m_per_rad']:.0f}"
            if "top_drive_kp_n_m_s_per_rad" in sp(c)
            else "-"
        ),
    )
    add("E[ROP] in sample (m/h)", lambda c: f"{c['in_sample']['expected_rop_m_per_h']:.3f}")
    add(
        "E[ROP] out of sample (m/h)",
        lambda c: f"{c['out_of_sample']['expected_rop_m_per_h']:.3f}",
    )
    kw = summary["rig"]["rated_power"] / 1e3
    add(
        "power CVaR (kW)",
        lambda c: f"{c['in_sample']['limits']['top_drive_power']['measure'] * kw:.1f}",
    )
    add(
        "max power out of sample (kW)",
        lambda c: f"{c['out_of_sample']['max_top_drive_power_w'] / 1e3:.1f}",
    )
    add("active limits", lambda c: ", ".join(c["active_limits"]) or "none")
    return "\n".join(lines)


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
    from drillopt.io.jsondata import json_clean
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
    summary["wall_times"] = walls
    text = table(summary)
    if summary["top_drive_gains"]:
        text += "\n\n" + gains_table(summary)
    text += "\n\nwall times (s): " + ", ".join(f"{k} {v:.1f}" for k, v in walls.items())
    print(text)
    (out / "table.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(json_clean(summary), indent=1, allow_nan=False))
    log(f"written to {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
