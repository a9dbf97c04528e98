"""Generated kernels: deterministic and checked for staleness (agreement with lambdify:
tests/test_properties.py)."""

import re

import numpy as np
import pytest
import sympy as sp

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


def _fractional_powers(code: str) -> list[str]:
    """The exponents in code that numba compiles into libm's pow: all but positive integers and
    the -1.0 of a reciprocal."""
    found = re.findall(r"\*\*\s*(\([^()]*\)|[0-9.]+)", code)
    return [x for x in found if not (x.isdigit() or x == "(-1.0)")]


def test_powers_print_as_products_with_sympys_values():
    """x**(p/2) prints without a fractional exponent (numba calls libm's pow for it) and with
    sympy's value, as a factor, a denominator, a base and a term; other powers print as sympy's
    own printer prints them (negative ones keep pow's inf at 0)."""
    x, y = sp.symbols("x y", positive=True)
    half = sp.Rational(1, 2)
    cases = [x**(3 * half), y / x**(3 * half), x**(5 * half) - 1, (x + y)**(3 * half) * 2,
             sp.sqrt(x) * x**(7 * half), (x**(3 * half) + y)**(5 * half),
             -x**(3 * half) / (x + y)**(5 * half)]
    printer = codegen.KernelPrinter({"fully_qualified_modules": True})
    for e in cases:
        text = printer.doprint(e)
        assert _fractional_powers(text) == [], text
        assert eval(text, {"numpy": np, "x": 1.7, "y": 0.3}) == pytest.approx(float(e.subs({x: 1.7, y: 0.3})),
                                                                            rel=1e-14)
    stock = codegen.NumPyPrinter({"fully_qualified_modules": True})
    for e in (x**2, 1 / x, x**-2, x**(-3 * half), sp.sqrt(x), x**sp.Rational(1, 3)):
        assert printer.doprint(e) == stock.doprint(e)


def test_generated_kernels_have_no_pow_call():
    """Every checked-in kernel module: no power that numba compiles into libm's pow."""
    for path in sorted(build.GENERATED.glob("*.py")):
        code = path.read_text().split('"""', 2)[-1]  # after the module docstring, which prints the energies
        assert _fractional_powers(code) == [], path.name


def test_a_user_law_lambdified_with_the_kernel_printer_keeps_lambdifys_namespace():
    """``load``'s fallback prints with KernelPrinter: functions outside numpy (Max, erf) still
    resolve, as with lambdify's own printer, and x**(3/2) has its value."""
    x = sp.symbols("x", positive=True)
    e = sp.Max(x, 1) * x**sp.Rational(3, 2) + sp.erf(x)
    ref = sp.lambdify([x], e, "numpy")
    fast = sp.lambdify([x], e, "numpy", printer=codegen.KernelPrinter(dict(kernels.LAMBDIFY)))
    for v in (0.5, 2.0):
        assert fast(v) == pytest.approx(ref(v), rel=1e-14)
