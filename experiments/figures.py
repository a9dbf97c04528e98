"""Journal-ready figures: one column wide, greyscale-safe line styles, PNG at 300 dpi.

The counterparts of the paper's Figs. 4-7 show the drive unit, a carry-strand
unit and a return-strand unit.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from experiments.conveyor import units  # noqa: E402
from experiments.output import atomic_path  # noqa: E402

COLUMN = (3.5, 2.4)  # inches: one journal column
STYLE = {
    "font.size": 8, "axes.labelsize": 8, "legend.fontsize": 7, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "axes.linewidth": 0.6, "lines.linewidth": 1.0, "savefig.dpi": 300,
    "font.family": "DejaVu Sans", "axes.spines.top": False, "axes.spines.right": False,
}
UNITS = (("drive", "-", "0.0"), ("carry", "--", "0.35"), ("return", ":", "0.55"))
PAPER = {  # file stem: (variable, axis label, scale, label unit)
    "fig4_tension": ("tension", "Tension", 1e-3, "kN"),
    "fig5_speed": ("velocity", "Speed", 1.0, "m/s"),
    "fig6_acceleration": ("acceleration", "Acceleration", 1.0, "m/s²"),
    "fig7_displacement": ("displacement", "Displacement", 1.0, "m"),
}


def save(fig, path: Path, close: bool = True) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix[1:], dpi=STYLE["savefig.dpi"], bbox_inches="tight")
    if close:
        plt.close(fig)
    return path


def unit_histories(ds: xr.Dataset, variable: str, ylabel: str, scale: float, unit: str):
    dim = "element" if variable == "tension" else "node"
    s_name = "s_element" if dim == "element" else "s_node"
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        for name, ls, grey in UNITS:
            idx = units(ds.sizes["node"])[name][dim == "element"]
            s = float(ds[s_name][idx])
            ax.plot(ds.time, ds[variable].isel({dim: idx}) * scale, ls=ls, color=grey,
                    label=f"{name} unit (s = {s:.0f} m)")
        ax.set_xlabel("Time (s)")
        ax.set_ylabel(f"{ylabel} ({unit})")
        ax.set_xlim(float(ds.time[0]), float(ds.time[-1]))
        ax.legend(frameon=False, loc="best")
        ax.set_title(f"{ds.attrs['conveyor']}, {ds.attrs['law']}, {ds.attrs['integrator']}",
                     fontsize=7)
    return fig


def paper_figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    return [save(unit_histories(ds, *spec), outdir / f"{stem}.png") for stem, spec in PAPER.items()]


GREYS = ("0.0", "0.25", "0.45", "0.6", "0.75")
MARKERS = ("o", "s", "^", "v", "D", "x", "+", "*")
DASHES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (3, 1)), (0, (1, 2)), (0, (6, 2)))


def convergence(cc: xr.Dataset):
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        dt = cc.dt.values
        for k, name in enumerate(cc.fixed.values):
            ax.loglog(dt, cc.error.sel(fixed=name), marker=MARKERS[k], ms=3, ls=DASHES[k],
                      color=GREYS[k % len(GREYS)], label=f"{name} ({float(cc.observed_order[k]):.2f})")
        e0 = float(cc.error.max())
        ax.loglog(dt, e0 * (dt / dt[0]) ** 2, color="0.8", lw=2, zorder=0, label="slope 2")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks(dt, [f"{d:g}" for d in dt])
        ax.set_xlabel("Time step Δt (s)")
        ax.set_ylabel("Relative error of tight-side tension")
        ax.legend(frameon=False, fontsize=6)
    return fig


def overlay(cc: xr.Dataset):
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        ax.plot(cc.time, cc.reference_tension / 1e3, color="0.85", lw=3, label="Radau reference")
        for k, name in enumerate(cc.integrator.values):
            ax.plot(cc.time, cc.tight_tension.sel(integrator=name) / 1e3, ls=DASHES[k],
                    color=GREYS[k % len(GREYS)], lw=0.8, label=name)
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Tight-side tension (kN)")
        ax.legend(frameon=False, fontsize=6, ncol=2)
    return fig


def crosscheck_figures(cc: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    return [save(convergence(cc), outdir / "convergence.png"),
            save(overlay(cc), outdir / "tension_overlay.png")]


def _first(ds: xr.Dataset, keep: tuple[str, ...] = ()) -> xr.Dataset:
    """Select the first entry of every comparison dim not in ``keep``."""
    return ds.isel({d: 0 for d in ("profile", "law", "integrator") if d in ds.dims and d not in keep})


def law_panels(ds: xr.Dataset, variable: str, ylabel: str, scale: float, unit: str):
    """One panel per law: drive, carry and return units (first integrator and profile)."""
    sub = _first(ds, keep=("law",))
    laws = list(sub.law.values)
    dim = "element" if variable == "tension" else "node"
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(laws), 1, figsize=(COLUMN[0], 1.3 * len(laws) + 0.6), sharex=True,
                                 layout="constrained", squeeze=False)
        for ax, law in zip(axes[:, 0], laws, strict=True):
            d = sub.sel(law=law)
            for name, ls, grey in UNITS:
                idx = units(ds.sizes["node"])[name][dim == "element"]
                ax.plot(d.time, d[variable].isel({dim: idx}) * scale, ls=ls, color=grey, label=f"{name}")
            ax.set_ylabel(f"{ylabel} ({unit})")
            ax.text(0.01, 0.97, law, transform=ax.transAxes, ha="left", va="top", fontsize=7)
        axes[0, 0].legend(frameon=False, ncol=3, loc="lower right", fontsize=6)
        axes[-1, 0].set_xlabel("Time (s)")
        integ = str(ds.integrator.values[0]) if "integrator" in ds.dims else ds.attrs.get("integrator", "")
        prof = f", {ds.profile.values[0]} start" if "profile" in ds.dims else ""
        fig.suptitle(f"{ds.attrs['conveyor']}: units by law ({integ}{prof})", fontsize=7)
    return fig


def peak_bars(ds: xr.Dataset):
    """Grouped bars of the peak tension, law × integrator; the spread per law is written above."""
    sub = _first(ds, keep=("law", "integrator"))
    laws, ints = list(sub.law.values), list(sub.integrator.values)
    hatches = ("", "///", "...", "xxx", "\\\\\\", "ooo", "---", "+++")
    width = 0.8 / len(ints)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        x = np.arange(len(laws))
        for k, name in enumerate(ints):
            ax.bar(x + (k - (len(ints) - 1) / 2) * width, sub.peak_tension.sel(integrator=name) / 1e3,
                   width, color=GREYS[k % len(GREYS)], edgecolor="black", lw=0.4,
                   hatch=hatches[k % len(hatches)], label=name)
        p = sub.peak_tension / 1e3
        spread = (p.max("integrator") - p.min("integrator")) / p.mean("integrator")
        for i, law in enumerate(laws):
            v = float(spread.sel(law=law))
            ax.text(i, float(p.sel(law=law).max()) * 1.003, f"spread {v:.1e}" if v < 1e-4 else
                    f"spread {v:.2%}", ha="center", va="bottom", fontsize=6)
        lo = float(p.min()) * 0.97
        ax.set_ylim(lo, float(p.max()) * 1.02)
        ax.set_xticks(x, laws)
        ax.set_ylabel(f"Peak tension (kN), axis from {lo:.0f}")
        ax.legend(frameon=False, fontsize=6, ncol=len(ints), loc="upper left")
    return fig


def space_time(ds: xr.Dataset):
    """Tension around the loop, s against t: the wave from the drive and its reflections."""
    sub = _first(ds)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN[0], 2.8), layout="constrained")
        mesh = ax.pcolormesh(sub.time, sub.s_element / 1e3, sub.tension.T / 1e3, cmap="viridis",
                             shading="nearest", rasterized=True)
        L = ds.attrs["length"] / 1e3
        ax.axhline(L, color="white", lw=0.6, ls="--")
        ax.text(float(sub.time[-1]), L, " tail", color="white", va="bottom", ha="right", fontsize=6)
        if "takeup_s" in ds.attrs:
            ax.axhline(ds.attrs["takeup_s"] / 1e3, color="white", lw=0.6, ls=":")
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Loop position s (km)")
        fig.colorbar(mesh, ax=ax, label="Tension (kN)")
        name = "" if "law" not in ds.dims else f" ({sub.law.item()}, {sub.integrator.item()})"
        ax.set_title(f"{ds.attrs['conveyor']}: return [0, L), carry [L, 2L){name}", fontsize=7)
    return fig


def profile_comparison(ds: xr.Dataset):
    sub = _first(ds, keep=("profile",))
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        tight = int(ds.attrs["tight_element"])
        for k, prof in enumerate(sub.profile.values):
            ax.plot(sub.time, sub.tension.sel(profile=prof).isel(element=tight) / 1e3, ls=DASHES[k],
                    color=GREYS[k % len(GREYS)], label=str(prof))
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Tight-side tension (kN)")
        ax.legend(frameon=False)
        ax.set_title(f"{ds.attrs['conveyor']}: start profiles ({sub.law.item()}, {sub.integrator.item()})",
                     fontsize=7)
    return fig


def takeup_by_law(ds: xr.Dataset):
    """Carriage travel per law: a law without static stiffness (Maxwell) keeps creeping."""
    sub = _first(ds, keep=("law",))
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        for k, law in enumerate(sub.law.values):
            ax.plot(sub.time, sub.takeup_displacement.sel(law=law), ls=DASHES[k],
                    color=GREYS[k % len(GREYS)], label=str(law))
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Take-up carriage travel (m)")
        ax.legend(frameon=False)
    return fig


def save_both(fig, stem: Path) -> list[Path]:
    """PNG for screens, PDF (vector) for the journal."""
    return [save(fig, stem.with_suffix(".png"), close=False), save(fig, stem.with_suffix(".pdf"))]


def comparison_figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    files = []
    for stem, spec in PAPER.items():
        files += save_both(law_panels(ds, *spec), outdir / f"compare_{stem}")
    files += save_both(peak_bars(ds), outdir / "compare_peak_tension")
    files += save_both(space_time(ds), outdir / "space_time_tension")
    if "takeup_displacement" in ds:
        files += save_both(takeup_by_law(ds), outdir / "compare_takeup")
    if "profile" in ds.dims:
        files += save_both(profile_comparison(ds), outdir / "compare_profiles")
    return files
