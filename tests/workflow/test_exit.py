"""Every long-running verb exits promptly after its last line, whatever TBB the machine has.

Numba's TBB pool finalizes oneTBB as the interpreter exits; with a system oneTBB that Numba's
``tbbpool`` happened to bind to (Debian's ``libtbb12``, a dependency of Yade) that could spin
for good after a campaign (``engine/threading_layer.py``). Each verb runs here as a user runs
it, in a subprocess, on the tiny preset: ``run`` settles its bed in the main process and runs
two passes on two loky workers (the case that hung), then ``simulate``, ``study``,
``signatures`` and ``improve``. Marked slow (it starts several subprocesses): ``.ci/run`` runs it in
its slow step and again once Yade (and with it Debian's TBB) is installed.
"""
import json
import os
import selectors
import subprocess
import sys
import time

import pytest
import xarray as xr

from tiny import tiny_config

pytestmark = pytest.mark.slow

LINGER = 30.0  # s allowed between a verb's last output and its exit (the bound)
DEADLINE = 600.0  # s for a whole verb on the tiny preset, compilation included
STUDIES = {"bonds": dict(parameter="model.cohesion_scale", values=[0.5, 2.0], tools=["medium"],
                         speeds=[2.0], models=["cohesion"], preset="tiny")}


def run_verb(args, cwd):
    """Run ``soilbin ARGS``; returns (exit status or None if still alive at the deadline,
    seconds from the last output to the exit, the output as text)."""
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "soilbin.workflow.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    last, out = time.monotonic(), b""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() - start < DEADLINE:
            if sel.select(timeout=1.0):
                chunk = os.read(proc.stdout.fileno(), 1 << 16)
                if not chunk:  # the process closed its output: it is exiting
                    break
                out, last = out + chunk, time.monotonic()
    try:
        proc.wait(timeout=max(0.1, DEADLINE - (time.monotonic() - start)))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None, time.monotonic() - last, out.decode(errors="replace")
    return proc.returncode, time.monotonic() - last, out.decode(errors="replace")


def _check(verb, tmp, *args):
    status, lag, out = run_verb([verb, *args], tmp)
    tail = "\n".join(out.replace("\r", "\n").splitlines()[-5:])
    assert status is not None, f"soilbin {verb} still running {DEADLINE:g} s after start:\n{tail}"
    assert lag <= LINGER, f"soilbin {verb} exited {lag:.0f} s after its last output:\n{tail}"
    assert status == 0, f"soilbin {verb} exited {status}:\n{out}"
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny campaign made by ``soilbin run`` (checked for its exit): one bed, settled in the
    main process, and 8 runs (small and medium sweeps, 1 and 2 m/s, both soils: the fewest
    conditions ``diagnose`` takes) on two workers."""
    tmp = tmp_path_factory.mktemp("exit")
    config = tiny_config(tmp, studies=STUDIES, tools=["small", "medium"], speeds=[1.0, 2.0])
    common = ["--config", str(config), "--preset", "tiny", "--results", str(tmp / "res")]
    _check("run", tmp, *common, "--jobs", "2", "--threads", "1")
    return tmp, common


def test_run_settles_in_main_process_runs_on_two_workers_and_exits(tiny):
    tmp, _ = tiny
    runs = sorted((tmp / "res" / "paper" / "tiny" / "runs").glob("*.nc"))
    assert len(runs) == 8
    with xr.open_dataset(runs[0]) as ds:  # the provenance says what ran the loops
        assert ds.attrs["threading_layer"] in ("tbb", "omp", "workqueue")
        if ds.attrs["threading_layer"] == "tbb":
            assert ds.attrs["tbb_library"] and ds.attrs["tbb_version"]


def test_simulate_exits(tiny):
    tmp, common = tiny
    out = _check("simulate", tmp, *common, "--tool", "medium", "--speed", "0.5", "--model",
                 "friction")
    assert "draught" in out


def test_study_exits(tiny):
    tmp, common = tiny
    _check("study", tmp, "bonds", *common, "--jobs", "2", "--threads", "1")


def test_signatures_and_improve_exit(tiny):
    tmp, common = tiny
    measured = tmp / "measured.csv"
    _check("synth", tmp, *common, "--out", str(measured), "--effect", "scale", "--magnitude",
           "-0.3", "--seed", "4")
    execution = ["--jobs", "2", "--threads", "1"]
    _check("signatures", tmp, *common, "--mechanism", "contact_stiffness", *execution)
    result = tmp / "improve.json"
    _check("improve", tmp, *common, "--measured", str(measured), "--extension",
           "contact_stiffness", "--json", str(result), *execution)
    assert json.loads(result.read_text())["candidates"]
