"""The vertical force on the tool as evidence beside the draught (workflow.discrepancy.blocks)
on the analytic soils of test_evidence.

The vertical truth is written here: the soil's force on a blade of rake alpha acts at the
soil-metal friction angle delta to the blade's normal, so the ratio of the vertical to the
horizontal force follows cot(alpha + delta) (McKyes 1985); here V = S (0.25 cot(alpha +
delta) - 0.15), about 6 % of the draught at the study's delta of 30 deg and 15 % at 20 deg.
Every other mechanism moves V only through the draught. Signature runs carry a scatter of
the vertical force per bed, the measurement a normal scatter of 4 % of the draught.
"""
import math

import numpy as np
import pytest

from soilbin.workflow.discrepancy.blocks import vertical_block
from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.discrepancy.evidence import evidence, explain_evidence
from soilbin.workflow.discrepancy.signatures import signature_points

from test_evidence import CURRENT, HIDDEN, RAKE, base_draught, conditions, data, ln_change
from test_evidence import signatures as draught_signatures


def ratio(delta_deg):
    """V / S of the analytic sweep at the soil-metal friction ``delta_deg``."""
    return 0.25 / math.tan(RAKE + math.radians(delta_deg)) - 0.15


def with_vertical(sig, c, rng):
    """The signature dataset ``sig`` with the vertical force of each run [N]."""
    draught = np.exp(sig.ln_draught.to_numpy())  # (mechanism, point, condition, bed)
    vertical = np.empty_like(draught)
    for m, name in enumerate(sig.mechanism.to_numpy().astype(str)):
        values, _ = signature_points(MECHANISMS[name], CURRENT[name])
        for p, v in enumerate(values):
            delta = v if name == "soil_metal_friction" else CURRENT["soil_metal_friction"]
            vertical[m, p] = draught[m, p] * ratio(delta)
    bed = 0.01 * base_draught(c)[None, None, :, None] * rng.standard_normal(
        (1, 1) + draught.shape[2:])
    return sig.assign(vertical=(sig.ln_draught.dims, vertical + bed))


def study(name, value, seed, measured=True):
    """``(table, signatures)`` of a trial whose truth moves ``name`` to ``value``; the table
    has the vertical force measured everywhere (or nowhere)."""
    rng = np.random.default_rng(seed)
    c = conditions()
    change = ln_change(name, value, c)
    table = data(c, rng, change)
    sig = with_vertical(draught_signatures(c, rng), c, rng)
    s0 = base_draught(c)
    delta = value if name == "soil_metal_friction" else CURRENT["soil_metal_friction"]
    truth = s0 * np.exp(change) * ratio(delta)
    noise = 0.04 * s0
    table["simulated_vertical_N"] = s0 * ratio(CURRENT["soil_metal_friction"]) * (
        1 + 0.01 * rng.standard_normal(len(c)))
    table["simulated_vertical_se_N"] = 0.01 * s0 * ratio(CURRENT["soil_metal_friction"])
    table["measured_vertical_N"] = (truth + noise / math.sqrt(5) * rng.standard_normal(len(c))
                                    if measured else np.nan)
    table["measured_vertical_std_N"] = noise if measured else np.nan
    return table, sig


def test_no_vertical_force_measured_is_no_block_and_changes_nothing():
    table, sig = study("friction_angle", 36.0, 1, measured=False)
    assert vertical_block(table, sig) is None
    bare = table.drop(columns=[c for c in table.columns if "vertical" in c])
    a, b = evidence(table, sig), evidence(bare, sig)
    assert [(h.name, h.posterior) for h in a.hypotheses] == [
        (h.name, h.posterior) for h in b.hypotheses]
    assert a.to_json()["vertical"] is None


def test_the_block_holds_the_measured_rows_and_moves_only_with_its_curves():
    table, sig = study("friction_angle", 36.0, 2)
    table.loc[[0, 5], ["measured_vertical_N", "measured_vertical_std_N"]] = np.nan
    block = vertical_block(table, sig)
    assert len(block.r) == len(table) - 2
    np.testing.assert_allclose(block.r, (table.simulated_vertical_N - table.measured_vertical_N)
                               .dropna().to_numpy())
    assert set(block.curves) == set(CURRENT)


def test_the_vertical_force_tells_the_tools_friction_from_the_soils():
    """A soil-metal friction moved over its physical range changes the ratio of the vertical
    to the horizontal force, which no other mechanism does: with the vertical force measured
    its posterior rises in 4 of 5 trials and it ranks first in 5 of 5."""
    rises = first = 0
    for t in range(5):
        value = np.random.default_rng(90 + t).uniform(*HIDDEN["soil_metal_friction"])
        table, sig = study("soil_metal_friction", value, 500 + t)
        bare = table.drop(columns=[c for c in table.columns if "vertical" in c])
        with_v, without = evidence(table, sig), evidence(bare, sig)
        post = {h.name: h.posterior for h in with_v.hypotheses}
        before = {h.name: h.posterior for h in without.hypotheses}
        rises += post["soil_metal_friction"] > before["soil_metal_friction"]
        first += with_v.best.name == "soil_metal_friction"
        assert with_v.to_json()["vertical"]["rows"] == len(table)
        assert f"Weighed beside the draughts: {len(table)} measured vertical forces" in \
            explain_evidence(with_v)
    assert rises >= 4 and first == 5


@pytest.mark.parametrize("name", ["friction_angle", "contact_stiffness"])
def test_a_vertical_force_that_follows_the_draught_speaks_against_the_tools_friction(name):
    """The soil's own friction or stiffness moved: the vertical force follows the draught, so
    the tool's friction gains nothing and the hidden mechanism loses nothing."""
    for t in range(3):
        value = np.random.default_rng(95 + t).uniform(*HIDDEN[name])
        table, sig = study(name, value, 600 + t)
        bare = table.drop(columns=[c for c in table.columns if "vertical" in c])
        post = {h.name: h.posterior for h in evidence(table, sig).hypotheses}
        before = {h.name: h.posterior for h in evidence(bare, sig).hypotheses}
        assert post["soil_metal_friction"] < 0.05, post
        assert post[name] >= 0.9 * before[name], (post[name], before[name])


def test_the_vertical_force_of_a_test_condition_is_not_seen():
    """Its fold is its condition's: a test condition's vertical force moves nothing before
    the test; a selection condition's moves the causes."""
    from test_protocol import study as protocol_study
    from soilbin.workflow.discrepancy.protocol import assess, folds

    c = conditions()
    table, sig, simulate = protocol_study(ln_change("soil_metal_friction", 19.0, c), 8)
    rng = np.random.default_rng(3)
    sig = with_vertical(sig, c, rng)
    s0 = base_draught(c)
    table["simulated_vertical_N"] = s0 * ratio(30.0)
    table["simulated_vertical_se_N"] = 0.01 * s0 * ratio(30.0)
    table["measured_vertical_N"] = table.measured_N * ratio(19.0)
    table["measured_vertical_std_N"] = 0.04 * s0
    fold = folds(table)
    runs = {}
    for label, where in (("same", None), ("test", fold == "test"),
                         ("selection", fold == "selection")):
        t = table.copy()
        if where is not None:
            t.loc[where, "measured_vertical_N"] *= 3.0
        runs[label] = assess(t, sig, simulate, n_boot=200)
    same, test, sel = runs["same"], runs["test"], runs["selection"]
    assert same["causes"] == test["causes"]
    assert [x.get("values") for x in same["candidates"]] == [
        x.get("values") for x in test["candidates"]]
    assert (same["chosen"] or {}).get("values") == (test["chosen"] or {}).get("values")
    assert same["causes"] != sel["causes"]


def test_a_signature_file_without_vertical_forces_is_said(caplog):
    from soilbin.workflow.cli.analysis import vertical_note

    table, sig = study("friction_angle", 36.0, 4)
    with caplog.at_level("WARNING", logger="soilbin"):
        vertical_note(table.measured_vertical_N, sig)  # the signatures have them: silence
        assert not caplog.records
        vertical_note(table.measured_vertical_N, sig.drop_vars("vertical"))
    assert "the measured vertical force is not weighed" in caplog.text
    assert vertical_block(table, sig.drop_vars("vertical")) is None
