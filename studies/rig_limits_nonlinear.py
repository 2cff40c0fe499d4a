"""The rig's limits with the full nonlinear forces: the robust and nominal setpoints of
``studies/rig_limits.toml`` solved again with ``[model] nonlinear_forces = true`` (docs/
optimization.md, "The rig's limits set the speed", last part).

Run: ``python studies/rig_limits_nonlinear.py [--study studies/rig_limits.toml]
[--out out/rig_limits_nonlinear] [--workers 2] [--problems nominal,robust]
[--linear out/rig_limits/summary.json | --solve-linear] [--start-from-linear]
[--start kN,m/s,rpm] [--solve-without fatigue] [--max-evaluations N] [--radius-start R]
[--samples N] [--linear-samples N] [--scenarios RULE:N[:SEED]] [--quick]``
(``--solve-without``: limits left out of the solve, still checked out of sample;
``--scenarios``: the solve's in-sample rule instead of the study's ``[scenarios]``, for example
``sample:20``; each COBYQA evaluation prints a line).

Why: at the optima of the study with the linearised forces, the full nonlinear forces f_ke,
f_se (docs/model.md section 7) change the ROP and the von Mises stress by 0.2 % but the window's
peak weight-on-bit by +40-70 % and the peak torque and power by +8-20 % (``studies/
rig_limits.py`` part 3): the whirling collars' large lateral motion is where the linearisation
about the prestressed straight state stops holding. The linear answer is then infeasible with
the nonlinear forces, and the limits that set the speed (power, buckling) are exactly those
they move. This script says what the answer is with them.

1. The nominal and robust problems of the study with the nonlinear forces, COBYQA (the same
   settings), each optimum checked out of sample on the study's fresh Monte Carlo set, with the
   nonlinear forces (:func:`drillopt.optim.run.out_of_sample`), its active limits.
2. The linear optima (from ``--linear``, the ``summary.json`` of ``studies/rig_limits.py``; or
   solved here with ``--solve-linear``) evaluated with the nonlinear forces: in sample (every
   limit's measure and constraint value) and out of sample: which limits they break.

``--quick`` (the fast test): 1.5 s runs, 2 Gauss nodes, 6 evaluations, 4 out-of-sample draws,
no linear optima (its numbers check the plumbing, not the physics).

3. In sample against out of sample (``consistency`` in summary.json, the last rows of
   table.md): for the stick-slip and buckling limits, the in-sample CVaR and P(> bound) of the
   solve's scenarios beside the same measures of the out-of-sample set (the CVaR with a
   bootstrap 90 % interval): whether the scenarios the solve saw represent the tail it bounds.

Outputs in ``--out`` (checked writable before any work): summary.json (plain data) and
table.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STUDY_FILE = HERE / "rig_limits.toml"
PROBLEMS = ("nominal", "robust")


def _rig_limits():
    """studies/rig_limits.py, for its quick study, its limit tables and its log."""
    spec = importlib.util.spec_from_file_location("rig_limits_study", HERE / "rig_limits.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RIG = _rig_limits()
log = RIG.log


def with_nonlinear_forces(study):
    """The study with its case's ``[model] nonlinear_forces = true`` (everything else equal)."""
    case = study.case
    model = dataclasses.replace(case.model, nonlinear_forces=True)
    return dataclasses.replace(study, case=dataclasses.replace(case, model=model))


def solve_both(
    study,
    workers: int,
    compiler,
    problems=PROBLEMS,
    samples: int | None = None,
    solve_study=None,
    starts: dict | None = None,
) -> tuple[dict, dict]:
    """The optima of the problems of ``solve_study`` (default ``study``; COBYQA, from
    ``starts[problem]`` or the study's start), each out of sample on ``study`` (``samples``
    draws, the study's by default), as ``compare`` records them
    (:func:`drillopt.optim.run.optimum_entry`), and their evaluators."""
    from drillopt.optim.run import optimize, optimum_entry, out_of_sample

    pool = workers if workers > 1 else None
    executor = "processes" if workers > 1 else "serial"
    out, evs = {}, {}
    solve_study = study if solve_study is None else solve_study
    for name in problems:
        z0 = None if not starts else starts.get(name)
        log(
            f"solving the {name} problem with the nonlinear forces (cobyqa"
            + ("" if z0 is None else f", from {np.round(np.asarray(z0, float), 4).tolist()}")
            + ")..."
        )
        res, ev = optimize(
            solve_study,
            nominal=name == "nominal",
            solver="cobyqa",
            compiler=compiler,
            workers=pool,
            z_start=z0,
            verbose=True,  # one line per evaluation: progress of a long solve
        )
        evs[name] = ev
        sp = res.report["setpoint"]
        log(
            f"  {res.status} after {res.iterations} evaluations, {res.wall_time_s:.0f} s: "
            f"{sp['wob_kn']:.2f} kN, {sp['rpm']:.1f} rpm, U_i {sp['inlet_velocity_m_per_s']:.3f} "
            f"m/s; active: {', '.join(res.report['active_limits']) or 'none'}"
        )
        log(f"out-of-sample Monte Carlo of the {name} setpoint (nonlinear forces)...")
        oos = out_of_sample(
            study, res.z, samples=samples, workers=workers, executor=executor,
            compiler=compiler, crit=evs[name].crit,
        )  # fmt: skip
        out[name] = optimum_entry(res, oos)
    return out, evs


def linear_optima(args, study, workers: int, compiler) -> dict | None:
    """The linear study's optima z (SI) by problem: from ``--linear`` or solved here."""
    if args.linear:
        data = json.loads(Path(args.linear).read_text())
        return {p: data["compare"][p]["solve"]["z"] for p in PROBLEMS}
    if args.solve_linear:
        log("the linear-force optima (--solve-linear)...")
        lin, evs = solve_both(study, workers, compiler)
        for ev in evs.values():
            if ev.pool is not None:
                ev.pool.close()
        return {p: lin[p]["solve"]["z"] for p in PROBLEMS}
    return None


def linear_optima_with_nonlinear_forces(
    study_nl, z_lin: dict, evs: dict, workers, compiler, samples: int | None = None
):
    """Each linear optimum in its own problem with the nonlinear forces: in sample (every
    limit's measure, bound, constraint value) and out of sample (``samples`` draws; 0: not)."""
    from drillopt.optim.formulation import Formulation
    from drillopt.optim.run import out_of_sample

    out = {}
    executor = "processes" if workers > 1 else "serial"
    for p in evs:
        z = np.asarray(z_lin[p], float)
        ev = evs[p]
        form = Formulation.from_study(study_nl, ev.rule(float(z[0])).weights.size)
        rep = form.report(ev.evaluate(z, derivatives=False))
        oos = {}
        if samples != 0:
            log(f"the linear {p} optimum out of sample with the nonlinear forces...")
            oos = out_of_sample(
                study_nl, z, samples, workers=workers, executor=executor, compiler=compiler,
                crit=ev.crit,
            )  # fmt: skip
        out[p] = {
            "z": z.tolist(),
            "in_sample": rep,
            "limits": RIG.limit_table(rep, study_nl.case),
            "broken_limits": [n for n, v in rep["limits"].items() if not v["satisfied"]],
            "out_of_sample": {k: v for k, v in oos.items() if "samples" not in k},
        }
    return out


#: Bootstrap resamples of the out-of-sample CVaR's interval, and its seed
BOOTSTRAP, BOOTSTRAP_SEED = 2000, 7

#: The limits compared in sample and out of sample: name -> (out-of-sample samples key,
#: divided by f_c,cr?) -- the per-scenario quantity of the limit (docs/optimization.md
#: "Limits": the severity; WOBmax / f_c,cr)
CONSISTENCY = {"stick_slip": ("severity_samples", False), "buckling": ("wob_max_samples_n", True)}


def consistency(entry: dict, study) -> dict:
    """In sample against out of sample for the CVaR limits of :data:`CONSISTENCY` of one
    optimum (``entry``: :func:`drillopt.optim.run.optimum_entry`'s record): the solve's CVaR and
    P(g > max) over its scenarios, the out-of-sample set's CVaR_beta (the discrete CVaR of
    equal-weight samples, :func:`drillopt.optim.risk.cvar`) with a percentile-bootstrap 90 %
    interval (``scipy.stats.bootstrap``), and its P(g > max) with the binomial standard error."""
    from scipy.stats import bootstrap

    from drillopt.optim.risk import cvar

    ins, oos = entry["in_sample"], entry["out_of_sample"]
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    out = {}
    for name, (key, per_fcr) in CONSISTENCY.items():
        if name not in ins["limits"] or key not in oos:
            continue
        lim = study.limit(name)
        g = np.asarray(oos[key], float)
        if per_fcr:
            g = g / oos["critical_bit_force_n"]
        w = np.full(g.size, 1.0 / g.size)
        boot = bootstrap(
            (g,),
            lambda x, beta=lim.beta: cvar(x, np.full(x.size, 1.0 / x.size), beta),
            vectorized=False,
            n_resamples=BOOTSTRAP,
            confidence_level=0.9,
            method="percentile",
            random_state=rng,
        ).confidence_interval
        p = float(np.mean(g > lim.max))
        out[name] = {
            "beta": lim.beta,
            "max": lim.max,
            "in_sample_cvar": ins["limits"][name]["measure"],
            "in_sample_p_over_max": ins["limits"][name]["probability_over_max"],
            "out_of_sample_cvar": cvar(g, w, lim.beta),
            "out_of_sample_cvar_90": [float(boot.low), float(boot.high)],
            "out_of_sample_p_over_max": p,
            "out_of_sample_p_standard_error": float(np.sqrt(p * (1 - p) / g.size)),
            "out_of_sample_draws": int(g.size),
        }
    return out


def table(summary: dict) -> str:
    """The nonlinear optima beside the linear optima evaluated with the nonlinear forces."""
    cmp, lin = summary["compare"], summary.get("linear_optima")
    probs = summary["problems"]
    cols = [("nonlinear " + p, cmp[p], summary["limits"][p]) for p in probs]
    if lin:
        cols += [("linear " + p + " (nonlinear forces)", None, lin[p]["limits"]) for p in probs]
    lines = ["| quantity | " + " | ".join(c[0] for c in cols) + " |"]
    lines.append("|---" * (len(cols) + 1) + "|")
    rpm = 30 / np.pi

    def row(label, values):
        lines.append(f"| {label} | " + " | ".join(values) + " |")

    def z_of(i):
        c = cols[i]
        if c[1] is not None:
            return np.asarray(c[1]["solve"]["z"], float)
        return np.asarray(lin[probs[i - len(probs)]]["z"], float)

    zs = [z_of(i) for i in range(len(cols))]
    row("bit force (kN)", [f"{z[0] / 1e3:.2f}" for z in zs])
    row("rotary speed (rpm)", [f"{z[2] * rpm:.1f}" for z in zs])
    row("U_i (m/s)", [f"{z[1]:.3f}" for z in zs])
    n = len(probs)
    ins = [c[1]["in_sample"] if c[1] else lin[probs[i - n]]["in_sample"] for i, c in
           enumerate(cols)]  # fmt: skip
    oos = [c[1]["out_of_sample"] if c[1] else lin[probs[i - n]]["out_of_sample"] for i, c in
           enumerate(cols)]  # fmt: skip
    row("E[ROP] in sample (m/h)", [f"{r['expected_rop_m_per_h']:.3f}" for r in ins])
    row(
        "E[ROP] out of sample (m/h)",
        [f"{o['expected_rop_m_per_h']:.3f}" if o else "-" for o in oos],
    )
    for n, entry in cols[0][2].items():
        row(
            f"{entry['label']} ({entry['unit']}), bound {entry['bound']:.4g}",
            [
                f"{c[2][n]['value']:.4g}"
                + (" **active**" if c[2][n]["active"] else "")
                + ("" if c[2][n]["satisfied"] else " (broken)")
                for c in cols
            ],
        )
    for key, label in (
        ("p_stick_slip", "P(severity > 0.5)"),
        ("p_buckling", "P(WOBmax > f_c,cr)"),
        ("p_top_drive_power", "P(power > rating)"),
        ("p_von_mises", "P(von Mises > allowable)"),
        ("p_fatigue", "P(damage rate > bound)"),
    ):
        row(label + " out of sample", [f"{o[key]:.3f}" if key in o else "-" for o in oos])
    row(
        "active limits",
        [", ".join(r["active_limits"]) or "none" for r in ins],
    )
    for name in CONSISTENCY:
        cons = [summary.get("consistency", {}).get(p, {}).get(name) for p in probs]
        if not any(cons):
            continue
        label = next(c for c in cons if c)
        for text, cell in (
            (
                f"{name} CVaR_{label['beta']:g}: in sample / out of sample [90 %]",
                lambda c: (
                    f"{c['in_sample_cvar']:.3f} / {c['out_of_sample_cvar']:.3f} "
                    f"[{c['out_of_sample_cvar_90'][0]:.3f}, {c['out_of_sample_cvar_90'][1]:.3f}]"
                ),
            ),
            (
                f"{name} P(> {label['max']:g}): in sample / out of sample (+- s.e.)",
                lambda c: (
                    f"{c['in_sample_p_over_max']:.3f} / {c['out_of_sample_p_over_max']:.3f}"
                    f" +- {c['out_of_sample_p_standard_error']:.3f}"
                ),
            ),
        ):
            row(text, [cell(c) if c else "-" for c in cons] + ["-"] * (len(cols) - len(probs)))
    row(
        "COBYQA evaluations, wall (s)",
        [
            f"{c[1]['solve']['iterations']}, {c[1]['solve']['wall_time_s']:.0f}" if c[1] else "-"
            for c in cols
        ],
    )
    return "\n".join(lines)


def parse_scenarios(text: str, default):
    """``--scenarios 'RULE:N[:SEED]'`` as a :class:`drillopt.optim.study.ScenarioRule` (the
    seed of ``default`` when it is not given)."""
    from drillopt.optim.study import RULES, ScenarioRule

    parts = text.split(":")
    try:
        rule, n = parts[0].strip(), int(parts[1])
        seed = int(parts[2]) if len(parts) > 2 else default.seed
    except (IndexError, ValueError):
        raise SystemExit(
            f"--scenarios: got {text!r}, expected 'RULE:N[:SEED]', for example 'sample:20'"
        ) from None
    if rule not in RULES or n < 1 or seed < 0 or len(parts) > 3:
        raise SystemExit(
            f"--scenarios: got {text!r}, expected a rule of {', '.join(RULES)}, "
            "N >= 1 and SEED >= 0"
        )
    return ScenarioRule(rule, n, seed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(STUDY_FILE), help="the study file")
    ap.add_argument("--out", default="out/rig_limits_nonlinear", help="output folder")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--linear", default=None, help="summary.json of studies/rig_limits.py")
    ap.add_argument("--solve-linear", action="store_true", help="solve the linear optima here")
    ap.add_argument("--quick", action="store_true", help="the tiny version of the fast test")
    ap.add_argument(
        "--problems", default="nominal,robust", help="the problems to solve: nominal,robust"
    )
    ap.add_argument("--samples", type=int, default=None, help="out-of-sample draws")
    ap.add_argument(
        "--solve-without",
        default="",
        help="limits left out of the solve (comma-separated; still checked out of sample)",
    )
    ap.add_argument(
        "--start-from-linear", action="store_true", help="start each solve at its linear optimum"
    )
    ap.add_argument(
        "--start",
        default=None,
        help="start of the solves instead: 'kN,m/s,rpm' (a continuation of an earlier solve)",
    )
    ap.add_argument("--max-evaluations", type=int, default=None, help="COBYQA's evaluations")
    ap.add_argument("--radius-start", type=float, default=None, help="COBYQA's first radius")
    ap.add_argument(
        "--linear-samples", type=int, default=None, help="out-of-sample draws of the linear optima"
    )
    ap.add_argument(
        "--scenarios",
        default=None,
        help="the solve's in-sample rule instead of the study's: 'RULE:N[:SEED]' (gauss, sample)",
    )
    args = ap.parse_args(argv)
    problems = tuple(p.strip() for p in args.problems.split(",") if p.strip())
    if not problems or any(p not in PROBLEMS for p in problems):
        raise SystemExit(f"--problems: got {args.problems!r}, expected some of nominal,robust")
    from drillopt.cli.common import check_output

    out = check_output(args.out, "--out", "folder")  # before any work
    if args.linear and not Path(args.linear).is_file():
        raise SystemExit(f"--linear: got {args.linear!r}, expected the summary.json of a run")
    from drillopt.optim.studyfile import load_study

    t_all = time.perf_counter()
    study = load_study(args.study)
    quick = args.quick
    if quick:
        study = RIG.quick_study(study)
    compiler = "auto"
    workers = 1 if quick else max(1, args.workers)
    study_nl = with_nonlinear_forces(study)
    t0 = time.perf_counter()
    without = tuple(n.strip() for n in args.solve_without.split(",") if n.strip())
    names = {lim.name for lim in study_nl.limits}
    if any(n not in names for n in without):
        raise SystemExit(
            f"--solve-without: got {args.solve_without!r}, expected limits of the study"
        )
    solver = study_nl.solver
    if args.max_evaluations is not None:
        solver = dataclasses.replace(solver, cobyqa_max_evaluations=args.max_evaluations)
    if args.radius_start is not None:
        solver = dataclasses.replace(solver, cobyqa_radius_start=args.radius_start)
    scenarios = study_nl.scenarios
    if args.scenarios is not None:
        scenarios = parse_scenarios(args.scenarios, scenarios)
    solve_study = dataclasses.replace(
        study_nl,
        scenarios=scenarios,
        limits=tuple(
            dataclasses.replace(lim, enabled=False) if lim.name in without else lim
            for lim in study_nl.limits
        ),
        solver=solver,
    )
    z_lin = None if quick else linear_optima(args, study, workers, compiler)
    if args.start_from_linear and z_lin is None:
        raise SystemExit("--start-from-linear: expected --linear or --solve-linear")
    starts = z_lin if args.start_from_linear else None
    if args.start is not None:
        try:
            f_kn, u, rpm = (float(v) for v in args.start.split(","))
        except ValueError:
            raise SystemExit(
                f"--start: got {args.start!r}, expected 'kN,m/s,rpm', for example '80,1.4,140'"
            ) from None
        starts = dict.fromkeys(problems, [f_kn * 1e3, u, rpm * np.pi / 30])
    cmp, evs = solve_both(study_nl, workers, compiler, problems, args.samples, solve_study, starts)
    walls = {"nonlinear_solves_s": time.perf_counter() - t0}
    summary: dict = {
        "study": study.name,
        "quick": quick,
        "nonlinear_forces": True,
        "kinematics": study_nl.case.model.kinematics,
        "compare": cmp,
        "problems": list(problems),
        "solve_without": list(without),
        "start_from_linear": bool(args.start_from_linear),
        "start": args.start,
        "cobyqa": dataclasses.asdict(solver),
        "scenarios": dataclasses.asdict(scenarios),
        "consistency": {p: consistency(cmp[p], study_nl) for p in problems},
        "active_limits": {p: cmp[p]["active_limits"] for p in problems},
        "limits": {p: RIG.limit_table(cmp[p]["in_sample"], study_nl.case) for p in problems},
    }
    if z_lin is not None:
        t0 = time.perf_counter()
        # the evaluators are the solve's: its limits in sample (the left-out ones are not
        # computed), the study's out of sample
        summary["linear_optima"] = linear_optima_with_nonlinear_forces(
            solve_study, z_lin, evs, workers, compiler, args.linear_samples
        )
        walls["linear_optima_s"] = time.perf_counter() - t0
    for ev in evs.values():
        if ev.pool is not None:
            ev.pool.close()
    walls["total_s"] = time.perf_counter() - t_all
    RIG.write_outputs(out, table(summary), summary, walls)
    return 0


if __name__ == "__main__":
    sys.exit(main())
