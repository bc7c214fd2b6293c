"""One run of a campaign: its identity, its execution, its file."""
import hashlib
import json
import time
from pathlib import Path

import numba

from soilbin.engine import ENGINE_VERSION

from ..scenario import CODE_DIGEST as SCENARIO_DIGEST
from ..scenario.bed import settled_bed
from ..scenario.checkpoint import Checkpoint
from ..scenario.tool_pass import run_pass, tool_geometry
from .config import drop_none
from .live import RunProgress
from .storage import pass_dataset, write_atomic

RESULTS = Path("results")
CHECKPOINT_EVERY = 60.0  # s of wall time between two checkpoints of a pass


def physics_parameters(spec) -> dict:
    """The normalised parameters a run's result depends on (labels excluded, and the
    campaign's count of replicate beds: the run's own bed is its seed)."""
    d = drop_none(spec.model_dump(mode="json"))
    d["base"].pop("replicates", None)
    return {k: d[k] for k in ("tool", "model", "speed", "base")}


def run_id(spec) -> str:
    """Hash of the normalised physics parameters (an STL tool's with the digest of the file's
    bytes), the engine version and the digest of the scenario code."""
    text = json.dumps(dict(p=physics_parameters(spec), engine=ENGINE_VERSION,
                           scenario=SCENARIO_DIGEST[:12]), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_name(spec) -> str:
    return f"{spec.tool_name}_v{spec.speed:g}_{spec.model_name}_{run_id(spec)[:8]}"


def run_path(spec, results=RESULTS) -> Path:
    return Path(results) / spec.campaign / spec.preset / "runs" / f"{run_name(spec)}.nc"


def bed_cache(results=RESULTS) -> Path:
    return Path(results) / ".beds"


def checkpoint_path(spec, results=RESULTS) -> Path:
    """The checkpoint of a pass in progress, beside its run file."""
    return run_path(spec, results).with_suffix(".checkpoint.npz")


def progress_path(spec, results=RESULTS) -> Path:
    """The live progress record of a run in flight (:mod:`.live`), beside its run file."""
    return run_path(spec, results).with_suffix(".progress.json")


def execute_run(spec, results=RESULTS, config_dir=".", on_settle=None, on_pass=None,
                checkpoint_every=CHECKPOINT_EVERY):
    """Settle (or load) the bed, run the pass (resuming from its checkpoint, written every
    ``checkpoint_every`` s of wall time; None: none), write the netCDF; returns (path,
    dataset). ``on_pass(fraction, steps)`` follows the pass, beside its live progress
    record."""
    t0 = time.perf_counter()
    scene, bed = settled_bed(spec.base, bed_cache(results), on_settle)
    vertices, triangles = tool_geometry(spec.tool, config_dir)
    rid = run_id(spec)
    checkpoint = (None if checkpoint_every is None
                  else Checkpoint(checkpoint_path(spec, results), rid, checkpoint_every))
    record = RunProgress(progress_path(spec, results),
                         f"{spec.tool_name} {spec.speed:g} m/s {spec.model_name}")

    def progress(fraction, steps):
        record(fraction, steps)
        if on_pass is not None:
            on_pass(fraction, steps)

    try:
        result = run_pass(scene, spec.base, spec.model, vertices, triangles, spec.speed,
                          progress, checkpoint)
    finally:
        record.remove()
    attrs = dict(bed.as_attrs(), tool=spec.tool_name, model=spec.model_name, speed=spec.speed,
                 preset=spec.preset, campaign=spec.campaign, seed=spec.base.seed,
                 threads=numba.get_num_threads(), run_wall_time=time.perf_counter() - t0)
    ds = pass_dataset(result, spec.model_dump(mode="json"), rid, attrs)
    path = run_path(spec, results)
    write_atomic(ds, path)
    if checkpoint is not None:
        checkpoint.remove()
    return path, ds
