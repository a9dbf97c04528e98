"""The output variables of a run, one registry entry each.

An :class:`Observable` says what a sampled output variable is (its dims, units, long name and
further CF attributes) and how it is computed from one sampled state of the conveyor (a
:class:`Sample`).  The recorder, the streamed netCDF writer, the run's dataset and compare read
:data:`SAMPLED`, so a new output variable is one :func:`register` call::

    observables.register(observables.Observable(
        "mean_speed", ("time",), "m s-1", "mean belt speed", lambda p: p.v[: p.n].mean()))

Variables with a ``node`` or ``element`` dim are the *fields*: the bulk of a run, written to the
file sample by sample when the run streams.  :data:`RUN` holds the run quantities with a unit
(a start time, a controller gain, ...): each is a scalar variable with its units and long name.
The global attributes that keep a unit for their readers (``dt``, ``design_speed``, the law
parameters, ...) have it listed in the attribute ``attribute_units`` (:func:`attribute_units`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

FIELD_DIMS = ("node", "element")


@dataclasses.dataclass(frozen=True)
class Observable:
    """``compute(sample)`` gives the value at one sample: a number, or an array over ``dims[1:]``."""

    name: str
    dims: tuple[str, ...]  # ("time", ...): sampled at every output time
    units: str
    long_name: str
    compute: Callable[[Sample], Any]
    attrs: Mapping[str, str] = dataclasses.field(default_factory=dict)  # further CF attributes
    dtype: str = "f8"
    coord: bool = False  # a coordinate of the dataset (time), not a data variable
    compare: bool = True  # carried into compare's dataset over law and integrator
    present: Callable[[Any], bool] | None = None  # of the conveyor: None = always

    @property
    def field(self) -> bool:
        return any(d in FIELD_DIMS for d in self.dims)

    def cf_attrs(self) -> dict[str, str]:
        return {"units": self.units, "long_name": self.long_name, **self.attrs}

    def shape(self, conv, n_samples: int) -> tuple[int, ...]:
        sizes = dim_sizes(conv)
        try:
            return (n_samples, *(sizes[d] for d in self.dims[1:]))
        except KeyError as e:
            raise ValueError(f"observable {self.name!r}: unknown dim {e.args[0]!r}; known: "
                             f"time, {', '.join(sizes)}") from None


def dim_sizes(conv) -> dict[str, int]:
    return {"node": conv.n, "element": conv.n, "drive": len(conv.drive_nodes)}


class Sample:
    """One sampled state: what an observable's function reads.  ``t, x, v, a`` are the state
    (all degrees of freedom), ``n`` the belt nodes, ``iterations`` the largest Newton count of
    a step since the last sample.  Values several observables share are computed once."""

    def __init__(self, conv, state, iterations: int):
        self.conv, self.ring, self.n = conv, conv.ring, conv.n
        self.t, self.x, self.v, self.a = state.t, state.x, state.v, state.a
        self.iterations = iterations

    @functools.cached_property
    def strains(self) -> tuple[np.ndarray, ...]:
        return self.ring.strains(self.x, self.v)

    @functools.cached_property
    def element_forces(self) -> np.ndarray:
        """(n, 1 + m): tension, then the internal residuals"""
        return self.ring.element_forces(self.x, self.v, self.strains)

    @functools.cached_property
    def energies(self) -> np.ndarray:
        """(kinetic, potential, dissipation power)"""
        return self.ring.energies(self.x, self.v, self.strains)


SAMPLED: dict[str, Observable] = {}


def register(obs: Observable) -> Observable:
    """Add (or replace) an output variable; every later run records it."""
    if not obs.dims or obs.dims[0] != "time":
        raise ValueError(f"observable {obs.name!r}: its first dim must be 'time', not {obs.dims}")
    SAMPLED[obs.name] = obs
    return obs


def unregister(name: str) -> None:
    SAMPLED.pop(name, None)


def active(conv) -> list[Observable]:
    """The observables this conveyor records, in registry order."""
    return [o for o in SAMPLED.values() if o.present is None or o.present(conv)]


def fields() -> dict[str, tuple[str, str, str]]:
    """name -> (dim, units, long_name) of the registered fields (the memory estimate's view)."""
    return {o.name: (o.dims[1], o.units, o.long_name) for o in SAMPLED.values() if o.field}


def compared() -> tuple[str, ...]:
    """The data variables compare keeps from each run."""
    return tuple(o.name for o in SAMPLED.values() if o.compare and not o.coord)


def drive_force(p: Sample) -> np.ndarray:
    return p.conv.drive_forces(p.t, p.x, p.v, p.a, p.element_forces)


def _has_takeup(conv) -> bool:
    return conv.takeup_node is not None


for _obs in (
    Observable("time", ("time",), "s", "time since the start of the run", lambda p: p.t,
               attrs={"axis": "T", "standard_name": "time"}, coord=True),
    Observable("displacement", ("time", "node"), "m", "belt displacement", lambda p: p.x[: p.n]),
    Observable("velocity", ("time", "node"), "m s-1", "belt velocity", lambda p: p.v[: p.n]),
    Observable("acceleration", ("time", "node"), "m s-2", "belt acceleration", lambda p: p.a[: p.n]),
    Observable("tension", ("time", "element"), "N", "belt tension (total, pretension included)",
               lambda p: p.element_forces[:, 0]),
    Observable("drive_force", ("time", "drive"), "N", "drive force on the belt at each drive pulley",
               drive_force),
    Observable("kinetic_energy", ("time",), "J", "kinetic energy of belt, pulleys and carriage",
               lambda p: p.energies[0], compare=False),
    Observable("potential_energy", ("time",), "J",
               "stored energy: strain, pretension work and carriage gravity",
               lambda p: p.energies[1], compare=False),
    Observable("dissipation_power", ("time",), "W", "power dissipated in the belt",
               lambda p: p.energies[2], compare=False),
    Observable("newton_iterations", ("time",), "1",
               "largest number of Newton iterations in a step since the last sample",
               lambda p: p.iterations, dtype="i4", compare=False),
    Observable("takeup_displacement", ("time",), "m",
               "take-up carriage travel (positive lengthens the loop)", lambda p: p.x[p.n],
               present=_has_takeup),
    Observable("takeup_velocity", ("time",), "m s-1", "take-up carriage velocity", lambda p: p.v[p.n],
               present=_has_takeup, compare=False),
):
    register(_obs)


@dataclasses.dataclass(frozen=True)
class RunQuantity:
    """A number of the run with a unit, stored as a scalar variable; ``compute(conv)`` gives it,
    or None when the run has none (a stop has no start time)."""

    name: str
    units: str
    long_name: str
    compute: Callable[[Any], float | None]


def _drive(key: str) -> Callable[[Any], float | None]:
    return lambda conv: conv.config.drive.get(key)  # None where the drive kind has no such key


RUN: dict[str, RunQuantity] = {q.name: q for q in (
    RunQuantity("start_time", "s", "duration of the start (drive.start_time)", _drive("start_time")),
    RunQuantity("drive_stop_time", "s", "duration of the stop (drive.stop_time)", _drive("stop_time")),
    RunQuantity("drive_kp", "N s m-1", "proportional gain of the speed controller (drive.kp)",
                _drive("kp")),
    RunQuantity("drive_ki", "N m-1", "integral gain of the speed controller (drive.ki)", _drive("ki")),
    RunQuantity("drive_gear_ratio", "1", "gear ratio of the drive (drive.gear_ratio)", _drive("gear_ratio")),
    RunQuantity("drive_pulley_radius", "m", "radius of the drive pulley (drive.pulley_radius)",
                _drive("pulley_radius")),
    RunQuantity("breaking_strength", "N", "breaking strength of the belt (belt.breaking_strength)",
                lambda conv: conv.config.belt.get("breaking_strength")),
    RunQuantity("takeup_s", "m", "loop coordinate of the take-up node",
                lambda conv: None if conv.takeup_node is None else float(conv.s_node[conv.takeup_node])),
)}


def run_values(conv) -> dict[str, tuple[float, dict[str, str]]]:
    """name -> (value, attrs) of the run quantities this run has."""
    out = {}
    for q in RUN.values():
        value = q.compute(conv)
        if value is not None:
            out[q.name] = (float(value), {"units": q.units, "long_name": q.long_name})
    return out


# The global attributes that keep a unit (their readers take them as attributes).
ATTRIBUTE_UNITS = {"dt": "s", "t_end": "s", "output_interval": "s", "element_length": "m", "length": "m",
                   "pretension": "N", "lift": "m", "secondary_resistance_C": "1", "design_speed": "m s-1",
                   "v_eps": "m s-1"}


def attribute_unit(key: str, law=None) -> str | None:
    """The unit of a run's global attribute ``key``, None if it has none; a law parameter's
    (``law_EA``) from ``law``, or from any registered law."""
    if key in ATTRIBUTE_UNITS:
        return ATTRIBUTE_UNITS[key]
    if key.startswith("law_"):
        from beltlab.derive.laws import LAWS

        laws = [law] if law is not None else LAWS.values()
        return {p.name: p.unit for one in laws for p in one.parameters}.get(key[4:])
    return None


def attribute_units(attrs: Mapping[str, Any], law=None) -> str:
    """The text of the ``attribute_units`` attribute, "dt: s, t_end: s, ...", for those in ``attrs``."""
    return ", ".join(f"{k}: {u}" for k in attrs if (u := attribute_unit(k, law)) is not None)
