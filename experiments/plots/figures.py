"""Journal-ready figures: one column wide, greyscale-safe line styles, PNG at 300 dpi and PDF.

The counterparts of the paper's Figs. 4-7 show the drive unit, a carry-strand
unit and a return-strand unit, each labelled by the loop position s of its node (the
tension of a unit is that of its element: the one leaving the node, and at the drive the
tight side, the element entering the pulley).  Legends sit outside the plotting area,
so they never hide data.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from beltlab.experiments.model.conveyor import named_positions  # noqa: E402
from beltlab.experiments.runs.output import atomic_path  # noqa: E402
from beltlab.experiments.runs.summary import run_quantity  # noqa: E402

COLUMN = (3.5, 2.4)  # inches: one journal column
STYLE = {
    "font.size": 8, "axes.labelsize": 8, "legend.fontsize": 7, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "axes.linewidth": 0.6, "lines.linewidth": 1.0, "savefig.dpi": 300,
    "font.family": "DejaVu Sans", "axes.spines.top": False, "axes.spines.right": False,
    "pdf.fonttype": 42, "ps.fonttype": 42,  # TrueType embedded, not Type 3: journals refuse Type 3
}
UNITS = (("drive", "-", "0.0"), ("carry", "--", "0.35"), ("return", ":", "0.55"))
PAPER = {  # file stem: (variable, axis label, scale, label unit)
    "fig4_tension": ("tension", "Tension", 1e-3, "kN"),
    "fig5_speed": ("velocity", "Speed", 1.0, "m/s"),
    "fig6_acceleration": ("acceleration", "Acceleration", 1.0, "m/s²"),
    "fig7_displacement": ("displacement", "Displacement", 1.0, "m"),
}


def metadata(fmt: str) -> dict:
    """Provenance in the figure file: beltlab's version and commit, and the command line."""
    from beltlab.experiments.runs.output import provenance

    p = provenance()
    creator = f"beltlab {p['beltlab_version']}" + (f" ({p['git_commit']})" if "git_commit" in p else "")
    if fmt == "pdf":  # PDF takes its standard keys only
        return {"Creator": creator, "Subject": p["command_line"]}
    if fmt == "png":
        return {"Software": creator, "Comment": p["command_line"]}
    return {}


def save(fig, path: Path, close: bool = True) -> Path:
    fmt = path.suffix[1:]
    with atomic_path(path) as tmp, plt.rc_context(STYLE):  # (the font type is read at saving)
        fig.savefig(tmp, format=fmt, dpi=STYLE["savefig.dpi"], bbox_inches="tight", metadata=metadata(fmt))
    if close:
        plt.close(fig)
    return path


def legend_below(fig, ax=None, ncol: int = 3, **kw):
    """The legend outside the plotting area, below the axes: it can never hide data."""
    handles, labels = (ax or fig.axes[0]).get_legend_handles_labels()
    return fig.legend(handles, labels, loc="outside lower center", ncol=min(ncol, len(labels)),
                      frameon=False, **kw)


def unit_label(ds: xr.Dataset, name: str) -> str:
    """A unit by its node's loop position, the same in every figure."""
    node = named_positions(ds.sizes["node"])[name][0]
    return f"{name} unit (s = {float(ds.s_node[node]):.0f} m)"


def unit_series(ds: xr.Dataset, variable: str, name: str) -> xr.DataArray:
    dim = "element" if variable == "tension" else "node"
    return ds[variable].isel({dim: named_positions(ds.sizes["node"])[name][dim == "element"]})


def unit_histories(ds: xr.Dataset, variable: str, ylabel: str, scale: float, unit: str):
    relative = variable == "displacement"  # the units move together: show their differences too
    with plt.rc_context(STYLE):
        if relative:
            fig, (ax, ax2) = plt.subplots(2, 1, figsize=(COLUMN[0], COLUMN[1] * 1.6), sharex=True,
                                          layout="constrained")
        else:
            fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        for name, ls, grey in UNITS:
            ax.plot(ds.time, unit_series(ds, variable, name) * scale, ls=ls, color=grey,
                    label=unit_label(ds, name))
        ax.set_ylabel(f"{ylabel} ({unit})")
        ax.set_xlim(float(ds.time[0]), float(ds.time[-1]))
        if relative:
            drive = unit_series(ds, variable, "drive")
            for name, ls, grey in UNITS[1:]:
                ax2.plot(ds.time, (unit_series(ds, variable, name) - drive) * scale, ls=ls, color=grey)
            ax2.axhline(0.0, color=UNITS[0][2], ls=UNITS[0][1], lw=0.6)
            ax2.set_ylabel(f"Relative to drive ({unit})")
            ax2.set_xlabel("Time (s)")
        else:
            ax.set_xlabel("Time (s)")
        if variable == "tension":
            ax.set_title("drive unit: the tight side, the element entering the pulley", fontsize=6)
        legend_below(fig, ax, ncol=2)
        fig.suptitle(heading(ds, f"{ds.attrs['conveyor']}, {ds.attrs['law']}, {ds.attrs['integrator']}"),
                     fontsize=7)
    return fig


def paper_figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    files = []
    for stem, spec in PAPER.items():
        files += save_both(unit_histories(ds, *spec), outdir / stem)
    return files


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
        legend_below(fig, ax, ncol=3, fontsize=6)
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
        legend_below(fig, ax, ncol=3, fontsize=6)
    return fig


def crosscheck_figures(cc: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    return (save_both(convergence(cc), outdir / "convergence")
            + save_both(overlay(cc), outdir / "tension_overlay"))


def _first(ds: xr.Dataset, keep: tuple[str, ...] = ()) -> xr.Dataset:
    """Select the first entry of every comparison dim not in ``keep``."""
    return ds.isel({d: 0 for d in ("profile", "law", "integrator") if d in ds.dims and d not in keep})


def heading(ds: xr.Dataset, text: str) -> str:
    """A figure's title, marked when the run failed and only its samples before the failure are kept."""
    if not ds.attrs.get("partial"):
        return text
    return f"PARTIAL RUN, failed after t = {float(ds.time[-1]):g} s: {text}"


def _start(ds: xr.Dataset) -> str:
    """", <profile> start" for a figure that shows one profile of a comparison over profiles."""
    return f", {ds.profile.values[0]} start" if "profile" in ds.dims else ""


def law_panels(ds: xr.Dataset, variable: str, ylabel: str, scale: float, unit: str):
    """One panel per law: drive, carry and return units (first integrator and profile)."""
    sub = _first(ds, keep=("law",))
    laws = list(sub.law.values)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(laws), 1, figsize=(COLUMN[0], 1.3 * len(laws) + 0.8), sharex=True,
                                 sharey=True, layout="constrained", squeeze=False)  # one y-range
        for ax, law in zip(axes[:, 0], laws, strict=True):
            d = sub.sel(law=law)
            for name, ls, grey in UNITS:
                ax.plot(d.time, unit_series(d, variable, name) * scale, ls=ls, color=grey,
                        label=unit_label(ds, name))
            ax.set_ylabel(f"{ylabel} ({unit})")
            ax.set_title(law, fontsize=7, loc="left")
        legend_below(fig, axes[0, 0], ncol=2, fontsize=6)
        axes[-1, 0].set_xlabel("Time (s)")
        integ = str(ds.integrator.values[0]) if "integrator" in ds.dims else ds.attrs.get("integrator", "")
        fig.suptitle(f"{ds.attrs['conveyor']}: units by law ({integ}{_start(ds)})", fontsize=7)
    return fig


def peak_dots(ds: xr.Dataset):
    """The peak tension of each law as dots, one marker per integrator (the integrator spread is
    the scatter of a law's dots), and each law's peak relative to the first law in %.  Dots encode
    a value by position, not by a bar's length, so neither axis needs to start at zero."""
    sub = _first(ds, keep=("law", "integrator"))
    laws, ints = list(sub.law.values), list(sub.integrator.values)
    p = sub.peak_tension / 1e3
    rel = 100 * (p / p.isel(law=0) - 1)
    offsets = (np.arange(len(ints)) - (len(ints) - 1) / 2) * 0.12
    with plt.rc_context(STYLE):
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(COLUMN[0], COLUMN[1] * 1.1), layout="constrained")
        x = np.arange(len(laws))
        for k, name in enumerate(ints):
            style = dict(marker=MARKERS[k % len(MARKERS)], ls="none", ms=4, mfc="none",
                         color=GREYS[k % len(GREYS)], label=name)
            ax.plot(x + offsets[k], p.sel(integrator=name), **style)
            ax2.plot(x + offsets[k], rel.sel(integrator=name), **style)
        ax2.axhline(0.0, color="0.7", lw=0.6, zorder=0)
        spread = (p.max("integrator") - p.min("integrator")) / p.mean("integrator")
        slant = {"rotation": 35, "ha": "right", "rotation_mode": "anchor"} if len(laws) > 2 else {}
        for a in (ax, ax2):  # names slanted: side by side, longer ones would run into each other
            a.set_xticks(x, laws, **slant)
            a.set_xlim(-0.5, len(laws) - 0.5)
            a.margins(y=0.15)
        ax.set_ylabel("Peak tension (kN)")
        ax2.set_ylabel(f"Peak relative to {laws[0]} (%)")
        worst = float(spread.max())
        ax.set_title((f"relative integrator spread ≤ {worst:.1e}" if worst < 1e-4 else
                      f"integrator spread ≤ {worst:.2%}") + _start(ds), fontsize=6)
        legend_below(fig, ax, ncol=len(ints), fontsize=6)
    return fig


def tight_by_law(ds: xr.Dataset):
    """The laws' tight-side tension histories on one axes (first integrator and profile)."""
    sub = _first(ds, keep=("law",))
    tight = int(ds.attrs["tight_element"])
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        for k, law in enumerate(sub.law.values):
            ax.plot(sub.time, sub.tension.sel(law=law).isel(element=tight) / 1e3, ls=DASHES[k % len(DASHES)],
                    color=GREYS[k % len(GREYS)], label=str(law))
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Tight-side tension (kN)")
        ax.set_xlim(float(sub.time[0]), float(sub.time[-1]))
        legend_below(fig, ax, ncol=4)
        integ = str(sub.integrator.values) if "integrator" in sub.coords else ""
        fig.suptitle(f"{ds.attrs['conveyor']}: tight side by law ({integ}{_start(ds)})", fontsize=7)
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
        takeup_s = run_quantity(sub, "takeup_s")
        if takeup_s is not None:
            ax.axhline(float(takeup_s) / 1e3, color="white", lw=0.6, ls=":")
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Loop position s (km)")
        fig.colorbar(mesh, ax=ax, label="Tension (kN)")
        name = "" if "law" not in ds.dims else f" ({sub.law.item()}, {sub.integrator.item()})"
        ax.set_title(heading(ds, f"{ds.attrs['conveyor']}: return [0, L), carry [L, 2L){name}"), fontsize=7)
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
        legend_below(fig, ax, ncol=3)
        fig.suptitle(f"{ds.attrs['conveyor']}: start profiles ({sub.law.item()}, {sub.integrator.item()})",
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
        legend_below(fig, ax, ncol=4)
        fig.suptitle(f"{ds.attrs['conveyor']}: take-up travel by law{_start(ds)}", fontsize=7)
    return fig


def save_both(fig, stem: Path) -> list[Path]:
    """PNG for screens, PDF (vector) for the journal."""
    return [save(fig, stem.with_suffix(".png"), close=False), save(fig, stem.with_suffix(".pdf"))]


def comparison_figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    files = []
    for stem, spec in PAPER.items():
        files += save_both(law_panels(ds, *spec), outdir / f"compare_{stem}")
    for k, prof in enumerate(ds.profile.values if "profile" in ds.dims else [None]):  # each start's peaks
        one = ds if prof is None else ds.isel(profile=[k])
        files += save_both(peak_dots(one), outdir / ("compare_peak_tension" + ("" if k == 0 else f"_{prof}")))
    files += save_both(tight_by_law(ds), outdir / "compare_tight_tension")
    files += save_both(space_time(ds), outdir / "space_time_tension")
    if "takeup_displacement" in ds:
        files += save_both(takeup_by_law(ds), outdir / "compare_takeup")
    if "profile" in ds.dims:
        files += save_both(profile_comparison(ds), outdir / "compare_profiles")
    return files


LAW_STYLES = ("-", "--", ":", "-.")  # line styles of the laws, in order (greyscale-safe)


def _channel_panels(ds: xr.Dataset, draw, height: float, title: str | None = None, extra: int = 0):
    """A panel per record channel, in its own unit: ``draw(ax, c)`` fills panel c."""
    n = ds.sizes["channel"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(n, 1, figsize=(COLUMN[0], height * n + 0.6), sharex=True, squeeze=False,
                                 layout="constrained")
        for c, ax in enumerate(axes[:, 0]):
            draw(ax, c)
            ax.set_ylabel(f"{ds.channel.values[c]}\n[{ds.channel_units.values[c]}]", fontsize=6)
        axes[-1, 0].set_xlabel("Time [s]")
        if title:
            fig.suptitle(title, fontsize=8)
        legend_below(fig, axes[-1, 0], ncol=min(4, ds.sizes["law"] + extra))
    return fig


def identify_fit(ds: xr.Dataset):
    """The record against each law's fit, a panel per channel."""
    def draw(ax, c):
        ax.plot(ds.time, ds.measured[c], ".", ms=1.5, color="0.6", label="record")
        for i, law in enumerate(ds.law.values):
            ax.plot(ds.time, ds.fitted[i, c], LAW_STYLES[i % 4], color="0.1", label=str(law))
    return _channel_panels(ds, draw, 1.3, f"identify: best law {ds.attrs['best_law']}", extra=1)


def identify_residuals(ds: xr.Dataset):
    """Fitted minus measured, per channel and law."""
    def draw(ax, c):
        for i, law in enumerate(ds.law.values):
            ax.plot(ds.time, ds.fitted[i, c] - ds.measured[c], LAW_STYLES[i % 4],
                    color=("0.1", "0.4", "0.6", "0.8")[i % 4], label=str(law), lw=0.7)
        ax.axhline(0, color="0.5", lw=0.4)
    return _channel_panels(ds, draw, 1.1)


def identify_intervals(ds: xr.Dataset):
    """Each law's estimates with their 95 % intervals, relative to the best law's (or to the
    law's own estimate where the best law lacks the parameter)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        rows, labels = 0, []
        for i, law in enumerate(ds.law.values):
            for j, name in enumerate(ds.parameter.values):
                e = float(ds.estimate[i, j])
                if not np.isfinite(e):
                    continue
                lo, hi = float(ds.lower[i, j]), float(ds.upper[i, j])
                ax.errorbar([e], [rows], xerr=[[e - lo], [hi - e]], fmt="o", ms=3, color="0.1", capsize=2)
                labels.append(f"{law}: {name}")
                rows += 1
        ax.set_xscale("log")
        ax.set_yticks(range(rows), labels, fontsize=6)
        ax.invert_yaxis()
        ax.set_xlabel("Estimate with its 95 % interval (parameter's own unit)")
    return fig


def identify_figures(ds: xr.Dataset, outdir: str | Path) -> list[Path]:
    outdir = Path(outdir)
    return [*save_both(identify_fit(ds), outdir / "identify_fit"),
            *save_both(identify_residuals(ds), outdir / "identify_residuals"),
            *save_both(identify_intervals(ds), outdir / "identify_intervals")]
