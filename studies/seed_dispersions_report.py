"""The report of ``studies/seed_dispersions.py``: what the seed reports, the figures' headers,
the conclusion written from the default run, and the tables (docs/dispersions.md). Imported by
the script; not a script."""

from __future__ import annotations

from typing import Any

#: what the seed reports for sigma = 5 kN (docs/model.md section 9), as fractions
SEED_5KN = {
    "rop_mean": 0.043,
    "rop_max": 0.16,
    "bit_speed_max": 0.26,
    "torque_on_bit_max": 0.12,
    "force_on_bit_max": 0.06,
}
QUANTITIES = ("rop", "bit_speed", "torque_on_bit", "force_on_bit")
HEADERS = {
    "rop_mean": "ROP mean",
    "rop_max": "ROP max",
    "bit_speed_max": "bit speed max",
    "torque_on_bit_max": "TOB max",
    "force_on_bit_max": "FOB max",
}
#: the default run (seed, samples) the conclusion was written from
CONCLUDED = (2009, 200)
CONCLUSION = """\
### What accounts for the difference (measured with seed 2009, 200 draws, 20 s)

- No single choice, and no combination measured, gives the seed's five figures together.
- The initial state is the factor that matters. The baseline's maxima (ROP 83 %, bit speed
  68 %, torque-on-bit 60 %, near 18 s) are the stick-slip transient of the "seed" start, whose
  cycle phase drifts with W_0; its force-on-bit maximum (16.4 %, at 0.34 s) is the hook-load
  step's axial wave. From the "steady" start (the string twisted and compressed by the steady
  bit loads, the hook-load deviation in the initial state) every maximum falls below the
  seed's, 9.1 / 9.7 / 9.4 / 4.9 % against 16 / 26 / 12 / 6 %, and stays below whatever the
  window, the definition or the reading of c_1, c_2 (the response is nearly stationary). The
  seed's maxima lie between our two starts. The static twist alone (-t_bit / k_t = -4.5 rad
  at the "seed" start) brings the ROP and torque-on-bit maxima down to 31 % and 23 % and keeps
  the step's 16.4 % on the force-on-bit.
- The seed's ROP mean (4.3 %) is reached by no variant that ran: 7.3 % from the steady start,
  5.3 % with e x 10 (another bit-rock law), 5.7 % for the dispersion of the realisations'
  time means. A string drilling steadily at the setpoint has 7.6 % by the bit-rock law's slope
  alone (a2 Z^2 sigma / ROP): none of the choices measured here accounts for 4.3 %.
- The seed's force-on-bit maximum (6 %) is near sigma / f_c = 5 %, what a string without the
  step at t = 0 sees (steady start: 4.9 %); every "seed" start keeps 16.4 % unless the window
  leaves out the first 2.5 s (10.7 %) or 10 s (8.4 %).
- No effect (at most 0.11 percentage point): dt = 1 ms and 0.5 ms, c_1 = c_2 = 0 (which is also
  a modal damping ratio on a rigid-body mode), the full nonlinear forces f_ke, f_se, and the
  contact smoothing (not varied: the contact law is never reached).
- Smaller moves that leave the maxima above the seed's: c_1, c_2 read as coefficients of the
  mass-normalised rigid modes (ROP max 52 %, bit speed 47 %, torque-on-bit 35 %); e x 2 (ROP
  max 26 %, torque-on-bit 18 %) and e x 10 (18 %, 4 %), which change the bit-rock law at the
  operating point; the window 0-5 s (bit speed 27.8 %, the seed's 26 %, but ROP 27 %,
  torque-on-bit 24 %, force-on-bit 16.4 %); the dispersion over the time mean of the ensemble
  mean (ROP max 26 %, torque-on-bit 34 %).
- e x 0.1 (0.2 rad/s) could not be measured: every realisation stops at a step whose
  correction does not converge.
- Monte Carlo noise: over six seeds of 200 draws the baseline's ROP maximum is 76 +- 6 %
  (69-83 %) and its bit-speed maximum 61 +- 6 % (55-68 %); the figures of issue 14 (70.8 %,
  55.5 %) are within that spread. The steady start's figures have standard deviations of 1
  percentage point or less.
"""

CONTACT_NOTE = """\
The contact smoothing d (`drillopt.dynamics.forces.CONTACT_SMOOTHING`, 1e-7 m) is not varied.
It is a module constant with no public setting, and `drillopt.dynamics.newmark` imports its own
copy at import time (the bound under which a step skips the contact law), so assigning the
constant in `forces` would change the contact law but not that bound: not a clean change.
Nor would it matter here: with no lateral excitation (the seed case) the lateral motion stays
at rest (with f_ke = f_se = 0 it is decoupled; the run with them on is among those measured);
the largest lateral displacement and contact force over every realisation of every run are
recorded below, and the contact law is exactly zero for r <= c - d (c = 35 mm of clearance at
the pipe)."""


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def table(summary: dict[str, Any]) -> str:
    """The attribution table: each figure with its ratio to the seed's."""
    head = "| variant | factor | " + " | ".join(HEADERS[k] for k in SEED_5KN) + " | wall (s) |"
    lines = [head, "|---|---|" + "---|" * len(SEED_5KN) + "---|"]
    seed = summary["seed_values"]
    lines.append(
        "| **the seed (paper)** | | " + " | ".join(_pct(seed[k]) for k in SEED_5KN) + " | |"
    )
    for r in summary["variants"]:
        run = summary["runs"][r["run"]]
        if run["completed"] < 2:
            cells = ["n/a"] * len(SEED_5KN)
        else:
            cells = [f"{_pct(r['figures'][k])} ({r['ratio_to_seed'][k]:.2f}x)" for k in SEED_5KN]
        wall = f"{r['wall_time_s']:.1f}"
        if r["reuses_run_of"]:
            wall += " (stats)"
        name = r["name"]
        if run["completed"] < summary["samples"]:
            name += f" ({run['completed']}/{summary['samples']} completed)"
        lines.append(f"| {name} | {r['factor']} | " + " | ".join(cells) + f" | {wall} |")
    return "\n".join(lines)


def noise_table(summary: dict[str, Any]) -> str:
    if not summary["replicates"]:
        return ""
    lines = [
        "| variant | seeds | " + " | ".join(HEADERS[k] for k in SEED_5KN) + " |",
        "|---|---|" + "---|" * len(SEED_5KN),
    ]
    for name, n in summary["replicates"].items():
        cells = [
            f"{_pct(n['mean'][k])} +- {_pct(n['std'][k])} "
            f"[{_pct(n['min'][k])}, {_pct(n['max'][k])}]"
            for k in SEED_5KN
        ]
        lines.append(f"| {name} | {', '.join(map(str, n['seeds']))} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def where_table(summary: dict[str, Any]) -> str:
    """The time of each per-instant maximum (s)."""
    lines = [
        "| variant | " + " | ".join(f"t of {q} max" for q in QUANTITIES) + " |",
        "|---|" + "---|" * len(QUANTITIES),
    ]
    for r in summary["variants"]:
        if r["definition"] == "realisation-mean" or r["definition"] == "realisation-max":
            continue
        cells = [f"{r['dispersions'][q]['t_max']:.2f}" for q in QUANTITIES]
        lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stopped(run: dict[str, Any]) -> str:
    parts = [f"{n} {k}" for k, n in run["status_counts"].items() if k != "ok" and n]
    return ", ".join(parts) or "0"


def report(summary: dict[str, Any], command: str) -> str:
    s = summary
    runs = s["runs"]
    text = [
        f"# The seed's dispersions, attributed: {s['samples']} realisations of {s['t_end_s']:g} s, "
        f"sigma = {s['sigma_n'] / 1e3:g} kN, seed {s['seed']}" + (" (quick)" if s["quick"] else ""),
        "",
        f"Command: `{command}`",
        "",
        f"drillopt at commit {s['drillopt_version']['commit'][:12] or '?'}"
        + (
            f", with uncommitted changes in {len(s['drillopt_version']['drillopt_changed'])} "
            "files of drillopt/"
            if s["drillopt_version"]["drillopt_changed"]
            else ""
        )
        + ".",
        "",
        f"{len(runs)} Monte Carlo runs, serial executor, {s['total_wall_time_s']:.0f} s in all. "
        "Each figure with its ratio to the seed's; a wall time marked (stats) is that of the "
        "statistics alone, on the runs of the variant named in summary.json (`reuses_run_of`). "
        "The one-number definitions (the realisations' time means or maxima) give the same "
        "number as mean and max.",
        "",
        table(s),
        "",
        "Without dynamics, a string drilling steadily at the setpoint with the hook-load "
        "deviation all on the bit would have the dispersions "
        f"{_pct(s['case']['steady_sensitivity']['rop'])} (ROP: a2 Z^2 sigma / ROP, the law's "
        f"slope) and {_pct(s['case']['steady_sensitivity']['force_on_bit'])} (force-on-bit: "
        "sigma / f_c) at every instant (computed from the case, not a run).",
        "",
        CONCLUSION
        if (s["seed"], s["samples"]) == CONCLUDED and not s["quick"] and s["t_end_s"] == 20.0
        else "(docs/dispersions.md states the conclusion of the default run: seed "
        f"{CONCLUDED[0]}, {CONCLUDED[1]} draws of 20 s.)",
        "",
        "## The Monte Carlo noise of the figures (the same settings, other seeds)",
        "",
        "mean +- standard deviation [min, max] over the seeds.",
        "",
        noise_table(s),
        "",
        "## When the per-instant maxima happen (s)",
        "",
        where_table(s),
        "",
        "## The runs",
        "",
        "| run | settings | seed | completed | stopped (status) | wall (s) | twist (rad) "
        "| c_1 (N s/m) | c_2 (N m s/rad) | e (rad/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, r in runs.items():
        text.append(
            f"| {k} | {r['label']} | {r['seed']} | {r['completed']} | {stopped(r)} | "
            f"{r['wall_time_s']:.1f} | {r['initial_twist_rad']:.4g} | "
            f"{r['rigid_axial_n_s_per_m']:.4g} | {r['rigid_torsional_n_m_s_per_rad']:.4g} | "
            f"{r['regularisation_rad_per_s']:.4g} |"
        )
    c = s["contact"]
    text += [
        "",
        "## The contact smoothing",
        "",
        CONTACT_NOTE,
        "",
        "Measured over every run: largest lateral displacement "
        f"{c['max_lateral_displacement_m']:.3g} m, largest contact force "
        f"{c['max_contact_force_n']:.3g} N.",
        "",
    ]
    return "\n".join(text)
