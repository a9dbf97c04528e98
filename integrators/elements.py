"""The fixed-step methods compiled for any element law: its kernels assembled in the stage solve.

``ElementForm`` describes a system M·a = F whose internal force is Eᵀ·f(E·x + ε0, E·v), with a
constant strain operator E and per-element kernels f (forces), ∂f/∂ε and ∂f/∂ε̇ (tangents) that
numba can compile (the generated ones of ``derive.generated``, or a law's lambdified ones),
plus the node terms of ``compiled.LinearForm`` (loads, running resistance with its speed
curves, a drive force).  The loop is the compiled loop's, with the stage solved by Newton on
the assembled band and the same kept-factor rule as the reference: the factors are refreshed
from the current tangents only when a correction shrinks by less than ``REFRESH``.  A law with
constant tangents assembles them once; its factors then change only with the node terms.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.sparse as sps

from integrators import banded
from integrators.base import Integrator, IntegratorError, State, describe
from integrators.compiled import (KINDS, REFRESH, SATURATED, _curve, _first_bad, _refactor, _solve_kept,
                                  _source_force, _tanh, _update)


@dataclass(frozen=True)
class ElementForm:
    """M·a = external + g(t) - Eᵀ·f(E·x + ε0, E·v) - (r(t) + c(|v|))·tanh(v/v_eps) + drive.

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
    load: np.ndarray
    friction: np.ndarray
    v_eps: float = 1.0
    varying_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    varying: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None
    speeds: np.ndarray | None = None
    curves: np.ndarray | None = None
    drive: dict | None = None


_ELEMENTS: dict = {}  # compiled element evaluators, by kernels


def _elem_source(size: int, n_params: int) -> str:
    """The element evaluator of a law with ``size`` coordinates and ``n_params`` parameters,
    calling its kernels ``_f``, ``_k`` and ``_c`` (the arity is the law's: numba has no
    generic call)."""
    args = ", ".join(["e[0]", "r[0]", *(f"e[{j}]" for j in range(1, size)),
                      *(f"r[{j}]" for j in range(1, size)), "l", *(f"p[{j}]" for j in range(n_params))])
    lines = ["def _elem(e, r, l, p, fe, Ke, Ce, tangents):", f"    t = _f({args})"]
    lines += [f"    fe[{j}] = t[{j}]" for j in range(size)]
    lines += ["    if tangents:", f"        k = _k({args})", f"        c = _c({args})"]
    lines += [f"        Ke[{a}, {b}] = k[{a * size + b}]\n        Ce[{a}, {b}] = c[{a * size + b}]"
              for a in range(size) for b in range(size)]
    return "\n".join(lines) + "\n"


def element_kernel(kernels, size: int, n_params: int):
    """A compiled ``elem(eps, rate, l, p, fe, Ke, Ce, tangents)`` that writes an element's
    forces (and, when asked, its tangent blocks) from the law's kernels."""
    key = (*kernels, size, n_params)
    if key in _ELEMENTS:
        return _ELEMENTS[key]
    fz, kz, cz = (numba.njit(inline="always")(k) for k in kernels)  # inlined: no call per element
    namespace = {"_f": fz, "_k": kz, "_c": cz}
    exec(_elem_source(size, n_params), namespace)
    _ELEMENTS[key] = elem = numba.njit(inline="always")(namespace["_elem"])  # no array refcounts per call
    return elem


def _elem(e, r, l, p, fe, Ke, Ce, tangents):  # replaced per law in the loops' globals
    raise NotImplementedError


HELPERS = ("np", "REFRESH", "SATURATED", "_curve", "_first_bad", "_refactor", "_solve_kept", "_source_force",
           "_strains", "_tanh", "_update")


def _importable(kernels) -> str | None:
    """The module the kernels come from when it is a real, importable one (the generated
    modules of ``derive.generated``); None for lambdified kernels."""
    import importlib

    mod = getattr(kernels[0], "__module__", None)
    try:
        m = importlib.import_module(mod) if mod else None
    except ImportError:
        return None
    if m is None or not getattr(m, "__file__", None) or any(getattr(m, k.__name__, None) is not k for k in kernels):
        return None
    return mod


def loop_module_source(module: str, names: tuple[str, str, str], size: int, n_params: int) -> str:
    """The text of a module holding ``_advance_elements`` for the kernels ``module.names``:
    the loop's own source with the law's evaluator, so that numba can cache it in a file.
    Its header carries digests of what it is made from (the kernels' module and these
    loops), so that a change anywhere gives a new file and a recompile."""
    import hashlib
    import importlib
    import inspect
    from pathlib import Path

    here = Path(__file__).resolve().parent
    sources = [Path(importlib.import_module(module).__file__), here / "elements.py", here / "compiled.py",
               here / "banded.py"]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    return "\n".join([
        f"# Generated by integrators.elements for {module} ({size} coordinates, {n_params} parameters); "
        "do not edit.",
        f"# sources digest: {digest}",
        "import numba",
        f"from {module} import {names[0]} as _kf, {names[1]} as _kk, {names[2]} as _kc",
        f"from integrators.elements import {', '.join(HELPERS)}",
        "",
        "_f, _k, _c = (numba.njit(inline='always')(k) for k in (_kf, _kk, _kc))",
        "",
        _elem_source(size, n_params),
        "_elem = numba.njit(inline='always')(_elem)",
        "",
        inspect.getsource(_assemble),
        "_assemble = numba.njit(cache=True)(_assemble)",
        "",
        inspect.getsource(_advance_elements),
        "_advance_elements = numba.njit(cache=True)(_advance_elements)",
        ""])


def cache_dir():
    """Where the loops of the laws are written: $BELTLAB_CACHE, else the user's cache
    (XDG), never the package."""
    import os
    from pathlib import Path

    root = os.environ.get("BELTLAB_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "beltlab")
    return Path(root) / "loops"


def _cached_loop(module: str, names, size: int, n_params: int):
    """The file-backed loop (numba's cache beside it), or None when the cache is not writable."""
    import hashlib
    import importlib.util
    import os
    import tempfile

    text = loop_module_source(module, names, size, n_params)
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


def element_loop(kernels, size: int, n_params: int):
    """``_advance_elements`` compiled for one law, its element evaluator bound as a global so
    that numba inlines the kernels (a compiled function passed as an argument would cost a
    call of about 100 ns per element).  Kernels from an importable module (the generated ones)
    get a loop module in the user cache, which numba caches; others (lambdified) are compiled
    in memory, once per process."""
    key = ("loop", *kernels, size, n_params)
    if key not in _ELEMENTS:
        module = _importable(kernels)
        loop = None if module is None else _cached_loop(module, tuple(k.__name__ for k in kernels), size, n_params)
        if loop is None:
            scope = {**globals(), "_elem": element_kernel(kernels, size, n_params)}
            scope["_assemble"] = numba.njit(types.FunctionType(_assemble.__code__, scope, "_assemble"))
            loop = numba.njit(types.FunctionType(_advance_elements.__code__, scope, "_advance_elements"))
        _ELEMENTS[key] = loop
    return _ELEMENTS[key]


class CompiledElements:
    """Runs ``stepper``'s method on an ``ElementForm`` in compiled chunks (see ``Compiled``)."""

    def __init__(self, stepper: Integrator, form: ElementForm):
        self.stepper, self.form = stepper, form
        tab = stepper.table()
        self.table = np.array(tab, dtype=float)
        free, f = stepper.free, form
        E = sps.csr_matrix(f.E)
        n_el = E.shape[0] // f.size
        blocks = sps.kron(sps.identity(n_el), np.ones((f.size, f.size)))
        structure = (abs(E).T @ blocks @ abs(E)).tocsr()
        pattern = structure[free][:, free] + sps.identity(len(free))
        order, self.lo, self.hi = banded.ordering(pattern)
        self.perm = p = np.concatenate([free[order], stepper.fixed]).astype(np.int64)
        self.nb = nb = len(free)
        where = np.empty_like(p)
        where[p] = np.arange(len(p))
        # each element's DOFs (permuted; -1 pads) and its rows of E over them
        Q = E[:, p].tocoo()
        el, j = np.divmod(Q.row, f.size)
        pairs, slot = np.unique(el * len(p) + Q.col, return_inverse=True)  # sorted by element
        owner = pairs // len(p)
        first = np.searchsorted(owner, np.arange(n_el))
        pos = np.arange(len(pairs)) - first[owner]  # a DOF's place among its element's
        width = int(pos.max()) + 1
        self.edofs = np.full((n_el, width), -1, dtype=np.int64)
        self.edofs[owner, pos] = pairs % len(p)
        self.eloc = np.zeros((n_el, f.size, width))
        np.add.at(self.eloc, (el, j, pos[slot]), Q.data)
        self.eps0 = np.ascontiguousarray(np.asarray(f.eps0, dtype=float).reshape(n_el, f.size))
        self.mass, self.external, self.load, self.friction = (
            np.ascontiguousarray(np.asarray(a, dtype=float)[p]) for a in (f.mass, f.external, f.load, f.friction))
        self.varying = where[np.asarray(f.varying_dofs, dtype=np.int64)]
        from integrators.compiled import Compiled

        self.curve = Compiled._curve_tables(self, f, p)
        self.drive = Compiled._drive(self, f.drive, where)
        self.loop = element_loop(f.kernels, f.size, len(f.params))
        self.params = np.ascontiguousarray(f.params, dtype=float)
        bands = self.lo + self.hi + 1
        self.jb = np.zeros((nb, bands))  # the assembled tangent (kept for constant tangents)
        self.kept, self.flags, self.z = np.zeros((nb, bands)), np.zeros(2, dtype=np.int64), np.zeros(nb)

    def solver_state(self) -> dict[str, np.ndarray]:
        return {"compiled_kept": self.kept, "compiled_flags": self.flags, "compiled_z": self.z,
                "compiled_jb": self.jb}

    def restore_solver_state(self, saved) -> None:
        if "compiled_jb" in saved and saved["compiled_kept"].shape == self.kept.shape:
            self.kept[:], self.flags[:], self.z[:], self.jb[:] = (
                saved[k] for k in ("compiled_kept", "compiled_flags", "compiled_z", "compiled_jb"))

    def advance(self, s: State, steps: int) -> State:
        st, f, p = self.stepper, self.form, self.perm
        nv, nf = len(self.varying), len(st.fixed)
        times = st.t0 + (s.k + 1 + np.arange(steps)) * st.dt
        stage = times - st.dt + self.table[0] * st.dt
        vg, vr = np.zeros((steps, nv)), np.zeros((steps, nv))
        if f.varying is not None:
            for i, t in enumerate(stage):
                vg[i], vr[i] = f.varying(t)
        params = None if f.drive is None else f.drive.get("params")
        dpar = np.zeros((steps, 1))
        if params is not None:
            dpar = np.array([params(t) for t in stage], dtype=float).reshape(steps, -1)
        xp, vp, ap = (np.zeros((steps, nf)) for _ in range(3))
        if nf:
            for i, t in enumerate(times):
                xp[i], vp[i], ap[i] = st.system.motion(t)
        x, v, a = s.x[p], s.v[p], s.a[p]
        nt = st.newton  # the one Newton's tolerances
        status, where, iters, dof = self.loop(
            steps, x, v, a, self.table, st.dt, self.mass, self.external, self.load, self.friction,
            f.v_eps, self.varying, vg, vr, *self.curve, *self.drive, dpar, self.nb, xp, vp, ap,
            self.edofs, self.eloc, self.eps0, float(f.length), self.params, bool(f.constant_tangents),
            self.jb, self.lo, self.hi, self.kept, self.flags, self.z,
            nt.rtol, nt.atol, nt.max_iter)
        out = [np.empty_like(y) for y in (x, v, a)]
        for o_, y in zip(out, (x, v, a), strict=True):
            o_[p] = y
        if status:
            k = s.k + 1 + where
            what = {1: "Newton did not converge", 2: "non-finite state", 3: "singular effective matrix"}
            raise IntegratorError(f"{st.name} (compiled): {what[status]} at step {k} "
                                  f"(t = {st.t0 + k * st.dt:.6g} s), {describe(st.system, int(p[dof]))}")
        return State(float(times[-1]), *out, iterations=int(iters), k=s.k + steps)


@numba.njit(inline="always")
def _strains(e, edofs, eloc, eps0, y, w, eps, rate):
    for j in range(eloc.shape[1]):
        eps[j] = eps0[e, j]
        rate[j] = 0.0
        for c in range(edofs.shape[1]):
            q = edofs[e, c]
            if q >= 0:
                eps[j] += eloc[e, j, c] * y[q]
                rate[j] += eloc[e, j, c] * w[q]


def _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params):
    """The effective tangent ca·M + Eᵀ·(∂f/∂ε + cv·∂f/∂ε̇)·E over the free DOFs, in band storage."""
    size, width = eloc.shape[1], edofs.shape[1]
    eps, rate, fe = np.zeros(size), np.zeros(size), np.zeros(size)
    Ke, Ce = np.zeros((size, size)), np.zeros((size, size))
    jb[:, :] = 0.0
    for i in range(nb):
        jb[i, lo] = ca * mass[i]
    for e in range(edofs.shape[0]):
        _strains(e, edofs, eloc, eps0, y, w, eps, rate)
        _elem(eps, rate, l, params, fe, Ke, Ce, True)
        for ci in range(width):
            i = edofs[e, ci]
            if i < 0 or i >= nb:
                continue
            for cj in range(width):
                j = edofs[e, cj]
                if j < 0 or j >= nb:
                    continue
                s = 0.0
                for p in range(size):
                    if eloc[e, p, ci] == 0.0:
                        continue
                    for q in range(size):
                        s += eloc[e, p, ci] * (Ke[p, q] + cv * Ce[p, q]) * eloc[e, q, cj]
                jb[i, lo + j - i] += s


def _advance_elements(steps, x, v, a, tab, dt, mass, external, load, fric, v_eps, vdofs, vg, vr,
                      speeds, has_curve, curves, hold, beyond, dkind, dsrc, drows, dstat, rank1, dpar,
                      nb, xp, vp, ap, edofs, eloc, eps0, l, params, constant, jb, lo, hi, lu, flags, z,
                      rtol, atol, max_iter):
    """Advance (x, v, a), in the permuted order, in place; returns as ``compiled._advance``.
    ``lu`` (kept factors), ``flags`` ([kept, tangent assembled]), ``z`` and ``jb`` (the
    assembled tangent) carry from call to call."""
    _, cv, ca, nu_v, nu_a, al_v, al_a, p_v, p_a = tab[0], tab[1], tab[2], tab[3], tab[4], tab[5], \
        tab[6], tab[7], tab[8]
    q_x, q_v, q_a, q_ap, A_d, A_v, A_a, beta, gamma = tab[9], tab[10], tab[11], tab[12], tab[13], \
        tab[14], tab[15], tab[16], tab[17]
    n = x.shape[0]
    size, width = eloc.shape[1], edofs.shape[1]
    d = np.zeros(n)
    y = np.zeros(n)
    w = np.zeros(n)
    slope = np.zeros(nb)
    col = np.zeros(nb)
    g = load.copy()
    r = fric.copy()
    b = np.empty(nb)
    saved = np.empty(nb)
    eps, rate, fe = np.zeros(size), np.zeros(size), np.zeros(size)
    Ke, Ce = np.zeros((size, size)), np.zeros((size, size))
    kept, fresh = flags[0] != 0, False
    assembled = flags[1] != 0
    worst = 0
    for k in range(steps):
        for j in range(vdofs.shape[0]):
            g[vdofs[j]] = load[vdofs[j]] + vg[k, j]
            r[vdofs[j]] = fric[vdofs[j]] + vr[k, j]
        for j in range(n - nb):
            i = nb + j
            d[i] = q_x * (xp[k, j] - x[i]) + q_v * v[i] + q_a * a[i] + q_ap * ap[k, j]
        for i in range(nb):
            d[i] = p_v * v[i] + p_a * a[i]
        converged = False
        last = np.inf
        for it in range(1, max_iter + 1):
            for i in range(n):
                y[i] = x[i] + d[i]
                w[i] = cv * d[i] + nu_v * v[i] + nu_a * a[i]
            for i in range(nb):  # -(M·a* - external - g), the element forces added below
                b[i] = -(mass[i] * (ca * d[i] + al_v * v[i] + al_a * a[i]) - external[i] - g[i])
            for e in range(edofs.shape[0]):
                _strains(e, edofs, eloc, eps0, y, w, eps, rate)
                _elem(eps, rate, l, params, fe, Ke, Ce, False)
                for c in range(width):
                    i = edofs[e, c]
                    if i < 0 or i >= nb:
                        continue
                    s = 0.0
                    for j in range(size):
                        s += eloc[e, j, c] * fe[j]
                    b[i] -= s
            for i in range(nb):  # running resistance, as in compiled._advance
                slope[i] = 0.0
                if r[i] != 0.0 or has_curve[i]:
                    u = w[i] / v_eps
                    R, dc = r[i], 0.0
                    if has_curve[i]:
                        c_, dc = _curve(speeds, curves, i, abs(w[i]))
                        R += c_
                    th = 1.0 if u > 0 else -1.0
                    if abs(u) < SATURATED:
                        th = _tanh(u)
                        slope[i] = cv * R / v_eps * (1.0 - th * th)
                    slope[i] += cv * dc * abs(th)
                    b[i] -= R * th
            if dkind != 0:
                xs, vs = y[dsrc], w[dsrc]
                for j in range(drows.shape[0]):
                    F, Fx, Fv = _source_force(dkind, j, xs, vs, dstat, dpar[k], drows.shape[0])
                    i = drows[j]
                    b[i] += F
                    if i == dsrc:
                        slope[i] -= Fx + cv * Fv
                    else:
                        col[i] = -(Fx + cv * Fv)
            if not kept:
                if not (constant and assembled):
                    _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params)
                    assembled = True
                if not _refactor(lu, jb, slope, lo, hi, col, z, rank1):
                    return 3, k, worst, 0
                kept, fresh = True, True
            if not fresh:
                for i in range(nb):
                    saved[i] = b[i]
            _solve_kept(lu, lo, hi, b, z, dsrc, rank1)
            size_ = 0.0
            if not fresh:
                for i in range(nb):
                    size_ = max(size_, abs(b[i]))
            if size_ > REFRESH * last and not fresh:
                if not constant:
                    _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params)
                if not _refactor(lu, jb, slope, lo, hi, col, z, rank1):
                    return 3, k, worst, 0
                for i in range(nb):
                    b[i] = saved[i]
                _solve_kept(lu, lo, hi, b, z, dsrc, rank1)
            fresh = False
            size_ = 0.0
            scale = 0.0
            for i in range(nb):
                d[i] += b[i]
                size_ = max(size_, abs(b[i]))
                scale = max(scale, abs(d[i]))
            if not np.isfinite(size_):
                return 2, k, worst, _first_bad(b)
            if size_ <= rtol * scale + atol:
                converged = True
                worst = max(worst, it)
                break
            last = size_
        if not converged:
            return 1, k, worst, 0
        total = 0.0
        for i in range(nb):
            _update(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
            total += a[i]
        for j in range(n - nb):
            i = nb + j
            x[i], v[i], a[i] = xp[k, j], vp[k, j], ap[k, j]
        if not np.isfinite(total):
            return 2, k, worst, _first_bad(a)
    flags[0], flags[1] = kept, assembled
    return 0, steps, worst, 0


__all__ = ["KINDS", "CompiledElements", "ElementForm", "element_kernel"]
