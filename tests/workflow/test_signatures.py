"""Signatures of the catalogue's mechanisms measured by DEM runs: the quadratic's slope is
exact, a mechanism that does not act on a soil model has signature exactly 0 there, and the
signature dataset is rebuilt from cached runs without running anything."""
import numpy as np
import pytest

from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.campaign.executor import campaign_specs
from soilbin.workflow.campaign.run import run_id
from soilbin.workflow.analysis.conditions import tool_widths
from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.discrepancy.signatures import (compute_signatures, plan,
                                                     quadratic_slopes, signature_file,
                                                     signature_points)

from tiny import tiny_config


def test_quadratic_slope_and_curvature_are_exact_on_a_quadratic():
    rng = np.random.default_rng(3)
    u = np.sort(rng.uniform(-2, 2, (50, 3)), axis=-1) + np.array([0.0, 0.5, 1.0])
    a, b, c = rng.normal(size=(3, 50))
    at = rng.uniform(-2, 2, 50)
    y = a[:, None] + b[:, None] * u + c[:, None] * u ** 2
    slope, second = quadratic_slopes(u, y, at)
    np.testing.assert_allclose(slope, b + 2 * c * at, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(second, 2 * c, rtol=1e-9, atol=1e-9)


def test_signature_points_are_ascending_with_the_campaign_value_among_them():
    for name, mech in MECHANISMS.items():
        current = mech.off if mech.off is not None else (mech.lower + mech.upper) / 2
        values, centre = signature_points(mech, current)
        assert values[centre] == current, name
        assert np.all(np.diff([mech.to_unit(v) for v in values]) > 0), name


@pytest.mark.slow
def test_adhesion_signature_is_zero_on_the_dry_soil_and_positive_on_the_wet(tmp_path):
    config = tiny_config(tmp_path, speeds=[1.0], tools=["small", "medium"])
    exp = load_experiments(config)
    exp = exp.model_copy(update=dict(base=exp.base.model_copy(update=dict(replicates=2))))
    widths = tool_widths(exp, tmp_path)
    results = tmp_path / "results"
    ds = compute_signatures(exp, "tiny", results, widths, tmp_path, jobs=2, threads=1,
                            names=["tool_adhesion"])
    g = ds.signature.sel(mechanism="tool_adhesion")
    dry, wet = (g.model == "friction").to_numpy(), (g.model == "cohesion").to_numpy()
    assert np.all(g.to_numpy()[dry] == 0.0)  # the very runs of the campaign: no change at all
    # adhesion on the tool adds draught: at the top level on every wet condition (bed mean;
    # the slope at the campaign's 0 Pa, an end of the quadratic, is noisier than that)
    ln_s = ds.ln_draught.sel(mechanism="tool_adhesion").to_numpy()  # (point, condition, bed)
    assert np.all((ln_s[2] - ln_s[0]).mean(axis=-1)[wet] > 0)
    assert np.all(np.isfinite(ds.signature_se.sel(mechanism="tool_adhesion").to_numpy()[wet]))
    # the dry soil's runs at every point are the campaign's own runs
    _, plans = plan(exp, "tiny", ["tool_adhesion"])
    base = {run_id(s) for s in campaign_specs(exp, "tiny") if s.model_name == "friction"}
    for specs in plans["tool_adhesion"][2]:
        assert {run_id(s) for s in specs if s.model_name == "friction"} == base
    assert signature_file(results, exp, "tiny").exists()


def test_current_value_of_a_mechanism(tmp_path):
    from soilbin.workflow.discrepancy.signatures import current_value

    specs = campaign_specs(load_experiments(tiny_config(tmp_path)), "tiny")
    assert current_value(MECHANISMS["contact_stiffness"], specs) == specs[0].base.contact.young
    assert current_value(MECHANISMS["particle_size"], specs) == 1.0  # off: its off value
    assert current_value(MECHANISMS["contact_damping"], specs) == 0.0  # off: its off value
    cohesion = current_value(MECHANISMS["bond_strength"], specs)
    assert cohesion == next(s for s in specs if s.model.law == "cohfrict").model.cohesion_scale
