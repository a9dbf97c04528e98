"""Element kernels of a law: the generated module when it is current, else lambdify."""

from __future__ import annotations

import hashlib
import importlib
import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rheology import Law, energy_hash
from rheology import law as _law_module

KERNELS = (
    ("forces", "f = dU/d(delta, q) + dD/d(delta_dot, q_dot): (tension N, internal residuals...)."),
    ("stiffness", "df/d(delta, q), row-major."),
    ("damping", "df/d(delta_dot, q_dot), row-major."),
    ("potential", "Stored energy of the element, J."),
    ("power", "Power dissipated in the element, W."),
)


SCALAR = ("potential", "power")  # kernels returning one value; the rest return tuples


def module_name(law: type[Law]) -> str:
    return law.name.replace("-", "_")


def source_hash(law: type[Law]) -> str | None:
    """A digest, without sympy, of the sources a generated module follows from: the law's
    module, the law base, the derivation and the printer.  While it matches the module's, the
    module is current.  None when a source cannot be read (then the energies decide)."""
    here = Path(__file__).resolve().parent
    try:
        files = sorted({Path(inspect.getsourcefile(law)).resolve(), Path(_law_module.__file__).resolve(),
                        here / "symbolic.py", here / "codegen.py"})
        return hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()[:16]
    except (TypeError, OSError):
        return None


@dataclass(frozen=True)
class Kernels:
    law: type[Law]
    source: str  # "generated" or "lambdify"
    linear: bool
    forces: Callable
    stiffness: Callable
    damping: Callable
    potential: Callable
    power: Callable

    @property
    def size(self) -> int:
        """Coordinates per element: the elongation and the internal coordinates."""
        return 1 + len(self.law.internal)


def lambdified(law: type[Law]) -> Kernels:
    """Kernels straight from sympy: the reference the generated code is checked against."""
    import sympy as sp

    from derive.codegen import arguments, kernel_expressions
    from derive.symbolic import element_equations

    eq = element_equations(law)
    args = arguments(law, eq)
    exprs = kernel_expressions(eq)
    funcs = {}
    for name, _ in KERNELS:
        e = exprs[name]
        funcs[name] = sp.lambdify(args, e[0] if name in SCALAR else e, "numpy")
    return Kernels(law, "lambdify", eq.linear, **funcs)


def load(law: type[Law]) -> Kernels:
    """The generated kernels of ``law``; a law with no current generated module
    (a user's own, or one edited since `beltlab derive`) falls back to lambdify."""
    try:
        mod = importlib.import_module(f"derive.generated.{module_name(law)}")
    except ImportError:
        mod = None
    # The source digest answers without sympy; after an edit the energies decide.
    if mod is not None and ((digest := source_hash(law)) is not None and getattr(mod, "SOURCE_HASH", None)
                            == digest or mod.ENERGY_HASH == energy_hash(law)):
        return Kernels(law, "generated", mod.LINEAR, *(getattr(mod, n) for n, _ in KERNELS))
    if mod is not None:
        warnings.warn(f"derive/generated/{module_name(law)}.py is stale; using lambdify "
                      "(run `beltlab derive`)", stacklevel=2)
    return lambdified(law)
