"""`beltlab resistance`: indentation rolling resistance per roll against speed, load and temperature.

The covers and conditions come from a TOML file (the embedded `configs/covers.toml` by default)::

    [conditions]
    diameter = 0.133            # m, > 0
    width = 0.465               # m, > 0: the contact width the load spreads over
    loads = [500.0, 1000.0]     # N per roll, > 0, increasing
    speeds = [0.0, 1.0, 5.0]    # m/s, >= 0, increasing; or { start, stop, num }
    temperatures = [0.0, 20.0]  # degC, increasing (optional: each cover's T_ref)
    design_speed = 5.0          # m/s, optional: marked in the figures

    [cover.NAME]                # as a [belt.cover] table (experiments/scenario/cover.py), without temperature
    law = "zener"
    ...

A law without a static modulus has no steady contact at v = 0: its values there are NaN.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr

from beltlab.derive.indentation import Cover, solve, spectrum
from beltlab.experiments.errors import MISSING, ConfigError
from beltlab.experiments.scenario.cover import parse_cover
from beltlab.experiments.scenario.schema import parse_toml, read

DEFAULT = "covers.toml"
DEFAULT_LAWS = ("zener", "prony", "burgers")
CONDITIONS = ("diameter", "width", "loads", "speeds", "temperatures", "design_speed")


def _positive(source, key, v, strict=True):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or \
            (v <= 0 if strict else v < 0):
        raise ConfigError(source, key, MISSING if v is None else v,
                          f"must be a finite number {'>' if strict else '>='} 0")
    return float(v)


def _increasing(source, key, v, strict=True, what="") -> np.ndarray:
    if not isinstance(v, list) or not v:
        raise ConfigError(source, key, MISSING if v is None else v, f"must be a non-empty list of {what}")
    for x in v:
        if strict:
            _positive(source, key, x)
        elif isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ConfigError(source, key, v, f"must be a list of finite numbers ({what})")
    if any(b <= a for a, b in zip(v, v[1:], strict=False)):
        raise ConfigError(source, key, v, f"must increase strictly ({what})")
    return np.array(v, float)


def _speeds(source, v) -> np.ndarray:
    key = "conditions.speeds"
    if isinstance(v, dict):
        if set(v) != {"start", "stop", "num"}:
            raise ConfigError(source, key, v, "must be a list or a table {start, stop, num}")
        start = _positive(source, f"{key}.start", v["start"], False)
        stop = _positive(source, f"{key}.stop", v["stop"])
        num = v["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 2 or stop <= start:
            raise ConfigError(source, key, v, "needs stop > start >= 0 and a whole num >= 2")
        return np.linspace(start, stop, num)
    out = _increasing(source, key, v, strict=False, what="speeds in m/s, >= 0")
    if out[0] < 0:
        raise ConfigError(source, key, v, "speeds must be >= 0 (m/s)")
    return out


def load(path: str | Path | None = None) -> dict:
    """Read and validate a covers file; the embedded one when ``path`` is None."""
    source, text = read(path, DEFAULT)
    raw = parse_toml(text, source)
    for name in raw:
        if name not in ("conditions", "cover"):
            raise ConfigError(source, f"[{name}]", raw[name], "unknown section; valid: conditions, cover")
    cond = raw.get("conditions", {})
    if not isinstance(cond, dict):
        raise ConfigError(source, "[conditions]", cond, "must be a table")
    for key in cond:
        if key not in CONDITIONS:
            raise ConfigError(source, f"conditions.{key}", cond[key],
                              "unknown key; valid: " + ", ".join(CONDITIONS))
    spec = {"source": source, "text": text,
            "diameter": _positive(source, "conditions.diameter", cond.get("diameter")),
            "width": _positive(source, "conditions.width", cond.get("width")),
            "loads": _increasing(source, "conditions.loads", cond.get("loads"), what="loads in N, > 0"),
            "speeds": _speeds(source, cond.get("speeds"))}
    temps = cond.get("temperatures")
    spec["temperatures"] = None if temps is None else \
        _increasing(source, "conditions.temperatures", temps, strict=False, what="temperatures in degC")
    ds = cond.get("design_speed")
    spec["design_speed"] = None if ds is None else _positive(source, "conditions.design_speed", ds)
    covers = raw.get("cover", MISSING)
    if not isinstance(covers, dict) or not covers:
        raise ConfigError(source, "[cover]", covers, "needs at least one [cover.NAME] table")
    spec["covers"] = {}
    for name, table in covers.items():
        if isinstance(table, dict) and "temperature" in table:
            raise ConfigError(source, f"cover.{name}.temperature", table["temperature"],
                              "not here: give conditions.temperatures")
        cover = parse_cover(table, source, prefix=f"cover.{name}")
        if spec["temperatures"] is not None and cover.wlf is None and len(spec["temperatures"]) > 1:
            raise ConfigError(source, f"cover.{name}.C1", MISSING,
                              "several conditions.temperatures need the cover's WLF constants C1, C2, T_ref")
        spec["covers"][name] = cover
    return spec


def parse_laws(text: str | None, spec: dict) -> tuple[str, ...]:
    known = spec["covers"]
    if text is None:
        chosen = tuple(n for n in DEFAULT_LAWS if n in known) or tuple(known)
        return chosen
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names or any(n not in known for n in names) or len(set(names)) != len(names):
        raise ConfigError("command line", "--laws", text,
                          "must be a comma-separated list of distinct covers of " + spec["source"] + ": "
                          + ", ".join(known))
    return names


def _attrs(units, long_name, **extra):
    return {"units": units, "long_name": long_name, **extra}


def compute(spec: dict, laws) -> xr.Dataset:
    """resistance(law, temperature, load, speed) and the contact, for each chosen cover."""
    v, loads = spec["speeds"], spec["loads"]
    temps = spec["temperatures"]
    if temps is None:  # each cover at its own T_ref (or without WLF)
        temps = np.array([next((c.wlf[2] for c in spec["covers"].values() if c.wlf), 20.0)])
    shape = (len(laws), len(temps), len(loads), len(v))
    out = {k: np.full(shape, np.nan) for k in ("resistance", "front", "rear", "depth")}
    shift = np.ones(shape[:2])
    notes = []
    for i, name in enumerate(laws):
        base = spec["covers"][name]
        moving = v > 0 if spectrum(base.law).equilibrium <= 0 else np.ones(v.shape, bool)
        if not moving.all():
            notes.append(f"{name}: no static modulus, NaN at v = 0")
        for j, T in enumerate(temps):
            cover = Cover(base.law, base.thickness, base.wlf, float(T) if base.wlf else None)
            shift[i, j] = cover.shift()
            for k, W in enumerate(loads):
                try:
                    c = solve(cover, spec["diameter"], float(W), spec["width"], v[moving])
                except ValueError as e:
                    raise ConfigError(spec["source"], f"cover.{name}", f"T = {T:g} degC, load = {W:g} N",
                                      str(e)) from None
                for key, val in (("resistance", c.resistance), ("front", c.front), ("rear", c.rear),
                                 ("depth", c.depth)):
                    out[key][i, j, k, moving] = val
    dims = ("law", "temperature", "load", "speed")
    f = out["resistance"] / loads[None, None, :, None]
    ds = xr.Dataset(
        {"resistance": (dims, out["resistance"], _attrs("N", "indentation rolling resistance per roll")),
         "friction_factor": (dims, f, _attrs("1", "equivalent friction factor F/W")),
         "contact_front": (dims, out["front"], _attrs("m", "contact front point a (enters at x = -a)")),
         "contact_rear": (dims, out["rear"], _attrs("m", "contact rear point b (column leaves at x = b)")),
         "indentation": (dims, out["depth"], _attrs("m", "indentation depth at the roll's lowest point")),
         "shift_factor": (("law", "temperature"), shift, _attrs("1", "WLF shift factor a_T")),
         "thickness": (("law",), [spec["covers"][n].thickness for n in laws],
                       _attrs("m", "bottom cover thickness")),
         "cover_law": (("law",), [spec["covers"][n].law.name for n in laws],
                       _attrs("1", "rheology law of the cover"))},
        coords={"law": ("law", list(laws), _attrs("1", "cover name")),
                "temperature": ("temperature", temps, _attrs("degC", "cover temperature")),
                "load": ("load", loads, _attrs("N", "vertical load per roll")),
                "speed": ("speed", v, _attrs("m s-1", "belt speed"))})
    ds.attrs = {"title": "beltlab resistance: indentation rolling resistance per idler roll",
                "Conventions": "CF-1.10", "source": spec["source"], "covers_toml": spec["text"],
                "model": "1-D Winkler foundation, rigid roll, uniform load across the width "
                         "(derive/indentation.py)",
                "diameter": spec["diameter"], "width": spec["width"],
                "parameters": "; ".join(f"{n}: {spec['covers'][n].law!r}, wlf={spec['covers'][n].wlf}"
                                        for n in laws),
                "notes": "; ".join(notes) or "none"}  # provenance: output.write_netcdf
    units = ["diameter: m", "width: m"]
    if spec["design_speed"] is not None:
        ds.attrs.update(design_speed=spec["design_speed"])
        units.append("design_speed: m s-1")
    ds.attrs["attribute_units"] = ", ".join(units)  # as in every run file
    return ds


def csv(ds: xr.Dataset) -> str:
    cols = ["resistance", "friction_factor", "contact_front", "contact_rear", "indentation"]
    df = ds[cols].to_dataframe().reset_index()
    df = df.rename(columns={"temperature": "temperature_degC", "load": "load_N", "speed": "speed_m_s",
                            "resistance": "resistance_N", "contact_front": "contact_front_m",
                            "contact_rear": "contact_rear_m", "indentation": "indentation_m"})
    return df.to_csv(index=False, float_format="%.6g")


def _reference_temperature(ds):
    return int(np.argmin(np.abs(ds.temperature.values - 20.0)))


def report(ds: xr.Dataset) -> str:
    j = _reference_temperature(ds)
    vd = ds.attrs.get("design_speed", float(ds.speed[-1]))
    k = int(np.argmin(np.abs(ds.speed.values - vd)))
    lines = [f"indentation rolling resistance at {float(ds.speed[k]):g} m/s, "
             f"{float(ds.temperature[j]):g} degC (D = {ds.attrs['diameter']:g} m, "
             f"width {ds.attrs['width']:g} m):"]
    for law in ds.law.values:
        cells = ", ".join(f"{float(W):g} N: F = {float(ds.resistance.sel(law=law)[j, i, k]):.3g} N "
                          f"(f = {float(ds.friction_factor.sel(law=law)[j, i, k]):.4f})"
                          for i, W in enumerate(ds["load"].values))
        lines.append(f"  {law}: {cells}")
    return "\n".join(lines)


def figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    """f against speed (per load; per temperature) and F against load, one panel per cover."""
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from beltlab.experiments.plots.figures import COLUMN, DASHES, GREYS, STYLE, save_both

    outdir = Path(outdir)
    laws = list(ds.law.values)
    j = _reference_temperature(ds)
    loads = ds["load"].values
    mid = int(np.argmin(np.abs(loads - 1000.0)))
    vd = ds.attrs.get("design_speed")
    files = []

    def panels(curves, label, xlabel, ylabel, stem, logscale=False):
        with plt.rc_context(STYLE):
            fig, axes = plt.subplots(len(laws), 1, figsize=(COLUMN[0], 1.25 * len(laws) + 0.9), sharex=True,
                                     layout="constrained", squeeze=False)
            for ax, law in zip(axes[:, 0], laws, strict=True):
                for n, (x, y, text) in enumerate(curves(law)):
                    ax.plot(x, y, ls=DASHES[n % len(DASHES)], color=GREYS[n % len(GREYS)], label=text)
                if vd is not None and not logscale:
                    ax.axvline(vd, color="0.8", lw=0.6, zorder=0)
                if logscale:
                    ax.set_xscale("log")
                    ax.set_yscale("log")
                    ax.set_xticks(loads, [f"{w:g}" for w in loads], minor=False)
                    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
                ax.set_ylabel(ylabel)
                ax.set_title(f"{law} ({ds.cover_law.sel(law=law).item()})", fontsize=7, loc="left")
            axes[-1, 0].set_xlabel(xlabel)
            # the key sits above the panels, never over the data
            handles, labels = axes[0, 0].get_legend_handles_labels()
            fig.legend(handles, labels, loc="outside upper center", ncol=min(len(labels), 4), frameon=False,
                       title=label, fontsize=6, title_fontsize=6)
        files.extend(save_both(fig, outdir / stem))

    sub = ds.isel(temperature=j)
    panels(lambda law: [(ds.speed, sub.friction_factor.sel(law=law)[i], f"{float(W):g} N")
                        for i, W in enumerate(loads)],
           f"load per roll ({float(ds.temperature[j]):g} °C)", "Belt speed (m/s)", "f = F/W",
           "resistance_speed")
    if ds.sizes["temperature"] > 1:
        panels(lambda law: [(ds.speed, ds.friction_factor.sel(law=law)[t, mid], f"{float(T):g} °C")
                            for t, T in enumerate(ds.temperature.values)],
               f"cover temperature ({loads[mid]:g} N)", "Belt speed (m/s)", "f = F/W",
               "resistance_temperature")
    if ds.sizes["load"] > 1:
        k = int(np.argmin(np.abs(ds.speed.values - (vd if vd is not None else float(ds.speed[-1])))))

        def by_load(law):
            F = sub.resistance.sel(law=law)[:, k].values
            ref = F[mid] * (loads / loads[mid]) ** (4 / 3)
            return [(loads, F, f"{float(ds.speed[k]):g} m/s"), (loads, ref, "∝ W^(4/3)")]
        panels(by_load, "resistance against load", "Load per roll W (N)", "F (N)", "resistance_load",
               logscale=True)
    return files
