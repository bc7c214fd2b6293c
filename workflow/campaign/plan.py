"""What a campaign would do, and how long it would take, without running it (``--dry-run``).

For every run: its state (done runs are skipped, failed and pending ones run), its bed (cached
or to settle), its time step (the bed's P-wave step from the clumps as they are generated,
the same as after settling), its steps (the travel over speed, in whole sampling intervals)
and its sphere-steps. The wall time is estimated from the core-seconds per sphere-step of
earlier runs on this machine (the run files under the results folder with this CPU model and
their thread count; the median), or from :data:`DEFAULT_CORE_SECONDS` when there are none,
spread over the cores the campaign uses, plus each run's fixed cost (loading its bed, writing
its file; the median of the earlier runs). A bed to settle costs its settling steps at the
same rate: the median steps of the cached beds of as many clumps, or the settling step cap
when there is none (an upper bound, and the plan says so).
"""
import json
import math
import os
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr
from soilbin.engine import Simulation

from ..scenario.bed import bed_key, bed_path, build_loose_bed
from ..scenario.tool_pass import pass_travel, tool_geometry
from .executor import DONE, label, local_jobs, run_state
from .run import bed_cache
from .storage import cpu_model

# core-seconds per sphere-step when no earlier run on this machine says otherwise: an
# uninterrupted paper pass on the development host (medium sweep, 2 m/s, cohesive model, 2
# threads, a busy host: 5,781 steps of 59,930 spheres in 140 s)
DEFAULT_CORE_SECONDS = 2 * 140.0 / (5781 * 59930)
DEFAULT_OVERHEAD = 2.0  # s per run: loading the bed, writing the run file


@dataclass
class RunPlan:
    label: str
    replicate: int
    state: str
    bed_key: str
    bed_cached: bool
    dt: float = math.nan  # s
    steps: int = 0
    spheres: int = 0

    @property
    def sphere_steps(self):
        return self.steps * self.spheres


@dataclass
class Rates:
    """Costs measured on this machine: core-seconds per sphere-step, seconds per run outside
    the pass, settling steps by clump count; ``runs``: how many run files they come from."""

    core_seconds: float = DEFAULT_CORE_SECONDS
    overhead: float = DEFAULT_OVERHEAD
    settle_steps: dict = field(default_factory=dict)
    runs: int = 0


def measured_rates(results) -> Rates:
    """The :class:`Rates` of the finished runs and cached beds under ``results``."""
    cpu, costs, overheads = cpu_model(), [], []
    for path in Path(results).glob("*/*/runs/*.nc"):
        try:
            with xr.open_dataset(path, engine="netcdf4") as ds:
                a = ds.attrs
                if a.get("cpu_model") != cpu or "threads" not in a or not a.get("steps"):
                    continue
                costs.append(float(a["wall_time"]) * int(a["threads"])
                             / (int(a["steps"]) * int(a["n_spheres"])))
                overheads.append(float(a["run_wall_time"]) - float(a["wall_time"]))
        except (OSError, ValueError, KeyError):
            continue
    settle = {}
    for path in bed_cache(results).glob("bed-*.npz"):
        try:
            with np.load(path) as data:
                info = json.loads(str(data["meta.info"]))
            settle.setdefault(int(info["n_clumps"]), []).append(int(info["steps"]))
        except (OSError, ValueError, KeyError):
            continue
    rates = Rates(settle_steps={n: statistics.median(v) for n, v in settle.items()},
                  runs=len(costs))
    if costs:
        rates.core_seconds = statistics.median(costs)
        rates.overhead = max(0.0, statistics.median(overheads))
    return rates


def plan_runs(specs, results, config_dir=".") -> list[RunPlan]:
    """The :class:`RunPlan` of every spec (time steps from the generated clumps, one bed per
    bed key)."""
    beds, plans = {}, []
    for s in specs:
        key = bed_key(s.base)
        state = run_state(s, results)
        plan = RunPlan(label(s), s.replicate, state, key,
                       bed_path(bed_cache(results), key).exists())
        if key not in beds:
            scene = build_loose_bed(s.base)
            beds[key] = (Simulation(scene, timestep_factor=s.base.timestep_factor).dt,
                         scene.n_spheres)
        dt, spheres = beds[key]
        vertices, _ = tool_geometry(s.tool, config_dir)
        per_sample = max(1, int(round(s.base.recording.sample_interval / dt)))
        samples = math.ceil(pass_travel(vertices, s.base) / (s.speed * dt * per_sample))
        plan.dt, plan.steps, plan.spheres = dt, samples * per_sample + 1, spheres
        plans.append(plan)
    return plans


def estimate(plans, specs, rates, jobs=None, threads=None, cores=None):
    """``(seconds, core_seconds, notes)``: the wall time and the core time of the runs to do
    (and their beds to settle) with ``jobs`` runs at a time on ``threads`` threads each (the
    executor's defaults when None) on this machine's ``cores``; the wall time is None for
    Dask workers (``jobs`` < 0), whose cores this machine does not know."""
    cores = cores or os.cpu_count() or 1
    todo = [(p, s) for p, s in zip(plans, specs) if p.state != DONE]
    if not todo:
        return 0.0, 0.0, []
    notes = []
    work = sum(p.sphere_steps for p, _ in todo) * rates.core_seconds
    settle, seen = 0.0, set()
    for p, s in todo:
        if p.bed_cached or p.bed_key in seen:
            continue
        seen.add(p.bed_key)
        clumps = s.base.particles.scaled()[0]
        steps = rates.settle_steps.get(clumps)
        if steps is None:
            steps = s.base.settling.max_steps
            notes.append(f"bed-{p.bed_key}: settling steps unknown (no cached bed of {clumps} "
                         f"clumps): the step cap {steps} counted, an upper bound")
        settle += steps * p.spheres * rates.core_seconds
    if not rates.runs:
        notes.append(f"no earlier run on this machine: {rates.core_seconds:.3g} core-s per "
                     "sphere-step assumed")
    if jobs is not None and jobs < 0:
        notes.append("on Dask workers: the wall time is the core time over their cores, at "
                     "the rate of this machine")
        return None, work + settle, notes
    if jobs is None:
        jobs = local_jobs([s for _, s in todo], cores)
    per_run = threads or max(1, cores // jobs)  # the executor's share, as it gives it
    used = min(cores, min(jobs, len(todo)) * per_run)
    seconds = (work + settle) / used + rates.overhead * math.ceil(len(todo) / jobs)
    return seconds, work + settle, notes
