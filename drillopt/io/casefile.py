"""Reading, validating and writing drill-string cases (TOML files).

A case file holds quantities as strings with units (``"100 rpm"``, ``"9 in"``, ``"17.5 MN/m"``)
and plain numbers for dimensionless values; :func:`load_case` reads it against the case schema
(:data:`drillopt.io.caseschema.CASE_SCHEMA`, described in ``docs/reference/case-file.md``),
converts the values to SI with :mod:`drillopt.io.units`, checks them all and builds a
:class:`drillopt.io.case.Case`. Every problem found is reported at once in a single
:class:`CaseError`, one line per problem, in the form ``field.path: got VALUE, expected WHAT``.

:func:`case_to_dict` and :func:`save_case` write a case back with SI strings, floats written
with ``repr`` so that ``load_case(save_case(case))`` gives an equal case.

The built-in cases live in ``drillopt/cases/*.toml``; ``ritto2009`` is the seed's data
(docs/model.md section 1).
"""

from __future__ import annotations

import bisect
import dataclasses
import importlib.resources
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from drillopt.io.case import (
    SUPPORT_BOUNDS,
    Basis,
    BitRock,
    Borehole,
    Case,
    Contact,
    Damping,
    Excitation,
    Fatigue,
    Fluid,
    HookLoadSupport,
    Material,
    ModelOptions,
    OperatingPoint,
    Rig,
    Section,
    Stabilizer,
    TopDrive,
)
from drillopt.io.caseschema import CASE_SCHEMA
from drillopt.io.schema import (
    ABSENT,
    Checker,
    SchemaError,
    all_valid,
    dump_fields,
    dumps_toml,
    fmt,
    loads_toml,
    show,
    si,
    suggestion,
)
from drillopt.io.uncertainfile import uncertain_entries, uncertain_tables

__all__ = [
    "CaseError",
    "load_case",
    "builtin_cases",
    "case_to_dict",
    "dumps_toml",
    "save_case",
    "mesh_nodes",
]

_T = CASE_SCHEMA.table


class CaseError(SchemaError):
    """A case is invalid. ``problems`` lists every problem found, one string each.

    Parameters
    ----------
    problems : list of str
        Each ``field.path: got VALUE, expected WHAT``.
    source : str
        Where the case came from (file name, built-in name or ``"<dict>"``).
    """

    subject = "case"


def mesh_nodes(sections: tuple[Section, ...] | list[Section]) -> list[float]:
    """Positions of the mesh nodes (m from the top).

    Each section is split into ``elements`` equal elements; the last node of a section is at
    the exact cumulative length, so a stabilizer given at a section joint matches it exactly.

    Parameters
    ----------
    sections : sequence of Section
        From the top to the bit.

    Returns
    -------
    list of float
        ``1 + sum(elements)`` increasing positions, from 0 to L.
    """
    return _nodes([(s.length, s.elements) for s in sections])


def _nodes(spans: list[tuple[float, int]]) -> list[float]:
    nodes = [0.0]
    start = 0.0
    for length, n in spans:
        nodes.extend(start + length * k / n for k in range(1, n))
        start = start + length
        nodes.append(start)
    return nodes


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _material(ck: Checker, data: Any, path: str) -> Material | None:
    v = ck.read(data, path, _T("material"))
    return Material(**v) if v is not None and all_valid(v) else None


def _sections(
    ck: Checker, top: Mapping[str, Any], borehole_d: float | None
) -> tuple[list[Section | None], list[tuple[float, int] | None]]:
    """The sections (None for a bad one) and their (length, elements) spans (for the mesh)."""
    spec = _T("sections")
    default_material = _material(ck, top["material"], "material") if "material" in top else None
    raw_sections = ck.array(top["sections"], "sections") if "sections" in top else None
    if raw_sections is not None and not raw_sections:
        ck.add("sections", "an empty array", "at least one [[sections]] table")
    sections: list[Section | None] = []
    spans: list[tuple[float, int] | None] = []
    needs_default_material = False
    for i, raw in enumerate(raw_sections or []):
        path = f"sections[{i}]"
        v = ck.read(raw, path, spec)
        if v is None:
            sections.append(None)
            spans.append(None)
            continue
        ok_span = v["length"] is not None and v["elements"] is not None
        spans.append((v["length"], v["elements"]) if ok_span else None)
        if v["name"] is ABSENT:
            v["name"] = f"section {i}"
        if "material" in raw:
            mat = _material(ck, raw["material"], f"{path}.material")
        else:
            mat = default_material
            needs_default_material = True
        do, di = v["outer_diameter"], v["inner_diameter"]
        inner = "a value < outer_diameter = {} m"
        if not ck.below(f"{path}.inner_diameter", raw.get("inner_diameter"), di, do, inner):
            v["inner_diameter"] = None
        outer = "a value < the borehole diameter {} m (the string must fit in the hole)"
        if not ck.below(f"{path}.outer_diameter", raw.get("outer_diameter"), do, borehole_d, outer):
            v["outer_diameter"] = None
        sections.append(Section(material=mat, **v) if all_valid(v) and mat is not None else None)
    if needs_default_material and "material" not in top:
        ck.add(
            "material",
            "nothing (missing table)",
            "a table [material] with youngs_modulus, density, poisson_ratio and shear_factor "
            "(required unless every section has its own [sections.material] table)",
        )
    return sections, spans


def _stabilizers(
    ck: Checker, top: Mapping[str, Any], spans: list[tuple[float, int] | None]
) -> list[Stabilizer | None]:
    """The stabilizers, each on a node of the mesh (checked only if every section is valid)."""
    raw_stabs = ck.array(top["stabilizers"], "stabilizers") if "stabilizers" in top else []
    mesh_ok = bool(spans) and all(span is not None for span in spans)
    nodes = _nodes(spans) if mesh_ok else []
    length = nodes[-1] if nodes else 0.0
    used: dict[float, int] = {}
    stabilizers: list[Stabilizer | None] = []
    for i, raw in enumerate(raw_stabs or []):
        path = f"stabilizers[{i}]"
        v = ck.read(raw, path, _T("stabilizers"))
        if v is None:
            stabilizers.append(None)
            continue
        x = v["position"]
        if x is not None and mesh_ok:
            got = show(raw["position"])
            v["position"] = None
            if not 0.0 < x < length:
                ck.add(
                    f"{path}.position",
                    got,
                    f"a position inside the string, 0 m < x < L = {fmt(length)} m "
                    f"(got x = {fmt(x)} m)",
                )
            else:
                k = bisect.bisect_left(nodes, x)
                near = [nodes[j] for j in (k - 1, k) if 0 <= j < len(nodes)]
                best = min(near, key=lambda node: abs(node - x))
                if abs(best - x) > 1e-6 * length:
                    ck.add(
                        f"{path}.position",
                        got,
                        "a node of the mesh (each section is split into `elements` equal "
                        "elements); the nearest nodes are at "
                        + " m and ".join(fmt(node) for node in near)
                        + " m",
                    )
                elif best in used:
                    ck.add(
                        f"{path}.position",
                        got,
                        f"a node without a stabilizer (stabilizers[{used[best]}] is already at "
                        f"{fmt(best)} m)",
                    )
                else:
                    used[best] = i
                    v["position"] = best  # snap to the node within the tolerance
        stabilizers.append(Stabilizer(**v) if all_valid(v) else None)
    return stabilizers


def _fluid(ck: Checker, top: Mapping[str, Any], top_section: Section | None) -> Fluid | None:
    """The fluid, given by exactly one of its inlet velocity and its flow rate."""
    if "fluid" not in top:
        return None
    v = ck.read(top["fluid"], "fluid", _T("fluid"))
    if v is None:
        return None
    raw = top["fluid"]
    u, q = v.pop("inlet_velocity"), v.pop("flow_rate")
    given = ck.exactly_one(
        raw,
        "fluid",
        {"inlet_velocity": "for example '1.5 m/s'", "flow_rate": "for example '500 gpm'"},
    )
    if given == "flow_rate":
        u = None if q is None or top_section is None else q / top_section.inner_area
    elif given is None:
        u = None
    return Fluid(inlet_velocity=u, **v) if all_valid(v) and u is not None else None


def _top_drive(ck: Checker, top: Mapping[str, Any]) -> TopDrive | None:
    """The ``[top_drive]`` table: k_p and k_i together, and only with tuning = "custom"."""
    if "top_drive" not in top:
        return TopDrive()
    raw = top["top_drive"]
    v = ck.read(raw, "top_drive", _T("top_drive"))
    if v is None:
        return None
    given = [k for k in ("k_p", "k_i") if v[k] is not ABSENT]
    custom = v["tuning"] == "custom"
    if custom and len(given) < 2:
        missing = next(k for k in ("k_p", "k_i") if k not in given)
        ck.add(
            f"top_drive.{missing}",
            "nothing (missing field)",
            "a gain: tuning = 'custom' needs both k_p and k_i",
        )
        return None
    if not custom and given:
        ck.add(
            f"top_drive.{given[0]}",
            show(raw[given[0]]),
            f"no {given[0]}: the gains are given only with tuning = 'custom' "
            f"(top_drive.tuning is {v['tuning']!r})",
        )
        return None
    for k in ("k_p", "k_i"):
        if v[k] is ABSENT:
            v[k] = None
    return TopDrive(**v) if all_valid(v) else None


def _build(
    data: Any, source: str, hook_load_defaults: Callable[[Case], tuple[float, float]] | None
) -> Case:
    if not isinstance(data, Mapping):
        raise CaseError([f"case: got {show(data)}, expected a table (a TOML document)"], source)
    ck = Checker()
    # the uncertain inputs: [[uncertain]] tables kept as written (their laws and units are read
    # by drillopt.uq.inputs.case_inputs, a later stage)
    top = dict(data)
    uncertain = uncertain_tables(ck, top.pop("uncertain", []))
    head = ck.read(top, "", CASE_SCHEMA)  # reports the unknown keys too
    assert head is not None
    for t in CASE_SCHEMA.tables:
        if t.required and t.name not in top:
            what = f"an array of tables [[{t.name}]]" if t.array else f"a table [{t.name}]"
            ck.add(t.name, "nothing (missing table)", what)

    borehole_d = None
    if "borehole" in top:
        v = ck.read(top["borehole"], "borehole", _T("borehole"))
        borehole_d = None if v is None else v["diameter"]
    sections, spans = _sections(ck, top, borehole_d)
    stabilizers = _stabilizers(ck, top, spans)
    fluid = _fluid(ck, top, sections[0] if sections else None)

    def simple(cls: type, name: str, default: Any = None) -> Any:
        if name not in top:
            return default
        values = ck.read(top[name], name, _T(name))
        if values is None:
            return None
        return cls(**values) if all_valid(values) else None

    bit_rock = simple(BitRock, "bit_rock")
    contact = simple(Contact, "contact")
    damping = simple(Damping, "damping")
    operating_point = simple(OperatingPoint, "operating_point")
    hook_load = _hook_load(ck, top)
    basis = simple(Basis, "basis", Basis())
    excitation = simple(Excitation, "excitation", Excitation())
    model = simple(ModelOptions, "model", ModelOptions())
    top_drive = _top_drive(ck, top)
    rig = simple(Rig, "rig", Rig())
    fatigue = simple(Fatigue, "fatigue", Fatigue())

    ck.raise_if_any(CaseError, source)
    case = Case(
        name=head["name"],
        description=head["description"],
        gravity=head["gravity"],
        sections=tuple(s for s in sections if s is not None),
        borehole=Borehole(diameter=borehole_d),
        stabilizers=tuple(s for s in stabilizers if s is not None),
        fluid=fluid,
        bit_rock=bit_rock,
        contact=contact,
        damping=damping,
        operating_point=operating_point,
        hook_load=hook_load,
        basis=basis,
        excitation=excitation,
        model=model,
        top_drive=top_drive,
        rig=rig,
        fatigue=fatigue,
        uncertain=uncertain,
    )
    return _complete_support(case, hook_load_defaults, source)


def _hook_load(ck: Checker, top: Mapping[str, Any]) -> HookLoadSupport | None:
    """The ``[hook_load]`` table as read: a bound left out is NaN and named in ``from_model``
    (:func:`_complete_support` computes it)."""
    raw = top.get("hook_load", {})
    v = ck.read(raw, "hook_load", _T("hook_load"))
    if v is None:
        return None
    named = v.pop("from_model")
    named = () if named is ABSENT else SUPPORT_BOUNDS if named == "both" else (named,)
    if not all_valid(v):
        return None
    from_model = tuple(b for b in SUPPORT_BOUNDS if b in named or v[b] is ABSENT)
    w1, w2 = (math.nan if v[b] is ABSENT else v[b] for b in SUPPORT_BOUNDS)
    if not from_model and not ck.below(
        "hook_load.minimum", raw.get("minimum"), w1, w2, "a value < hook_load.maximum = {} N"
    ):
        return None
    return HookLoadSupport(minimum=w1, maximum=w2, from_model=from_model)


def _complete_support(
    case: Case, defaults: Callable[[Case], tuple[float, float]] | None, source: str
) -> Case:
    """The case with the bounds of its hook-load law's support that it leaves out computed from
    the model's weight W and critical bit force f_c,cr at its flow (``defaults(case)``):
    w_2 = W, w_1 = max(0, w_2 - f_c,cr)."""
    hl = case.hook_load
    missing = [b for b in SUPPORT_BOUNDS if math.isnan(getattr(hl, b))]
    if not missing:
        return case
    if defaults is None:
        raise CaseError(
            [
                f"hook_load.{b}: got nothing (missing field), expected a force (for example "
                f"{_T('hook_load').fields[b].example!r}): this loader does not compute it from "
                "the model (drillopt.load_case and drillopt modes, simulate, montecarlo and map "
                "do)"
                for b in missing
            ],
            source,
        )
    try:
        weight, f_cr = defaults(case)
    except ValueError as err:
        raise CaseError(
            [
                f"hook_load.{missing[0]}: got nothing, expected a force (the model gives no "
                f"default: {err})"
            ],
            source,
        ) from None
    w2 = weight if "maximum" in missing else hl.maximum
    w1 = max(0.0, w2 - f_cr) if "minimum" in missing else hl.minimum
    if not w1 < w2:  # w_2 = W given w_1, or W <= 0 (w_1 = max(0, ...) is below a w_2 > 0)
        given = "minimum" not in missing
        raise CaseError(
            [
                f"hook_load.{'minimum' if given else 'maximum'}: got "
                + (f"{fmt(w1)} N" if given else "nothing (missing field)")
                + f", expected {'a value below' if given else 'a force; the default is'} the "
                f"model's weight with the bit off bottom, {fmt(weight)} N"
                + ("" if given else ", which is not > 0")
            ],
            source,
        )
    support = dataclasses.replace(hl, minimum=float(w1), maximum=float(w2))
    return case.replace(hook_load=support)


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def _cases_dir() -> Any:
    return importlib.resources.files("drillopt").joinpath("cases")


def builtin_cases() -> list[str]:
    """Names of the built-in cases (the ``drillopt/cases/*.toml`` files).

    Returns
    -------
    list of str
        Sorted case names, e.g. ``["ritto2009"]``.
    """
    folder = _cases_dir()
    return sorted(
        entry.name[: -len(".toml")]
        for entry in folder.iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    )


def load_case(
    case: str | os.PathLike[str] | Mapping[str, Any] = "ritto2009",
    *,
    hook_load_defaults: Callable[[Case], tuple[float, float]] | None = None,
) -> Case:
    """Load and validate a case.

    Parameters
    ----------
    case : str, path-like or dict, default "ritto2009"
        A path to a TOML case file; a built-in case name (a string that is not a path to an
        existing file, see :func:`builtin_cases`); or an already-parsed TOML mapping.
    hook_load_defaults : callable, optional
        ``hook_load_defaults(case) -> (W, f_c,cr)``: the model's weight with the bit off bottom
        and its critical bit force at the case's flow (N), from which the bounds of the
        hook-load law's support the case leaves out are computed: w_2 = W,
        w_1 = max(0, w_2 - f_c,cr). The model is a later stage than this one, so the loader is
        given it: :func:`drillopt.api.load_case` passes
        :func:`drillopt.reduced.setpoint.support_defaults`. Without it, a case must give both.

    Returns
    -------
    Case
        The case, every value in SI units.

    Raises
    ------
    CaseError
        If the case cannot be found or read, or if any value is invalid. The message lists
        every problem as ``field.path: got VALUE, expected WHAT``.
    """
    if isinstance(case, Mapping):
        return _build(case, "<dict>", hook_load_defaults)
    if isinstance(case, (str, os.PathLike)):
        path = Path(case)
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            return _build(loads_toml(text, str(path), CaseError), str(path), hook_load_defaults)
        names = builtin_cases()
        if isinstance(case, str) and case in names:
            text = _cases_dir().joinpath(f"{case}.toml").read_text(encoding="utf-8")
            return _build(loads_toml(text, case, CaseError), case, hook_load_defaults)
        raise CaseError(
            [
                f"case: got {str(case)!r}, expected a path to an existing case file or a "
                f"built-in case name ({', '.join(names)}){suggestion(str(case), names)}"
            ],
            str(case),
        )
    raise CaseError(
        [f"case: got {show(case)}, expected a case name, a path to a TOML file or a dict"],
        "<unknown>",
    )


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def case_to_dict(case: Case) -> dict[str, Any]:
    """A case as a TOML-able mapping, quantities as SI strings.

    The first section's material is written as the default ``[material]``; sections with a
    different material get their own ``[sections.material]`` table. The fluid is written with
    ``inlet_velocity``. Floats are written with ``repr``, so :func:`load_case` on the result
    gives back an equal case.

    Parameters
    ----------
    case : Case
        The case.

    Returns
    -------
    dict
        Mapping in the case-file schema.
    """
    material = _T("material").fields
    default = case.sections[0].material
    out: dict[str, Any] = {
        "name": case.name,
        "description": case.description,
        "gravity": si(case.gravity, "m/s^2"),
        "material": dump_fields(default, material),
    }
    sections = []
    for s in case.sections:
        d = dump_fields(s, _T("sections").fields)
        if s.material != default:
            d["material"] = dump_fields(s.material, material)
        sections.append(d)
    out["sections"] = sections
    out["borehole"] = dump_fields(case.borehole, _T("borehole").fields)
    if case.stabilizers:
        out["stabilizers"] = [dump_fields(s, _T("stabilizers").fields) for s in case.stabilizers]
    out["fluid"] = dump_fields(case.fluid, _T("fluid").fields, skip=("flow_rate",))
    for name in ("bit_rock", "contact", "damping", "operating_point"):
        out[name] = dump_fields(getattr(case, name), _T(name).fields)
    hl = case.hook_load
    out["hook_load"] = dump_fields(hl, _T("hook_load").fields, skip=("from_model",))
    if hl.from_model:  # where the bounds come from, kept for the reports
        both = set(hl.from_model) == set(SUPPORT_BOUNDS)
        out["hook_load"]["from_model"] = "both" if both else hl.from_model[0]
    out["basis"] = {
        f.name: int(getattr(case.basis, f.name))
        for f in dataclasses.fields(Basis)
        if f.name not in ("top_attachment", "lateral_selection")
    }
    if case.basis.top_attachment:
        out["basis"]["top_attachment"] = True
    if case.basis.lateral_selection != Basis().lateral_selection:
        out["basis"]["lateral_selection"] = case.basis.lateral_selection
    if case.excitation != Excitation():
        out["excitation"] = dump_fields(case.excitation, _T("excitation").fields)
    if case.model != ModelOptions():
        out["model"] = dump_fields(case.model, _T("model").fields)
    if case.top_drive != TopDrive():
        skip = () if case.top_drive.tuning == "custom" else ("k_p", "k_i")
        out["top_drive"] = dump_fields(case.top_drive, _T("top_drive").fields, skip=skip)
    if case.rig != Rig():
        out["rig"] = dump_fields(case.rig, _T("rig").fields)
    if case.fatigue != Fatigue():
        out["fatigue"] = dump_fields(case.fatigue, _T("fatigue").fields)
    if case.uncertain:
        out["uncertain"] = uncertain_entries(case.uncertain)
    return out


def save_case(case: Case, path: str | os.PathLike[str]) -> Path:
    """Write a case to a TOML file with SI strings (see :func:`case_to_dict`).

    Parameters
    ----------
    case : Case
        The case.
    path : str or path-like
        File to write (overwritten).

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    header = (
        f"# drillopt case {case.name!r}, written by drillopt.io.casefile.save_case.\n"
        "# All quantities are in SI units; see docs/reference/case-file.md for the meaning.\n"
    )
    path.write_text(header + dumps_toml(case_to_dict(case)), encoding="utf-8")
    return path
