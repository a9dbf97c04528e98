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

import numpy as np

from derive.assembly import CarriageForce
from experiments.errors import MISSING, ConfigError
from experiments.schema import _forbid, _require

CARRIAGE = ("mass", "position", "travel", "reeving", "inertia", "end_stop", "brake_force",
            "locked_during_stop")
OWN = {"gravity": ("friction",), "winch": ("tension", "band", "speed"),
       "hydraulic": ("tension", "band", "damping"), "fixed": ("tension",)}
ALL = sorted({k for keys in OWN.values() for k in keys} | set(CARRIAGE))
LOCK = 1000.0  # a locked carriage: a brake this many times its pull
OVERSPEED = 0.01  # a winch's gear holds: this fraction over its speed costs the whole pull


def parse(d: dict, source: str, L: float, n: int) -> dict:
    """Check the [takeup] table of its kind (the section's keys are already type-checked)."""
    kind = d["kind"]
    allowed = OWN[kind] + (CARRIAGE if kind != "fixed" else ())
    _forbid(source, "takeup", d, [k for k in ALL if k not in allowed], f"not for kind = {kind!r}")
    if kind == "fixed":
        _require(source, "takeup", d, ["tension"], "required for kind = 'fixed'")
        return d
    _require(source, "takeup", d, ["mass", "position"], f"required for kind = {kind!r} (kg, m)")
    if kind in ("winch", "hydraulic") and (d["tension"] is None) == (d["band"] is None):
        raise ConfigError(source, "takeup.tension/band", MISSING if d["tension"] is None else "both",
                          f"give exactly one for kind = {kind!r}: tension (N per strand, held) or "
                          "band = [low, high] (N per strand)")
    if kind == "winch":
        _require(source, "takeup", d, ["speed"], "required for kind = 'winch' (m/s, the winch's speed)")
    if d["band"] is not None and not 0 < d["band"][0] < d["band"][1]:
        raise ConfigError(source, "takeup.band", d["band"], "must be [low, high] with 0 < low < high (N)")
    if d["end_stop"] is not None and d["travel"] is None:
        raise ConfigError(source, "takeup.end_stop", d["end_stop"],
                          "needs takeup.travel: the stops sit at ±travel")
    pos, l = d["position"], 2 * L / n
    if not (l / 2 <= pos < L - l / 2 and 1 <= node_of(pos, l) <= n // 2 - 1):
        raise ConfigError(source, "takeup.position", pos,
                          f"must lie on the return strand, away from the drive and the tail: "
                          f"{l / 2:g} <= position < {L - l / 2:g} m (one element l = {l:g} m "
                          f"from s = 0 and s = L)")
    return {**d, "reeving": d["reeving"] or 2, "inertia": d["inertia"] or 0.0}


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


def make(tk: dict, l: float, g: float, v_eps: float, stopping: bool) -> TakeUp:
    """The take-up of a [takeup] table for elements of length ``l``; ``stopping``: a stop run."""
    kind = tk["kind"]
    if kind == "fixed":
        return TakeUp(None, tk["tension"])
    r = tk["reeving"]
    if kind == "gravity":
        pull, friction = tk["mass"] * g, tk["friction"] or 0.0
    else:
        low, high = tk["band"] or (tk["tension"], tk["tension"])
        pull, friction = r * (low + high) / 2, r * (high - low) / 2
    if stopping and tk["locked_during_stop"]:
        friction += LOCK * pull
    elif stopping and tk["brake_force"]:
        friction += tk["brake_force"]
    speed = tk["speed"] if kind == "winch" else np.inf
    carriage = CarriageForce(
        friction=friction, damping=tk["damping"] or 0.0, v_eps=v_eps,
        speed_limit=speed, limit_damping=pull / (OVERSPEED * speed) if kind == "winch" else 0.0,
        travel=tk["travel"] if tk["end_stop"] else np.inf, end_stiffness=tk["end_stop"] or 0.0)
    trivial = carriage == CarriageForce(v_eps=v_eps)
    return TakeUp(node_of(tk["position"], l), pull / r, tk["mass"] + tk["inertia"], pull, r,
                  None if trivial else carriage)
