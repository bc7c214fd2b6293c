"""The frames of a run file as VTK files for ParaView: one ``.vtu`` per frame for the member
spheres and one for the tool, each series indexed by a ``.pvd`` file (ParaView's time series).

Written through meshio (binary, zlib-compressed XML VTU): a light, pure-Python writer of VTK's
XML formats; VTK's own writer would bring a 100 MB wheel to a run file's users for the same
files, and pyevtk writes no mesh cells for the tool. Floating-point data are written as
float32, the precision of the recorded poses. The spheres are points with a ``vertex``
cell each and the point data ``radius`` [m], ``clump_id``, ``velocity`` [m/s] (of the
material point at the sphere's centre when the angular velocity was recorded, else of the
clump's centre), ``displacement`` [m] since the first frame and ``coordination`` (sphere-sphere
contacts of the clump) when recorded: in ParaView, a Glyph filter (sphere, scale by
``radius``, scale factor 2) draws them as spheres.
"""
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import xarray as xr


class NoFrames(ValueError):
    """The run file records no frames."""


def rotate(q, v):
    """Rotate the vectors ``v`` (n, 3) by the unit quaternions ``q`` (n, 4), (w, x, y, z)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def member_positions(ds, frame):
    """World positions (k, 3) [m] of the member spheres at frame index ``frame``."""
    body = ds["member_body"].values
    centre = ds["frame_position"].values[frame].astype(np.float64)
    q = ds["frame_orientation"].values[frame].astype(np.float64)
    return centre[body] + rotate(q[body], ds["member_offset"].values)


def _point_data(ds, frame, positions, start):
    body = ds["member_body"].values
    data = dict(radius=ds["member_radius"].values,
                clump_id=ds["frame_body_id"].values[body].astype(np.int64),
                displacement=positions - start)
    if "frame_velocity" in ds:
        v = ds["frame_velocity"].values[frame].astype(np.float64)[body]
        if "frame_angular_velocity" in ds:
            centre = ds["frame_position"].values[frame].astype(np.float64)[body]
            w = ds["frame_angular_velocity"].values[frame].astype(np.float64)[body]
            v = v + np.cross(w, positions - centre)
        data["velocity"] = v
    if "frame_coordination" in ds:
        data["coordination"] = ds["frame_coordination"].values[frame][body].astype(np.int32)
    return data


def _single(values):
    """Floating-point data as float32 (the frames' own precision), the rest unchanged."""
    return values.astype(np.float32) if values.dtype.kind == "f" else values


def _in_region(points, region):
    lo, hi = np.asarray(region[0::2]), np.asarray(region[1::2])
    return np.all((points >= lo) & (points <= hi), axis=1)


def _write_pvd(path, entries):
    """A ParaView collection ``path`` of ``(time, file name)`` entries."""
    root = ET.Element("VTKFile", type="Collection", version="0.1")
    collection = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(collection, "DataSet", timestep=repr(float(t)), part="0", file=name)
    ET.ElementTree(root).write(path, xml_declaration=True, encoding="utf-8")


def export_vtk(run_file, out=None, every=1, region=None):
    """Write every ``every``-th frame of ``run_file`` under ``out`` (default: a folder
    ``<run>_vtk`` beside the run file): ``particles_NNNNN.vtu``, ``tool_NNNNN.vtu`` and the
    series ``particles.pvd``, ``tool.pvd``. ``region`` ``(x0, x1, y0, y1, z0, z1)`` [m] keeps
    the spheres whose centre lies in that box at each frame. Returns the folder."""
    run_file = Path(run_file)
    if every < 1:
        raise ValueError(f"--every: {every}; allowed: a whole number >= 1")
    out = Path(out) if out is not None else run_file.with_name(f"{run_file.stem}_vtk")
    with xr.open_dataset(run_file, engine="netcdf4") as ds:
        if "frame_position" not in ds:
            raise NoFrames(f"{run_file}: the run recorded no frames; record them with "
                           "--set recording.frames.interval=<seconds>")
        ds = ds.load()
    out.mkdir(parents=True, exist_ok=True)
    vertices = ds["tool_vertices"].values
    cells = [("triangle", ds["tool_triangles"].values.astype(np.int64))]
    start = member_positions(ds, 0)
    particles, tool = [], []
    for k in range(0, ds.sizes["frame"], every):
        t = float(ds["frame_time"].values[k])
        points = member_positions(ds, k)
        data = _point_data(ds, k, points, start)
        keep = _in_region(points, region) if region is not None else slice(None)
        n = int(np.count_nonzero(keep)) if region is not None else len(points)
        name = f"particles_{k:05d}.vtu"
        meshio.write(out / name, meshio.Mesh(
            points[keep].astype(np.float32), [("vertex", np.arange(n, dtype=np.int64)[:, None])],
            point_data={key: _single(value[keep]) for key, value in data.items()}),
            binary=True, compression="zlib")
        particles.append((t, name))
        name = f"tool_{k:05d}.vtu"
        meshio.write(out / name, meshio.Mesh(vertices + ds["frame_tool_origin"].values[k], cells),
                     binary=True, compression="zlib")
        tool.append((t, name))
    _write_pvd(out / "particles.pvd", particles)
    _write_pvd(out / "tool.pvd", tool)
    return out
