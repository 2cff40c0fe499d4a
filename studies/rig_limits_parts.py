"""The parts of ``studies/rig_limits.py`` that draw and tabulate: the limits' units, the quick
study, the map (part 4), the Campbell diagram (part 5), the speed lines' figure, the soft top
drive's part (6) and the tables (docs/optimization.md, "The rig's limits set the speed").
Imported by ``studies/rig_limits.py`` and ``studies/rig_limits_nonlinear.py``; not a script."""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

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


def write_outputs(out: Path, text: str, summary: dict, walls: dict) -> None:
    """Print the table with the wall times, write it to table.md and the plain-data summary
    (with the wall times) to summary.json in ``out``."""
    import json

    from drillopt.io.jsondata import json_clean

    summary["wall_times"] = walls
    text += "\n\nwall times (s): " + ", ".join(f"{k} {v:.1f}" for k, v in walls.items())
    print(text)
    (out / "table.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(json_clean(summary), indent=1, allow_nan=False))
    log(f"written to {out}/")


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
