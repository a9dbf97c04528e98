"""Design checks on a finished run, as dataset variables and warnings: never hidden.

- slack: negative total tension anywhere;
- slip: at each drive, T1/T2 against the Euler–Eytelwein limit e^(μφ);
- sag: the tension against the least that keeps sag between idlers below
  ``max_sag`` (DIN 22101: T_min = m'·g·a / (8·h), m' the belt and load per metre);
- take-up: the force on the carriage, T_{t-1} + T_t, and travel beyond ``takeup.travel``;
- before a run, a quasi-static estimate of whether the take-up is too light to keep
  the slack side taut while the belt between drive and take-up is accelerated.
"""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr

from beltlab.experiments.runs.output import sample_blocks
from beltlab.experiments.runs.output import variable as _var
from beltlab.experiments.scenario.settings import Scenario


def _first(flag: np.ndarray) -> int:
    return int(np.argmax(flag))


def _least(margin: np.ndarray) -> int:
    """The sample of the least margin, a NaN (no margin there) never the least."""
    return int(np.argmin(np.where(np.isnan(margin), np.inf, margin)))


# The checks read the fields as numpy arrays and put their variables in ``out``: on a run of a few
# hundred samples, xarray's alignment costs more than the run's compiled steps.
def slack(ds: xr.Dataset, out: dict) -> None:
    below = ds.tension.values < 0
    rows = below.any(axis=1)
    out["slack"] = _var(("time",), rows.astype(np.int8), "1",
                       "1 where some element has negative total tension (slack belt)")
    if rows.any():
        k = _first(rows)
        e = _first(below[k])
        warnings.warn(f"slack belt: negative tension first at t = {float(ds.time[k]):.3g} s, "
                      f"s = {float(ds.s_element[e]):.0f} m; the model does not represent slack "
                      "belt, so the results after that are not physical", stacklevel=4)


def slip(ds: xr.Dataset, cfg: Scenario, out: dict) -> None:
    """Per drive with wrap_angle and friction: T1 the element entering its pulley, T2 leaving it."""
    if all(u.wrap_angle is None for u in cfg.drives):
        return
    n = ds.sizes["element"]
    margins, limits = [], []
    for u in cfg.drives:
        T1, T2 = (ds.tension.isel(element=e).values for e in ((u.node - 1) % n, u.node))
        limit = np.nan if u.wrap_angle is None else \
            float(np.exp(u.friction * np.radians(u.wrap_angle)))
        # Either side may be the tight one: a braking drive has T2 > T1.  A side at or below zero
        # tension holds nothing: margin 0.
        low, high = np.minimum(T1, T2), np.maximum(T1, T2)
        held = low > 0
        ratio = np.full(low.shape, np.inf)
        ratio[held] = high[held] / low[held]
        margins.append(limit / ratio)
        limits.append(limit)
    out["slip_margin"] = _var(("time", "drive"), np.stack(margins, axis=1), "1",
                             "Euler-Eytelwein limit e^(mu phi) / (T_tight/T_slack) at each drive; "
                             "below 1 it slips")
    out["slip_limit"] = _var(("drive",), np.array(limits), "1",
                            "Euler-Eytelwein limit e^(mu phi) of each drive pulley")
    for k, margin in enumerate(margins):
        worst = _least(margin)
        if margin[worst] < 1:
            warnings.warn(f"drive slip at drive {k} (s = {float(ds.drive_s[k]):.0f} m): T_tight/T_slack "
                          f"exceeds e^(mu phi) = {limits[k]:.3g} (margin {margin[worst]:.3g}) at "
                          f"t = {float(ds.time[worst]):.3g} s", stacklevel=4)


def sag(ds: xr.Dataset, cfg: Scenario, out: dict) -> None:
    a_c, a_r = cfg.carry.idler_spacing, cfg.return_.idler_spacing
    if a_c is None and a_r is None:
        return
    g, h = cfg.conveyor.gravity, cfg.conveyor.max_sag
    carry = ds.strand.values == "carry"
    need = np.where(carry, (cfg.belt.mass + ds.element_load.values) * g * (a_c or 0) / (8 * h),
                    cfg.belt.mass * g * (a_r or 0) / (8 * h))
    # the least over the elements that need a tension (fmin skips the NaN of the others)
    T, need = ds.tension.values, np.where(need > 0, need, np.nan)
    margin = np.concatenate([np.fmin.reduce(T[b] / need, axis=1) for b in sample_blocks(*T.shape)]
                            or [np.zeros(0)])
    out["sag_margin"] = _var(("time",), margin, "1",
                            f"least tension / tension for sag ratio {h:g} between idlers; below 1 sags more")
    worst = _least(margin)
    if margin[worst] < 1:
        warnings.warn(f"sag: tension below the DIN 22101 minimum for sag ratio {h:g} (margin "
                      f"{margin[worst]:.3g}) at t = {float(ds.time[worst]):.3g} s", stacklevel=4)


def takeup(ds: xr.Dataset, cfg: Scenario, out: dict) -> None:
    if "takeup_node" not in ds.attrs:
        return
    t = int(ds.attrs["takeup_node"])
    half = cfg.takeup.get("reeving", 2) / 2  # each element beside the carriage stands for half its strands
    sides = (ds.tension.isel(element=e).values for e in (t - 1, t))
    out["takeup_force"] = _var(("time",), half * sum(sides), "N", "force of the belt on the take-up carriage")
    limit = cfg.takeup.get("travel")
    if limit is None:
        return
    travel = np.abs(ds.takeup_displacement.values)
    over = travel > limit
    out["takeup_overtravel"] = _var(("time",), over.astype(np.int8), "1",
                                   f"1 where the carriage travel exceeds takeup.travel = {limit:g} m")
    if over.any():
        k = _first(over)
        warnings.warn(f"take-up overtravel: |y| = {travel[k]:.3g} m > "
                      f"{limit:g} m at t = {float(ds.time[k]):.3g} s", stacklevel=4)


def light_takeup(conv, profile_peak_acceleration: float) -> None:
    """Warn when T0 cannot pay for the resistance and the acceleration of the return belt
    between the drive exit and the take-up (quasi-static; the run itself reports slack)."""
    if conv.takeup_node is None:
        return
    t = conv.takeup_node
    m = conv.ring.node_mass[1:t + 1].sum()
    resistance = conv.resistance_at(conv.config.drive.speed)[1:t + 1].sum()
    drop = resistance - conv.slope[1:t + 1].sum() + m * profile_peak_acceleration
    if drop >= conv.pretension:
        warnings.warn(f"take-up may be too light: the slack side needs about {drop / 1e3:.3g} kN at "
                      f"start but the pretension is {conv.pretension / 1e3:.3g} kN; expect slack belt",
                      stacklevel=4)


def apply(ds: xr.Dataset, cfg: Scenario) -> xr.Dataset:
    """The run with its checks' variables added (in place, in one update: each costs a merge)."""
    out: dict[str, xr.Variable] = {}
    slack(ds, out)
    slip(ds, cfg, out)
    sag(ds, cfg, out)
    takeup(ds, cfg, out)
    ds.update(out)
    return ds
