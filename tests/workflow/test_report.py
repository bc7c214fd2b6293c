"""soilbin report on a finished tiny campaign: table, figures, provenance, one HTML file."""
import re

from soilbin.workflow.cli import main
from soilbin.workflow.campaign.storage import provenance


def test_report_has_the_table_the_figures_and_the_provenance(tiny_campaign, tmp_path, capsys):
    config, results = tiny_campaign
    measured = tmp_path / "m.csv"
    args = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    assert main(["synth", *args, "--out", str(measured), "--effect", "width",
                 "--magnitude", "0.3"]) == 0
    assert main(["report", *args, "--measured", str(measured)]) == 0
    folder = results / "paper" / "tiny"
    assert f"report: {folder / 'report.md'}" in capsys.readouterr().out
    md = (folder / "report.md").read_text()
    assert "Table 2 layout" in md and "| small | friction |" in md and "SYNTHETIC" in md
    images = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    assert {"figures/draught_vs_travel.png", "figures/means_vs_measured.png",
            "figures/relative_error.png", "figures/surface_profiles.png",
            "figures/coordination.png"} <= set(images)
    for image in images:
        assert (folder / image).stat().st_size > 10_000
    assert "## Provenance" in md and "git revision" in md
    assert f"engine math {provenance()['engine_math']};" in md
    html = (folder / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(images)
    assert "<table>" in html and "figures/" not in html.replace("data:image", "")
