"""Reading, validating and writing drill-string cases (TOML files).

A case file holds quantities as strings with units (``"100 rpm"``, ``"9 in"``, ``"17.5 MN/m"``)
and plain numbers for dimensionless values; :func:`load_case` converts them to SI with
:mod:`drillopt.io.units`, checks them all and builds a :class:`drillopt.io.case.Case`. Every problem
found is reported at once in a single :class:`CaseError`, one line per problem, in the form
``field.path: got VALUE, expected WHAT``.

:func:`case_to_dict` and :func:`save_case` write a case back with SI strings, floats written
with ``repr`` so that ``load_case(save_case(case))`` gives an equal case.

The built-in cases live in ``drillopt/cases/*.toml``; ``ritto2009`` is the seed's data
(docs/model.md section 1).
"""

from __future__ import annotations

import bisect
import dataclasses
import difflib
import importlib.resources
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on python 3.10 only
    import tomli as tomllib

from drillopt.io.case import (
    KINEMATICS,
    Basis,
    BitRock,
    Borehole,
    Case,
    Contact,
    Damping,
    Excitation,
    Fluid,
    HookLoadSupport,
    Material,
    ModelOptions,
    OperatingPoint,
    Section,
    Stabilizer,
)
from drillopt.io.units import UnitError, describe_dimension, parse_quantity

__all__ = [
    "CaseError",
    "load_case",
    "builtin_cases",
    "case_to_dict",
    "save_case",
    "mesh_nodes",
]


class CaseError(ValueError):
    """A case is invalid. ``problems`` lists every problem found, one string each.

    Parameters
    ----------
    problems : list of str
        Each ``field.path: got VALUE, expected WHAT``.
    source : str
        Where the case came from (file name, built-in name or ``"<dict>"``).
    """

    def __init__(self, problems: list[str], source: str = "<dict>") -> None:
        self.problems = list(problems)
        self.source = source
        n = len(self.problems)
        head = f"invalid case {source} ({n} problem{'s' if n != 1 else ''}):"
        super().__init__("\n  ".join([head, *self.problems]))


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Field:
    """One leaf field of the case schema.

    ``kind`` is ``"quantity"`` (string with a unit, converted to ``dimension``), ``"number"``
    (plain number), ``"integer"``, ``"boolean"`` or ``"text"`` (``choices``: the allowed values
    of an integer or text field). ``default`` is a raw (file) value used when
    the field is optional and absent; ``required=False`` with ``default=None`` means absent is
    allowed and reported as ``_ABSENT``.
    """

    kind: str
    dimension: str = "dimensionless"
    example: str = ""
    lower: float | None = None
    lower_open: bool = True
    upper: float | None = None
    upper_open: bool = True
    choices: tuple = ()
    required: bool = True
    default: Any = None
    note: str = ""


def _q(dimension: str, example: str, lower: float | None = 0.0, **kw: Any) -> _Field:
    return _Field("quantity", dimension, example, lower=lower, **kw)


def _n(example: str, lower: float | None = 0.0, **kw: Any) -> _Field:
    return _Field("number", "dimensionless", example, lower=lower, **kw)


_POSITIVE = {"lower_open": True}
_NON_NEGATIVE = {"lower_open": False}

_MATERIAL: dict[str, _Field] = {
    "youngs_modulus": _q("Pa", "210 GPa", **_POSITIVE),
    "density": _q("kg/m^3", "7850 kg/m^3", **_POSITIVE),
    "poisson_ratio": _n("0.29", lower=-1.0, upper=0.5),
    "shear_factor": _n("0.8571428571428571", lower=0.0, upper=1.0, upper_open=False),
}

_SECTION: dict[str, _Field] = {
    "name": _Field("text", example="drill pipe", required=False),
    "length": _q("m", "1400 m", **_POSITIVE),
    "outer_diameter": _q("m", "0.127 m", **_POSITIVE),
    "inner_diameter": _q(
        "m",
        "0.095 m",
        note=" (the drilling fluid flows down the bore, so every section must be hollow)",
        **_POSITIVE,
    ),
    "elements": _Field("integer", example="42", lower=1, lower_open=False),
}

_BOREHOLE: dict[str, _Field] = {"diameter": _q("m", "0.3 m", **_POSITIVE)}

_STABILIZER: dict[str, _Field] = {
    "position": _q("m", "1400 m", lower=None),
    "stiffness": _q("N/m", "17.5 MN/m", **_POSITIVE),
}

_FLUID: dict[str, _Field] = {
    "density": _q("kg/m^3", "1200 kg/m^3", **_POSITIVE),
    "inlet_velocity": _q("m/s", "1.5 m/s", required=False, **_NON_NEGATIVE),
    "flow_rate": _q("m^3/s", "500 gpm", required=False, **_NON_NEGATIVE),
    "drag_coefficient": _n("0.0125", **_NON_NEGATIVE),
    "viscous_damping": _q("N*s/m^2", "0 N*s/m^2", **_NON_NEGATIVE),
}

_BIT_ROCK: dict[str, _Field] = {
    "a1": _q("m/s", "3.429e-3 m/s", **_NON_NEGATIVE),
    "a2": _q("m/(N*s)", "5.672e-8 m/(N*s)", **_POSITIVE),
    "a3": _q("m/rad", "1.374e-4 m/rad", **_NON_NEGATIVE),
    "a4": _q("N*rad", "9.537e6 N*rad", **_NON_NEGATIVE),
    "a5": _q("N*m", "1.475e3 N*m", **_NON_NEGATIVE),
    "regularisation": _q("rad/s", "2 rad/s", **_POSITIVE),
}

_CONTACT: dict[str, _Field] = {
    "stiffness": _q("N/m", "1e8 N/m", **_POSITIVE),
    "friction": _n("0.0005", **_NON_NEGATIVE),
}

_DAMPING: dict[str, _Field] = {
    "rayleigh_mass": _q("1/s", "0.01 1/s", **_NON_NEGATIVE),
    "rayleigh_stiffness": _q("s", "0.0003 s", **_NON_NEGATIVE),
    "rigid_axial": _q("N*s/m", "0.05 N*s/m", **_NON_NEGATIVE),
    "rigid_torsional": _q("N*m*s", "0.05 N*m*s", **_NON_NEGATIVE),
}

_OPERATING_POINT: dict[str, _Field] = {
    "rotary_speed": _q("rad/s", "100 rpm", **_NON_NEGATIVE),
    "bit_force": _q("N", "100 kN", **_NON_NEGATIVE),
}

_HOOK_LOAD: dict[str, _Field] = {
    "minimum": _q("N", "408 kN", **_NON_NEGATIVE),
    "maximum": _q("N", "1078 kN", **_POSITIVE),
}

_BASIS_DEFAULTS = Basis()
_BASIS: dict[str, _Field] = {
    name: _Field(
        "integer",
        example=str(getattr(_BASIS_DEFAULTS, name)),
        lower=0,
        lower_open=False,
        required=False,
        default=getattr(_BASIS_DEFAULTS, name),
    )
    for name in ("axial", "torsional", "lateral")
}
_BASIS["rigid"] = _Field(
    "integer", example="2", choices=(0, 1, 2), required=False, default=_BASIS_DEFAULTS.rigid
)

_EXCITATION: dict[str, _Field] = {
    "initial_deflection": _q("m", "0.01 m", required=False, default="0 m", **_NON_NEGATIVE),
    "eccentricity": _q("m", "0.005 m", required=False, default="0 m", **_NON_NEGATIVE),
}

_MODEL: dict[str, _Field] = {
    "nonlinear_forces": _Field("boolean", example="true", required=False, default=False),
    "kinematics": _Field(
        "text",
        example="consistent",
        choices=KINEMATICS,
        required=False,
        default="consistent",
    ),
}

_TOP: dict[str, _Field] = {
    "name": _Field("text", example="ritto2009"),
    "description": _Field("text", example="...", required=False, default=""),
    "gravity": _q("m/s^2", "9.81 m/s^2", required=False, default="9.81 m/s^2", **_NON_NEGATIVE),
}
# Tables and arrays of tables of the top level, in file order; True if required.
_TOP_TABLES: dict[str, bool] = {
    "material": False,  # required unless every section has its own
    "borehole": True,
    "fluid": True,
    "bit_rock": True,
    "contact": True,
    "damping": True,
    "operating_point": True,
    "hook_load": True,
    "basis": False,
    "excitation": False,
    "model": False,
}
_TOP_ARRAYS: dict[str, bool] = {"sections": True, "stabilizers": False}


class _Absent:
    """Marker of an optional field that is not given."""

    def __repr__(self) -> str:
        return "<absent>"


_ABSENT = _Absent()


def _show(value: Any) -> str:
    """``repr`` of a bad value, shortened for long tables."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _fmt(value: float) -> str:
    return f"{value:.8g}"


def _bound_text(f: _Field) -> str:
    unit = "" if f.kind != "quantity" or f.dimension == "dimensionless" else f" {f.dimension}"
    if f.lower is not None and f.upper is not None:
        lo = "(" if f.lower_open else "["
        hi = ")" if f.upper_open else "]"
        return f"a number in {lo}{f.lower:g}, {f.upper:g}{hi}{unit}"
    parts = []
    if f.lower is not None:
        parts.append(f"{'>' if f.lower_open else '>='} {f.lower:g}{unit}")
    if f.upper is not None:
        parts.append(f"{'<' if f.upper_open else '<='} {f.upper:g}{unit}")
    word = "an integer" if f.kind == "integer" else "a value"
    return f"{word} {' and '.join(parts)}" if parts else word


def _in_bounds(f: _Field, x: float) -> bool:
    if f.lower is not None and (x <= f.lower if f.lower_open else x < f.lower):
        return False
    return not (f.upper is not None and (x >= f.upper if f.upper_open else x > f.upper))


def _example_text(f: _Field) -> str:
    return repr(f.example) if f.kind in ("quantity", "text") else f.example


def _choices_text(choices: tuple) -> str:
    shown = [repr(c) if isinstance(c, str) else str(c) for c in choices]
    return ", ".join(shown[:-1]) + f" or {shown[-1]}"


def _what(f: _Field) -> str:
    """What a field holds, for the message of a missing field."""
    if f.kind == "quantity":
        what = f"a quantity with {describe_dimension(f.dimension)}"
    elif f.kind == "number":
        what = "a plain number"
    elif f.kind == "integer":
        what = "an integer"
    elif f.kind == "boolean":
        what = "true or false"
    else:
        what = "a string"
    return f"{what}, for example {_example_text(f)}"


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


class _Checker:
    """Collects every problem of a case while building it."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, path: str, got: str, expected: str) -> None:
        self.problems.append(f"{path}: got {got}, expected {expected}")

    # -- containers ------------------------------------------------------------------------

    def table(self, data: Any, path: str, known: list[str]) -> Mapping[str, Any] | None:
        """Check that ``data`` is a table and report its unknown keys."""
        if not isinstance(data, Mapping):
            where = f"[[{path.split('[')[0]}]] entry" if path.endswith("]") else f"[{path}]"
            self.add(path, _show(data), f"a table ({where})")
            return None
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                self.add(
                    _join(path, str(key)),
                    f"an unknown field {str(key)!r} = {_show(data[key])}",
                    f"one of {', '.join(known)}{hint}",
                )
        return data

    def array(self, data: Any, path: str) -> list[Any] | None:
        if isinstance(data, Mapping) or not isinstance(data, (list, tuple)):
            self.add(path, _show(data), f"an array of tables [[{path}]]")
            return None
        return list(data)

    # -- leaves ----------------------------------------------------------------------------

    def fields(self, data: Mapping[str, Any], path: str, spec: dict[str, _Field]) -> dict[str, Any]:
        """Parse the leaf fields of ``spec``; a bad or missing required value gives None."""
        out: dict[str, Any] = {}
        for name, f in spec.items():
            p = _join(path, name)
            if name in data:
                out[name] = self.leaf(data[name], p, f)
            elif f.required:
                self.add(p, "nothing (missing field)", _what(f))
                out[name] = None
            elif f.default is None:
                out[name] = _ABSENT
            else:
                out[name] = self.leaf(f.default, p, f)
        return out

    def leaf(self, raw: Any, path: str, f: _Field) -> Any:
        if f.kind == "text":
            if not isinstance(raw, str):
                self.add(path, _show(raw), f"a string, for example {_example_text(f)}")
                return None
            if f.choices and raw not in f.choices:
                self.add(path, _show(raw), f"one of {_choices_text(f.choices)}")
                return None
            return raw
        if f.kind == "boolean":
            if not isinstance(raw, bool):
                self.add(path, _show(raw), "true or false (no quotes)")
                return None
            return raw
        if f.kind == "integer":
            if isinstance(raw, bool) or not isinstance(raw, int):
                what = "a positive integer" if f.lower == 1 else "an integer"
                self.add(
                    path, _show(raw), f"{what} (no quotes, no decimals), for example {f.example}"
                )
                return None
            if f.choices and raw not in f.choices:
                self.add(path, _show(raw), f"one of {_choices_text(f.choices)}")
                return None
            if not _in_bounds(f, raw):
                self.add(path, _show(raw), _bound_text(f))
                return None
            return raw
        if f.kind == "number":
            if isinstance(raw, bool) or not isinstance(raw, Real):
                self.add(
                    path,
                    _show(raw),
                    f"a plain number (no unit, no quotes), for example {f.example}",
                )
                return None
            value = float(raw)
            if not math.isfinite(value):
                self.add(path, _show(raw), f"a finite number, for example {f.example}")
                return None
        else:
            try:
                value = parse_quantity(raw, f.dimension, path, example=f.example)
            except UnitError as exc:
                self.problems.append(str(exc))
                return None
        if not _in_bounds(f, value):
            self.add(path, _show(raw), _bound_text(f) + f.note)
            return None
        return value


def _ok(values: dict[str, Any]) -> bool:
    return all(v is not None for v in values.values())


def _material(ck: _Checker, data: Any, path: str) -> Material | None:
    table = ck.table(data, path, list(_MATERIAL))
    if table is None:
        return None
    v = ck.fields(table, path, _MATERIAL)
    return Material(**v) if _ok(v) else None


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


def _build(data: Any, source: str) -> Case:
    if not isinstance(data, Mapping):
        raise CaseError([f"case: got {_show(data)}, expected a table (a TOML document)"], source)
    ck = _Checker()
    ck.table(data, "", [*_TOP, *_TOP_TABLES, *_TOP_ARRAYS])  # reports unknown keys
    top = data

    head = ck.fields(top, "", _TOP)

    for name, required in {**_TOP_TABLES, **_TOP_ARRAYS}.items():
        if required and name not in top:
            what = f"an array of tables [[{name}]]" if name in _TOP_ARRAYS else f"a table [{name}]"
            ck.add(name, "nothing (missing table)", what)

    # Default material.
    default_material: Material | None = None
    if "material" in top:
        default_material = _material(ck, top["material"], "material")

    # Sections.
    sections: list[Section | None] = []
    raw_sections = ck.array(top["sections"], "sections") if "sections" in top else None
    if raw_sections is not None and not raw_sections:
        ck.add("sections", "an empty array", "at least one [[sections]] table")
    borehole_d: float | None = None
    if "borehole" in top:
        bt = ck.table(top["borehole"], "borehole", list(_BOREHOLE))
        if bt is not None:
            borehole_d = ck.fields(bt, "borehole", _BOREHOLE)["diameter"]

    needs_default_material = False
    spans: list[tuple[float, int] | None] = []  # (length, elements) of each section, for the mesh
    for i, raw in enumerate(raw_sections or []):
        path = f"sections[{i}]"
        st = ck.table(raw, path, [*_SECTION, "material"])
        if st is None:
            sections.append(None)
            spans.append(None)
            continue
        v = ck.fields(st, path, _SECTION)
        ok_span = v["length"] is not None and v["elements"] is not None
        spans.append((v["length"], v["elements"]) if ok_span else None)
        if v["name"] is _ABSENT:
            v["name"] = f"section {i}"
        if "material" in st:
            mat = _material(ck, st["material"], f"{path}.material")
        else:
            mat = default_material
            needs_default_material = True
        do, di = v["outer_diameter"], v["inner_diameter"]
        if do is not None and di is not None and di >= do:
            ck.add(
                f"{path}.inner_diameter",
                _show(st["inner_diameter"]),
                f"a value < outer_diameter = {_fmt(do)} m",
            )
            v["inner_diameter"] = None
        if do is not None and borehole_d is not None and do >= borehole_d:
            ck.add(
                f"{path}.outer_diameter",
                _show(st["outer_diameter"]),
                f"a value < the borehole diameter {_fmt(borehole_d)} m (the string must fit "
                "in the hole)",
            )
            v["outer_diameter"] = None
        if _ok(v) and mat is not None:
            sections.append(Section(material=mat, **v))
        else:
            sections.append(None)
    if needs_default_material and "material" not in top:
        ck.add(
            "material",
            "nothing (missing table)",
            "a table [material] with youngs_modulus, density, poisson_ratio and shear_factor "
            "(required unless every section has its own [sections.material] table)",
        )
    good_spans = [span for span in spans if span is not None]
    mesh_ok = bool(spans) and len(good_spans) == len(spans)
    good_sections = tuple(s for s in sections if s is not None)

    # Stabilizers.
    stabilizers: list[Stabilizer | None] = []
    raw_stabs = ck.array(top["stabilizers"], "stabilizers") if "stabilizers" in top else []
    nodes = _nodes(good_spans) if mesh_ok else []
    length = nodes[-1] if nodes else 0.0
    used: dict[float, int] = {}
    for i, raw in enumerate(raw_stabs or []):
        path = f"stabilizers[{i}]"
        st = ck.table(raw, path, list(_STABILIZER))
        if st is None:
            stabilizers.append(None)
            continue
        v = ck.fields(st, path, _STABILIZER)
        x = v["position"]
        if x is not None and mesh_ok:
            got = _show(st["position"])
            if not 0.0 < x < length:
                ck.add(
                    f"{path}.position",
                    got,
                    f"a position inside the string, 0 m < x < L = {_fmt(length)} m "
                    f"(got x = {_fmt(x)} m)",
                )
                v["position"] = None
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
                        + " m and ".join(_fmt(node) for node in near)
                        + " m",
                    )
                    v["position"] = None
                elif best in used:
                    ck.add(
                        f"{path}.position",
                        got,
                        f"a node without a stabilizer (stabilizers[{used[best]}] is already at "
                        f"{_fmt(best)} m)",
                    )
                    v["position"] = None
                else:
                    used[best] = i
                    v["position"] = best  # snap to the node within the tolerance
        stabilizers.append(Stabilizer(**v) if _ok(v) else None)

    # Fluid.
    fluid: Fluid | None = None
    if "fluid" in top:
        ft = ck.table(top["fluid"], "fluid", list(_FLUID))
        if ft is not None:
            v = ck.fields(ft, "fluid", _FLUID)
            u, q = v.pop("inlet_velocity"), v.pop("flow_rate")
            if "inlet_velocity" in ft and "flow_rate" in ft:
                ck.add(
                    "fluid.flow_rate",
                    _show(ft["flow_rate"]),
                    "only one of fluid.inlet_velocity and fluid.flow_rate (inlet_velocity "
                    f"= {_show(ft['inlet_velocity'])} is also given)",
                )
                u = None
            elif "inlet_velocity" not in ft and "flow_rate" not in ft:
                ck.add(
                    "fluid.inlet_velocity",
                    "nothing (missing field)",
                    "exactly one of fluid.inlet_velocity (for example '1.5 m/s') and "
                    "fluid.flow_rate (for example '500 gpm')",
                )
                u = None
            elif "flow_rate" in ft:
                top_section = sections[0] if sections else None
                u = None if q is None or top_section is None else q / top_section.inner_area
            if _ok(v) and u is not None:
                fluid = Fluid(inlet_velocity=u, **v)

    def simple(name: str, spec: dict[str, _Field], cls: type) -> Any:
        if name not in top:
            return None
        t = ck.table(top[name], name, list(spec))
        if t is None:
            return None
        values = ck.fields(t, name, spec)
        if name == "hook_load":
            lo, hi = values["minimum"], values["maximum"]
            if lo is not None and hi is not None and lo >= hi:
                ck.add(
                    "hook_load.minimum",
                    _show(t["minimum"]),
                    f"a value < hook_load.maximum = {_fmt(hi)} N",
                )
                values["minimum"] = None
        return cls(**values) if _ok(values) else None

    bit_rock = simple("bit_rock", _BIT_ROCK, BitRock)
    contact = simple("contact", _CONTACT, Contact)
    damping = simple("damping", _DAMPING, Damping)
    operating_point = simple("operating_point", _OPERATING_POINT, OperatingPoint)
    hook_load = simple("hook_load", _HOOK_LOAD, HookLoadSupport)
    basis = simple("basis", _BASIS, Basis) if "basis" in top else Basis()
    excitation = (
        simple("excitation", _EXCITATION, Excitation) if "excitation" in top else Excitation()
    )
    model = simple("model", _MODEL, ModelOptions) if "model" in top else ModelOptions()

    if ck.problems:
        raise CaseError(ck.problems, source)
    return Case(
        name=head["name"],
        description=head["description"],
        gravity=head["gravity"],
        sections=good_sections,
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
    )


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


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(
            [f"file: got invalid TOML, expected a TOML document ({exc})"], source
        ) from exc


def load_case(case: str | os.PathLike[str] | Mapping[str, Any] = "ritto2009") -> Case:
    """Load and validate a case.

    Parameters
    ----------
    case : str, path-like or dict, default "ritto2009"
        A path to a TOML case file; a built-in case name (a string that is not a path to an
        existing file, see :func:`builtin_cases`); or an already-parsed TOML mapping.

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
        return _build(case, "<dict>")
    if isinstance(case, (str, os.PathLike)):
        path = Path(case)
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            return _build(_parse_toml(text, str(path)), str(path))
        names = builtin_cases()
        if isinstance(case, str) and case in names:
            text = _cases_dir().joinpath(f"{case}.toml").read_text(encoding="utf-8")
            return _build(_parse_toml(text, case), case)
        close = difflib.get_close_matches(str(case), names, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise CaseError(
            [
                f"case: got {str(case)!r}, expected a path to an existing case file or a "
                f"built-in case name ({', '.join(names)}){hint}"
            ],
            str(case),
        )
    raise CaseError(
        [f"case: got {_show(case)}, expected a case name, a path to a TOML file or a dict"],
        "<unknown>",
    )


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _si(value: float, dimension: str) -> str:
    return f"{float(value)!r} {dimension}"


def _leaves(obj: Any, spec: dict[str, _Field], skip: tuple[str, ...] = ()) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, f in spec.items():
        if name in skip:
            continue
        value = getattr(obj, name)
        if f.kind == "quantity":
            out[name] = _si(value, f.dimension)
        elif f.kind == "number":
            out[name] = float(value)
        elif f.kind == "integer":
            out[name] = int(value)
        elif f.kind == "boolean":
            out[name] = bool(value)
        else:
            out[name] = str(value)
    return out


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
    default = case.sections[0].material
    out: dict[str, Any] = {
        "name": case.name,
        "description": case.description,
        "gravity": _si(case.gravity, "m/s^2"),
        "material": _leaves(default, _MATERIAL),
    }
    sections = []
    for s in case.sections:
        d = _leaves(s, _SECTION)
        if s.material != default:
            d["material"] = _leaves(s.material, _MATERIAL)
        sections.append(d)
    out["sections"] = sections
    out["borehole"] = _leaves(case.borehole, _BOREHOLE)
    if case.stabilizers:
        out["stabilizers"] = [_leaves(s, _STABILIZER) for s in case.stabilizers]
    out["fluid"] = _leaves(case.fluid, _FLUID, skip=("flow_rate",))
    out["bit_rock"] = _leaves(case.bit_rock, _BIT_ROCK)
    out["contact"] = _leaves(case.contact, _CONTACT)
    out["damping"] = _leaves(case.damping, _DAMPING)
    out["operating_point"] = _leaves(case.operating_point, _OPERATING_POINT)
    out["hook_load"] = _leaves(case.hook_load, _HOOK_LOAD)
    out["basis"] = {f.name: int(getattr(case.basis, f.name)) for f in dataclasses.fields(Basis)}
    if case.excitation != Excitation():
        out["excitation"] = _leaves(case.excitation, _EXCITATION)
    if case.model != ModelOptions():
        out["model"] = _leaves(case.model, _MODEL)
    return out


def _toml_key(key: str) -> str:
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return _toml_string(key)


def _toml_string(text: str) -> str:
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f"}
    escapes["\r"] = "\\r"
    out = []
    for c in text:
        if c in escapes:
            out.append(escapes[c])
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04X}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in value.items())
        return "{" + items + "}" if items else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} to TOML")


def _is_array_of_tables(value: Any) -> bool:
    return (
        isinstance(value, (list, tuple))
        and len(value) > 0
        and all(isinstance(v, Mapping) for v in value)
    )


def _emit(lines: list[str], table: Mapping[str, Any], prefix: tuple[str, ...]) -> None:
    for key, value in table.items():
        if not isinstance(value, Mapping) and not _is_array_of_tables(value):
            lines.append(f"{_toml_key(str(key))} = {_toml_value(value)}")
    for key, value in table.items():
        name = ".".join(_toml_key(str(k)) for k in (*prefix, key))
        if isinstance(value, Mapping):
            lines.extend(["", f"[{name}]"])
            _emit(lines, value, (*prefix, key))
        elif _is_array_of_tables(value):
            for item in value:
                lines.extend(["", f"[[{name}]]"])
                _emit(lines, item, (*prefix, key))


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a mapping as a TOML document (tables, arrays of tables, scalars, inline lists).

    Parameters
    ----------
    data : mapping
        Keys are strings; values are str, int, float, bool, lists or nested mappings.

    Returns
    -------
    str
        The TOML text; floats are written with ``repr`` so they read back exactly.
    """
    lines: list[str] = []
    _emit(lines, data, ())
    return "\n".join(lines).lstrip("\n") + "\n"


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
        "# All quantities are in SI units; see drillopt/cases/ritto2009.toml for the meaning.\n"
    )
    path.write_text(header + dumps_toml(case_to_dict(case)), encoding="utf-8")
    return path
