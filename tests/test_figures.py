"""Figures a scientist can read (issue 15, "Figures"): colour bars on mode and dE maps, Fig. 11
legend outside the curves with distinguishable floors and a fitted y-range, Fig. 8 panels
not overlapping, titled coronagraph profile/throughput figures stating the photometric
aperture and not clipped, no empty yield figure, one colour bar on the distance-V plot.

The figures are built from small synthetic products (fast); ``save_figure`` is wrapped to
keep the matplotlib figure for inspection before the plot function closes it.
"""
import warnings

import numpy as np
import pandas as pd
import pytest
from PIL import Image

import yieldao._plotting as plotting

def basis(n=32, k=12):
    from yieldao.wavefront.products import ModalBasis
    y, x = np.mgrid[0:n, 0:n] / n - 0.5
    mask = x ** 2 + y ** 2 < 0.25
    rng = np.random.default_rng(0)
    modes = np.array([np.cos(2 * np.pi * (rng.uniform(-3, 3) * x + rng.uniform(-3, 3) * y))
                      * mask for _ in range(k)])
    frac = np.sort(rng.uniform(0.01, 0.3, k))[::-1]
    frac = frac / frac.sum()
    return ModalBasis(modes=modes, coefficients_m=rng.standard_normal((k, 50)) * 1e-11,
                      singular_values=np.sqrt(frac), variance_fraction=frac, mask=mask,
                      sample_interval_s=1e-2, total_variance_m2=1e-22, name="T")


def psd(k=4):
    from yieldao.wavefront.products import ModalPSD
    f = np.linspace(0, 50, 501)
    rows = [(3e-12) ** 2 / (1 + (f / (0.5 + i)) ** 2) / 10 for i in range(k)]
    return ModalPSD(f, np.array(rows), 100.0, name="T")


def sensitivity(m=48, n_modes=7, n_sep=41):
    from yieldao.coronagraph.products import ContrastSensitivity
    from yieldao.coronagraph.aplc import dark_hole_mask
    u = (np.arange(m) - m / 2 + 0.5) * 0.5
    rng = np.random.default_rng(1)
    wl = np.array([525e-9, 550e-9, 575e-9])
    e0 = (rng.standard_normal((3, m, m)) + 1j * rng.standard_normal((3, m, m))) * 1e-5
    de = (rng.standard_normal((n_modes, 3, m, m)) + 0j) * 3e6
    sep = np.linspace(0, 20, n_sep)
    thr = 0.3 * (1 - np.exp(-(sep / 3.0) ** 4))
    return ContrastSensitivity(wavelengths_m=wl, image_lod=u, e0=e0, de_per_m=de,
                               dark_hole=dark_hole_mask(u, 3.5, 12.0), separation_lod=sep,
                               core_throughput=thr,
                               core_area_lod2=np.full(n_sep, np.pi * 0.7 ** 2), label="APLC T")


def yield_summary(floors=(0.5, 0.1, 0.01), mags=np.arange(-4, 12, 1.0)):
    rows = []
    for f in floors:
        rows.append(dict(scenario="stable", floor_fraction=f, lgs_magnitude=np.nan,
                         yield_eecs=30.0, relative_yield=1.0))
        for m in mags:
            rel = (0.95 - 0.3 * f) / (1 + np.exp((m - 7) / 1.2)) + 0.05
            rows.append(dict(scenario="lgs", floor_fraction=f, lgs_magnitude=m,
                             yield_eecs=30 * rel, relative_yield=rel))
        for name, rel in (("no-ao", 0.05 + 0.1 * f), ("ngs-weighted", 0.6 - 0.2 * f),
                          ("ngs", 0.4 - 0.1 * f)):
            rows.append(dict(scenario=name, floor_fraction=f, lgs_magnitude=np.nan,
                             yield_eecs=30 * rel, relative_yield=rel))
    return pd.DataFrame(rows)


def allocations(scenarios=("stable", "ngs"), floors=(0.5, 0.1), n=40):
    rng = np.random.default_rng(2)
    frames = []
    for s in scenarios:
        for f in floors:
            frames.append(pd.DataFrame({"scenario": s, "floor_fraction": f,
                                        "distance_pc": rng.uniform(2, 20, n),
                                        "v_mag": rng.uniform(0, 8, n),
                                        "total_time_s": 10 ** rng.uniform(3, 6.5, n)}))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture
def captured(monkeypatch):
    """List of (figure, path) of every figure written; the figure is drawn once first."""
    import yieldao.ao.plots
    import yieldao.coronagraph.plots
    import yieldao.wavefront.plots
    import yieldao.yields.plots
    seen = []
    real = plotting.save_figure

    def keep(fig, path, **kw):
        out = real(fig, path, **kw)
        seen.append((fig, out))
        return out

    for mod in (yieldao.ao.plots, yieldao.coronagraph.plots, yieldao.wavefront.plots,
                yieldao.yields.plots):
        monkeypatch.setattr(mod, "save_figure", keep)
    return seen


def _colorbars(fig):
    return [a for a in fig.axes if getattr(a, "_colorbar", None) is not None]


def _panels(fig):
    return [a for a in fig.axes if getattr(a, "_colorbar", None) is None]


def _renderer(fig):
    """An Agg renderer of ``fig`` (pyplot.close leaves a bare canvas behind)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    if not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    return fig.canvas.get_renderer()


def _extent(artist, fig):
    return artist.get_window_extent(_renderer(fig))


def test_mode_maps_have_one_shared_colour_bar(tmp_path, captured):
    from yieldao.wavefront.plots import plot_modes
    plot_modes(basis(k=7), tmp_path / "modes.png", n_modes=7)
    (fig, path), = captured
    assert path.exists() and len(_colorbars(fig)) == 1
    assert "RMS" in _colorbars(fig)[0].get_ylabel()
    # one image of 7 tiles, one scale: each tile is one mode (row r at the top, bottom-up
    # inside its tile as origin="lower"), NaN outside the pupil and between the tiles
    (ax,) = _panels(fig)
    (im,) = ax.get_images()
    b = basis(k=7)
    lim = np.abs(b.modes[:7][:, b.mask]).max()
    assert im.get_clim() == (-lim, lim)
    data = np.ma.filled(im.get_array().astype(float), np.nan)
    n = b.mask.shape[0]
    gap = n // 6
    for i in range(7):
        r, c = divmod(i, 5)
        y0, x0 = gap + r * (n + gap), c * (n + gap)
        tile = data[y0:y0 + n, x0:x0 + n][::-1]
        np.testing.assert_array_equal(tile, np.where(b.mask, b.modes[i], np.nan))
    assert np.isnan(data[:gap]).all() and np.isnan(data[:, n:n + gap]).all()
    labels = [t.get_text() for t in ax.texts]
    assert [f"mode {i + 1}" for i in range(7)] == [t for t in labels if t.startswith("mode")]
    assert sum(t.endswith("%") for t in labels) == 7


def test_de_maps_have_a_colour_bar_and_profile_throughput_are_titled(tmp_path, captured):
    from yieldao.coronagraph.plots import plot_sensitivity
    paths = plot_sensitivity(sensitivity(), tmp_path)
    figs = {p.name: f for f, p in captured}
    assert [p.name for p in paths] == ["E0.png", "dE_modes.png", "static_profile.png",
                                       "throughput.png"]
    assert len(_colorbars(figs["dE_modes.png"])) == 1
    assert len(_colorbars(figs["E0.png"])) == 1
    for name in ("static_profile.png", "throughput.png"):
        (ax,) = figs[name].axes
        assert ax.get_title()
    title = figs["throughput.png"].axes[0].get_title()
    assert "aperture" in title and "radius 0.70" in title


def test_coronagraph_figures_are_not_clipped(tmp_path, captured):
    """Saved with a tight bounding box: the PNG is the size of the drawn artists (a fixed
    figure canvas would cut a long title or label and differ in size)."""
    from yieldao.coronagraph.plots import plot_sensitivity
    plot_sensitivity(sensitivity(n_modes=3), tmp_path)
    assert len(captured) == 4
    for fig, path in captured:
        bb = fig.get_tightbbox(_renderer(fig))          # inches, all artists
        w, h = Image.open(path).size
        pad = 2 * 0.1                                   # savefig's default pad_inches
        assert w == pytest.approx((bb.width + pad) * plotting.DPI, rel=0.02), path.name
        assert h == pytest.approx((bb.height + pad) * plotting.DPI, rel=0.02), path.name


def test_halfmax_aperture_is_stated_as_an_area_range():
    from dataclasses import replace
    from yieldao.coronagraph.plots import aperture_text
    s = sensitivity()
    s = replace(s, core_area_lod2=np.linspace(1.2, 1.6, s.separation_lod.size))
    assert "half" in aperture_text(s) and "1.20-1.60" in aperture_text(s)


def _lines_by_style(ax):
    return [ln for ln in ax.get_lines() if ln.get_label().startswith("_")]


def test_fig11_legend_outside_floors_distinguishable_ylim_fitted(tmp_path, captured):
    from yieldao.yields.plots import plot_relative_yield
    summ = yield_summary()
    summ["relative_yield"] = 0.3 + 0.7 * summ["relative_yield"]       # all >= 33 %
    summ.loc[(summ.scenario == "lgs") & (summ.lgs_magnitude == -4), "relative_yield"] = 1.12
    assert plot_relative_yield(summ, tmp_path / "f11.png") == tmp_path / "f11.png"
    (fig, _), = captured
    (ax,) = fig.axes
    frame = _extent(ax, fig)
    legends = [a for a in ax.artists if a.__class__.__name__ == "Legend"]
    assert len(legends) == 2
    for leg in legends:
        assert _extent(leg, fig).x0 > frame.x1                     # right of the curves
    # LGS curves: one colour, a different line style (and marker) per floor
    lgs = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    assert len(lgs) == 3 and len({ln.get_color() for ln in lgs}) == 1
    assert len({(str(ln.get_linestyle()), ln.get_marker()) for ln in lgs}) == 3
    # horizontal levels: colour = scenario, line style = floor -> all 9 distinguishable
    levels = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    assert len(levels) == 9
    assert len({(ln.get_color(), str(ln.get_linestyle())) for ln in levels}) == 9
    # y-range fitted: nothing clipped above 100 %, no empty band down to 0
    values = 100 * summ[summ.scenario != "stable"].relative_yield
    lo, hi = ax.get_ylim()
    assert lo <= values.min() and hi >= values.max() == pytest.approx(112)
    assert lo > 0.5 * values.min() and hi - values.max() < 0.1 * (values.max() - values.min())


def test_empty_yield_figures_are_not_written(tmp_path):
    from yieldao.yields.plots import EmptyFigureWarning, plot_relative_yield, plot_targets
    only_stable = yield_summary()
    only_stable = only_stable[only_stable.scenario == "stable"]
    with pytest.warns(EmptyFigureWarning, match="f11.png not written"):
        assert plot_relative_yield(only_stable, tmp_path / "f11.png") is None
    with pytest.warns(EmptyFigureWarning, match="no observed target"):
        assert plot_targets(allocations(scenarios=("lgs",)), tmp_path / "t.png") is None
    with pytest.warns(EmptyFigureWarning):
        assert plot_targets(pd.DataFrame(), tmp_path / "t.png") is None
    assert list(tmp_path.iterdir()) == []


def test_targets_plot_has_one_shared_colour_bar(tmp_path, captured):
    from yieldao.yields.plots import plot_targets
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plot_targets(allocations(floors=(0.5, 0.1, 0.01)), tmp_path / "t.png")
    (fig, _), = captured
    assert len(_colorbars(fig)) == 1 and len(_panels(fig)) == 6
    assert len({ax.get_xlim() for ax in _panels(fig)}) == 1         # shared axes
    norms = {id(c.norm) for ax in _panels(fig) for c in ax.collections}
    assert len(norms) == 1                                           # one colour scale


def test_fig8_panels_do_not_overlap(tmp_path, captured):
    from yieldao.ao.model import modal_residuals
    from yieldao.ao.plots import plot_psd_before_after
    p = psd()
    plot_psd_before_after(tmp_path / "f8.png", p, modal_residuals(p, [0.0, 4.0], 100.0), 4.0)
    (fig, _), = captured
    r = _renderer(fig)
    boxes = [ax.get_tightbbox(r) for ax in fig.axes]
    assert len(boxes) == 3
    for i in range(3):
        for j in range(i + 1, 3):
            a, b = boxes[i], boxes[j]
            assert a.x1 <= b.x0 or b.x1 <= a.x0, (i, j)              # side by side, apart
    texts = [fig._suptitle] + [ax.title for ax in fig.axes]
    for ax in fig.axes:                     # titles clear of the neighbouring panels' frames
        for t in texts[1:]:
            if t.axes is not ax:
                assert not _extent(t, fig).overlaps(_extent(ax, fig))


def test_yield_cli_stable_only_says_why_fig11_is_missing(tmp_path, capsys):
    from yieldao.cli import main
    from yieldao.contrast.fits_io import to_fits
    from yieldao.yields.catalog import default_catalog_path
    from yieldao.yields.examples import example_contrast_map
    cat = pd.read_csv(default_catalog_path())
    cat[cat["distance_pc"] < 6.0].to_csv(tmp_path / "cat.csv", index=False)
    to_fits(example_contrast_map(magnitudes=[-4.0, 4.0, 11.0]), tmp_path / "ao.fits")
    out = tmp_path / "out"
    rc = main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--scenario", "stable",
               "--floor", "0.5", "--catalog", str(tmp_path / "cat.csv"), "--planets", "200",
               "--out", str(out), "--set", "yields.mission_time_yr=0.2"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "relative_yield_vs_lgs_magnitude.png not written" in text and "1 figure " in text
    assert not (out / "relative_yield_vs_lgs_magnitude.png").exists()
    assert (out / "targets_distance_v.png").stat().st_size > 1000


def test_log_axes_over_many_decades_lose_their_minor_ticks_only():
    plt = plotting.pyplot()
    fig, (wide, narrow, linear) = plt.subplots(1, 3, figsize=(15, 6))
    wide.loglog([1e-1, 1e2], [1e-7, 1.0])          # x: 3 decades (+ margins), y: 7
    narrow.loglog([1.0, 100.0], [1.0, 50.0])       # 2 and 1.7 decades
    linear.plot([0, 1], [0, 1])
    assert len(wide.yaxis.get_minorticklocs()) > 0  # matplotlib draws them by default
    assert plotting.thin_log_minor_ticks(fig, max_decades=4.0) == 1
    assert len(wide.yaxis.get_minorticklocs()) == 0
    assert len(wide.xaxis.get_minorticklocs()) > 0
    assert len(narrow.xaxis.get_minorticklocs()) > 0
    assert len(narrow.yaxis.get_minorticklocs()) > 0
    assert len(wide.yaxis.get_majorticklocs()) > 0
    plt.close(fig)
