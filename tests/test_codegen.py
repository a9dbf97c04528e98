"""Generated kernels: deterministic and checked for staleness (agreement with lambdify:
tests/test_properties.py)."""

import pytest

from derive import build, codegen, kernels
from experiments.cli import main
from rheology import LAWS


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
    """An edited law source (new source digest) with new energies: the generated module is stale."""
    law = LAWS["voigt"]
    monkeypatch.setattr(kernels, "source_hash", lambda law: "edited")
    monkeypatch.setattr(kernels, "energy_hash", lambda law: "not-the-hash")
    with pytest.warns(UserWarning, match="stale"):
        k = kernels.load(law)
    assert k.source == "lambdify"


def test_edited_source_with_the_same_energies_is_current(monkeypatch):
    monkeypatch.setattr(kernels, "source_hash", lambda law: "edited")
    assert kernels.load(LAWS["voigt"]).source == "generated"


def test_current_generated_kernels_load_without_sympy():
    import subprocess
    import sys

    code = ("import sys; from derive.kernels import load; from rheology import Voigt; "
            "assert load(Voigt).source == 'generated'; assert 'sympy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_powers_print_as_products_with_sympys_values():
    """x**(-k) and x**(p/2) print without a float or fractional exponent (numba calls libm's pow
    for those), and the printed text has sympy's value; other powers print as sympy prints them."""
    import re

    import numpy as np
    import sympy as sp

    x, y = sp.symbols("x y", positive=True)
    half = sp.Rational(1, 2)
    cases = [x**-2, x**-3, y / x**(3 * half), x**(5 * half), x**(-5 * half), (x + y)**(3 * half) * 2,
             (x * y)**-2, x**(7 * half) - 1 / (x + y)**4]
    printer = codegen.KernelPrinter({"fully_qualified_modules": True})
    at = {x: 1.7, y: 0.3}
    for e in cases:
        text = printer.doprint(e)
        assert not re.search(r"\*\*\(?-?[0-9]*[./]", text), text
        assert eval(text, {"numpy": np, "x": 1.7, "y": 0.3}) == pytest.approx(float(e.subs(at)), rel=1e-14)
    for e in (x**2, 1 / x, sp.sqrt(x), x**sp.Rational(1, 3)):
        assert printer.doprint(e) == codegen.NumPyPrinter({"fully_qualified_modules": True}).doprint(e)


def test_generated_kernels_have_no_pow_call():
    """Every checked-in kernel module: no power with a float or fractional exponent but the
    x**(-1.0) that LLVM makes a division."""
    import re

    for path in sorted(build.GENERATED.glob("*.py")):
        code = "\n".join(ln for ln in path.read_text().splitlines() if not ln.lstrip().startswith("#"))
        code = code.split('"""', 2)[-1]  # after the module docstring, which prints the energies
        assert re.findall(r"\*\*\((?!-1\.0\))[^)]*[./]", code) == [], path.name
