"""--cluster slurm|pbs through dask-jobqueue: the generated batch script follows the
execution: block; no batch system exists here, so the campaign itself runs through a local
dask.distributed cluster (test_campaign.py), which is the same executor path."""
import pytest
import yaml

from soilbin.workflow.campaign.cluster import cluster_options, job_script
from soilbin.workflow.campaign.config import Execution
from soilbin.workflow.cli import main
from tiny import tiny_config

pytest.importorskip("dask_jobqueue")

BLOCK = dict(queue="agri", account="soil-lab", walltime="02:30:00", cores=4, memory="8GB",
             jobs=3, job_extra_directives=["--constraint=avx2"])


def test_the_slurm_script_follows_the_execution_block():
    script = job_script("slurm", Execution(**BLOCK))
    for line in ("#SBATCH -p agri", "#SBATCH -A soil-lab", "#SBATCH -t 02:30:00",
                 "#SBATCH --cpus-per-task=4", "#SBATCH --constraint=avx2"):
        assert line in script
    assert "--nthreads 4" in script  # one worker per job, a run per thread
    assert cluster_options(Execution(**BLOCK))["processes"] == 1
    assert "jobs" not in cluster_options(Execution(**BLOCK))  # a count, not a job option


def test_the_pbs_script_and_the_cli(tmp_path, capsys):
    config = tiny_config(tmp_path)
    raw = yaml.safe_load(config.read_text())
    raw["execution"] = BLOCK
    config.write_text(yaml.safe_dump(raw))
    assert main(["run", "--config", str(config), "--preset", "tiny", "--results",
                 str(tmp_path / "r"), "--cluster", "pbs", "--job-script"]) == 0
    script = capsys.readouterr().out
    assert "#PBS -q agri" in script and "#PBS -A soil-lab" in script
    assert "walltime=02:30:00" in script
    assert not (tmp_path / "r").exists()


def test_cluster_errors_name_the_keys(tmp_path, capsys):
    config = tiny_config(tmp_path)  # no execution: block, no dask jobqueue configuration
    assert main(["run", "--config", str(config), "--preset", "tiny", "--cluster", "slurm",
                 "--job-script"]) == 2
    err = capsys.readouterr().err
    assert "execution: block" in err and "'cores'" in err and "'memory'" in err
    assert main(["run", "--config", str(config), "--job-script"]) == 2
    assert "--job-script: give --cluster" in capsys.readouterr().err
    raw = yaml.safe_load(config.read_text())
    raw["execution"] = dict(BLOCK, walltime="2h")
    config.write_text(yaml.safe_dump(raw))
    assert main(["validate", str(config)]) == 2
    assert "execution.walltime" in capsys.readouterr().err


@pytest.mark.slow  # two calibrations of 7 runs, one on a local Dask cluster
def test_calibrate_on_a_scheduler_gives_the_local_result(tmp_path, capsys):
    """--scheduler on calibrate sends its runs to Dask workers: the same values to the bit."""
    import json

    from dask.distributed import LocalCluster

    from tiny import ROOT

    config = tiny_config(tmp_path)
    measured = ROOT / "data" / "example_measured_smoke.csv"

    def calibrate(results, *extra):
        out = tmp_path / f"{results}.json"
        assert main(["calibrate", "--config", str(config), "--preset", "tiny", "--results",
                     str(tmp_path / results), "--measured", str(measured), "--param",
                     "base.contact.young", "--on", "medium/2/cohesion", "--json", str(out),
                     *extra]) == 0
        return json.loads(out.read_text())

    local = calibrate("local", "--jobs", "2", "--threads", "1")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        remote = calibrate("remote", "--scheduler", cluster.scheduler_address)
    assert remote["values"] == local["values"]
