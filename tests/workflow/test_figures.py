"""Figures of a real tiny campaign (and of hand-made study, effect and residual tables):
every figure is drawn, written as a PNG that loads, and has the expected panels and labels."""
import argparse
import json
import sys

import matplotlib
import numpy as np
import pandas as pd
import pytest
import xarray as xr
from matplotlib.container import ErrorbarContainer
from matplotlib.figure import Figure
from PIL import Image

from soilbin.workflow.report import figures
from soilbin.workflow.analysis.context import Context
from soilbin.workflow.cli import main
from soilbin.workflow.analysis.relerror import compare, to_dataset

TITLES = ["small / friction", "small / cohesion", "medium / friction", "medium / cohesion"]


def check_png(fig, path):
    """``path`` is the only file of its folder (no temporary left), a PNG of the figure's size."""
    assert isinstance(fig, Figure)
    assert [p.name for p in path.parent.iterdir()] == [path.name]
    assert path.stat().st_size > 1000
    with Image.open(path) as img:
        img.load()
        assert img.format == "PNG"
        w, h = fig.get_size_inches() * figures.DPI
        # matplotlib may truncate a size a hair below an integer: allow one pixel
        assert abs(img.size[0] - w) < 1 and abs(img.size[1] - h) < 1


def out(tmp_path, name):
    folder = tmp_path / name
    folder.mkdir()
    return folder / f"{name}.png"


def errorbars(ax):
    return [c for c in ax.containers if isinstance(c, ErrorbarContainer)]


def xdata_range(ax, patch):
    """The x extent [data units] of an axvspan patch."""
    xy = patch.get_transform().transform(patch.get_path().vertices)
    x = ax.transData.inverted().transform(xy)[:, 0]
    return x.min(), x.max()


@pytest.fixture(scope="module")
def campaign(tiny_campaign):
    _, results = tiny_campaign
    folder = results / "paper" / "tiny"
    ds = xr.load_dataset(folder / "campaign.nc")
    runs = {}
    for f in sorted((folder / "runs").glob("*.nc")):
        r = xr.load_dataset(f)
        runs[r.attrs["tool"], r.attrs["model"], float(r.attrs["speed"])] = r
    return ds, runs


@pytest.fixture(scope="module")
def errors(tiny_campaign, tmp_path_factory):
    """DEM and analytic against synthetic measurements with a hidden width effect."""
    config, results = tiny_campaign
    csv = tmp_path_factory.mktemp("measured") / "m.csv"
    assert main(["synth", "--config", str(config), "--preset", "tiny", "--results", str(results),
                 "--out", str(csv), "--effect", "width", "--magnitude", "0.3"]) == 0
    ctx = Context(argparse.Namespace(config=str(config), preset="tiny", results=str(results),
                                     set=None))
    return compare(ctx.simulated(), ctx.measured(csv), ctx.analytic())


def test_draught_vs_travel(campaign, tmp_path):
    ds, runs = campaign
    path = out(tmp_path, "travel")
    measured = {("small", "friction", 1.0): pd.DataFrame(
        dict(travel_m=np.linspace(0, 0.3, 20), draught_N=np.full(20, 50.0)))}
    fig = figures.draught_vs_travel(ds, path, measured_series=measured)
    check_png(fig, path)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == TITLES  # rows tools, columns models
    assert [ax.get_xlabel() for ax in axes] == ["", "", "tool travel [m]", "tool travel [m]"]
    assert [ax.get_ylabel() for ax in axes] == ["draught [N]", "", "draught [N]", ""]
    assert [len(ax.lines) for ax in axes] == [3, 2, 2, 2]  # a line per speed (+ measured)
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert labels == ["steady window", "1 m/s", "measured 1 m/s", "2 m/s"]
    line = axes[2].lines[1]  # medium / friction at 2 m/s
    np.testing.assert_array_equal(
        line.get_ydata(), ds.draught_series.sel(tool="medium", speed=2.0, model="friction"))
    bin_width = ds.attrs["travel_bin"]
    for ax, (tool, model) in zip(axes, [t.split(" / ") for t in TITLES]):
        (span,) = ax.patches  # the steady window, from the parameters and the travel
        start, end = xdata_range(ax, span)
        assert start == pytest.approx(0.05)  # the tiny preset's run_in [m]
        for speed in ds.speed.values:
            r = runs[tool, model, float(speed)]
            steady = r.travel.values[r.steady.values.astype(bool)]
            assert abs(end - (r.attrs["travel_total"] - 0.02)) <= bin_width
            assert steady.max() <= end + bin_width and steady.min() >= start - 1e-12
    assert not any(ax.patches for ax in figures.draught_vs_travel(ds, steady=False).axes)


def test_means_vs_measured(errors, tmp_path):
    path = out(tmp_path, "means")
    fig = figures.means_vs_measured(errors.conditions, path)
    check_png(fig, path)
    assert [ax.get_title() for ax in fig.axes] == TITLES
    assert fig.axes[2].get_xlabel() == "speed [m/s]"
    assert fig.axes[0].get_ylabel() == "mean draught [N]"
    for ax in fig.axes:
        bars = errorbars(ax)
        assert [b.get_label() for b in bars] == ["measured", "DEM", "analytic"]
        assert all(len(b.lines[0].get_xdata()) == 2 for b in bars)  # two speeds
    c = errors.conditions
    dem = c[(c.source == "DEM") & (c.tool == "small") & (c.model == "friction")]
    np.testing.assert_allclose(errorbars(fig.axes[0])[1].lines[0].get_ydata(), dem.simulated_N)
    np.testing.assert_allclose(errorbars(fig.axes[0])[0].lines[0].get_ydata(), dem.measured_N)


@pytest.mark.parametrize("as_dataset", [False, True])
def test_relative_error_heatmap(errors, tmp_path, as_dataset):
    path = out(tmp_path, "heat")
    fig = figures.relative_error_heatmap(to_dataset(errors) if as_dataset else errors, path)
    check_png(fig, path)
    heat, colorbar = fig.axes[:2], fig.axes[2]
    assert len(fig.axes) == 3
    assert [ax.get_title() for ax in heat] == ["DEM", "analytic"]
    assert colorbar.get_ylabel() == "signed relative error 100 (S - M)/M [%]"
    assert "SYNTHETIC" in fig.get_suptitle()
    c = errors.conditions
    for ax, source in zip(heat, ["DEM", "analytic"]):
        assert ax.get_xlabel() == "speed [m/s]" and ax.get_ylabel() == "tool / model"
        assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2"]
        rows = [t.get_text().split("\n")[0] for t in ax.get_yticklabels()]
        assert rows == TITLES
        (image,) = ax.images
        assert image.get_array().shape == (4, 2)
        assert image.norm.vmin == pytest.approx(-image.norm.vmax)  # centred at 0
        expected = c[c.source == source].set_index(["tool", "model", "speed_m_s"]).signed_re_pct
        for text in ax.texts:
            k, r = (round(v) for v in text.get_position())  # (column, row)
            tool, model = rows[r].split(" / ")
            assert float(text.get_text()) == pytest.approx(
                expected[tool, model, [1.0, 2.0][k]], abs=0.05)
        assert len(ax.texts) == 8
    limit = np.abs(c.signed_re_pct).max()
    assert heat[0].images[0].norm.vmax == pytest.approx(limit)  # one scale for both panels


def test_surface_profiles(campaign, tmp_path):
    _, runs = campaign
    run = runs["medium", "cohesion", 2.0]
    path = out(tmp_path, "profiles")
    fig = figures.surface_profiles(run, path)
    check_png(fig, path)
    assert len(fig.axes) == run.sizes["section"] == 3
    assert [ax.get_title() for ax in fig.axes] == [f"section x = {x:.3f} m"
                                                   for x in run.section_x.values]
    assert all(ax.get_xlabel() == "lateral position y [m]" for ax in fig.axes)
    assert fig.axes[0].get_ylabel() == "surface height z [m]"
    for k, ax in enumerate(fig.axes):
        before, after = ax.lines
        np.testing.assert_array_equal(before.get_ydata(), run.profile_before.values[k])
        np.testing.assert_array_equal(after.get_ydata(), run.profile_after.values[k])
        start, end = xdata_range(ax, ax.patches[0])  # the tool's lateral extent
        assert end - start == pytest.approx(run.attrs["tool_width"])
    assert "medium / cohesion at 2 m/s" in fig.get_suptitle()


def test_coordination_view(campaign, tmp_path):
    _, runs = campaign
    run = runs["small", "friction", 2.0]
    path = out(tmp_path, "coordination")
    fig = figures.coordination_view(run, path)
    check_png(fig, path)
    top, section, colorbar = fig.axes
    assert top.get_ylabel() == "y across the bin [m]"
    assert section.get_xlabel() == "x along the travel [m]"
    assert section.get_ylabel() == "z height [m]"
    assert colorbar.get_ylabel() == "coordination number [1]"
    (clumps,) = top.collections
    assert len(clumps.get_offsets()) == run.sizes["particle"]
    assert sorted(clumps.get_array()) == sorted(run.particle_coordination.values)
    slab = np.abs(run.particle_y.values - 0.35 / 2) < 0.05  # the tiny bin is 0.35 m wide
    (cut,) = section.collections
    assert len(cut.get_offsets()) == slab.sum() > 0
    assert f"({slab.sum()} clumps)" in section.get_title()
    surface = [line.get_ydata()[0] for line in section.lines]
    assert surface[0] == pytest.approx(run.attrs["surface_height"])
    assert surface[0] - surface[1] == pytest.approx(0.08)  # the tiny preset's depth


def panel_pixels(fig, path, ax):
    """The RGB pixels (int array) of the PNG at ``path`` of ``fig`` inside ``ax``'s box."""
    with Image.open(path) as img:
        rgb = np.asarray(img.convert("RGB")).astype(int)
    h, w, _ = rgb.shape
    box = ax.get_position()  # figure fractions, y up
    return rgb[int((1 - box.y1) * h):int((1 - box.y0) * h), int(box.x0 * w):int(box.x1 * w)]


def test_bed_view(campaign, tmp_path):
    _, runs = campaign
    run = runs["medium", "cohesion", 2.0]
    path = out(tmp_path, "bed")
    fig = figures.bed_view(run, path)
    check_png(fig, path)
    view, section, colorbar = fig.axes
    assert view.name == "3d"
    assert (view.get_xlabel(), view.get_ylabel(), view.get_zlabel()) == (
        "x along the travel [m]", "y across [m]", "z height [m]")
    assert (section.get_xlabel(), section.get_ylabel()) == ("y across the bin [m]",
                                                            "z height [m]")
    assert colorbar.get_ylabel() == "vertical displacement dz [mm]"
    assert "medium / cohesion at 2 m/s" in fig.get_suptitle()
    clumps, tool = view.collections
    n = run.sizes["particle"]
    assert len(clumps.get_offsets()) == n and f"({n} clumps)" in view.get_title()
    dz_mm = 1e3 * run.particle_dz.values.astype(float)
    np.testing.assert_allclose(np.sort(clumps.get_array()), np.sort(dz_mm))
    assert clumps.norm.vmin == pytest.approx(-clumps.norm.vmax)  # diverging, centred on 0
    assert clumps.norm.vmax == pytest.approx(np.percentile(np.abs(dz_mm), 98))
    diameter = np.sort(np.sqrt(clumps.get_sizes()))  # marker size [pt] grows with the radius
    np.testing.assert_allclose(diameter / np.sort(run.particle_radius.values), diameter[0]
                               / np.sort(run.particle_radius.values)[0], rtol=1e-5)
    assert 0 < len(tool.get_paths()) <= run.sizes["tool_triangle"]
    ranges = [np.ptp(view.get_xlim()), np.ptp(view.get_ylim()), np.ptp(view.get_zlim())]
    aspect = np.asarray(view.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], np.divide(ranges, ranges[0]), rtol=1e-6)
    x_mid = 0.6 / 2  # the tiny bin is 0.6 m long
    slab = np.abs(run.particle_x.values - x_mid) < 0.04
    (cut,) = section.collections
    assert len(cut.get_offsets()) == slab.sum() > 0
    assert f"({slab.sum()} clumps)" in section.get_title()
    # not blank: in the 3-D panel, clumps cover the panes (non-white) and both lifted (red)
    # and sunk (blue) clumps show. Measured on this run: 39 % non-white, 4.8 % red, 3.1 %
    # blue; the same panel without clumps: 10 % non-white (panes, grid, labels), 0 % of
    # either colour; with dz = 0 everywhere: 0 % of either colour.
    rgb = panel_pixels(fig, path, view)
    assert (rgb.min(axis=2) < 235).mean() > 0.2
    assert ((rgb[..., 0] - rgb[..., 2]) > 60).mean() > 0.01  # red: lifted
    assert ((rgb[..., 2] - rgb[..., 0]) > 60).mean() > 0.01  # blue: sunk
    with pytest.raises(ValueError, match=r"missing \['tool_vertices', 'tool_triangles', "
                                         r"'tool_origin_end'\]"):
        figures.bed_view(run.drop_vars(["tool_vertices", "tool_triangles", "tool_origin_end"]))


def study(values, tools=("medium", "small"), wall=True, labels=None):
    v = np.asarray(values, float)
    n, m = len(v), len(tools)
    data = dict(draught_mean=(("value", "tool"), 100 + np.outer(np.arange(n), np.arange(1, m + 1))),
                draught_std=(("value", "tool"), np.full((n, m), 8.0)),
                draught_se=(("value", "tool"), np.full((n, m), 3.0)))
    if wall:
        data["run_wall_time"] = (("value", "tool"), np.full((n, m), 10.0))
    coords = dict(value=("value", v, dict(units="Pa")), tool=list(tools))
    if labels:
        coords["value_label"] = ("value", labels)
    return xr.Dataset(data, coords=coords, attrs=dict(parameter="base.contact.young"))


def test_sensitivity_curve_numeric_over_decades(tmp_path):
    path = out(tmp_path, "study")
    fig = figures.sensitivity_curve(study([5e4, 2e5, 1e6, 1e7]), path)
    check_png(fig, path)
    ax, twin = fig.axes
    assert ax.get_xscale() == "log"
    assert ax.get_xlabel() == "base.contact.young [Pa]"
    assert ax.get_ylabel() == "mean draught [N]"
    assert "standard error" in ax.get_title()
    bars = errorbars(ax)
    assert [b.get_label() for b in bars] == ["medium", "small"]  # a line per tool
    (segments,) = bars[0].lines[2]
    lengths = [s[1, 1] - s[0, 1] for s in segments.get_segments()]
    np.testing.assert_allclose(lengths, 6.0)  # +-1 se of 3 N
    assert twin.get_ylabel() == "wall time per value [s]"
    np.testing.assert_allclose(twin.lines[0].get_ydata(), 20.0)  # summed over the two tools
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["medium", "small", "wall time"]


def test_sensitivity_curve_linear_and_categorical(tmp_path):
    fig = figures.sensitivity_curve(study([1e5, 2e5, 5e5], wall=False), error="std")
    (ax,) = fig.axes
    assert ax.get_xscale() == "linear"
    (segments,) = errorbars(ax)[0].lines[2]
    np.testing.assert_allclose([s[1, 1] - s[0, 1] for s in segments.get_segments()], 16.0)
    labels = ["sphere", "5:90:5", "1/3 each", "tetrahedron"]
    path = out(tmp_path, "clumps")
    ds = study(np.arange(4), tools=("medium",), labels=labels)
    ds.attrs["parameter"] = "base.particles.ratios"
    del ds.value.attrs["units"]
    fig = figures.sensitivity_curve(ds, path)
    check_png(fig, path)
    ax = fig.axes[0]
    assert ax.get_xscale() == "linear"
    assert [t.get_text() for t in ax.get_xticklabels()] == labels
    assert ax.get_xlabel() == "base.particles.ratios"
    with pytest.raises(ValueError, match="allowed"):
        figures.sensitivity_curve(ds, error="iqr")


def test_sensitivity_curve_of_the_dissipated_energy(tmp_path):
    labels = ["sphere", "5:90:5", "tetrahedron"]
    ds = study(np.arange(3), labels=labels)
    ds["dissipated_per_metre"] = (("value", "tool"), np.array([[200.0, 190], [290, 205],
                                                               [330, 190]]),
                                  dict(units="J m-1", long_name="energy dissipated per metre"))
    path = out(tmp_path, "dissipated")
    fig = figures.sensitivity_curve(ds, path, response="dissipated_per_metre")
    check_png(fig, path)
    (ax,) = fig.axes  # no wall-time axis for this response
    assert ax.get_ylabel() == "dissipated per metre [J m-1]"
    np.testing.assert_allclose(errorbars(ax)[0].lines[0].get_ydata(), [200, 290, 330])
    assert len(errorbars(ax)[0].lines[2]) == 0  # no error bars
    with pytest.raises(ValueError, match="dissipated_per_metre"):
        figures.sensitivity_curve(study([1.0, 2.0]), response="dissipated_per_metre")


def test_tornado_oat_and_morris(tmp_path):
    oat = pd.DataFrame(dict(factor=["friction", "young", "eta_roll"], low=[-12.0, -30.0, 1.0],
                            high=[10.0, 40.0, -2.0]))
    path = out(tmp_path, "oat")
    fig = figures.tornado(oat, path)
    check_png(fig, path)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "change of the draught [N]"
    assert ax.get_ylabel() == "factor"
    top_first = [t.get_text() for t in ax.get_yticklabels()][::-1]
    assert top_first == ["young", "friction", "eta_roll"]  # sorted by magnitude
    assert len(ax.patches) == 6  # a low and a high bar per factor
    morris = pd.DataFrame(dict(factor=["a", "b", "c"], mu_star=[2.0, 30.0, 12.0],
                               sigma=[1.0, 10.0, 5.0]))
    path = out(tmp_path, "morris")
    fig = figures.tornado(morris, path, unit="%")
    check_png(fig, path)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "Morris mu* and sigma of the draught [%]"
    assert [t.get_text() for t in ax.get_yticklabels()][::-1] == ["b", "c", "a"]
    assert len(ax.patches) == 3
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), [1.0, 5.0, 10.0])  # sigma markers
    with pytest.raises(ValueError, match="mu_star"):
        figures.tornado(pd.DataFrame(dict(factor=["a"], effect=[1.0])))


def test_residual_plots(tmp_path):
    rows = [dict(tool=t, model=m, width_m=w, speed_m_s=v, moisture_pct=mo,
                 r=0.1 * w - 0.05 * v, r_sd=0.03, fitted=0.0)
            for t, w in (("small", 0.1), ("medium", 0.23), ("large", 0.3))
            for m, mo in (("friction", 2.0), ("cohesion", 15.0)) for v in (0.5, 1.0, 2.0)]
    path = out(tmp_path, "residuals")
    fig = figures.residual_plots(pd.DataFrame(rows), path)
    check_png(fig, path)
    assert [ax.get_xlabel() for ax in fig.axes] == ["speed [m/s]", "tool width [m]",
                                                    "volumetric moisture [%]"]
    assert fig.axes[0].get_ylabel() == "residual ln(S/M) [-]"
    for ax in fig.axes:
        bars = errorbars(ax)
        assert len(bars) == 6  # one per (tool, model)
        assert sum(len(b.lines[0].get_xdata()) for b in bars) == 18
        fitted = [line for line in ax.lines if line.get_marker() == "x"]
        assert sum(len(line.get_xdata()) for line in fitted) == 18
    fig = figures.residual_plots(pd.DataFrame(rows).drop(columns=["moisture_pct", "fitted"]))
    assert len(fig.axes) == 2
    with pytest.raises(ValueError, match="factor"):
        figures.residual_plots(pd.DataFrame(rows)[["tool", "model", "r"]])


def test_improvement_shows_residuals_before_and_after(tmp_path):
    rows = [dict(tool=t, model=m, speed_m_s=v, r=0.3) for t in ("small", "medium", "large")
            for m in ("friction", "cohesion") for v in (0.5, 2.0)]
    before = pd.DataFrame(rows)
    after = before.assign(r=0.02).iloc[::-1]  # matched by condition, not by row order
    calibration = [("medium", 2.0, "friction"), ("medium", 2.0, "cohesion")]
    path = out(tmp_path, "improvement")
    fig = figures.improvement(before, after, calibration, "contact_stiffness", path)
    check_png(fig, path)
    ax = fig.axes[0]
    before_pts, after_pts = (c.get_offsets() for c in ax.collections[:2])
    assert len(before_pts) == len(after_pts) == 12
    np.testing.assert_allclose(before_pts[:, 1], 0.3)
    np.testing.assert_allclose(after_pts[:, 1], 0.02)
    assert len(ax.patches) == 2  # the shaded calibration conditions
    assert ax.get_ylabel() == "residual ln(S/M) [-]"
    with pytest.raises(ValueError, match="common"):
        figures.improvement(before, after.assign(tool="other"), calibration, "x")


def test_no_global_state_and_atomic_save(campaign, tmp_path):
    ds, runs = campaign
    font = matplotlib.rcParams["font.size"]
    fig = figures.surface_profiles(next(iter(runs.values())))  # no path: nothing written
    assert matplotlib.rcParams["font.size"] == font  # the style does not leak
    assert fig.axes[0].title.get_fontsize() == figures.STYLE["axes.titlesize"]
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []
    nested = tmp_path / "a" / "b" / "fig.png"
    assert figures.save_figure(fig, nested) is fig
    check_png(fig, nested)
    figures.save_figure(fig, nested)  # replaced in place
    check_png(fig, nested)
    with pytest.raises(ValueError, match="draught_series"):
        figures.draught_vs_travel(ds.drop_vars("draught_series"))
    assert json.loads(str(ds.parameters.values.flat[0]))["base"]["recording"]["run_in"] == 0.05


def test_signature_panels_one_per_mechanism(tmp_path):
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from test_evidence import conditions, signatures

    c = conditions()
    ds = signatures(c, np.random.default_rng(0), names=("friction_angle", "tool_adhesion",
                                                        "contact_damping"))
    ds = ds.assign_coords(width_m=("condition", c.width_m.to_numpy()))
    g = np.random.default_rng(1).normal(size=(3, len(c)))
    ds["signature"] = (("mechanism", "condition"), g)
    ds["signature_se"] = (("mechanism", "condition"), np.abs(g) / 10)
    path = tmp_path / "fig" / "signatures.png"
    fig = figures.signature_panels(ds, path)
    check_png(fig, path)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == ["friction_angle", "tool_adhesion",
                                                "contact_damping"]
    # a line per tool and soil model in every panel, with its error bars
    assert all(sum(isinstance(x, ErrorbarContainer) for x in ax.containers) == 6 for ax in shown)
