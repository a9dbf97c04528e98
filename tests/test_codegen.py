"""Generated kernels: equal to lambdify of the same energies, deterministic, checked for staleness."""

import numpy as np
import pytest

from derive import build, codegen, kernels
from experiments.cli import main
from rheology import LAWS


@pytest.mark.parametrize("name", sorted(LAWS))
def test_generated_matches_lambdify(name):
    law = LAWS[name]
    gen, ref = kernels.load(law), kernels.lambdified(law)
    assert gen.source == "generated"
    rng = np.random.default_rng(1)
    n = 50
    args = [rng.normal(size=n), rng.normal(size=n) * 0.1,
            *(rng.uniform(0.01, 1, size=n) for _ in law.internal),  # > 0: the sag law's q is a length
            *(rng.normal(size=n) for _ in law.internal),
            rng.uniform(1, 50, size=n), *(rng.uniform(1e5, 1e9, size=n) for _ in law.parameters)]
    def values(result):
        parts = result if isinstance(result, tuple) else (result,)
        return np.array([np.broadcast_to(np.asarray(p, dtype=float), n) for p in parts])

    for field in ("forces", "stiffness", "damping", "potential", "power"):
        a, b = values(getattr(gen, field)(*args)), values(getattr(ref, field)(*args))
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


@pytest.mark.parametrize("name", sorted(LAWS))
def test_generation_is_deterministic(name):
    assert codegen.generate(LAWS[name]) == codegen.generate(LAWS[name])


def test_checked_in_code_is_current():
    assert build.stale() == []


def test_check_fails_after_an_edit(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(build, "GENERATED", tmp_path / "generated")
    monkeypatch.setattr(build, "DOCS", tmp_path / "docs" / "equations.md")
    (tmp_path / "generated").mkdir()
    assert main(["derive"]) == 0
    assert main(["derive", "--check"]) == 0
    target = tmp_path / "generated" / "voigt.py"
    target.write_text(target.read_text().replace("return", "return 2 *", 1))
    assert main(["derive", "--check"]) == 1
    assert "voigt.py" in capsys.readouterr().err
    assert main(["derive"]) == 0 and main(["derive", "--check"]) == 0


def test_stale_module_falls_back_to_lambdify(monkeypatch):
    law = LAWS["voigt"]
    monkeypatch.setattr(kernels, "energy_hash", lambda law: "not-the-hash")
    with pytest.warns(UserWarning, match="stale"):
        k = kernels.load(law)
    assert k.source == "lambdify"
