"""Conveyor configs: TOML → validated dataclasses.  One validation layer for files and flags.

Every error names the source, the key, the value and what is allowed.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
import warnings
import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import integrators
from derive.laws import LAWS, ParameterError, make_law
from experiments.errors import MISSING, ConfigError

PROFILES = ("linear", "harrison", "nordell", "parabolic", "s-curve", "piecewise")
DEFAULT_NAME = "dt1307"


# -- checks: each returns None when the value is allowed, else what is allowed ------------
def number(lo: float | None = None, strict: bool = True, hi: float | None = None):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return "must be a finite number"
        if lo is not None and (v <= lo if strict else v < lo):
            return f"must be {'>' if strict else '>='} {lo:g}"
        if hi is not None and v >= hi:
            return f"must be < {hi:g}"
        return None
    return check


def choice(*options):
    def check(v):
        ok = isinstance(v, str) and v in options
        return None if ok else "must be one of " + ", ".join(map(repr, options))
    return check


def known_law(v):
    return None if isinstance(v, str) and v in LAWS else "must be one of " + ", ".join(map(repr, LAWS))


def even_elements(v):
    if isinstance(v, bool) or not isinstance(v, int):
        return "must be a whole number"
    return None if v >= 4 and v % 2 == 0 else "must be an even whole number >= 4"


def strands(v):
    ok = isinstance(v, int) and not isinstance(v, bool) and v >= 2 and v % 2 == 0
    return None if ok else "must be an even whole number >= 2 (belt strands the carriage hangs on)"


def boolean(v):
    return None if isinstance(v, bool) else "must be true or false"


def text(v):
    return None if isinstance(v, str) and v else "must be a non-empty string"


def table(v):
    return None if isinstance(v, dict) else "must be a table"


def _not_pairs(v, first: str, second: str) -> str | None:
    """Why ``v`` is not a list of at least two [first, second] pairs of finite numbers, or None."""
    ok = isinstance(v, list) and len(v) >= 2 and all(
        isinstance(p, list) and len(p) == 2 and number()(p[0]) is None and number()(p[1]) is None
        for p in v)
    return None if ok else f"must be a list of at least two [{first}, {second}] pairs of finite numbers"


def _increasing(xs) -> bool:
    return all(b > a for a, b in zip(xs, xs[1:], strict=False))


def time_series(value: str, from_rest: bool):
    """A list of [t, value] pairs with times from 0, increasing; ``from_rest``: speeds from 0, >= 0."""
    def check(v):
        if (why := _not_pairs(v, "t", value)) is not None:
            return why
        t = [p[0] for p in v]
        if from_rest and (t[0] != 0 or v[0][1] != 0):
            return "must start at [0, 0]: the belt starts from rest"
        if t[0] != 0 or not _increasing(t):
            return "times must start at 0 and increase strictly"
        if from_rest and any(p[1] < 0 for p in v):
            return "speeds must be >= 0"
        return None
    return check


def speed_curve(v):
    """[[v, R], ...]: speeds from 0, increasing strictly; resistances >= 0."""
    if (why := _not_pairs(v, "v", "R")) is not None:
        return why
    if v[0][0] != 0 or not _increasing([p[0] for p in v]):
        return "speeds (m/s) must start at 0 and increase strictly"
    return None if all(p[1] >= 0 for p in v) else "resistances (N) must be >= 0"


def elevation_points(v):
    if (why := _not_pairs(v, "x", "z")) is not None:
        return why
    return None if _increasing([p[0] for p in v]) else "x must increase strictly"


def tables(v):
    ok = isinstance(v, list) and len(v) > 0 and all(isinstance(d, dict) for d in v)
    return None if ok else "must be an array of tables ([[...]] entries)"


def fraction(v):
    if (why := number(0)(v)) is not None:
        return why
    return None if v <= 1 else "must be in (0, 1]"


def torque_curve(v):
    """[[rpm, N·m], ...] from standstill, speeds increasing, the torque not rising past its maximum."""
    if (why := _not_pairs(v, "rpm", "N m")) is not None:
        return why
    rpm, T = [p[0] for p in v], [p[1] for p in v]
    if rpm[0] != 0 or not _increasing(rpm):
        return "motor speeds (rpm) must start at 0 and increase strictly"
    top = T.index(max(T))
    rising = [v[k + 1] for k in range(top, len(T) - 1) if T[k + 1] > T[k]]
    if rising:
        return (f"torque must not rise beyond the breakdown torque {T[top]:g} N m at {rpm[top]:g} rpm "
                f"(the operating branch falls with speed); rises again at {rising[0]}")
    return None


OPTIONAL = None  # default of an optional key

# Keys of one drive unit; in a [[drive]] array the first table also holds the drive's mode keys.
DRIVE_UNIT = {"position": (number(0, strict=False), OPTIONAL), "inertia": (number(0, strict=False), 0.0),
              "share": (number(0), OPTIONAL), "max_force": (number(0), OPTIONAL),
              "delay": (number(0, strict=False), 0.0),
              "wrap_angle": (number(0, hi=720.0001), OPTIONAL), "friction": (number(0), OPTIONAL)}

LOAD_SECTION = {"start": (number(0, strict=False), MISSING), "end": (number(0), MISSING),
                "load": (number(0, strict=False), MISSING)}

UNITS = {  # SI units of the numeric keys, for outputs that carry config values
    "conveyor.length": "m", "conveyor.gravity": "m s-2", "belt.mass": "kg m-1",
    "belt.breaking_strength": "N", "carry.idlers": "kg m-1", "carry.load": "kg m-1",
    "carry.resistance": "N", "return.idlers": "kg m-1", "return.resistance": "N",
    "drive.speed": "m s-1", "drive.start_time": "s", "drive.inertia": "kg", "takeup.mass": "kg",
    "drive.stop_time": "s", "drive.nominal_force": "N", "drive.slip": "1", "drive.start_factor": "1", "drive.kp": "N s m-1", "drive.ki": "N m-1", "drive.max_force": "N",
    "drive.brake_force": "N", "drive.pulley_radius": "m", "drive.gear_ratio": "1",
    "takeup.position": "m", "takeup.tension": "N", "takeup.inertia": "kg", "takeup.reeving": "1", "simulation.dt": "s", "simulation.t_end": "s",
    "simulation.output_interval": "s", "simulation.v_eps": "m s-1", "dt": "s", "t_end": "s",
}

# The speed-dependent running resistance of a strand (besides resistance and friction).
RUNNING = {"resistance_curve": (speed_curve, OPTIONAL), "resistance_model": (choice("indentation"), OPTIONAL),
           "idler_diameter": (number(0), OPTIONAL), "idler_drag": (number(0, strict=False), OPTIONAL),
           "flexure": (number(0, strict=False), OPTIONAL), "breakaway_speed": (number(0), OPTIONAL)}
RESISTANCE_KEYS = ("resistance", "friction", "resistance_curve", "resistance_model")

SCHEMA: dict[str, dict[str, tuple[Any, Any]]] = {  # section -> key -> (check, default)
    "conveyor": {"length": (number(0), MISSING), "elements": (even_elements, MISSING),
                 "name": (text, "conveyor"), "gravity": (number(0), 9.81),
                 "C": (number(1, strict=False), 1.0), "max_sag": (number(0, hi=0.1), 0.01)},
    "belt": {"law": (known_law, MISSING), "mass": (number(0), MISSING),
             "breaking_strength": (number(0), OPTIONAL), "parameters": (table, MISSING),
             "width": (number(0), OPTIONAL), "cover": (table, OPTIONAL)},
    "carry": {"idlers": (number(0, strict=False), 0.0), "load": (number(0, strict=False), 0.0),
              "lift": (number(), OPTIONAL), "elevation": (elevation_points, OPTIONAL),
              "load_section": (tables, OPTIONAL), "idler_spacing": (number(0), OPTIONAL),
              "resistance": (number(0, strict=False), OPTIONAL),
              "friction": (number(0, strict=False), OPTIONAL), **RUNNING},
    "return": {"idlers": (number(0, strict=False), 0.0), "idler_spacing": (number(0), OPTIONAL),
               "resistance": (number(0, strict=False), OPTIONAL),
               "friction": (number(0, strict=False), OPTIONAL), **RUNNING},
    "drive": {"mode": (choice("velocity", "coast", "torque", "controlled", "coupling"), "velocity"),
              "nominal_force": (number(0), OPTIONAL), "slip": (number(0, hi=1), OPTIONAL),
              "start_factor": (number(1), OPTIONAL),
              "action": (choice("start", "stop"), "start"), "speed": (number(0), MISSING),
              "force": (time_series("F", from_rest=False), OPTIONAL), "brake_force": (number(0), OPTIONAL),
              "brake_delay": (number(0, strict=False), 0.0),
              "start_time": (number(0), OPTIONAL), "stop_time": (number(0), OPTIONAL),
              "profile": (choice(*PROFILES), "linear"),
              "points": (time_series("v", from_rest=True), OPTIONAL), "jerk": (number(0), OPTIONAL),
              "kp": (number(0), OPTIONAL), "ki": (number(0), OPTIONAL),
              "torque_curve": (torque_curve, OPTIONAL), "gear_ratio": (number(0), OPTIONAL),
              "pulley_radius": (number(0), OPTIONAL), "efficiency": (fraction, OPTIONAL),
              **DRIVE_UNIT},
    "takeup": {"kind": (choice("gravity", "fixed"), MISSING), "mass": (number(0), OPTIONAL),
               "position": (number(0), OPTIONAL), "tension": (number(0), OPTIONAL),
               "travel": (number(0), OPTIONAL), "reeving": (strands, OPTIONAL),
               "inertia": (number(0, strict=False), OPTIONAL)},
    "simulation": {"integrator": (choice(*integrators.REGISTRY), "wilson"), "dt": (number(0), MISSING),
                   "t_end": (number(0), MISSING), "output_interval": (number(0), MISSING),
                   "v_eps": (number(0), 0.01), "compiled": (boolean, True)},
}


@dataclass(frozen=True)
class Strand:
    idlers: float
    load: float
    resistance: float | None
    friction: float | None
    lift: float = 0.0  # m the strand rises from its start to its end (carry: tail to head)
    idler_spacing: float | None = None  # m, for the sag check
    elevation: tuple | None = None  # ((x, z), ...) m along the carry strand from the tail
    load_sections: tuple = ()  # ((start, end, load), ...) m from the tail, kg/m
    curve: tuple | None = None  # ((v, R), ...) m/s, N: the strand total against speed
    model: str | None = None  # "indentation": from the cover rubber's law
    idler_diameter: float | None = None  # m
    idler_drag: float = 0.0  # N per idler set, bearing and seal drag
    flexure: float = 0.0  # belt and bulk flexure, N per N of weight on the idlers
    breakaway_speed: float | None = None  # m/s, over which the parts that do not depend on speed rise


@dataclass(frozen=True)
class Config:
    source: str
    text: str
    overrides: dict
    conveyor: dict
    belt: dict
    carry: Strand
    return_: Strand
    drive: dict
    takeup: dict
    simulation: dict
    integrator_options: dict
    drives: tuple = ()  # per drive: position, node, inertia, share, max_force, delay, wrap_angle, friction
    raw: dict | None = None  # the validated tables as given, for :func:`replace`


def _suggest(key: str, valid) -> str:
    close = difflib.get_close_matches(key, list(valid), n=1)
    return f"unknown key{f'; did you mean {close[0]!r}?' if close else ''} valid: {', '.join(valid)}"


def _section(raw: dict, name: str, source: str, extra_ok=()) -> dict:
    data = raw.get(name, {})
    if not isinstance(data, dict):
        raise ConfigError(source, f"[{name}]", data, "must be a table")
    return _table(data, SCHEMA[name], name, source, extra_ok)


def _table(data: dict, schema: dict, prefix: str, source: str, extra_ok=()) -> dict:
    """Check one table against its schema; errors name ``prefix.key``."""
    out = {}
    for key, value in data.items():
        if key not in schema:
            if key in extra_ok:
                out[key] = value
                continue
            raise ConfigError(source, f"{prefix}.{key}", value, _suggest(key, [*schema, *extra_ok]))
    for key, (check, default) in schema.items():
        value = data.get(key, default)
        if value is MISSING:
            raise ConfigError(source, f"{prefix}.{key}", MISSING, "required")
        if value is not None and (why := check(value)) is not None:
            raise ConfigError(source, f"{prefix}.{key}", value, why)
        out[key] = float(value) if isinstance(value, int) and check is not even_elements and \
            not isinstance(value, bool) else value
    return out


def _strand(raw: dict, name: str, source: str) -> Strand:
    d = _section(raw, name, source)
    given = {k: d[k] for k in RESISTANCE_KEYS if d[k] is not None}
    if len(given) != 1:
        raise ConfigError(source, f"{name}.{'/'.join(given or RESISTANCE_KEYS[:2])}", given or MISSING,
                          "give exactly one: resistance (strand total, N), friction (DIN 22101 "
                          "coefficient f), resistance_curve ([[v, R], ...]) or resistance_model")
    model = d["resistance_model"]
    parts = ("idler_diameter", "idler_drag", "flexure", "breakaway_speed")
    if model is None:
        _forbid(source, name, d, parts, "only with resistance_model = 'indentation'")
    else:
        _require(source, name, d, ["idler_diameter", "idler_spacing"],
                 "required with resistance_model = 'indentation' (m)")
        if (d["idler_drag"] or d["flexure"]) and d["breakaway_speed"] is None:
            raise ConfigError(source, f"{name}.breakaway_speed", MISSING,
                              "required with idler_drag or flexure: the speed (m/s) over which the "
                              "parts that do not depend on speed rise from 0")
    curve = None if d["resistance_curve"] is None else tuple(tuple(map(float, p)) for p in d["resistance_curve"])
    return Strand(d["idlers"], d.get("load", 0.0), d["resistance"], d["friction"], d.get("lift") or 0.0,
                  d["idler_spacing"], curve=curve, model=model, idler_diameter=d["idler_diameter"],
                  idler_drag=d["idler_drag"] or 0.0, flexure=d["flexure"] or 0.0,
                  breakaway_speed=d["breakaway_speed"])


def _carry(raw: dict, source: str, L: float) -> Strand:
    """The carry strand, with its elevation profile and load sections checked against L."""
    strand = _strand(raw, "carry", source)
    d = raw.get("carry", {})
    if abs(strand.lift) >= L:
        raise ConfigError(source, "carry.lift", strand.lift, f"must be smaller in size than length = {L:g} m")
    points = d.get("elevation")
    if points is not None:
        if d.get("lift") is not None:
            raise ConfigError(source, "carry.lift", d["lift"],
                              "give lift or elevation, not both (lift is the two-point profile)")
        outside = [p for p in points if not 0 <= p[0] <= L]
        if outside or points[0][0] != 0 or points[-1][0] != L:
            raise ConfigError(source, "carry.elevation", outside[0] if outside else points,
                              f"x must run from 0 (tail) to length = {L:g} m (head), within [0, {L:g}]")
        steep = [q for p, q in zip(points, points[1:], strict=False) if abs(q[1] - p[1]) >= q[0] - p[0]]
        if steep:
            raise ConfigError(source, "carry.elevation", steep[0],
                              "a rise must be smaller than its distance along the belt (|dz| < dx)")
        elevation = tuple((float(x), float(z)) for x, z in points)
        strand = dataclasses.replace(strand, elevation=elevation, lift=elevation[-1][1] - elevation[0][1])
    sections = []
    for k, table_ in enumerate(d.get("load_section") or []):
        key = f"carry.load_section[{k}]"
        sec = _table(table_, LOAD_SECTION, key, source)
        if sec["start"] >= L:
            raise ConfigError(source, f"{key}.start", sec["start"],
                              f"must be < length = {L:g} m (m along the carry strand from the tail)")
        if not sec["start"] < sec["end"] <= L:
            raise ConfigError(source, f"{key}.end", sec["end"],
                              f"must be > start = {sec['start']:g} m and <= length = {L:g} m "
                              "(m along the carry strand from the tail)")
        sections.append((sec["start"], sec["end"], sec["load"]))
    if sections and strand.friction is None and strand.model is None:
        key = "resistance" if strand.resistance is not None else "resistance_curve"
        raise ConfigError(source, f"carry.{key}", getattr(strand, key if key == "resistance" else "curve"),
                          "load_section needs a resistance that follows the load: carry.friction "
                          "(DIN 22101) or resistance_model, not a strand total")
    return dataclasses.replace(strand, load_sections=tuple(sections))


def _forbid(source, section, d, keys, why):
    for k in keys:
        if d.get(k) is not None:
            raise ConfigError(source, f"{section}.{k}", d[k], why)


def _require(source, section, d, keys, why):
    for k in keys:
        if d.get(k) is None:
            raise ConfigError(source, f"{section}.{k}", MISSING, why)


def _drives(raw: dict, source: str, L: float, n: int) -> tuple[dict, tuple]:
    """The drive's mode keys (the single [drive] table or the first [[drive]]) and every drive unit."""
    tables_ = raw.get("drive", {})
    if isinstance(tables_, list):
        if (why := tables(tables_)) is not None:
            raise ConfigError(source, "[[drive]]", tables_, why)
    else:
        tables_ = [tables_]
    drive = _section({"drive": tables_[0]}, "drive", source)
    names = ["drive"] + [f"drive[{i}]" for i in range(1, len(tables_))]
    units_ = [drive] + [_table(t, {**DRIVE_UNIT, "position": (DRIVE_UNIT["position"][0], MISSING)}, name,
                               source) for t, name in zip(tables_[1:], names[1:], strict=True)]
    mode, action = drive["mode"], drive["action"]
    if len(units_) > 1 and mode not in ("controlled", "coast"):
        raise ConfigError(source, "[[drive]]", f"{len(units_)} drives", f"several drives need mode = "
                          f"'controlled' (one speed controller shares its demand) or 'coast', not {mode!r}")
    tracked = mode in ("velocity", "controlled", "coupling")  # the drive (or its motor) follows a profile
    if not tracked:  # the drive pulley is free: the profile keys do not apply
        _forbid(source, "drive", drive, ["start_time", "points", "jerk"], f"not for mode = {mode!r}")
        drive["start_time"] = 0.0
        drive["profile"] = mode
    if action == "stop":
        if mode != "controlled":
            raise ConfigError(source, "drive.action", action, "'stop' is for mode = 'controlled' "
                              "(mode = 'coast' is the uncontrolled stop)")
        _forbid(source, "drive", drive, ["start_time"], "not for action = 'stop': give stop_time")
        _require(source, "drive", drive, ["stop_time"], "required for action = 'stop' (s, speed to 0)")
        ramp = "stop_time"
    else:
        _forbid(source, "drive", drive, ["stop_time"], "only for action = 'stop'")
        if tracked:
            _require(source, "drive", drive, ["start_time"], f"required for mode = {mode!r}")
        ramp = "start_time"
    if mode == "torque":
        if (drive["force"] is None) == (drive["torque_curve"] is None):
            raise ConfigError(source, "drive.force/torque_curve", MISSING if drive["force"] is None else
                              "both", "give exactly one for mode = 'torque': force = [[t, F], ...] (s, N) "
                              "or torque_curve = [[rpm, T], ...] (motor speed, N m)")
    else:
        _forbid(source, "drive", drive, ["force", "torque_curve"], "only for mode = 'torque'")
    if drive["torque_curve"] is not None:
        _require(source, "drive", drive, ["gear_ratio", "pulley_radius"], "required with torque_curve")
    else:
        _forbid(source, "drive", drive, ["gear_ratio", "pulley_radius", "efficiency"],
                "only with torque_curve")
    drive["efficiency"] = drive["efficiency"] or 1.0
    coupling_keys = ["nominal_force", "slip", "start_factor"]
    if mode == "coupling":
        _require(source, "drive", drive, coupling_keys, "required for mode = 'coupling' (N, slip at the "
                 "nominal force, stall force / nominal force)")
    else:
        _forbid(source, "drive", drive, coupling_keys, "only for mode = 'coupling'")
    if mode == "controlled":
        _require(source, "drive", drive, ["kp", "ki"], "required for mode = 'controlled' (N s/m, N/m)")
    else:
        _forbid(source, "drive", drive, ["kp", "ki"], "only for mode = 'controlled'")
    if mode != "coast":
        _forbid(source, "drive", drive, ["brake_force"], "only for mode = 'coast' (a braked stop)")
    if drive["profile"] == "piecewise":
        _require(source, "drive", drive, ["points"], "required for profile = 'piecewise'")
        if drive["points"][-1][0] > drive[ramp] or drive["points"][-1][1] != drive["speed"]:
            raise ConfigError(source, "drive.points", drive["points"][-1],
                              f"the last point must be [t <= {ramp}, speed] = "
                              f"[<= {drive[ramp]:g}, {drive['speed']:g}]")
    else:
        _forbid(source, "drive", drive, ["points"], "only for profile = 'piecewise'")
    if drive["profile"] == "s-curve":
        _require(source, "drive", drive, ["jerk"], "required for profile = 's-curve' (m/s3)")
        least = 4 * drive["speed"] / drive[ramp] ** 2
        if drive["jerk"] < least:
            raise ConfigError(source, "drive.jerk", drive["jerk"],
                              f"must be >= 4·speed/{ramp}² = {least:.4g} m/s3 to reach the speed "
                              f"within {ramp}")
    else:
        _forbid(source, "drive", drive, ["jerk"], "only for profile = 's-curve'")
    return drive, _units(source, units_, names, drive, L, n)


def _units(source, units_, names, drive, L, n) -> tuple:
    """Drive units: positions snapped to distinct nodes, shares summing to 1, checks paired."""
    l, mode = 2 * L / n, drive["mode"]
    if drive["position"] not in (None, 0.0):
        raise ConfigError(source, "drive.position", drive["position"], "the first drive is the head drive "
                          "at s = 0 (the loop coordinate starts at its exit)")
    if drive["delay"]:
        raise ConfigError(source, "drive.delay", drive["delay"],
                          "the first drive starts the reference at t = 0; delay the others")
    taken, out = {}, []
    for u, name in zip(units_, names, strict=True):
        pos = u["position"] or 0.0
        if pos >= 2 * L:
            raise ConfigError(source, f"{name}.position", pos,
                              f"must be a loop coordinate in [0, {2 * L:g}) m")
        node = round(pos / l) % n
        if abs(pos - round(pos / l) * l) > l / 4:
            warnings.warn(f"{source}: {name}.position = {pos:g} m is placed on node {node} at "
                          f"s = {node * l:g} m (elements of {l:g} m)", stacklevel=4)
        if node in taken:
            raise ConfigError(source, f"{name}.position", pos, f"snaps to node {node} (s = {node * l:g} m), "
                              f"the node of {taken[node]}; drives need distinct nodes (l = {l:g} m)")
        taken[node] = name if name != "drive" else "the head drive"
        if (u["wrap_angle"] is None) != (u["friction"] is None):
            given = "wrap_angle" if u["friction"] is None else "friction"
            missing = "friction" if given == "wrap_angle" else "wrap_angle"
            raise ConfigError(source, f"{name}.{missing}", MISSING,
                              f"required with {name}.{given}: the slip check needs both (degrees, mu)")
        if mode != "controlled":
            _forbid(source, name, u, ["share", "max_force"], "only for mode = 'controlled'")
            if u["delay"]:
                raise ConfigError(source, f"{name}.delay", u["delay"], "only for mode = 'controlled'")
        elif drive["action"] == "stop" and u["delay"]:
            raise ConfigError(source, f"{name}.delay", u["delay"],
                              "a start delay: every drive runs when a stop begins")
        out.append({"position": pos, "node": node, **{k: u[k] for k in DRIVE_UNIT if k != "position"}})
    shares = [u["share"] for u in out]
    if any(s is not None for s in shares):
        for u, name in zip(out, names, strict=True):
            if u["share"] is None:
                raise ConfigError(source, f"{name}.share", MISSING, "give share on every drive or on none "
                                  "(none: equal shares)")
        if abs(sum(shares) - 1) > 1e-6:
            raise ConfigError(source, f"{names[-1]}.share", shares[-1],
                              f"the shares must sum to 1 (they sum to {sum(shares):.6g})")
    else:
        for u in out:
            u["share"] = 1.0 / len(out)
    return tuple(out)


def _cover(belt: dict, strands, source: str) -> None:
    """The bottom cover's law, for strands whose resistance comes from it (``belt.cover``)."""
    wanted = [s_ for s_ in strands if s_.model == "indentation"]
    if belt["cover"] is not None:
        from experiments.cover import parse_cover

        belt["cover_object"] = parse_cover(belt["cover"], source)
    elif wanted:
        raise ConfigError(source, "belt.cover", MISSING, "required with resistance_model = 'indentation': "
                          "the bottom cover's law, parameters (Pa, Pa s) and thickness (m)")
    if wanted and belt["width"] is None:
        raise ConfigError(source, "belt.width", MISSING,
                          "required with resistance_model = 'indentation' (m, the contact width)")


def validate(raw: dict, source: str, text: str = "", overrides: dict | None = None,
             file_integrator: str | None = None) -> Config:
    for name in raw:
        if name not in SCHEMA:
            raise ConfigError(source, f"[{name}]", raw[name], _suggest(name, list(SCHEMA)))
    conveyor = _section(raw, "conveyor", source)
    L, n = conveyor["length"], conveyor["elements"]
    belt = _section(raw, "belt", source)
    try:
        belt["law_object"] = make_law(belt["law"], belt["parameters"])
    except ParameterError as e:
        raise ConfigError(source, f"belt.parameters.{e.key}", MISSING if e.value is None else e.value,
                          e.allowed) from None
    carry = _carry(raw, source, L)
    return_ = _strand(raw, "return", source)
    _cover(belt, (carry, return_), source)
    drive, drives = _drives(raw, source, L, n)
    takeup = _section(raw, "takeup", source)
    if takeup["kind"] == "gravity":
        _require(source, "takeup", takeup, ["mass", "position"], "required for kind = 'gravity'")
        _forbid(source, "takeup", takeup, ["tension"], "only for kind = 'fixed'")
        takeup["reeving"] = takeup["reeving"] or 2
        takeup["inertia"] = takeup["inertia"] or 0.0
        pos, l = takeup["position"], 2 * L / n
        if not (l / 2 <= pos < L - l / 2):
            raise ConfigError(source, "takeup.position", pos,
                              f"must lie on the return strand, away from the drive and the tail: "
                              f"{l / 2:g} <= position < {L - l / 2:g} m (one element l = {l:g} m "
                              f"from s = 0 and s = L)")
    else:
        _require(source, "takeup", takeup, ["tension"], "required for kind = 'fixed'")
        _forbid(source, "takeup", takeup, ["mass", "position", "travel", "reeving", "inertia"],
                "only for kind = 'gravity'")
    sim_raw = raw.get("simulation", {})
    name = sim_raw.get("integrator", SCHEMA["simulation"]["integrator"][1])
    if (why := SCHEMA["simulation"]["integrator"][0](name)) is not None:
        raise ConfigError(source, "simulation.integrator", name, why)
    # Options: [simulation.<integrator>] tables, and plain keys for the file's own integrator.
    file_name = file_integrator or name
    tables = sorted(k for k in sim_raw if k in integrators.REGISTRY)
    sim = _section(raw, "simulation", source,
                   extra_ok=sorted(integrators.REGISTRY[file_name].options) + tables)
    plain = {k: sim.pop(k) for k in list(sim) if k not in SCHEMA["simulation"] and k not in tables}
    options = {k: sim.pop(k) for k in tables}
    options[file_name] = {**plain, **options.get(file_name, {})}
    for stepper_name, opts in options.items():
        prefix = "simulation" if stepper_name == file_name and stepper_name not in tables else \
            f"simulation.{stepper_name}"
        if not isinstance(opts, dict):
            raise ConfigError(source, prefix, opts, "must be a table of integrator options")
        try:
            integrators.REGISTRY[stepper_name].validate(opts)
        except integrators.OptionError as e:
            raise ConfigError(source, f"{prefix}.{e.key}", e.value, e.allowed) from None
    opts = options.get(name, {})
    if sim["dt"] > sim["output_interval"]:
        raise ConfigError(source, "simulation.dt", sim["dt"],
                          f"must be <= output_interval = {sim['output_interval']:g} s")
    if sim["output_interval"] > sim["t_end"]:
        raise ConfigError(source, "simulation.output_interval", sim["output_interval"],
                          f"must be <= t_end = {sim['t_end']:g} s")
    return Config(source, text, dict(overrides or {}), conveyor, belt, carry,
                  return_, drive, takeup, sim, opts, drives, copy.deepcopy(raw))


def replace(cfg: Config, changes: dict[str, Any], source: str | None = None) -> Config:
    """A new config with ``changes`` applied and validated again: dotted keys such as
    ``"belt.parameters.eta"`` or ``"drive.profile"`` (the first ``[[drive]]`` table), a value of
    None removes the key.  Errors name ``source`` (default: the config's own)."""
    raw = copy.deepcopy(cfg.raw)
    for key, value in changes.items():
        *path, last = key.split(".")
        table_ = raw
        for part in path:
            table_ = table_.setdefault(part, {})
            if isinstance(table_, list) and table_ and isinstance(table_[0], dict):
                table_ = table_[0]
            if not isinstance(table_, dict):
                raise ConfigError(source or cfg.source, key, value, f"{part} is not a table")
        if value is None:
            table_.pop(last, None)
        else:
            table_[last] = value
    return validate(raw, source or cfg.source, cfg.text, {**cfg.overrides, **changes},
                    raw.get("simulation", {}).get("integrator", "wilson"))


FLAGS = {"law": ("belt", "law"), "integrator": ("simulation", "integrator"),
         "dt": ("simulation", "dt"), "t_end": ("simulation", "t_end"),
         "elements": ("conveyor", "elements")}


def loads(text_: str, source: str = "<string>", overrides: dict | None = None) -> Config:
    """Validate TOML text; see :func:`load`."""
    try:
        raw = tomllib.loads(text_)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(source, "TOML", "", f"is not valid TOML ({e})") from None
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    law = overrides.pop("law", None)
    if law is not None and (why := SCHEMA["belt"]["law"][0](law)) is not None:
        raise ConfigError("command line", "--law", law, why)
    file_integrator = raw.get("simulation", {}).get("integrator", "wilson") \
        if isinstance(raw.get("simulation", {}), dict) else None
    settings = overrides.pop("set", {}) or {}
    for flag, value in overrides.items():
        section, key = FLAGS.get(flag) or flag.split(".", 1)
        sec = raw.setdefault(section, {})
        if isinstance(sec, list) and sec and isinstance(sec[0], dict):  # [[drive]]: the first one
            sec = sec[0]
        if not isinstance(sec, dict):
            raise ConfigError(source, f"[{section}]", sec, "must be a table")
        sec[key] = value
    if settings:  # --set key=value: options of the integrator that runs
        chosen = raw.get("simulation", {}).get("integrator", "wilson")
        if isinstance(chosen, str):
            table = raw.setdefault("simulation", {}).setdefault(chosen, {})
            if isinstance(table, dict):
                table.update(settings)
    try:
        cfg = validate(raw, source, text_, overrides, file_integrator)
    except ConfigError as e:
        for flag in overrides:
            if e.key == ".".join(FLAGS.get(flag) or [flag]):
                raise ConfigError("command line", f"--{flag.replace('_', '-')}", e.value,
                                  e.allowed) from None
        raise
    if law is None or law == cfg.belt["law"]:
        return cfg
    from experiments.equivalent import convert

    cfg = convert(cfg, law)
    cfg.overrides["law"] = law
    return cfg


def load(path: str | Path | None = None, overrides: dict | None = None) -> Config:
    """Read a TOML config (the embedded default when ``path`` is None) and validate it.

    ``overrides`` maps flag names (``law``, ``integrator``, ``dt``, ``t_end``,
    ``elements``) or ``"section.key"`` to values; they pass the same checks.
    """
    if path is None:
        source = f"<embedded {DEFAULT_NAME}.toml>"
        text_ = resources.files("experiments.configs").joinpath(f"{DEFAULT_NAME}.toml").read_text()
    else:
        source = str(path)
        try:
            text_ = Path(path).read_text(encoding="utf-8")
        except OSError as e:
            raise ConfigError(source, "file", str(path), f"cannot be read ({e.strerror})") from None
    return loads(text_, source, overrides)
