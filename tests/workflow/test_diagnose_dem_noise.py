"""DEM truth with DEM noise: the measurements are DEM runs on other beds than the simulation's.

One tiny campaign (2 tools x 2 speeds x 2 soil models) on 12 replicate beds; each trial draws
3 beds as the simulation (mean and between-bed standard error, 2 degrees of freedom) and 4
others as the soil bin's replicates (mean and std). Nothing in the data comes from the
detector's regressors or noise model: the scatter is the DEM's own, between beds and within
passes. With no effect the verdict must be none (nor scale); with a moisture offset of 50 %
(ln 0.41) hidden in the "measurements" it must be found. Measured on these seeds: none in 9 of
10 (one scale: the three simulated beds' common error); the 50 % offset found in 9 of 10, a
40 % one in 7 (8 conditions, the smallest design the diagnosis takes, with 9-18 % scatter
between the tiny beds)."""
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from soilbin.workflow.discrepancy.diagnose import diagnose

from tiny import run_tiny

BEDS, SIMULATED, MEASURED, TRIALS = 12, 3, 4, 10


@pytest.fixture(scope="module")
def per_bed(tmp_path_factory):
    """The steady-window mean draught [N] of every condition on every bed, and the factors."""
    _, results = run_tiny(tmp_path_factory.mktemp("dem_noise"), "--replicates", str(BEDS),
                          "--no-report")
    with xr.open_dataset(results / "paper" / "tiny" / "campaign.nc") as ds:
        table = ds.draught_mean_replicate.to_dataframe().reset_index()
        widths = {t: float(ds.tool_width.sel(tool=t).mean()) for t in ds.tool.values}
    assert table.draught_mean_replicate.notna().all()
    return table, widths


def _trial(per_bed, rng, wet_effect=0.0):
    table, widths = per_bed
    beds = rng.permutation(BEDS)
    rows = []
    for (tool, speed, model), g in table.groupby(["tool", "speed", "model"]):
        x = g.set_index("replicate").draught_mean_replicate
        s, m = x.loc[beds[:SIMULATED]], x.loc[beds[SIMULATED:SIMULATED + MEASURED]]
        m = m * np.exp(wet_effect * (model == "cohesion"))
        rows.append(dict(tool=tool, model=model, width_m=widths[tool], speed_m_s=speed,
                         moisture_pct=15.0 if model == "cohesion" else 2.0,
                         simulated_N=s.mean(), simulated_se_N=s.std(ddof=1) / np.sqrt(SIMULATED),
                         simulated_se_dof=SIMULATED - 1, measured_N=m.mean(),
                         measured_std_N=m.std(ddof=1), measured_n=MEASURED))
    return pd.DataFrame(rows)


@pytest.mark.slow  # 96 tiny passes on 12 beds
def test_other_beds_with_no_effect_give_none_and_a_hidden_effect_is_found(per_bed):
    rng = np.random.default_rng(8)
    clean = [diagnose(_trial(per_bed, rng), n_boot=399, seed=t).verdict["effect"]
             for t in range(TRIALS)]
    assert sum(v == [] for v in clean) >= 9, clean
    found = [diagnose(_trial(per_bed, rng, wet_effect=-np.log(1.5)), n_boot=399,
                      seed=t).verdict["effect"] for t in range(TRIALS)]
    assert sum("moisture" in v for v in found) >= 8, found
