"""Figures: no legend over plotted data (matplotlib's bounding boxes), PNG and PDF for every
figure, one y-range across law panels, the drive unit labelled alike in every figure."""

import numpy as np
import pytest
import xarray as xr
from conftest import small_config

from beltlab.experiments.plots import figures
from beltlab.experiments.plots.figures import plt
from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config
from beltlab.experiments.studies import comparison as compare
from beltlab.experiments.studies import fitting as fit


@pytest.fixture(scope="module")
def one_run():
    return run.simulate(config.loads(small_config(t_end=4.0)), progress=False)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    path = tmp_path_factory.mktemp("cmp") / "small.toml"
    path.write_text(small_config(t_end=4.0))
    with pytest.warns(UserWarning, match="maxwell"):
        return compare.compare(str(path), ("voigt", "maxwell", "nordell4"), ("wilson", "newmark"),
                               progress=False)


def crosscheck_like(one):
    """A dataset with the variables of a crosscheck, from one run's tight side."""
    T = one.tension.isel(element=-1).values
    names = ["wilson", "newmark", "bdf"]
    dts = np.array([0.05, 0.025, 0.0125])
    return xr.Dataset(
        {"error": (("fixed", "dt"), np.outer([1, 2], dts**2)), "observed_order": ("fixed", [2.0, 2.0]),
         "tight_tension": (("integrator", "time"), np.array([T, T * 1.001, T * 0.999])),
         "reference_tension": ("time", T)},
        coords={"fixed": names[:2], "integrator": names, "dt": dts, "time": one.time.values})


def data_overlapping(fig) -> list[str]:
    """Every plotted point (lines at their vertices and ten points along each segment, markers,
    bars) in display coordinates, tested against every legend's bounding box."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    assert legends, "figure has no legend"
    boxes = [leg.get_window_extent(renderer) for leg in legends]
    hits = []
    for ax in fig.axes:
        clip = ax.get_window_extent(renderer)
        for line in ax.get_lines():
            xy = np.column_stack(line.get_data()).astype(float)
            if len(xy) > 1:  # points along the segments too, not only the vertices
                u = np.linspace(0, 1, 10, endpoint=False)[:, None, None]
                xy = (xy[:-1] + u * (xy[1:] - xy[:-1])).reshape(-1, 2)
            pts = line.get_transform().transform(xy)
            pts = pts[np.isfinite(pts).all(axis=1)]
            pts = pts[(pts[:, 0] >= clip.x0) & (pts[:, 0] <= clip.x1) & (pts[:, 1] >= clip.y0)
                      & (pts[:, 1] <= clip.y1)]  # what is drawn: inside the axes
            for box in boxes:
                if ((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0)
                        & (pts[:, 1] <= box.y1)).any():
                    hits.append(line.get_label())
        for patch in ax.patches:
            if any(patch.get_window_extent(renderer).overlaps(box) for box in boxes):
                hits.append(str(patch))
    return hits


def test_the_overlap_check_finds_a_legend_over_data(one_run):
    fig, ax = plt.subplots()
    ax.plot(one_run.time, one_run.tension.isel(element=-1), label="tight side")
    ax.legend(loc="center", fontsize=30)
    assert data_overlapping(fig)
    plt.close(fig)


def every_figure(one_run, compared):
    t = np.linspace(0.1, 10, 40)
    r = fit.Fit("maxwell", "relaxation", ["EA", "eta"], np.array([1e8, 1e8]), np.array([1e6, 1e6]), 0.01,
                t, 1e8 * np.exp(-t), 1e8 * np.exp(-t))
    cc = crosscheck_like(one_run)
    for stem, spec in figures.PAPER.items():
        yield f"paper {stem}", figures.unit_histories(one_run, *spec)
        yield f"compare {stem}", figures.law_panels(compared, *spec)
    yield "peak dots", figures.peak_dots(compared)
    yield "tight by law", figures.tight_by_law(compared)
    yield "take-up by law", figures.takeup_by_law(compared)
    yield "convergence", figures.convergence(cc)
    yield "crosscheck overlay", figures.overlay(cc)
    yield "fit", fit.figure(r)


def test_no_legend_hides_data(one_run, compared):
    for name, fig in every_figure(one_run, compared):
        assert not data_overlapping(fig), name
        plt.close(fig)


def test_law_panels_share_one_y_range_and_label_the_drive_as_the_run_figures_do(one_run, compared):
    fig = figures.law_panels(compared, *figures.PAPER["fig4_tension"])
    limits = {ax.get_ylim() for ax in fig.axes}
    assert len(limits) == 1
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    plt.close(fig)
    for stem, spec in figures.PAPER.items():
        f = figures.unit_histories(one_run, *spec)
        assert [ln.get_label() for ln in f.axes[0].get_lines()] == labels, stem
        plt.close(f)
    assert labels[0] == "drive unit (s = 0 m)"


def test_fig7_separates_the_units(one_run):
    """The units' displacements differ by centimetres on tens of metres: the second panel shows the
    differences to the drive, which are the belt's stretch, not zero."""
    fig = figures.unit_histories(one_run, *figures.PAPER["fig7_displacement"])
    assert len(fig.axes) == 2
    lines = fig.axes[1].get_lines()
    x0 = one_run.displacement.isel(node=0).values
    carry = one_run.displacement.isel(node=3 * one_run.sizes["node"] // 4).values
    np.testing.assert_allclose(lines[0].get_ydata(), carry - x0)
    assert np.ptp(lines[0].get_ydata()) > 0
    plt.close(fig)


def test_every_figure_is_written_as_png_and_pdf(tmp_path, one_run, compared):
    files = (figures.paper_figures(one_run, tmp_path / "run")
             + figures.comparison_figures(compared, tmp_path / "c")
             + figures.crosscheck_figures(crosscheck_like(one_run), tmp_path / "cc"))
    stems = {f.with_suffix("") for f in files}
    for stem in stems:
        assert stem.with_suffix(".png").stat().st_size > 0 and stem.with_suffix(".pdf").stat().st_size > 0
    assert len(files) == 2 * len(stems)


def test_figure_files_carry_their_provenance(tmp_path, one_run):
    from PIL import Image

    from beltlab.experiments import __version__
    png, pdf = figures.save_both(figures.space_time(one_run), tmp_path / "st")
    with Image.open(png) as im:
        assert im.info["Software"].startswith(f"beltlab {__version__}") and "Comment" in im.info
    assert f"beltlab {__version__}".encode() in pdf.read_bytes()


def test_pdfs_embed_truetype_not_type3_fonts(one_run, tmp_path):
    # journals refuse Type 3 fonts, matplotlib's default in a PDF
    path = figures.save(figures.unit_histories(one_run, *figures.PAPER["fig4_tension"]), tmp_path / "f.pdf")
    data = path.read_bytes()
    assert b"/FontFile2" in data and b"/Subtype /Type3" not in data
