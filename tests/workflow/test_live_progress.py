"""Live progress: the record a run in flight writes, read back by `soilbin status` and by the
campaign bar, which then moves within runs."""
import json
import os
import time

from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.campaign.executor import campaign_specs
from soilbin.workflow.campaign.live import RunProgress, describe, read_progress
from soilbin.workflow.campaign.progress import Progress
from soilbin.workflow.campaign.run import progress_path
from soilbin.workflow.cli import main
from tiny import tiny_config


def test_a_record_gives_fraction_rate_and_time_left(tmp_path, monkeypatch):
    """Half the travel in 10 s at 1000 steps/s from a quarter: 5 s left (the rate since the
    process took the run up, so a resumed run's earlier part does not count)."""
    clock = iter([100.0, 110.0])
    monkeypatch.setattr(time, "time", lambda: next(clock))
    record = RunProgress(tmp_path / "r.progress.json", "medium 2 m/s cohesion")
    record(0.25, 1000)
    record(0.75, 11000)
    got = json.loads((tmp_path / "r.progress.json").read_text())
    assert got["fraction"] == 0.75 and got["steps_per_second"] == 1000.0
    assert abs(got["eta_seconds"] - 5.0) < 1e-12
    assert describe(got) == "75 % of the travel, 1e+03 steps/s, 5 s left"
    monkeypatch.undo()
    record.remove()
    assert not (tmp_path / "r.progress.json").exists()


def test_stale_or_orphaned_records_are_not_running(tmp_path):
    path = tmp_path / "r.progress.json"
    alive = dict(run="x", pid=os.getpid(), host=os.uname().nodename, fraction=0.5,
                 steps=10, steps_per_second=1.0, eta_seconds=3.0, updated=time.time())
    path.write_text(json.dumps(alive))
    assert read_progress(path)["fraction"] == 0.5
    path.write_text(json.dumps(dict(alive, updated=time.time() - 1e4)))
    assert read_progress(path) is None  # stale
    gone = 2 ** 22 + 12345  # above the usual pid_max of 2^22
    path.write_text(json.dumps(dict(alive, pid=gone)))
    assert read_progress(path) is None  # its process is gone
    path.write_text("{not json")
    assert read_progress(path) is None


def _record(path, fraction):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(dict(run="x", pid=os.getpid(), host=os.uname().nodename,
                                    fraction=fraction, steps=1, steps_per_second=2.0e6,
                                    eta_seconds=80.0, updated=time.time())))


def test_status_shows_running_runs(tmp_path, capsys):
    config = tiny_config(tmp_path, speeds=[1.0], models=["friction"])
    specs = campaign_specs(load_experiments(config), "tiny", str(config))
    results = tmp_path / "results"
    _record(progress_path(specs[0], results), 0.43)
    assert main(["status", "--config", str(config), "--preset", "tiny",
                 "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "running" in out and "43 % of the travel" in out and "1 min 20 s left" in out
    assert f"{len(specs) - 1} pending, 1 running" in out


def test_the_campaign_bar_moves_within_runs(tmp_path, monkeypatch):
    """Two of four runs finished and two in flight at 30 % and 50 %: the bar stands at 2.8."""
    monkeypatch.setattr("soilbin.workflow.campaign.progress.POLL_EVERY", 0.02)
    paths = [tmp_path / f"run{i}.progress.json" for i in range(4)]
    progress = Progress()
    progress.phase("runs", 4, paths)
    progress.outcome(None)
    progress.outcome(None)
    _record(paths[2], 0.3)
    _record(paths[3], 0.5)
    t0 = time.monotonic()
    while abs(progress.bar.n - 2.8) > 1e-9 and time.monotonic() - t0 < 10:
        time.sleep(0.02)
    assert abs(progress.bar.n - 2.8) < 1e-9
    progress.close()
