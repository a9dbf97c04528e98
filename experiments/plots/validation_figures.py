"""Figures of `beltlab validate`: each case's model against published, and Lodewijks' five starts
side by side (his Figs. 8.41-8.42).  Legends sit outside the axes, so they never hide data."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from beltlab.experiments.plots.figures import STYLE, save_both
from beltlab.experiments.runs import measures

DASHES = ["-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1))]
SHORT = {"peak drive-entry strain": "ε₁,max", "peak take-up travel": "y_max", "post-start period": "period",
         "running tension at the drive entry (mean after the start)": "running tension",
         "time of the peak strain": "t of ε₁,max", "time of the largest take-up travel": "t of y_max"}


def against_published(df: pd.DataFrame):
    """beltlab / published for every row, with each row's band."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(5.0, 0.16 * len(df) + 1.0), layout="constrained")
        y = np.arange(len(df))[::-1]
        ratio = df.beltlab.to_numpy(float) / df.published.to_numpy(float)
        for yi, band in zip(y, df.band.to_numpy(float), strict=True):
            if band == band:
                ax.plot([1 - band, 1 + band], [yi, yi], color="0.8", lw=4, solid_capstyle="butt")
        judged = np.isin(df.result.to_numpy(), ("pass", "FAIL"))
        ax.plot(ratio[judged], y[judged], "ko", ms=3, label="judged (grey: band)")
        ax.plot(ratio[~judged], y[~judged], "o", mfc="white", mec="k", ms=3,
                label="shown or open, not judged")
        ax.axvline(1.0, color="k", lw=0.5)
        labels = [f"{c.split()[0]}, {v}: {SHORT.get(q, q)}"
                  for c, v, q in zip(df.case, df.variant, df.quantity, strict=True)]
        ax.set_yticks(y, labels, fontsize=6)
        finite = ratio[np.isfinite(ratio)]
        ax.set_xlim(min(0.5, finite.min() - 0.05), max(1.5, finite.max() + 0.05))
        ax.set_xlabel("beltlab / published")
        fig.legend(loc="outside upper center", ncol=2, frameon=False)
    return fig


def lodewijks_starts(runs: dict, EA: float):
    """Drive-entry strain and take-up travel of the five starts."""
    with plt.rc_context(STYLE):
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(3.5, 4.0), sharex=True, layout="constrained")
        for k, (name, ds) in enumerate(runs.items()):
            t = ds.time.values
            top.plot(t, measures.drive_entry_strain(ds, EA), ls=DASHES[k % 5], color="k", lw=0.8, label=name)
            bottom.plot(t, ds.takeup_displacement, ls=DASHES[k % 5], color="k", lw=0.8)
        top.set_ylabel("Strain at the drive entry (1)")
        bottom.set_ylabel("Take-up travel (m)")
        bottom.set_xlabel("Time (s)")
        fig.legend(loc="outside upper center", ncol=2, frameon=False)
    return fig


def harrison_start(ds):
    with plt.rc_context(STYLE):
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(3.5, 3.6), sharex=True, layout="constrained")
        top.plot(ds.time, ds.tension.isel(element=ds.sizes["element"] - 1) / 1e3, color="k", lw=0.8)
        top.set_ylabel("Drive-entry tension (kN)")
        bottom.plot(ds.time, ds.takeup_displacement, color="k", lw=0.8)
        bottom.set_ylabel("Take-up travel (m)")
        bottom.set_xlabel("Time (s)")
    return fig


def write(df: pd.DataFrame, runs: dict, outdir: Path, EA: float) -> list[Path]:
    files = save_both(against_published(df), outdir / "validation_against_published")
    lod = {v: ds for (c, v), ds in runs.items() if c.startswith("Lodewijks")}
    if lod:
        files += save_both(lodewijks_starts(lod, EA), outdir / "lodewijks_starts")
    for (c, _), ds in runs.items():
        if c.startswith("Harrison"):
            files += save_both(harrison_start(ds), outdir / "harrison_start")
    return files
