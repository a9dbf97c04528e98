"""Take-ups, one class per kind: each owns its keys, its pull on the carriage, its carriage
force (friction, band, damping, speed limit, end stops) and the pretension it sets.

- ``gravity``: a counterweight of ``mass`` pulls M·g (vertical; a horizontal carriage adds its
  rail ``friction``, N);
- ``winch``: a tension set point ``tension`` (N per strand) held continuously, or, with
  ``band = [low, high]``, on–off: the drum is braked while the tension is inside the band and
  runs outside it, which bounds the tension to the band (a Coulomb force of half the band about
  its centre); the winch pays out or hauls in at no more than ``speed`` (m/s), beyond which its
  gear holds (1 % over the speed costs the whole pull);
- ``hydraulic``: a cylinder at ``tension`` (or the centre of its relief ``band``) with viscous
  ``damping`` (N·s/m);
- ``fixed``: no carriage, a uniform ``tension``.

Every carriage kind hangs on ``reeving`` strands, may have elastic ``end_stop`` springs (N/m)
beyond ±``travel``, and in a stop (mode = "coast" or action = "stop") a ``brake_force`` (N, a
capstan) or ``locked_during_stop`` (a brake 1000× the pull: it creeps below 1e-5 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from pydantic import model_validator

from beltlab.derive.assembly import CarriageForce
from beltlab.experiments.errors import MISSING
from beltlab.experiments.scenario.schema import boolean, choice, number, pair, strands
from beltlab.experiments.scenario.sections import Kinds, NonNegativeOr, PositiveOr, Problem, Section, checked

LOCK = 1000.0  # a locked carriage: a brake this many times its pull
OVERSPEED = 0.01  # a winch's gear holds: this fraction over its speed costs the whole pull


def _placed(position: float, L: float, n: int) -> bool:
    """Whether a carriage at ``position`` sits on a return-strand node of a ring of ``n``
    elements, away from the drive and the tail."""
    l = 2 * L / n
    return l / 2 <= position < L - l / 2 and 1 <= node_of(position, l) <= n // 2 - 1


def node_of(position: float, l: float) -> int:
    """The node a carriage at ``position`` sits on (halves round up, away from the drive)."""
    return int(np.floor(position / l + 0.5))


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


class _TakeUp(Section):
    toml_table: ClassVar = "takeup"
    units: ClassVar = {"tension": "N", "mass": "kg", "position": "m", "travel": "m", "reeving": "1",
                       "inertia": "kg", "end_stop": "N m-1", "brake_force": "N", "friction": "N", "band": "N",
                       "speed": "m s-1", "damping": "N s m-1"}
    kind: str

    def make(self, l: float, g: float, v_eps: float, stopping: bool) -> TakeUp:
        """The take-up's terms for elements of length ``l``; ``stopping``: a stop run."""
        raise NotImplementedError

    @classmethod
    def misplaced(cls, key: str) -> str | None:
        owners = [name for name, c in KINDS.items() if key in c.model_fields]
        kind = cls.model_fields["kind"].annotation.__args__[0]
        if not owners:
            return None
        return f"not for kind = {kind!r}; only for kind = {' or '.join(map(repr, owners))}"


class Fixed(_TakeUp):
    """No carriage: a uniform ``tension``."""

    kind: Literal["fixed"]
    tension: checked(number(0), float, description="N, uniform")

    def make(self, l, g, v_eps, stopping):
        return TakeUp(None, self.tension)


class Carriage(_TakeUp):
    """A carriage of ``mass`` at ``position`` on the return strand, hung on ``reeving`` strands."""

    mass: checked(number(0), float, description="kg")
    position: checked(number(0), float, description="m along the return strand from the drive")
    travel: PositiveOr = None  # m each way to the end stops
    reeving: checked(strands, float) = 2.0
    inertia: NonNegativeOr = 0.0  # kg that moves with the carriage but does not weigh
    end_stop: PositiveOr = None  # N/m beyond ±travel
    brake_force: PositiveOr = None  # N, in a stop
    locked_during_stop: checked(boolean, bool | None) = None

    def pull_and_friction(self, g: float) -> tuple[float, float]:
        raise NotImplementedError

    @model_validator(mode="after")
    def _carriage(self, info):
        if self.end_stop is not None and self.travel is None:
            raise Problem("end_stop", self.end_stop, "needs takeup.travel: the stops sit at ±travel")
        L, n = info.context["L"], info.context["n"]
        pos, l = self.position, 2 * L / n
        if not _placed(pos, L, n):
            fewest = next((m for m in range(4, 1 << 20, 2) if _placed(pos, L, m)), None)
            hint = f"; {fewest} or more elements place it there" if fewest is not None and fewest > n else ""
            raise Problem("position", pos, f"must lie on the return strand, away from the drive and the "
                          f"tail: {l / 2:g} <= position < {L - l / 2:g} m (one element l = {l:g} m "
                          f"from s = 0 and s = L, with {n} elements){hint}")
        return self

    def make(self, l, g, v_eps, stopping):
        r = self.reeving
        pull, friction = self.pull_and_friction(g)
        if stopping and self.locked_during_stop:
            friction += LOCK * pull
        elif stopping and self.brake_force:
            friction += self.brake_force
        carriage = CarriageForce(friction=friction, v_eps=v_eps, **self.carriage_terms(pull),
                                 travel=self.travel if self.end_stop else np.inf,
                                 end_stiffness=self.end_stop or 0.0)
        trivial = carriage == CarriageForce(v_eps=v_eps)
        return TakeUp(node_of(self.position, l), pull / r, self.mass + self.inertia, pull, r,
                      None if trivial else carriage)

    def carriage_terms(self, pull: float) -> dict:
        return {}


class Gravity(Carriage):
    kind: Literal["gravity"]
    friction: NonNegativeOr = None  # N, rail friction of a horizontal carriage

    def pull_and_friction(self, g):
        return self.mass * g, self.friction or 0.0


class _Held(Carriage):
    """A set point ``tension`` held, or a relief ``band`` = [low, high] (N per strand)."""

    tension: PositiveOr = None
    band: checked(pair("low", "high"), tuple[float, float] | None) = None

    @model_validator(mode="after")
    def _set_point(self):
        if (self.tension is None) == (self.band is None):
            raise Problem("tension/band", MISSING if self.tension is None else "both",
                          f"give exactly one for kind = {self.kind!r}: tension (N per strand, held) or "
                          "band = [low, high] (N per strand)")
        if self.band is not None and not 0 < self.band[0] < self.band[1]:
            raise Problem("band", list(self.band), "must be [low, high] with 0 < low < high (N)")
        return self

    def pull_and_friction(self, g):
        low, high = self.band or (self.tension, self.tension)
        return self.reeving * (low + high) / 2, self.reeving * (high - low) / 2


class Winch(_Held):
    kind: Literal["winch"]
    speed: checked(number(0), float, description="m/s, the winch's speed")

    def carriage_terms(self, pull):
        return {"speed_limit": self.speed, "limit_damping": pull / (OVERSPEED * self.speed)}


class Hydraulic(_Held):
    kind: Literal["hydraulic"]
    damping: NonNegativeOr = None  # N s/m

    def carriage_terms(self, pull):
        return {"damping": self.damping or 0.0}


KINDS = {"gravity": Gravity, "winch": Winch, "hydraulic": Hydraulic, "fixed": Fixed}


def _check_kind(data: dict):
    if "kind" not in data:
        raise Problem("kind", MISSING, "required")
    if (why := choice(*KINDS)(data["kind"])) is not None:
        raise Problem("kind", data["kind"], why)


TAKEUP = Kinds(KINDS, lambda d: d.get("kind") if isinstance(d, dict) else d.kind, _check_kind)
