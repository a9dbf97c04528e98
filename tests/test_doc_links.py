"""Every relative link of the README and of docs/*.md leads to a file or folder of the repository
(the README was split into pages: a link left pointing at the old place fails here)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_resolve(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code blocks hold no links
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    broken = [t for t in links if not re.match(r"[a-z]+://|#|mailto:", t)
              and not (page.parent / t.split("#")[0]).exists()]
    assert not broken, broken


def test_the_readme_stays_short():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150
