"""Element kernels of a law: the generated module when it is current, else lambdify."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass

from beltlab.derive.kernel_spec import KERNELS, SCALAR, module_name, source_hash
from beltlab.derive.passes import compiled_passes
from beltlab.rheology import Law, energy_hash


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
    element_forces: Callable  # the element passes of ``derive.passes``, compiled by numba
    element_tangents: Callable

    @property
    def size(self) -> int:
        """Coordinates per element: the elongation and the internal coordinates."""
        return 1 + len(self.law.internal)


def lambdified(law: type[Law]) -> Kernels:
    """Kernels straight from sympy: the reference the generated code is checked against."""
    import sympy as sp

    from beltlab.derive.codegen import arguments, kernel_expressions
    from beltlab.derive.symbolic import element_equations

    eq = element_equations(law)
    args = arguments(law, eq)
    exprs = kernel_expressions(eq)
    funcs = {}
    for name, _ in KERNELS:
        e = exprs[name]
        funcs[name] = sp.lambdify(args, e[0] if name in SCALAR else e, "numpy")
    element_forces, element_tangents = compiled_passes(funcs["forces"], funcs["stiffness"], funcs["damping"],
                                                       len(exprs["forces"]), len(law.parameters))
    return Kernels(law, "lambdify", eq.linear, **funcs, element_forces=element_forces,
                   element_tangents=element_tangents)


def load(law: type[Law]) -> Kernels:
    """The generated kernels of ``law``; a law with no current generated module
    (a user's own, or one edited since `beltlab derive`) falls back to lambdify."""
    try:
        mod = importlib.import_module(f"beltlab.derive.generated.{module_name(law)}")
    except ImportError:
        mod = None
    # The source digest answers without sympy; after an edit the energies decide.
    if mod is not None and ((digest := source_hash(law)) is not None and getattr(mod, "SOURCE_HASH", None)
                            == digest or mod.ENERGY_HASH == energy_hash(law)):
        return Kernels(law, "generated", mod.LINEAR, *(getattr(mod, n) for n, _ in KERNELS),
                       mod.element_forces, mod.element_tangents)
    if mod is not None:
        warnings.warn(f"derive/generated/{module_name(law)}.py is stale; using lambdify "
                      "(run `beltlab derive`)", stacklevel=2)
    return lambdified(law)
