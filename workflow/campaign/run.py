"""One run of a campaign: its identity, its execution, its file."""
import hashlib
import json
import time
from pathlib import Path

import numba

from soilbin.engine import ENGINE_VERSION

from ..scenario import CODE_DIGEST as SCENARIO_DIGEST
from ..scenario.bed import BedInfo, settled_bed
from ..scenario.tool_pass import run_pass, tool_geometry
from .checkpoint import Checkpoint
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


def label(spec) -> str:
    return f"{spec.tool_name} {spec.speed:g} m/s {spec.model_name}"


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
    rid = run_id(spec)
    checkpoint = (None if checkpoint_every is None
                  else Checkpoint(checkpoint_path(spec, results), rid, checkpoint_every))
    resumed = checkpoint.load() if checkpoint is not None else None
    if resumed is not None:  # its bed is in the checkpoint: none is settled or loaded
        scene, bed = None, BedInfo(**json.loads(str(resumed[1]["bed_info"])))
    else:
        scene, bed = settled_bed(spec.base, bed_cache(results), on_settle)
    if checkpoint is not None:
        checkpoint.keep["bed_info"] = json.dumps(vars(bed))
        checkpoint.watch()
    vertices, triangles = tool_geometry(spec.tool, config_dir)
    record = RunProgress(progress_path(spec, results), label(spec))

    def progress(fraction, steps):
        record(fraction, steps)
        if on_pass is not None:
            on_pass(fraction, steps)

    try:
        result = run_pass(scene, spec.base, spec.model, vertices, triangles, spec.speed,
                          progress, checkpoint, resumed)
        attrs = dict(bed.as_attrs(), tool=spec.tool_name, model=spec.model_name,
                     speed=spec.speed, preset=spec.preset, campaign=spec.campaign,
                     seed=spec.base.seed, threads=numba.get_num_threads(),
                     run_wall_time=time.perf_counter() - t0)
        ds = pass_dataset(result, spec.model_dump(mode="json"), rid, attrs)
        path = run_path(spec, results)
        write_atomic(ds, path)
        if checkpoint is not None:
            checkpoint.remove()
    finally:
        record.remove()
        if checkpoint is not None:
            checkpoint.release()  # a SIGTERM of the last sample ends the process now
    return path, ds
