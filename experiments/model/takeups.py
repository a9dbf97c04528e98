"""What a take-up kind of the scenario (``scenario.takeups``, data alone) gives the ring: its
node, the pretension it sets, the mass the carriage accelerates, its pull, and the carriage's
force (friction, band, damping, speed limit, end stops) as a ``derive.assembly.CarriageForce``.

- ``pull_and_friction(takeup, g)``: the carriage's constant pull and its Coulomb friction (N):
  a counterweight's M·g and rail friction; a held set point's reeving·tension, or the centre
  of its relief band with half the band as friction;
- ``carriage_terms(takeup, pull)``: the kind's other carriage terms (a winch's speed limit,
  a cylinder's damping);
- ``make(takeup, l, g, v_eps, stopping)``: the ``TakeUp`` for elements of length ``l``; in a
  stop, a ``brake_force`` or ``locked_during_stop`` adds to the friction.

A new carriage kind registers its pull with ``@pull_and_friction.register(Kind)`` (and its other
terms with ``carriage_terms``); ``docs/architecture.md`` adds one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from beltlab.derive.assembly import CarriageForce
from beltlab.experiments.scenario import takeups as kinds

LOCK = 1000.0  # a locked carriage: a brake this many times its pull
OVERSPEED = 0.01  # a winch's gear holds: this fraction over its speed costs the whole pull


@dataclass(frozen=True)
class TakeUp:
    """What a take-up gives the ring: its node, pretension and the carriage's terms."""

    node: int | None
    pretension: float  # N, uniform at rest
    mass: float = 0.0  # kg the carriage accelerates
    pull: float | None = None  # N, constant (its weight for gravity)
    reeving: float = 2.0
    carriage: CarriageForce | None = None

    def ring_fields(self) -> dict:
        return {"takeup_node": self.node, "pretension": self.pretension, "takeup_mass": self.mass,
                "takeup_weight": self.pull, "reeving": self.reeving, "carriage": self.carriage}


@functools.singledispatch
def pull_and_friction(takeup, g: float) -> tuple[float, float]:
    """The carriage's constant pull and its Coulomb friction (N).  (A kind written for the earlier
    form, with a ``pull_and_friction`` method of its own, keeps it.)"""
    method = getattr(takeup, "pull_and_friction", None)
    if method is None:
        raise NotImplementedError(f"take-up kind {takeup.kind!r}: no pull registered "
                                  "(model.takeups.pull_and_friction.register)")
    return method(g)


@pull_and_friction.register(kinds.Gravity)
def _(takeup, g):
    return takeup.mass * g, takeup.friction or 0.0


@pull_and_friction.register(kinds.Winch)
@pull_and_friction.register(kinds.Hydraulic)
def _(takeup, g):
    low, high = takeup.band or (takeup.tension, takeup.tension)
    return takeup.reeving * (low + high) / 2, takeup.reeving * (high - low) / 2


@functools.singledispatch
def carriage_terms(takeup, pull: float) -> dict:
    """The kind's carriage terms besides its pull and friction (``CarriageForce``'s fields)."""
    return {}


@carriage_terms.register(kinds.Winch)
def _(takeup, pull):
    return {"speed_limit": takeup.speed, "limit_damping": pull / (OVERSPEED * takeup.speed)}


@carriage_terms.register(kinds.Hydraulic)
def _(takeup, pull):
    return {"damping": takeup.damping or 0.0}


@functools.singledispatch
def make(takeup, l: float, g: float, v_eps: float, stopping: bool) -> TakeUp:
    """The take-up's terms for elements of length ``l``; ``stopping``: a stop run.  A carriage
    kind's, from its pull and carriage terms."""
    r = takeup.reeving
    pull, friction = pull_and_friction(takeup, g)
    if stopping and takeup.locked_during_stop:
        friction += LOCK * pull
    elif stopping and takeup.brake_force:
        friction += takeup.brake_force
    carriage = CarriageForce(friction=friction, v_eps=v_eps, **carriage_terms(takeup, pull),
                             travel=takeup.travel if takeup.end_stop else np.inf,
                             end_stiffness=takeup.end_stop or 0.0)
    trivial = carriage == CarriageForce(v_eps=v_eps)
    return TakeUp(kinds.node_of(takeup.position, l), pull / r, takeup.mass + takeup.inertia, pull, r,
                  None if trivial else carriage)


@make.register(kinds.Fixed)
def _(takeup, l, g, v_eps, stopping):
    return TakeUp(None, takeup.tension)  # no carriage: a uniform tension
