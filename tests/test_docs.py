"""The documentation: it builds in strict mode, and what the package cites of it exists.

Users have the repository's ``docs/`` and nothing else: a docstring, message or help text that
sends them to a file outside it, or to a section the model page does not have, is a defect.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: what the package, the README, the studies and the benchmarks may not cite
OUTSIDE = re.compile(r"MODEL\.md|OPTIMIZATION\.md|\.\./shared|/work/shared")
CITED = re.compile(r"docs/([\w/-]+\.md)(?: sections? (\d+)(?:\s*-\s*(\d+))?)?")


def _sources() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "pyproject.toml"]
    for folder in ("drillopt", "studies", "benchmarks"):
        files += [p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".toml", ".md")]
    return files


def test_mkdocs_builds_in_strict_mode(tmp_path):
    # mkdocs, mkdocstrings and pymdown-extensions come with the test extra: a missing one fails
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    api = (tmp_path / "site" / "reference" / "api" / "index.html").read_text()
    # the API page is rendered from the docstrings, not an empty shell
    for name in ("simulate", "montecarlo", "optimize", "MonteCarloResult", "DynamicsOptions"):
        assert name in api


def test_nothing_cites_a_file_outside_the_repository():
    offenders = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in _sources()
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not offenders, f"cite docs/ instead: {offenders[:10]}"


def test_cited_pages_and_model_sections_exist():
    model_sections = set(re.findall(r"^## (\d+)\. ", (DOCS / "model.md").read_text(), re.M))
    assert model_sections >= {str(k) for k in range(1, 10)}
    missing = []
    for p in _sources():
        for m in CITED.finditer(p.read_text()):
            page, first, last = m.groups()
            if not (DOCS / page).exists():
                missing.append(f"{p.relative_to(ROOT)}: docs/{page}")
            elif page == "model.md" and first:
                for k in range(int(first), int(last or first) + 1):
                    if str(k) not in model_sections:
                        missing.append(f"{p.relative_to(ROOT)}: docs/model.md section {k}")
    assert not missing, missing[:10]


def test_optimization_sections_cited_by_name_exist():
    headings = set(re.findall(r"^##+ (.+?)\s*$", (DOCS / "optimization.md").read_text(), re.M))
    cited = set()
    for p in _sources():
        # a citation may run over a line break of a comment, a docstring or implicitly
        # concatenated string literals
        text = re.sub(r"""(['"])\s*\n\s*\1""", "", p.read_text())
        text = re.sub(r"\s*\n\s*(?:#:?\s*)?", " ", text)
        cited |= set(re.findall(r'docs/optimization\.md[,;]? "([^"]+)"', text))
        cited |= set(re.findall(r"docs/optimization\.md[,;]? '([^']+)'", text))
    assert cited, "the package cites sections of docs/optimization.md by name"
    assert cited <= headings, sorted(cited - headings)
