"""docs/identify.md: every Python block runs, in order, in one namespace."""

import re
from pathlib import Path

DOC = Path(__file__).parents[1] / "docs" / "identify.md"


def test_identify_guide_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the example writes its record and figures here
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 3
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC), "exec"), namespace)  # noqa: S102
    assert namespace["ds"].attrs["best_law"] == "zener"
    assert (tmp_path / "identified" / "identify_fit.png").stat().st_size > 10_000
