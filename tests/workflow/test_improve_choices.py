"""What improve tries and where it calibrates (the fast part; test_improve.py runs it)."""
from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.discrepancy.improve import calibration_conditions, extensions_to_try, trial_rank

from tiny import tiny_config

WIDTHS = {"small": 0.1, "medium": 0.23, "large": 0.3}


def test_extensions_of_the_verdict_then_the_uniform_parameters():
    assert extensions_to_try(["none"]) == []
    assert extensions_to_try(["speed_linear"]) == ["contact_damping", "contact_stiffness",
                                                   "friction_angle", "bed_density"]
    assert extensions_to_try(["scale"]) == ["contact_stiffness", "friction_angle", "bed_density"]
    assert extensions_to_try(["width", "moisture"])[:3] == ["particle_size", "size_spread",
                                                            "soil_metal_friction"]
    assert extensions_to_try(["width"], ["bond_strength", "bond_strength"]) == ["bond_strength"]


def test_default_calibration_subset_spans_the_effect(tmp_path):
    exp = load_experiments(tiny_config(tmp_path, speeds=[0.5, 1.0, 2.0],
                                       tools=["small", "medium", "large"]))
    friction = MECHANISMS["friction_angle"]
    assert calibration_conditions(["scale"], friction, exp, WIDTHS) == [
        ("medium", 2.0, "cohesion"), ("medium", 2.0, "friction")]
    speed = calibration_conditions(["speed_linear"], friction, exp, WIDTHS)
    assert {(t, v) for t, v, _ in speed} == {("medium", 2.0), ("medium", 0.5)}
    width = calibration_conditions(["width"], friction, exp, WIDTHS)
    assert {(t, v) for t, v, _ in width} == {("medium", 2.0), ("small", 2.0)}
    bonds = calibration_conditions(["moisture"], MECHANISMS["bond_strength"], exp, WIDTHS)
    assert bonds == [("medium", 2.0, "cohesion")]  # a cohesive-model extension


def test_chosen_calibration_subset_keeps_the_cohesive_conditions_of_bond_strength(tmp_path):
    exp = load_experiments(tiny_config(tmp_path))
    chosen = [("small", 2.0, "friction"), ("small", 2.0, "cohesion")]
    assert calibration_conditions(["scale"], MECHANISMS["friction_angle"], exp, WIDTHS,
                                  chosen) == sorted(chosen)
    assert calibration_conditions(["scale"], MECHANISMS["bond_strength"], exp, WIDTHS,
                                  chosen) == [("small", 2.0, "cohesion")]


def test_current_value_of_an_extension(tmp_path):
    from soilbin.workflow.campaign.executor import campaign_specs
    from soilbin.workflow.discrepancy.improve import _current_value

    specs = campaign_specs(load_experiments(tiny_config(tmp_path)), "tiny")
    assert _current_value(specs, MECHANISMS["contact_stiffness"]) == specs[0].base.contact.young
    assert _current_value(specs, MECHANISMS["particle_size"]) == 1.0  # off: its off value
    assert _current_value(specs, MECHANISMS["contact_damping"]) == 0.0  # off: its off value
    cohesion = _current_value(specs, MECHANISMS["bond_strength"])
    assert cohesion == next(s for s in specs if s.model.law == "cohfrict").model.cohesion_scale


def test_an_extension_that_leaves_no_effect_ranks_before_a_lower_error():
    """The stiffness fixes the bias and leaves nothing; the friction angle fits the held-out
    mean better but leaves a speed trend: the stiffness comes first."""
    trials = [dict(extension="friction_angle", re_after=6.7,
                   rediagnosis=dict(effect=["speed_linear"])),
              dict(extension="contact_stiffness", re_after=8.4, rediagnosis=dict(effect=[])),
              dict(extension="bed_density", re_after=9.0, rediagnosis=dict(effect=[]))]
    assert [t["extension"] for t in sorted(trials, key=trial_rank)] == [
        "contact_stiffness", "bed_density", "friction_angle"]
