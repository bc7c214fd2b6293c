"""Errors outside the catalogue are not "none": the lack of fit is detected and located.

Truths are plain formulas of the factors (``_conditions`` of the ambiguity tests: replicate
noise drawn per sample, independent of the detector's regressors and of ``synth``), sizes
drawn from 15-50 % of draught: the cases a soil bin produces that the catalogue has no shape
for."""
import json

import numpy as np
import pytest

from soilbin.workflow.discrepancy.diagnose import ALPHA, diagnose, explain

from test_diagnose_ambiguous import _conditions

SPEEDS = (0.5, 1.0, 2.0)
WET = 15.0


def _size(rng):
    return np.log1p(rng.uniform(0.15, 0.50)) * rng.choice([-1.0, 1.0])


CASES = {
    # the tool-size effect grows with speed: a width trend times a speed trend
    "width_trend_growing_with_speed": (
        lambda b: lambda w, v, m: b * (w - 0.1) / 0.2 * (v - 0.5) / 1.5, "tool x speed", 8),
    # one cell: the medium sweep in the wet soil alone
    "medium_sweep_in_the_wet_soil": (
        lambda b: lambda w, v, m: b * (w == 0.23) * (m == WET), "tool x moisture", 9),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_misfit_outside_the_catalogue_is_detected_and_located(case):
    """Measured over 20 trials: 17 and 20 located."""
    make, where, least = CASES[case]
    rng = np.random.default_rng(sorted(CASES).index(case) + 40)
    located = 0
    for trial in range(10):
        data = _conditions(SPEEDS, rng, make(_size(rng)))
        lof = diagnose(data, n_boot=199, seed=trial).verdict["lack_of_fit"]
        located += lof["detected"] and lof["where"][:1] == [where]
    assert located >= least


@pytest.mark.slow  # 200 data sets of pure noise
def test_pure_noise_and_a_catalogue_effect_show_no_lack_of_fit():
    rng = np.random.default_rng(9)
    noise = sum(diagnose(_conditions(SPEEDS, rng, lambda w, v, m: 0.0), n_boot=199,
                         seed=s).verdict["lack_of_fit"]["detected"] for s in range(200))
    assert noise / 200 <= ALPHA + 0.02
    width = 0
    for trial in range(10):
        b = _size(rng)
        v = diagnose(_conditions(SPEEDS, rng, lambda w, s, m: b * (w - 0.1) / 0.2), n_boot=199,
                     seed=trial).verdict
        width += not v["lack_of_fit"]["detected"]
    assert width >= 9


def test_the_explanation_says_what_is_not_explained_and_where():
    data = _conditions(SPEEDS, np.random.default_rng(4),
                       lambda w, v, m: 0.3 * (w == 0.23) * (m == WET))
    d = diagnose(data, n_boot=199)
    lof = json.loads(json.dumps(d.to_json()))["verdict"]["lack_of_fit"]
    assert lof["detected"] and lof["p_value"] < ALPHA and lof["where"][0] == "tool x moisture"
    assert 0.5 < lof["shares"][0] <= 1.0
    text = explain(d)
    assert "not explained by the catalogue" in text
    assert "tool x moisture (the tool-size pattern differs between the soils" in text
    assert "No systematic error found" not in text


def test_the_report_shows_the_misfit_and_the_outliers_in_words():
    from soilbin.workflow.report.document import _misfit_lines, _outlier_lines
    data = _conditions(SPEEDS, np.random.default_rng(4),
                       lambda w, v, m: 0.3 * (w == 0.23) * (m == WET))
    v = diagnose(data, n_boot=199).verdict
    text = "\n".join(_misfit_lines(v["lack_of_fit"]))
    assert "**Lack of fit**" in text and "| `tool x moisture` | the tool-size pattern differs " \
        "between the soils |" in text and "% |" in text
    clean = diagnose(_conditions(SPEEDS, np.random.default_rng(5), lambda w, v, m: 0.0),
                     n_boot=199).verdict
    assert "Lack of fit: none" in "\n".join(_misfit_lines(clean["lack_of_fit"]))
    rows = _outlier_lines([dict(tool="medium", speed_m_s=2.0, moisture_pct=15.0, z=4.2)])
    assert rows[-1] == "| medium | 2 | 15 | +4.2 |"
