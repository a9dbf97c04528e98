"""The fixed-step methods compiled for any element law: its kernels assembled in the stage solve.

``ElementForm`` describes a system M·a = F whose internal force is Eᵀ·f(E·x + ε0, E·v), with a
constant strain operator E and per-element kernels f (forces), ∂f/∂ε and ∂f/∂ε̇ (tangents) that
numba can compile (the generated ones of ``derive.generated``, or a law's lambdified ones),
plus the node terms of ``compiled.LinearForm`` (loads, friction with its speed
curves, a source term).  The loop is the compiled loop's, with the stage solved by Newton on
the assembled band and the same kept-factor rule as the reference: the factors are refreshed
from the current tangents when a correction shrinks by less than ``REFRESH`` or they are
``Newton.KEEP`` steps old, and Newton stops before a correction within the tolerance.  A law with
constant tangents assembles them once; its factors then change only with the node terms, and
after a correction only the friction is evaluated again.  A law's internal coordinates are
condensed out of the solve (``condense``), so that the band is the nodes' (``layout``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sps

from beltlab.integrators import banded, condense, elements_loop, first_class, layout
from beltlab.integrators.base import Integrator, State
from beltlab.integrators.inputs import ChunkInputs
from beltlab.integrators.terms import NodeTerms, chunk_start, chunk_state, curve_tables, source_terms


@dataclass(frozen=True, kw_only=True)
class ElementForm(NodeTerms):
    """M·a = external + g(t) - Eᵀ·f(E·x + ε0, E·v) - (r(t) + c(|v|))·tanh(v/v_eps) + source.

    ``kernels`` are (forces, stiffness, damping) with the arguments
    (ε_0, ε̇_0, ε_1.., ε̇_1.., length, *params); forces returns ``size`` values, the tangents
    size² (row-major).  E has ``size`` rows per element.  The node terms are those of
    ``compiled.LinearForm``.
    """

    mass: np.ndarray
    external: np.ndarray
    E: sps.csr_matrix
    eps0: np.ndarray
    size: int
    length: float
    params: np.ndarray
    kernels: tuple[Callable, Callable, Callable]
    constant_tangents: bool


_ELEMENTS: dict = {}  # compiled loops, by kernels and sizes


def _law_lines(size: int, n_params: int, width: int, wn: int, tangent: bool) -> list[str]:
    """The lines that stand for ``elements_loop._FORCES`` in ``_residual`` (the element's forces
    as a tuple ``fe``) or, with ``tangent``, for ``_TANGENT`` in ``_assemble`` (``kt``: the
    size² entries of ∂f/∂ε + cv·∂f/∂ε̇), from the iterate (y, w), its strains summed in
    registers.  Written into the loops, not called: an inlined function that takes arrays
    costs their reference counts per element (prony's residual 2.5× slower), and arrays for
    the forces cost reloads, since every store to the residual might alias them for LLVM.
    With internal coordinates (``width > wn``) E is ``layout.split``: the first coordinate from
    the nodes, coordinate j >= 1 internal slot j - 1 (``condense._inner``)."""
    lines = [f"i{c} = edofs[e, {c}]" for c in range(wn)]
    rows = 1 if width > wn else size
    for j in range(rows):
        lines += [f"s{j} = eps0[e, {j}]", f"u{j} = 0.0"]
        for c in range(wn):
            lines += [f"if i{c} >= 0:", f"    s{j} += eloc[kl, {j}, {c}] * y[i{c}]",
                      f"    u{j} += eloc[kl, {j}, {c}] * w[i{c}]"]
    if rows < size:
        lines.append(f"q = nn + e * {size - 1}")
        for j in range(1, size):
            lines += [f"s{j} = eps0[e, {j}] + y[q + {j - 1}]", f"u{j} = w[q + {j - 1}]"]
    args = ", ".join(["s0", "u0", *(f"s{j}" for j in range(1, size)), *(f"u{j}" for j in range(1, size)), "l",
                      *(f"params[{j}]" for j in range(n_params))])
    # (float: a kernel may return a literal 0, and the tuples are indexed in loops)
    if not tangent:
        return [*lines, f"t = _f({args})", "fe = (" + "".join(f"float(t[{j}]), " for j in range(size)) + ")"]
    return [*lines, f"tk = _k({args})", f"tc = _c({args})",
            "kt = (" + "".join(f"float(tk[{j}]) + cv * float(tc[{j}]), " for j in range(size * size)) + ")"]


def loop_parts_source(size: int, n_params: int, width: int, wn: int, jit: str) -> str:
    """The source of the loop functions (``LAW_PARTS``, each compiled by ``jit``) for a law's
    element of ``size`` coordinates over ``width`` DOFs, the first ``wn`` of nodes: its forces
    written into the residual and its tangent into the assembly (``_law_lines``), and the
    condensed solve (``SOLVE_PARTS``, inlined as in ``condense``) with its sweeps written out
    (``condense.sweep_lines``)."""
    import inspect

    marks = {elements_loop._FORCES: _law_lines(size, n_params, width, wn, False),
             elements_loop._TANGENT: _law_lines(size, n_params, width, wn, True),
             condense._ELIMINATE: condense.sweep_lines(width - wn, wn, False),
             condense._RECOVER: condense.sweep_lines(width - wn, wn, True)}
    out, left = [], set(marks)
    for name in (*SOLVE_PARTS, *LAW_PARTS):
        fn = getattr(elements_loop, name)
        text = inspect.getsource(getattr(fn, "py_func", fn))
        for mark, lines in marks.items():
            head, found, tail = text.partition(mark + "\n")
            if found:
                left.discard(mark)
                indent = head[head.rindex("\n") + 1:]
                text = head[: len(head) - len(indent)] + "".join(f"{indent}{line}\n" for line in lines) + tail
        out.append(text if name in SOLVE_PARTS else f"{text}\n{name} = {jit}({name})\n")
    if left:  # (a template edited so that a marker no longer matches would keep its stand-in call)
        raise RuntimeError(f"loop text: marker lines not found: {sorted(left)}")
    return "\n".join(out)


# Approximate functions (x**1.5 as x·√x, 1/x for x**-1.0 in the printed kernels), reciprocals and
# fused multiply-adds: a few ulps, 1.1-1.6× on voigt-sag.  No assumptions about NaN or infinity,
# so a non-finite state is still caught.
FASTMATH = ("afn", "arcp", "contract")  # written out in this order: the loop text stays the same
# (The helpers the loops share are compiled with fastmath=False, said explicitly: numba's option
# inheritance would otherwise compile one with these flags when a law's loop calls it first, and
# the linear loop would then run that build in the same process: its chunks no longer repeat
# the same bits, as tests/test_compiled_paths.py's chunk test found after a law's loop had run.)
HELPERS = ("np", "REFRESH", "_bound", "bound_proved", "condense_element", "correct",
           "correct_rows", "cproved", "add_source_forces", "first_bad", "inner_index", "largest_abs",
           "not_finite",
           "predict", "rank_one", "_friction", "within_tol", "undo", "update_row",
           "within_proved", "banded")
LAW_PARTS = ("_assemble", "_residual", "_advance_elements")  # copied into each law's loop
SOLVE_PARTS = ("csolve", "csolve_kept", "csolve_saving", "crefactor")  # and these, from condense


def _importable(kernels) -> str | None:
    """The module the kernels come from when it is a real, importable one (the generated
    modules of ``derive.generated``); None for lambdified kernels."""
    import importlib

    mod = getattr(kernels[0], "__module__", None)
    try:
        m = importlib.import_module(mod) if mod else None
    except ImportError:
        return None
    if m is None or not getattr(m, "__file__", None) \
            or any(getattr(m, k.__name__, None) is not k for k in kernels):
        return None
    return mod


def _kernel_lines(kernels) -> tuple[list[str], list] | None:
    """Lines that define the kernels as ``_kf``, ``_kk``, ``_kc`` in a loop module, and the
    files they come from: an import from their module (the generated ones), or their own
    source with the numpy names they use (lambdified ones: a user's law); None when a
    kernel's source or one of its globals cannot be written out."""
    import builtins
    import importlib
    import inspect
    from pathlib import Path

    names = ("_kf", "_kk", "_kc")
    module = _importable(kernels)
    if module is not None:
        return ([f"from {module} import " + ", ".join(f"{k.__name__} as {a}" for k, a in zip(kernels, names,
                                                                                            strict=True))],
                [Path(importlib.import_module(module).__file__)])
    lines, imports = [], set()
    for k, alias in zip(kernels, names, strict=True):
        try:
            text = inspect.getsource(k)
        except (OSError, TypeError):
            return None
        for name in k.__code__.co_names:
            if name not in k.__globals__:
                if not hasattr(builtins, name) and not name.isidentifier():
                    return None
                continue  # a builtin, or an attribute name
            obj = k.__globals__[name]
            if obj is np:
                imports.add("import numpy" if name == "numpy" else f"import numpy as {name}")
            elif getattr(np, name, None) is obj:
                imports.add(f"from numpy import {name}")
            elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
                imports.add(f"{name} = {obj!r}")
            else:
                return None
        lines.append(text.replace(f"def {k.__name__}(", f"def {alias}(", 1))
    return sorted(imports) + [""] + lines, []


def loop_module_source(kernels, size: int, n_params: int, width: int, wn: int) -> str | None:
    """The text of a module holding ``_advance_elements`` for these kernels and an element of
    ``size`` coordinates over ``width`` DOFs, the first ``wn`` its nodes: the loop's own source
    with the law's element lines and sizes, so that numba can cache it in a file (None when the
    kernels cannot be written out).  Its header carries a digest of what it is made from (the
    kernels' module and these loops), so that a change anywhere gives a new file."""
    import hashlib
    from pathlib import Path

    found = _kernel_lines(kernels)
    if found is None:
        return None
    lines, files = found
    here = Path(__file__).resolve().parent
    sources = [*files, *(here / f for f in ("elements.py", "elements_loop.py", "terms.py", "passes.py",
                                            "banded.py", "condense.py"))]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    return "\n".join([
        f"# Generated by integrators.elements ({size} coordinates, {n_params} parameters, {width} DOFs, "
        f"{wn} of nodes); do not edit.",
        f"# sources digest: {digest}",
        "import numba",
        *lines,
        f"from beltlab.integrators.elements_loop import {', '.join(HELPERS)}",
        "",
        f"_SIZE, _WIDTH, _WN = {size}, {width}, {wn}",
        "_f, _k, _c = (numba.njit(inline='always')(k) for k in (_kf, _kk, _kc))",
        "",
        loop_parts_source(size, n_params, width, wn, f"numba.njit(cache=True, fastmath=set({FASTMATH!r}))")])


def cache_dir():
    """Where the loops of the laws are written: $BELTLAB_CACHE, else the user's cache
    (XDG), never the package."""
    import os
    from pathlib import Path

    root = os.environ.get("BELTLAB_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "beltlab")
    return Path(root) / "loops"


def _cached_loop(kernels, size: int, n_params: int, width: int, wn: int):
    """The file-backed loop (numba's cache beside it), or None when the kernels cannot be
    written out or the cache is not writable."""
    import hashlib
    import importlib.util
    import os
    import tempfile

    text = loop_module_source(kernels, size, n_params, width, wn)
    if text is None:
        return None
    module = _importable(kernels) or "lambdified"
    name = f"loop_{module.replace('.', '_')}_{hashlib.sha256(text.encode()).hexdigest()[:16]}"
    try:
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.py"
        if not path.exists() or path.read_text() != text:
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)  # atomic: another process may be writing the same file
    except OSError:
        return None
    import sys

    if name not in sys.modules:  # by its own name: numba's cache finds the module again by it
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except Exception:  # noqa: BLE001  (numba cannot cache there, say): compile in memory
            del sys.modules[name]
            return None
    return sys.modules[name]._advance_elements


def element_loop(kernels, size: int, n_params: int, width: int, wn: int):
    """``_advance_elements`` compiled for one law over elements of ``width`` DOFs (the first
    ``wn`` of nodes, the others condensed), its element lines and sizes written into its text so
    that numba inlines the kernels and unrolls the loops over an element (a compiled function
    passed as an argument would cost a call of about 100 ns per element).  The loop is a module
    in the user cache, which numba caches: it imports generated kernels from their module and
    carries a user law's lambdified ones as source; kernels that cannot be written out compile in
    memory, once per process."""
    key = ("loop", *kernels, size, n_params, width, wn)
    if key not in _ELEMENTS:
        loop = _cached_loop(kernels, size, n_params, width, wn)
        if loop is None:
            # the kernels inlined: no call per element
            scope = {**vars(elements_loop), **{k: numba.njit(inline="always")(f) for k, f in
                                               zip(("_f", "_k", "_c"), kernels, strict=True)},
                     "_SIZE": size, "_WIDTH": width, "_WN": wn}
            jit = f"numba.njit(fastmath=set({FASTMATH!r}))"
            exec(loop_parts_source(size, n_params, width, wn, jit), scope)
            loop = scope["_advance_elements"]
        _ELEMENTS[key] = loop
    return _ELEMENTS[key]


class CompiledElements:
    """Runs ``stepper``'s method on an ``ElementForm`` in compiled chunks (see ``Compiled``)."""

    def __init__(self, stepper: Integrator, form: ElementForm):
        self.stepper, self.form, self.run = stepper, form, None
        self.inputs = ChunkInputs(self)
        tab = stepper.table()
        self.table = np.array(tab, dtype=float)
        free, f = stepper.free, form
        lay = layout.layout(f, free, stepper.fixed)
        p, nn, nb, wn = self.perm, self.nn, self.nb, self.wn = lay.perm, lay.nn, lay.nb, lay.wn
        self.lo, self.hi = lay.lo, lay.hi
        n_el, width = lay.edofs.shape
        m = width - wn
        # (the condensed DOFs' numbers follow from the element's: only its nodes' are read)
        self.edofs, self.eloc, self.eid = np.ascontiguousarray(lay.edofs[:, :wn]), lay.eloc, lay.eid
        where = np.empty_like(p)
        where[p] = np.arange(len(p))
        # constant tangents: identical elements share their condensed blocks (condense)
        self.bid = self.eid if f.constant_tangents else np.arange(n_el, dtype=np.int64)
        k = int(self.bid.max()) + 1 if n_el else 0
        self.inv, self.G, self.cpl = np.zeros((k, m, m)), np.zeros((k, wn, m)), np.zeros((k, m, wn))
        self.eps0 = np.ascontiguousarray(np.asarray(f.eps0, dtype=float).reshape(n_el, f.size))
        self.mass, self.external, self.load, self.friction = (
            np.ascontiguousarray(np.asarray(a, dtype=float)[p])
            for a in (f.mass, f.external, f.load, f.friction))
        self.varying = where[np.asarray(f.varying_dofs, dtype=np.int64)]
        self.curve = curve_tables(nb, f, p)
        self.source = source_terms(nb, f.source, where)
        self.loop = element_loop(f.kernels, f.size, len(f.params), width, wn)
        self.params = np.ascontiguousarray(f.params, dtype=float)
        bands = self.lo + self.hi + 1
        self.jb = np.zeros((nn, bands))  # the assembled (condensed) tangent, kept for constant tangents
        self.kept, self.flags, self.z = np.zeros((nn, bands)), np.zeros(3, dtype=np.int64), np.zeros(nb)
        self.kslope = np.zeros(nb)  # the friction's tangent in the kept factors
        self.nu0, self.nu0n = layout.constant_bound(f, self.table[1], self.table[2], lay)
        # bounds ||(kept tangent)⁻¹||∞ (terms._kept_bound; 0: not known), condense._cbound's, and
        # the first over the nodes' columns (elements_loop._bound)
        self.bound = np.zeros(8)

    def solver_state(self) -> dict[str, np.ndarray]:
        return {"compiled_kept": self.kept, "compiled_flags": self.flags, "compiled_z": self.z,
                "compiled_jb": self.jb, "compiled_bound": self.bound[[0, 7]],
                "compiled_cbound": self.bound[1:7], "compiled_inv": self.inv,
                "compiled_G": self.G, "compiled_cpl": self.cpl, "compiled_kslope": self.kslope,
                "compiled_bid": self.bid, **banded.FACTORS}

    def restore_solver_state(self, saved) -> None:
        """The state of ``solver_state``; a checkpoint of another layout is left out (the tangent
        is then assembled and factorised afresh)."""
        arrays = {"compiled_kept": self.kept, "compiled_z": self.z, "compiled_jb": self.jb,
                  "compiled_kslope": self.kslope}
        blocks = {k: a for k, a in (("compiled_inv", self.inv), ("compiled_G", self.G),
                                    ("compiled_cpl", self.cpl)) if a.size}
        got = {k: saved[k] if k in saved and saved[k].shape == a.shape else None for k, a in arrays.items()}
        got |= {k: _saved_blocks(saved, k, a, self.bid) for k, a in blocks.items()}
        if any(v is None for v in got.values()):
            return
        for k, v in got.items():
            (arrays | blocks)[k][:] = v
        flags = saved["compiled_flags"]
        self.flags[:], self.bound[:] = 0, 0.0
        self.flags[: len(flags)] = flags  # (older checkpoints: no age, the factors count as new)
        if "compiled_bound" in saved:  # (an older checkpoint's one bound is one over every column too)
            self.bound[[0, 7]] = saved["compiled_bound"][[0, -1]]
        if "compiled_cbound" in saved and len(saved["compiled_cbound"]) == 6:
            self.bound[1:7] = saved["compiled_cbound"]
        elif self.inv.size:  # an older checkpoint, without the condensed bound: factorised afresh
            self.flags[0] = 0
        if not banded.factors_current(saved):
            self.flags[0] = 0

    def advance(self, s: State, steps: int) -> State:
        st, f, p = self.stepper, self.form, self.perm
        times, vg, vr, dpar, xp, vp, ap = self.inputs(s, steps)
        x, v, a = chunk_start(s, p)
        nt = st.newton  # the one Newton's tolerances
        args = (steps, (x, v, a), (self.table, st.dt), (self.mass, self.external),
                (self.load, self.varying, vg, vr), (self.friction, f.v_eps, *self.curve),
                (*self.source, dpar), (self.nb, xp, vp, ap),
                (self.edofs, self.eloc, self.eid, self.eps0, float(f.length), self.params,
                 bool(f.constant_tangents)),
                (self.jb, self.lo, self.hi, self.kept, self.flags, self.z, self.bound, self.nn, self.bid,
                 self.inv, self.G, self.cpl, self.nu0, self.nu0n, self.kslope),
                (nt.rtol, nt.atol, nt.max_iter, np.iinfo(np.int64).max if st.system.linear else nt.KEEP))
        if self.run is None:  # (the arguments' types are the same from chunk to chunk)
            self.run = first_class.entry(self.loop, args)
        status, where, iters, dof = self.run(*args)
        return chunk_state(self, s, steps, times, (x, v, a), status, where, iters, dof)


__all__ = ["CompiledElements", "ElementForm", "element_loop"]


def _saved_blocks(saved, key: str, a: np.ndarray, bid: np.ndarray):
    """saved[key] as the condensed blocks ``a`` (element e's is a[bid[e]]), or None."""
    if key not in saved:
        return None
    s = saved[key]
    if "compiled_bid" in saved:
        return s if np.array_equal(saved["compiled_bid"], bid) and s.shape == a.shape else None
    if len(s) == len(bid) != len(a):  # an older checkpoint: a block an element, equal within a pattern
        s = s[np.unique(bid, return_index=True)[1]]
    return s if s.shape == a.shape else None
