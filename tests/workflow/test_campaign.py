"""The campaign runner: resume after SIGKILL, failures, and identical results for any workers."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.campaign.executor import DONE, FAILED, PENDING, campaign_specs, run_state
from soilbin.workflow.cli import main
from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.campaign.run import run_path

from tiny import tiny_config

PHYSICS = ["draught_mean", "draught_std", "vertical_mean", "lateral_mean", "bonds_broken",
           "steps", "draught_series", "vertical_force_series", "lateral_force_series", "run_id"]


def _run(config, results, *extra):
    return main(["run", "--config", str(config), "--preset", "tiny", "--results", str(results),
                 *extra])


def _campaign(results):
    with xr.open_dataset(results / "paper" / "tiny" / "campaign.nc") as ds:
        return ds.load()


def _states(config, results):
    specs = campaign_specs(load_experiments(config), "tiny")
    return specs, [run_state(s, results) for s in specs]


@pytest.mark.slow  # three campaigns, one on a Dask cluster
def test_jobs_and_a_dask_cluster_give_the_same_results_to_the_bit(tmp_path):
    from dask.distributed import LocalCluster

    config = tiny_config(tmp_path, speeds=[2.0])
    assert _run(config, tmp_path / "r1", "--jobs", "1") == 0
    assert _run(config, tmp_path / "r2", "--jobs", "2", "--threads", "1") == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        assert _run(config, tmp_path / "r3", "--scheduler", cluster.scheduler_address) == 0
    a, b, c = (_campaign(tmp_path / r) for r in ("r1", "r2", "r3"))
    assert a.sizes == {"tool": 2, "speed": 1, "model": 2, "replicate": 1,
                       "travel": a.sizes["travel"]}
    assert np.all(a.status.values == DONE)
    for other in (b, c):
        for name in PHYSICS:
            np.testing.assert_array_equal(a[name].values, other[name].values, err_msg=name)
    assert np.all(np.isfinite(a.draught_mean.values)) and np.all(a.draught_mean.values > 0)


@pytest.mark.slow  # a campaign killed and run again
def test_a_killed_campaign_reruns_only_what_is_unfinished(tmp_path):
    config = tiny_config(tmp_path, speeds=[2.0, 1.0, 0.5])
    results = tmp_path / "results"
    runs = results / "paper" / "tiny" / "runs"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "soilbin.workflow.cli", "run", "--config",
                             str(config), "--preset", "tiny", "--results", str(results),
                             "--jobs", "1"], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline and not list(runs.glob("*.nc")):
        assert proc.poll() is None, "the campaign ended before it could be killed"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    specs, states = _states(config, results)
    assert DONE in states and PENDING in states and FAILED not in states
    done = {run_path(s, results): run_path(s, results).stat().st_mtime_ns
            for s, st in zip(specs, states) if st == DONE}
    pending = [s for s, st in zip(specs, states) if st == PENDING]
    # a truncated file and a complete-looking file without the stamp are not results
    truncated, unstamped = run_path(pending[0], results), run_path(pending[-1], results)
    first_done = next(iter(done))
    truncated.write_bytes(first_done.read_bytes()[:2000])
    with xr.open_dataset(first_done) as ds:
        fake = ds.load()
    fake.attrs["run_complete"] = 0
    fake.to_netcdf(unstamped)
    assert run_state(pending[0], results) == PENDING
    assert run_state(pending[-1], results) == PENDING

    assert _run(config, results, "--jobs", "1") == 0
    _, states = _states(config, results)
    assert states == [DONE] * len(specs)
    assert {p: p.stat().st_mtime_ns for p in done} == done  # finished runs were not redone
    campaign = results / "paper" / "tiny" / "campaign.nc"
    stamp = campaign.stat().st_mtime_ns
    t0 = time.perf_counter()
    assert _run(config, results, "--jobs", "1") == 0  # nothing left to do
    assert time.perf_counter() - t0 < 10
    assert campaign.stat().st_mtime_ns == stamp
    assert int(_campaign(results).attrs["runs_done"]) == len(specs)


def test_a_diverging_run_is_reported_and_the_others_complete(tmp_path, capsys):
    unstable = {"law": "frict", "base_overrides": {"timestep_factor": 4.0}}
    config = tiny_config(tmp_path, extra_models={"unstable": unstable}, tools=["small"],
                         speeds=[2.0], models=["friction", "unstable"])
    results = tmp_path / "results"
    assert _run(config, results, "--jobs", "2", "--threads", "1") == 1
    err = capsys.readouterr().err
    assert "failed: small 2 m/s unstable: diverged" in err
    specs, states = _states(config, results)
    assert states == [DONE, FAILED]
    record = json.loads(run_path(specs[1], results).with_suffix(".failed.json").read_text())
    assert record["reason"].startswith("diverged") and "Traceback" in record["traceback"]
    assert "failed: diverged" in run_path(specs[1], results).with_suffix(".log").read_text()
    ds = _campaign(results)
    assert str(ds.status.sel(model="unstable").item()).startswith("failed: diverged")
    assert np.isnan(ds.draught_mean.sel(model="unstable").item())
    assert ds.draught_mean.sel(model="friction").item() > 0
    assert int(ds.attrs["runs_done"]) == 1


def test_large_beds_run_one_at_a_time_on_all_cores_unless_told():
    """--jobs not given: the smoke preset's 1,500-clump bed runs one run per core, the paper's
    20,000-clump bed one run at a time (see SHARED_CACHE_CLUMPS); a count given is kept."""
    from pathlib import Path

    from soilbin.workflow.campaign.executor import SHARED_CACHE_CLUMPS, local_jobs
    from soilbin.workflow.campaign.progress import job_count

    exp = load_experiments(Path(__file__).parents[2] / "experiments.yaml")
    smoke, paper = campaign_specs(exp, "smoke"), campaign_specs(exp, "paper")
    assert max(s.base.particles.count for s in smoke) < SHARED_CACHE_CLUMPS
    assert min(s.base.particles.count for s in paper) >= SHARED_CACHE_CLUMPS
    assert local_jobs(smoke, 2) == 2 and local_jobs(paper, 2) == 1
    assert job_count(None) is None and job_count(-1) is None
    assert job_count(None, "tcp://host:8786") == -1 and job_count(3) == 3
