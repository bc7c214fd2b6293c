"""soilbin calibrate: the search recovers a hidden parameter from measured data."""
import json

import numpy as np
import pytest

from soilbin.workflow.discrepancy.calibrate import REFINEMENTS, Parameter, _bracket, _quadratic_vertex
from soilbin.workflow.cli import main


def test_bracket_holds_the_root_nearest_the_current_value():
    u = np.arange(5.0)
    rising = np.array([-0.9, -0.4, 0.1, 0.3, 0.8])
    assert _bracket(u, rising, 2.0) == 1
    humped = np.array([-0.3, 0.2, 0.5, 0.1, -0.4])  # a response that rises, then falls
    assert _bracket(u, humped, 0.5) == 0
    assert _bracket(u, humped, 3.9) == 3
    assert _bracket(u, np.array([0.05, 0.4, 0.6, 0.7, 0.8]), 0.0) is None  # root off bounds


def test_quadratic_vertex_of_exact_parabolas():
    u = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])
    assert _quadratic_vertex(u, 3 * (u[:, 0] - 0.3) ** 2 + 1)[0] == pytest.approx(0.3)
    assert _quadratic_vertex(u, -(u[:, 0] ** 2)) is None  # concave: no minimum
    g = np.array([[a, b] for a in (-1, 0, 1) for b in (-1, 0, 1)], float)
    j = (g[:, 0] - 0.2) ** 2 + 2 * (g[:, 1] + 0.4) ** 2 + 0.5 * (g[:, 0] - 0.2) * (g[:, 1] + 0.4)
    np.testing.assert_allclose(_quadratic_vertex(g, j), [0.2, -0.4], atol=1e-12)


def test_log_parameter_grid_is_geometric():
    p = Parameter("base.contact.young", 1e5, 1e7, log=True)
    np.testing.assert_allclose(p.grid(3), [1e5, 1e6, 1e7])
    assert p.from_unit(p.to_unit(3e5)) == pytest.approx(3e5)


def test_calibrate_recovers_a_hidden_tool_friction(tiny_campaign, tmp_path, capsys):
    """Measured data made (noise-free) by the engine with a soil-tool friction angle of 18 deg
    instead of 30: calibrating that parameter on two conditions finds it again."""
    config, results = tiny_campaign
    common = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    hidden = ["--set", "base.tool_material.friction_angle_deg=18"]
    assert main(["run", *common, *hidden, "--no-report", "--tools", "medium", "--speeds", "2"]) == 0
    # the variant has only the medium sweep at 2 m/s done: synthesize from those conditions
    from soilbin.workflow.analysis.context import Context
    from soilbin.workflow.discrepancy.synth import synthesize, write_synthetic

    class Args:
        pass

    args = Args()
    args.config, args.preset, args.results = str(config), "tiny", str(results)
    args.set = hidden[1:]
    truth = Context(args).simulated()
    measured = tmp_path / "m.csv"
    write_synthetic(synthesize(truth, cv=0.0), measured, "test", "none", 0.0, 0.0, 5, 1)
    out = tmp_path / "cal.json"
    assert main(["calibrate", *common, "--measured", str(measured), "--param",
                 "base.tool_material.friction_angle_deg", "--bounds", "10", "40",
                 "--on", "medium/2/friction", "--on", "medium/2/cohesion", "--jobs", "2",
                 "--threads", "1", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["values"][0] == pytest.approx(18.0, rel=0.25)
    assert 5 <= len(result["surface"]) <= 5 + REFINEMENTS  # the grid and its refinements
    assert "objective" in capsys.readouterr().out


def test_evaluate_averages_the_replicate_beds(tiny_campaign):
    """With ``base.replicates: 2`` a point's draught is the mean of its runs on the beds of
    seeds 1 and 2, each of which is also the run of that seed alone."""
    from soilbin.workflow.campaign.config import load_experiments
    from soilbin.workflow.discrepancy.calibrate import evaluate

    config, results = tiny_campaign
    exp = load_experiments(config)
    on = [("small", 2.0, "friction")]
    args = dict(config_dir=config.parent, jobs=2, threads=1)
    both = evaluate(exp, "tiny", [{}], on, results, base_overrides={"base.replicates": 2}, **args)
    alone = [evaluate(exp, "tiny", [{}], on, results, base_overrides={"base.seed": s}, **args)
             for s in (1, 2)]
    assert alone[0][0, 0] != alone[1][0, 0]  # two beds, two draughts
    assert both[0, 0] == np.mean([a[0, 0] for a in alone])
