"""One condition gone wrong is flagged, and the verdict is given without it.

The truths are plain formulas with replicate noise drawn per sample (``_conditions`` of the
ambiguity tests), independent of the detector's regressors and of ``synth``; the bad
condition's factor comes from 15-50 %, the range of a load cell or a run gone wrong."""
import json

import numpy as np
import pytest

from soilbin.workflow.discrepancy.diagnose import diagnose, explain

from test_diagnose_ambiguous import _conditions

SPEEDS = (0.5, 1.0, 2.0)


def test_one_bad_condition_is_flagged_and_the_verdict_without_it_is_clean():
    rng = np.random.default_rng(21)
    hits = clean = 0
    for trial in range(10):
        data = _conditions(SPEEDS, rng, lambda w, v, m: 0.0)
        bad = int(rng.integers(len(data)))
        factor = 1 + rng.uniform(0.15, 0.50) * (1 if trial % 2 else -1)
        data.loc[bad, ["measured_N", "measured_std_N"]] *= factor
        v = diagnose(data, n_boot=199, seed=trial).verdict
        flagged = [(o["tool"], o["model"], o["speed_m_s"]) for o in v["outliers"]]
        hits += flagged == [(data.tool[bad], data.model[bad], data.speed_m_s[bad])]
        clean += v["without_outliers"] is not None and v["without_outliers"]["effect"] == []
    assert hits >= 9 and clean >= 9


@pytest.mark.slow  # 200 data sets of pure noise
def test_pure_noise_flags_at_most_the_family_wise_rate():
    rng = np.random.default_rng(8)
    flagged = sum(bool(diagnose(_conditions(SPEEDS, rng, lambda w, v, m: 0.0), n_boot=49,
                                seed=s).verdict["outliers"]) for s in range(200))
    assert flagged / 200 <= 0.05 + 0.02


def test_the_explanation_and_the_json_name_the_condition():
    data = _conditions(SPEEDS, np.random.default_rng(5), lambda w, v, m: 0.0)
    data.loc[7, ["measured_N", "measured_std_N"]] *= 1.3
    d = diagnose(data, n_boot=199)
    v = json.loads(json.dumps(d.to_json()))["verdict"]
    assert len(v["outliers"]) == 1 and v["outliers"][0]["z"] < -v["outlier_threshold"]
    o = v["outliers"][0]
    assert (o["tool"], o["speed_m_s"]) == (data.tool[7], data.speed_m_s[7])
    text = explain(d)
    assert f"{o['tool']}, {o['model']}, {o['speed_m_s']:g} m/s (the simulation is" in text
    assert "below the measurement" in text and "Without it the verdict is none." in text


def test_conditions_whose_simulation_was_not_steady_are_named():
    data = _conditions(SPEEDS, np.random.default_rng(6), lambda w, v, m: 0.0)
    data["simulated_non_stationary"] = [1 if i in (2, 9) else (-1 if i == 4 else 0)
                                        for i in range(len(data))]
    d = diagnose(data, n_boot=49)
    steady = [(o["tool"], o["model"], o["speed_m_s"]) for o in d.verdict["not_steady"]]
    assert steady == [(data.tool[i], data.model[i], data.speed_m_s[i]) for i in (2, 9)]
    assert "The simulated draught of 2 of 18 conditions still climbed" in explain(d)
    assert diagnose(data.drop(columns="simulated_non_stationary"), n_boot=49).verdict[
        "not_steady"] == []
