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


def save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix[1:], dpi=STYLE["savefig.dpi"], bbox_inches="tight")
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
