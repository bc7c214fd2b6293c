"""ParaView (Debian package ``paraview``) opens an exported series: pvpython reads every
frame of ``particles.pvd`` and ``tool.pvd`` with the expected points, cells and point arrays.
Marked ``viewer`` and skipped, with the reason, when pvpython is not installed."""
import json
import shutil
import subprocess

import numpy as np
import pytest
import xarray as xr

from soilbin.workflow.campaign.config import load_experiments, resolve_run
from soilbin.workflow.campaign.run import execute_run
from soilbin.workflow.interop.vtk_export import export_vtk
from tiny import tiny_config

pytestmark = pytest.mark.viewer

READ = """
import json, sys
from paraview import simple
from paraview import servermanager as sm
out = {}
for name in ("particles", "tool"):
    reader = simple.PVDReader(FileName=sys.argv[1] + "/" + name + ".pvd")
    times = list(reader.TimestepValues)
    frames = []
    for t in times:
        reader.UpdatePipeline(t)
        data = sm.Fetch(reader)
        arrays = [data.GetPointData().GetArrayName(i)
                  for i in range(data.GetPointData().GetNumberOfArrays())]
        frames.append(dict(points=data.GetNumberOfPoints(), cells=data.GetNumberOfCells(),
                           arrays=arrays))
    out[name] = dict(times=times, frames=frames)
print("RESULT" + json.dumps(out))
"""


def test_paraview_opens_the_series(tmp_path):
    pvpython = shutil.which("pvbatch") or shutil.which("pvpython")
    if pvpython is None:
        pytest.skip("ParaView's pvbatch/pvpython is not installed (apt-get install paraview)")
    config = tiny_config(tmp_path)
    spec = resolve_run(load_experiments(config), "tiny", "medium", 2.0, "cohesion",
                       {"base.recording.frames.interval": 0.03})
    path, ds = execute_run(spec, tmp_path / "results", config.parent)
    out = export_vtk(path, tmp_path / "vtk")
    script = tmp_path / "read.py"
    script.write_text(READ)
    done = subprocess.run([pvpython, str(script), str(out)], capture_output=True, text=True,
                          timeout=600)
    line = [s for s in done.stdout.splitlines() if s.startswith("RESULT")]
    assert line, f"pvpython failed:\n{done.stdout}\n{done.stderr}"
    got = json.loads(line[0][len("RESULT"):])
    with xr.open_dataset(path) as run:
        times, members = run.frame_time.values, run.sizes["member"]
        triangles = run.sizes["tool_triangle"]
    np.testing.assert_allclose(got["particles"]["times"], times, rtol=1e-12)
    for frame in got["particles"]["frames"]:
        assert frame["points"] == members and frame["cells"] == members
        assert {"radius", "clump_id", "velocity", "displacement", "coordination"} <= set(
            frame["arrays"])
    assert all(f["cells"] == triangles for f in got["tool"]["frames"])
