"""Which matrix parameters stay on the fixed basis (issue 14 item 1): the Rayleigh coefficients
and the stabilizers' stiffness factor, measured against rebuilt models.

Run: ``.venv/bin/python studies/fixed_basis_inputs.py [--out-dir out/fixed_basis_inputs]
[--factors 0.25 0.5 0.8 1.25 2 4] [--t-end 20] [--delta 1e-3] [--ensemble 9] [--no-dynamics]``
(about 80 s on one core; ``--no-dynamics``: 3 s)

Three parameters of p enter the reduced matrices (:data:`drillopt.dynamics.system.
MATRIX_PARAMETERS`, ``drillopt.dynamics.newmark``): the Rayleigh coefficients alpha_R, beta_R
(C_r = alpha_R M_r + beta_R K_r + ...) and a factor s on the stabilizers' stiffness,
K_r(s) = K_r + (s - 1) phi^T K_stab phi on the basis phi computed at the case's k_stab.

1. Rayleigh coefficients. C_r = alpha M_r + beta K_r is exact on any basis (the basis does not
   depend on the damping: the eigenproblem has no C). Checked by comparing the matrix C of the
   dynamics' setup Function (``build_functions``) of the seed case ``ritto2009`` with changed
   alpha, beta in p against that of a model rebuilt from a case with those [damping] values.
2. Stabilizer stiffness, lateral natural frequencies at rest (the case's bit force and flow):
   the generalised eigenproblem of the lateral block of (K_r(s), M_r) on the fixed basis of
   ``ritto2009``, against the model rebuilt from the case with every stabilizer at s k_stab
   (``build_model``) and against the full FE model's modes at s k_stab (its ModeSet: the dense
   lateral blocks, every mode; the same ranks as the basis selects). The lateral modes come in
   degenerate v / w pairs: the tables give one row per pair. A supplementary table repeats the
   comparison with the lateral modes selected among the collars' (``lateral_selection =
   "collars"``).
3. Stabilizer stiffness, dynamics: 20 s runs of ``ritto2009_unbalanced`` (5 mm collar
   eccentricity) at the case's setpoint, on the case's Simulator with s in p, against a
   Simulator rebuilt (and compiled) from the case at s k_stab with factor 1 in p: mean ROP,
   stick-slip severity, max lateral displacement, max contact force (over the whole run), and
   two smoother ones (the largest node RMS lateral displacement, the mean total contact force).
   The collars impact the wall, and the maxima of an impacting run move by tens of per cent for
   a change of k_stab by 0.1 %: so each point is also run as an ensemble, factors s (1 + d) on
   the fixed basis and (1 + d) on the rebuilt one, d evenly in [-delta, delta] (default 1e-3,
   9 runs), and the difference of the ensemble means is given in standard errors (z).

Outputs in ``--out-dir``: report.md (the tables), summary.json (plain data, wall times).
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
import scipy.linalg as sla

from drillopt.api.cases import load_case
from drillopt.dynamics.newmark import build_functions
from drillopt.dynamics.system import P_INDEX, DynamicsOptions, reduced_system
from drillopt.io.case import Case
from drillopt.reduced.model import Model, build_model
from drillopt.reduced.modes import select_modes

FACTORS = (0.25, 0.5, 0.8, 1.25, 2.0, 4.0)
FREQUENCY_CASE = "ritto2009"
DYNAMICS_CASE = "ritto2009_unbalanced"
#: changed Rayleigh coefficients of the exactness check (the seed's: 0.01 1/s, 3e-4 s)
RAYLEIGH_CHANGED = (0.05, 2e-3)
METRICS = {
    "mean_rop_m_per_h": ("mean ROP", "m/h", 1.0),
    "stick_slip_severity": ("stick-slip severity", "-", 1.0),
    "max_lateral_displacement_m": ("max lateral displacement", "mm", 1e3),
    "max_contact_force_n": ("max contact force", "kN", 1e-3),
}
#: smoother metrics of the same runs (supplementary)
EXTRA_METRICS = {
    "rms_lateral_displacement_m": ("max node RMS lateral displacement", "mm", 1e3),
    "mean_contact_force_n": ("mean total contact force", "kN", 1e-3),
}
ALL_METRICS = {**METRICS, **EXTRA_METRICS}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# -- cases and matrices ---------------------------------------------------------------------------


def with_stabilizer_factor(case: Case, s: float) -> Case:
    """The case with every stabilizer's stiffness multiplied by s."""
    stabs = tuple(dataclasses.replace(st, stiffness=s * st.stiffness) for st in case.stabilizers)
    return dataclasses.replace(case, stabilizers=stabs)


def with_selection(case: Case, selection: str) -> Case:
    return dataclasses.replace(
        case, basis=dataclasses.replace(case.basis, lateral_selection=selection)
    )


def setup_function(model: Model):
    """The dynamics' setup Function of a model (``build_functions``: it returns the matrices C
    and K the Newmark step uses) and p at the case's setpoint."""
    rs = reduced_system(model.case, model.reduced, DynamicsOptions())
    return build_functions(rs).setup, rs.default_parameters(model.case)


def setup_matrices(model: Model, changes: list[dict[str, float]] | None = None):
    """C and K of the setup Function at the case's setpoint, for each dict of entries of p
    changed by name (default: p as it is); a list of (C, K)."""
    setup, p0 = setup_function(model)
    out = []
    for change in changes or [{}]:
        p = p0.copy()
        for name, val in change.items():
            p[P_INDEX[name]] = val
        res = setup.call({"p": p})
        out.append((np.array(res["C"]), np.array(res["K"])))
    return out


def rel_matrix_error(A: np.ndarray, B: np.ndarray) -> float:
    """max |A - B| / max |B|."""
    return float(np.abs(A - B).max() / np.abs(B).max())


# -- 1. the Rayleigh coefficients ------------------------------------------------------------


def rayleigh_check(case: Case, alpha: float, beta: float) -> dict:
    """C of the setup Function on the fixed basis with (alpha, beta) in p against C of the model
    rebuilt from the case with those [damping] values (factor 1 of its own p)."""
    t0 = time.perf_counter()
    fixed = build_model(case)
    damped = dataclasses.replace(
        case,
        damping=dataclasses.replace(case.damping, rayleigh_mass=alpha, rayleigh_stiffness=beta),
    )
    rebuilt = build_model(damped)
    (C_fix, K_fix), (C_case, _) = setup_matrices(
        fixed, [{"rayleigh_mass": alpha, "rayleigh_stiffness": beta}, {}]
    )
    ((C_reb, K_reb),) = setup_matrices(rebuilt)
    red = rebuilt.reduced
    fc, u = case.operating_point.bit_force, case.fluid.inlet_velocity
    return {
        "alpha_case_per_s": case.damping.rayleigh_mass,
        "beta_case_s": case.damping.rayleigh_stiffness,
        "alpha_per_s": alpha,
        "beta_s": beta,
        "C_rel_error": rel_matrix_error(C_fix, C_reb),
        "K_rel_error": rel_matrix_error(K_fix, K_reb),
        "phi_max_abs_difference": float(np.abs(fixed.reduced.phi - red.phi).max()),
        # the rebuilt ReducedModel's own C_r (its alpha, beta) against the setup's
        "C_reduced_model_rel_error": rel_matrix_error(C_fix, red.damping(fc, u)),
        # how much C moved with the coefficients (the check is not vacuous)
        "C_change_rel": rel_matrix_error(C_case, C_reb),
        "wall_time_s": time.perf_counter() - t0,
    }


# -- 2. lateral frequencies ------------------------------------------------------------------


def lateral_indices(model: Model) -> list[int]:
    return [i for i, t in enumerate(model.reduced.types) if t == "lateral"]


def signed_hz(lam: np.ndarray) -> np.ndarray:
    return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * math.pi)


def reduced_lateral_frequencies(model: Model, s: float = 1.0) -> np.ndarray:
    """Lateral frequencies (Hz, sorted) of the reduced model at the case's bit force and flow,
    with the stabilizers' factor s on its fixed basis: K_r + (s - 1) phi^T K_stab phi."""
    red, case = model.reduced, model.case
    K = red.stiffness(case.operating_point.bit_force, case.fluid.inlet_velocity)
    if red.stiffness_stab is not None:
        K = K + (s - 1.0) * red.stiffness_stab
    ix = np.ix_(lateral_indices(model), lateral_indices(model))
    return np.sort(signed_hz(sla.eigh(K[ix], red.mass[ix], eigvals_only=True)))


def full_lateral_frequencies(model: Model) -> np.ndarray:
    """The full FE model's lateral frequencies (Hz, sorted) at the ranks the basis selects
    (its ModeSet at the case's bit force and flow: every mode of the dense lateral blocks)."""
    modes = model.modes
    sel = [i for i in select_modes(modes, model.case.basis) if modes.types[i] == "lateral"]
    return np.sort(modes.frequencies_hz[sel])


def stabilizer_share(model: Model) -> np.ndarray:
    """The stabilizers' share of each lateral mode's strain energy at the case's setpoint,
    psi^T K_stab,r psi / psi^T K_r psi for the reduced lateral modes psi (sorted by frequency):
    the first-order (Hellmann-Feynman) slope d ln(omega^2) / d s at s = 1."""
    red, case = model.reduced, model.case
    lat = lateral_indices(model)
    ix = np.ix_(lat, lat)
    K = red.stiffness(case.operating_point.bit_force, case.fluid.inlet_velocity)[ix]
    lam, psi = sla.eigh(K, red.mass[ix])
    stab = np.einsum("ij,ik,kj->j", psi, red.stiffness_stab[ix], psi)
    return stab[np.argsort(lam)] / np.sort(lam)


def frequency_rows(case: Case, factors=FACTORS) -> dict:
    """Per factor s and lateral pair: the fixed basis' frequency, the rebuilt model's and the
    full FE model's at s k_stab, their relative errors and the shifts from s = 1."""
    t0 = time.perf_counter()
    base = build_model(case)
    f_1 = reduced_lateral_frequencies(base)
    rows, per_factor = [], []
    for s in factors:
        reb = build_model(with_stabilizer_factor(case, s))
        f_fix = reduced_lateral_frequencies(base, s)
        f_reb = reduced_lateral_frequencies(reb)
        f_full = full_lateral_frequencies(reb)
        e_reb = (f_fix - f_reb) / f_reb
        e_full = (f_fix - f_full) / f_full
        e_rf = (f_reb - f_full) / f_full
        for j in range(0, f_fix.size, 2):  # degenerate v / w pairs
            pair = slice(j, j + 2)
            rows.append(
                {
                    "factor": s,
                    "pair": j // 2 + 1,
                    "f_full_hz": float(f_full[j]),
                    "f_rebuilt_hz": float(f_reb[j]),
                    "f_fixed_hz": float(f_fix[j]),
                    "err_fixed_vs_rebuilt": float(np.abs(e_reb[pair]).max()),
                    "err_fixed_vs_full": float(np.abs(e_full[pair]).max()),
                    "err_rebuilt_vs_full": float(np.abs(e_rf[pair]).max()),
                    "shift_true": float(f_full[j] / f_1[j] - 1.0),
                    "shift_fixed": float(f_fix[j] / f_1[j] - 1.0),
                    "pair_split": float(abs(f_fix[j + 1] - f_fix[j]) / f_fix[j]),
                }
            )
        per_factor.append(
            {
                "factor": s,
                "stiffness_n_per_m": s * case.stabilizers[0].stiffness,
                "max_err_fixed_vs_rebuilt": float(np.abs(e_reb).max()),
                "max_err_fixed_vs_full": float(np.abs(e_full).max()),
                "max_err_rebuilt_vs_full": float(np.abs(e_rf).max()),
                # Rayleigh-Ritz: the fixed basis' frequencies are upper bounds of the full ones
                "min_fixed_minus_full_rel": float(e_full.min()),
            }
        )
    return {
        "case": case.name,
        "lateral_selection": case.basis.lateral_selection,
        "stiffness_case_n_per_m": case.stabilizers[0].stiffness,
        "frequencies_case_hz": f_1[::2].tolist(),
        "stabilizer_energy_share": stabilizer_share(base)[::2].tolist(),
        "rows": rows,
        "per_factor": per_factor,
        "wall_time_s": time.perf_counter() - t0,
    }


def setup_stiffness_check(case: Case, factors=FACTORS) -> dict[str, float]:
    """K of the dynamics' setup Function with factor s in p against K_r + (s - 1) K_stab,r
    (the matrix of the frequency part is the dynamics' one): max |dK| / max |K| per s."""
    model = build_model(case)
    red = model.reduced
    K_0 = red.stiffness(case.operating_point.bit_force, case.fluid.inlet_velocity)
    mats = setup_matrices(model, [{"stabilizer_stiffness_factor": s} for s in factors])
    return {
        f"{s:g}": rel_matrix_error(K, K_0 + (s - 1.0) * red.stiffness_stab)
        for s, (_, K) in zip(factors, mats, strict=True)
    }


# -- 3. dynamics -----------------------------------------------------------------------------


def metrics_of(result) -> dict[str, float]:
    """The four metrics of the brief (``Result.metrics``) and two smoother ones from the
    dataset: the largest time-RMS lateral displacement of a node and the time mean of the
    total contact force."""
    m = result.metrics()
    out = {k: float(m[k]) for k in METRICS}
    ds = result.dataset
    disp = np.asarray(ds["lateral_displacement"].values)
    out["rms_lateral_displacement_m"] = float(np.sqrt(np.mean(disp**2, axis=0)).max())
    out["mean_contact_force_n"] = float(np.asarray(ds["contact_force"].values).sum(1).mean())
    return out


def ensemble(run, factor: float, deltas: np.ndarray) -> dict[str, dict]:
    """The metrics of runs at factor (1 + delta) for each delta: per metric the values, their
    mean and standard deviation."""
    values = [run(factor * (1.0 + d)) for d in deltas]
    out = {}
    for k in values[0]:
        v = np.array([x[k] for x in values])
        out[k] = {"values": v.tolist(), "mean": float(v.mean()), "std": float(v.std(ddof=1))}
    return out


def dynamics_rows(
    case: Case, factors=FACTORS, t_end: float = 20.0, delta: float = 1e-3, n_ensemble: int = 9
) -> dict:
    """Runs on the case's fixed basis with s in p against runs of Simulators rebuilt (and
    compiled) at s k_stab with factor 1, and ensembles of each: factors s (1 + d) on the fixed
    basis and (1 + d) on the rebuilt one, d in linspace(-delta, delta, n_ensemble) (a change of
    k_stab by 0.1 % is no physical difference; its basis error is second order in d, so both
    ensembles measure how finely the metric can be resolved at all)."""
    from drillopt.dynamics.simulation import simulator

    options = DynamicsOptions(t_end=t_end)
    deltas = np.linspace(-delta, delta, n_ensemble) if n_ensemble > 1 else np.zeros(1)
    idx = P_INDEX["stabilizer_stiffness_factor"]
    t0 = time.perf_counter()
    sim = simulator(case, options)
    build_fixed = time.perf_counter() - t0

    def runner(simulator_):
        p0 = simulator_.parameters()
        assert p0[idx] == 1.0

        def run(s: float) -> dict[str, float]:
            p = p0.copy()
            p[idx] = s
            return metrics_of(simulator_.run(p))

        return run

    fixed_run = runner(sim)
    t1 = time.perf_counter()
    ref = fixed_run(1.0)
    one_run = time.perf_counter() - t1
    ref_ens = ensemble(fixed_run, 1.0, deltas)
    out = []
    for s in factors:
        t1 = time.perf_counter()
        fixed = fixed_run(s)
        fixed_ens = ensemble(fixed_run, s, deltas)
        t_fixed = time.perf_counter() - t1
        t2 = time.perf_counter()
        sim_s = simulator(with_stabilizer_factor(case, s), options)
        t_build = time.perf_counter() - t2
        rebuilt_run = runner(sim_s)
        rebuilt = rebuilt_run(1.0)
        rebuilt_ens = ensemble(rebuilt_run, 1.0, deltas)
        t_reb = time.perf_counter() - t2
        row = {
            "factor": s,
            "wall_fixed_s": t_fixed,
            "wall_rebuilt_build_s": t_build,
            "wall_rebuilt_s": t_reb,
            "metrics": {},
        }
        for k in fixed:
            r, fe, re = rebuilt[k], fixed_ens[k], rebuilt_ens[k]
            se = math.sqrt((fe["std"] ** 2 + re["std"] ** 2) / len(deltas))
            diff = fe["mean"] - re["mean"]
            row["metrics"][k] = {
                "case_value": ref[k],
                "fixed": fixed[k],
                "rebuilt": r,
                "rel_error": (fixed[k] - r) / abs(r),
                "effect_true": r / ref[k] - 1.0,
                "effect_fixed": fixed[k] / ref[k] - 1.0,
                "ensemble_fixed": fe,
                "ensemble_rebuilt": re,
                "ensemble_rel_error": diff / abs(re["mean"]),
                "ensemble_effect_true": re["mean"] / ref_ens[k]["mean"] - 1.0,
                "ensemble_effect_fixed": fe["mean"] / ref_ens[k]["mean"] - 1.0,
                # the difference of the means in standard errors (inf: both exact)
                "z": abs(diff) / se if se > 0 else (0.0 if diff == 0 else math.inf),
            }
        out.append(row)
        log(
            f"  dynamics s = {s:g}: fixed {t_fixed:.1f} s ({1 + len(deltas)} runs), rebuilt "
            f"build + compile {t_build:.1f} s, runs {t_reb - t_build:.1f} s"
        )
    return {
        "case": case.name,
        "t_end_s": t_end,
        "dt_s": options.dt,
        "delta": delta,
        "deltas": deltas.tolist(),
        "case_metrics": ref,
        "case_ensemble": ref_ens,
        "rows": out,
        "build_fixed_s": build_fixed,
        "one_run_s": one_run,
        "wall_time_s": time.perf_counter() - t0,
    }


# -- report ----------------------------------------------------------------------------------


def _e(x: float) -> str:
    return f"{x:.2e}"


def frequency_table(freq: dict) -> list[str]:
    lines = [
        "| s | k_stab (MN/m) | pair | f full FE (Hz) | f rebuilt (Hz) | f fixed (Hz) "
        "| err fixed/rebuilt | err fixed/full | err rebuilt/full | shift true | shift fixed |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    k = freq["stiffness_case_n_per_m"]
    for r in freq["rows"]:
        lines.append(
            f"| {r['factor']:g} | {r['factor'] * k / 1e6:.4g} | {r['pair']} "
            f"| {r['f_full_hz']:.6f} | {r['f_rebuilt_hz']:.6f} | {r['f_fixed_hz']:.6f} "
            f"| {_e(r['err_fixed_vs_rebuilt'])} | {_e(r['err_fixed_vs_full'])} "
            f"| {_e(r['err_rebuilt_vs_full'])} | {r['shift_true']:+.2e} "
            f"| {r['shift_fixed']:+.2e} |"
        )
    return lines


def frequency_summary_table(freq: dict) -> list[str]:
    lines = [
        "| s | max err fixed/rebuilt | max err fixed/full | max err rebuilt/full "
        "| min (f_fixed - f_full)/f_full |",
        "|---:|---:|---:|---:|---:|",
    ]
    for r in freq["per_factor"]:
        lines.append(
            f"| {r['factor']:g} | {_e(r['max_err_fixed_vs_rebuilt'])} "
            f"| {_e(r['max_err_fixed_vs_full'])} | {_e(r['max_err_rebuilt_vs_full'])} "
            f"| {r['min_fixed_minus_full_rel']:+.2e} |"
        )
    return lines


def dynamics_table(dyn: dict) -> list[str]:
    lines = [
        "| s | metric | case (s=1) | fixed basis | rebuilt | rel. error | effect true "
        "| effect fixed |",
        "|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in dyn["rows"]:
        for k, m in row["metrics"].items():
            label, unit, scale = ALL_METRICS[k]
            lines.append(
                f"| {row['factor']:g} | {label} ({unit}) | {m['case_value'] * scale:.5g} "
                f"| {m['fixed'] * scale:.5g} | {m['rebuilt'] * scale:.5g} "
                f"| {m['rel_error']:+.2e} | {m['effect_true']:+.2e} | {m['effect_fixed']:+.2e} |"
            )
    return lines


def ensemble_table(dyn: dict) -> list[str]:
    lines = [
        "| s | metric | fixed: mean (cv) | rebuilt: mean (cv) | rel. diff of means | z "
        "| effect true | effect fixed |",
        "|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in dyn["rows"]:
        for k, m in row["metrics"].items():
            label, unit, scale = ALL_METRICS[k]
            fe, re = m["ensemble_fixed"], m["ensemble_rebuilt"]
            lines.append(
                f"| {row['factor']:g} | {label} ({unit}) "
                f"| {fe['mean'] * scale:.5g} ({fe['std'] / abs(fe['mean']):.1e}) "
                f"| {re['mean'] * scale:.5g} ({re['std'] / abs(re['mean']):.1e}) "
                f"| {m['ensemble_rel_error']:+.2e} | {m['z']:.1f} "
                f"| {m['ensemble_effect_true']:+.2e} | {m['ensemble_effect_fixed']:+.2e} |"
            )
    return lines


def report(summary: dict) -> str:
    ray = summary["rayleigh"]
    freq = summary["frequencies"]
    lines = [
        "# Matrix parameters on the fixed basis (issue 14 item 1)",
        "",
        "## Rayleigh coefficients: exact on the fixed basis",
        "",
        f"C of the setup Function of `{freq['case']}` with alpha = {ray['alpha_per_s']:g} 1/s, "
        f"beta = {ray['beta_s']:g} s in p (case: {ray['alpha_case_per_s']:g}, "
        f"{ray['beta_case_s']:g}) against the model rebuilt with those [damping] values: "
        f"max |dC| / max |C| = {_e(ray['C_rel_error'])} (K: {_e(ray['K_rel_error'])}, "
        f"phi: max |dphi| = {_e(ray['phi_max_abs_difference'])}; C moved by "
        f"{_e(ray['C_change_rel'])} with the coefficients).",
        "",
        f"## Stabilizer stiffness: lateral frequencies of `{freq['case']}` at rest",
        "",
        f"Case k_stab = {freq['stiffness_case_n_per_m'] / 1e6:g} MN/m; lateral selection "
        f"`{freq['lateral_selection']}`; one row per degenerate v/w pair (the error is the larger "
        "of the two); shift = f(s)/f(s=1) - 1 (true: full FE at s k_stab; fixed: the fixed basis). "
        "The stabilizer's share of the strain energy of the pairs at s = 1: "
        f"{', '.join(f'{x:.1e}' for x in freq['stabilizer_energy_share'])}.",
        "The fixed basis' K is the dynamics' one: K of the setup Function with s in p against "
        "K_r + (s - 1) phi^T K_stab phi, max |dK| / max |K| = "
        f"{_e(max(summary['setup_stiffness_rel_error'].values()))} over the factors.",
        "",
        *frequency_summary_table(freq),
        "",
        *frequency_table(freq),
        "",
    ]
    if "frequencies_collars" in summary:
        fc = summary["frequencies_collars"]
        lines += [
            f"Supplementary: lateral selection `{fc['lateral_selection']}` (collar pairs at "
            f"{', '.join(f'{f:.4f}' for f in fc['frequencies_case_hz'])} Hz):",
            "",
            *frequency_summary_table(fc),
            "",
        ]
    if "dynamics" in summary:
        dyn = summary["dynamics"]
        lines += [
            f"## Stabilizer stiffness: dynamics of `{dyn['case']}`",
            "",
            f"{dyn['t_end_s']:g} s runs (dt = {dyn['dt_s']:g} s) at the case's setpoint; metrics "
            "over the whole run (the last two rows of each s: smoother metrics from the "
            "dataset). rel. error = (fixed - rebuilt) / |rebuilt|; effect = metric(s) / "
            "metric(s=1) - 1 (true: rebuilt; fixed: fixed basis).",
            "",
            *dynamics_table(dyn),
            "",
            f"Ensembles: {len(dyn['deltas'])} runs each, factor s (1 + d) on the fixed basis "
            f"and (1 + d) on the rebuilt one, d evenly in [-{dyn['delta']:g}, {dyn['delta']:g}] "
            "(no physical difference: how finely a metric is resolved at all). cv = std / mean; "
            "z = |difference of the means| / its standard error; effects against the case's "
            "ensemble at s = 1.",
            "",
            *ensemble_table(dyn),
            "",
        ]
    lines += [
        "## Wall times",
        "",
        *(f"- {k}: {v:.1f} s" for k, v in summary["wall_times_s"].items()),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out-dir", default="out/fixed_basis_inputs", type=Path)
    ap.add_argument("--factors", type=float, nargs="+", default=list(FACTORS))
    ap.add_argument("--t-end", type=float, default=20.0, help="run length (s)")
    ap.add_argument(
        "--delta", type=float, default=1e-3, help="half-width of the ensembles' factors"
    )
    ap.add_argument("--ensemble", type=int, default=9, help="runs per ensemble")
    ap.add_argument("--no-dynamics", action="store_true", help="skip the runs")
    args = ap.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    walls = {}
    case = load_case(FREQUENCY_CASE)
    summary: dict = {"factors": list(args.factors)}
    summary["rayleigh"] = rayleigh_check(case, *RAYLEIGH_CHANGED)
    walls["rayleigh check"] = summary["rayleigh"]["wall_time_s"]
    summary["setup_stiffness_rel_error"] = setup_stiffness_check(case, args.factors)
    summary["frequencies"] = frequency_rows(case, args.factors)
    walls["frequencies (lowest)"] = summary["frequencies"]["wall_time_s"]
    summary["frequencies_collars"] = frequency_rows(with_selection(case, "collars"), args.factors)
    walls["frequencies (collars)"] = summary["frequencies_collars"]["wall_time_s"]
    if not args.no_dynamics:
        log(f"dynamics: {DYNAMICS_CASE}, {args.t_end:g} s runs")
        summary["dynamics"] = dynamics_rows(
            load_case(DYNAMICS_CASE), args.factors, args.t_end, args.delta, args.ensemble
        )
        walls["dynamics (all)"] = summary["dynamics"]["wall_time_s"]
        walls["dynamics: fixed Simulator build + compile"] = summary["dynamics"]["build_fixed_s"]
    walls["total"] = time.perf_counter() - t0
    summary["wall_times_s"] = walls
    text = report(summary)
    print(text)
    (args.out_dir / "report.md").write_text(text + "\n")
    (args.out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    log(f"wrote {args.out_dir / 'report.md'} and summary.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
