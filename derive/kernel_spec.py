"""What a law's generated module holds, and the digest of the sources it follows from.

Apart from ``derive.kernels`` so that the printer (``derive.codegen``) and the loader can both
use it without importing each other.
"""

from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

from beltlab.rheology import Law
from beltlab.rheology import law as _law_module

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
