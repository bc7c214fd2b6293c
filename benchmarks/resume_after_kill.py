"""A campaign killed with SIGKILL mid-pass and run again: the work lost, and whether the run
file is the uninterrupted one.

Runs a one-run campaign (``soilbin run``, default paper preset, medium sweep, ``--speed``
(default 0.5 m/s, the longest pass), cohesive model), kills the whole process group once the
pass is past ``--after`` of its travel and its last checkpoint is ``--age`` seconds old,
reruns the command, and compares every array of
the resumed run file with an uninterrupted ``soilbin simulate`` of the same condition on the
same bed (recording frames, so that their cost is measured too: the per-frame size in the
run file, the time to record one, and the VTK export per frame). Appends a record to
``results/resume.jsonl``.

    python benchmarks/resume_after_kill.py --out /tmp/resume
"""
import argparse
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

from results_log import record
from soilbin.engine.snapshot import load_scene
from soilbin.workflow.campaign.config import Frames
from soilbin.workflow.interop.vtk_export import export_vtk
from soilbin.workflow.scenario.frames import FrameRecorder

ROOT = Path(__file__).resolve().parents[1]


def wait_for_kill_point(process, runs, after, age):
    """The progress record and the checkpoint's sample count once the pass qualifies."""
    while True:
        time.sleep(1.0)
        if process.poll() is not None:
            sys.exit(f"the run ended (status {process.returncode}) before the kill point")
        ck, pr = glob.glob(f"{runs}/*.checkpoint.npz"), glob.glob(f"{runs}/*.progress.json")
        if not (ck and pr):
            continue
        try:
            progress = json.loads(Path(pr[0]).read_text())
        except ValueError:
            continue
        old = time.time() - os.path.getmtime(ck[0])
        if progress["fraction"] > after and age <= old < age + 10:
            with np.load(ck[0]) as data:
                return progress, len(data["meta.state.series.time"]), old


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="scratch folder")
    p.add_argument("--preset", default="paper")
    p.add_argument("--after", type=float, default=0.3, help="fraction of the travel done")
    p.add_argument("--age", type=float, default=25.0, help="s since the last checkpoint")
    p.add_argument("--frame-interval", type=float, default=0.05, help="s between frames")
    p.add_argument("--speed", default="0.5", help="m/s")
    p.add_argument("--beds", default=None, help="a bed cache (results/.beds) to start from")
    a = p.parse_args()
    out = Path(a.out)
    results, reference = out / "results", out / "reference"
    if a.beds:
        shutil.copytree(a.beds, results / ".beds", dirs_exist_ok=True)
    condition = ["--preset", a.preset, "--config", str(ROOT / "experiments.yaml")]
    run = ["soilbin", "run", *condition, "--tools", "medium", "--speeds", a.speed, "--models",
           "cohesion", "--results", str(results), "--no-report"]
    runs = results / "paper" / a.preset / "runs"
    t0 = time.time()
    process = subprocess.Popen(run, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    progress, saved, age = wait_for_kill_point(process, runs, a.after, a.age)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    killed_at = time.time() - t0
    t1 = time.time()
    assert subprocess.run(run, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    rerun = time.time() - t1
    shutil.copytree(results / ".beds", reference / ".beds", dirs_exist_ok=True)
    subprocess.run(["soilbin", "simulate", *condition, "--tool", "medium", "--speed", a.speed,
                    "--model", "cohesion", "--results", str(reference), "--set",
                    f"recording.frames.interval={a.frame_interval}"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed_file = next(runs.glob("*.nc"))
    reference_file = next((reference / "paper" / a.preset / "runs").glob("*.nc"))
    with xr.open_dataset(resumed_file) as r, xr.open_dataset(reference_file) as u:
        differ = [k for k in r.variables if k in u.variables
                  and not np.array_equal(r[k].values, u[k].values, equal_nan=True)]
        n, wall, frames = r.sizes["sample"], float(r.attrs["wall_time"]), u.sizes["frame"]
        resumes, clumps = int(r.attrs["resumes"]), int(u.attrs["n_clumps"])
        per_frame_steps = round(a.frame_interval / 0.005) * int(u.attrs["steps_per_sample"])
        steps_per_second = int(u.attrs["steps"]) / float(u.attrs["wall_time"])
    lost = progress["fraction"] * n - saved
    scene, _ = load_scene(next((results / ".beds").glob("bed-*.npz")))
    recorder = FrameRecorder(scene, Frames(interval=1.0), 1.0)
    t2 = time.perf_counter()
    for _ in range(20):
        recorder.record(scene, 0.0)
    record_ms = (time.perf_counter() - t2) / 20 * 1e3
    t2 = time.perf_counter()
    vtk = export_vtk(reference_file, out / "vtk")
    export = (time.perf_counter() - t2) / frames
    vtu = np.mean([f.stat().st_size for f in vtk.glob("particles_*.vtu")])
    record("resume", dict(
        preset=a.preset, speed=float(a.speed), clumps=clumps, killed_at_s=round(killed_at, 1),
        fraction_at_kill=round(progress["fraction"], 4), checkpoint_age_s=round(age, 1),
        samples=n, samples_in_checkpoint=saved, lost_samples=round(lost, 1),
        lost_pass_wall_s=round(lost / n * wall, 1), rerun_wall_s=round(rerun, 1),
        resumes=resumes, arrays_differing_from_uninterrupted=differ,
        frames=frames, frame_bytes_in_run_file=int((reference_file.stat().st_size
                                                    - resumed_file.stat().st_size) / frames),
        frame_record_ms=round(record_ms, 2), steps_between_frames=per_frame_steps,
        seconds_of_steps_between_frames=round(per_frame_steps / steps_per_second, 2),
        vtk_export_s_per_frame=round(export, 3), vtu_bytes_per_frame=int(vtu),
        host_load=os.getloadavg()[0]))


if __name__ == "__main__":
    main()
