"""docs/architecture.md: every Python block runs, in order, in one namespace (each of its worked
examples asserts its own independent check)."""

import re
from pathlib import Path

DOC = Path(__file__).parents[1] / "docs" / "architecture.md"


def test_architecture_guide_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 5
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC), "exec"), namespace)  # noqa: S102
    assert {"Spring", "LinearMotor", "Counterweight", "Bossak"} <= set(namespace)
