"""Run results as netCDF (CF-style attributes), written atomically.

A run file holds the force series on the time and travel axes, the profiles, and as
attributes every scalar, the full parameters as JSON, the run id and the provenance. A file
counts as a finished run only when it carries ``run_complete = 1`` and the expected run id.
"""
import csv
import functools
import json
import os
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

import numba
import numpy as np
import xarray as xr

from soilbin.engine import ENGINE_VERSION, threading_layer
from soilbin.engine.jit import FASTMATH

# the CF attributes (units, long_name) of a run file's variables and coordinates; rows whose
# long_name starts with "(attribute)" give the units of a scalar attribute of the file
_VARIABLES_CSV = Path(__file__).with_name("run_variables.csv")


def _read_variables(path=_VARIABLES_CSV):
    """``{name: {"units": ..., "long_name": ...}}`` of the run variables (empty values left out)."""
    with open(path, newline="") as fh:
        return {row.pop("name"): {k: v for k, v in row.items() if v}
                for row in csv.DictReader(fh)}


VARIABLES = _read_variables()


RUN_FORMAT = 6  # of the run files: what they record; a file of another format is not done
FRAME_ENCODING = dict(zlib=True, complevel=4, shuffle=True)  # the frames: compressed


PROJECT = Path(__file__).resolve().parents[2]  # the folder that holds engine/ and workflow/


def git_revision(root=PROJECT):
    """The project's short revision, ``+dirty`` when tracked files differ from it; "unknown"
    unless ``root`` is the top of a git work tree (an install inside some other repository,
    a virtual environment in the user's project, must not be stamped with that one's)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=5).stdout.strip()

    try:
        top = git("rev-parse", "--show-toplevel")
        if not top or Path(top).resolve() != Path(root).resolve():
            return "unknown"
        revision = git("rev-parse", "--short", "HEAD") or "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return f"{revision}+dirty" if dirty else revision
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def dependency_versions():
    """``{distribution: version}`` of every requirement of soilbin that is installed."""
    try:
        requirements = metadata.requires("soilbin") or []
    except metadata.PackageNotFoundError:
        return {}
    versions = {}
    for req in requirements:
        if "extra ==" in req:
            continue
        name = re.split(r"[ ;<>=!~\[]", req, maxsplit=1)[0]
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


@functools.lru_cache(maxsize=1)
def _static_provenance():
    try:
        version = metadata.version("soilbin")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return dict(soilbin_version=version, engine_version=ENGINE_VERSION,
                git_revision=git_revision(), numba_version=numba.__version__,
                numpy_version=np.__version__, xarray_version=xr.__version__,
                python_version=platform.python_version(),
                dependencies=json.dumps(dependency_versions(), sort_keys=True),
                cpu_model=cpu_model(),
                engine_math=f"fastmath {' '.join(sorted(FASTMATH))}" if FASTMATH else "strict IEEE")


def provenance():
    """Library versions, the project's revision (with a dirty flag), the CPU, the engine's
    floating-point mode (attributes of every file: results agree to the bit only between runs
    of the same mode and CPU kind) and the threading layer with the TBB library that ran the
    parallel loops."""
    return dict(_static_provenance(), **threading_layer.report())


def pass_dataset(result, params: dict, run_id: str, extra_attrs=None):
    """The xarray Dataset of one run."""
    r = result
    ds = xr.Dataset(
        dict(
            draught=("sample", r.draught), lateral_force=("sample", r.force[:, 1]),
            vertical_force=("sample", r.force[:, 2]),
            **{f"tool_torque_{a}": ("sample", r.torque[:, i]) for i, a in enumerate("xyz")},
            tool_vertices=(("tool_vertex", "xyz"), r.tool_vertices),
            tool_triangles=(("tool_triangle", "corner"), r.tool_triangles.astype(np.int32)),
            tool_origin_start=("xyz", r.tool_origin_start),
            tool_origin_end=("xyz", r.tool_origin_end),
            **{k: ("sample", v) for k, v in r.energy.items()},
            **{f"{kind}_overlap_p95": ("sample", v) for kind, v in r.overlap_p95.items()},
            bonds_broken=("sample", r.bonds_broken),
            steady=("sample", r.steady.astype(np.int8)),
            profile_before=(("section", "y"), r.profile_before),
            profile_after=(("section", "y"), r.profile_after),
            **{f"particle_{k}": ("particle", np.asarray(v, np.float32))
               for k, v in r.particles.items()},
        ),
        coords=dict(time=("sample", r.time), travel=("sample", r.travel),
                    section_x=("section", r.sections_x), profile_y=("y", r.profile_y)),
    )
    for name, (dims, values) in (r.frames or {}).items():
        ds[name] = (dims, values)
        ds[name].encoding.update(FRAME_ENCODING)
    for name in list(ds.data_vars) + list(ds.coords):
        ds[name].attrs.update(VARIABLES.get(name, {}))
    attrs = {k: (float(v) if isinstance(v, (float, np.floating)) else v)
             for k, v in r.scalars.items()}
    attrs.update(extra_attrs or {})
    attrs.update(provenance())
    attrs.update(parameters=json.dumps(params, sort_keys=True), run_id=run_id, run_complete=1,
                 run_format=RUN_FORMAT, Conventions="CF-1.8")
    ds.attrs.update({k: (int(v) if isinstance(v, (bool, np.bool_)) else v)
                     for k, v in attrs.items()})
    return ds


def replace_atomic(path, write):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_atomic(ds, path):
    """Write the dataset ``ds`` to ``path`` through a temporary file and a rename."""
    replace_atomic(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))


def write_text_atomic(path, text):
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    replace_atomic(path, lambda tmp: tmp.write_text(text))


def is_complete(path, run_id):
    """Whether ``path`` is a finished run with id ``run_id`` in the current
    :data:`RUN_FORMAT` (a truncated file is not)."""
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            a = ds.attrs
            return (int(a.get("run_complete", 0)) == 1 and a.get("run_id") == run_id
                    and a.get("run_format") == RUN_FORMAT)
    except (OSError, ValueError, RuntimeError, KeyError):
        return False
