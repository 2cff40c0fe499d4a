"""One schema for the input files: fields, tables, their checks and messages, TOML, reference pages.

The case files (:mod:`drillopt.io.caseschema`) and the study files
(:mod:`drillopt.optim.studyschema`) are declared with :class:`Field` (one value: kind, SI unit,
bounds, choices, required or not, default, example, description) and :class:`Table` (a TOML
table or array of tables, with its cross-field rules in words). A :class:`Checker` reads raw
TOML data against them, converts quantities to SI with :mod:`drillopt.io.units` and collects
every problem of a file as ``field.path: got VALUE, expected WHAT`` (a "did you mean" for
unknown keys and bad choices); its cross-field checks phrase their messages alike for every
file. Conventions: intervals ``]a, b[`` (open) and ``[a, b]`` (closed), bounds ``> a``,
``>= a``; the kinds of :data:`KINDS`. :func:`render_markdown` writes a reference page,
:func:`dumps_toml` writes TOML with tomli-w.
"""

from __future__ import annotations

import difflib
import json
import math
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

import tomli_w

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on python 3.10 only
    import tomli as tomllib


__all__ = [
    "ABSENT",
    "KINDS",
    "NON_NEGATIVE",
    "POSITIVE",
    "Checker",
    "Field",
    "SchemaError",
    "Table",
    "all_valid",
    "choice_problem",
    "dump_fields",
    "dumps_toml",
    "fmt",
    "loads_toml",
    "render_markdown",
    "show",
    "si",
    "suggestion",
]

#: The kinds of a field.
KINDS = ("quantity", "number", "integer", "integers", "boolean", "text")
#: Keyword arguments of a field that must be > 0, and of one that must be >= 0.
POSITIVE: dict[str, Any] = {"lower": 0.0, "lower_open": True}
NON_NEGATIVE: dict[str, Any] = {"lower": 0.0, "lower_open": False}


class SchemaError(ValueError):
    """An input file is invalid: ``problems`` lists every problem found (``field.path: got
    VALUE, expected WHAT``), ``source`` is where the data came from; ``subject`` names the file
    in the message ("invalid case ...")."""

    subject = "file"

    def __init__(self, problems: list[str], source: str = "<dict>") -> None:
        self.problems = list(problems)
        self.source = source
        n = len(self.problems)
        head = f"invalid {self.subject} {source} ({n} problem{'s' if n != 1 else ''}):"
        super().__init__("\n  ".join([head, *self.problems]))


class _Absent:
    """Marker of an optional field that is not given and has no default."""

    def __repr__(self) -> str:
        return "<absent>"


#: The value of an optional field that is absent and has no default.
ABSENT: Any = _Absent()


@dataclass(frozen=True, eq=False)
class Field:
    """One value of a file.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`: ``"quantity"`` (a string with a unit, read in ``dimension``),
        ``"number"``, ``"integer"``, ``"integers"`` (a list of ``length``), ``"boolean"``,
        ``"text"``.
    dimension : str
        The SI unit of a quantity (``"N"``, ``"m/s"``, ...), the unit of the value read.
    example : str
        A valid value as written in a file (without quotes).
    lower, upper : float or None
        Bounds (in ``dimension``), excluded if ``lower_open``, ``upper_open``.
    choices : tuple
        The allowed values of a text or integer field (empty: any).
    required : bool
        Whether the field must be given.
    default : object
        The raw value of an absent optional field; None: :data:`ABSENT` (the loader fills it).
    description : str
        What the field is, a noun phrase (reference pages, message of a missing field).
    noun : str
        What the value is in the message of a value out of bounds ("a bit force").
    note : str
        Appended to the messages of a value out of bounds or not among the choices.
    length : int
        Length of an ``"integers"`` list.
    plain_unit : str
        Unit of a plain number given to a quantity (``"rpm"``); empty: a unit is required.
    also : tuple of (str, str)
        Other accepted (dimension, example) of a quantity; the value read is then
        ``(magnitude, dimension)`` in the first dimension that fits.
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
    description: str = ""
    noun: str = ""
    note: str = ""
    length: int = 0
    plain_unit: str = ""
    also: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: got {self.kind!r}, expected one of {choices_text(KINDS)}")


@dataclass(frozen=True, eq=False)
class Table:
    """A TOML table (or array of tables, ``array``) of a file.

    ``name`` is its key in the parent ("" at the top level), ``fields`` and ``tables`` (its
    sub-tables) are in file order, ``rules`` are its cross-field rules in words; ``description``
    and ``rules`` are for the reference pages.
    """

    name: str
    fields: dict[str, Field] = field(default_factory=dict)
    description: str = ""
    required: bool = True
    array: bool = False
    tables: tuple[Table, ...] = ()
    rules: tuple[str, ...] = ()

    @property
    def keys(self) -> list[str]:
        """The known keys: the fields then the sub-tables."""
        return [*self.fields, *(t.name for t in self.tables)]

    def table(self, name: str) -> Table:
        """The sub-table called ``name``."""
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(f"table: got {name!r}, expected one of {', '.join(self.keys)}")


# -- Texts of the messages -------------------------------------------------------------------------


def show(value: Any) -> str:
    """``repr`` of a bad value, shortened for long tables."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def join(path: str, key: str) -> str:
    """``path.key`` (``key`` alone at the top level)."""
    return f"{path}.{key}" if path else key


def fmt(value: float) -> str:
    """A number in a message, 8 significant digits."""
    return f"{value:.8g}"


def all_valid(values: Mapping[str, Any]) -> bool:
    """Whether no value of a table read by :meth:`Checker.fields` is bad (None)."""
    return all(v is not None for v in values.values())


def suggestion(word: str, names: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the name closest to ``word``, or ``""``."""
    close = difflib.get_close_matches(str(word), [str(n) for n in names], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def choices_text(choices: Iterable[Any]) -> str:
    """``'a', 'b' or 'c'`` (strings quoted, numbers bare)."""
    shown = [repr(c) if isinstance(c, str) else str(c) for c in choices]
    return shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + f" or {shown[-1]}"


def choice_problem(path: str, value: Any, choices: tuple) -> str | None:
    """The problem of a value that must be one of ``choices``, or None if it is one.

    The one message of a bad choice, for files (:class:`Checker`) and for options built in
    code alike: ``path: got VALUE, expected one of 'a' or 'b'; did you mean 'a'?``.
    """
    if any(value == c and type(value) is type(c) for c in choices):
        return None
    names = [c for c in choices if isinstance(c, str)]
    hint = suggestion(value, names) if isinstance(value, str) else ""
    return f"{path}: got {show(value)}, expected one of {choices_text(choices)}{hint}"


def _interval(f: Field) -> str:
    """The bounds of a field without a noun: ``in ]0, 1[ N``, ``>= 1``, or ``""``."""
    unit = f" {f.dimension}" if f.kind == "quantity" and not f.also else ""
    if f.lower is not None and f.upper is not None:
        lo = "]" if f.lower_open else "["
        hi = "[" if f.upper_open else "]"
        return f"in {lo}{f.lower:g}, {f.upper:g}{hi}{unit}"
    parts = []
    if f.lower is not None:
        parts.append(f"{'>' if f.lower_open else '>='} {f.lower:g}{unit}")
    if f.upper is not None:
        parts.append(f"{'<' if f.upper_open else '<='} {f.upper:g}{unit}")
    return " and ".join(parts)


def _bound_text(f: Field) -> str:
    """What a value out of bounds should be: ``a value in ]0, 1[``, ``an integer >= 1``."""
    noun = f.noun or ("an integer" if f.kind in ("integer", "integers") else "a value")
    return noun + _spaced(_interval(f))


def _in_bounds(f: Field, x: float) -> bool:
    if f.lower is not None and (x <= f.lower if f.lower_open else x < f.lower):
        return False
    return not (f.upper is not None and (x >= f.upper if f.upper_open else x > f.upper))


def _example(f: Field) -> str:
    return repr(f.example) if f.kind in ("quantity", "text") else f.example


def _what(f: Field) -> str:
    """What a field holds, for the message of a missing field."""
    from drillopt.io.units import describe_dimension  # pint: loaded when a file is read

    if f.kind == "quantity":
        holds = f"a quantity with {describe_dimension(f.dimension)}"
        holds += "".join(f" or with {describe_dimension(d)}" for d, _ in f.also)
        if f.plain_unit:
            holds = f"a plain number of {f.plain_unit} or {holds}"
    elif f.kind == "integers":
        holds = f"a list of {f.length} integers"
    elif f.kind == "text" and f.choices:
        holds = f"one of {choices_text(f.choices)}"
    else:
        holds = {"number": "a plain number", "boolean": "true or false"}.get(f.kind, "")
        holds = holds or ("an integer" if f.kind == "integer" else "a string")
    text = f"{holds}, for example {_example(f)}"
    return f"{f.description}, {text}" if f.description else text


# -- The checker -----------------------------------------------------------------------------------


class Checker:
    """Collects every problem of a file while its values are read."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, path: str, got: str, expected: str) -> None:
        """Record ``path: got GOT, expected EXPECTED``."""
        self.problems.append(f"{path}: got {got}, expected {expected}")

    def raise_if_any(self, error: type[SchemaError], source: str) -> None:
        """Raise ``error(problems, source)`` if any problem was recorded."""
        if self.problems:
            raise error(self.problems, source)

    # -- containers ------------------------------------------------------------------------

    def table(self, data: Any, path: str, known: Iterable[str]) -> Mapping[str, Any] | None:
        """``data`` if it is a table (None otherwise, reported); its unknown keys are reported."""
        known = list(known)
        if not isinstance(data, Mapping):
            where = f"[[{path.split('[')[0]}]] entry" if path.endswith("]") else f"[{path}]"
            self.add(path, show(data), f"a table ({where})")
            return None
        for key, value in data.items():
            if key in known:
                continue
            sub = join(path, str(key))
            if isinstance(value, Mapping):
                got = f"an unknown table [{sub}]"
            elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
                got = f"an unknown array of tables [[{sub}]]"
            else:
                got = f"an unknown field {str(key)!r} = {show(value)}"
            self.add(sub, got, f"one of {', '.join(known)}{suggestion(key, known)}")
        return data

    def array(self, data: Any, path: str) -> list[Any] | None:
        """``data`` as a list if it is an array (None otherwise, reported)."""
        if isinstance(data, Mapping) or not isinstance(data, (list, tuple)):
            self.add(path, show(data), f"an array of tables [[{path}]]")
            return None
        return list(data)

    def read(self, data: Any, path: str, table: Table) -> dict[str, Any] | None:
        """The fields of ``table`` read from ``data`` (None if ``data`` is not a table)."""
        checked = self.table(data, path, table.keys)
        return None if checked is None else self.fields(checked, path, table.fields)

    def fields(self, data: Mapping[str, Any], path: str, spec: Mapping[str, Field]) -> dict:
        """Read the fields of ``spec``: a bad or missing required value gives None, an absent
        optional one its default (or :data:`ABSENT`)."""
        out: dict[str, Any] = {}
        for name, f in spec.items():
            p = join(path, name)
            if name in data:
                out[name] = self.leaf(data[name], p, f)
            elif f.required:
                self.add(p, "nothing (missing field)", _what(f))
                out[name] = None
            elif f.default is None:
                out[name] = ABSENT
            else:
                out[name] = self.leaf(f.default, p, f)
        return out

    # -- leaves ----------------------------------------------------------------------------

    def leaf(self, raw: Any, path: str, f: Field) -> Any:
        """The value of one field in SI (None if bad, reported)."""
        if f.kind == "boolean" and not isinstance(raw, bool):
            self.add(path, show(raw), "true or false (no quotes)")
        elif f.kind == "text" and not isinstance(raw, str):
            want = f"one of {choices_text(f.choices)}" if f.choices else "for example "
            self.add(path, show(raw), f"a string, {want}{'' if f.choices else _example(f)}")
        elif f.kind in ("boolean", "text"):
            return self._choice(raw, path, f)
        elif f.kind == "integer":
            value = self._integer(raw, path, f)
            return None if value is None else self._choice(value, path, f)
        elif f.kind == "integers":
            if not isinstance(raw, (list, tuple)) or len(raw) != f.length:
                want = f"a list of {f.length} integers{_spaced(_interval(f))}{f.note}"
                self.add(path, show(raw), f"{want}, for example {f.example}")
                return None
            items = [self._integer(x, f"{path}[{i}]", f) for i, x in enumerate(raw)]
            return None if any(x is None for x in items) else tuple(items)
        elif f.kind == "number" and (isinstance(raw, bool) or not isinstance(raw, Real)):
            want = f"a plain number (no unit, no quotes), for example {f.example}"
            self.add(path, show(raw), want)
        elif f.kind == "number" and not math.isfinite(raw):
            self.add(path, show(raw), f"a finite number, for example {f.example}")
        elif f.kind == "number":
            return self._bounded(float(raw), raw, path, f)
        else:
            return self._quantity(raw, path, f)
        return None

    def _choice(self, value: Any, path: str, f: Field) -> Any:
        problem = choice_problem(path, value, f.choices) if f.choices else None
        if problem is not None:
            self.problems.append(problem + f.note)
            return None
        return value

    def _bounded(self, value: Any, raw: Any, path: str, f: Field) -> Any:
        if not _in_bounds(f, value):
            self.add(path, show(raw), _bound_text(f) + f.note)
            return None
        return value

    def _integer(self, raw: Any, path: str, f: Field) -> int | None:
        if isinstance(raw, bool) or not isinstance(raw, int):
            bounds = "" if f.choices else _spaced(_interval(f))
            want = f"an integer{bounds} (no quotes, no decimals), for example {f.example}"
            self.add(path, show(raw), want)
            return None
        return self._bounded(raw, raw, path, f)

    def _quantity(self, raw: Any, path: str, f: Field) -> Any:
        # pint's registry takes ~0.3 s: loaded when a file is read, not where only messages are
        from drillopt.io.units import UnitError, describe_dimension, parse_quantity

        text = raw
        if f.plain_unit and not isinstance(raw, bool):
            if isinstance(raw, Real):
                text = f"{raw!r} {f.plain_unit}"
            elif isinstance(raw, str) and _is_number(raw):
                text = f"{raw} {f.plain_unit}"
        try:
            value, dimension = parse_quantity(text, f.dimension, path, example=f.example), None
        except UnitError as exc:
            first = exc
            for dimension, example in f.also:
                try:
                    value = parse_quantity(raw, dimension, path, example=example)
                    break
                except UnitError:
                    continue
            else:
                others = "".join(
                    f"; or a quantity with {describe_dimension(d)}, for example {e!r}"
                    for d, e in f.also
                )
                self.problems.append(f"{first}{others}")
                return None
        if self._bounded(value, raw, path, f) is None:
            return None
        return (value, dimension or f.dimension) if f.also else value

    # -- cross-field checks ------------------------------------------------------------------

    def exactly_one(
        self,
        data: Mapping[str, Any],
        path: str,
        hints: Mapping[str, str],
        *,
        tables: bool = False,
    ) -> str | None:
        """The one key of ``hints`` given in ``data``; None (reported) if none or several are.

        ``hints`` maps each key to a short explanation ("for example '1.5 m/s'"); ``tables``
        says whether the keys are tables (written ``[path.key]``) or fields.
        """
        names = list(hints)
        given = [n for n in names if n in data]
        if len(given) == 1:
            return given[0]

        def label(n: str) -> str:
            return f"[{join(path, n)}]" if tables else join(path, n)

        expected = "exactly one of " + " and ".join(f"{label(n)} ({hints[n]})" for n in names)
        if not given:
            missing = "table" if tables else "field"
            self.add(join(path, names[0]), f"nothing (missing {missing})", expected)
        else:
            shown = [label(n) if tables else f"{n} = {show(data[n])}" for n in given]
            self.add(join(path, given[-1]), "both " + " and ".join(shown), expected)
        return None

    def below(
        self, path: str, raw: Any, value: Any, limit: Any, expected: str, unit: Callable = fmt
    ) -> bool:
        """Check ``value < limit``: True if it holds or either is unknown (None), else reported
        with ``expected`` ("a value < outer_diameter = {} m"), ``{}`` there is ``unit(limit)``."""
        if value is None or limit is None or value is ABSENT or value < limit:
            return True
        self.add(path, show(raw), expected.format(unit(limit)))
        return False

    def only_with(
        self, data: Mapping[str, Any], path: str, key: str, other: str, wanted: Any, actual: Any
    ) -> bool:
        """Check that ``key`` is given only when the field ``other`` is ``wanted``."""
        if key not in data or actual == wanted:
            return True
        self.add(
            join(path, key),
            show(data[key]),
            f"no {key}: {key} is only used by {other} = {wanted!r} "
            f"({join(path, other)} is {actual!r})",
        )
        return False


def _spaced(text: str) -> str:
    return f" {text}" if text else ""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# -- TOML ------------------------------------------------------------------------------------------


def loads_toml(text: str, source: str, error: type[SchemaError]) -> dict[str, Any]:
    """Parse a TOML document; a syntax error raises ``error`` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error([f"file: got invalid TOML, expected a TOML document ({exc})"], source) from exc


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a mapping as a TOML document with tomli-w (floats with ``repr``: they read back
    exactly). Raises TypeError for a value TOML cannot hold (None, objects)."""
    return tomli_w.dumps(data)


def si(value: float, unit: str) -> str:
    """A quantity as written by the savers: ``"0.127 m"`` (``repr`` of the SI magnitude)."""
    return f"{float(value)!r} {unit}"


def dump_fields(obj: Any, spec: Mapping[str, Field], skip: Iterable[str] = ()) -> dict[str, Any]:
    """The attributes of ``obj`` named by ``spec`` as file values (quantities as SI strings)."""
    write: dict[str, Callable[[Any, Field], Any]] = {
        "quantity": lambda v, f: si(v, f.dimension),
        "number": lambda v, f: float(v),
        "integer": lambda v, f: int(v),
        "integers": lambda v, f: [int(x) for x in v],
        "boolean": lambda v, f: bool(v),
        "text": lambda v, f: str(v),
    }
    return {n: write[f.kind](getattr(obj, n), f) for n, f in spec.items() if n not in skip}


# -- Reference pages -------------------------------------------------------------------------------


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _raw_text(value: Any) -> str:
    """A raw file value as written in TOML, for the reference pages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_raw_text(v) for v in value) + "]"
    return repr(value)


def _field_row(name: str, f: Field) -> str:
    unit = " or ".join(f"`{d}`" for d in (f.dimension, *(d for d, _ in f.also)))
    unit += f" (a plain number: {f.plain_unit})" if f.plain_unit else ""
    default = "see description" if f.default is None else f"`{_raw_text(f.default)}`"
    limits = [", ".join(f"`{_raw_text(c)}`" for c in f.choices)] if f.choices else []
    limits += [f"`{_interval(f).removeprefix('in ')}`"] if _interval(f) else []
    example = _raw_text(f.example) if f.kind in ("quantity", "text") else f.example
    cells = [
        f"`{name}`",
        f"list of {f.length} integers" if f.kind == "integers" else f.kind,
        unit if f.kind == "quantity" else "-",
        "-" if f.required else default,
        "; ".join(limits) or "-",
        "yes" if f.required else "no",
        "; ".join([*([f.description] if f.description else []), f"for example `{example}`"]),
    ]
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _table_section(t: Table, path: str, lines: list[str]) -> None:
    head = f"[[{path}]]" if t.array else f"[{path}]"
    lines += ["", f"## `{head}`" if path else "## Top level", ""]
    if t.description:
        lines += [t.description, ""]
    kind = "An array of tables, one entry per item" if t.array else "A table"
    lines += [f"{kind}; {'required' if t.required else 'optional'}." if path else "", ""]
    if t.fields:
        lines += [
            "| Field | Kind | Unit (SI) | Default | Bounds or choices | Required | Description |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [_field_row(name, f) for name, f in t.fields.items()]
        lines.append("")
    if t.rules:
        lines += ["Rules:", ""] + [f"- {rule}" for rule in t.rules] + [""]
    for sub in t.tables:
        _table_section(sub, join(path, sub.name), lines)


def render_markdown(schema: Table, title: str, intro: str) -> str:
    """A schema (its top level) as a Markdown reference page: ``title``, the Markdown text
    ``intro`` (what the file is, an example), then every table with its fields (name, kind, SI
    unit, default, bounds or choices, whether required, description) and its rules."""
    lines = [f"# {title}", "", intro.strip(), ""]
    _table_section(schema, "", lines)
    text = "\n".join(lines)
    while "\n\n\n" in text:
        text = text.replace("\n\n\n", "\n\n")
    return text.strip() + "\n"
