"""The seed case with and without the full nonlinear forces f_ke + f_se.

Run: ``python studies/full_nonlinear.py [--t-end 20] [--eccentricity 5mm] [--out-dir DIR]``

The seed (Ritto, Soize, Sampaio 2009) switched f_ke and f_se off because a run took 60 minutes
with them, and stated that "the torsional and axial displacements are not very affected when
f_ke = f_se = 0 in the first twenty seconds". This study runs what it could not afford:

1. the seed case (100 kN, 100 rpm, 1.5 m/s, the seed's start) for ``--t-end`` seconds without
   and with the forces (consistent kinematics, :mod:`drillopt.fe.nonlinear`);
2. the same with a lateral excitation, a collar mass eccentricity (``--eccentricity``, default
   5 mm: a rotating unbalance force), since the seed case itself has none and its lateral
   motion stays at rest whatever the forces;
3. the excited case with the seed's literal kinematics (its eq. 6 displacement field and
   omega), to show what that choice does (``--skip-seed-kinematics`` leaves it out).

For each pair it writes the four panels overlaid (ROP, bit speed, torque-on-bit, force-on-bit),
the lateral panel (largest lateral displacement along the string, largest contact force), a
table of differences, and the statement of where the seed's claim holds: a bit quantity is
"not very affected" when the largest difference over the run stays below ``--threshold``
(default 5 %) of the quantity's range in the run without the forces; above that but below
``--level`` (default 1 %) of its mean it keeps its level and changes its fluctuation (the
force-on-bit, which varies by 3 % about 100 kN, is the case in point). Outputs: report.md,
summary.json and PNGs in ``--out-dir`` (default ``out/full_nonlinear``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np

RPM = 60 / (2 * math.pi)
#: (result key, scale to the shown unit, label)
PANELS = (
    ("rop", 3600.0, "ROP (m/h)"),
    ("bit_speed", RPM, "bit speed (rpm)"),
    ("torque_on_bit", 1e-3, "torque-on-bit (kN m)"),
    ("force_on_bit", 1e-3, "force-on-bit (kN)"),
)


def _run(case, model, opts):
    """Simulate; a run stopped by non-convergence or divergence returns what it computed."""
    from drillopt.dynamics.simulation import SimulationError, simulator

    t0 = time.perf_counter()
    sim = simulator(case, opts, model=model)
    try:
        res, stop = sim.run(), None
    except SimulationError as err:
        res, stop = err.result, str(err)
    return res, stop, time.perf_counter() - t0


def _valid(res) -> int:
    """Samples up to (not including) the first step whose correction did not converge."""
    bad = np.flatnonzero(~np.asarray(res["converged"], bool))
    return int(bad[0]) if bad.size else res.time.size


def _compare(lin, nl, threshold: float) -> dict:
    """Differences of the bit series and the lateral quantities of two runs (common span)."""
    m = min(_valid(lin), _valid(nl))
    out: dict = {"common_span_s": float(lin.time[m - 1])}
    for key, scale, _ in PANELS:
        a, b = lin[key][:m], nl[key][:m]
        rng = float(a.max() - a.min())
        d = np.abs(b - a)
        big = np.flatnonzero(d > threshold * rng)
        out[key] = {
            "range": rng * scale,
            "max_difference": float(d.max()) * scale,
            "max_difference_of_range": float(d.max() / rng) if rng > 0 else math.nan,
            "max_difference_of_mean": float(d.max() / abs(a.mean())) if a.mean() else math.nan,
            "first_time_above_threshold_s": float(lin.time[big[0]]) if big.size else None,
            "mean_linear": float(a.mean()) * scale,
            "mean_nonlinear": float(b.mean()) * scale,
        }
    la = lin["lateral_displacement"][:m].max(axis=1)
    lb = nl["lateral_displacement"][:m].max(axis=1)
    rng = float(la.max() - la.min())
    d = np.abs(lb - la)
    big = np.flatnonzero(d > threshold * rng) if rng > 0 else np.array([], int)
    out["lateral"] = {
        "max_difference_mm": float(d.max()) * 1e3,
        "max_difference_of_range": float(d.max() / rng) if rng > 0 else math.nan,
        "first_time_above_threshold_s": float(lin.time[big[0]]) if big.size else None,
    }
    for tag, res in (("linear", lin), ("nonlinear", nl)):
        lat, fc = res["lateral_displacement"][:m], res["contact_force"][:m]
        out[tag] = {
            "max_lateral_displacement_mm": float(lat.max()) * 1e3,
            "max_contact_force_kn": float(fc.max()) * 1e-3,
            "contact_time_fraction": float(np.mean(fc.max(axis=1) > 1.0)),
            "mean_iterations": float(res["iterations"][1:m].mean()),
            "max_iterations": int(res["iterations"][1:m].max()),
        }
    return out


def _plots(runs: dict, out: pathlib.Path, tag: str, title: str) -> list[str]:
    from drillopt.io.figures import new_figure

    names = []
    fig = new_figure((10, 9))
    axes = fig.subplots(4, 1, sharex=True)
    for ax, (key, scale, label) in zip(axes, PANELS, strict=True):
        for name, (res, _) in runs.items():
            m = _valid(res)
            ax.plot(res.time[:m], res[key][:m] * scale, lw=0.8, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    name = f"{tag}_bit.png"
    fig.savefig(out / name, dpi=110)
    names.append(name)

    fig = new_figure((10, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for name_, (res, _) in runs.items():
        m = _valid(res)
        t = res.time[:m]
        axes[0].plot(t, res["lateral_displacement"][:m].max(axis=1) * 1e3, lw=0.8, label=name_)
        axes[1].plot(t, res["contact_force"][:m].max(axis=1) * 1e-3, lw=0.8, label=name_)
    axes[0].set_ylabel("max lateral displacement (mm)")
    axes[1].set_ylabel("max contact force (kN)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title + ": lateral motion and contacts")
    fig.tight_layout()
    name = f"{tag}_lateral.png"
    fig.savefig(out / name, dpi=110)
    names.append(name)
    return names


def _verdict(cmp: dict, threshold: float, level: float) -> dict[str, list[str]]:
    """Sort the bit quantities: "holds" (largest difference below ``threshold`` of the range
    without the forces), "level" (above that, but below ``level`` of the mean magnitude: the
    fluctuation is affected, the level is not) and "fails" (above both)."""
    out: dict[str, list[str]] = {"holds": [], "level": [], "fails": []}
    for key, _, label in PANELS:
        c = cmp[key]
        txt = (
            f"{label}: largest difference {c['max_difference']:.3g} = "
            f"{100 * c['max_difference_of_range']:.2f} % of its range "
            f"({100 * c['max_difference_of_mean']:.2f} % of its mean)"
        )
        first = c["first_time_above_threshold_s"]
        if first is None:
            out["holds"].append(txt)
            continue
        txt += f", above {100 * threshold:g} % of the range from t = {first:.2f} s"
        out["level" if c["max_difference_of_mean"] < level else "fails"].append(txt)
    return out


def _table(cmp: dict) -> str:
    lines = [
        "| quantity | mean without | mean with | largest difference | of the range | of the mean |",
        "|---|---|---|---|---|---|",
    ]
    for key, _, label in PANELS:
        c = cmp[key]
        lines.append(
            f"| {label} | {c['mean_linear']:.4g} | {c['mean_nonlinear']:.4g} | "
            f"{c['max_difference']:.3g} | {100 * c['max_difference_of_range']:.3f} % | "
            f"{100 * c['max_difference_of_mean']:.3f} % |"
        )
    lat = cmp["lateral"]
    if math.isfinite(lat["max_difference_of_range"]):
        first = lat["first_time_above_threshold_s"]
        lines.append(
            f"| largest lateral displacement along the string (mm) | | | "
            f"{lat['max_difference_mm']:.3f} | {100 * lat['max_difference_of_range']:.1f} % "
            f"(above the threshold from {'never' if first is None else f'{first:.2f} s'}) | |"
        )
    for k, label, fmt in (
        ("max_lateral_displacement_mm", "max lateral displacement (mm)", "{:.3f}"),
        ("max_contact_force_kn", "max contact force (kN)", "{:.3f}"),
        ("contact_time_fraction", "share of time in contact (F_n > 1 N)", "{:.4f}"),
        ("mean_iterations", "mean iterations per step", "{:.3f}"),
    ):
        a, b = cmp["linear"][k], cmp["nonlinear"][k]
        lines.append(f"| {label} | {fmt.format(a)} | {fmt.format(b)} | | | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=20.0, help="simulated time, s (default 20)")
    ap.add_argument("--dt", type=float, default=None, help="time step, s (default the options')")
    ap.add_argument(
        "--eccentricity", default="5 mm", help="collar eccentricity of the excited pair ('5 mm')"
    )
    ap.add_argument("--threshold", type=float, default=0.05, help="share of the range (0.05)")
    ap.add_argument("--level", type=float, default=0.01, help="share of the mean (0.01)")
    ap.add_argument("--skip-seed-kinematics", action="store_true")
    ap.add_argument("--out-dir", default="out/full_nonlinear")
    args = ap.parse_args(argv)

    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.io.casefile import load_case
    from drillopt.io.units import parse_quantity
    from drillopt.reduced.model import build_model

    ecc = parse_quantity(args.eccentricity, "m", "--eccentricity", example="5 mm")
    out = pathlib.Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    case = load_case("ritto2009")
    model = build_model(case)
    clearance = (case.borehole.diameter - case.sections[-1].outer_diameter) / 2
    base = DynamicsOptions(t_end=args.t_end)
    if args.dt is not None:
        base = dataclasses.replace(base, dt=args.dt)

    pairs = {
        "seed": ("seed case (no lateral excitation)", dataclasses.replace(base)),
        "excited": (
            f"seed case, collar eccentricity {ecc * 1e3:g} mm",
            dataclasses.replace(base, eccentricity=ecc),
        ),
    }
    summary: dict = {
        "t_end_s": args.t_end,
        "dt_s": base.dt,
        "threshold": args.threshold,
        "level": args.level,
    }
    report = [
        "# The seed case with and without the full nonlinear forces f_ke + f_se",
        "",
        f"Runs of {args.t_end:g} s, dt = {base.dt:g} s, seed start, 100 kN / 100 rpm / 1.5 m/s. "
        f"'Not very affected': the largest difference stays below {100 * args.threshold:g} % "
        "of the quantity's range in the run without the forces; a quantity above that but "
        f"below {100 * args.level:g} % of its mean keeps its level and changes its fluctuation.",
        "",
    ]
    statements = []
    for tag, (title, opts) in pairs.items():
        runs = {}
        for label, on in (("without f_ke, f_se", False), ("with f_ke, f_se", True)):
            res, stop, wall = _run(case, model, dataclasses.replace(opts, nonlinear=on))
            runs[label] = (res, stop)
            summary.setdefault(tag, {})[f"wall_time_s_{'with' if on else 'without'}"] = wall
            print(f"{tag}: {label}: {wall:.1f} s" + (f" (stopped: {stop})" if stop else ""))
        if tag == "excited" and not args.skip_seed_kinematics:
            attempts = []
            for k, dt in enumerate((opts.dt, opts.dt / 4)):
                res, stop, wall = _run(
                    case,
                    model,
                    dataclasses.replace(opts, nonlinear=True, kinematics="seed", dt=dt),
                )
                if k == 0:
                    runs["with f_ke, f_se, seed's eq. 6 kinematics"] = (res, stop)
                m = _valid(res)
                attempts.append(
                    {
                        "dt_s": dt,
                        "stopped": stop,
                        "simulated_s": float(res.time[m - 1]),
                        "max_lateral_displacement_mm": float(res["lateral_displacement"][:m].max())
                        * 1e3,
                        "max_contact_force_kn": float(res["contact_force"][:m].max()) * 1e-3,
                    }
                )
                print(
                    f"{tag}: seed kinematics, dt {dt:g} s: {wall:.1f} s"
                    + (f" (stopped: {stop})" if stop else "")
                )
            summary[tag]["seed_kinematics"] = attempts
        (lin, _), (nl, nl_stop) = runs["without f_ke, f_se"], runs["with f_ke, f_se"]
        cmp = _compare(lin, nl, args.threshold)
        summary[tag].update(cmp)
        figs = _plots(runs, out, tag, title)
        verdict = _verdict(cmp, args.threshold, args.level)
        report += [f"## {title}", "", _table(cmp), ""]
        report += [f"![{f}]({f})" for f in figs] + [""]
        if nl_stop:
            report += [f"The run with the forces stopped: {nl_stop}", ""]
        lat_l = cmp["linear"]["max_lateral_displacement_mm"]
        lat_n = cmp["nonlinear"]["max_lateral_displacement_mm"]
        if cmp["common_span_s"] < lin.time[-1] - 1e-9:
            statements.append(
                f"- {title}: the comparison covers 0-{cmp['common_span_s']:.3f} s only (a run "
                "stopped)."
            )
        if tag == "seed":
            statements.append(
                f"- {title}: the lateral fields stay exactly zero with and without the forces "
                "(every nonlinear force on a lateral DOF carries a lateral factor), so f_ke "
                "vanishes identically and f_se reduces to the twist's shortening force "
                "E I_p theta_x'^2 / 2 (about 16 N): this pair cannot test the coupling through "
                "the lateral motion that the seed names ('especially to the lateral "
                "vibrations'); the excited pair below does."
            )
        if verdict["holds"]:
            statements.append(
                f"- {title}: the claim holds for " + "; ".join(verdict["holds"]) + "."
            )
        if verdict["level"]:
            statements.append(
                f"- {title}: the claim holds for the level but not for the fluctuation of "
                + "; ".join(verdict["level"])
                + f" (below {100 * args.level:g} % of the mean)."
            )
        if verdict["fails"]:
            statements.append(
                f"- {title}: the claim does not hold for " + "; ".join(verdict["fails"]) + "."
            )
        lat = cmp["lateral"]
        if math.isfinite(lat["max_difference_of_range"]):
            first = lat["first_time_above_threshold_s"]
            word = "is not very affected" if first is None else "is affected"
            statements.append(
                f"- {title}: the lateral motion {word}: the largest lateral displacement "
                f"along the string differs by up to {lat['max_difference_mm']:.2f} mm = "
                f"{100 * lat['max_difference_of_range']:.1f} % of its range"
                + (
                    ""
                    if first is None
                    else f", above {100 * args.threshold:g} % from t = {first:.2f} s"
                )  # fmt: skip
                + "."
            )
        statements.append(
            f"- {title}: lateral displacement max {lat_l:.3f} mm without, {lat_n:.3f} mm with; "
            f"max contact force {cmp['linear']['max_contact_force_kn']:.2f} kN without, "
            f"{cmp['nonlinear']['max_contact_force_kn']:.2f} kN with."
        )
        for sk in summary[tag].get("seed_kinematics", []):
            lat = sk["max_lateral_displacement_mm"]
            head = f"- {title}, with the seed's literal eq. 6 kinematics at dt = {sk['dt_s']:g} s:"
            sizes = (
                f"max lateral displacement {lat:.1f} mm (clearance {clearance * 1e3:.1f} mm), "
                f"max contact force {sk['max_contact_force_kn']:.0f} kN"
            )
            if sk["stopped"]:
                statements.append(
                    f"{head} the run stops after t = {sk['simulated_s']:.3f} s (last converged "
                    f"step; {sk['stopped'].split(';')[0]}); until then {sizes}. Under that field "
                    "a rigid spin of the bent string changes its shear energy "
                    "(drillopt.fe.nonlinear)."
                )
            else:
                statements.append(f"{head} the run goes through; {sizes}.")
    report += ["## Where the seed's claim holds", "", *statements, ""]
    text = "\n".join(report)
    (out / "report.md").write_text(text)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
