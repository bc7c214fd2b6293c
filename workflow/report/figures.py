"""PNG figures of a campaign, its comparison with measurements and its studies.

Every public function builds a :class:`matplotlib.figure.Figure` (Agg canvas, no pyplot: no
global figure registry is touched), returns it, and when given ``path`` also writes it as PNG
through a temporary file and a rename (:func:`save_figure`). Axis labels carry SI units
(``[m]``, ``[N]``, ``[m/s]``, ``[s]``; ``[%]`` for moisture and relative errors, ``[-]`` or
``[1]`` for dimensionless numbers).

==========================  =====================================  ======================
function                    input                                  study's figure
==========================  =====================================  ======================
:func:`draught_vs_travel`   campaign dataset (``campaign.nc``)     figs 11-14
:func:`means_vs_measured`   ``RelativeErrors.conditions``          figs 17-18
:func:`relative_error_heatmap`  ``RelativeErrors`` or its dataset  Table 2
:func:`surface_profiles`    one run file                           figs 9-10
:func:`coordination_view`   one run file                           figs 15-16
:func:`bed_view`            one run file                           (3-D view of a pass)
:func:`sensitivity_curve`   a study dataset (dims value, tool)     (sec. 6)
:func:`tornado`             OAT (low, high) or Morris effects      (sec. 6)
:func:`residual_plots`      residuals ln(S/M) per condition        (sec. 6.1)
==========================  =====================================  ======================
"""
import functools
import itertools
import json
import math

import matplotlib
import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..analysis.measured import KEY_DECIMALS
from ..analysis.relerror import RelativeErrors, to_dataset
from ..campaign.storage import replace_atomic

DPI = 150
STYLE = {  # applied while a figure is built and saved (matplotlib.rc_context; nothing global)
    "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "legend.fontsize": 7.5,
    "xtick.labelsize": 8, "ytick.labelsize": 8, "figure.titlesize": 10,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.5,
    "axes.spines.top": False, "axes.spines.right": False,
    "lines.linewidth": 1.2, "lines.markersize": 4, "errorbar.capsize": 2.5,
    "legend.frameon": False, "savefig.dpi": DPI, "savefig.facecolor": "white",
    "image.cmap": "viridis",
}
TRAVEL_LABEL = "tool travel [m]"
DRAUGHT_LABEL = "draught [N]"
MEAN_DRAUGHT_LABEL = "mean draught [N]"
SPEED_LABEL = "speed [m/s]"
RESIDUAL_LABEL = "residual ln(S/M) [-]"
MEASURED_COLOUR = "black"
SOURCE_COLOURS = {"DEM": "tab:blue", "analytic": "tab:orange"}
STEADY_COLOUR = "0.85"


# -- common helpers -------------------------------------------------------------------------

def save_figure(fig: Figure, path, dpi=DPI) -> Figure:
    """Write ``fig`` to ``path`` as PNG (``dpi`` dots per inch) through a temporary file
    beside it and a rename, so that ``path`` is never a partial image; returns ``fig``."""
    replace_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
    return fig


def _styled(build):
    """Build (and save) a figure inside the module's style (:data:`STYLE`, a temporary
    ``rc_context``: matplotlib's global settings are left as they were)."""
    @functools.wraps(build)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return build(*args, **kwargs)
    return wrapper


def _finish(fig, path):
    """``fig``, written to ``path`` first when a path is given."""
    return fig if path is None else save_figure(fig, path)


def _figure(nrows=1, ncols=1, panel=(3.6, 2.6), squeeze=False, **subplot_kw):
    """A constrained-layout Figure on an Agg canvas with ``nrows x ncols`` panels of ``panel``
    inches; returns ``(fig, axes)`` (axes a 2-D array unless ``squeeze``)."""
    fig = Figure(figsize=(panel[0] * ncols, panel[1] * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=squeeze, **subplot_kw)
    return fig, axes


def _require(columns, required, what):
    missing = [c for c in required if c not in columns]
    if missing:
        raise ValueError(f"{what}: missing {missing}; required: {list(required)}")


def _colours(n, cmap="viridis"):
    """``n`` colours evenly spread over a sequential colormap (ordered factors: speeds)."""
    cm = matplotlib.colormaps[cmap]
    return [cm(0.15 + 0.7 * i / max(n - 1, 1)) for i in range(n)]


def _key(speed):
    return round(float(speed), KEY_DECIMALS)


def _parameters(text):
    """A run's parameters JSON as a dict ({} when absent or unreadable)."""
    try:
        return json.loads(str(text)) if str(text) else {}
    except (TypeError, ValueError):
        return {}


def _get(d, *path, default=None):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _offsets(n, span):
    """Horizontal offsets of ``n`` series side by side at a point (``span`` wide in total)."""
    return [0.0] if n <= 1 else list(np.linspace(-span / 2, span / 2, n))


def _errorbar(ax, x, y, err, **kw):
    """``ax.errorbar`` of float arrays; no bars when every error is NaN (unknown)."""
    x, y, err = (np.asarray(a, float) for a in (x, y, err))
    return ax.errorbar(x, y, yerr=None if not np.isfinite(err).any() else np.nan_to_num(err),
                       **kw)


# -- figs 11-14: draught against travel -----------------------------------------------------

def _steady_window(ds, tool, model):
    """``(start, end)`` [m] of travel inside every speed's steady window of (tool, model), or
    None: start = run_in, end = the run's travel - end_margin; the travel is the
    ``travel_total`` variable when the dataset has one, else the centre of the last travel bin
    the run reached (within one bin of the truth)."""
    starts, ends = [], []
    for speed in ds.speed.values:
        at = {"tool": tool, "speed": speed, "model": model}
        p = _parameters(ds["parameters"].sel(at).values) if "parameters" in ds else {}
        run_in = _get(p, "base", "recording", "run_in")
        margin = _get(p, "base", "recording", "end_margin")
        series = ds.draught_series.sel(at).values
        if run_in is None or margin is None or not np.isfinite(series).any():
            continue
        if "travel_total" in ds:
            extent = float(ds.travel_total.sel(at))
        else:
            extent = float(ds.travel.values[np.flatnonzero(np.isfinite(series))[-1]])
        starts.append(float(run_in))
        ends.append(extent - float(margin))
    if not starts or max(starts) >= min(ends):
        return None
    return max(starts), min(ends)


@_styled
def draught_vs_travel(campaign_ds: xr.Dataset, path=None, measured_series=None,
                      steady=True) -> Figure:
    """Draught [N] against tool travel [m] (the study's figs 11-14).

    One panel per (tool, model), rows tools and columns models, a line per speed [m/s] from
    ``campaign_ds.draught_series`` (dims tool, speed, model, travel); runs not done are left
    out. ``steady``: shade the steady window (:func:`_steady_window`). ``measured_series``:
    optional dict ``(tool, model, speed) -> DataFrame`` with columns ``travel_m`` [m] and
    ``draught_N`` [N], drawn dashed in the speed's colour.
    """
    if "draught_series" not in campaign_ds:
        raise ValueError("campaign dataset: no draught_series variable (dims tool, speed, "
                         "model, travel); build it with `soilbin run`")
    ds = campaign_ds
    tools, models, speeds = list(ds.tool.values), list(ds.model.values), list(ds.speed.values)
    measured = {(str(t), str(m), _key(v)): df for (t, m, v), df in (measured_series or {}).items()}
    for df in measured.values():
        _require(df.columns, ("travel_m", "draught_N"), "measured series")
    fig, axes = _figure(len(tools), len(models), panel=(4.0, 2.6), sharex=True, sharey="row")
    colours = _colours(len(speeds))
    for (i, tool), (j, model) in itertools.product(enumerate(tools), enumerate(models)):
        ax = axes[i, j]
        window = _steady_window(ds, tool, model) if steady else None
        if window is not None:
            ax.axvspan(*window, color=STEADY_COLOUR, alpha=0.6, lw=0, zorder=0,
                       label="steady window")
        for speed, colour in zip(speeds, colours):
            y = ds.draught_series.sel(tool=tool, speed=speed, model=model).values
            if np.isfinite(y).any():
                ax.plot(ds.travel.values, y, color=colour, label=f"{speed:g} m/s")
            m = measured.get((str(tool), str(model), _key(speed)))
            if m is not None:
                ax.plot(m.travel_m, m.draught_N, color=colour, ls="--", lw=0.9,
                        label=f"measured {speed:g} m/s")
        ax.set_title(f"{tool} / {model}")
        if i == len(tools) - 1:
            ax.set_xlabel(TRAVEL_LABEL)
        if j == 0:
            ax.set_ylabel(DRAUGHT_LABEL)
    axes[0, 0].legend(loc="best")
    fig.suptitle(ds.attrs.get("title", "draught against travel"))
    return _finish(fig, path)


# -- figs 17-18: means against measurements -------------------------------------------------

@_styled
def means_vs_measured(conditions_df: pd.DataFrame, path=None) -> Figure:
    """Measured and simulated mean draught [N] +-1 std against speed [m/s] (figs 17-18).

    ``conditions_df``: :attr:`RelativeErrors.conditions <.relerror.RelativeErrors>` (columns
    ``source``, ``tool``, ``model``, ``speed_m_s``, ``simulated_N``, ``simulated_std_N``,
    ``measured_N``, ``measured_std_N``). One panel per (tool, model), rows tools and columns
    models; measured in black and every source (DEM, analytic, ...) beside it, shifted a
    little along the speed axis so that the error bars do not hide each other.
    """
    _require(conditions_df.columns, ("source", "tool", "model", "speed_m_s", "simulated_N",
                                     "simulated_std_N", "measured_N", "measured_std_N"),
             "conditions")
    c = conditions_df
    tools, models = list(dict.fromkeys(c.tool)), list(dict.fromkeys(c.model))
    sources = list(dict.fromkeys(c.source))
    speeds = np.sort(c.speed_m_s.unique())
    span = 0.06 * ((speeds.max() - speeds.min()) or speeds.max())
    shift = dict(zip(["measured"] + sources, _offsets(1 + len(sources), span)))
    fig, axes = _figure(len(tools), len(models), panel=(3.4, 2.6), sharex=True, sharey="row")
    for (i, tool), (j, model) in itertools.product(enumerate(tools), enumerate(models)):
        ax = axes[i, j]
        g = c[(c.tool == tool) & (c.model == model)]
        m = g.drop_duplicates("speed_m_s").sort_values("speed_m_s")
        if len(m):
            _errorbar(ax, m.speed_m_s + shift["measured"], m.measured_N, m.measured_std_N,
                      color=MEASURED_COLOUR, marker="o", ls="-", label="measured")
        for k, source in enumerate(sources):
            s = g[g.source == source].sort_values("speed_m_s")
            if len(s):
                _errorbar(ax, s.speed_m_s + shift[source], s.simulated_N, s.simulated_std_N,
                          color=SOURCE_COLOURS.get(source, f"C{k + 2}"), marker="s", ls="--",
                          label=source)
        ax.set_title(f"{tool} / {model}")
        ax.set_xticks(speeds)
        if i == len(tools) - 1:
            ax.set_xlabel(SPEED_LABEL)
        if j == 0:
            ax.set_ylabel(MEAN_DRAUGHT_LABEL)
    axes[0, 0].legend(loc="best")
    fig.suptitle("mean draught, simulated and measured (error bars: +-1 standard deviation)")
    return _finish(fig, path)


# -- Table 2: signed relative errors --------------------------------------------------------

@_styled
def relative_error_heatmap(errors, path=None) -> Figure:
    """Signed relative error 100 (S - M)/M [%] as a heat map (the study's Table 2).

    ``errors``: a :class:`~.relerror.RelativeErrors` or its :func:`~.relerror.to_dataset`.
    One panel per source (DEM, analytic), rows (tool, model) with the row's unsigned RE of
    eq. (1) in the row label, columns speeds [m/s]; a diverging colormap centred at 0 with one
    scale for all panels (red: the simulation overestimates), the values written in the cells.
    """
    ds = to_dataset(errors) if isinstance(errors, RelativeErrors) else errors
    _require(ds.data_vars, ("signed_relative_error",), "relative-error dataset")
    signed = ds.signed_relative_error.transpose("source", "tool", "model", "speed")
    rows = [(t, m) for t in ds.tool.values for m in ds.model.values
            if np.isfinite(signed.sel(tool=t, model=m).values).any()]
    speeds = ds.speed.values
    limit = float(np.nanmax(np.abs(signed.values))) if np.isfinite(signed.values).any() else 0.0
    norm = Normalize(-max(limit, 1e-9), max(limit, 1e-9))  # symmetric: 0 is the centre
    sources = list(ds.source.values)
    fig, axes = _figure(1, len(sources), panel=(0.9 * len(speeds) + 2.2, 0.45 * len(rows) + 1.3),
                        squeeze=False)
    image = None
    for ax, source in zip(axes[0], sources):
        values = np.array([signed.sel(source=source, tool=t, model=m).values for t, m in rows])
        image = ax.imshow(values.reshape(len(rows), len(speeds)), cmap="RdBu_r", norm=norm,
                          aspect="auto")
        for (r, k), v in np.ndenumerate(values.reshape(len(rows), len(speeds))):
            dark = np.isfinite(v) and abs(v) > 0.6 * limit
            ax.text(k, r, "n/a" if not np.isfinite(v) else f"{v:+.1f}", ha="center",
                    va="center", fontsize=8, color="white" if dark else "black")
        labels = []
        for t, m in rows:
            re = (ds.unsigned_relative_error.sel(source=source, tool=t, model=m).item()
                  if "unsigned_relative_error" in ds else math.nan)
            labels.append(f"{t} / {m}" + (f"\nRE {re:.1f} %" if np.isfinite(re) else ""))
        ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        ax.set_yticks(range(len(rows)), labels)
        ax.grid(False)
        ax.set_xlabel(SPEED_LABEL)
        ax.set_ylabel("tool / model")
        ax.set_title(str(source))
    fig.colorbar(image, ax=list(axes[0]), label="signed relative error 100 (S - M)/M [%]")
    synthetic = " (M: SYNTHETIC data)" if int(ds.attrs.get("measured_synthetic", 0)) else ""
    fig.suptitle("signed relative error of the draught per condition; RE: unsigned, eq. (1)"
                 + synthetic)
    return _finish(fig, path)


# -- figs 9-10: surface profiles ------------------------------------------------------------

def _tool_band(run_ds):
    """``(y_low, y_high)`` [m] of the tool's lateral extent (centred in the bin), or None."""
    p = _parameters(run_ds.attrs.get("parameters", ""))
    width = run_ds.attrs.get("tool_width", _get(p, "tool", "width"))
    bin_width = _get(p, "base", "bin", "width")
    if width is None or bin_width is None:
        return None
    return bin_width / 2 - float(width) / 2, bin_width / 2 + float(width) / 2


def _run_title(run_ds, what):
    a = run_ds.attrs
    if "tool" in a and "model" in a and "speed" in a:
        return f"{what}: {a['tool']} / {a['model']} at {float(a['speed']):g} m/s"
    return what


@_styled
def surface_profiles(run_ds: xr.Dataset, path=None) -> Figure:
    """Surface height [m] across the bin before and after the pass (figs 9-10).

    ``run_ds``: a run file (:func:`~.storage.pass_dataset`) with ``profile_before`` and
    ``profile_after`` (dims section, y), coordinates ``section_x`` [m] and ``profile_y`` [m].
    One panel per section; the tool's lateral extent is shaded when the file knows it.
    """
    _require(list(run_ds.variables), ("profile_before", "profile_after", "section_x",
                                      "profile_y"), "run dataset")
    sections = run_ds.section_x.values
    fig, axes = _figure(1, len(sections), panel=(3.2, 2.6), sharey=True)
    band = _tool_band(run_ds)
    y = run_ds.profile_y.values
    for k, (ax, x) in enumerate(zip(axes[0], sections)):
        if band is not None:
            ax.axvspan(*band, color=STEADY_COLOUR, alpha=0.6, lw=0, zorder=0, label="tool width")
        ax.plot(y, run_ds.profile_before.values[k], color="0.4", ls="--", marker=".",
                label="before")
        ax.plot(y, run_ds.profile_after.values[k], color="tab:brown", marker=".",
                label="after")
        ax.set_title(f"section x = {x:.3f} m")
        ax.set_xlabel("lateral position y [m]")
    axes[0, 0].set_ylabel("surface height z [m]")
    axes[0, 0].legend(loc="best")
    fig.suptitle(_run_title(run_ds, "surface profiles"))
    return _finish(fig, path)


# -- figs 15-16: coordination numbers -------------------------------------------------------

def _clump_radius(run_ds, p):
    """Drawn radius [m] of every clump: ``particle_radius`` if the file has it, else the mean
    of the generating sphere radii (a clump has the volume of a sphere in that range)."""
    n = run_ds.sizes["particle"]
    if "particle_radius" in run_ds:
        return np.asarray(run_ds.particle_radius.values, float)
    rmin, rmax = _get(p, "base", "particles", "radius_min"), _get(p, "base", "particles",
                                                                   "radius_max")
    r = 0.5 * (rmin + rmax) if rmin is not None and rmax is not None else 0.011
    return np.full(n, float(r))


def _circles(ax, x, y, r, c, norm, cmap):
    """Circles of radius ``r`` [data units] at (x, y) coloured by ``c``."""
    coll = EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy",
                             offsets=np.column_stack([x, y]), offset_transform=ax.transData,
                             cmap=cmap, norm=norm, edgecolors="0.2", linewidths=0.2)
    coll.set_array(np.asarray(c, float))
    ax.add_collection(coll)
    return coll


@_styled
def coordination_view(run_ds: xr.Dataset, path=None, slab=0.05) -> Figure:
    """The bin after the pass coloured by coordination number (figs 15-16).

    ``run_ds``: a run file with per-clump ``particle_x``, ``particle_y``, ``particle_z`` [m]
    and ``particle_coordination`` [1] (dim particle). Top: top view (x-y; clumps drawn as
    circles of their equivalent radius, the higher on top, the tool's lateral extent
    dashed). Bottom: longitudinal section (x-z) of the clumps within ``slab`` [m] of the tool
    path's centre line, with the surface before the pass and the working depth.
    """
    _require(run_ds.data_vars, ("particle_x", "particle_y", "particle_z",
                                "particle_coordination"), "run dataset")
    p = _parameters(run_ds.attrs.get("parameters", ""))
    x, y, z = (np.asarray(run_ds[f"particle_{k}"].values, float) for k in "xyz")
    coordination = np.asarray(run_ds.particle_coordination.values, float)
    r = _clump_radius(run_ds, p)
    length = _get(p, "base", "bin", "length", default=float(x.max() + r.max()))
    width = _get(p, "base", "bin", "width", default=float(y.max() + r.max()))
    band = _tool_band(run_ds)
    centre = 0.5 * (band[0] + band[1]) if band else 0.5 * width
    norm = Normalize(0, max(float(np.nanmax(coordination)) if coordination.size else 1.0, 1.0))
    cmap = matplotlib.colormaps["viridis"]
    top = float(np.nanmax(z + r)) if z.size else 1.0
    scale = 6.0 / length  # inches of panel per metre (equal aspect in both panels)
    fig = Figure(figsize=(7.5, 1.4 + scale * (width + top)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True, height_ratios=[width, top])
    up = np.argsort(z)  # the higher clumps drawn last (on top)
    coll = _circles(axes[0], x[up], y[up], r[up], coordination[up], norm, cmap)
    if band:
        for yb in band:
            axes[0].axhline(yb, color="k", ls="--", lw=0.8)
    axes[0].set(xlim=(0, length), ylim=(0, width), aspect="equal",
                ylabel="y across the bin [m]", title="top view after the pass")
    inside = np.abs(y - centre) < slab
    back = np.argsort(-np.abs(y[inside] - centre))  # the nearest to the plane drawn last
    _circles(axes[1], x[inside][back], z[inside][back], r[inside][back],
             coordination[inside][back], norm, cmap)
    surface = run_ds.attrs.get("surface_height")
    depth = _get(p, "base", "depth")
    if surface is not None:
        axes[1].axhline(float(surface), color="k", ls="--", lw=0.8, label="surface before")
        if depth is not None:
            axes[1].axhline(float(surface) - float(depth), color="k", ls=":", lw=0.8,
                            label="working depth")
        axes[1].legend(loc="upper left", frameon=True, framealpha=0.8)
    axes[1].set(xlim=(0, length), ylim=(0, top), aspect="equal", xlabel="x along the travel [m]",
                ylabel="z height [m]",
                title=f"longitudinal section |y - {centre:.3f} m| < {slab:g} m "
                      f"({int(inside.sum())} clumps)")
    for ax in axes:
        ax.grid(False)
    fig.colorbar(coll, ax=list(axes), label="coordination number [1]")
    fig.suptitle(_run_title(run_ds, "coordination number"))
    return _finish(fig, path)


# -- the bed and the tool at the end of a pass ----------------------------------------------

VIEW = dict(elev=35.0, azim=-60.0)  # from above, in front of the tool and beside its furrow
DZ_CMAP = "coolwarm"  # diverging; its centre (no displacement) a light grey that shows on white
DZ_PERCENTILE = 98.0  # colour limits: +- this percentile of |dz| (a few flung clumps beyond)
TOOL_FACE, TOOL_EDGE = "#8a96a3", "0.25"  # steel grey


def _tool_triangles(run_ds):
    """The tool mesh in the world frame at the end of the pass: (triangle, corner, xyz) [m]."""
    vertices = np.asarray(run_ds.tool_vertices.transpose("tool_vertex", "xyz").values, float)
    corners = np.asarray(run_ds.tool_triangles.transpose("tool_triangle", "corner").values, int)
    return (vertices + np.asarray(run_ds.tool_origin_end.values, float))[corners]


def _below(polygons, z_cut):
    """The parts of the planar ``polygons`` (each (n, 3) [m]) at or below height ``z_cut``
    [m] (Sutherland-Hodgman against one plane); the polygons wholly above are dropped."""
    kept = []
    for polygon in polygons:
        part = []
        for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
            if a[2] <= z_cut:
                part.append(a)
            if (a[2] - z_cut) * (b[2] - z_cut) < 0:  # the edge crosses the plane
                part.append(a + (b - a) * (z_cut - a[2]) / (b[2] - a[2]))
        if len(part) >= 3:
            kept.append(np.array(part))
    return kept


def _dz_norm(dz_mm):
    """A colour scale symmetric about 0 [mm], +- the :data:`DZ_PERCENTILE` of |dz|."""
    finite = np.abs(dz_mm[np.isfinite(dz_mm)])
    limit = float(np.percentile(finite, DZ_PERCENTILE)) if finite.size else 0.0
    return Normalize(-max(limit, 1e-3), max(limit, 1e-3))


def _points_per_metre(ax, centre):
    """Typographic points per metre of data at ``centre`` on a 3-D axes (orthographic), along
    the screen's horizontal; valid once the figure's layout is done."""
    azim = np.deg2rad(ax.azim)
    step = 0.01 * np.array([-np.sin(azim), np.cos(azim), 0.0])  # 1 cm in the screen's plane
    ends = np.array([centre, centre + step])
    xs, ys, _ = proj3d.proj_transform(ends[:, 0], ends[:, 1], ends[:, 2], ax.get_proj())
    pixels = np.diff(ax.transData.transform(np.column_stack([xs, ys])), axis=0)
    return float(np.hypot(*pixels[0])) / 0.01 * 72.0 / ax.figure.dpi


@_styled
def bed_view(run_ds: xr.Dataset, path=None, slab=0.04) -> Figure:
    """The bed and the tool at the end of the pass, coloured by vertical displacement [mm].

    ``run_ds``: a run file with per-clump ``particle_x``, ``particle_y``, ``particle_z`` [m]
    (dim particle), ``particle_dz`` [m] (height after the pass minus before), optionally
    ``particle_radius`` [m] (:func:`_clump_radius`), and the tool mesh: ``tool_vertices``
    (tool_vertex, xyz) [m] in the tool frame, ``tool_triangles`` (tool_triangle, corner)
    vertex indices and ``tool_origin_end`` (xyz) [m], the frame's origin at the end of the
    pass. Left: a 3-D view (orthographic, equal aspect) of every clump, a marker of about its
    equivalent diameter, and of the tool, drawn over the clumps (half opaque) so that its
    part in the soil stays visible; its shank is cut one working depth above the highest
    clump (the view's top). Right: the cross-section (y-z) of the clumps within
    ``slab`` [m] of the bin's middle x, a furrow the tool has passed through, with the tool's
    lateral extent, the surface before the pass and the working depth. Colour: dz on a
    diverging colormap centred on 0, limits +- the 98th percentile of |dz| (beyond it: the
    end colours). No clump is left out.
    """
    _require(run_ds.variables, ("particle_x", "particle_y", "particle_z", "particle_dz",
                                "tool_vertices", "tool_triangles", "tool_origin_end"),
             "run dataset")
    p = _parameters(run_ds.attrs.get("parameters", ""))
    x, y, z = (np.asarray(run_ds[f"particle_{k}"].values, float) for k in "xyz")
    dz = 1e3 * np.asarray(run_ds.particle_dz.values, float)
    r = _clump_radius(run_ds, p)
    norm, cmap = _dz_norm(dz), matplotlib.colormaps[DZ_CMAP]
    rmax = float(r.max()) if r.size else 0.0
    length = _get(p, "base", "bin", "length", default=float(np.max(x, initial=0) + rmax))
    width = _get(p, "base", "bin", "width", default=float(np.max(y, initial=0) + rmax))
    depth = _get(p, "base", "depth")
    shank = float(depth) if depth is not None else 0.1  # of the shank shown above the bed [m]
    bed_top = float(np.max(z + r, initial=float(run_ds.attrs.get("surface_height", 0.0))))
    tool = _below(_tool_triangles(run_ds), bed_top + shank)
    corners = np.concatenate(tool) if tool else np.zeros((1, 3))
    low = np.minimum(corners.min(axis=0), 0.0)
    high = np.maximum(corners.max(axis=0), [length, width, bed_top])
    high = np.maximum(high, low + 1e-3)  # never a flat box (an empty bed)

    fig = Figure(figsize=(10.5, 4.6), layout="constrained")
    fig.get_layout_engine().set(wspace=0.1)  # room for the 3-D z label beside the section
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=[1.7, 1.0])
    ax3 = fig.add_subplot(grid[0], projection="3d", proj_type="ortho", computed_zorder=False)
    cut = fig.add_subplot(grid[1])
    ax3.set(xlim=(low[0], high[0]), ylim=(low[1], high[1]), zlim=(low[2], high[2]),
            xlabel="x along the travel [m]", ylabel="y across [m]", zlabel="z height [m]",
            title=f"bed and tool at the end of the pass ({x.size} clumps)")
    ax3.set_box_aspect(tuple(high - low), zoom=1.05)  # equal aspect: a metre is a metre
    ax3.view_init(**VIEW)
    ax3.zaxis.labelpad = 0  # closer to its axis: clear of the section

    centre_x = 0.5 * length
    inside = np.abs(x - centre_x) < slab
    back = np.argsort(-np.abs(x[inside] - centre_x))  # the nearest to the plane drawn last
    _circles(cut, y[inside][back], z[inside][back], r[inside][back], dz[inside][back], norm,
             cmap)
    band = _tool_band(run_ds)
    for yb in band or ():
        cut.axvline(yb, color="k", ls="--", lw=0.8, label="tool width" if yb == band[0] else None)
    surface = run_ds.attrs.get("surface_height")
    if surface is not None:
        cut.axhline(float(surface), color="k", ls="-.", lw=0.8, label="surface before")
        if depth is not None:
            cut.axhline(float(surface) - float(depth), color="k", ls=":", lw=0.8,
                        label="working depth")
    if band or surface is not None:
        cut.legend(loc="lower left", frameon=True, framealpha=0.8)
    cut_top = float(np.max(z[inside] + r[inside], initial=0.0))
    cut.set(xlim=(0, width), ylim=(0, 1.05 * max(cut_top, float(surface or 0.0), 1e-3)),
            aspect="equal", xlabel="y across the bin [m]", ylabel="z height [m]",
            title=f"cross-section |x - {centre_x:.3f} m| < {slab:g} m ({int(inside.sum())} "
                  "clumps)")
    cut.grid(False)
    fig.colorbar(ScalarMappable(norm, cmap), ax=[ax3, cut], extend="both", shrink=0.8,
                 label="vertical displacement dz [mm]")
    fig.suptitle(_run_title(run_ds, "vertical displacement of the bed"))

    fig.canvas.draw()  # the layout, before the markers are sized from it (cheap: no clumps yet)
    size = 2.0 * r * _points_per_metre(ax3, 0.5 * (low + high))  # marker diameter [pt]
    ax3.scatter(x, y, z, s=size ** 2, c=dz, cmap=cmap, norm=norm, linewidths=0,
                depthshade=True, zorder=1)
    ax3.add_collection3d(Poly3DCollection(tool, facecolors=TOOL_FACE, edgecolors=TOOL_EDGE,
                                          linewidths=0.3, alpha=0.55, zorder=2))
    return _finish(fig, path)


# -- sensitivity studies --------------------------------------------------------------------

ERRORS = {"se": ("draught_se", "+-1 standard error of the mean"),
          "std": ("draught_std", "+-1 standard deviation")}


@_styled
def sensitivity_curve(study_ds: xr.Dataset, path=None, error="se",
                      response="draught_mean") -> Figure:
    """Mean draught [N] (or another ``response`` of the study, e.g. ``dissipated_per_metre``
    [J/m], drawn without error bars and wall time) against the studied parameter's value, a
    line per tool.

    ``study_ds``: dims ``value`` and ``tool`` (any other dims, e.g. speed or model, give more
    lines), variables ``draught_mean`` and ``draught_std`` / ``draught_se`` [N], a numeric
    coordinate ``value`` (its ``units`` attribute, else none, goes in the label; the name is
    the dataset's ``parameter`` attribute, else the coordinate's ``long_name``). A
    ``value_label`` coordinate (non-numeric values such as clump ratios) gives a categorical
    axis with those labels; numeric values spanning more than a decade a log axis.
    ``error``: ``"se"`` or ``"std"`` for the error bars. With ``run_wall_time`` [s], the
    wall time per value (summed over its runs) is drawn on a twin axis.
    """
    if error not in ERRORS:
        raise ValueError(f"error: unknown {error!r}; allowed: {list(ERRORS)}")
    _require(study_ds.data_vars, (response,), "study dataset")
    if "value" not in study_ds[response].dims:
        raise ValueError(f"study dataset: {response} has dims {study_ds[response].dims}; "
                         f"required: a dim 'value'")
    draught = response == "draught_mean"
    ds = study_ds
    values = np.asarray(ds.value.values)
    labels = ds["value_label"].values if "value_label" in ds.variables else None
    categorical = labels is not None or not np.issubdtype(values.dtype, np.number)
    x = np.arange(len(values), dtype=float) if categorical else values.astype(float)
    name = ds.attrs.get("parameter") or ds.value.attrs.get("long_name") or "parameter value"
    units = ds.value.attrs.get("units")
    err_var, err_text = ERRORS[error]
    if err_var not in ds:
        err_var, err_text = next(((v, t) for v, t in ERRORS.values() if v in ds), (None, ""))
    if not draught:
        err_var = None
    line_dims = [d for d in ds[response].dims if d != "value"]
    line_dims.sort(key=lambda d: d != "tool")
    fig, axes = _figure(1, 1, panel=(5.6, 3.6))
    ax = axes[0, 0]
    for k, at in enumerate(itertools.product(*(ds[d].values for d in line_dims))):
        sel = dict(zip(line_dims, at))
        mean = ds[response].sel(sel).values
        err = ds[err_var].sel(sel).values if err_var else np.full(len(x), np.nan)
        label = " / ".join(f"{v:g} {ds[d].attrs.get('units', '')}".strip()
                           if isinstance(v, (float, np.floating)) else str(v)
                           for d, v in sel.items()) or "draught"
        _errorbar(ax, x, mean, err, marker="o", color=f"C{k}", label=label)
    if categorical:
        ax.set_xticks(x, [str(v) for v in (labels if labels is not None else values)],
                      rotation=20 if len(x) > 3 else 0, ha="right" if len(x) > 3 else "center")
    elif len(x) and np.all(x > 0) and x.max() / x.min() > 10:
        ax.set_xscale("log")
    ax.set_xlabel(f"{name} [{units}]" if units else name)
    units_y = ds[response].attrs.get("units")
    short = response.replace("_", " ")
    ax.set_ylabel(MEAN_DRAUGHT_LABEL if draught else
                  f"{short} [{units_y}]" if units_y else short)
    ax.set_title(f"sensitivity to {name}" + (f" (error bars: {err_text})" if err_var else ""))
    handles, texts = ax.get_legend_handles_labels()
    if draught and "run_wall_time" in ds:
        wall = ds.run_wall_time.sum([d for d in ds.run_wall_time.dims if d != "value"],
                                    min_count=1).values
        twin = ax.twinx()
        twin.grid(False)
        twin.spines["right"].set_visible(True)
        twin.plot(x, wall, color="0.5", ls=":", marker="s", label="wall time")
        twin.set_ylabel("wall time per value [s]")
        twin.set_ylim(bottom=0)
        h2, t2 = twin.get_legend_handles_labels()
        handles, texts = handles + h2, texts + t2
    ax.legend(handles, texts, loc="best")
    return _finish(fig, path)


@_styled
def tornado(effects_df: pd.DataFrame, path=None, unit="N") -> Figure:
    """A tornado chart of factor effects, sorted by magnitude (largest on top).

    ``effects_df``: either one-at-a-time columns ``factor``, ``low``, ``high`` (the response
    change at the factor's low and high ends, bars from 0 both ways) or Morris columns
    ``factor``, ``mu_star``, ``sigma`` (bars of mu*, sigma a second marker; an optional
    ``mu_star_conf`` gives error bars). ``unit``: of the response change (``"N"`` or ``"%"``).
    """
    cols = set(effects_df.columns)
    if "factor" in cols and {"low", "high"} <= cols:
        morris = False
    elif "factor" in cols and {"mu_star", "sigma"} <= cols:
        morris = True
    else:
        raise ValueError(f"effects: columns {sorted(cols)}; required: factor, low, high (OAT) "
                         f"or factor, mu_star, sigma (Morris)")
    e = effects_df.copy()
    e["size"] = e.mu_star.abs() if morris else np.maximum(e.low.abs(), e.high.abs())
    e = e.sort_values("size", ascending=True, kind="stable")  # barh draws from the bottom
    ypos = np.arange(len(e))
    fig, axes = _figure(1, 1, panel=(5.4, 0.4 * len(e) + 1.4))
    ax = axes[0, 0]
    if morris:
        xerr = e.mu_star_conf.to_numpy(float) if "mu_star_conf" in e else None
        ax.barh(ypos, e.mu_star, height=0.6, color="tab:blue", xerr=xerr, label="mu*")
        ax.plot(e.sigma, ypos, "D", color="tab:red", label="sigma")
        ax.set_xlabel(f"Morris mu* and sigma of the draught [{unit}]")
        ax.set_title("Morris screening: mu* (mean |elementary effect|), sigma (spread)")
    else:
        ax.barh(ypos, e.low, height=0.6, color="tab:blue", label="factor at low end")
        ax.barh(ypos, e.high, height=0.6, color="tab:orange", label="factor at high end")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel(f"change of the draught [{unit}]")
        ax.set_title("one-at-a-time effects")
    ax.set_yticks(ypos, [str(f) for f in e.factor])
    ax.set_ylabel("factor")
    ax.grid(axis="y", visible=False)
    ax.legend(loc="lower right")
    return _finish(fig, path)


# -- sec. 6.1: residuals --------------------------------------------------------------------

FACTORS = (("speed_m_s", SPEED_LABEL), ("width_m", "tool width [m]"),
           ("moisture_pct", "volumetric moisture [%]"))
MODEL_MARKERS = "os^vD<>"


@_styled
def residual_plots(residuals_df: pd.DataFrame, path=None) -> Figure:
    """Residuals r = ln(S/M) [-] +-``r_sd`` against each factor, one row of panels.

    ``residuals_df``: columns ``tool``, ``model``, ``r`` and the factors ``speed_m_s``
    [m/s], ``width_m`` [m], ``moisture_pct`` [%] (a panel per factor present), optionally
    ``r_sd`` (error bars) and ``fitted`` (the selected effect's prediction, crosses). Colour
    per tool, marker per model, points shifted a little per group so that they do not hide
    each other.
    """
    _require(residuals_df.columns, ("tool", "model", "r"), "residuals")
    factors = [(c, label) for c, label in FACTORS if c in residuals_df.columns]
    if not factors:
        raise ValueError(f"residuals: no factor column; required: at least one of "
                         f"{[c for c, _ in FACTORS]}")
    d = residuals_df
    groups = list(dict.fromkeys(zip(d.tool, d.model)))
    tools, models = list(dict.fromkeys(d.tool)), list(dict.fromkeys(d.model))
    fig, axes = _figure(1, len(factors), panel=(3.2, 2.8), sharey=True)
    for ax, (column, label) in zip(axes[0], factors):
        xs = pd.to_numeric(d[column], errors="coerce").to_numpy(float)
        finite = xs[np.isfinite(xs)]
        span = 0.08 * (np.ptp(finite) or (abs(finite).max() if finite.size else 1.0) or 1.0)
        for (tool, model), dx in zip(groups, _offsets(len(groups), span)):
            g = (d.tool == tool).to_numpy() & (d.model == model).to_numpy()
            _errorbar(ax, xs[g] + dx, d.r[g], d.r_sd[g] if "r_sd" in d else np.nan,
                      ls="none", marker=MODEL_MARKERS[models.index(model) % len(MODEL_MARKERS)],
                      color=f"C{tools.index(tool)}", label=f"{tool} / {model}")
            if "fitted" in d:
                ax.plot(xs[g] + dx, d.fitted[g], "x", color="k", ms=5,
                        label="fitted" if (tool, model) == groups[0] else None)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(label)
        ax.set_title(f"against {label.split(' [')[0]}")
    axes[0, 0].set_ylabel(RESIDUAL_LABEL)
    axes[0, 0].legend(loc="best")
    fig.suptitle("residuals ln(S/M) per condition (error bars: +-1 sd)")
    return _finish(fig, path)


# -- improve: residuals before and after a model extension ----------------------------------

@_styled
def improvement(before_df: pd.DataFrame, after_df: pd.DataFrame, calibration, extension: str,
                path=None) -> Figure:
    """Residuals ln(S/M) [-] per condition before (open) and after (filled) a calibrated
    extension; the conditions it was calibrated on are shaded, the others are held out.

    ``before_df``, ``after_df``: columns ``tool``, ``speed_m_s``, ``model``, ``r``;
    ``calibration``: the (tool, speed [m/s], model) triples of the calibration subset.
    """
    for df, what in ((before_df, "before"), (after_df, "after")):
        _require(df.columns, ("tool", "speed_m_s", "model", "r"), what)
    keys = ["tool", "speed_m_s", "model"]
    d = before_df[keys + ["r"]].merge(after_df[keys + ["r"]], on=keys, suffixes=("_before",
                                                                               "_after"))
    if d.empty:
        raise ValueError("improvement: no condition common to before and after")
    calibrated = {(t, _key(v), m) for t, v, m in calibration}
    tools = list(dict.fromkeys(d.tool))
    fig, axes = _figure(1, 1, panel=(max(4.0, 0.42 * len(d)), 3.0))
    ax = axes[0, 0]
    x = np.arange(len(d))
    for i, row in enumerate(d.itertuples()):
        if (row.tool, _key(row.speed_m_s), row.model) in calibrated:
            ax.axvspan(i - 0.5, i + 0.5, color=STEADY_COLOUR, lw=0)
    colours = [f"C{tools.index(t)}" for t in d.tool]
    ax.scatter(x, d.r_before, facecolors="none", edgecolors=colours, marker="o",
               label="before")
    ax.scatter(x, d.r_after, c=colours, marker="o", label=f"after ({extension})")
    ax.vlines(x, d.r_before, d.r_after, colors="0.6", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(x, [f"{r.tool} {r.speed_m_s:g} {r.model[:4]}" for r in d.itertuples()],
                  rotation=90)
    ax.set_ylabel(RESIDUAL_LABEL)
    ax.legend(loc="best")
    ax.set_title(f"{extension}: residuals before and after (shaded: calibration conditions)")
    return _finish(fig, path)


# -- signatures: how each mechanism changes ln(draught) over the conditions -----------------

@_styled
def signature_panels(signatures: xr.Dataset, path=None) -> Figure:
    """One small panel per mechanism of a signature dataset (:mod:`..discrepancy.signatures`):
    the signature d ln(draught) / du [per unit of the search axis] against speed [m/s], one
    colour per tool (by width), solid for the first soil model and dashed for the others;
    error bars: the standard error between beds, where there are two beds or more."""
    names = signatures.mechanism.to_numpy().astype(str)
    if len(names) == 0:
        raise ValueError("signature_panels: no mechanism in the dataset")
    ncols = min(4, len(names))
    nrows = -(-len(names) // ncols)
    fig, axes = _figure(nrows, ncols, panel=(2.8, 2.2))
    tool_w = dict(zip(signatures.tool.to_numpy().astype(str),
                      signatures.width_m.to_numpy().astype(float)))
    tools = sorted(tool_w, key=tool_w.get)
    models = list(dict.fromkeys(signatures.model.to_numpy().astype(str)))
    for ax, name in zip(axes.flat, names):
        sel = signatures.sel(mechanism=name)
        for i, tool in enumerate(tools):
            for j, model in enumerate(models):
                at = ((sel.tool == tool) & (sel.model == model)).to_numpy()
                order = np.argsort(sel.speed_m_s.to_numpy()[at])
                v = sel.speed_m_s.to_numpy()[at][order]
                g = sel.signature.to_numpy()[at][order]
                se = np.nan_to_num(sel.signature_se.to_numpy()[at][order])
                ax.errorbar(v, g, yerr=se, color=f"C{i}", ls="-" if j == 0 else "--",
                            marker="o", ms=3, capsize=2,
                            label=f"{tool} {model}" if ax is axes.flat[0] else None)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(name, fontsize="small")
        ax.set_xlabel("speed [m/s]")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel("d ln S / du")
    fig.legend(loc="outside lower center", ncols=len(tools) * len(models), fontsize="small")
    return _finish(fig, path)
