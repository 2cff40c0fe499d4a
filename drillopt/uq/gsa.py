"""Global sensitivity studies: Sobol indices of the drilling outputs over the uncertain inputs.

A :class:`SensitivityStudy` (plain data, read from a TOML file by :func:`load_sensitivity_study`;
docs/uncertainty.md "Sensitivity study files") names a case, a setpoint, the run, the hook load's
standard deviation (the hook load is then an input with its Beta law, docs/model.md section 8)
and the other uncertain inputs (:mod:`drillopt.uq.inputs`). :func:`run_sensitivity` draws the
Saltelli design of their laws (:func:`drillopt.uq.sobol.sobol_design`), runs its N (D + 2)
realisations as a Monte Carlo study with explicit realisations (``MonteCarloStudy.design``: the
same executors, store, checkpoints and resume as ``drillopt montecarlo``) and estimates the
first-order and total indices of each output with their confidence intervals
(:func:`drillopt.uq.sobol.sobol_indices`).

The outputs (:data:`OUTPUTS`) are per-realisation metrics over the study's window: the mean ROP,
the stick-slip severity, the indicator of severe stick-slip (severity > 0.5: its indices are those
of P(severity > 0.5)), the largest weight-on-bit over the critical bit force f_c,cr, the largest
top-drive torque and the largest lateral contact force.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.dynamics.system import DynamicsOptions

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib
from drillopt.io.case import Case
from drillopt.io.casefile import case_to_dict, load_case
from drillopt.io.inputs import as_si, hook_load_sigma, inlet_velocity, rotary_speed, seconds
from drillopt.uq.inputs import UncertainInput, case_inputs, merged_inputs, uncertain_inputs
from drillopt.uq.maxent import BetaLaw, MaxEntLaw
from drillopt.uq.study import MonteCarloStudy

#: the outputs of a sensitivity study: name -> (unit, description)
OUTPUTS = {
    "mean_rop_m_per_h": ("m/h", "mean rate of penetration over the window"),
    "stick_slip_severity": ("1", "(max - min bit speed) / (2 Omega) over the window"),
    "severe_stick_slip": ("1", "1 when the severity is above 0.5 (its mean: P(severity > 0.5))"),
    "max_wob_over_critical": ("1", "largest weight-on-bit over f_c,cr at the flow"),
    "max_top_drive_torque_n_m": ("N m", "largest top-drive torque"),
    "max_contact_force_n": ("N", "largest lateral contact force"),
    "max_von_mises_pa": ("Pa", "largest von Mises stress along the string (kept states: slower)"),
}
#: the outputs of a study that names none (the von Mises stress only when asked: its runs keep
#: their states)
DEFAULT_OUTPUTS = tuple(o for o in OUTPUTS if o != "max_von_mises_pa")
#: the severity above which stick-slip counts as severe
SEVERE = 0.5
#: keys of a sensitivity study file
FILE_KEYS = (
    "name",
    "description",
    "case",
    "samples",
    "seed",
    "outputs",
    "setpoint",
    "simulation",
    "hook_load",
    "uncertain",
)


@dataclass(frozen=True)
class SensitivityStudy:
    """What defines a global sensitivity study (plain data).

    Parameters
    ----------
    case : Case
        The drill-string case.
    inputs : tuple of UncertainInput
        The uncertain inputs other than the hook load.
    sigma : float
        Standard deviation of the hook load (N); 0: the hook load is not an input (at its mean).
    samples : int
        Base sample size N of the Saltelli design (a power of two >= 8): N (D + 2) runs.
    seed : int
        Seed of the design's scrambling.
    options : DynamicsOptions
        The run.
    bit_force, rotary_speed, inlet_velocity : float, optional
        Setpoint (N, rad/s, m/s); defaults from the case.
    window : (float, float), optional
        Window of the outputs (default: the whole run).
    outputs : tuple of str
        The outputs (:data:`OUTPUTS`).
    name : str
        The study's name (reports, file names).
    """

    case: Case
    inputs: tuple[UncertainInput, ...]
    sigma: float = 0.0
    samples: int = 64
    seed: int = 0
    options: DynamicsOptions = dataclasses.field(default_factory=DynamicsOptions)
    bit_force: float | None = None
    rotary_speed: float | None = None
    inlet_velocity: float | None = None
    window: tuple[float, float] | None = None
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    name: str = "sensitivity"

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        bad = [o for o in self.outputs if o not in OUTPUTS]
        if bad or not self.outputs:
            raise ValueError(
                f"outputs: got {list(self.outputs)!r}, expected names among {list(OUTPUTS)}"
            )
        if len(self.laws()) < 1:
            raise ValueError(
                "uncertain: got no input (and no hook-load sigma), expected at least one "
                "uncertain input"
            )
        # checks the inputs, the setpoint and sigma as a Monte Carlo study does
        self.montecarlo_study(design=None)

    @property
    def setpoint(self) -> tuple[float, float, float]:
        return self.montecarlo_study(design=None).setpoint

    def laws(self) -> dict[str, MaxEntLaw]:
        """Input name -> law: ``hook_load`` (when sigma > 0) first, then the inputs."""
        out: dict[str, MaxEntLaw] = {}
        if self.sigma > 0:
            mc = self.montecarlo_study(design=None)
            out["hook_load"] = BetaLaw.from_hook_load(mc.hook_load_model())
        for u in self.inputs:
            out[u.parameter] = u.law
        return out

    def montecarlo_study(self, design) -> MonteCarloStudy:
        """The Monte Carlo study of the design's rows (W_0, inputs...), or of one placeholder
        realisation (``design=None``: for the checks and the setpoint)."""
        return MonteCarloStudy(
            case=self.case,
            sigma=self.sigma,
            samples=1 if design is None else len(design),
            seed=self.seed,
            options=self.options,
            bit_force=self.bit_force,
            rotary_speed=self.rotary_speed,
            inlet_velocity=self.inlet_velocity,
            window=self.window,
            inputs=self.inputs,
            design=design,
            stresses="max_von_mises_pa" in self.outputs,
        )

    def spec(self) -> dict[str, Any]:
        f_c, u_in, omega = self.setpoint
        return {
            "name": self.name,
            "case": case_to_dict(self.case),
            "inputs": [u.to_dict() for u in self.inputs],
            "sigma_n": float(self.sigma),
            "samples": int(self.samples),
            "seed": int(self.seed),
            "options": dataclasses.asdict(self.options),
            "bit_force_n": f_c,
            "inlet_velocity_m_per_s": u_in,
            "rotary_speed_rad_per_s": omega,
            "window": None if self.window is None else [float(w) for w in self.window],
            "outputs": list(self.outputs),
        }


def design_rows(study: SensitivityStudy, points: np.ndarray, names: Sequence[str]) -> tuple:
    """The Monte Carlo rows (W_0, inputs in the study's order) of design points whose columns
    are ``names`` (the hook load at its mean when it is not among them)."""
    mc = study.montecarlo_study(design=None)
    cols = {nm: points[:, j] for j, nm in enumerate(names)}
    w0 = cols.get("hook_load", np.full(points.shape[0], mc.mean_hook_load))
    table = np.column_stack([w0, *(cols[u.parameter] for u in study.inputs)])
    return tuple(tuple(float(x) for x in r) for r in table)


def output_values(study: SensitivityStudy, result) -> dict[str, np.ndarray]:
    """The outputs of every realisation of a Monte Carlo result (NaN where a run failed)."""
    g = result.group
    f_c, u_in, _ = study.setpoint
    out: dict[str, np.ndarray] = {}
    sev = np.asarray(g["metric_stick_slip_severity"][:], float)
    for name in study.outputs:
        if name == "mean_rop_m_per_h":
            out[name] = np.asarray(g["metric_mean_rop_m_per_s"][:], float) * 3600.0
        elif name == "stick_slip_severity":
            out[name] = sev
        elif name == "severe_stick_slip":
            out[name] = np.where(np.isnan(sev), np.nan, (sev > SEVERE).astype(float))
        elif name == "max_wob_over_critical":
            f_cr = critical_force(study, u_in)
            out[name] = np.asarray(g["metric_max_wob_n"][:], float) / f_cr
        else:
            out[name] = np.asarray(g[f"metric_{name}"][:], float)
    return out


def critical_force(study: SensitivityStudy, u_in: float) -> float:
    """f_c,cr (N) of the study's case at the inlet velocity (docs/model.md section 5)."""
    from drillopt.dynamics.simulation import simulator

    sim = simulator(study.case, study.options, compiler=None, compile_rollout=False)
    return sim.critical_bit_force(u_in)


def run_sensitivity(
    study: SensitivityStudy,
    store: str | os.PathLike[str] | None = None,
    *,
    executor: str = "processes",
    workers: int | None = None,
    resume: bool = False,
    compiler: str | None = "auto",
    progress: Callable[[int, int, float], None] | None = None,
):
    """Run (or resume) a sensitivity study; returns its :class:`drillopt.uq.sobol.SobolResult`.

    Parameters
    ----------
    study : SensitivityStudy
    store : path, optional
        Zarr directory of the runs (checkpointed per batch; ``resume=True`` continues it).
    executor, workers, resume, compiler, progress
        As :func:`drillopt.uq.montecarlo.run_montecarlo`.
    """
    import time

    from drillopt.uq.montecarlo import run_montecarlo
    from drillopt.uq.sobol import sobol_design, sobol_indices

    t0 = time.perf_counter()
    laws = study.laws()
    design = sobol_design(laws, study.samples, study.seed)
    mc = study.montecarlo_study(design=design_rows(study, design.points, list(laws)))
    res = run_montecarlo(
        mc,
        store,
        executor=executor,
        workers=workers,
        resume=resume,
        compiler=compiler,
        progress=progress,
    )
    values = output_values(study, res)
    # an output that does not vary (no realisation in severe stick-slip, say) has no indices
    constant = {}
    for name, v in list(values.items()):
        ok = v[np.isfinite(v)]
        if ok.size and np.all(ok == ok[0]):
            constant[name] = float(ok[0])
            del values[name]
    indices = sobol_indices(design, values) if values else None
    return SensitivityResult(
        indices=indices,
        constant_outputs=constant,
        study=study.spec(),
        evaluations=int(design.evaluations),
        failed=int(np.count_nonzero(res.status > 0)),
        wall_time_s=time.perf_counter() - t0,
    )


@dataclass(frozen=True)
class SensitivityResult:
    """What a sensitivity study gives (plain data).

    Attributes
    ----------
    indices : SobolResult or None
        The indices of the outputs that vary (None when none does).
    constant_outputs : dict
        Output -> its value, for the outputs that are the same in every realisation (their
        indices are undefined).
    study : dict
        The study's spec.
    evaluations : int
        Runs of the dynamics: N (D + 2).
    failed : int
        Runs that diverged or did not converge (their blocks are left out of the indices).
    wall_time_s : float
    """

    indices: Any
    constant_outputs: dict[str, float]
    study: dict[str, Any]
    evaluations: int
    failed: int
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        """``{"outputs": {OUTPUT: {PARAM: {"first", "first_ci", "total", "total_ci"}}},
        "samples", "wall_time_s", ...}`` (the indices' own keys, then this study's)."""
        out = self.indices.to_dict() if self.indices is not None else {"outputs": {}}
        out["samples"] = self.evaluations
        out["wall_time_s"] = self.wall_time_s
        out["constant_outputs"] = dict(self.constant_outputs)
        out["failed_runs"] = self.failed
        out["study"] = self.study
        return out


# -- the study file ---------------------------------------------------------------------------


def _table(raw: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    val = raw.get(key, {})
    if not isinstance(val, Mapping):
        raise ValueError(f"{key}: got {val!r}, expected a table [{key}]")
    return val


def _check_keys(table: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    for k in table:
        if k not in allowed:
            where = f"{path}.{k}" if path else k
            raise ValueError(f"{where}: unknown key, expected one of {list(allowed)}")


def load_sensitivity_study(path: str | os.PathLike[str]) -> SensitivityStudy:
    """Read and check a sensitivity study file (docs/uncertainty.md "Sensitivity study files").

    Raises
    ------
    ValueError
        For a missing file, an unknown key or a bad value; the message names the key (with its
        table), the value and what was expected.
    """
    p = Path(path)
    raw = read_toml(p, "study", "a sensitivity study file (TOML)")
    return sensitivity_study_from_dict(raw, base=p.parent)


def read_toml(path: str | os.PathLike[str], name: str, expected: str) -> dict[str, Any]:
    """The mapping of a TOML file; a ValueError names ``name`` (the argument or option) when
    the file is missing or not TOML."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{name}: got {str(path)!r}, expected {expected}")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{name}: {p}: not valid TOML ({err})") from None


def sensitivity_study_from_dict(
    raw: Mapping[str, Any], base: str | os.PathLike[str] | None = None
) -> SensitivityStudy:
    """A study from the mapping of a study file (``base``: the folder of relative paths)."""
    _check_keys(raw, FILE_KEYS, "")
    case_ref = raw.get("case", "ritto2009")
    if not isinstance(case_ref, str):
        raise ValueError(f"case: got {case_ref!r}, expected a built-in case name or a path")
    if base is not None and (Path(base) / case_ref).is_file():
        case_ref = str(Path(base) / case_ref)
    case = load_case(case_ref)
    samples = raw.get("samples", 64)
    seed = raw.get("seed", 0)
    for key, val in (("samples", samples), ("seed", seed)):
        if isinstance(val, bool) or not isinstance(val, int) or val < 0:
            raise ValueError(f"{key}: got {val!r}, expected an integer >= 0")
    outputs = raw.get("outputs", list(DEFAULT_OUTPUTS))
    if not isinstance(outputs, list) or not all(isinstance(o, str) for o in outputs):
        raise ValueError(f"outputs: got {outputs!r}, expected a list of names of {list(OUTPUTS)}")
    sp = _table(raw, "setpoint")
    _check_keys(sp, ("bit_force", "rotary_speed", "flow"), "setpoint")
    f_c = as_si(sp["bit_force"], "N", "setpoint.bit_force", "100 kN") if "bit_force" in sp else None
    omega = (
        rotary_speed(sp["rotary_speed"], "setpoint.rotary_speed") if "rotary_speed" in sp else None
    )
    u_in = inlet_velocity(sp["flow"], case, "setpoint.flow") if "flow" in sp else None
    sim = _table(raw, "simulation")
    _check_keys(sim, ("dt", "t_end", "window", "start", "nonlinear"), "simulation")
    kw: dict[str, Any] = {}
    if "dt" in sim:
        kw["dt"] = seconds(sim["dt"], "simulation.dt")
    if "t_end" in sim:
        kw["t_end"] = seconds(sim["t_end"], "simulation.t_end")
    if "start" in sim:
        kw["start"] = sim["start"]
    if "nonlinear" in sim:
        kw["nonlinear"] = bool(sim["nonlinear"])
    try:
        options = DynamicsOptions(**kw)
    except ValueError as err:
        raise ValueError(f"simulation: {err}") from None
    window = None
    if "window" in sim:
        w = sim["window"]
        if not isinstance(w, list) or len(w) != 2:
            raise ValueError(f"simulation.window: got {w!r}, expected [start, end] times")
        window = (
            0.0 if w[0] in (0, "0", "0 s") else seconds(w[0], "simulation.window[0]"),
            seconds(w[1], "simulation.window[1]"),
        )
    hl = _table(raw, "hook_load")
    _check_keys(hl, ("sigma",), "hook_load")
    sigma = 0.0
    if "sigma" in hl:
        w0 = case.hook_load.maximum - (case.operating_point.bit_force if f_c is None else f_c)
        sigma = hook_load_sigma(hl["sigma"], w0, "hook_load.sigma")
    entries = raw.get("uncertain", [])
    if not isinstance(entries, list):
        raise ValueError(f"uncertain: got {entries!r}, expected a list of [[uncertain]] tables")
    # the case's own inputs, then the file's (which replace the case's of the same parameter)
    inputs = merged_inputs(case_inputs(case), uncertain_inputs(entries))
    name = raw.get("name", "sensitivity")
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: got {name!r}, expected a non-empty text")
    if not (math.log2(max(samples, 1)).is_integer() and samples >= 8):
        raise ValueError(f"samples: got {samples!r}, expected a power of two >= 8")
    return SensitivityStudy(
        case=case,
        inputs=inputs,
        sigma=sigma,
        samples=samples,
        seed=seed,
        options=options,
        bit_force=f_c,
        rotary_speed=omega,
        inlet_velocity=u_in,
        window=window,
        outputs=tuple(outputs),
        name=name,
    )


__all__ = [
    "DEFAULT_OUTPUTS",
    "OUTPUTS",
    "SEVERE",
    "SensitivityResult",
    "SensitivityStudy",
    "design_rows",
    "load_sensitivity_study",
    "output_values",
    "read_toml",
    "run_sensitivity",
    "sensitivity_study_from_dict",
]
