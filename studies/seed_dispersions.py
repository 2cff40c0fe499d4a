"""The seed's dispersions, attributed: how each choice the seed leaves open moves its figures.

Run: ``python studies/seed_dispersions.py [--config studies/seed_dispersions.toml]
[--samples 200] [--seed 2009] [--out-dir DIR] [--quick]``

At sigma = 5 kN drillopt's dispersions of the seed case are several times the seed's (Ritto,
Soize & Sampaio 2009; docs/model.md section 9). This study measures, one factor at a time from
drillopt's baseline (the seed case, "seed" start, 20 s, dt = 2 ms, 200 realisations, the
dispersion std / |mean| per instant over the whole run), how the seed's five figures move: the
mean and maximum dispersion of the ROP and the maximum dispersion of the bit speed, the
torque-on-bit and the force-on-bit. The factors are those the seed leaves open: the initial state
(start, initial twist), the reading of c_1 and c_2 (the damping of the rigid-body modes), the
regularisation e of the bit-rock law, the time step, the window of the statistics and the
definition of the dispersion; then the combinations the single factors suggest. Nothing is tuned:
every value is in ``studies/seed_dispersions.toml`` (its header says what each key means).

Variants with the same run settings share one Monte Carlo run (a window or a definition changes
only the statistics). The Monte Carlo noise of the figures is measured by running some variants
again with other seeds (``replicate_seeds``). Every run is a Monte Carlo study of drillopt.uq
(:class:`~drillopt.uq.MonteCarloStudy`, :func:`~drillopt.uq.run_montecarlo`) on the serial
executor: one core, in this process.

The contact smoothing (``drillopt.dynamics.forces.CONTACT_SMOOTHING``) is not varied: the
study records the largest lateral displacement and contact force of every run instead (the
seed case's lateral motion stays at rest, so the contact law is never reached); see
``CONTACT_NOTE``.

Writes ``DIR/report.md`` (the table, printed too) and ``DIR/summary.json`` (every variant's
figures, the ratios to the seed's, wall times, the seed's values). ``--quick``: the ``[quick]``
settings of the config (a few realisations of a short run, the windows scaled to it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DEFAULT_CONFIG = Path(__file__).with_suffix(".toml")
#: the windows of the config are given in s of a run of this length (scaled for other t_end)
REFERENCE_T_END = 20.0

# the report (what the seed reports, the conclusion, the tables), beside this script
sys.path.insert(0, str(Path(__file__).resolve().parent))
from seed_dispersions_report import (  # noqa: E402
    QUANTITIES,
    SEED_5KN,
    report,
)

#: the five figures: (key, quantity, statistic)
FIGURES = (
    ("rop_mean", "rop", "mean"),
    ("rop_max", "rop", "max"),
    ("bit_speed_max", "bit_speed", "max"),
    ("torque_on_bit_max", "torque_on_bit", "max"),
    ("force_on_bit_max", "force_on_bit", "max"),
)
DEFINITIONS = ("instant", "instant-over-time-mean", "realisation-mean", "realisation-max")
STARTS = ("seed", "steady")
RIGID_DAMPING = ("case", "zero", "modal")
VARIANT_KEYS = {
    "name",
    "factor",
    "start",
    "initial_twist",
    "rigid_damping",
    "regularisation_factor",
    "dt",
    "nonlinear",
    "window",
    "definition",
    "quick",
}

# --------------------------------------------------------------------------------------------
# The configuration
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSettings:
    """What a Monte Carlo run depends on, besides the samples, sigma, seed and t_end."""

    start: str = "seed"
    initial_twist: float | str = 0.0
    rigid_damping: str = "case"
    regularisation_factor: float = 1.0
    dt: float = 2e-3
    nonlinear: bool = False

    def __post_init__(self) -> None:
        if self.start not in STARTS:
            raise ValueError(f"start: got {self.start!r}, expected one of {STARTS}")
        if self.rigid_damping not in RIGID_DAMPING:
            raise ValueError(
                f"rigid_damping: got {self.rigid_damping!r}, expected one of {RIGID_DAMPING}"
            )
        if isinstance(self.initial_twist, str) and self.initial_twist != "static":
            raise ValueError(
                f"initial_twist: got {self.initial_twist!r}, expected an angle (rad) or 'static'"
            )
        if not (self.regularisation_factor > 0 and self.dt > 0):
            raise ValueError("regularisation_factor and dt: expected positive values")

    def label(self) -> str:
        """The settings that differ from the baseline's, as text ("baseline" if none)."""
        base = RunSettings()
        parts = [
            f"{f.name} = {getattr(self, f.name)!r}"
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != getattr(base, f.name)
        ]
        return ", ".join(parts) or "baseline"


@dataclass(frozen=True)
class Variant:
    """A row of the table: run settings, the window (s of a 20 s run) and the definition."""

    name: str
    factor: str
    run: RunSettings = RunSettings()
    window: tuple[float, float] | None = None
    definition: str = "instant"
    quick: bool = True

    def __post_init__(self) -> None:
        if self.definition not in DEFINITIONS:
            raise ValueError(
                f"{self.name}: definition: got {self.definition!r}, expected one of {DEFINITIONS}"
            )


def variant_from_dict(d: dict[str, Any]) -> Variant:
    unknown = set(d) - VARIANT_KEYS
    if unknown:
        raise ValueError(f"variant {d.get('name')!r}: unknown keys {sorted(unknown)}")
    run = RunSettings(**{f.name: d[f.name] for f in dataclasses.fields(RunSettings) if f.name in d})
    window = d.get("window")
    return Variant(
        name=d["name"],
        factor=d.get("factor", ""),
        run=run,
        window=None if window is None else (float(window[0]), float(window[1])),
        definition=d.get("definition", "instant"),
        quick=bool(d.get("quick", True)),
    )


def load_config(path: str | Path = DEFAULT_CONFIG, *, quick: bool = False) -> dict[str, Any]:
    """The study's settings: the TOML's top level, with its ``[quick]`` table over it when
    ``quick`` (and the variants marked ``quick = false`` left out)."""
    raw = tomllib.loads(Path(path).read_text())
    cfg = {k: v for k, v in raw.items() if k not in ("quick", "variants")}
    if quick:
        cfg.update(raw.get("quick", {}))
    cfg["quick"] = quick
    variants = [variant_from_dict(v) for v in raw["variants"]]
    if quick:
        variants = [v for v in variants if v.quick]
    names = [v.name for v in variants]
    if any("|" in n for n in names):
        raise ValueError("variants: a name may not hold '|' (it is a cell of a Markdown table)")
    if len(set(names)) != len(names) or not names or names[0] != "baseline":
        raise ValueError("variants: expected unique names, the first one 'baseline'")
    if (
        variants[0].run != RunSettings()
        or variants[0].window
        or variants[0].definition != "instant"
    ):
        raise ValueError("variants: the 'baseline' must change nothing")
    cfg["variants"] = variants
    cfg.setdefault("replicate_seeds", [])
    cfg.setdefault("replicate_variants", [])
    cfg["replicate_variants"] = [n for n in cfg["replicate_variants"] if n in names]
    cfg.setdefault("batch", 16)
    return cfg


# --------------------------------------------------------------------------------------------
# The model's side: case and options of a variant
# --------------------------------------------------------------------------------------------


def rigid_inertia(case) -> tuple[float, float]:
    """(M, J): the steel mass (kg) and polar inertia (kg m^2) of the string, the generalised
    mass of its axial and torsional rigid-body modes (M_f acts on the lateral DOFs only)."""
    m = sum(s.material.density * s.area * s.length for s in case.sections)
    j = sum(s.material.density * s.polar_inertia * s.length for s in case.sections)
    return float(m), float(j)


def static_twist(case, regularisation: float | None = None) -> float:
    """-t_bit / k_t (rad, negative: the bit lags the top): the bit torque of the steady ROP at
    the case's bit force and rotary speed over the torsional stiffness of the string with the
    top held, k_t = 1 / sum(L / (G I_p))."""
    br, op = case.bit_rock, case.operating_point
    e = br.regularisation if regularisation is None else regularisation
    w = op.rotary_speed
    z = w / math.sqrt(w * w + e * e)
    rop = z * z * (br.a2 * op.bit_force - br.a1) + z * br.a3 * w
    t_bit = -rop * br.a4 * w / (w * w + e * e) - br.a5 * z
    k_t = 1.0 / sum(s.length / (s.material.shear_modulus * s.polar_inertia) for s in case.sections)
    return t_bit / k_t


def steady_sensitivity(case, sigma: float) -> dict[str, float]:
    """The dispersions of a string drilling steadily at the setpoint (no dynamics): the
    hook-load deviation all on the bit, WOB = f_c - (W_0 - w_0), so the force-on-bit's is
    sigma / f_c and the ROP's, by the law's slope dROP / dWOB = a2 Z^2, a2 Z^2 sigma / ROP."""
    br, op = case.bit_rock, case.operating_point
    w, e = op.rotary_speed, br.regularisation
    z = w / math.sqrt(w * w + e * e)
    rop = z * z * (br.a2 * op.bit_force - br.a1) + z * br.a3 * w
    return {"rop": br.a2 * z * z * sigma / rop, "force_on_bit": sigma / op.bit_force}


def case_for(case, run: RunSettings):
    """The case with the run's reading of c_1, c_2 and its regularisation e."""
    d, br = case.damping, case.bit_rock
    if run.rigid_damping == "zero":
        d = dataclasses.replace(d, rigid_axial=0.0, rigid_torsional=0.0)
    elif run.rigid_damping == "modal":
        m, j = rigid_inertia(case)
        d = dataclasses.replace(
            d, rigid_axial=d.rigid_axial * m, rigid_torsional=d.rigid_torsional * j
        )
    if run.regularisation_factor != 1.0:
        br = dataclasses.replace(br, regularisation=br.regularisation * run.regularisation_factor)
    return case.replace(damping=d, bit_rock=br)


def options_for(case, run: RunSettings, t_end: float):
    from drillopt.dynamics.system import DynamicsOptions

    twist = run.initial_twist
    if twist == "static":
        twist = static_twist(case)  # of the variant's case (its e)
    return DynamicsOptions(
        dt=run.dt, t_end=t_end, start=run.start, initial_twist=float(twist), nonlinear=run.nonlinear
    )


def run_ensemble(
    case, run: RunSettings, *, samples: int, sigma: float, seed: int, t_end: float, batch: int = 16
):
    """One Monte Carlo run (serial executor, in memory); returns (result, wall time s)."""
    from drillopt.uq import MonteCarloStudy, run_montecarlo

    c = case_for(case, run)
    study = MonteCarloStudy(
        c, sigma=sigma, samples=samples, seed=seed, options=options_for(c, run, t_end), batch=batch
    )
    t0 = time.perf_counter()
    mc = run_montecarlo(study, None, executor="serial")
    return mc, time.perf_counter() - t0


# --------------------------------------------------------------------------------------------
# The statistics
# --------------------------------------------------------------------------------------------


def scaled_window(window, t_end: float) -> tuple[float, float] | None:
    if window is None:
        return None
    k = t_end / REFERENCE_T_END
    return (window[0] * k, min(window[1] * k, t_end))


def _trapezoid_mean(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.trapezoid(y, t, axis=-1) / (t[-1] - t[0])


def dispersions(mc, window, definition: str) -> dict[str, dict[str, float]]:
    """Per quantity: ``mean`` and ``max`` dispersion by ``definition`` over ``window`` (s; None:
    the whole run) and ``t_max`` the time of the maximum (nan for the one-number definitions,
    whose ``mean`` and ``max`` are the same number)."""
    out = {}
    for q in QUANTITIES:
        st = mc.statistics(q, window=window)
        t = st.time
        sel = (t >= st.window[0]) & (t <= st.window[1])
        tw = t[sel]
        if definition == "instant":
            d = st.dispersion[sel]
            mean, mx = st.mean_dispersion, st.max_dispersion
            t_max = float(tw[int(np.argmax(d))])
        elif definition == "instant-over-time-mean":
            scale = abs(float(_trapezoid_mean(st.mean[sel], tw)))
            d = st.std[sel] / scale
            mean, mx = float(_trapezoid_mean(d, tw)), float(np.max(d))
            t_max = float(tw[int(np.argmax(d))])
        else:
            y = np.asarray(mc.series(q)[:], dtype=float)[mc.ok][:, sel]
            if definition == "realisation-mean":
                v = _trapezoid_mean(y, tw)
            else:  # realisation-max
                v = np.max(np.abs(y), axis=1)
            mean = mx = float(np.std(v, ddof=1) / abs(np.mean(v)))
            t_max = math.nan
        out[q] = {"mean": float(mean), "max": float(mx), "t_max": t_max}
    return out


def figures_of(disp: dict[str, dict[str, float]]) -> dict[str, float]:
    return {key: disp[q][stat] for key, q, stat in FIGURES}


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------


def code_version() -> dict[str, Any]:
    """The git commit of the checkout and whether drillopt/ has uncommitted changes."""
    import subprocess

    root = Path(__file__).resolve().parents[1]

    def git(*a: str) -> str:
        try:
            return subprocess.run(
                ["git", *a], cwd=root, capture_output=True, text=True, timeout=10
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    return {
        "commit": git("rev-parse", "HEAD"),
        "drillopt_changed": git("status", "--porcelain", "--", "drillopt").splitlines(),
    }


def run_study(cfg: dict[str, Any], *, case=None, log=print) -> dict[str, Any]:
    """Every variant's figures (and the replicates'), one Monte Carlo run per distinct
    (run settings, seed), in the order the variants first need them."""
    import drillopt as do
    from drillopt.uq import STATUS

    case = do.load_case("ritto2009") if case is None else case
    samples, sigma, t_end = int(cfg["samples"]), float(cfg["sigma_n"]), float(cfg["t_end"])
    seed = int(cfg["seed"])
    variants: list[Variant] = cfg["variants"]
    by_name = {v.name: v for v in variants}
    # (variant, seed) tasks grouped by their run
    tasks: dict[tuple[RunSettings, int], list[Variant]] = {}
    for v in variants:
        tasks.setdefault((v.run, seed), []).append(v)
    for s in cfg["replicate_seeds"]:
        for name in cfg["replicate_variants"]:
            tasks.setdefault((by_name[name].run, int(s)), []).append(by_name[name])

    runs: dict[str, dict[str, Any]] = {}
    rows: dict[str, dict[str, Any]] = {}
    replicates: dict[str, dict[int, dict[str, float]]] = {n: {} for n in cfg["replicate_variants"]}
    contact = {"max_lateral_displacement_m": 0.0, "max_contact_force_n": 0.0}
    for i, ((run, s), vs) in enumerate(tasks.items()):
        key = f"run{i}"
        mc, wall = run_ensemble(
            case, run, samples=samples, sigma=sigma, seed=s, t_end=t_end, batch=cfg["batch"]
        )
        ok = mc.ok
        status = np.asarray(mc.status)
        # over every stored step of every realisation, those that stopped early too
        lat = float(np.nanmax(np.asarray(mc.series("max_lateral_displacement")[:]), initial=0.0))
        fc = float(np.nanmax(np.asarray(mc.series("max_contact_force")[:]), initial=0.0))
        contact["max_lateral_displacement_m"] = max(contact["max_lateral_displacement_m"], lat)
        contact["max_contact_force_n"] = max(contact["max_contact_force_n"], fc)
        c = case_for(case, run)
        opts = options_for(c, run, t_end)
        runs[key] = {
            "settings": dataclasses.asdict(run),
            "label": run.label(),
            "seed": s,
            "wall_time_s": wall,
            "completed": int(ok.sum()),
            "failed": int((mc.done & ~ok).sum()),
            "status_counts": {
                name: int((status == code).sum())
                for name, code in STATUS.items()
                if name != "not run"
            },
            "time_samples": int(mc.time.size),
            "initial_twist_rad": opts.initial_twist,
            "rigid_axial_n_s_per_m": c.damping.rigid_axial,
            "rigid_torsional_n_m_s_per_rad": c.damping.rigid_torsional,
            "regularisation_rad_per_s": c.bit_rock.regularisation,
            "max_lateral_displacement_m": lat,
            "max_contact_force_n": fc,
        }
        log(
            f"{key}: {run.label()}, seed {s}: {int(ok.sum())}/{samples} completed, {wall:.1f} s",
            file=sys.stderr,
        )
        for v in vs:
            t0 = time.perf_counter()
            if ok.sum() >= 2:
                disp = dispersions(mc, scaled_window(v.window, t_end), v.definition)
            else:  # no ensemble to take statistics of
                nan = {"mean": math.nan, "max": math.nan, "t_max": math.nan}
                disp = {q: dict(nan) for q in QUANTITIES}
            stat_wall = time.perf_counter() - t0
            figs = figures_of(disp)
            if s == seed:
                rows[v.name] = {
                    "name": v.name,
                    "factor": v.factor,
                    "run": key,
                    "run_label": run.label(),
                    "window_s": scaled_window(v.window, t_end) or (0.0, t_end),
                    "definition": v.definition,
                    "figures": figs,
                    "ratio_to_seed": {k: figs[k] / SEED_5KN[k] for k in SEED_5KN},
                    "dispersions": disp,
                    # the first variant of a run pays for it; the others only for their statistics
                    "run_wall_time_s": wall,
                    "statistics_wall_time_s": stat_wall,
                    "reuses_run_of": None,
                }
            if v.name in replicates:
                replicates[v.name][s] = figs
        del mc
    first_of_run: dict[str, str] = {}
    for v in variants:
        r = rows[v.name]
        if r["run"] in first_of_run:
            r["reuses_run_of"] = first_of_run[r["run"]]
            r["wall_time_s"] = r["statistics_wall_time_s"]
        else:
            first_of_run[r["run"]] = v.name
            r["wall_time_s"] = r["run_wall_time_s"] + r["statistics_wall_time_s"]
    noise = {}
    for name, per_seed in replicates.items():
        if not per_seed:
            continue
        vals = {k: np.array([f[k] for f in per_seed.values()]) for k in SEED_5KN}
        noise[name] = {
            "seeds": sorted(per_seed),
            "figures": {str(s): f for s, f in sorted(per_seed.items())},
            "mean": {k: float(a.mean()) for k, a in vals.items()},
            "std": {k: float(a.std(ddof=1)) if a.size > 1 else math.nan for k, a in vals.items()},
            "min": {k: float(a.min()) for k, a in vals.items()},
            "max": {k: float(a.max()) for k, a in vals.items()},
        }
    m, j = rigid_inertia(case)
    return {
        "drillopt_version": code_version(),
        "samples": samples,
        "sigma_n": sigma,
        "seed": seed,
        "t_end_s": t_end,
        "quick": bool(cfg.get("quick", False)),
        "executor": "serial (1 core)",
        "seed_values": dict(SEED_5KN),
        "case": {
            "name": case.name,
            "rigid_mass_kg": m,
            "rigid_polar_inertia_kg_m2": j,
            "static_twist_rad": static_twist(case),
            "steady_sensitivity": steady_sensitivity(case, sigma),
        },
        "variants": [rows[v.name] for v in variants],
        "runs": runs,
        "replicates": noise,
        "contact": contact,
        "total_wall_time_s": sum(r["wall_time_s"] for r in runs.values()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(DEFAULT_CONFIG))
    ap.add_argument("--samples", type=int, default=None, help="realisations per run")
    ap.add_argument("--seed", type=int, default=None, help="study seed (default: the config's)")
    ap.add_argument("--out-dir", default="seed_dispersions")
    ap.add_argument("--quick", action="store_true", help="the config's [quick] settings")
    args = ap.parse_args(argv)

    out = Path(args.out_dir)
    if out.exists() and not out.is_dir():
        ap.error(f"--out-dir: {out} is a file, expected a folder")
    cfg = load_config(args.config, quick=args.quick)
    if args.samples is not None:
        cfg["samples"] = args.samples
    if args.seed is not None:
        cfg["seed"] = args.seed
    print(
        f"seed {cfg['seed']}, {cfg['samples']} realisations of {cfg['t_end']:g} s, "
        f"sigma = {cfg['sigma_n'] / 1e3:g} kN, {len(cfg['variants'])} variants",
        file=sys.stderr,
    )
    summary = run_study(cfg)
    command = "python studies/seed_dispersions.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    text = report(summary, command.strip())
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
