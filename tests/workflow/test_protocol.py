"""The protocol of an honest gain (workflow.discrepancy.protocol) on the analytic soils of
test_evidence: the truth is a closed-form law, the model a function of the mechanisms' values
that runs the same law on the campaign's own beds (common random numbers, as the DEM's
variants do), measurements from other beds with gamma replicate noise."""
import math

import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.discrepancy import protocol
from soilbin.workflow.discrepancy.protocol import (assess, condition_errors, fit, folds,
                                                  paired_interval)
from soilbin.workflow.discrepancy.curves import curves

from test_evidence import BEDS, HIDDEN, base_draught, conditions, ln_change, signatures

HIDDEN_TRIALS = 5


def study(truth_change, seed):
    """``(table, signatures, simulate)`` of a trial whose measurement is the analytic soil
    moved by ``truth_change`` (N,)."""
    rng = np.random.default_rng(seed)
    c = conditions()
    ln_s = np.log(base_draught(c))
    beds = 0.03 * rng.standard_normal((len(c), BEDS))  # the campaign's own beds
    truth = np.exp(ln_s + truth_change + 0.03 * rng.standard_normal(len(c)))
    reps = rng.gamma(1 / 0.08**2, truth[:, None] * 0.08**2, size=(len(c), 5))

    def simulate(values):
        change = sum((ln_change(m, v, c) for m, v in values.items()), np.zeros(len(c)))
        s = np.exp(ln_s[:, None] + change[:, None] + beds)
        return pd.DataFrame(dict(simulated_N=s.mean(axis=1),
                                 simulated_se_N=s.std(axis=1, ddof=1) / math.sqrt(BEDS)))

    sim = simulate({})
    table = c.assign(simulated_N=sim.simulated_N, simulated_se_N=sim.simulated_se_N,
                     measured_N=reps.mean(axis=1), measured_std_N=reps.std(axis=1, ddof=1),
                     measured_n=5)
    return table, signatures(c, rng), simulate


def test_folds_are_a_latin_square_of_tool_and_speed_in_each_soil():
    c = conditions()
    f = folds(c)
    for name in protocol.FOLDS:
        for model in c.model.unique():
            sel = c[(f == name) & (c.model == model)]
            assert sorted(sel.tool) == sorted(c.tool.unique())
            assert sorted(sel.speed_m_s) == sorted(c.speed_m_s.unique())


def test_a_design_too_small_for_three_folds_is_refused():
    c = conditions()
    with pytest.raises(ValueError, match="too few for three folds"):
        folds(c[(c.tool == "small") & (c.speed_m_s == 0.5)])


def test_the_paired_interval_covers_a_known_mean_and_is_paired():
    rng = np.random.default_rng(0)
    common = rng.normal(0, 50, 40)  # a large common part: pairing removes it
    lo, hi = paired_interval(common + 3.0 + rng.normal(0, 0.5, 40), common)
    assert lo < 3.0 < hi and hi - lo < 0.6


def test_a_joint_fit_recovers_two_mechanisms_with_standard_errors():
    rng = np.random.default_rng(11)
    c = conditions()
    truth = dict(friction_angle=36.2, tool_adhesion=4300.0)
    r = -sum(ln_change(m, v, c) for m, v in truth.items()) + 0.01 * rng.standard_normal(len(c))
    found, _ = curves(signatures(c, rng), c)
    result = fit([found["friction_angle"], found["tool_adhesion"]], r, np.full(len(c), 1e-4))
    got = result.by_mechanism()
    se = result.uncertainty()
    for m, v in truth.items():
        path = protocol.MECHANISMS[m].parameter
        assert abs(got[m] - v) <= 0.1 * v, (m, got)
        assert abs(got[m] - v) < 4 * se[path] + 0.02 * v, (m, got, se)
    assert not any(result.at_bound)


@pytest.fixture(scope="module")
def hidden():
    out = {}
    for k, name in enumerate(["friction_angle", "soil_metal_friction", "tool_adhesion",
                              "bond_strength"]):
        out[name] = []
        for t in range(HIDDEN_TRIALS):
            rng = np.random.default_rng(500 + 10 * k + t)
            value = rng.uniform(*HIDDEN[name])
            table, sig, simulate = study(ln_change(name, value, conditions()), 900 + 10 * k + t)
            out[name].append((value, assess(table, sig, simulate, n_boot=500)))
    return out


def test_the_hidden_mechanism_ranks_first_and_is_calibrated_within_25_percent(hidden):
    """Weighed and calibrated on the non-test conditions only: the top cause is the hidden
    mechanism (or a rival the evidence says it cannot tell from it) in 4 of 5 trials; its
    own candidate's calibrated value lies within 25 % of the hidden one, not at a bound of its
    trust range; a chosen candidate lowers the test error."""
    for name, trials in hidden.items():
        named = calibrated = 0
        for value, result in trials:
            ev = result["evidence"]
            rivals = [d["rival"] for d in ev["indistinct"]]
            named += result["causes"][0]["mechanism"] == name or name in rivals
            c = result["chosen"]
            own = c if c is not None and c["mechanism"] == name else next(
                (c for c in result["candidates"] if c["mechanism"] == name), None)
            if own is not None and own["status"] == "ok":
                path = protocol.MECHANISMS[name].parameter
                calibrated += (abs(own["values"][path] - value) <= 0.25 * value
                               and not own["at_bound"][name])
            c = result["chosen"]
            if c is not None:
                assert c["test_re_after"] < c["test_re_before"], (name, c)
        assert named >= 4 and calibrated >= 4, (name, named, calibrated)


def test_the_chosen_candidate_is_fitted_again_on_calibration_and_selection(hidden):
    """The choice made, the chosen candidate is fitted on twice the conditions: its standard
    errors fall below those of its calibration-fold fit, which its entry keeps."""
    chosen = [r["chosen"] for trials in hidden.values() for _, r in trials if r["chosen"]]
    assert len(chosen) >= 10
    for c in chosen:
        assert c["fitted_on"] == "calibration+selection"
        for key, se in c["uncertainty"].items():
            assert se < c["calibration_fit"]["uncertainty"][key], c


def test_the_refit_sees_the_selection_conditions():
    c = conditions()
    table, sig, simulate = study(ln_change("tool_adhesion", 5000.0, c), 6)
    sel = folds(table) == "selection"
    moved = table.copy()
    moved.loc[np.flatnonzero(sel)[0], "measured_N"] *= 1.02
    a, b = (assess(t, sig, simulate, n_boot=200)["chosen"] for t in (table, moved))
    assert a["mechanism"] == b["mechanism"]
    assert a["values"] != b["values"]


def test_out_of_catalogue_error_gains_nothing_over_the_placebo():
    for seed in range(HIDDEN_TRIALS):
        rng = np.random.default_rng(60 + seed)
        c = conditions()
        size = rng.uniform(0.15, 0.35) * rng.choice([-1.0, 1.0])
        table, sig, simulate = study(np.where(c.tool == "medium", size, 0.0), 80 + seed)
        result = assess(table, sig, simulate, n_boot=500)
        chosen = result["chosen"]
        assert chosen is None or chosen["gain_over_placebo_ci"][0] <= 0.0, chosen


def _spy(simulate, seen):
    def wrapped(values):
        seen.append(values)
        return simulate(values)
    return wrapped


def test_a_test_condition_changes_nothing_before_the_test():
    """Moving the measurement of the test conditions leaves the causes, the candidates, the
    calibrated values and the selection errors as they were: nothing saw them."""
    c = conditions()
    table, sig, simulate = study(ln_change("friction_angle", 36.0, c), 5)
    test = folds(table) == "test"
    moved = table.copy()
    moved.loc[test, "measured_N"] *= np.exp(np.random.default_rng(1).uniform(-0.5, 0.5,
                                                                             test.sum()))
    a, b = (assess(t, sig, simulate, n_boot=200) for t in (table, moved))
    assert a["causes"] == b["causes"]
    for x, y in zip(a["candidates"], b["candidates"]):
        assert x["mechanism"] == y["mechanism"] and x["values"] == y["values"]
        assert x["selection_re"] == y["selection_re"]
        assert x["test_re_after"] != y["test_re_after"]
    assert a["placebo"]["factor"] == b["placebo"]["factor"]
    assert a["chosen"]["values"] == b["chosen"]["values"]
    assert a["placebo"]["final_factor"] == b["placebo"]["final_factor"]


def test_every_candidate_is_compared_on_the_same_test_conditions():
    c = conditions()
    table, sig, simulate = study(ln_change("tool_adhesion", 5000.0, c), 6)
    result = assess(table, sig, simulate, n_boot=200)
    test = folds(table) == "test"
    ok = [x for x in result["candidates"] if x["status"] == "ok"]
    assert len(ok) >= 2
    before = condition_errors(table.simulated_N, table.measured_N)[test].mean()
    assert all(x["test_re_before"] == pytest.approx(before) for x in ok)


def test_a_failed_run_fails_the_candidate_instead_of_shrinking_the_comparison():
    c = conditions()
    table, sig, simulate = study(ln_change("friction_angle", 36.0, c), 7)

    def failing(values):
        out = simulate(values)
        if values:
            out.loc[3, "simulated_N"] = np.nan
        return out

    result = assess(table, sig, failing, n_boot=200)
    assert result["chosen"] is None
    assert all(x["status"] == "failed" and len(x["failed_conditions"]) == 1
               for x in result["candidates"])


def test_a_failed_refit_keeps_the_calibration_fold_fit_and_says_why():
    c = conditions()
    table, sig, simulate = study(ln_change("tool_adhesion", 5000.0, c), 6)
    calls = []
    first = assess(table, sig, _spy(simulate, calls), n_boot=200)
    refit_calls = len(first["chosen"]["rounds"])
    start = len(calls) - refit_calls  # the refit's runs come last

    def failing(values, seen=[]):
        seen.append(values)
        out = simulate(values)
        if len(seen) > start:
            out.loc[2, "simulated_N"] = np.nan
        return out

    result = assess(table, sig, failing, n_boot=200)
    chosen = result["chosen"]
    assert chosen["fitted_on"] == "calibration" and "failed at 1 conditions" in chosen[
        "refit_note"]
    own = next(x for x in result["candidates"] if x["mechanism"] == chosen["mechanism"])
    assert chosen["values"] == own["values"]
    assert "fitted on the calibration conditions" in protocol.chosen_text(result)
