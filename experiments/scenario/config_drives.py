"""The [drive] table, or the [[drive]] tables of several drives: the kind and the units."""

from __future__ import annotations

import warnings

from beltlab.experiments.errors import MISSING, ConfigError
from beltlab.experiments.scenario.drive_kinds import DRIVE, Drive, DriveUnit, PlacedUnit
from beltlab.experiments.scenario.schema import tables
from beltlab.experiments.scenario.sections import parse


def drives(raw: dict, source: str, L: float, n: int) -> tuple[Drive, tuple]:
    """The drive (its kind, from the single [drive] table or the first [[drive]]) and every drive
    unit: each table's unit keys are ``DriveUnit``'s, the first table's others its kind's."""
    tables_ = raw.get("drive", {})
    if isinstance(tables_, list):
        if (why := tables(tables_)) is not None:
            raise ConfigError(source, "[[drive]]", tables_, why)
    else:
        tables_ = [tables_]
    if not isinstance(tables_[0], dict):
        raise ConfigError(source, "[drive]", tables_[0], "must be a table")
    first = {k: v for k, v in tables_[0].items() if k not in DriveUnit.model_fields}
    mode = first.get("mode", "velocity")
    if len(tables_) > 1 and mode not in ("controlled", "coast"):
        raise ConfigError(source, "[[drive]]", f"{len(tables_)} drives", f"several drives need mode = "
                          f"'controlled' (one speed controller shares its demand) or 'coast', not {mode!r}")
    drive = parse(DRIVE, first, "drive", source)
    names = ["drive"] + [f"drive[{i}]" for i in range(1, len(tables_))]
    units_ = [parse(DriveUnit, {k: v for k, v in tables_[0].items() if k in DriveUnit.model_fields},
                    "drive", source)]
    for t, name in zip(tables_[1:], names[1:], strict=True):
        unit = parse(DriveUnit, t, name, source)
        if unit.position is None:
            raise ConfigError(source, f"{name}.position", MISSING, "required (m, loop coordinate)")
        units_.append(unit)
    if getattr(drive, "anti_windup", False) and any(u.max_force is None for u in units_):
        raise ConfigError(source, "drive.anti_windup", True, "for mode = 'controlled' with a max_force on "
                          "every drive: the integral is clamped to what the drives can give")
    return drive, _units(source, units_, names, drive, L, n)


def _units(source, units_, names, drive, L, n) -> tuple:
    """Drive units: positions snapped to distinct nodes, shares summing to 1, checks paired."""
    l, mode = 2 * L / n, drive.mode
    head = units_[0]
    if head.position not in (None, 0.0):
        raise ConfigError(source, "drive.position", head.position, "the first drive is the head drive "
                          "at s = 0 (the loop coordinate starts at its exit)")
    if head.delay:
        raise ConfigError(source, "drive.delay", head.delay,
                          "the first drive starts the reference at t = 0; delay the others")
    taken, out = {}, []
    for u, name in zip(units_, names, strict=True):
        pos = u.position or 0.0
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
        if (u.wrap_angle is None) != (u.friction is None):
            given = "wrap_angle" if u.friction is None else "friction"
            missing = "friction" if given == "wrap_angle" else "wrap_angle"
            raise ConfigError(source, f"{name}.{missing}", MISSING,
                              f"required with {name}.{given}: the slip check needs both (degrees, mu)")
        if mode != "controlled":
            for k in ("share", "max_force"):
                if u[k] is not None:
                    raise ConfigError(source, f"{name}.{k}", u[k], "only for mode = 'controlled'")
            if u.delay:
                raise ConfigError(source, f"{name}.delay", u.delay, "only for mode = 'controlled'")
        elif drive.action == "stop" and u.delay:
            raise ConfigError(source, f"{name}.delay", u.delay,
                              "a start delay: every drive runs when a stop begins")
        out.append({**u, "position": pos, "node": node})
    shares = [u["share"] for u in out]  # the units' own, before equal shares fill them in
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
    return tuple(PlacedUnit.model_construct(**u) for u in out)  # checked above
