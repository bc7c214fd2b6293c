"""soilbin signatures, diagnose and improve end to end on DEM runs, with a physically hidden
truth: the measurement is made by the engine on other beds (seeds 101-103 against the
simulation's 1-3) with the soil's contact modulus at a hidden 1.2e5 Pa instead of the
model's 2e5 Pa, off the signature points (1e5, 2e5, 4e5 Pa) and well inside the bounds, with
an 8 % replicate noise (soilbin synth).

The tiny bed (500 clumps in a 0.35 m wide bin) is run with the small and medium sweeps only:
the large one (0.30 m) nearly spans the bin, and its draught changes between bed seeds by
far more than the hidden modulus changes it. Three beds, not two: with the beds' variances
moderated and their common error taken as one (the evidence's covariance), two beds leave the
hidden modulus behind "no discrepancy".
"""
import json

import pytest
import yaml

from soilbin.workflow.cli import main
from soilbin.workflow.discrepancy.evidence import NONE

from tiny import tiny_config

HIDDEN = 1.2e5
PARAMETER = "base.contact.young"


@pytest.mark.slow
def test_a_hidden_contact_stiffness_is_named_calibrated_and_tested_out_of_sample(tmp_path):
    config = tiny_config(tmp_path, speeds=[0.5, 1.0, 2.0], tools=["small", "medium"])
    raw = yaml.safe_load(config.read_text())
    raw["base"]["replicates"] = 3
    config.write_text(yaml.safe_dump(raw))
    results = tmp_path / "results"
    common = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    execution = ["--jobs", "2", "--threads", "1"]
    hidden = ["--set", f"{PARAMETER}={HIDDEN}", "--set", "base.seed=101"]
    assert main(["run", *common, *hidden, *execution, "--no-report"]) == 0
    measured = tmp_path / "measured.csv"
    assert main(["synth", *common, *hidden, "--out", str(measured), "--cv", "0.08",
                 "--seed", "4"]) == 0
    assert main(["run", *common, *execution, "--no-report"]) == 0
    assert main(["signatures", *common, *execution, "--mechanism", "contact_stiffness",
                 "--mechanism", "friction_angle", "--mechanism", "tool_adhesion"]) == 0

    out = tmp_path / "diagnosis.json"
    assert main(["diagnose", *common, "--measured", str(measured), "--json", str(out)]) == 0
    causes = json.loads(out.read_text())["causes"]
    assert [c["posterior"] for c in causes] == sorted((c["posterior"] for c in causes),
                                                      reverse=True)
    assert sum(c["posterior"] for c in causes) == pytest.approx(1.0)
    assert next(c for c in causes if c["mechanism"] == NONE)["parameters"] == []
    assert causes[0]["mechanism"] == "contact_stiffness", causes[:3]

    out = tmp_path / "improve.json"
    before = sorted(results.rglob("*"))
    assert main(["improve", *common, "--measured", str(measured), "--dry-run"]) == 0
    assert sorted(results.rglob("*")) == before  # the plan writes nothing
    assert main(["improve", *common, "--measured", str(measured), "--json", str(out),
                 *execution]) == 0
    result = json.loads(out.read_text())
    folds = [c["fold"] for c in result["protocol"]["conditions"]]
    assert sorted(set(folds)) == ["calibration", "selection", "test"]
    own = next(c for c in result["candidates"] if c["mechanism"] == "contact_stiffness")
    for key in ("parameters", "values", "uncertainty", "selection_re", "test_re_before",
                "test_re_after", "placebo_re", "gain_ci"):
        assert key in own
    assert own["values"][PARAMETER] == pytest.approx(HIDDEN, rel=0.25)
    assert own["uncertainty"][PARAMETER] > 0 and not own["at_bound"]["contact_stiffness"]
    assert own["test_re_after"] < own["test_re_before"]
    chosen = result["chosen"]
    assert chosen is None or chosen["selection_re"] < result["placebo"]["selection_re"]
    # the report's section a reviewer checks: cause, evidence, calibrated values, the gain
    # against the placebo, from this measured file
    assert main(["report", *common, "--measured", str(measured)]) == 0
    md = (results / "paper" / "tiny" / "report.md").read_text()
    section = md[md.index("### Model extensions"):]
    assert f"Made from the measured file {measured}" in section
    assert "placebo (one factor" in section and "| contact_stiffness |" in section
    assert "gain over placebo 95 % CI" in section and "chosen:" in section
    assert "### Causes by posterior probability" in md
