"""The ``[[uncertain]]`` tables of a case file, kept as written (docs/uncertainty.md section 6).

Their laws and units depend on the parameter each names and are read by a later stage
(:func:`drillopt.uq.inputs.case_inputs`); here the tables are only checked for their shape and
frozen into (key, value) tuples, so that a case stays a hashable, comparable value.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from drillopt.io.schema import Checker, show


def frozen(value: Any) -> Any:
    """A TOML value with its lists turned into tuples (recursively)."""
    return tuple(frozen(v) for v in value) if isinstance(value, list) else value


def thawed(value: Any) -> Any:
    """The inverse of :func:`frozen`: tuples back into lists."""
    return [thawed(v) for v in value] if isinstance(value, tuple) else value


def uncertain_tables(ck: Checker, raw: Any) -> tuple[tuple[tuple[str, Any], ...], ...]:
    """The ``[[uncertain]]`` tables as (key, value) tuples: a list of tables with a text
    ``parameter`` each (the rest is checked where the laws are built); problems go to ``ck``."""
    if not isinstance(raw, list):
        ck.add("uncertain", show(raw), "an array of tables [[uncertain]]")
        return ()
    out = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, Mapping) or not isinstance(entry.get("parameter"), str):
            ck.add(
                f"uncertain[{i}]",
                show(entry),
                "a table with a parameter name and what is known of it (docs/uncertainty.md)",
            )
            continue
        out.append(tuple((str(k), frozen(v)) for k, v in entry.items()))
    return tuple(out)


def uncertain_entries(tables: tuple[tuple[tuple[str, Any], ...], ...]) -> list[dict[str, Any]]:
    """The tables as TOML-able mappings (:func:`uncertain_tables` inverted)."""
    return [{k: thawed(v) for k, v in table} for table in tables]


__all__ = ["frozen", "thawed", "uncertain_entries", "uncertain_tables"]
