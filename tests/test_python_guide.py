"""docs/python.md: every Python block runs, in order, in one namespace."""

import re
from pathlib import Path

DOC = Path(__file__).parents[1] / "docs" / "python.md"


def test_python_guide_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the example writes its figure here
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) >= 4
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC), "exec"), namespace)  # noqa: S102
    assert (tmp_path / "two_laws.png").stat().st_size > 10_000
