"""What the virtual lab tests measured: the Mohr-Coulomb parameters of the triaxial tests of
a soil model, the strengths behind them, and the angle of repose of its heaps (from the
gathered datasets of :func:`..campaign.labtest.lab_dataset`).

Error model of the triaxial fits: the scatter of the axial stress at failure is taken as
proportional to the confining stress (a constant coefficient of variation: forces, and so
their fluctuations, scale with the stress), its level from the scatter about the line
(:func:`.mohr_coulomb.from_triaxial_tests` with ``absolute=False``): the weights are
``1 / sigma_3^2``, the standard errors have ``n - 2`` degrees of freedom.
"""
import math

import numpy as np
import pandas as pd

from .mohr_coulomb import failure_plane, from_shear_tests, from_triaxial_tests

KINDS = ("peak", "residual")


def triaxial_fit(ds, kind):
    """The :class:`~.mohr_coulomb.MohrCoulomb` fit of the ``kind`` (peak or residual)
    strengths of a gathered triaxial dataset: ``sigma_1`` at failure on the measured mean
    ``sigma_3`` of the same samples, one point per specimen."""
    sigma_3 = ds[f"{kind}_lateral_stress"].values
    return from_triaxial_tests(sigma_3, ds[f"{kind}_axial_stress"].values, sigma_3,
                               absolute=False)


def strength_table(ds, kind, fit=None) -> pd.DataFrame:
    """Per confining stress: the specimens' mean ``sigma_3``, ``sigma_1`` and deviator at the
    ``kind`` of failure, the std of ``sigma_1`` over the specimens and their count; with a
    fit, the mean normal and shear stress on the failure plane (where the circles touch the
    fitted line)."""
    frame = pd.DataFrame(dict(confining_stress=ds.confining_stress.values,
                              sigma_3=ds[f"{kind}_lateral_stress"].values,
                              sigma_1=ds[f"{kind}_axial_stress"].values))
    if fit is not None:
        frame["normal_stress"], frame["shear_strength"] = failure_plane(
            frame.sigma_3, frame.sigma_1, fit.phi_deg)
    grouped = frame.groupby("confining_stress")
    out = grouped.mean()
    out["sigma_1_std"] = grouped.sigma_1.std(ddof=1)
    out["n"] = grouped.size()
    out["deviator"] = out.sigma_1 - out.sigma_3
    return out.reset_index()


def shear_summary(ds) -> dict:
    """``{kind: MohrCoulomb}`` of a gathered triaxial dataset, peak and residual."""
    return {kind: triaxial_fit(ds, kind) for kind in KINDS}


def paired_cohesion_difference(first, second, kind):
    """``c(second) - c(first)`` [Pa] of the ``kind`` fits of two gathered triaxial datasets
    tested on the same beds (specimens matched by confining stress and replicate), with its
    jackknife standard error over the pairs (each pair left out in turn, both models fitted
    again): the scatter that the two models share through their common beds cancels, which
    the errors of the two fits taken as independent do not. Returns ``(difference, se,
    pairs)``; the se is NaN below 4 pairs (a fit needs 3 points)."""
    def keys(ds):
        return list(zip(ds.confining_stress.values.tolist(), ds.replicate.values.tolist()))

    theirs = keys(second)
    pairs = [(i, theirs.index(k)) for i, k in enumerate(keys(first)) if k in theirs]
    a = first.isel(specimen=[i for i, _ in pairs])
    b = second.isel(specimen=[j for _, j in pairs])
    n = len(pairs)

    def difference(drop=()):
        return (triaxial_fit(b.drop_isel(specimen=list(drop)), kind).c
                - triaxial_fit(a.drop_isel(specimen=list(drop)), kind).c)

    if n < 4:
        return difference(), math.nan, n
    left_out = np.array([difference([i]) for i in range(n)])
    se = math.sqrt((n - 1) / n * np.sum((left_out - left_out.mean()) ** 2))
    return difference(), se, n


def measured_fits(lab, model) -> dict:
    """``{kind: MohrCoulomb}`` of the measured strengths of soil ``model`` in ``lab`` (a
    :class:`~.lab_measured.LabData`), for each kind with 3 or more rows: their given errors
    (``std / sqrt(n)``) are taken as known."""
    out = {}
    d = lab.data[lab.data.model == model]
    for kind, rows in d.groupby("strength"):
        if len(rows) >= 3:
            out[kind] = from_shear_tests(rows.normal_stress_Pa, rows.shear_strength_Pa,
                                         rows.shear_strength_std_Pa / np.sqrt(rows.n))
    return out


def repose_summary(ds) -> dict:
    """The angle of repose of a gathered heap dataset [deg]: the mean over the heaps with its
    standard error from their scatter, and the mean within-heap error of the sector fits."""
    angles = ds.slope_angle_deg.values
    k = len(angles)
    return dict(angle_deg=float(angles.mean()),
                angle_se_deg=float(angles.std(ddof=1) / math.sqrt(k)) if k > 1 else math.nan,
                within_heap_se_deg=float(ds.slope_angle_se_deg.values.mean()), heaps=k,
                heap_height=float(ds.slope_height.values.mean()))
