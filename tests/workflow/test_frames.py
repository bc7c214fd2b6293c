"""Frames of a pass (recording.frames) and their export to VTK, read back by VTK's own reader
(not the writer, meshio), against the engine's sphere positions."""
import numpy as np
import pytest
import xarray as xr

from soilbin.engine import Simulation
from soilbin.workflow.campaign.config import Frames, load_experiments, resolve_run
from soilbin.workflow.campaign.run import execute_run
from soilbin.workflow.cli import main
from soilbin.workflow.interop.vtk_export import export_vtk
from soilbin.workflow.scenario.bed import GRAVITY, settled_bed
from soilbin.workflow.scenario.frames import FrameRecorder
from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry
from tiny import tiny_config

vtk = pytest.importorskip("vtk")
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("frames")
    config = tiny_config(tmp)
    exp = load_experiments(config)
    return tmp, config, exp


def _read_vtu(path):
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    data = grid.GetPointData()
    arrays = {data.GetArrayName(i): vtk_to_numpy(data.GetArray(i))
              for i in range(data.GetNumberOfArrays())}
    return vtk_to_numpy(grid.GetPoints().GetData()), arrays, grid.GetNumberOfCells()


def test_exported_spheres_are_the_engine_spheres(tiny, tmp_path):
    """A frame of a moving scene, exported and read back by VTK: one point per sphere, at the
    engine's sphere position to float32 precision (the poses are stored as float32; 1e-6 m is
    10 times their rounding at 1 m and 1e-4 of a radius), with the engine's radii in float32."""
    tmp, _, exp = tiny
    spec = resolve_run(exp, "tiny", "medium", 2.0, "cohesion")
    scene, _ = settled_bed(spec.base, tmp / "beds")
    vertices, triangles = tool_geometry(spec.tool)
    scene, _ = prepare_pass(scene, spec.base, spec.model, vertices, triangles, spec.speed)
    sim = Simulation(scene, timestep_factor=spec.base.timestep_factor, gravity=GRAVITY,
                     damping=0.0)
    sim.run(200)  # the tool pushes: clumps move and turn
    recorder = FrameRecorder(sim.scene, Frames(interval=1.0), 1.0)
    recorder.record(sim.scene, sim.time)
    ds = xr.Dataset({name: value for name, value in recorder.variables().items()})
    ds["tool_vertices"] = (("tool_vertex", "xyz"), vertices)
    ds["tool_triangles"] = (("tool_triangle", "corner"), triangles)
    run_file = tmp_path / "run.nc"
    ds.to_netcdf(run_file)
    out = export_vtk(run_file, tmp_path / "vtk")

    points, arrays, cells = _read_vtu(out / "particles_00000.vtu")
    sc = sim.scene
    spheres = sc.sphere_order()
    assert points.shape == (sc.n_spheres, 3) and cells == sc.n_spheres
    np.testing.assert_allclose(points, sc.spheres.pos[spheres], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(arrays["radius"],
                                  sc.spheres.radius[spheres].astype(np.float32))
    np.testing.assert_array_equal(arrays["clump_id"],
                                  sc.bodies.ident[sc.spheres.body[spheres]])
    assert np.abs(np.asarray(sc.bodies.quat)[:, 1:]).max() > 1e-3  # the clumps are turned
    np.testing.assert_array_equal(arrays["displacement"], 0.0)
    tool_points, _, tool_cells = _read_vtu(out / "tool_00000.vtu")
    assert tool_cells == len(triangles)
    np.testing.assert_allclose(tool_points, vertices + sc.mesh.origin, atol=1e-12)


def test_a_pass_records_frames_at_its_interval(tiny, tmp_path):
    """Frames every round(interval / sample) samples from the placed bed on; the tool's origin
    moves at the speed between them; a region keeps the clumps that start in it; the series
    and the tool torque are in the run file; the export writes one file per kept frame."""
    tmp, config, exp = tiny
    interval = 0.02
    region = [0.0, 0.6, 0.1, 0.25, 0.0, 0.35]
    spec = resolve_run(exp, "tiny", "medium", 2.0, "friction",
                       {"base.recording.frames": dict(interval=interval, region=region,
                                                      fields=["velocity", "angular_velocity",
                                                              "coordination"])})
    (results := tmp_path / "results").mkdir()
    (results / ".beds").symlink_to(tmp / "beds")
    path, ds = execute_run(spec, results, config.parent)
    sample = ds.attrs["steps_per_sample"] * ds.attrs["dt"]
    per_frame = round(interval / sample)
    n_samples = ds.sizes["sample"]
    assert ds.sizes["frame"] == 1 + n_samples // per_frame
    dt_frames = np.diff(ds.frame_time.values)
    np.testing.assert_allclose(dt_frames, per_frame * sample, rtol=1e-9)
    np.testing.assert_allclose(np.diff(ds.frame_tool_origin.values[:, 0]),
                               spec.speed * dt_frames, rtol=1e-9)
    # the first frame follows the step that builds the lists with the placed tool
    np.testing.assert_allclose(ds.frame_tool_origin.values[0] - ds.tool_origin_start.values,
                               [spec.speed * ds.attrs["dt"], 0.0, 0.0], atol=1e-12)
    start = ds.frame_position.values[0]
    assert np.all((start[:, 1] >= 0.1) & (start[:, 1] <= 0.25))
    assert 0 < ds.sizes["frame_body"] < ds.attrs["n_clumps"]
    assert ds.frame_position.dtype == np.float32 and ds.frame_orientation.dtype == np.float32
    norms = np.linalg.norm(ds.frame_orientation.values, axis=2)
    np.testing.assert_allclose(norms, 1.0, atol=1e-6)  # unit quaternions
    for name in ("frame_velocity", "frame_angular_velocity", "frame_coordination",
                 "tool_torque_x", "tool_torque_y", "tool_torque_z"):
        assert name in ds
    assert ds.tool_torque_y.attrs["units"] == "N m"
    out = export_vtk(path, tmp_path / "vtk", every=2)
    assert len(list(out.glob("particles_*.vtu"))) == len(range(0, ds.sizes["frame"], 2))
    last = sorted(out.glob("particles_*.vtu"))[-1]
    points, arrays, _ = _read_vtu(last)
    assert points.shape[0] == ds.sizes["member"]
    assert {"radius", "clump_id", "velocity", "displacement", "coordination"} <= set(arrays)
    assert np.abs(arrays["displacement"]).max() > 0.0
    box = (0.1, 0.4, 0.0, 0.35, 0.0, 0.35)  # a slab of the bin along x
    sub = export_vtk(path, tmp_path / "vtk_region", every=ds.sizes["frame"], region=box)
    points, arrays, cells = _read_vtu(sub / "particles_00000.vtu")
    assert 0 < len(points) < ds.sizes["member"] and cells == len(points)
    assert np.all((points[:, 0] >= 0.1) & (points[:, 0] <= 0.4))
    assert len(arrays["radius"]) == len(points)


def test_export_errors_name_the_problem(tiny, tmp_path, capsys):
    """A run without frames, a bad --every or --region: exit 2 with the reason, nothing
    written."""
    tmp, config, exp = tiny
    spec = resolve_run(exp, "tiny", "small", 2.0, "friction")
    (results := tmp_path / "results").mkdir()
    (results / ".beds").symlink_to(tmp / "beds")
    path, _ = execute_run(spec, results, config.parent)
    out = tmp_path / "vtk"
    assert main(["export", "vtk", str(path), "--out", str(out)]) == 2
    assert "recording.frames.interval" in capsys.readouterr().err
    assert main(["export", "vtk", str(path), "--every", "0"]) == 2
    assert "--every" in capsys.readouterr().err
    assert main(["export", "vtk", str(path), "--region", "1,0,0,1,0,1"]) == 2
    assert "--region" in capsys.readouterr().err
    assert main(["export", "vtk", str(tmp_path / "missing.nc")]) == 2
    assert not out.exists()
