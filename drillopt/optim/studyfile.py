"""Study files of the robust setpoint optimisation: loading (validated) and writing (TOML).

A study file states the problem of docs/optimization.md (:class:`drillopt.optim.study.Study`);
quantities are strings with units (``"80 kN"``, ``"120 rpm"``, ``"500 gpm"``). :func:`load_study`
reads it against :data:`drillopt.optim.studyschema.STUDY_SCHEMA` (``docs/reference/study-file.md``),
converts the values to SI and checks every field and the rules between them, reporting every
problem at once in a :class:`~drillopt.optim.study.StudyError` (``field.path: got VALUE,
expected WHAT``). The dynamics refuse a bit force above the model's critical bit force f_c,cr(U_i)
(the reduced model of a buckled string is not valid; docs/model.md section 5), so
:func:`load_study` builds the case's model and f_c,cr once, checks the bit-force bounds against
them and keeps both in the study for the evaluation. :func:`save_study` writes a study back with
SI strings so that it loads back to an equal study.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from drillopt.io.case import Case
from drillopt.io.casefile import CaseError, builtin_cases, case_to_dict, load_case
from drillopt.io.schema import (
    ABSENT,
    Checker,
    Table,
    all_valid,
    dump_fields,
    dumps_toml,
    loads_toml,
    show,
    si,
    suggestion,
)
from drillopt.optim.rules import MAX_GAUSS_INPUTS
from drillopt.optim.study import (
    LIMITS,
    Decision,
    Limit,
    Objective,
    ScenarioRule,
    SimulationSettings,
    SolverSettings,
    Study,
    StudyError,
    Uncertainty,
    Verification,
)
from drillopt.optim.studydecisions import (
    BOUND_FIELDS,
    FILE_KEYS,
    case_model,
    flow_decision,
    force_decision,
    gain_decisions,
    show_ms,
    speed_decision,
)
from drillopt.optim.studyschema import STUDY_SCHEMA, check_critical, check_sigma
from drillopt.reduced.critical import CRITICAL_FLOW_MARGIN, CriticalBitForce
from drillopt.uq.inputs import (
    case_inputs,
    check_inputs,
    input_entry,
    merged_inputs,
    uncertain_inputs,
)

__all__ = ["load_study", "study_to_dict", "save_study"]

_T = STUDY_SCHEMA.table


# -- Validation ------------------------------------------------------------------------------------


def _load_case(ck: Checker, raw: Any, base: Path) -> Case | None:
    """The study's case; its problems are reported under ``case``."""
    names = builtin_cases()
    where = ""
    if isinstance(raw, str) and raw and (base / raw).is_file():  # (base / "/abs" is "/abs")
        source: Any = base / raw
        where = f" (in the case file {str(source)!r})"
    elif isinstance(raw, Mapping) or (isinstance(raw, str) and raw in names):
        source = raw
    else:
        expected = (
            f"a built-in case name ({', '.join(names)}), a path to a case file (relative to the "
            f"study's directory {str(base)!r}) or an inline table [case]"
        )
        if isinstance(raw, str) and raw:
            expected += f"; no such file or built-in case{suggestion(raw, names)}"
        ck.add("case", show(raw), expected)
        return None
    from drillopt.reduced.setpoint import support_defaults

    try:
        # the bounds of the hook-load support a case leaves out come from its model
        return load_case(source, hook_load_defaults=support_defaults)
    except CaseError as exc:
        ck.problems.extend(f"case.{p}{where}" for p in exc.problems)
        return None


def _uncertainty(ck: Checker, raw: Any) -> Uncertainty | None:
    v = ck.read(raw, "uncertainty", _T("uncertainty"))
    if v is None:
        return None
    hints = {
        "sigma": "the standard deviation of the hook load, for example '5 kN'",
        "delta": "sigma / w_0, for example 0.005",
    }
    key = ck.exactly_one(raw, "uncertainty", hints)
    return None if key is None or v[key] is None else Uncertainty(**{key: v[key]})


@functools.lru_cache(maxsize=8)
def _critical(case: Case, u_max: float) -> CriticalBitForce:
    """f_c,cr(U_i) of the model of a case on [0, u_max], fitted once per case and range."""
    return CriticalBitForce(case_model(case), u_max)


def _limits(ck: Checker, top: Mapping[str, Any]) -> tuple[Limit, ...] | None:
    raw = top.get("limits", {})
    table = ck.table(raw, "limits", _T("limits").keys)
    if table is None:
        return None
    out: list[Limit] = []
    for spec in _T("limits").tables:
        path, sub = f"limits.{spec.name}", table.get(spec.name, {})
        v = ck.read(sub, path, spec)
        if v is None:
            continue
        form = v.get("form", "deterministic")
        for key, used_by in (("beta", "cvar"), ("eps", "chance")):
            if key in v and form is not None and form != used_by:
                ck.only_with(sub, path, key, "form", used_by, form)
                v[key] = ABSENT
        if all_valid(v):
            kw = {k: None if v.get(k, ABSENT) is ABSENT else v[k] for k in ("beta", "eps")}
            kw["smoothing"], kw["scf"] = v.get("smoothing"), v.get("scf")
            out.append(Limit(spec.name, v["enabled"], form, v["max"], **kw))
    return tuple(out) if len(out) == len(LIMITS) else None


def _simulation(ck: Checker, top: Mapping[str, Any]) -> dict[str, Any] | None:
    raw = top.get("simulation", {})
    sim = ck.read(raw, "simulation", _T("simulation"))
    if sim is None:
        return None
    if sim.get("top_drive") is ABSENT:  # the case's top drive
        sim["top_drive"] = None
    t_end, t_a, dt = sim["t_end"], sim["window_start"], sim["dt"]
    defaults = {k: f.default for k, f in _T("simulation").fields.items()}
    if not ck.below(
        "simulation.window_start",
        raw.get("window_start", defaults["window_start"]),
        t_a,
        t_end,
        "a time < simulation.t_end = {} s (the window [window_start, t_end] must not be empty)",
    ):
        sim["window_start"] = None
    elif (
        t_end is not None
        and t_a is not None
        and not ck.below(
            "simulation.dt",
            raw.get("dt", defaults["dt"]),
            dt,
            t_end - t_a,
            "a time step < t_end - window_start = {} s (the window must hold several steps)",
        )
    ):
        sim["dt"] = None
    start = sim["start"]
    if start is not None and not ck.only_with(
        raw, "simulation", "perturbation", "start", "steady", start
    ):
        sim["perturbation"] = None
    return sim


def _build(
    data: Any,
    source: str,
    base: Path,
    text: str | None,
    critical_bit_force: Callable[[float], float] | None,
) -> Study:
    if not isinstance(data, Mapping):
        raise StudyError([f"study: got {show(data)}, expected a table (a TOML document)"], source)
    ck = Checker()
    # the other uncertain inputs: [[uncertain]] tables (drillopt.uq.inputs; their quantities'
    # units depend on the parameter, so they are read there)
    data = dict(data)
    inputs: tuple = ()
    entries = data.pop("uncertain", [])
    if not isinstance(entries, list):
        ck.add("uncertain", show(entries), "a list of [[uncertain]] tables")
    else:
        try:
            inputs = uncertain_inputs(entries)
        except ValueError as err:
            field, _, rest = str(err).partition(": got ")
            got, _, expected = rest.partition(", expected ")
            ck.add(field, got or show(entries), expected or str(err))
    top = ck.table(data, "", STUDY_SCHEMA.keys)
    assert top is not None
    head = ck.fields(top, "", {k: STUDY_SCHEMA.fields[k] for k in ("name", "description")})
    case: Case | None = None
    if "case" in top:
        case = _load_case(ck, top["case"], base)
    else:
        ck.add(
            "case",
            "nothing (missing field)",
            f"a built-in case name ({', '.join(builtin_cases())}) or a path to a case file, "
            "for example case = 'ritto2009'",
        )

    bf = flow = speed = unc = None
    dec = None
    gains: dict[str, Decision | None] = {}
    if "decision" not in top:
        ck.add(
            "decision",
            "nothing (missing table)",
            "a table [decision] with [decision.bit_force] (or [decision.hook_load]), "
            "[decision.rotary_speed] and [decision.flow]",
        )
    else:
        dec = ck.table(top["decision"], "decision", _T("decision").keys)
    sim = _simulation(ck, top)
    if dec is not None:
        bf = force_decision(ck, dec, case)
        speed = speed_decision(ck, dec, case)
        flow = flow_decision(ck, dec, case)
        gains = gain_decisions(ck, dec, case, sim)
    if "uncertainty" not in top:
        ck.add(
            "uncertainty",
            "nothing (missing table)",
            "a table [uncertainty] with sigma (for example '5 kN') or delta (for example 0.005)",
        )
    else:
        unc = _uncertainty(ck, top["uncertainty"])
    if unc is not None and bf is not None and case is not None:
        check_sigma(ck, unc, top["uncertainty"], bf, case)

    # The model of the case and its critical bit force: built once, checked, kept in the study.
    model = crit = None
    if case is not None:
        try:
            model = case_model(case)
        except ValueError as exc:
            ck.add("case", show(top["case"]), f"a case whose model can be built ({exc})")
    if model is not None and bf is not None and flow is not None and dec is not None:
        crit = critical_bit_force
        if crit is None:
            try:
                crit = _critical(case, flow.upper * CRITICAL_FLOW_MARGIN)
            except ValueError as exc:
                ck.add(
                    "case",
                    show(top["case"]),
                    "a case whose critical bit force f_c,cr(U_i) can be computed up to "
                    f"U_i = {show_ms(flow.upper * CRITICAL_FLOW_MARGIN)} ({exc})",
                )
        if crit is not None:
            check_critical(ck, bf, flow, case, crit, dec)

    scen = ck.read(top.get("scenarios", {}), "scenarios", _T("scenarios"))
    obj = ck.read(top.get("objective", {}), "objective", _T("objective"))
    limits = _limits(ck, top)
    solver = ck.read(top.get("solver", {}), "solver", _T("solver"))
    if solver is not None:
        raw_solver = top.get("solver", {})
        ck.below(
            "solver.cobyqa_radius_end",
            raw_solver.get("cobyqa_radius_end", solver["cobyqa_radius_end"]),
            solver["cobyqa_radius_end"],
            solver["cobyqa_radius_start"],
            "a radius < cobyqa_radius_start = {}",
        )
    ver_table = top.get("verification", {})
    ver = ck.read(ver_table, "verification", _T("verification"))
    if ver is not None and scen is not None:
        seed, oos = scen["seed"], ver["out_of_sample_seed"]
        if seed is not None and oos is not None and seed == oos:
            ck.add(
                "verification.out_of_sample_seed",
                show(ver_table.get("out_of_sample_seed", oos)),
                f"a seed different from scenarios.seed = {seed} (the out-of-sample draws must be "
                "fresh)",
            )
            ver["out_of_sample_seed"] = None

    if case is not None and case.uncertain:
        # the case's own inputs, replaced by the study's of the same parameter
        try:
            inputs = merged_inputs(case_inputs(case), inputs)
        except ValueError as err:
            field, _, rest = str(err).partition(": got ")
            got, _, expected = rest.partition(", expected ")
            ck.add(f"case ({field})", got, expected or str(err))
    if any(u.parameter == "model_matrices" for u in inputs):
        ck.add(
            "uncertain",
            "'model_matrices'",
            "scalar inputs: the optimiser's scenarios take no random matrices (their effect on "
            "a setpoint: drillopt montecarlo --inputs, drillopt sensitivity)",
        )
    if case is not None and inputs:
        try:
            check_inputs(inputs, case)
        except ValueError as err:
            field, _, rest = str(err).partition(": got ")
            got, _, expected = rest.partition(", expected ")
            ck.add(f"uncertain ({field})", got, expected or str(err))
    if scen is not None and scen["rule"] == "gauss" and len(inputs) > MAX_GAUSS_INPUTS:
        ck.add(
            "scenarios.rule",
            "'gauss'",
            f"'sample' with {len(inputs)} other uncertain inputs: the Gauss tensor rule "
            f"(n^(1 + m) nodes) takes at most {MAX_GAUSS_INPUTS}",
        )
    ck.raise_if_any(StudyError, source)
    assert case is not None and bf is not None and flow is not None and speed is not None
    assert unc is not None and limits is not None
    assert sim is not None and scen is not None and obj is not None
    assert solver is not None and ver is not None
    return Study(
        name=head["name"],
        description=head["description"],
        case=case,
        bit_force=bf,
        inlet_velocity=flow,
        rotary_speed=speed,
        uncertainty=unc,
        simulation=SimulationSettings(**sim),
        scenarios=ScenarioRule(**scen),
        objective=Objective(**obj),
        limits=limits,
        solver=SolverSettings(**solver),
        verification=Verification(**ver),
        source=source,
        toml_text=text,
        model=model,
        critical_bit_force=crit,
        top_drive_kp=gains.get("top_drive_kp"),
        top_drive_ki=gains.get("top_drive_ki"),
        inputs=inputs,
    )


# -- Loading and writing ---------------------------------------------------------------------------


def load_study(
    study: str | os.PathLike[str] | Mapping[str, Any],
    critical_bit_force: Callable[[float], float] | None = None,
) -> Study:
    """Load and validate a study, once and completely.

    After the case is read, its model (:func:`drillopt.reduced.model.build_model`) and its
    critical bit force f_c,cr(U_i) (:class:`drillopt.reduced.critical.CriticalBitForce` on
    [0, CRITICAL_FLOW_MARGIN U_i,upper]) are built, the upper bit-force bound is checked against
    f_c,cr at the two flow bounds and their midpoint (the dynamics refuse a bit force above it: the
    reduced model of a buckled string is not valid; about 103 kN for the seed case), and both are
    kept in the study (:attr:`Study.model`, :attr:`Study.critical_bit_force`) for the evaluation.
    Studies of equal cases share one model.

    Parameters
    ----------
    study : str, path-like or mapping
        A path to a TOML study file, or an already-parsed TOML mapping (a relative case path
        in it is then relative to the working directory).
    critical_bit_force : callable, optional
        f_c,cr(U_i) in N of the inlet velocity in m/s, to check against (and to keep) instead of
        the model's.

    Returns
    -------
    Study
        The study, every value in SI units.

    Raises
    ------
    StudyError
        If the file cannot be read or any value is invalid. ``problems`` lists every problem as
        ``field.path: got VALUE, expected WHAT``.
    """
    if isinstance(study, Mapping):
        try:
            text: str | None = dumps_toml(study)
        except (TypeError, ValueError):
            text = None
        return _build(study, "<dict>", Path.cwd(), text, critical_bit_force)
    if isinstance(study, (str, os.PathLike)):
        path = Path(study)
        if not path.is_file():
            raise StudyError(
                [f"study: got {str(study)!r}, expected a path to an existing study file (TOML)"],
                str(study),
            )
        text = path.read_text(encoding="utf-8")
        data = loads_toml(text, str(path), StudyError)
        return _build(data, str(path), path.parent, text, critical_bit_force)
    raise StudyError(
        [f"study: got {show(study)}, expected a path to a TOML study file or a mapping"],
        "<unknown>",
    )


def _case_entry(case: Case) -> str | dict[str, Any]:
    """The built-in name of a case equal to a built-in one, else the case as a table."""
    if case.name in builtin_cases() and load_case(case.name) == case:
        return case.name
    return case_to_dict(case)


def _given(obj: Any, table: Table) -> dict[str, Any]:
    """The fields of ``table`` that ``obj`` holds (not None), as file values."""
    return dump_fields(obj, {k: f for k, f in table.fields.items() if getattr(obj, k) is not None})


def study_to_dict(study: Study) -> dict[str, Any]:
    """A study as a TOML-able mapping in the study-file schema, quantities as SI strings.

    The bit force is written as ``[decision.bit_force]`` (N) and the flow as inlet velocities
    (m/s), whatever the file gave; a case equal to a built-in case is written by its name, any
    other case inline as a ``[case]`` table. Floats are written with ``repr``, so
    :func:`load_study` on the result gives back an equal study.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    dict
        Mapping in the study-file schema.
    """
    simulation = _given(study.simulation, _T("simulation"))
    if study.simulation.start != "steady":
        del simulation["perturbation"]
    out = {
        "name": study.name,
        "description": study.description,
        "case": _case_entry(study.case),
        "decision": {
            FILE_KEYS[d.name]: {k: si(getattr(d, k), d.unit_label) for k in BOUND_FIELDS}
            for d in study.decisions
        },
        "uncertainty": _given(study.uncertainty, _T("uncertainty")),
        "simulation": simulation,
        "scenarios": _given(study.scenarios, _T("scenarios")),
        "objective": _given(study.objective, _T("objective")),
        "limits": {lim.name: _given(lim, _T("limits").table(lim.name)) for lim in study.limits},
        "solver": _given(study.solver, _T("solver")),
        "verification": _given(study.verification, _T("verification")),
    }
    if study.inputs:
        out["uncertain"] = [input_entry(u) for u in study.inputs]
    return out


def save_study(study: Study, path: str | os.PathLike[str]) -> Path:
    """Write a study to a TOML file with SI strings (see :func:`study_to_dict`).

    Parameters
    ----------
    study : Study
        The study.
    path : str or path-like
        File to write (overwritten).

    Returns
    -------
    Path
        The path written; :func:`load_study` on it gives a study equal to ``study``.
    """
    path = Path(path)
    header = (
        f"# drillopt study {study.name!r}, written by drillopt.optim.studyfile.save_study.\n"
        "# All quantities are in SI units; see docs/reference/study-file.md for the meaning.\n"
    )
    path.write_text(header + dumps_toml(study_to_dict(study)), encoding="utf-8")
    return path
