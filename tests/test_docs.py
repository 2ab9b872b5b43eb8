"""The documents the code cites are in the clone, and say what is cited.

Code cites ``docs/<page>.md`` (optionally ``§<heading>``) and the seed thesis
by section, appendix or table ("thesis §6.3", "Appendix D", "Table 2.2"):
docs/thesis.md must list each. Nothing cites a document outside the clone.
"""

from __future__ import annotations

import re
import subprocess

import pytest

from tests.conftest import REPO

DOCS = REPO / "docs"
PAGE = re.compile(r"docs/(\w+)\.md(?: §([^,;:)\n`\"]+))?")
THESIS = re.compile(r"§\d+(?:\.\d+)*|Appendix [A-H]\b|Table \d+\.\d+")
OUTSIDE = re.compile(r"reference/devices\.md|BENCHMARKS\.md|DESIGN\.md|STYLE\.md")


def sources() -> list[tuple[str, str]]:
    """(path, text) of every tracked file outside docs/ that holds prose or code."""
    names = subprocess.run(
        ["git", "ls-files", "*.py", "*.md", "*.toml", "*.h", "*.cpp", "Makefile"],
        cwd=REPO, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    return [
        (name, (REPO / name).read_text())
        for name in names
        if not name.startswith("docs/") and (REPO / name).is_file()
    ]


def headings(page: str) -> list[str]:
    text = (DOCS / f"{page}.md").read_text()
    return [m.group(1).strip() for m in re.finditer(r"^#+ (.+)$", text, flags=re.M)]


def test_every_cited_page_and_heading_is_there():
    cited = 0
    problems = []
    for name, text in sources():
        for m in PAGE.finditer(text):
            cited += 1
            page, heading = m.group(1), m.group(2)
            if not (DOCS / f"{page}.md").is_file():
                problems.append(f"{name}: docs/{page}.md does not exist")
            elif heading and not any(
                h.startswith(heading.strip().rstrip(".")) for h in headings(page)
            ):
                problems.append(f"{name}: docs/{page}.md has no §{heading.strip()}")
    assert cited >= 30
    assert problems == []


def test_every_thesis_section_the_code_cites_is_in_docs_thesis():
    listed = (DOCS / "thesis.md").read_text()
    problems = sorted(
        {
            f"{name}: {ref}"
            for name, text in sources()
            if not name.startswith("tests/")
            for line in text.splitlines()
            if re.search(r"thesis|seed|Appendix|Table", line)
            for ref in THESIS.findall(line)
            if ref not in listed
        }
    )
    assert problems == []


@pytest.mark.parametrize("name", ["devices", "benchmarks", "design", "thesis"])
def test_each_page_has_sections_to_cite(name):
    assert len(headings(name)) >= 5


def test_nothing_cites_a_document_outside_the_clone():
    found = [
        f"{name}: {m.group(0)}"
        for name, text in sources()
        if name != "tests/test_docs.py"
        for m in OUTSIDE.finditer(text)
    ]
    assert found == []
