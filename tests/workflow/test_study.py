"""soilbin study: one-at-a-time and Morris studies on the tiny preset."""
import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.cli import main
from soilbin.workflow.campaign.config import members_ratios

from tiny import tiny_config

# factors that leave the settled bed unchanged, so every point reuses one bed
STUDIES = {
    "bonds": dict(parameter="model.cohesion_scale", values=[0.5, 2.0], tools=["small"],
                  speeds=[2.0], models=["cohesion"], preset="tiny"),
    "screen": dict(method="morris", trajectories=2, levels=4, seed=3, tools=["small"],
                   speeds=[2.0], models=["cohesion"], preset="tiny",
                   factors={"cohesion": dict(parameter="model.cohesion_scale", lower=0.5,
                                             upper=4.0, log=True),
                            "rolling": dict(parameter="base.contact.eta_roll", lower=0.0,
                                            upper=0.05)}),
}


def _study(tmp_path, name, results, capsys):
    config = tiny_config(tmp_path, studies=STUDIES)
    assert main(["study", name, "--config", str(config), "--results", str(results),
                 "--jobs", "2", "--threads", "1"]) == 0
    screen = capsys.readouterr().out
    with xr.open_dataset(results / "paper" / "tiny" / "studies" / f"{name}.nc") as ds:
        return ds.load(), screen


def test_one_at_a_time_study_reports_responses_and_costs(tiny_campaign, tmp_path, capsys):
    ds, screen = _study(tmp_path, "bonds", tiny_campaign[1], capsys)
    assert ds.sizes["point"] == 2 and list(ds.value.values) == [0.5, 2.0]
    assert np.all(ds.status.values == "done")
    for name in ("draught_mean", "draught_se", "dt", "steps", "wall_time", "bed_wall_time"):
        assert np.all(np.isfinite(ds[name].values)) and np.all(ds[name].values > 0), name
    assert "| 0.5 | small | 2 | cohesion |" in screen and "settle [s]" in screen


def test_morris_screening_gives_elementary_effects(tiny_campaign, tmp_path, capsys):
    ds, screen = _study(tmp_path, "screen", tiny_campaign[1], capsys)
    assert ds.sizes["point"] == 2 * (2 + 1)
    assert list(ds.factor.values) == ["cohesion", "rolling"]
    fv = ds.factor_value.values
    assert np.all((fv[:, 0] >= 0.5 - 1e-9) & (fv[:, 0] <= 4.0 + 1e-9))
    assert np.all((fv[:, 1] >= 0.0) & (fv[:, 1] <= 0.05 + 1e-12))
    mu_star = ds.mu_star.values.ravel()
    assert np.all(np.isfinite(mu_star)) and np.all(mu_star >= 0)
    assert "Morris screening" in screen


def test_mean_members_mixes_neighbouring_templates():
    assert members_ratios(3.0)["triangle"] == 1.0
    r = members_ratios(2.25)
    assert r["pair"] == 0.75 and r["triangle"] == 0.25
    mean = sum(k * v for k, v in zip((1, 2, 3, 4), members_ratios(3.6).values()))
    assert np.isclose(mean, 3.6)


@pytest.mark.slow  # a study run twice, once on a local Dask cluster
def test_a_study_on_a_scheduler_gives_the_local_result(tmp_path, capsys):
    from dask.distributed import LocalCluster

    config = tiny_config(tmp_path, studies=STUDIES)

    def study(results, *extra):
        assert main(["study", "bonds", "--config", str(config), "--results",
                     str(tmp_path / results), *extra]) == 0
        path = tmp_path / results / "paper" / "tiny" / "studies" / "bonds.nc"
        with xr.open_dataset(path) as ds:
            return ds.load()

    local = study("local", "--jobs", "2", "--threads", "1")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        remote = study("remote", "--scheduler", cluster.scheduler_address)
    np.testing.assert_array_equal(local.draught_mean.values, remote.draught_mean.values)
