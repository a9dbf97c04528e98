"""docs/equations.md: one symbol per meaning, one pattern of subscripts."""

import re
from pathlib import Path

DOCS = Path(__file__).parents[1] / "docs" / "equations.md"


def test_one_symbol_per_meaning():
    text = DOCS.read_text()
    # t is time only: the take-up node is k, the carriage mass M_c
    assert not re.search(r"[xqwm]_\{t[+-]?1?\}", text) and "M_{t}" not in text
    assert "take-up node k" in text and "M_{c}" in text
    # D is the dissipation only: d/dt in the tension-strain laws is ∂_t
    for line in text.splitlines():
        if line.startswith("Tension–strain law"):
            assert r"\partial_t" in line and not re.search(r"\bD\b", line), line
    # J is the creep function only: the drive inertia is I_d
    assert "J}{R^{2}}" not in text and "I_{d}}{R^{2}}" in text
    # the kinetic energy is E_k, not T (the tension)
    assert "∂E_k/∂ẋ" in text and "∂T/∂ẋ" not in text


def test_subscripts_follow_one_pattern():
    text = DOCS.read_text()
    # a parameter's number and the element index are both subscripts: K_{1,i}, \eta_{2,0}
    for raw in ("eta1", "eta2", "K1_{", "K2_{", "EA1_{", "EA2_{", "q_{dot}", "q_1_{", "q_{1 dot}"):
        assert raw not in text, raw
    assert r"K_{1,i}" in text and r"\eta_{1,i}" in text and r"\dot{q}" in text
