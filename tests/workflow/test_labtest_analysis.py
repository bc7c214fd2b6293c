"""The summaries of gathered triaxial datasets: the strength table and the paired cohesion
difference of two models tested on the same beds."""
import math

import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.analysis.labtest import (
    paired_cohesion_difference,
    shear_summary,
    strength_table,
)
from soilbin.workflow.analysis.mohr_coulomb import cohesion_difference

PHI = 32.0
N_PHI = (1 + math.sin(math.radians(PHI))) / (1 - math.sin(math.radians(PHI)))


def _dataset(c, bed_noise, own_noise):
    """Six specimens (3 stresses x 2 beds) with peak and residual strengths of cohesion c
    [Pa]: sigma_1 of the envelope times (1 + the bed's noise + the model's own noise)."""
    sigma_3 = np.repeat([3e3, 6e3, 9e3], 2)
    sigma_1 = (N_PHI * sigma_3 + 2 * c * math.sqrt(N_PHI)) * (1 + bed_noise + own_noise)
    data = {f"{kind}_{name}": ("specimen", value) for kind in ("peak", "residual")
            for name, value in (("lateral_stress", sigma_3), ("axial_stress", sigma_1))}
    return xr.Dataset(dict(data, confining_stress=("specimen", sigma_3),
                           replicate=("specimen", np.tile([0, 1], 3))))


def test_the_strength_table_groups_the_specimens_by_confining_stress():
    ds = _dataset(500.0, np.zeros(6), np.array([0.01, -0.01, 0.0, 0.0, 0.02, -0.02]))
    table = strength_table(ds, "peak", shear_summary(ds)["peak"])
    assert table.confining_stress.tolist() == [3e3, 6e3, 9e3]
    assert table.n.tolist() == [2, 2, 2]
    envelope = N_PHI * table.sigma_3 + 2 * 500 * math.sqrt(N_PHI)
    assert table.sigma_1.tolist() == pytest.approx(envelope.tolist())
    assert table.sigma_1_std[1] == 0.0
    # the failure-plane stresses lie on the fitted line
    fit = shear_summary(ds)["peak"]
    assert table.shear_strength.tolist() == pytest.approx(
        fit.shear_strength(table.normal_stress).tolist(), rel=0.02)


def test_the_paired_difference_cancels_the_scatter_of_the_common_beds():
    """Beds that scatter the strength by 5 % under both models, the models' own scatter
    0.2 %: the paired difference finds the 300 Pa within a few standard errors that are far
    smaller than those of the two fits taken as independent."""
    rng = np.random.default_rng(7)
    bed = rng.normal(0, 0.05, 6)
    first = _dataset(200.0, bed, rng.normal(0, 0.002, 6))
    second = _dataset(500.0, bed, rng.normal(0, 0.002, 6))
    dc, se, pairs = paired_cohesion_difference(first, second, "peak")
    _, independent = cohesion_difference(shear_summary(first)["peak"],
                                         shear_summary(second)["peak"])
    assert pairs == 6
    assert abs(dc - 300.0) < 4 * se
    assert se < independent / 5


def test_the_paired_difference_matches_specimens_by_stress_and_replicate():
    first = _dataset(200.0, np.zeros(6), np.zeros(6))
    second = _dataset(500.0, np.zeros(6), np.zeros(6)).isel(specimen=[5, 4, 3, 2, 1, 0])
    dc, se, pairs = paired_cohesion_difference(first, second, "peak")
    assert dc == pytest.approx(300.0, rel=1e-9)
    assert se == pytest.approx(0.0, abs=1e-6)
    dc, se, pairs = paired_cohesion_difference(first.isel(specimen=[0, 2, 4]), second, "peak")
    assert pairs == 3 and math.isnan(se)
