"""Measured lab strengths weigh in `soilbin diagnose` end to end on a tiny campaign: the lab
curves come from shear specimens run by `soilbin signatures --lab` at the signature points
of the mechanisms the shear test sees; while one of them lacks its points, the lab strengths
are not weighed, and the message says why."""
import json

import pytest
import yaml

from soilbin.workflow.cli import main

from test_labtest_cli import TINY_LAB
from tiny import tiny_config

LAB = ("moisture_pct,normal_stress_Pa,shear_strength_Pa,shear_strength_std_Pa,n\n"
       "2,2000,1500,100,3\n2,4000,2700,150,3\n2,8000,5300,250,3\n")


@pytest.mark.slow
def test_lab_strengths_weigh_in_the_causes(tmp_path, capsys):
    config = tiny_config(tmp_path)
    raw = yaml.safe_load(config.read_text())
    raw["labtests"] = dict(TINY_LAB, shear=dict(TINY_LAB["shear"], replicates=2))
    config.write_text(yaml.safe_dump(raw))
    (tmp_path / "lab.csv").write_text(LAB)
    results = tmp_path / "results"
    common = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    execution = ["--jobs", "2", "--threads", "1"]
    measured = tmp_path / "measured.csv"
    assert main(["run", *common, *execution, "--no-report"]) == 0
    assert main(["synth", *common, "--out", str(measured), "--cv", "0.08", "--seed", "4"]) == 0
    mechanisms = ["--mechanism", "friction_angle", "--mechanism", "soil_metal_friction"]
    assert main(["signatures", *common, *execution, *mechanisms]) == 0
    assert main(["labtest", "shear", *common, "--models", "friction", "--threads", "1"]) == 0
    out = tmp_path / "diagnosis.json"
    lab = ["--measured-lab", str(tmp_path / "lab.csv")]
    capsys.readouterr()
    assert main(["diagnose", *common, "--measured", str(measured), *lab, "--json",
                 str(out)]) == 0
    assert ("not weighed: the lab curves of friction_angle are missing"
            in capsys.readouterr().err)
    assert json.loads(out.read_text())["evidence"]["lab"] is None

    lab_folder = results / "paper" / "tiny" / "labtests" / "shear"
    before = sorted(lab_folder.iterdir())
    assert main(["signatures", *common, *mechanisms, "--lab", "--dry-run"]) == 0
    # friction_angle: 3 points x 2 models x 6 specimens, the frictional centre's 6 done
    assert "lab signatures: 30 shear specimens to run, 6 done" in capsys.readouterr().out
    assert sorted(lab_folder.iterdir()) == before
    assert main(["signatures", *common, *execution, *mechanisms, "--lab"]) == 0
    assert main(["diagnose", *common, "--measured", str(measured), *lab, "--json",
                 str(out)]) == 0
    ev = json.loads(out.read_text())["evidence"]
    assert ev["lab"]["rows"] == 3 and ev["lab"]["mechanisms"] == ["friction_angle"]
    assert "soil_metal_friction" not in ev["lab"]["skipped"]  # the shear test does not see it
    assert all(v > 0 for v in ev["lab"]["variances"])
    assert ("Weighed beside the draughts: 3 measured lab strengths (mechanisms with a curve: "
            "friction_angle)" in capsys.readouterr().out)
    without = tmp_path / "without.json"
    assert main(["diagnose", *common, "--measured", str(measured), "--json",
                 str(without)]) == 0
    assert json.loads(without.read_text())["evidence"]["lab"] is None
    # the lab rows move the evidence of the mechanism the test sees, not of the tool's
    details = {d["mechanism"]: d["log_evidence"] for d in ev["details"]}
    plain = {d["mechanism"]: d["log_evidence"]
             for d in json.loads(without.read_text())["evidence"]["details"]}
    shift = {m: details[m] - plain[m] for m in ("friction_angle", "soil_metal_friction",
                                                "no discrepancy")}
    assert shift["soil_metal_friction"] == pytest.approx(shift["no discrepancy"])
    assert shift["friction_angle"] != pytest.approx(shift["no discrepancy"])
