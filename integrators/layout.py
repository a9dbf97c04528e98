"""How the element loop lays out a system: which DOFs it condenses, their order, each element's
DOFs and rows of the strain operator, and a bound on the inverse tangent of a linear law."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from integrators import banded


@dataclass(frozen=True)
class Layout:
    """``perm``: the free nodes in band order, then the condensed DOFs grouped by element, then the
    prescribed ones; ``nn`` free nodes of ``nb`` free DOFs, the nodes' band (``lo``, ``hi``).
    ``edofs`` (element × slot, -1 pads) are each element's DOFs in that order, its ``wn`` node
    slots first; ``eloc[eid[e]]`` its rows of E over them (a few distinct ones on a ring)."""

    perm: np.ndarray
    nn: int
    nb: int
    lo: int
    hi: int
    wn: int
    edofs: np.ndarray
    eloc: np.ndarray
    eid: np.ndarray


def internal_dofs(form, free: np.ndarray) -> np.ndarray:
    """The free DOFs the solve condenses out (see ``condense``): massless, of one element only,
    without resistance or a drive on them, grouped by element; none unless every element has
    the same number (the laws' internal coordinates)."""
    E = sps.csr_matrix(form.E)
    el = E.tocoo()
    pairs = np.unique((el.row.astype(np.int64) // form.size) * E.shape[1] + el.col)
    owner, dof = np.divmod(pairs, E.shape[1])
    count = np.bincount(dof, minlength=E.shape[1])
    ok = np.zeros(E.shape[1], dtype=bool)
    ok[free] = True
    ok &= (count == 1) & (np.asarray(form.mass) == 0.0) & (np.asarray(form.friction) == 0.0)
    ok[np.asarray(form.varying_dofs, dtype=np.int64)] = False
    if form.curves is not None:
        ok[np.any(np.asarray(form.curves) != 0.0, axis=1)] = False
    if form.drive is not None:
        ok[[form.drive["source"], *np.asarray(form.drive["dofs"], dtype=np.int64)]] = False
    inner = ok[dof]
    per = np.bincount(owner[inner], minlength=E.shape[0] // form.size)
    if not inner.any() or np.any(per != per[0]):
        return np.zeros(0, dtype=np.int64)
    return dof[inner].astype(np.int64)  # pairs are sorted by element: grouped


def layout(form, free: np.ndarray, fixed: np.ndarray) -> Layout:
    """The element loop's layout of ``form`` (an ``elements.ElementForm``)."""
    E = sps.csr_matrix(form.E)
    size = form.size
    n_el = E.shape[0] // size
    blocks = sps.kron(sps.identity(n_el), np.ones((size, size)))
    structure = (abs(E).T @ blocks @ abs(E)).tocsr()
    inner = internal_dofs(form, free)
    nodes = free[~np.isin(free, inner)]
    pattern = structure[nodes][:, nodes] + sps.identity(len(nodes))  # the nodes' (and Schur's) band
    order, lo, hi = banded.ordering(pattern)
    p = np.concatenate([nodes[order], inner, fixed]).astype(np.int64)
    nn, nb = len(nodes), len(free)
    Q = E[:, p].tocoo()
    el, j = np.divmod(Q.row.astype(np.int64), size)  # (int64: the keys below pass 2³¹ at 30 000 elements)
    is_inner = (Q.col >= nn) & (Q.col < nb)
    pairs, slot = np.unique((el * 2 + is_inner) * len(p) + Q.col, return_inverse=True)
    owner, group = np.divmod(pairs // len(p), 2)
    key = owner * 2 + group
    first = np.searchsorted(key, np.arange(2 * n_el))
    pos = np.arange(len(pairs)) - first[key]  # a DOF's place among its element's nodes or internals
    wn = int(pos[group == 0].max()) + 1
    pos = np.where(group == 1, wn + pos, pos)
    width = int(pos.max()) + 1
    edofs = np.full((n_el, width), -1, dtype=np.int64)
    edofs[owner, pos] = pairs % len(p)
    eloc = np.zeros((n_el, size, width))
    np.add.at(eloc, (el, j, pos[slot]), Q.data)
    rows, eid = np.unique(eloc.reshape(n_el, -1), axis=0, return_inverse=True)
    return Layout(p, nn, nb, lo, hi, wn, edofs, rows.reshape(-1, size, width),
                  eid.reshape(-1).astype(np.int64))


def constant_bound(form, cv: float, ca: float, free: np.ndarray) -> float:
    """A bound on the largest row sum of |A⁻¹| for a law with constant tangents, A = ca·M +
    Eᵀ·(∂f/∂ε + cv·∂f/∂ε̇)·E over the free DOFs (the stage tangent without the resistance),
    as ``terms._inverse_bound`` bounds it: y = ⟨A⟩⁻¹·1 > 0 makes the comparison matrix ⟨A⟩ an
    M-matrix, and then |A⁻¹| <= ⟨A⟩⁻¹ (Ostrowski).  inf when not, or for other laws."""
    from scipy.sparse.linalg import splu

    if not form.constant_tangents or len(free) == 0:
        return np.inf
    args = (*np.zeros(2 * form.size), form.length, *form.params)
    block = (np.reshape(form.kernels[1](*args), (form.size, form.size))
             + cv * np.reshape(form.kernels[2](*args), (form.size, form.size))).astype(float)
    E = sps.csr_matrix(form.E)
    A = (E.T @ sps.kron(sps.identity(E.shape[0] // form.size), block) @ E + ca * sps.diags(form.mass)).tocsc()
    A = A[free][:, free]
    diag = abs(A.diagonal())
    comparison = sps.diags(diag) - (abs(A) - sps.diags(diag))
    try:
        y = splu(comparison.tocsc()).solve(np.ones(len(free)))
    except RuntimeError:  # singular
        return np.inf
    return float(np.max(y)) * (1 + 1e-9) if np.all(y > 0) and np.all(np.isfinite(y)) else np.inf
