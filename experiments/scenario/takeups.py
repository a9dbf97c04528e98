"""Take-ups, one class per kind: its keys and their checks, data alone (what a kind gives the
ring, its pull, carriage force and pretension, is built in ``model.takeups``).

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

from typing import ClassVar, Literal

import numpy as np
from pydantic import model_validator

from beltlab.experiments.errors import MISSING
from beltlab.experiments.scenario.schema import boolean, choice, number, pair, strands
from beltlab.experiments.scenario.sections import Kinds, NonNegativeOr, PositiveOr, Problem, Section, checked


def _placed(position: float, L: float, n: int) -> bool:
    """Whether a carriage at ``position`` sits on a return-strand node of a ring of ``n``
    elements, away from the drive and the tail."""
    l = 2 * L / n
    return l / 2 <= position < L - l / 2 and 1 <= node_of(position, l) <= n // 2 - 1


def node_of(position: float, l: float) -> int:
    """The node a carriage at ``position`` sits on (halves round up, away from the drive)."""
    return int(np.floor(position / l + 0.5))


class _TakeUp(Section):
    toml_table: ClassVar = "takeup"
    units: ClassVar = {"tension": "N", "mass": "kg", "position": "m", "travel": "m", "reeving": "1",
                       "inertia": "kg", "end_stop": "N m-1", "brake_force": "N", "friction": "N", "band": "N",
                       "speed": "m s-1", "damping": "N s m-1"}
    kind: str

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


class Gravity(Carriage):
    kind: Literal["gravity"]
    friction: NonNegativeOr = None  # N, rail friction of a horizontal carriage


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


class Winch(_Held):
    kind: Literal["winch"]
    speed: checked(number(0), float, description="m/s, the winch's speed")


class Hydraulic(_Held):
    kind: Literal["hydraulic"]
    damping: NonNegativeOr = None  # N s/m


KINDS = {"gravity": Gravity, "winch": Winch, "hydraulic": Hydraulic, "fixed": Fixed}


def _check_kind(data: dict):
    if "kind" not in data:
        raise Problem("kind", MISSING, "required")
    if (why := choice(*KINDS)(data["kind"])) is not None:
        raise Problem("kind", data["kind"], why)


TAKEUP = Kinds(KINDS, lambda d: d.get("kind") if isinstance(d, dict) else d.kind, _check_kind)
