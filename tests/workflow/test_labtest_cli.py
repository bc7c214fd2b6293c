"""`soilbin labtest` end to end on a tiny cell and heap: specimen files cached by id, the
gathered datasets with their fits, the measured strengths beside them, the report's section
and figures."""
import re
import shutil

import pytest
import xarray as xr
import yaml

from soilbin.workflow.cli import main

TINY_LAB = dict(
    shear=dict(size=0.16, count=60, confining_stresses=[2e3, 4e3, 8e3], axial_strain=0.06,
               strain_rate=0.5, sample_strain=0.001, residual_from=0.6, replicates=1),
    repose=dict(radius=0.1, count=70, lift_speed=0.2, replicates=2, sectors=4))
MEASURED = ("moisture_pct,normal_stress_Pa,shear_strength_Pa,shear_strength_std_Pa,n\n"
            "2,2000,1500,100,3\n2,4000,2700,150,3\n2,8000,5300,250,3\n")


@pytest.mark.slow
def test_labtest_writes_cached_specimens_fits_and_a_report_section(tiny_campaign, tmp_path,
                                                                   capsys):
    config, results = tiny_campaign
    raw = yaml.safe_load(config.read_text())
    raw["labtests"] = TINY_LAB
    raw["measured"]["lab_file"] = "lab.csv"
    mine = tmp_path / "experiments.yaml"
    mine.write_text(yaml.safe_dump(raw))
    (tmp_path / "lab.csv").write_text(MEASURED)
    shutil.copytree(results, tmp_path / "results")
    args = ["--config", str(mine), "--preset", "tiny", "--results", str(tmp_path / "results")]
    assert main(["labtest", "shear", *args, "--models", "friction", "--threads", "1"]) == 0
    out, err = capsys.readouterr()
    assert "shear: 3 specimens, 0 already done, 3 run now" in err
    assert re.search(r"peak: c = -?\d+ \+- \d+ Pa, phi = [\d.]+ \+- [\d.]+ deg \(n = 3, dof 1\)",
                     out)
    assert "friction, peak: measured c = " in out
    folder = tmp_path / "results" / "paper" / "tiny" / "labtests"
    assert len(list((folder / "shear").glob("friction_*Pa_r0_*.nc"))) == 3
    with xr.open_dataset(folder / "shear_friction.nc") as ds:
        assert ds.sizes["specimen"] == 3
        assert sorted(ds.confining_stress.values.tolist()) == [2e3, 4e3, 8e3]
        assert {"peak_c", "peak_c_se", "peak_phi_deg", "residual_phi_deg"} <= set(ds.attrs)
        assert ds.axial_stress.attrs["units"] == "Pa"
    assert main(["labtest", "shear", *args, "--models", "friction"]) == 0
    assert "3 already done, 0 run now" in capsys.readouterr().err
    assert main(["labtest", "repose", *args, "--models", "friction", "--threads", "1"]) == 0
    assert re.search(r"friction: angle of repose [\d.]+ \+- [\d.]+ deg \(mean of 2 heaps",
                     capsys.readouterr().out)
    assert main(["report", *args]) == 0
    md = (folder.parent / "report.md").read_text()
    assert "## Virtual lab tests" in md
    assert "| friction | peak | DEM |" in md and "| friction | peak | measured |" in md
    assert "### Angle of repose" in md
    for name in ("lab_shear_curves", "lab_mohr_coulomb", "lab_heaps"):
        assert (folder.parent / "figures" / f"{name}.png").stat().st_size > 10_000
