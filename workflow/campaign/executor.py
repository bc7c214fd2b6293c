"""A campaign: the matrix of runs of one preset, their states, and their parallel execution.

A run is *done* when its netCDF is complete and stamped with its id (:func:`.storage.
is_complete`); *failed* when a failure record with its id exists (``<run>.failed.json``:
reason, traceback, wall time, beside the run's log ``<run>.log``); *pending* otherwise. Running
a campaign executes the pending and failed runs, never touches the done ones, and ends by
writing the campaign dataset (:mod:`.dataset`).

Execution is joblib: ``loky`` worker processes on one machine, or a Dask cluster through
joblib's Dask backend (``scheduler`` = the scheduler's address). Every worker sets its Numba
thread count explicitly (``threads``), because loky caps it from the job count and Dask does
not cap it at all. Results do not depend on the worker count: each run is a deterministic
function of its parameters (the engine is bitwise reproducible for any thread count), and the
settled beds are built in a first phase before any pass reads them.
"""
import hashlib
import json
import logging
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numba
from joblib import Parallel, delayed, parallel_config

from soilbin.engine import SimulationDiverged

from ..scenario.bed import bed_key, settled_bed
from .config import REPLICATES_KEY, Experiments, RunSpec, replicate_specs, resolve_run
from .run import bed_cache, execute_run, label, progress_path, run_id, run_path
from .storage import is_complete, write_text_atomic

DONE, FAILED, PENDING = "done", "failed", "pending"


def campaign_specs(exp: Experiments, preset: str, where="experiments.yaml",
                   overrides=None) -> list[RunSpec]:
    """The runs of the campaign matrix (tool x speed x model, each on its ``base.replicates``
    beds: :func:`.config.replicate_specs`), in the file's order; ``overrides`` (key path ->
    value) makes a variant of every run (see :func:`variant_name`)."""
    c = exp.campaign
    return [r for tool in c.tools for speed in c.speeds for model in c.models
            for r in replicate_specs(resolve_run(exp, preset, tool, speed, model, overrides,
                                                 where=where))]


def variant_name(overrides) -> str:
    """The name of the campaign variant with ``overrides`` ('' for none): ``variant-<hash>``."""
    overrides = {k: v for k, v in (overrides or {}).items() if k != REPLICATES_KEY}
    if not overrides:  # more or fewer replicate beds: the same campaign, its runs shared
        return ""
    text = json.dumps(overrides, sort_keys=True, default=str)
    return "variant-" + hashlib.sha256(text.encode()).hexdigest()[:10]


def failure_path(spec, results) -> Path:
    return run_path(spec, results).with_suffix(".failed.json")


def log_path(spec, results) -> Path:
    return run_path(spec, results).with_suffix(".log")


def run_state(spec, results) -> str:
    """``done``, ``failed`` or ``pending`` (see the module docstring)."""
    rid = run_id(spec)
    if is_complete(run_path(spec, results), rid):
        return DONE
    record = failure_path(spec, results)
    try:
        if json.loads(record.read_text()).get("run_id") == rid:
            return FAILED
    except (OSError, ValueError):
        pass
    return PENDING


def failure_reason(spec, results) -> str:
    try:
        return json.loads(failure_path(spec, results).read_text())["reason"]
    except (OSError, ValueError, KeyError):
        return ""


@dataclass(frozen=True)
class Outcome:
    """What became of one run: ``status`` done or failed, with the reason of a failure."""

    label: str
    run_id: str
    status: str
    reason: str
    wall_time: float  # s
    path: str


def _set_threads(threads):
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))


def settle_worker(spec_data: dict, results: str, threads: int) -> str:
    """Phase 1: build (or find) the settled bed of a run; returns '' or the error text."""
    _set_threads(threads)
    spec = RunSpec.model_validate(spec_data)
    try:
        settled_bed(spec.base, bed_cache(results))
    except Exception as e:  # noqa: BLE001 - the run that needs this bed reports it
        return f"{type(e).__name__}: {e}"
    return ""


def run_worker(spec_data: dict, results: str, config_dir: str, threads: int) -> Outcome:
    """Phase 2: execute one run, with its log file; a failure becomes a record, not a raise."""
    _set_threads(threads)
    spec = RunSpec.model_validate(spec_data)
    rid = run_id(spec)
    path = run_path(spec, results)
    path.parent.mkdir(parents=True, exist_ok=True)
    logger = logging.getLogger(f"soilbin.run.{rid}")
    logger.setLevel(logging.INFO)
    logger.propagate = False
    handler = logging.FileHandler(log_path(spec, results), mode="w")
    handler.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
    logger.addHandler(handler)
    checkpoints = logging.getLogger("soilbin.checkpoint")  # resumed or refused: in the log too
    checkpoints.setLevel(logging.INFO)
    checkpoints.addHandler(handler)
    t0 = time.perf_counter()
    try:
        logger.info("run %s (%s), id %s, %d threads, pid %d", label(spec), spec.preset, rid,
                    threads, os.getpid())
        _, ds = execute_run(spec, results, config_dir)
        a = ds.attrs
        logger.info("draught %.3f +- %.3f N (n = %d), %d steps, dt %.4g s, wall %.1f s",
                    a["draught_mean"], a["draught_std"], a["draught_n"], a["steps"], a["dt"],
                    a["run_wall_time"])
        failure_path(spec, results).unlink(missing_ok=True)
        return Outcome(label(spec), rid, DONE, "", time.perf_counter() - t0, str(path))
    except Exception as e:  # noqa: BLE001 - recorded, and the campaign goes on
        reason = _reason(e)
        tb = traceback.format_exc()
        logger.error("failed: %s\n%s", reason, tb)
        wall = time.perf_counter() - t0
        record = dict(run_id=rid, run=label(spec), preset=spec.preset, reason=reason,
                      traceback=tb, wall_time=wall, log=str(log_path(spec, results)))
        write_text_atomic(failure_path(spec, results), json.dumps(record, indent=1))
        return Outcome(label(spec), rid, FAILED, reason, wall, str(path))
    finally:
        logger.removeHandler(handler)
        checkpoints.removeHandler(handler)
        handler.close()


def _reason(exc) -> str:
    """One line saying why a run failed; numerical blow-ups are called divergence."""
    text = f"{exc}".strip().splitlines()[0] if f"{exc}".strip() else type(exc).__name__
    if isinstance(exc, SimulationDiverged) or "lost active contacts" in text:
        return f"diverged: {text} (the time step is too large for the motion)"
    if text.startswith("diverged"):
        return text
    return f"{type(exc).__name__}: {text}"


# From this bed size on, one run at a time on all cores beats one run per core: two runs'
# contact lists no longer fit the shared cache together (benchmarks/engine_throughput.py beds
# under the cohesive law, timed both ways on 2 cores: the paper's 20,000 clumps on the far side
# of the crossover, 10,000 on the near side).
SHARED_CACHE_CLUMPS = 15_000


def local_jobs(specs, cores):
    """Parallel runs on this machine when none are asked for: one per core, or one at a time
    (on all cores) when a bed has SHARED_CACHE_CLUMPS clumps or more."""
    largest = max(s.base.particles.scaled()[0] for s in specs)
    return 1 if largest >= SHARED_CACHE_CLUMPS else cores


def execute_campaign(specs, results="results", config_dir=".", jobs=1, threads=None,
                     scheduler=None, on_outcome=None, on_phase=None) -> list[Outcome]:
    """Run every spec that is not done; returns the outcomes of the runs it executed.

    ``jobs`` worker processes (loky; None: :func:`local_jobs`) with ``threads`` Numba threads
    each (default: the cores shared out), or the Dask cluster at ``scheduler`` (``jobs`` then
    caps the tasks in flight, -1 for all workers). ``on_phase(name, n[, records])`` announces
    a phase of ``n`` tasks (the runs' phase with the paths of their live progress records),
    ``on_outcome(outcome_or_None)`` reports each finished task (None for a settled bed).
    """
    results = str(results)
    # slowest runs first (their step count goes as 1 / speed): the last task to start is a
    # short one, so the workers finish together
    todo = sorted((s for s in specs if run_state(s, results) != DONE), key=lambda s: s.speed)
    if not todo:
        return []
    beds = {}
    for s in todo:
        beds.setdefault(bed_key(s.base), s)
    cores = os.cpu_count() or 1
    if jobs is None:
        jobs = local_jobs(todo, cores)
    settle_jobs = max(1, min(jobs, len(beds))) if jobs > 0 else jobs
    if threads is None:
        # the cores shared out, in each phase (a campaign with one bed settles it on all)
        settle_threads = max(1, cores // settle_jobs) if scheduler is None and jobs > 0 else 1
        threads = max(1, cores // max(1, jobs)) if scheduler is None else 1
    else:
        settle_threads = threads
    with _backend(settle_jobs, settle_threads, scheduler) as parallel:
        if on_phase:
            on_phase("settling beds", len(beds))
        for _ in parallel(delayed(settle_worker)(s.model_dump(mode="json"), results,
                                                 settle_threads) for s in beds.values()):
            if on_outcome:
                on_outcome(None)
    with _backend(jobs, threads, scheduler) as parallel:
        if on_phase:
            on_phase("runs", len(todo), [progress_path(s, results) for s in todo])
        outcomes = []
        for outcome in parallel(delayed(run_worker)(s.model_dump(mode="json"), results,
                                                    str(config_dir), threads) for s in todo):
            outcomes.append(outcome)
            if on_outcome:
                on_outcome(outcome)
    return outcomes


class _backend:
    """A joblib ``Parallel`` (unordered generator) on loky or on a Dask cluster."""

    def __init__(self, jobs, threads, scheduler):
        self.jobs, self.threads, self.scheduler = jobs, threads, scheduler
        self.client = None
        self.config = None

    def __enter__(self):
        if self.scheduler is None:
            self.config = parallel_config(backend="loky", n_jobs=self.jobs,
                                          inner_max_num_threads=self.threads)
        else:
            from dask.distributed import Client  # optional: the cluster extra

            self.client = Client(self.scheduler)
            self.config = parallel_config(backend="dask", n_jobs=self.jobs or -1,
                                          wait_for_workers_timeout=60)
        self.config.__enter__()
        return Parallel(return_as="generator_unordered")

    def __exit__(self, *exc):
        self.config.__exit__(*exc)
        if self.client is not None:
            self.client.close()
        return False
