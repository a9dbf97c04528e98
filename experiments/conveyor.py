"""A conveyor config → the ring system, with the loop geometry the outputs need.

Loop coordinate s ∈ [0, 2L) from the drive pulley exit in the direction of
travel: the return strand is [0, L), the carry strand [L, 2L).  Node i sits at
s = i·l; node 0 is the drive.  The drive is velocity controlled: node 0 is a
prescribed DOF and the drive force is its reaction.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from derive.assembly import NodalFriction, Ring
from experiments import profiles
from experiments.config import Config, Strand


def units(n: int) -> dict[str, tuple[int, int]]:
    """(node, element) of the drive unit and of mid-carry and mid-return units.

    The drive unit's element is the tight side: the carry element entering the drive.
    """
    return {"drive": (0, n - 1), "carry": (3 * n // 4, 3 * n // 4), "return": (n // 4, n // 4)}


@dataclass
class Conveyor:
    config: Config
    ring: Ring
    s_node: np.ndarray
    s_element: np.ndarray
    strand: np.ndarray  # per element: "return" / "carry"
    node_resistance: np.ndarray  # R_i, N
    pretension: float  # N
    slope: np.ndarray  # gravity along the belt per node, N
    takeup_node: int | None

    @property
    def n(self) -> int:
        return len(self.s_node)

    @property
    def element_length(self) -> float:
        return self.ring.element_length

    @property
    def tight_element(self) -> int:
        """The carry-strand element entering the drive."""
        return units(self.n)["drive"][1]


def strand_mass(cfg: Config, strand: Strand) -> float:
    """Moving mass per metre of a strand: belt, reduced idler mass and load, kg/m."""
    return cfg.belt["mass"] + strand.idlers + strand.load


def strand_resistance(cfg: Config, strand: Strand) -> float:
    """Running resistance of a whole strand, N: as given, or DIN 22101's main resistance
    f·g·m'·L times the secondary-resistance coefficient C."""
    if strand.resistance is not None:
        return strand.resistance
    c = cfg.conveyor
    return c["C"] * strand.friction * c["gravity"] * strand_mass(cfg, strand) * c["length"]


def slope_force(cfg: Config) -> np.ndarray:
    """Gravity along the belt per element, N, positive in the direction of travel.

    The carry strand rises by ``carry.lift`` from tail to head; the return
    strand falls by as much.  Belt and load feel the slope; the idlers turn in place.
    """
    L, n, g = cfg.conveyor["length"], cfg.conveyor["elements"], cfg.conveyor["gravity"]
    sin = cfg.carry.lift / L
    l = 2 * L / n
    carry = -(cfg.belt["mass"] + cfg.carry.load) * g * sin * l
    ret = cfg.belt["mass"] * g * sin * l
    return np.where(np.arange(n) >= n // 2, carry, ret)


def lumped(per_element: np.ndarray) -> np.ndarray:
    """Node values from element values: half from each neighbouring element."""
    return 0.5 * (per_element + np.roll(per_element, 1))


def pulley_force(drive: dict):
    """(load, resistance) a free drive pulley adds at time t, N: the torque mode's force
    profile, or a coasting stop's brake after its delay (a resistance, so it holds at rest)."""
    if drive["mode"] == "torque":
        ft, fF = np.array(drive["force"], dtype=float).T
        return lambda t: (np.array([np.interp(t, ft, fF)]), np.zeros(1))
    B, delay = drive["brake_force"] or 0.0, drive["brake_delay"]
    return lambda t: (np.zeros(1), np.array([B if B and t >= delay else 0.0]))


def build(cfg: Config) -> Conveyor:
    L, n = cfg.conveyor["length"], cfg.conveyor["elements"]
    g = cfg.conveyor["gravity"]
    l = 2 * L / n
    half = n // 2
    strand = np.array(["return"] * half + ["carry"] * half)
    on_carry = strand == "carry"
    mass_e = np.where(on_carry, strand_mass(cfg, cfg.carry), strand_mass(cfg, cfg.return_)) * l
    res_e = np.where(on_carry, strand_resistance(cfg, cfg.carry),
                     strand_resistance(cfg, cfg.return_)) / half
    node_mass = lumped(mass_e)
    node_mass[0] += cfg.drive["inertia"]
    R = lumped(res_e)
    G = lumped(slope_force(cfg))
    coast = cfg.drive["mode"] != "velocity"  # the drive pulley is a free DOF
    forces = NodalFriction(G, R, cfg.simulation["v_eps"], np.array([0]) if coast else np.zeros(0, int),
                           pulley_force(cfg.drive) if coast else None)

    tk = cfg.takeup
    if tk["kind"] == "gravity":
        node = int(round(tk["position"] / l))
        T0, mass_t = tk["mass"] * g / 2, tk["mass"]
    else:
        node, T0, mass_t = None, tk["tension"], 0.0
    profile = None if coast else profiles.make(cfg.drive)

    def motion(t):
        x, v, a = profile(t)
        return np.atleast_1d(x), np.atleast_1d(v), np.atleast_1d(a)

    ring = Ring(law=cfg.belt["law_object"], element_length=l, node_mass=node_mass,
                pretension=T0, takeup_node=node, takeup_mass=mass_t, gravity=g,
                node_force=forces if R.any() or G.any() or coast else None,
                prescribed=np.zeros(0, dtype=int) if coast else np.array([0]), motion=motion)
    if not ring.holds_pretension:
        warnings.warn(f"law {ring.law.name!r} cannot hold a static pretension: the belt creeps from "
                      "t = 0 (and a gravity take-up keeps travelling)", stacklevel=2)
    return Conveyor(cfg, ring, np.arange(n) * l, (np.arange(n) + 0.5) * l, strand, R, T0, G, node)
