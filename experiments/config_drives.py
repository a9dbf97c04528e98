"""The [drive] table, or the [[drive]] tables of several drives: modes, profiles and units."""

from __future__ import annotations

import warnings

from experiments.errors import MISSING, ConfigError
from experiments.schema import DRIVE_UNIT, _forbid, _require, _section, _table, tables


def drives(raw: dict, source: str, L: float, n: int) -> tuple[dict, tuple]:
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
    if drive["power_off"] is not None and (mode not in ("controlled", "torque", "coupling")
                                           or action == "stop"):
        raise ConfigError(source, "drive.power_off", drive["power_off"],
                          "for a start with free drive pulleys (mode = 'controlled', 'torque' or "
                          "'coupling'); mode = 'coast' is the power failure from steady running")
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
    if drive["anti_windup"] and (mode != "controlled" or any(t.get("max_force") is None for t in tables_)):
        raise ConfigError(source, "drive.anti_windup", True, "for mode = 'controlled' with a max_force on "
                          "every drive: the integral is clamped to what the drives can give")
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
