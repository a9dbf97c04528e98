"""A law's element passes: its kernels applied to every element of a system, compiled.

A compiled stepper needs, for each Newton iterate, the element forces assembled into its
residual and the elements' tangents.  Calling a law's kernel once per element through a
function pointer would cost a call per element, so derive prints, for each law, two passes over
the elements with the law's kernels inlined (``PASSES``).  They are the element half of the
integrators' protocol of parts (``beltlab.integrators.elements``, whose docstring gives their
arguments):

- ``element_forces(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b)``: b -= Eᵀ·f(E·y + ε0, E·w);
- ``element_tangents(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt)``: kt[e] =
  Eₑᵀ·(∂f/∂ε + cv·∂f/∂ε̇)·Eₑ, element e's tangent over its slots (row-major), Eₑ its rows of E.

The element's strains are gathered from its node slots (``edofs``, with its rows of E, ``eloc``)
and, when its internal coordinates are condensed (``eloc`` wider than ``edofs``), from its own
internal coordinates, numbered nn + e·m + j (m = size - 1).  The number of coordinates and of
parameters are the law's, printed into the passes, so that the loops over them unroll; two node
slots (a ring's element) and three (a ring with a take-up carriage in some elements' strain, the
slots then padded in every element) are written as their own cases for the same reason.

For a generated law the passes are printed into its module in ``derive/generated`` (and numba
caches them beside it); a user's law, which has no module, gets the same text compiled in memory
(``compiled_passes``), once per process.
"""

from __future__ import annotations

from collections.abc import Callable
from string import Template

# Approximate functions (x**1.5 as x·√x, 1/x for x**-1.0 in the printed kernels), reciprocals and
# fused multiply-adds: a few ulps, and 1.1-1.6× on voigt-sag.  No assumption about NaN or
# infinity, so a non-finite state is still caught.
FASTMATH = ("afn", "arcp", "contract")

PASSES = Template('''

# -- element passes (printed by derive.passes) ------------------------------------------------

_f, _k, _c = (numba.njit(inline="always")(k) for k in ($forces, $stiffness, $damping))


@numba.njit(inline="always")
def _strains(nn, e, edofs, eloc, kl, eps0, y, w, wn, split):
    """Element e's strains and rates (ε, ε̇) of its $size coordinates."""
$gather    return ($strain_tuple), ($rate_tuple)


@numba.njit(inline="always")
def _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, wn, split):
$hoist    for e in range(edofs.shape[0]):
        kl = eid[e]
        (${strain_names}), (${rate_names}) = _strains(nn, e, edofs, eloc, kl, eps0, y, w, wn, split)
        t = _f($call)
$scatter

@numba.njit(cache=$cache, fastmath=set($fastmath))
def element_forces(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b):
    """b -= Eᵀ·f over the elements, at the strains E·y + ε0 and rates E·w."""
    wn = edofs.shape[1]
    split = eloc.shape[2] > wn
    if wn == 2 and split:  # (literal arguments: the inlined loops unroll and lose the tests)
        _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, 2, True)
    elif wn == 2:
        _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, 2, False)
    elif wn == 3 and split:  # (a take-up's carriage in an element's strain: three node slots)
        _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, 3, True)
    elif wn == 3:
        _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, 3, False)
    else:
        _forces_over(nn, nb, edofs, eloc, eid, eps0, y, w, l, params, b, wn, split)


@numba.njit(inline="always")
def _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, wn, split, width):
$hoist    for e in range(edofs.shape[0]):
        kl = eid[e]
        (${strain_names}), (${rate_names}) = _strains(nn, e, edofs, eloc, kl, eps0, y, w, wn, split)
        tk = _k($call)
        tc = _c($call)
$tangent_rows

@numba.njit(cache=$cache, fastmath=set($fastmath))
def element_tangents(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt):
    """kt[e] = Eₑᵀ·(∂f/∂ε + cv·∂f/∂ε̇)·Eₑ of each element over its slots (row-major), at the
    strains E·y + ε0 and rates E·w."""
    wn = edofs.shape[1]
    split = eloc.shape[2] > wn
    if wn == 2 and split:  # (literal arguments: the inlined loops unroll and lose the tests)
        _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, 2, True, $split_width)
    elif wn == 2:
        _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, 2, False, 2)
    elif wn == 3 and split:
        _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, 3, True, $split_width3)
    elif wn == 3:
        _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, 3, False, 3)
    else:
        _tangents_over(nn, edofs, eloc, eid, eps0, y, w, l, params, cv, kt, wn, split, eloc.shape[2])
''')


def _gather(size: int) -> str:
    """The body of ``_strains``: coordinate 0 over the node slots; with ``split`` coordinate j >= 1
    is internal coordinate j - 1 itself, else every coordinate is a row of E over the slots."""
    lines = [f"s{j} = eps0[e, {j}]" for j in range(size)] + [f"u{j} = 0.0" for j in range(size)]
    lines += ["for c in range(wn):", "    i = edofs[e, c]", "    if i >= 0:",
              "        s0 += eloc[kl, 0, c] * y[i]", "        u0 += eloc[kl, 0, c] * w[i]"]
    if size > 1:
        lines += ["        if not split:"]
        for j in range(1, size):
            lines += [f"            s{j} += eloc[kl, {j}, c] * y[i]",
                      f"            u{j} += eloc[kl, {j}, c] * w[i]"]
        lines += ["if split:", f"    q = nn + e * {size - 1}"]
        for j in range(1, size):
            lines += [f"    s{j} += y[q + {j - 1}]", f"    u{j} = w[q + {j - 1}]"]
    return "".join(f"    {line}\n" for line in lines)


def _scatter(size: int) -> str:
    """b -= Eᵀ·f for one element: with ``split`` coordinate 0's force over the node slots and the
    internal coordinates' own residuals; else each slot's row of Eᵀ."""
    lines = [f"f{j} = float(t[{j}])" for j in range(size)]
    if size > 1:
        lines += ["if split:"]
        indent = "    "
    else:
        indent = ""
    lines += [f"{indent}for c in range(wn):", f"{indent}    i = edofs[e, c]", f"{indent}    if 0 <= i < nb:",
              f"{indent}        b[i] -= eloc[kl, 0, c] * f0"]
    if size > 1:
        lines += [f"    q = nn + e * {size - 1}", *(f"    b[q + {j - 1}] = -f{j}" for j in range(1, size))]
        lines += ["else:", "    for c in range(wn):", "        i = edofs[e, c]", "        if 0 <= i < nb:",
                  "            b[i] -= 0.0" + "".join(f" + eloc[kl, {j}, c] * f{j}" for j in range(size))]
    return "".join(f"        {line}\n" for line in lines)


def _slots(size: int) -> str:
    """kt[e] = Eₑᵀ·K·Eₑ over the element's slots, K = ∂f/∂ε + cv·∂f/∂ε̇ in scalars; a row of E
    that is 0 at a slot adds nothing there (a sum of products in the order p, q)."""
    lines = [f"k{j} = float(tk[{j}]) + cv * float(tc[{j}])" for j in range(size * size)]
    lines += ["for ci in range(width):", "    for cj in range(width):", "        s = 0.0"]
    for p in range(size):
        lines += [f"        a = eloc[kl, {p}, ci]", "        if a != 0.0:"]
        lines += [f"            s += a * k{p * size + q} * eloc[kl, {q}, cj]" for q in range(size)]
    lines += ["        kt[e, ci * width + cj] = s"]
    return "".join(f"        {line}\n" for line in lines)


KERNEL_NAMES = ("forces", "stiffness", "damping")


def passes_source(size: int, n_params: int, kernels: tuple[str, str, str] = KERNEL_NAMES,
                  cache: bool = True) -> str:
    """The text of a law's element passes for an element of ``size`` coordinates and ``n_params``
    parameters, calling the module's ``kernels`` (forces, stiffness, damping); numba caches them
    in a file when ``cache``."""
    strains = ", ".join(f"s{j}" for j in range(size))
    rates = ", ".join(f"u{j}" for j in range(size))
    one = "," if size == 1 else ""
    call = ", ".join(["s0", "u0", *(f"s{j}" for j in range(1, size)), *(f"u{j}" for j in range(1, size)), "l",
                      *(f"p{j}" for j in range(n_params))])
    hoist = "".join(f"    p{j} = params[{j}]\n" for j in range(n_params))
    return PASSES.substitute(
        size=size, n_params=n_params, forces=kernels[0], stiffness=kernels[1], damping=kernels[2],
        gather=_gather(size), strain_tuple=strains + one, rate_tuple=rates + one,
        strain_names=strains + one, rate_names=rates + one, call=call, hoist=hoist,
        scatter=_scatter(size),
        tangent_rows=_slots(size), split_width=size + 1, split_width3=size + 2, cache=cache,
        fastmath=repr(FASTMATH))


def compiled_passes(forces: Callable, stiffness: Callable, damping: Callable, size: int,
                    n_params: int) -> tuple[Callable, Callable]:
    """(element_forces, element_tangents) for kernels that have no generated module (a user's
    law, lambdified): the passes' text compiled in memory with them, as numba dispatchers.  Kernels
    of the same source text share their passes (a ring built again lambdifies its law again), so
    that numba compiles them once a process."""
    import inspect

    import numba

    kernels = (forces, stiffness, damping)
    try:
        key = (size, n_params, *(inspect.getsource(k) for k in kernels))
    except (OSError, TypeError):
        key = None
    if key is not None and key in _COMPILED:
        return _COMPILED[key]
    scope = {"numba": numba, "_forces_in": forces, "_stiffness_in": stiffness, "_damping_in": damping}
    exec(compile(passes_source(size, n_params, ("_forces_in", "_stiffness_in", "_damping_in"), cache=False),
                 "<beltlab element passes>", "exec"), scope)
    passes = scope["element_forces"], scope["element_tangents"]
    if key is not None:
        _COMPILED[key] = passes
    return passes


_COMPILED: dict = {}  # the passes of lambdified kernels, by their source text
