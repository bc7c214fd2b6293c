"""What a results folder holds: campaigns and their variants with their runs' states and disk
use (``soilbin list``), and what no current configuration or code can reuse (``soilbin gc``).

A run file is *stale* when the current code gives its stored parameters another run id (it
was computed by another engine or scenario code) or it has another run format: no command
can ask for it again. Its sidecars (``.log``, ``.failed.json``, ``.checkpoint.npz``,
``.progress.json``) go with it, unless its id is the current one (another format only: they
belong to the current run); sidecars without a run file (a failed run, one in flight) are
kept, and so are the temporary files of live processes (those of dead ones go). Runs of the
current code are kept even when no configuration lists them (the points of a calibration,
say): running that command again reuses them. A settled bed is unused when no kept run file
was made on it and no run of the current configuration needs it.
"""
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import xarray as xr
from pydantic import ValidationError

from .config import RunSpec
from .executor import DONE, FAILED, PENDING, run_state
from .run import bed_cache, run_id, run_path
from .storage import RUN_FORMAT

SIDECARS = (".log", ".failed.json", ".checkpoint.npz", ".progress.json")


def sidecars(run_file):
    """The files that belong to the run file ``run_file`` (existing or not)."""
    return [run_file.with_suffix(suffix) for suffix in SIDECARS]


def size_of(paths):
    """Bytes of the existing files among ``paths``."""
    return sum(p.stat().st_size for p in paths if p.is_file())


@dataclass
class CampaignEntry:
    """One campaign file: its campaign, preset, variant and overrides, its runs' states and
    the bytes of the campaign file and of its runs with their sidecars."""

    path: Path
    campaign: str
    preset: str
    variant: str
    overrides: dict
    states: dict = field(default_factory=dict)
    bytes: int = 0
    error: str = ""  # why the file could not be read


def campaigns(results, specs_of):
    """The :class:`CampaignEntry` of every campaign file under ``results``; ``specs_of(
    campaign, preset, overrides)`` gives its runs under the current configuration (None when
    the configuration has no such campaign: the file's own record of states is used)."""
    out = []
    for path in sorted(Path(results).glob("*/*/campaign*.nc")):
        try:
            with xr.open_dataset(path, engine="netcdf4") as ds:
                attrs = dict(ds.attrs)
                recorded = [str(s).split(":")[0] for s in ds["replicate_status"].values.ravel()
                            ] if "replicate_status" in ds else []
        except (OSError, ValueError) as e:
            out.append(CampaignEntry(path, path.parent.parent.name, path.parent.name, "", {},
                                     error=f"unreadable: {e}"))
            continue
        campaign, preset = path.parent.parent.name, path.parent.name
        overrides = json.loads(attrs.get("overrides", "{}") or "{}")
        entry = CampaignEntry(path, campaign, preset, attrs.get("variant", ""), overrides)
        specs = specs_of(campaign, preset, overrides)
        if specs is None:
            states = recorded
            entry.bytes = path.stat().st_size
        else:
            states = [run_state(s, results) for s in specs]
            files = [run_path(s, results) for s in specs]
            entry.bytes = path.stat().st_size + size_of(files) + size_of(
                [f for r in files for f in sidecars(r)])
        for state in (DONE, FAILED, PENDING):
            entry.states[state] = sum(1 for s in states if s == state)
        out.append(entry)
    return out


def stale_runs(results):
    """``(stale, current)``: ``{run file: whether its sidecars go too}`` of the run files
    under ``results`` that the current code cannot reuse, and the ``{run file: bed key}`` of
    those it can."""
    stale, current = {}, {}
    for path in sorted(Path(results).glob("*/*/runs/*.nc")):
        try:
            with xr.open_dataset(path, engine="netcdf4") as ds:
                attrs = dict(ds.attrs)
            spec = RunSpec.model_validate(json.loads(attrs["parameters"]))
            same_id = attrs.get("run_id") == run_id(spec)
            fresh = same_id and attrs.get("run_format") == RUN_FORMAT
        except (OSError, ValueError, KeyError, ValidationError):
            same_id = fresh = False  # unreadable, or parameters the current schema rejects
        if fresh:
            current[path] = attrs.get("bed_key")
        else:
            stale[path] = not same_id
    return stale, current


def dead_temporaries(results):
    """Temporary files (``.<name>.<pid>.tmp``) under ``results`` whose process is gone."""
    out = []
    for path in Path(results).rglob(".*.tmp"):
        try:
            os.kill(int(path.name.rsplit(".", 2)[-2]), 0)
        except ProcessLookupError:
            out.append(path)
        except (ValueError, IndexError, PermissionError):
            continue
    return out


def unused_beds(results, needed_keys, current_runs):
    """The bed files under ``results`` that no run of ``current_runs`` ({file: bed key}) was
    made on and whose key is not in ``needed_keys``."""
    keep = set(needed_keys) | {k for k in current_runs.values() if k}
    return [p for p in sorted(bed_cache(results).glob("bed-*.npz"))
            if p.stem[len("bed-"):] not in keep]


def garbage(results, needed_keys):
    """``(files, bytes)``: the stale runs with their sidecars and the unused beds."""
    stale, current = stale_runs(results)
    files = [f for r, whole in stale.items() for f in [r, *(sidecars(r) if whole else [])]
             if f.exists()]
    files += unused_beds(results, needed_keys, current) + dead_temporaries(results)
    return files, size_of(files)
