"""Replicate beds: every condition on K beds from K seeds, their scatter in the campaign."""
import shutil

import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.campaign.config import load_experiments, parse_overrides, resolve_run
from soilbin.workflow.campaign.executor import campaign_specs, variant_name
from soilbin.workflow.campaign.run import run_id
from soilbin.workflow.cli import main
from soilbin.workflow.scenario.steady_window import stationarity

from tiny import ROOT


def test_replicate_k_is_the_run_on_seed_plus_k_and_replicate_0_keeps_its_id():
    exp = load_experiments(ROOT / "experiments.yaml")
    one = resolve_run(exp, "paper", "medium", 2.0, "cohesion")
    three = campaign_specs(exp, "paper", overrides={"base.replicates": 3})
    medium = [s for s in three if (s.tool_name, s.speed, s.model_name) ==
              ("medium", 2.0, "cohesion")]
    assert len(three) == 3 * 18 and [s.replicate for s in medium] == [0, 1, 2]
    assert [s.base.seed for s in medium] == [one.base.seed + k for k in range(3)]
    assert run_id(medium[0]) == run_id(one) and len({run_id(s) for s in medium}) == 3
    assert variant_name(parse_overrides(None, replicates=3)) == ""
    young = ["base.contact.young=1000000.0"]
    assert variant_name(parse_overrides(young, replicates=3)) == \
        variant_name(parse_overrides(young)) != ""


def test_the_smoke_preset_has_three_beds_and_the_paper_one():
    exp = load_experiments(ROOT / "experiments.yaml")
    assert len(campaign_specs(exp, "smoke")) == 3 * 18
    assert len(campaign_specs(exp, "paper")) == 18


def test_a_bad_replicate_count_is_refused(capsys):
    assert main(["run", "--config", str(ROOT / "experiments.yaml"), "--replicates", "0",
                 "--no-report"]) != 0
    assert "base.replicates" in capsys.readouterr().err


def test_the_campaign_combines_the_replicates(tiny_campaign, tmp_path):
    config, shared = tiny_campaign
    results = tmp_path / "results"
    shutil.copytree(shared, results)  # the shared campaign stays as it is
    before = sorted((results / "paper" / "tiny" / "runs").glob("*.nc"))
    assert main(["run", "--config", str(config), "--preset", "tiny", "--results", str(results),
                 "--replicates", "2", "--tools", "small", "--speeds", "1", "--models",
                 "friction", "--jobs", "1", "--threads", "1", "--no-report"]) == 0
    after = sorted((results / "paper" / "tiny" / "runs").glob("*.nc"))
    assert len(after) == len(before) + 1  # replicate 0 was the run already there
    with xr.open_dataset(results / "paper" / "tiny" / "campaign.nc") as ds:
        c = ds.sel(tool="small", speed=1.0, model="friction")
        per_bed = c.draught_mean_replicate.values
        assert ds.attrs["replicates"] == 2 and "between 2 beds" in ds.attrs["realisation_noise"]
        assert list(c.replicate_seed.values) == [1, 2] and str(c.status.values) == "done"
        assert np.all(np.isfinite(per_bed)) and per_bed[0] != per_bed[1]
        assert float(c.draught_mean) == pytest.approx(per_bed.mean(), rel=1e-12)
        assert float(c.draught_se) == pytest.approx(per_bed.std(ddof=1) / np.sqrt(2), rel=1e-12)
        assert int(c.draught_se_dof) == 1
        other = ds.sel(tool="medium", speed=2.0, model="cohesion")
        assert str(other.status.values) == "pending" and np.isnan(float(other.draught_mean))
        assert list(other.replicate_status.values) == ["done", "pending"]
        # stationarity: one slope through both beds' windows (2 x (5 - 1) - 1 = 7 dof), each
        # bed's own test per replicate
        runs = sorted((results / "paper" / "tiny" / "runs").glob("small_v1_friction_*.nc"))
        windows, own = [], []
        for path in runs:
            with xr.open_dataset(path) as r:
                steady = r.steady.values.astype(bool)
                windows.append((r.travel.values[steady], r.draught.values[steady]))
                own.append(r.attrs["draught_slope"])
        both = stationarity(windows)
        for key in ("draught_slope", "draught_slope_low", "draught_thirds_ratio",
                    "draught_window_change"):
            assert float(c[key]) == pytest.approx(both[key], rel=1e-12), key
        assert int(c.draught_slope_dof) == both["draught_slope_dof"] == 7
        assert int(c.non_stationary) == both["non_stationary"]
        assert sorted(c.draught_slope_replicate.values) == sorted(own)
        assert set(c.non_stationary_replicate.values) <= {0, 1}
        assert int(other.non_stationary) == -1 and other.non_stationary_replicate.values[1] == -1
        assert ds.non_stationary.attrs["flag_meanings"] == "unknown steady non_stationary"
        for kind in ("soil", "tool"):
            stat = [float(c[f"overlap_{kind}_{s}"]) for s in ("mean", "p95", "max")]
            assert 0 < stat[0] <= stat[1] <= stat[2] < 1
    with xr.open_dataset(shared / "paper" / "tiny" / "campaign.nc") as ds:
        assert ds.attrs["replicates"] == 1 and "unknown" in ds.attrs["realisation_noise"]
        one = ds.sel(tool="small", speed=1.0, model="friction")
        assert int(one.draught_se_dof) == 4
        # one bed: the run's own interval, on batches - 2 = 3 dof
        run = next((shared / "paper" / "tiny" / "runs").glob(
            f"small_v1_friction_{str(one.run_id.values)[:8]}.nc"))
        with xr.open_dataset(run) as r:
            assert float(one.draught_slope_low) == r.attrs["draught_slope_low"]
            assert int(one.non_stationary) == r.attrs["non_stationary"]
        assert int(one.draught_slope_dof) == 3
