"""Validated conveyor settings: TOML tables → a frozen ``Config``, and ``replace`` for changes.

One validation layer for files, flags, sweeps and Python: every error names the source, the
key, the value and what is allowed.  Reading files and the --law rule are in
``experiments.config``.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import integrators
from derive.laws import ParameterError, make_law
from experiments import takeups
from experiments.config_drives import drives as _drives
from experiments.errors import MISSING, ConfigError
from experiments.schema import (
    BRAKE,
    LOAD_SECTION,
    RESISTANCE_KEYS,
    SCHEMA,
    UNITS,
    _forbid,
    _require,
    _section,
    _suggest,
    _table,
    known_integrator,
    tables,
)

__all__ = ["Config", "Strand", "SCHEMA", "UNITS", "replace", "validate", "set_key"]


def frozen(value):
    """A read-only view: tables become mappings that refuse assignment, arrays become tuples, so
    that a changed value is never silently ignored (use :func:`replace`)."""
    if isinstance(value, dict):
        return MappingProxyType({k: frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(frozen(v) for v in value)
    return value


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
    brakes: tuple = ()  # per [[brake]]: position (m), force (N), delay (s)
    raw: dict | None = None  # the validated tables as given, for :func:`replace`
    file_integrator: str | None = None  # the integrator the plain [simulation] options are for

    def __reduce__(self):
        """Pickled as its tables, validated again on unpickling (Dask workers get configs)."""
        extra = {k: self.belt[k] for k in ("equivalent_to",) if k in self.belt}
        return _restore, (self.raw, self.source, self.text, dict(self.overrides), self.file_integrator, extra)

    def replace(self, changes: dict[str, Any], source: str | None = None) -> Config:
        """A new, revalidated config with dotted-key ``changes`` (see :func:`replace`)."""
        return replace(self, changes, source)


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
    points = d["resistance_curve"]
    curve = None if points is None else tuple(tuple(map(float, p)) for p in points)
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


def _brakes(tables_, drive: dict, source: str, L: float) -> tuple:
    """[[brake]] tables: constant-force (``force``) or constant-torque (``torque`` at ``radius``)
    brakes on the pulley at loop coordinate ``position``, from ``delay`` s on, for a stop."""
    if tables_ is None:
        return ()
    if (why := tables(tables_)) is not None:
        raise ConfigError(source, "[[brake]]", tables_, why)
    if drive["mode"] != "coast" and drive["power_off"] is None:
        raise ConfigError(source, "[[brake]]", f"{len(tables_)} brakes",
                          f"brakes are for a stop: mode = 'coast', or a drive.power_off time, not a "
                          f"running {drive['mode']!r} drive")
    out = []
    for k, t in enumerate(tables_):
        b = _table(t, BRAKE, f"brake[{k}]", source)
        if (b["force"] is None) == (b["torque"] is None):
            raise ConfigError(source, f"brake[{k}].force/torque", MISSING if b["force"] is None else "both",
                              "give exactly one: force (N at the belt) or torque (N m) with radius (m)")
        if b["torque"] is not None:
            _require(source, f"brake[{k}]", b, ["radius"], "required with torque (m, the pulley radius)")
        if b["position"] >= 2 * L:
            raise ConfigError(source, f"brake[{k}].position", b["position"],
                              f"must be a loop coordinate in [0, {2 * L:g}) m")
        force = b["force"] if b["force"] is not None else b["torque"] / b["radius"]
        out.append(MappingProxyType({"position": b["position"], "force": force, "delay": b["delay"]}))
    return tuple(out)


def validate(raw: dict, source: str, text: str = "", overrides: dict | None = None,
             file_integrator: str | None = None) -> Config:
    for name in raw:
        if name not in SCHEMA and name != "brake":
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
    takeup = takeups.parse(_section(raw, "takeup", source), source, L, n)
    sim_raw = raw.get("simulation", {})
    name = sim_raw.get("integrator", SCHEMA["simulation"]["integrator"][1])
    if (why := SCHEMA["simulation"]["integrator"][0](name)) is not None:
        raise ConfigError(source, "simulation.integrator", name, why)
    # Options: [simulation.<integrator>] tables, and plain keys for the file's own integrator.
    file_name = file_integrator if file_integrator and known_integrator(file_integrator) is None else name
    tables = sorted(k for k in sim_raw if k in integrators.REGISTRY or k == name)
    sim = _section(raw, "simulation", source,
                   extra_ok=sorted(integrators.get(file_name).options) + tables)
    plain = {k: sim.pop(k) for k in list(sim) if k not in SCHEMA["simulation"] and k not in tables}
    options = {k: sim.pop(k) for k in tables}
    options[file_name] = {**plain, **options.get(file_name, {})}
    for stepper_name, opts in options.items():
        prefix = "simulation" if stepper_name == file_name and stepper_name not in tables else \
            f"simulation.{stepper_name}"
        if not isinstance(opts, dict):
            raise ConfigError(source, prefix, opts, "must be a table of integrator options")
        try:
            integrators.get(stepper_name).validate(opts)
        except integrators.OptionError as e:
            raise ConfigError(source, f"{prefix}.{e.key}", e.value, e.allowed) from None
    opts = options.get(name, {})
    if sim["dt"] > sim["output_interval"]:
        raise ConfigError(source, "simulation.dt", sim["dt"],
                          f"must be <= output_interval = {sim['output_interval']:g} s")
    if sim["output_interval"] > sim["t_end"]:
        raise ConfigError(source, "simulation.output_interval", sim["output_interval"],
                          f"must be <= t_end = {sim['t_end']:g} s")
    brakes = _brakes(raw.get("brake"), drive, source, L)
    return Config(source, text, frozen(dict(overrides or {})), frozen(conveyor), frozen(belt), carry,
                  return_, frozen(drive), frozen(takeup), frozen(sim), frozen(opts),
                  tuple(frozen(u) for u in drives), brakes, copy.deepcopy(raw), file_name)


FLAGS = {"law": ("belt", "law"), "integrator": ("simulation", "integrator"),
         "dt": ("simulation", "dt"), "t_end": ("simulation", "t_end"),
         "elements": ("conveyor", "elements")}  # command-line flags: the keys they set


def _restore(raw, source, text, overrides, file_integrator, belt_extra) -> Config:
    cfg = validate(raw, source, text, overrides, file_integrator)
    return dataclasses.replace(cfg, belt=frozen({**cfg.belt, **belt_extra})) if belt_extra else cfg


def set_key(raw: dict, key: str, value, source: str) -> None:
    """Set a dotted ``key`` (``"belt.parameters.eta"``; ``drive.…`` is the first ``[[drive]]``
    table) or a flag name (``t_end``, FLAGS) in raw tables; None removes it."""
    *path, last = FLAGS.get(key) or key.split(".")
    table_ = raw
    for part in path:
        table_ = table_.setdefault(part, {}) if isinstance(table_, dict) else None
        if isinstance(table_, list) and table_ and isinstance(table_[0], dict):
            table_ = table_[0]
        if not isinstance(table_, dict):
            raise ConfigError(source, key, value, f"{part} is not a table")
    if value is None:
        table_.pop(last, None)
    else:
        table_[last] = value


def replace(cfg: Config, changes: dict[str, Any], source: str | None = None) -> Config:
    """A new config with ``changes`` applied and validated again: dotted keys such as
    ``"belt.parameters.eta"`` or ``"drive.profile"`` (the first ``[[drive]]`` table), a value of
    None removes the key.  Errors name ``source`` (default: the config's own)."""
    raw = copy.deepcopy(cfg.raw)
    file_integrator = cfg.file_integrator  # owns the plain options
    for key, value in changes.items():
        set_key(raw, key, value, source or cfg.source)
    return validate(raw, source or cfg.source, cfg.text, {**cfg.overrides, **changes}, file_integrator)


START_KEYS = ("start_time", "profile", "points", "jerk", "kp", "ki", "force", "torque_curve", "gear_ratio",
              "pulley_radius", "efficiency", "nominal_force", "slip", "start_factor", "action", "stop_time")
CASES = ("loaded start", "empty start", "loaded stop", "empty stop")


def load_case(cfg: Config, case: str) -> Config:
    """One of the four standard cases from one config: ``"loaded"`` or ``"empty"`` (no bulk load
    on the carry strand), ``"start"`` (the config's own drive) or ``"stop"`` (power off from
    steady running: mode = "coast", the drives keeping their inertia, brakes and holdbacks)."""
    load, _, motion = case.partition(" ")
    if load not in ("loaded", "empty") or motion not in ("start", "stop"):
        raise ConfigError("load case", "case", case, "must be one of " + ", ".join(map(repr, CASES)))
    raw = copy.deepcopy(cfg.raw)
    if load == "empty":
        raw.setdefault("carry", {})["load"] = 0.0
        raw["carry"].pop("load_section", None)
    if motion == "stop" and raw.get("drive", {}) and cfg.drive["mode"] != "coast":
        for unit in raw["drive"] if isinstance(raw["drive"], list) else [raw["drive"]]:
            for key in (*START_KEYS, "mode", "share", "max_force", "delay"):
                unit.pop(key, None)
        (raw["drive"][0] if isinstance(raw["drive"], list) else raw["drive"])["mode"] = "coast"
    if motion == "start" and cfg.drive["mode"] == "coast":
        raise ConfigError(cfg.source, "drive.mode", "coast",
                          "a start case needs a config that starts the belt")
    return validate(raw, f"{cfg.source} ({case})", cfg.text, {**cfg.overrides, "case": case},
                    cfg.file_integrator)
