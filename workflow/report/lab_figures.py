"""PNG figures of the virtual lab tests (built and saved as those of :mod:`.figures`: an Agg
canvas, the module's style, written through a temporary file).

==============================  =====================================================
function                        input
==============================  =====================================================
:func:`shear_curves`            gathered triaxial datasets by model
:func:`mohr_coulomb_envelopes`  the same, their fits, and optional measured strengths
:func:`heap_profiles`           gathered heap datasets by model
==============================  =====================================================
"""
import math

import numpy as np
from matplotlib.patches import Arc

from ..analysis.labtest import KINDS, strength_table
from .figures import MEASURED_COLOUR, _colours, _figure, _finish, _styled

STRESS_LABEL = "normal stress sigma [Pa]"
SHEAR_LABEL = "shear stress tau [Pa]"
KIND_STYLE = {"peak": "-", "residual": "--"}


@_styled
def shear_curves(datasets: dict, path=None):
    """Shear stress ``(sigma_1 - sigma_3) / 2`` [Pa] (top) and volumetric strain (bottom)
    against axial strain, a panel per model (``{model: gathered triaxial dataset}``), a line
    per specimen coloured by its confining stress."""
    fig, axes = _figure(2, len(datasets), panel=(3.6, 2.4), sharex=True)
    for j, (model, ds) in enumerate(datasets.items()):
        stresses = sorted(set(ds.confining_stress.values.tolist()))
        colour = dict(zip(stresses, _colours(len(stresses))))
        labelled = set()
        for i in range(ds.sizes["specimen"]):
            s = ds.isel(specimen=i)
            sigma = float(s.confining_stress)
            label = None if sigma in labelled else f"sigma_3 {sigma:g} Pa"
            labelled.add(sigma)
            axes[0, j].plot(s.axial_strain, 0.5 * s.deviator, color=colour[sigma], label=label)
            axes[1, j].plot(s.axial_strain, s.volumetric_strain, color=colour[sigma])
            axes[0, j].plot(float(s.peak_strain), 0.5 * float(s.peak_deviator), "o",
                            color=colour[sigma], ms=3)
        axes[0, j].set_title(f"{model}: triaxial tests")
        axes[1, j].set_xlabel("axial strain [-]")
        axes[0, j].legend(loc="best")
    axes[0, 0].set_ylabel("(sigma_1 - sigma_3) / 2 [Pa]")
    axes[1, 0].set_ylabel("volumetric strain [-]")
    return _finish(fig, path)


def _circle(ax, sigma_3, sigma_1, colour):
    centre, radius = 0.5 * (sigma_1 + sigma_3), 0.5 * (sigma_1 - sigma_3)
    ax.add_patch(Arc((centre, 0.0), 2 * radius, 2 * radius, theta1=0, theta2=180,
                     color=colour, lw=0.7))


@_styled
def mohr_coulomb_envelopes(datasets: dict, fits: dict, measured=None, measured_fits=None,
                           path=None):
    """Mohr circles at peak failure of every specimen and the fitted lines ``tau = c + sigma
    tan(phi)`` (peak solid, residual dashed), a panel per model; measured strengths
    (``measured``: a :class:`~..analysis.lab_measured.LabData`, its rows of the model) with
    +-1 std and their fitted lines (``measured_fits``: ``{model: {kind: MohrCoulomb}}``)."""
    fig, axes = _figure(1, len(datasets), panel=(3.8, 3.0))
    for ax, (model, ds) in zip(axes[0], datasets.items()):
        colours = dict(zip(KINDS, ("tab:blue", "tab:orange")))
        table = strength_table(ds, "peak")
        top = float(np.max(ds.peak_axial_stress.values))
        for s3, s1 in zip(ds.peak_lateral_stress.values, ds.peak_axial_stress.values):
            _circle(ax, float(s3), float(s1), "0.55")
        sigma = np.linspace(0.0, top, 50)
        for kind in KINDS:
            f = fits[model][kind]
            ax.plot(sigma, f.shear_strength(sigma), color=colours[kind], ls=KIND_STYLE[kind],
                    label=f"{kind}: c {f.c:.0f} +- {f.c_se:.0f} Pa, phi {f.phi_deg:.1f} +- "
                          f"{f.phi_se_deg:.1f} deg")
        if measured is not None:
            rows = measured.data[measured.data.model == model]
            for kind, part in rows.groupby("strength"):
                ax.errorbar(part.normal_stress_Pa, part.shear_strength_Pa,
                            yerr=part.shear_strength_std_Pa, fmt="s" if kind == "peak" else "D",
                            color=MEASURED_COLOUR, ms=3, label=f"measured {kind}")
                f = (measured_fits or {}).get(model, {}).get(kind)
                if f is not None:
                    ax.plot(sigma, f.shear_strength(sigma), color=MEASURED_COLOUR,
                            ls=KIND_STYLE[kind], lw=0.8,
                            label=f"measured {kind}: c {f.c:.0f} Pa, phi {f.phi_deg:.1f} deg")
        ax.set_xlim(0.0, 1.05 * top)
        ax.set_ylim(0.0, 0.6 * top)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"{model}: {len(table)} confining stresses, "
                     f"{int(table.n.sum())} specimens")
        ax.set_xlabel(STRESS_LABEL)
        ax.legend(loc="upper left")
    axes[0, 0].set_ylabel(SHEAR_LABEL)
    return _finish(fig, path)


@_styled
def heap_profiles(datasets: dict, path=None):
    """Surface height of the heaps against the distance from their axis (the highest sphere
    top of each surface column), with the line of the mean angle through the mean fitted
    height at the axis, a panel per model
    (``{model: gathered heap dataset}``)."""
    fig, axes = _figure(1, len(datasets), panel=(3.6, 2.6), sharey=True)
    for ax, (model, ds) in zip(axes[0], datasets.items()):
        colours = _colours(ds.sizes["specimen"], "cividis")
        for i in range(ds.sizes["specimen"]):
            s = ds.isel(specimen=i)
            ax.plot(s.surface_radius, s.surface_height, ".", ms=2, color=colours[i],
                    label=f"heap {int(s.replicate)}: {float(s.slope_angle_deg):.1f} deg")
        angle = float(ds.slope_angle_deg.mean())
        height = float(ds.slope_pooled_intercept.mean())
        r = np.linspace(0.0, height / math.tan(math.radians(angle)), 2)
        ax.plot(r, height - r * math.tan(math.radians(angle)), color="k", lw=0.8,
                label=f"mean slope {angle:.1f} deg")
        ax.set_title(f"{model}: angle of repose")
        ax.set_xlabel("distance from the axis [m]")
        ax.legend(loc="upper right")
    axes[0, 0].set_ylabel("surface height [m]")
    return _finish(fig, path)
