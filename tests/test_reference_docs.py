"""The case-file and study-file reference pages are what their schemas generate (no drift)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from drillopt.io.caseschema import CASE_SCHEMA
from drillopt.io.schema import Field, Table, render_markdown
from drillopt.optim.studyschema import STUDY_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "gen_reference.py"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


PAGES = _generator().pages()


@pytest.mark.parametrize("path", sorted(PAGES), ids=lambda p: p.name)
def test_committed_page_is_the_generated_one(path: Path) -> None:
    assert path.is_file(), f"{path.relative_to(ROOT)} is missing: run python docs/gen_reference.py"
    assert path.read_text(encoding="utf-8") == PAGES[path], (
        f"{path.relative_to(ROOT)} differs from its schema: run python docs/gen_reference.py "
        "and commit the result"
    )


def _tables(table: Table, path: str = ""):
    yield path, table
    for sub in table.tables:
        yield from _tables(sub, f"{path}.{sub.name}" if path else sub.name)


@pytest.mark.parametrize(
    ("schema", "name"), [(CASE_SCHEMA, "case-file.md"), (STUDY_SCHEMA, "study-file.md")]
)
def test_every_table_and_field_is_on_its_page(schema: Table, name: str) -> None:
    page = PAGES[ROOT / "docs" / "reference" / name]
    sections = {s.split("\n", 1)[0]: s for s in page.split("\n## ")[1:]}
    for path, table in _tables(schema):
        heading = f"`[[{path}]]`" if table.array else f"`[{path}]`" if path else "Top level"
        section = sections[heading]
        for key, f in table.fields.items():
            assert f.description, f"{path or 'top level'}.{key} has no description"
            (row,) = [line for line in section.splitlines() if line.startswith(f"| `{key}` |")]
            cells = [c.strip() for c in row.strip("|").split(" | ")]
            kind = f"list of {f.length} integers" if f.kind == "integers" else f.kind
            assert cells[1] == kind and cells[5] == ("yes" if f.required else "no"), row
            assert cells[6].startswith(f.description), row
    assert "```toml" in page  # the shipped example


def test_render_shows_kind_unit_default_bounds_choices() -> None:
    schema = Table(
        "",
        {"x": Field("quantity", "N", "5 kN", lower=0.0, description="a force")},
        tables=(
            Table(
                "t",
                {
                    "k": Field(
                        "text",
                        example="a",
                        choices=("a", "b"),
                        required=False,
                        default="a",
                        description="a choice",
                    ),
                    "f": Field("number", example="0.5", lower=0.0, upper=1.0, upper_open=False),
                },
                "A table.",
                required=False,
                rules=("k is 'a' when f = 1.",),
            ),
        ),
    )
    page = render_markdown(schema, "Title", "Intro.")
    assert page.startswith("# Title\n\nIntro.\n")
    assert '| `x` | quantity | `N` | - | `> 0 N` | yes | a force; for example `"5 kN"` |' in page
    assert '| `k` | text | - | `"a"` | `"a"`, `"b"` | no | a choice; for example `"a"` |' in page
    assert "| `f` | number | - | - | `]0, 1]` | yes | for example `0.5` |" in page
    assert "## `[t]`\n\nA table.\n\nA table; optional." in page
    assert "- k is 'a' when f = 1." in page
