"""STL files of tools (numpy-stl): write a mesh, read binary or ASCII STL with units and placement.

Triangles keep their vertex order; STL normals are ignored on reading (as Yade does) since
facets are two-sided. Shared vertices are merged so that the engine's de-duplication of edge
and vertex contacts applies to scanned meshes too.
"""
from pathlib import Path

import numpy as np
from stl import Mode
from stl import mesh as stl_mesh

from .sweep import merge_vertices

UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254}


def write_stl(path, vertices, triangles, binary=True):
    """Write triangles (nt, 3) of vertices (nv, 3) [m] to ``path`` (atomically)."""
    vertices = np.asarray(vertices, float)
    triangles = np.asarray(triangles, np.int64)
    m = stl_mesh.Mesh(np.zeros(len(triangles), dtype=stl_mesh.Mesh.dtype))
    m.vectors[:] = vertices[triangles]
    m.update_normals()
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    m.save(str(tmp), mode=Mode.BINARY if binary else Mode.ASCII)
    tmp.replace(path)


def read_stl(path, units="m", scale=1.0, shift=(0.0, 0.0, 0.0), rotate_deg=(0.0, 0.0, 0.0),
             merge_tol=1e-9):
    """Vertices (nv, 3) [m] and triangles (nt, 3) of an STL file (binary or ASCII).

    Args:
        units: length unit of the file, one of ``UNITS``.
        scale: extra scale factor (applied with the units).
        rotate_deg: rotations about x, then y, then z [deg], applied after scaling.
        shift: translation [m] applied last.
        merge_tol: vertices closer than this [m] are merged.
    """
    path = Path(path)
    if units not in UNITS:
        raise ValueError(f"{path}: unknown STL units {units!r}; allowed: {sorted(UNITS)}")
    if not path.is_file():
        raise FileNotFoundError(f"STL file not found: {path}")
    m = stl_mesh.Mesh.from_file(str(path))
    corners = np.asarray(m.vectors, float).reshape(-1, 3) * (UNITS[units] * scale)
    rx, ry, rz = np.radians(rotate_deg)
    rot = _rz(rz) @ _ry(ry) @ _rx(rx)
    corners = corners @ rot.T + np.asarray(shift, float)
    triangles = np.arange(len(corners)).reshape(-1, 3)
    return merge_vertices(corners, triangles, merge_tol)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
