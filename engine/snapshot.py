"""Saving and loading a whole scene (state, contact history, counters) as one ``.npz`` file.

A loaded scene continues exactly as the saved one would have: every array, the contact
history included, is stored. Writes are atomic (temporary file, then rename).
"""
import os
from pathlib import Path

import numpy as np

from .contact.registry import PairModels
from .mesh import Mesh
from .scene import Scene
from .state import Bodies, ContactList, Spheres, ToolBins, Walls, Workspace

_GROUPS = {
    "bodies": Bodies,
    "spheres": Spheres,
    "walls": Walls,
    "mesh": Mesh,
    "pairs": ContactList,
    "wall_contacts": ContactList,
    "tool_contacts": ContactList,
    "history_buffer": ContactList,
    "workspace": Workspace,
    "tool_bins": ToolBins,
    "models": PairModels,
}
_PLAIN = ("materials", "counters", "clock")
FORMAT = 10  # bump when the scene layout changes; caches key on it


class SnapshotFormatError(ValueError):
    """The file was written by an engine with another scene layout."""


def save_scene(path, scene: Scene, **metadata):
    """Write ``scene`` to ``path`` (``.npz``); ``metadata`` values are stored as arrays."""
    path = Path(path)
    arrays = {}
    for group in _GROUPS:
        for field, value in getattr(scene, group)._asdict().items():
            arrays[f"{group}.{field}"] = value
    for name in _PLAIN:
        arrays[name] = getattr(scene, name)
    for key, value in metadata.items():
        arrays[f"meta.{key}"] = np.asarray(value)
    arrays["format"] = np.asarray(FORMAT)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)


def load_scene(path):
    """Read a scene written by :func:`save_scene`; returns ``(scene, metadata)``."""
    with np.load(path, allow_pickle=False) as data:
        found = int(data["format"]) if "format" in data.files else 1
        if found != FORMAT:
            raise SnapshotFormatError(f"{path}: scene snapshot format {found}, this engine "
                                      f"reads format {FORMAT}; delete the file to rebuild it")
        parts = {}
        for group, cls in _GROUPS.items():
            parts[group] = cls(**{f: np.array(data[f"{group}.{f}"]) for f in cls._fields})
        for name in _PLAIN:
            parts[name] = np.array(data[name])
        meta = {k[5:]: data[k][()] for k in data.files if k.startswith("meta.")}
    return Scene(**parts), meta
