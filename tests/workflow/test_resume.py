"""Checkpoints of a pass: a pass killed (SIGKILL) after a checkpoint, or stopped by SIGTERM,
resumes to a run file identical in every array to an uninterrupted pass, on 1 and 2 threads;
one killed before its first checkpoint starts over; a corrupt or foreign checkpoint is refused
with a message."""
import logging
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.campaign.config import load_experiments, resolve_run
from soilbin.workflow.campaign.run import checkpoint_path, execute_run, progress_path, run_path
from tiny import tiny_config

FRAMES = "recording.frames.interval=0.02"


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """The tiny config, its settled bed and the uninterrupted reference run file."""
    tmp = tmp_path_factory.mktemp("resume")
    config = tiny_config(tmp)
    results = tmp / "reference"
    assert _simulate(config, results, 2, "1e9").wait(timeout=600) == 0
    spec = resolve_run(load_experiments(config), "tiny", "medium", 2.0, "cohesion",
                       {"base.recording.frames.interval": 0.02})
    return config, tmp, spec, _load(run_path(spec, results))


def _simulate(config, results, threads, every):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    return subprocess.Popen(
        [sys.executable, "-m", "soilbin.workflow.cli", "simulate", "--config", str(config),
         "--preset", "tiny", "--tool", "medium", "--speed", "2", "--model", "cohesion",
         "--results", str(results), "--set", FRAMES, "--checkpoint-every", every],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _load(path):
    with xr.open_dataset(path) as ds:
        return ds.load()


def _results(case, name):
    """A results folder that shares the reference's settled bed."""
    _, tmp, _, _ = case
    results = tmp / name
    shutil.copytree(tmp / "reference" / ".beds", results / ".beds")
    return results


def _wait_for(path, process, timeout=300.0):
    t0 = time.monotonic()
    while not path.exists():
        assert process.poll() is None, f"the pass ended before {path.name} appeared"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.002)


def _assert_same_arrays(ds, reference):
    assert set(ds.data_vars) == set(reference.data_vars)
    differ = [k for k in reference.variables
              if not np.array_equal(ds[k].values, reference[k].values, equal_nan=True)]
    assert not differ, f"arrays differ from the uninterrupted pass: {differ}"


@pytest.mark.parametrize("threads", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_a_killed_pass_resumes_bit_identical(case, threads):
    config, _, spec, reference = case
    results = _results(case, f"killed{threads}")
    process = _simulate(config, results, threads, "0")
    _wait_for(checkpoint_path(spec, results), process)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert not run_path(spec, results).exists()
    assert _simulate(config, results, threads, "0").wait(timeout=600) == 0
    ds = _load(run_path(spec, results))
    assert ds.attrs["resumes"] == 1
    _assert_same_arrays(ds, reference)
    assert not checkpoint_path(spec, results).exists()
    assert not progress_path(spec, results).exists()


@pytest.mark.slow
def test_sigterm_writes_a_checkpoint_and_ends_the_process(case):
    """With checkpoints on the clock far apart, SIGTERM alone makes one; the process then
    ends as SIGTERM ends it; the rerun resumes from it."""
    config, _, spec, reference = case
    results = _results(case, "terminated")
    process = _simulate(config, results, 2, "1e9")
    _wait_for(progress_path(spec, results), process)  # the pass is under way
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=120) == -signal.SIGTERM
    assert checkpoint_path(spec, results).exists()
    assert _simulate(config, results, 2, "1e9").wait(timeout=600) == 0
    ds = _load(run_path(spec, results))
    assert ds.attrs["resumes"] == 1
    _assert_same_arrays(ds, reference)


@pytest.mark.slow
def test_killed_before_the_first_checkpoint_starts_over(case):
    config, _, spec, reference = case
    results = _results(case, "early")
    process = _simulate(config, results, 2, "1e9")
    _wait_for(progress_path(spec, results), process)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert not checkpoint_path(spec, results).exists()
    assert _simulate(config, results, 2, "1e9").wait(timeout=600) == 0
    ds = _load(run_path(spec, results))
    assert ds.attrs["resumes"] == 0
    _assert_same_arrays(ds, reference)


def _refused(case, name, write_checkpoint, caplog):
    config, _, spec, reference = case
    results = _results(case, name)
    path = checkpoint_path(spec, results)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_checkpoint(path)
    with caplog.at_level(logging.WARNING, logger="soilbin.checkpoint"):
        _, ds = execute_run(spec, results, config.parent)
    assert ds.attrs["resumes"] == 0
    _assert_same_arrays(ds, reference)
    return caplog.text


def test_a_corrupt_checkpoint_is_refused(case, caplog):
    text = _refused(case, "corrupt", lambda p: p.write_bytes(b"PK\x03\x04 not a checkpoint"),
                    caplog)
    assert "refused" in text and "starts over" in text


def test_a_foreign_checkpoint_is_refused(case, caplog):
    """A checkpoint of another run (the slow speed) put where this run's belongs."""
    config, tmp, spec, _ = case
    other = resolve_run(load_experiments(config), "tiny", "medium", 1.0, "cohesion",
                        {"base.recording.frames.interval": 0.02})
    donor = _results(case, "donor")
    process = subprocess.Popen(
        [sys.executable, "-m", "soilbin.workflow.cli", "simulate", "--config", str(config),
         "--preset", "tiny", "--tool", "medium", "--speed", "1", "--model", "cohesion",
         "--results", str(donor), "--set", FRAMES, "--checkpoint-every", "0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(checkpoint_path(other, donor), process)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    foreign = checkpoint_path(other, donor)
    text = _refused(case, "foreign", lambda p: shutil.copy(foreign, p), caplog)
    assert "belongs to run" in text
