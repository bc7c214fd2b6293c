"""`soilbin compare` and `soilbin run --baseline`: the regression gate of CI sweeps."""
import shutil

import numpy as np
import xarray as xr

from soilbin.workflow.analysis.compare import compare_campaigns
from soilbin.workflow.cli import main
from tiny import ROOT


def _campaign(tiny_campaign):
    _, results = tiny_campaign
    with xr.open_dataset(results / "paper" / "tiny" / "campaign.nc") as ds:
        return ds.load()


def _moved(ds, n_se, at=dict(tool="medium", speed=2.0, model="cohesion")):
    out = ds.copy(deep=True)
    se = float(ds.draught_se.sel(**at))
    out["draught_mean"].loc[at] = float(ds.draught_mean.sel(**at)) + n_se * se
    return out


def test_a_rerun_passes_and_a_draught_moved_by_three_standard_errors_fails(tiny_campaign,
                                                                            tmp_path, capsys):
    ds = _campaign(tiny_campaign)
    base = tmp_path / "baseline.nc"
    ds.to_netcdf(base)
    same = tmp_path / "rerun.nc"
    shutil.copy(base, same)
    assert main(["compare", str(base), str(same), "--sigma", "0"]) == 0  # exact
    assert "all 8 conditions agree" in capsys.readouterr().out
    moved = tmp_path / "moved.nc"
    _moved(ds, 3.0).to_netcdf(moved)
    assert main(["compare", str(base), str(moved)]) == 1
    out = capsys.readouterr().out
    assert "1 of 8 conditions differ" in out
    assert [line for line in out.splitlines() if "DIFFERS" in line][0].startswith("medium")
    # 3 se against the combined se of two equal ones: z = 3 / sqrt(2)
    result = compare_campaigns(ds, _moved(ds, 3.0))
    row = result.table[result.table.differs].iloc[0]
    np.testing.assert_allclose(row.z, 3.0 / np.sqrt(2.0), rtol=1e-9)
    assert not compare_campaigns(ds, _moved(ds, 1.0)).differs  # z = 0.71
    assert not compare_campaigns(ds, _moved(ds, 3.0), rtol=1.0).differs  # within 100 %


def test_a_missing_condition_differs(tiny_campaign):
    ds = _campaign(tiny_campaign)
    result = compare_campaigns(ds, ds.sel(tool=["small"]))
    assert result.differs
    assert set(result.table[result.table.differs].verdict) == {"missing in B"}
    assert (result.table[result.table.differs].tool == "medium").all()


def test_bad_input_names_the_flag_or_file(tiny_campaign, tmp_path, capsys):
    config, results = tiny_campaign
    base = tmp_path / "baseline.nc"
    _campaign(tiny_campaign).to_netcdf(base)
    assert main(["compare", str(base), str(base), "--sigma", "-1"]) == 2
    assert "--sigma" in capsys.readouterr().err
    assert main(["compare", str(base), str(tmp_path / "none.nc")]) == 2
    assert "B: " in capsys.readouterr().err
    run_file = next((results / "paper" / "tiny" / "runs").glob("*.nc"))
    assert main(["compare", str(run_file), str(base)]) == 2
    assert "not a campaign dataset" in capsys.readouterr().err
    before = sorted(p.name for p in results.rglob("*"))
    assert main(["run", "--config", str(config), "--preset", "tiny", "--results", str(results),
                 "--baseline", str(tmp_path / "none.nc"), "--no-report"]) == 2
    assert "--baseline" in capsys.readouterr().err
    assert sorted(p.name for p in results.rglob("*")) == before  # nothing written


def test_run_with_a_baseline(tiny_campaign, tmp_path, capsys):
    """The finished campaign against itself passes; against a moved baseline it exits 1."""
    config, results = tiny_campaign
    ds = _campaign(tiny_campaign)
    same, moved = tmp_path / "same.nc", tmp_path / "moved.nc"
    ds.to_netcdf(same)
    _moved(ds, -3.0).to_netcdf(moved)
    options = ["run", "--config", str(config), "--preset", "tiny", "--results", str(results),
               "--jobs", "2", "--threads", "1", "--no-report"]
    assert main([*options, "--baseline", str(same)]) == 0
    assert main([*options, "--baseline", str(moved)]) == 1
    assert "DIFFERS" in capsys.readouterr().out


def test_conditions_the_baseline_did_not_finish_are_not_compared(tiny_campaign):
    """A baseline of a subset of the matrix (NaN elsewhere) checks only its own conditions."""
    ds = _campaign(tiny_campaign)
    subset = ds.copy(deep=True)
    subset["draught_mean"].loc[dict(tool="small")] = np.nan
    result = compare_campaigns(subset, _moved(ds, 0.0))
    assert not result.differs and result.skipped == 4 and len(result.table) == 4
    assert "4 conditions of the matrix not in the baseline" in result.text()


def test_the_same_beds_are_compared_bed_by_bed():
    """Campaigns on the same seeds (the CI baseline: 3 beds per condition): the beds'
    realisation cancels. A uniform +150 N (+44 %) is flagged even at 4 standard errors, which
    the independent formula would pass (z = 2.9); per-bed changes of mean m and spread s
    (deviations -s, 0, +s) give z = m sqrt(3) / s: flagged at z = 3, passed at z = 1."""
    a = xr.open_dataset(ROOT / ".ci" / "baseline" / "smoke_medium_v2.nc").load()

    def shifted(per_bed):
        b = a.copy(deep=True)
        at = dict(tool="medium", speed=2.0, model="friction")
        b["draught_mean_replicate"].loc[at] = a.draught_mean_replicate.sel(at).values + per_bed
        b["draught_mean"].loc[at] = float(b.draught_mean_replicate.sel(at).mean())
        return b

    assert not compare_campaigns(a, a.copy(deep=True), sigma=0.0).differs
    result = compare_campaigns(a, shifted(np.full(3, 150.0)), sigma=4.0)
    assert result.differs and bool(result.table.paired.all())
    s = 10.0
    for z, flagged in ((3.0, True), (1.0, False)):
        result = compare_campaigns(a, shifted(z * s / np.sqrt(3) + s * np.array([-1, 0, 1])))
        row = result.table[result.table.model == "friction"].iloc[0]
        np.testing.assert_allclose(row.z, z, rtol=1e-9)
        assert result.differs is flagged
