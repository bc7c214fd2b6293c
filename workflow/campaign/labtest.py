"""The virtual lab tests of a campaign (``soilbin labtest``): their specimens, identity,
execution and files.

A specimen is one test of one soil model on one settled bed: a triaxial test at one
confining stress (``shear``, :mod:`..scenario.triaxial`) or one heap (``repose``,
:mod:`..scenario.repose`), on the preset's base with the model's ``base_overrides`` (the
particles, contact law and parameters of the model's runs), in a bin of the test's
footprint, with the test's clump count, on the bed of seed ``base.seed + replicate``.

Its id hashes what its result depends on, as a run's does: the test and its settings, the
model's physics, the base's (the preset's recording, depth and replicate count aside), the
engine version and the scenario code; a specimen counts as done when its netCDF is complete
and stamped with that id. Files: ``results/<campaign>/<preset>/labtests/<test>/
<model>_<stress>Pa_r<replicate>_<id>.nc`` (``<model>_r<replicate>_<id>.nc`` for heaps); the
gathered dataset of a test and model (:func:`lab_dataset`) is ``labtests/<test>_<model>.nc``.
"""
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import xarray as xr
from joblib import Parallel, delayed

from soilbin.engine import ENGINE_VERSION

from ..scenario import CODE_DIGEST as SCENARIO_DIGEST
from ..scenario.bed import bed_key, settled_bed
from ..scenario.repose import run_repose
from ..scenario.triaxial import run_triaxial
from .config import BinSize, Experiments, drop_none, resolve_run
from .run import bed_cache
from .storage import provenance, write_atomic

LAB_FORMAT = 1  # of the specimen files: what they record; a file of another format is not done
SHEAR, REPOSE = "shear", "repose"
TESTS = (SHEAR, REPOSE)
# variables of the specimen files: (units, long_name)
VARIABLES = {
    "axial_strain": ("1", "axial strain (shortening over the consolidated height)"),
    "volumetric_strain": ("1", "volumetric strain (decrease of the cell's volume)"),
    "axial_stress": ("Pa", "axial stress sigma_1 on the top plane"),
    "floor_stress": ("Pa", "normal stress on the floor"),
    "lateral_stress": ("Pa", "mean normal stress sigma_3 on the four side planes"),
    "deviator": ("Pa", "deviator stress sigma_1 - sigma_3"),
    "bonds_broken": ("1", "bonds broken since the start of the test"),
    "surface_radius": ("m", "distance of a surface column from the heap's axis"),
    "surface_height": ("m", "height of a surface column of the heap"),
    "sector_angle": ("degree", "slope angle of the heap in one azimuthal sector"),
}


@dataclass(frozen=True)
class Specimen:
    """One lab test of one soil model on one bed (see the module docstring)."""

    test: str
    campaign: str
    preset: str
    model_name: str
    model: object  # config.SoilModel
    base: object  # config.Base of the specimen's bed
    settings: dict  # the test's settings its result depends on, damping included
    stress: float  # confining stress [Pa] of a triaxial test; 0 for a heap
    replicate: int


def lab_specimens(exp: Experiments, preset, test, models, where="experiments.yaml",
                  overrides=None):
    """The specimens of ``test`` for the soil ``models`` (names) at ``preset``: every
    confining stress x replicate of the shear test, every replicate heap; ``overrides`` (key
    path -> value) as for the runs (:func:`.config.resolve_run`)."""
    if test not in TESTS:
        raise ValueError(f"unknown lab test {test!r}; allowed: {', '.join(TESTS)}")
    lab = exp.labtests
    settings = getattr(lab, test)
    side = settings.size if test == SHEAR else 2.0 * settings.radius
    stresses = settings.confining_stresses if test == SHEAR else [0.0]
    keep = {"replicates", "confining_stresses", "count"}
    physics = dict(settings.model_dump(exclude=keep), damping=lab.damping)
    out = []
    for name in models:
        run = resolve_run(exp, preset, exp.campaign.tools[0], 1.0, name, overrides,
                          where=where)
        for k in range(settings.replicates):
            base = run.base.model_copy(update=dict(
                bin=BinSize(length=side, width=side, height=side), seed=run.base.seed + k,
                particles=run.base.particles.model_copy(update=dict(count=settings.count))))
            out += [Specimen(test, run.campaign, preset, name, run.model, base, physics,
                             float(s), k) for s in stresses]
    return out


def specimen_parameters(spec: Specimen) -> dict:
    """The normalised parameters a specimen's result depends on."""
    base = drop_none(spec.base.model_dump(mode="json"))
    for label in ("recording", "depth", "replicates"):
        base.pop(label)
    model = drop_none(spec.model.model_dump(mode="json"))
    for label in ("moisture_pct", "base_overrides"):  # a label, and applied to the base
        model.pop(label, None)
    return dict(test=spec.test, settings=spec.settings, stress=spec.stress, model=model,
                base=base)


def specimen_id(spec: Specimen) -> str:
    text = json.dumps(dict(p=specimen_parameters(spec), engine=ENGINE_VERSION,
                           scenario=SCENARIO_DIGEST[:12]), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def lab_folder(results, campaign, preset) -> Path:
    return Path(results) / campaign / preset / "labtests"


def specimen_path(spec: Specimen, results) -> Path:
    stress = f"_{spec.stress:g}Pa" if spec.test == SHEAR else ""
    name = f"{spec.model_name}{stress}_r{spec.replicate}_{specimen_id(spec)[:8]}.nc"
    return lab_folder(results, spec.campaign, spec.preset) / spec.test / name


def is_done(spec: Specimen, results) -> bool:
    """Whether the specimen's file is complete, in :data:`LAB_FORMAT`, with its id."""
    try:
        with xr.open_dataset(specimen_path(spec, results), engine="netcdf4") as ds:
            a = ds.attrs
            return (int(a.get("lab_complete", 0)) == 1 and a.get("lab_id") == specimen_id(spec)
                    and a.get("lab_format") == LAB_FORMAT)
    except (OSError, ValueError, RuntimeError, KeyError):
        return False


def _dataset(spec: Specimen, result) -> xr.Dataset:
    """The netCDF content of a specimen's result."""
    if spec.test == SHEAR:
        names = ("axial_strain", "volumetric_strain", "axial_stress", "floor_stress",
                 "lateral_stress", "bonds_broken")
        data = {k: ("sample", getattr(result, k)) for k in names}
        data["deviator"] = ("sample", result.deviator)
    else:
        data = dict(surface_radius=("column", result.radius),
                    surface_height=("column", result.height),
                    sector_angle=("sector", result.sector_deg))
    ds = xr.Dataset(data)
    ds = ds.assign_coords({dim: np.arange(size) for dim, size in ds.sizes.items()})
    for name, (units, long_name) in VARIABLES.items():
        if name in ds:
            ds[name].attrs.update(units=units, long_name=long_name)
    scalars = {k: int(v) if isinstance(v, (bool, np.bool_)) else v
               for k, v in result.scalars.items()}
    ds.attrs.update(scalars, **provenance(), test=spec.test, model=spec.model_name,
                    preset=spec.preset, campaign=spec.campaign, replicate=spec.replicate,
                    seed=spec.base.seed, lab_id=specimen_id(spec), lab_complete=1,
                    lab_format=LAB_FORMAT, Conventions="CF-1.8",
                    parameters=json.dumps(specimen_parameters(spec), sort_keys=True))
    return ds


def execute_specimen(spec: Specimen, results, progress=None) -> Path:
    """Settle (or load) the specimen's bed, run its test, write its file; returns the path."""
    scene, _ = settled_bed(spec.base, bed_cache(results))
    s, damping = spec.settings, spec.settings["damping"]
    if spec.test == SHEAR:
        result = run_triaxial(scene, spec.base, spec.model, spec.stress, s["strain_rate"],
                              s["axial_strain"], s["sample_strain"],
                              s["residual_from"] * s["axial_strain"], damping, progress)
    else:
        result = run_repose(scene, spec.base, spec.model, s["radius"], s["lift_speed"],
                            s["sectors"], damping, progress)
    path = specimen_path(spec, results)
    write_atomic(_dataset(spec, result), path)
    return path


def _worker(spec, results, threads, settle_only=False):
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    if settle_only:
        settled_bed(spec.base, bed_cache(results))
        return None
    return execute_specimen(spec, results)


def execute_specimens(specs, results, jobs=1, threads=None, progress=None):
    """Run the specimens that are not done: one after the other, or ``jobs`` at a time in
    worker processes of ``threads`` Numba threads each (their beds settled first, each once);
    returns how many ran. ``progress(spec, fraction)`` follows specimens run one at a time."""
    pending = [s for s in specs if not is_done(s, results)]
    if jobs <= 1:
        if threads is not None:
            numba.set_num_threads(int(threads))
        for spec in pending:
            execute_specimen(spec, results,
                             None if progress is None else lambda f, s=spec: progress(s, f))
        return len(pending)
    per_job = threads or max(1, numba.config.NUMBA_NUM_THREADS // jobs)
    beds = list({bed_key(s.base): s for s in pending}.values())
    for phase, todo in ((True, beds), (False, pending)):
        Parallel(n_jobs=jobs, backend="loky")(delayed(_worker)(s, str(results), per_job, phase)
                                              for s in todo)
    return len(pending)


def lab_dataset(specs, results) -> xr.Dataset:
    """The finished specimens of one test and model gathered on a ``specimen`` dimension
    (series padded with NaN to the longest), their attributes as variables."""
    parts = []
    for spec in specs:
        with xr.open_dataset(specimen_path(spec, results), engine="netcdf4") as ds:
            ds = ds.load()
        scalars = {k: v for k, v in ds.attrs.items() if isinstance(v, (int, float, np.number))
                   and k not in ("lab_complete", "lab_format")}
        parts.append(ds.assign(**{k: ((), v) for k, v in scalars.items()}))
    first = parts[0]
    keep = ("test", "model", "preset", "campaign", "engine_version", "git_revision")
    out = xr.concat([p.drop_attrs() for p in parts], dim="specimen", join="outer")
    for name, (units, long_name) in VARIABLES.items():
        if name in out:
            out[name].attrs.update(units=units, long_name=long_name)
    out.attrs.update({k: first.attrs[k] for k in keep if k in first.attrs},
                     lab_ids=" ".join(p.attrs["lab_id"] for p in parts))
    return out


def lab_dataset_path(results, campaign, preset, test, model) -> Path:
    return lab_folder(results, campaign, preset) / f"{test}_{model}.nc"
