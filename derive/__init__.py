"""Energies → Lagrange equations → element kernels → assembly of the ring.

Depends on :mod:`rheology` only.
"""
