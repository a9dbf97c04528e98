"""The documentation site's promises that a test can hold: the README's Python example runs,
every subcommand has its reference page section, no help text narrates a measurement, and the
gallery has its executed examples (the site itself is built with warnings as errors by
``.ci/run``: ``sphinx-build -W -b html docs docs/_build/html``)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def subcommands():
    from beltlab.experiments.interface.cli import parser

    p = parser()
    action = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_the_readme_python_example_runs():
    import matplotlib

    matplotlib.use("Agg")
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) == 1
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102
    assert namespace["tight"].attrs["units"] == "N" and len(namespace["table"]) > 0


def test_every_subcommand_has_its_reference_section():
    text = (ROOT / "docs" / "reference" / "cli.md").read_text()
    missing = [name for name in subcommands() if f"## `beltlab {name}`" not in text]
    assert not missing and len(subcommands()) >= 10


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_no_help_text_narrates_a_measurement(name):
    """A help text says what a thing does, in which units; never when or on which machine it
    was timed."""
    text = subcommands()[name].format_help()
    for phrase in (r"\bVM\b", r"\brelease\b", r"\d\s*s on\b", r"\bmeasured in\b", r"\bthis machine\b"):
        assert not re.search(phrase, text), (name, phrase)


def test_the_gallery_has_eight_executed_examples_each_with_a_figure():
    pages = sorted((ROOT / "docs" / "gallery").glob("[0-9][0-9]-*.md"))
    index = (ROOT / "docs" / "gallery" / "index.md").read_text()
    assert len(pages) >= 8
    for page in pages:
        text = page.read_text()
        assert "file_format: mystnb" in text and "{code-cell} python" in text, page.name
        assert "plt.subplots" in text and "print(" in text, page.name  # its figure and its numbers
        assert page.stem in index, page.name


def test_the_figures_guide_runs(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "figures.md").read_text(), re.S)
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, "figures.md", "exec"), namespace)  # noqa: S102
    assert sorted(p.suffix for p in namespace["files"]).count(".pdf") == 4
    assert all(p.stat().st_size > 5_000 for p in namespace["files"])


def test_the_integrator_tables_are_the_schemes_textbook_coefficients():
    """The generated tables hold each scheme's published coefficients: HHT-α has
    γ = 1/2 − α and β = (1 − α)²/4 (Hilber, Hughes & Taylor 1977; α = −0.05 → 11/20, 441/1600),
    the average-acceleration Newmark rule β = 1/4, γ = 1/2 with ca = 4/Δt², and Wilson-θ
    a* = 6/(θΔt)²·d (θ = 1.4 → 150/(49·Δt²))."""
    text = (ROOT / "docs" / "reference" / "integrators.md").read_text()

    def entry(method, field):
        part = text.split(f"## `{method}`")[1].split("## ")[0]
        return re.search(rf"\| `{field}` \| `([^`]*)` \|", part).group(1)
    assert (entry("hht", "gamma"), entry("hht", "beta")) == ("11/20", "441/1600")
    newmark = (entry("newmark", "beta"), entry("newmark", "gamma"), entry("newmark", "ca"))
    assert newmark == ("1/4", "1/2", "4/Δt**2")
    assert entry("wilson", "ca") == "150/(49*Δt**2)"
