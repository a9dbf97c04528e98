"""Running resistance that depends on the belt speed: a strand's curve, or the indentation model.

Each strand's resistance is tabulated per element on one speed grid shared by the ring,
and the assembly interpolates it linearly in |v| (``derive.assembly.NodalFriction``).
A table starts from its value at rest: 0 for the indentation of a cover law with a static
stiffness, so the breakaway is smooth; a curve the user starts above 0 is a Coulomb step,
smoothed by tanh(v/v_eps) as the constant resistances are.
"""

from __future__ import annotations

import numpy as np

from beltlab.experiments.errors import ConfigError
from beltlab.experiments.scenario.settings import Scenario, Strand

GRID_POINTS = 61  # on [0, 1.5 V]; plus each curve's own points and the breakaway's


def speed_grid(cfg: Scenario) -> np.ndarray:
    """The speeds (m/s, from 0) the ring's resistance tables are given at."""
    V = cfg.drive.speed
    parts = [np.linspace(0.0, 1.5 * V, GRID_POINTS)]
    for strand in (cfg.carry, cfg.return_):
        if strand.curve is not None:
            parts.append(np.array([p[0] for p in strand.curve]))
        if strand.breakaway_speed is not None:
            parts.append(strand.breakaway_speed * np.geomspace(0.05, 4.0, 24))
    return np.unique(np.concatenate(parts))


def element_table(cfg: Scenario, strand: Strand, name: str, weight_per_m: np.ndarray,
                  speeds: np.ndarray) -> np.ndarray | None:
    """Per element of the strand, its resistance (N) at each of ``speeds``; None for the
    constant models (``resistance``, ``friction``).

    ``weight_per_m`` is the weight on the idlers per metre (belt and bulk load, N/m).
    """
    n, l = len(weight_per_m), 2 * cfg.conveyor.length / cfg.conveyor.elements
    if strand.curve is not None:
        v, R = np.array(strand.curve).T
        return np.tile(np.interp(speeds, v, R) / n, (n, 1))
    if strand.model != "indentation":
        return None
    from beltlab.derive.indentation import resistance

    a = strand.idler_spacing
    cover, width = cfg.cover, cfg.belt.width
    per_m = np.empty((n, len(speeds)))
    for w in np.unique(weight_per_m):  # one contact solution per distinct load
        try:
            F = resistance(cover, strand.idler_diameter, w * a, width, speeds)
        except ValueError as e:
            raise ConfigError(cfg.source, f"{name}.resistance_model", "indentation", str(e)) from None
        per_m[weight_per_m == w] = F / a
    if strand.idler_drag or strand.flexure:
        onset = np.tanh(speeds / strand.breakaway_speed)
        per_m += np.outer(strand.idler_drag / a + strand.flexure * weight_per_m, onset)
    return cfg.conveyor.C * per_m * l
