"""soilbin report on a finished tiny campaign: table, figures, provenance, one HTML file."""
import re

import numpy as np
import xarray as xr

from soilbin.workflow.cli import main
from soilbin.workflow.campaign.storage import provenance
from soilbin.workflow.report.document import overlap_lines, stationarity_lines


def test_report_has_the_table_the_figures_and_the_provenance(tiny_campaign, tmp_path, capsys):
    config, results = tiny_campaign
    measured = tmp_path / "m.csv"
    args = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    assert main(["synth", *args, "--out", str(measured), "--effect", "width",
                 "--magnitude", "0.3"]) == 0
    assert main(["report", *args, "--measured", str(measured)]) == 0
    folder = results / "paper" / "tiny"
    assert f"report: {folder / 'report.md'}" in capsys.readouterr().err
    md = (folder / "report.md").read_text()
    assert "Table 2 layout" in md and "| small | friction |" in md and "SYNTHETIC" in md
    images = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    assert {"figures/draught_vs_travel.png", "figures/means_vs_measured.png",
            "figures/relative_error.png", "figures/surface_profiles.png",
            "figures/coordination.png"} <= set(images)
    for image in images:
        assert (folder / image).stat().st_size > 10_000
    assert "## Validity of the runs" in md and "| small | 1 | friction |" in md
    assert "### Is the steady window steady?" in md and "### Contact overlaps" in md
    assert "## Provenance" in md and "git revision" in md
    assert f"engine math {provenance()['engine_math']};" in md
    html = (folder / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(images)
    assert "<table>" in html and "figures/" not in html.replace("data:image", "")



def _validity_campaign(soil_p95, tool_p95, flags):
    """A campaign dataset of two conditions (small and large sweep, 2 m/s, cohesion, three
    beds) with the 95th percentiles of the overlaps ``soil_p95``, ``tool_p95`` and the
    stationarity flags ``flags`` (one per condition)."""
    dims = ("tool", "speed", "model")

    def cond(values):
        return dims, np.reshape(values, (2, 1, 1))

    overlaps = {f"overlap_{kind}_{stat}": cond(np.multiply(p95, factor))
                for kind, p95 in (("soil", soil_p95), ("tool", tool_p95))
                for stat, factor in (("mean", 0.4), ("p95", 1.0), ("max", 2.0))}
    return xr.Dataset(dict(
        status=cond(["done", "done"]), **overlaps,
        draught_slope=cond([600.0, 5.0]), draught_slope_low=cond([300.0, -40.0]),
        draught_slope_high=cond([900.0, 50.0]), draught_slope_dof=cond([2, 2]),
        draught_window_change=cond([0.6, 0.01]), draught_thirds_ratio=cond([1.6, 1.0]),
        non_stationary=cond(flags),
        non_stationary_replicate=(dims + ("replicate",),
                                  np.reshape([1, 1, 0, 0, 0, 0], (2, 1, 1, 3)))),
        coords=dict(tool=["small", "large"], speed=[2.0], model=["cohesion"]))


def test_validity_tables_warn_of_soft_contacts_and_of_a_window_that_is_not_steady():
    md = "\n".join(overlap_lines(_validity_campaign([0.04, 0.12], [0.05, 0.08], [1, 0])))
    assert "| large | 2 | cohesion | 4.8 / 12.0 / 24.0 | 3.2 / 8.0 / 16.0 |" in md
    assert "soft contacts" in md and "1 of 4 cases" in md and "large / 2 / cohesion" in md
    assert "not a property of the soil but of the contact stiffness" in md
    assert "Young's modulus" in md and "speed" in md
    md = "\n".join(stationarity_lines(_validity_campaign([0.04, 0.05], [0.05, 0.08], [1, 0])))
    assert "| small | 2 | cohesion | 600 (300 to 900) | 2 | 60.0 | 1.60 | 2 of 3 | yes |" in md
    assert "| large | 2 | cohesion | 5 (-40 to 50) | 2 | 1.0 | 1.00 | 0 of 3 | no |" in md
    assert "not steady** in 1 of 2 conditions (small / 2 / cohesion)" in md
    quiet = _validity_campaign([0.04, 0.05], [0.05, 0.08], [0, 0])
    assert "Warning" not in "\n".join(overlap_lines(quiet) + stationarity_lines(quiet))
    # a condition not done is left out of the tables and of the counts
    pending = _validity_campaign([0.04, 0.12], [0.05, 0.08], [1, -1])
    pending["status"][:] = np.reshape(["done", "pending"], (2, 1, 1))
    md = "\n".join(overlap_lines(pending) + stationarity_lines(pending))
    assert "| large |" not in md and "Warning: soft" not in md
    assert "not steady** in 1 of 1 conditions" in md
    assert md.count("Left out: 1 of the 2 conditions, not done.") == 2


def test_the_diagnosis_is_shown_only_beside_the_measured_file_it_was_made_from(
        tiny_campaign, tmp_path):
    config, results = tiny_campaign
    args = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    measured, other = tmp_path / "m.csv", tmp_path / "other.csv"
    assert main(["synth", *args, "--out", str(measured), "--effect", "scale",
                 "--magnitude", "0.3"]) == 0
    other.write_text("# copy: yes\n" + measured.read_text())  # the same rows, another file
    assert main(["diagnose", *args, "--measured", str(measured)]) == 0
    md = results / "paper" / "tiny" / "report.md"
    assert main(["report", *args, "--measured", str(measured)]) == 0
    text = md.read_text()
    assert f"Made from the measured file {measured}" in text and "Verdict: effect" in text
    assert main(["report", *args, "--measured", str(other)]) == 0
    text = md.read_text()
    assert f"was made from another measured file ({measured})" in text
    assert "Verdict: effect" not in text
