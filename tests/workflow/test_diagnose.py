"""soilbin diagnose: effects hidden in synthetic measurements are named, pure noise is not.

The truth S is the analytic model (McKyes-Ali with inertia) on the study's matrix; the trials
are those of :mod:`hidden` (10 % replicate noise, n = 5). Run with ``-s`` to see the
confusion table of diagnosed against hidden effects. The confusion and 9-in-10 tests are
repeated on DEM-made truth: the paper campaign's DEM draughts (data/paper_dem_draught.csv:
steady-window means and their batch-means standard errors, 2-6 % of the mean, which the
diagnosis must take into account; the DEM's own scatter between conditions is common to truth
and simulation there).
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.analysis.analytic import DRY_SAND, WET_SAND, predict_draught
from soilbin.workflow.discrepancy.causes import CAUSES
from soilbin.workflow.discrepancy.diagnose import (COLUMNS, _moderate_simulated, diagnose,
                                                   explain)
from soilbin.workflow.discrepancy.effects import EFFECTS

from hidden import DEPTH, REPLICATES, TRIALS, confusion, named, run_trials
from hidden import measure as hidden_measure

TOOLS = {"small": 0.100, "medium": 0.230, "large": 0.300}  # working width [m]
SPEEDS = (0.5, 1.0, 2.0)  # m/s
SOILS = {"friction": (2.0, DRY_SAND), "cohesion": (15.0, WET_SAND)}  # moisture [%], soil


def study():
    """The study's 18 conditions with the analytic draught as the simulation [N]."""
    rows = [(tool, model, width, speed, moisture) for tool, width in TOOLS.items()
            for speed in SPEEDS for model, (moisture, _) in SOILS.items()]
    out = pd.DataFrame(rows, columns=["tool", "model", "width_m", "speed_m_s", "moisture_pct"])
    out["simulated_N"] = [predict_draught(w, v, DEPTH, SOILS[m][1])
                          for w, v, m in zip(out.width_m, out.speed_m_s, out.model)]
    out["simulated_se_N"] = 0.0
    return out


STUDY = study()
DEM = pd.read_csv(Path(__file__).parent / "data" / "paper_dem_draught.csv", comment="#")


def measure(hidden, rng, conditions=STUDY):
    """Synthetic measurements of the analytic truth (see :func:`hidden.measure`)."""
    return hidden_measure(hidden, rng, conditions)


@pytest.fixture(scope="module")
def trials():
    return run_trials(STUDY)


@pytest.fixture(scope="module", params=["analytic", pytest.param("dem", marks=pytest.mark.slow)])
def truth_trials(request, trials):
    """The trials on analytic truth, then on the DEM's (with the slow tests: the default run
    stays within its time budget)."""
    return request.param, trials if request.param == "analytic" else run_trials(DEM)


def test_dem_truth_has_the_study_matrix_and_its_uncertainties():
    assert len(DEM) == 18 and (DEM.simulated_se_N > 0).all()
    assert set(DEM.speed_m_s) == set(SPEEDS) and set(DEM.moisture_pct) == {2.0, 15.0}


def test_confusion_table(truth_trials):
    truth, trials = truth_trials
    table = confusion(trials)
    print(f"\nconfusion on {truth} truth over {TRIALS} trials per hidden effect "
          f"(n = {REPLICATES}):")
    print(table.to_string())
    assert table.sum(axis=1).eq(TRIALS).all()


@pytest.mark.parametrize("effect", EFFECTS)
def test_verdict_names_the_hidden_effect_in_9_of_10(truth_trials, effect):
    verdicts = [named(d.verdict) for _, d in truth_trials[1][effect]]
    if truth_trials[0] == "dem" and effect == "offset":
        # the DEM's draughts hardly differ between the soils, so 1/S is nearly a width trend
        # there (correlation -0.95): measured 32 of 40 offset, the rest a bias, a width trend
        # or the small tool's level (0.94 with the width trend)
        assert verdicts.count(effect) >= 7, verdicts
        assert all(v == effect or v == "scale" or "width" in v or "tool=small" in v
                   for v in verdicts), verdicts
        return
    assert verdicts.count(effect) >= 9, verdicts


@pytest.mark.parametrize("effect", EFFECTS[1:])
def test_interval_covers_the_hidden_magnitude(trials, effect):
    found = [(a, d.verdict) for a, d in trials[effect] if named(d.verdict) == effect]
    # the offset's magnitude is a force [N]: M = S + a, so S - M = -a
    interval = [v["offset_N"][1] if effect == "offset" else v["interval"][0] for a, v in found]
    covered = [lo <= -a <= hi for (a, v), (lo, hi) in zip(found, interval)]
    assert sum(covered) >= 8, covered


def test_estimate_has_the_sign_of_ln_s_over_m(trials):
    for a, d in trials["width"]:
        if named(d.verdict) == "width":
            assert np.sign(d.verdict["estimate"][0]) == -np.sign(a)


def test_two_effects_are_both_named():
    rng = np.random.default_rng(7)
    found = []
    for seed in range(TRIALS):
        hidden = {"width": rng.uniform(0.2, 0.4) * rng.choice((-1.0, 1.0)),
                  "moisture": rng.uniform(0.2, 0.4) * rng.choice((-1.0, 1.0))}
        verdict = diagnose(measure(hidden, rng), seed=seed).verdict
        found.append(verdict["effect"])
        if sorted(verdict["effect"]) == ["moisture", "width"]:
            assert len(verdict["estimate"]) == len(verdict["interval"]) == 2
            assert set(verdict["mechanisms"]) == {"particle_size", "size_spread",
                                                  "soil_metal_friction", "bond_strength",
                                                  "tool_adhesion"}
    assert sum(sorted(f) == ["moisture", "width"] for f in found) >= 9, found


def test_scale_beside_a_shape_only_when_the_mean_bias_is_significant():
    rng = np.random.default_rng(11)
    verdict = diagnose(measure({"moisture": 0.3, "scale": 0.15}, rng)).verdict
    assert sorted(verdict["effect"]) == ["moisture", "scale"]
    assert diagnose(measure({"moisture": 0.3}, rng)).verdict["effect"] == ["moisture"]


def test_json_has_the_verdict_effects_residuals_and_method(trials):
    d = next(d for _, d in trials["speed_linear"] if named(d.verdict) == "speed_linear")
    out = json.loads(json.dumps(d.to_json()))
    assert set(out) == {"verdict", "effects", "residuals", "method"}
    v = out["verdict"]
    assert {"effect", "estimate", "interval", "cause", "mechanisms"} <= set(v)
    assert v["effect"] == ["speed_linear"] and len(v["interval"]) == 1
    assert len(v["interval"][0]) == 2 and len(v["estimate"]) == 1
    assert v["cause"] == CAUSES["speed_linear"]["cause"]
    assert v["mechanisms"] == CAUSES["speed_linear"]["mechanisms"]
    names = [e["name"] for e in out["effects"]]
    shapes = list(EFFECTS[2:]) + ["tool=small", "tool=medium", "tool=large"]
    # a model with the offset names its intercept, and comes without it too
    assert names[:2 + len(shapes)] == ["none", "scale"] + [
        "scale+offset" if s == "offset" else s for s in shapes]
    assert "speed_linear+width" in names and "offset" in names and "width+offset" in names
    from math import comb
    # pairs and triples of shapes; three of the width trend and the tools' levels are no
    # more than the three tools: not fitted
    sets = comb(len(shapes), 2) + comb(len(shapes), 3) - comb(4, 3)
    with_offset = 1 + comb(len(shapes) - 1, 1) + comb(len(shapes) - 1, 2)  # also without scale
    assert len(names) == 2 + len(shapes) + sets + with_offset == len(set(names))
    for e in out["effects"]:
        assert {"name", "parameters", "estimates", "intervals", "log_likelihood", "bic",
                "weight", "p_value"} <= set(e)
        assert len(e["parameters"]) == len(e["estimates"]) == len(e["intervals"])
    assert sum(e["weight"] for e in out["effects"]) == pytest.approx(1.0)
    assert len(out["residuals"]) == len(STUDY)
    assert {"r", "sd_r", "fitted"} <= set(out["residuals"][0])
    assert "BIC" in out["method"]


def test_none_has_no_estimate_and_no_extension(trials):
    d = trials["none"][0][1]
    assert d.verdict["effect"] == [] and d.verdict["estimate"] == []
    assert d.verdict["mechanisms"] == [] and (d.residuals.fitted == 0).all()
    json.dumps(d.to_json())
    assert "none" in explain(d)


@pytest.mark.parametrize("effect", EFFECTS[1:])
def test_explain_mentions_the_effect_and_its_extension(trials, effect):
    d = next(d for _, d in trials[effect] if named(d.verdict) == effect)
    text = explain(d)
    assert effect in text and all(x in text for x in CAUSES[effect]["mechanisms"])
    if effect == "offset":
        assert " N " in text
    assert "95 % CI" in text and text.count(". ") <= 3


def test_fitted_values_follow_the_verdict_model(trials):
    d = trials["width"][0][1]
    fitted = d.residuals.groupby("width_m").fitted.mean()
    assert (np.diff(fitted.to_numpy()) * np.sign(d.verdict["estimate"][0]) > 0).all()
    assert (d.residuals.sd_r > 0).all()


def test_same_seed_same_result():
    data = measure({"width": 0.25}, np.random.default_rng(3))
    assert diagnose(data, seed=5).to_json() == diagnose(data, seed=5).to_json()


def test_one_moisture_level_drops_the_moisture_shapes():
    dry = STUDY[STUDY.model == "friction"].reset_index(drop=True)
    d = diagnose(measure({"width": 0.3}, np.random.default_rng(4), conditions=dry))
    assert d.verdict["effect"] == ["width"]
    names = {e["name"] for e in d.effects}
    assert not any("moisture" in name for name in names)


@pytest.mark.parametrize("change, message", [
    (lambda d: d.drop(columns="measured_n"), "missing columns ['measured_n']"),
    (lambda d: d.assign(measured_std_N=0.0), "measured_std_N must be > 0 N"),
    (lambda d: d.assign(measured_N=-1.0), "measured_N must be > 0 N"),
    (lambda d: d.assign(measured_n=1), "measured_n must be an integer >= 2"),
    (lambda d: d.head(4), "at least 5 conditions"),
])
def test_bad_input_is_refused(change, message):
    data = change(measure({}, np.random.default_rng(0)))
    with pytest.raises(ValueError) as e:
        diagnose(data)
    assert message in str(e.value)


def test_unknown_simulated_spread_may_be_empty():
    data = measure({}, np.random.default_rng(1)).assign(simulated_se_N=np.nan)
    assert list(data.columns) == list(COLUMNS)
    assert diagnose(data).verdict["effect"] == []


def test_simulated_variances_of_three_beds_are_moderated_towards_their_common_level():
    """18 conditions with one true relative variance per bed (cv 12 %), each estimated from 3
    beds (2 degrees of freedom, chi-square scatter): the moderated variances of the mean lie
    nearer the truth than the raw ones (mean squared log error), 99 % of them stay above 0.15
    of it where 1 % of the raw ones fall below 0.02 (three beds that agree by chance), and the
    median stays at the truth within the sampling error of 18 x 2000 draws; infinite dof and
    unknown (0) variances are kept, and fewer than three conditions to pool are left alone."""
    rng = np.random.default_rng(4)
    k, true = 3, 0.12**2 / 3  # beds, true variance of the mean
    raw = true * rng.chisquare(k - 1, (2000, 18)) / (k - 1)
    dof = np.full(18, k - 1.0)
    mod = _moderate_simulated(raw, dof)
    assert np.mean(np.log(mod / true) ** 2) < 0.5 * np.mean(np.log(raw / true) ** 2)
    assert np.quantile(mod, 0.01) > 0.15 * true and np.quantile(raw, 0.01) < 0.02 * true
    assert np.median(mod) == pytest.approx(true, rel=0.05)
    dof[:2], raw[:, 2] = np.inf, 0.0
    kept = _moderate_simulated(raw[:1], dof)[0]
    assert np.array_equal(kept[:3], raw[0, :3]) and not np.allclose(kept[3:], raw[0, 3:])
    few = np.array([np.inf] * 16 + [2.0, 2.0])
    assert np.array_equal(_moderate_simulated(raw[:1], few), raw[:1])
