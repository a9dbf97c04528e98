"""A conveyor config → the ring system, with the loop geometry the outputs need.

Loop coordinate s ∈ [0, 2L) from the drive pulley exit in the direction of
travel: the return strand is [0, L), the carry strand [L, 2L).  Node i sits at
s = i·l; node 0 is the (first) drive.  A velocity-driven node 0 is a prescribed
DOF and the drive force is its reaction; in the other modes the drive nodes are
free and their forces are applied (see ``experiments.model.drives``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from beltlab.derive.assembly import NodalFriction, Ring
from beltlab.experiments.model import drives, running, takeups
from beltlab.experiments.scenario.settings import Scenario, Strand


def named_positions(n: int) -> dict[str, tuple[int, int]]:
    """(node, element) of the drive unit and of mid-carry and mid-return units.

    The drive unit's element is the tight side: the carry element entering the drive.
    """
    return {"drive": (0, n - 1), "carry": (3 * n // 4, 3 * n // 4), "return": (n // 4, n // 4)}


@dataclass
class Conveyor:
    config: Scenario
    ring: Ring
    s_node: np.ndarray
    s_element: np.ndarray
    strand: np.ndarray  # per element: "return" / "carry"
    node_resistance: np.ndarray  # R_i, N
    pretension: float  # N
    slope: np.ndarray  # gravity along the belt per node, N
    takeup_node: int | None
    load: np.ndarray | None = None  # bulk load per element, kg/m
    drive_nodes: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=int))

    @property
    def n(self) -> int:
        return len(self.s_node)

    @property
    def element_length(self) -> float:
        return self.ring.element_length

    def drive_forces(self, t: float, x: np.ndarray, v: np.ndarray, a: np.ndarray,
                     element_forces: np.ndarray | None = None) -> np.ndarray:
        """The force on the belt at each drive pulley, N: the reaction that makes a prescribed head
        pulley follow its motion, or the applied forces (pulley load, brakes, controller).
        ``element_forces``: the ring's at (x, v), when the caller has them."""
        ring, n = self.ring, self.n
        if len(ring.prescribed):
            return np.atleast_1d((ring.mass @ a)[0] - ring.force(t, x, v, element_forces)[0])
        f = np.zeros(len(self.drive_nodes))
        f[0] = ring.node_force.varying_force(t, v[:n])[0]
        if ring.controller is not None:
            f += ring.controller_force(t, x[:n], v[:n])[self.drive_nodes]
        return f

    def resistance_at(self, speed: float) -> np.ndarray:
        """Each node's running resistance at ``speed`` in full slip, N."""
        nf = self.ring.node_force
        extra = nf.curve(np.full(self.n, speed))[0] if isinstance(nf, NodalFriction) else 0.0
        return self.node_resistance + extra

    @property
    def tight_element(self) -> int:
        """The carry-strand element entering the drive."""
        return named_positions(self.n)["drive"][1]


def elevation(cfg: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The carry strand's profile (x, z), x along the belt from the tail: ``carry.elevation``,
    or the two-point profile of ``carry.lift``."""
    if cfg.carry.elevation is not None:
        return tuple(np.array(cfg.carry.elevation, dtype=float).T)
    L = cfg.conveyor.length
    return np.array([0.0, L]), np.array([0.0, cfg.carry.lift])


def carry_ends(cfg: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Per element, the carry-strand coordinate x (from the tail) at its start and end in the
    direction of travel: the carry strand runs tail to head, the return strand head to tail."""
    L, n = cfg.conveyor.length, cfg.conveyor.elements
    l = 2 * L / n
    s = np.arange(n) * l
    carry = s >= L - l / 2
    xa = np.where(carry, s - L, L - s)
    return xa, np.where(carry, xa + l, xa - l)


def element_load(cfg: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Per element, the bulk load (kg) and ∫ load dz (kg·m) over it: ``carry.load`` plus the
    ``load_section`` entries (sections add up where they overlap), nothing on the return."""
    xa, xb = carry_ends(cfg)
    on_carry = np.arange(len(xa)) >= len(xa) // 2
    xp, zp = elevation(cfg)
    mass, lift = np.zeros(len(xa)), np.zeros(len(xa))
    for start, end, q in ((0.0, cfg.conveyor.length, cfg.carry.load), *cfg.carry.load_sections):
        lo, hi = np.clip(xa, start, end), np.clip(xb, start, end)
        mass += q * (hi - lo)
        lift += q * (np.interp(hi, xp, zp) - np.interp(lo, xp, zp))
    return np.where(on_carry, mass, 0.0), np.where(on_carry, lift, 0.0)


def element_resistance(cfg: Scenario, strand: Strand, mass: np.ndarray) -> np.ndarray:
    """Running resistance per element of a strand, N: the strand total shared equally, or DIN
    22101's C·f·g·m per element of moving mass m (so a load section adds its own)."""
    if strand.model is not None or strand.curve is not None:  # it depends on the speed:
        return np.zeros(len(mass))  # experiments.model.running
    return running.strand_total(cfg, strand, mass)


def slope_force(cfg: Scenario) -> np.ndarray:
    """Gravity along the belt per element, N, positive in the direction of travel.

    Belt and load feel the rise of the profile over each element (the return strand
    follows the carry strand's profile in reverse); the idlers turn in place.
    """
    xa, xb = carry_ends(cfg)
    xp, zp = elevation(cfg)
    rise = np.interp(xb, xp, zp) - np.interp(xa, xp, zp)
    return -cfg.conveyor.gravity * (cfg.belt.mass * rise + element_load(cfg)[1])


def lumped(per_element: np.ndarray) -> np.ndarray:
    """Node values from element values: half from each neighbouring element."""
    return 0.5 * (per_element + np.roll(per_element, 1, axis=0))


def pulley_forces(cfg: Scenario, l: float, n: int):
    """(nodes, t -> (load, resistance)) of the pulleys whose forces vary in time: the free head
    pulley's force–time load (``drive.pulley_load``) and the brakes, each from its own delay (the
    drive kind's own and every ``[[brake]]``; a resistance, so a brake holds at rest).
    The head drive's node 0 comes first."""
    drive = cfg.drive
    off = drive.power_off or 0.0  # brake delays count from the power failure
    brakes = drive.brakes()
    brakes += [(round(b.position / l) % n, b.belt_force, off + b.delay) for b in cfg.brakes]
    cut = drive.power_off if drive.power_off is not None else np.inf
    nodes = np.unique([0] + [b[0] for b in brakes])
    where = {int(k): i for i, k in enumerate(nodes)}
    load_points = drive.pulley_load()

    def varying(t):  # t a time, or an array of them (a row each)
        t = np.asarray(t, dtype=float)
        load, resistance = np.zeros((*t.shape, len(nodes))), np.zeros((*t.shape, len(nodes)))
        if load_points is not None:
            load[..., 0] = np.where(t < cut, np.interp(t, *load_points), 0.0)
        for node, force, delay in brakes:
            resistance[..., where[node]] += np.where(t >= delay, force, 0.0)
        return load, resistance
    varying.vectorized = True
    return nodes, varying


def moving_mass(cfg: Scenario, idlers_of, load_e: np.ndarray) -> np.ndarray:
    """Per element, kg: the belt, the strand's ``idlers_of(strand)`` per metre and the bulk load
    ``load_e`` (kg an element, ``element_load``)."""
    n = cfg.conveyor.elements
    l = 2 * cfg.conveyor.length / n
    on_carry = np.arange(n) >= n // 2
    per_m = cfg.belt.mass + np.where(on_carry, idlers_of(cfg.carry), idlers_of(cfg.return_))
    return per_m * l + load_e


def strand_rows(cfg: Scenario, load_e: np.ndarray, resisting: np.ndarray):
    """(name, strand, weight on its idlers per metre (N/m), DIN 22101's moving mass m′ per
    element (kg)) of the return strand, then the carry strand, each over its elements;
    ``load_e`` and ``resisting`` are the bulk load and m′ of every element (kg)."""
    n = cfg.conveyor.elements
    half, l = n // 2, 2 * cfg.conveyor.length / n
    weight = cfg.conveyor.gravity * (cfg.belt.mass + load_e / l)
    return [(name, strand, weight[at], resisting[at]) for name, strand, at in
            (("return", cfg.return_, slice(0, half)), ("carry", cfg.carry, slice(half, n)))]


def speed_tables(cfg: Scenario, load_e: np.ndarray,
                 resisting: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(speeds, node tables) of the resistance that depends on the speed; (None, None) if none
    does. Arguments as :func:`strand_rows`'."""
    speeds = running.speed_grid(cfg)
    tables = [running.element_table(cfg, strand, name, w, speeds, m)
              for name, strand, w, m in strand_rows(cfg, load_e, resisting)]
    if all(t is None for t in tables):
        return None, None
    half = cfg.conveyor.elements // 2
    per_element = np.concatenate([np.zeros((half, len(speeds))) if t is None else t for t in tables])
    return speeds, lumped(per_element)


def strand_resistance(cfg: Scenario, speeds: np.ndarray) -> dict[str, dict[str, np.ndarray] | None]:
    """Per strand ("return", "carry"), its resistance model's components (N per element, at
    ``speeds``: ``running.component_tables``); None for a strand without a model."""
    load_e = element_load(cfg)[0]
    rows = strand_rows(cfg, load_e, moving_mass(cfg, lambda s: s.resisting_idlers, load_e))
    return {name: None if strand.model is None else running.component_tables(cfg, strand, name, w, speeds, m)
            for name, strand, w, m in rows}


def build(cfg: Scenario) -> Conveyor:
    L, n = cfg.conveyor.length, cfg.conveyor.elements
    g = cfg.conveyor.gravity
    l = 2 * L / n
    half = n // 2
    strand = np.array(["return"] * half + ["carry"] * half)
    load_e = element_load(cfg)[0]
    mass_e = moving_mass(cfg, lambda s: s.idlers, load_e)  # the inertia: the rolls' reduced mass
    resisting = moving_mass(cfg, lambda s: s.resisting_idlers, load_e)  # DIN's m′: their rotating mass
    res_e = np.concatenate([element_resistance(cfg, cfg.return_, resisting[:half]),
                            element_resistance(cfg, cfg.carry, resisting[half:])])
    node_mass = lumped(mass_e)
    drive_nodes = np.array([u.node for u in cfg.drives], dtype=int)
    node_mass[drive_nodes] += [u.inertia for u in cfg.drives]
    R = lumped(res_e)
    G = lumped(slope_force(cfg))
    speeds, curves = speed_tables(cfg, load_e, resisting)
    coast = not cfg.drive.prescribed  # the drive pulley is a free DOF
    varying_nodes, varying = pulley_forces(cfg, l, n) if coast else (np.zeros(0, int), None)
    forces = NodalFriction(G, R, cfg.simulation.v_eps, varying_nodes, varying, speeds, curves)
    V = np.full(n, cfg.drive.speed)
    running = float(np.sum((R + forces.curve(V)[0]) * np.tanh(V / cfg.simulation.v_eps)) - G.sum())

    takeup = takeups.make(cfg.takeup, l, g, cfg.simulation.v_eps, cfg.drive.stopping)
    profile = None if coast else drives.motion(cfg.drive)

    def motion(t):  # t a time, or an array of them (a row each: see integrators.inputs._at_times)
        x, v, a = profile(t)
        if np.ndim(t):
            return x[:, None], v[:, None], a[:, None]
        return np.atleast_1d(x), np.atleast_1d(v), np.atleast_1d(a)
    motion.vectorized = True

    ring = Ring(law=cfg.law_object, element_length=l, node_mass=node_mass, gravity=g,
                **takeup.ring_fields(),
                node_force=forces if R.any() or G.any() or coast or curves is not None else None,
                prescribed=np.zeros(0, dtype=int) if coast else np.array([0]), motion=motion,
                controller=drives.make(cfg, drive_nodes, n, running))
    if not ring.holds_pretension:
        warnings.warn(f"law {ring.law.name!r} cannot hold a static pretension: the belt creeps from "
                      "t = 0 (and a gravity take-up keeps travelling)", stacklevel=2)
    return Conveyor(cfg, ring, np.arange(n) * l, (np.arange(n) + 0.5) * l, strand, R, takeup.pretension, G,
                    takeup.node, load_e / l, drive_nodes)
