"""The errors a soil bin produces, named: the cases of the honest-diagnosis issue.

Truths are plain formulas of the factors (``_conditions`` of the ambiguity tests: replicate
noise drawn per sample, independent of the detector's regressors and of ``synth``), sizes
drawn from 15-50 % of draught. A case is named when the verdict holds its effect, or when the
lack of fit names its term (an effect of the catalogue below the selection's power can still
exceed the stated scatter). The thresholds are the rates measured over these seeds less a
margin; the closing note of the issue gives the power curves."""
import numpy as np
import pytest

from soilbin.workflow.discrepancy.diagnose import diagnose, explain

from test_diagnose_ambiguous import _conditions

SPEEDS = (0.5, 1.0, 2.0)
WET = 15.0


def _size(rng):
    return np.log1p(rng.uniform(0.15, 0.50)) * rng.choice([-1.0, 1.0])


def _offset(rng):
    """An additive force of 15-50 % of the smallest simulated draught of ``_conditions``."""
    smallest = 2000.0 * 0.10 * (1 + 0.15 * SPEEDS[0])
    return rng.uniform(0.15, 0.50) * smallest * rng.choice([-1.0, 1.0])


# name: (truth of two sizes, effect in the verdict, or the lack of fit's term, least of 10)
CASES = {
    # a 15-50 % bias and speed trends of opposite sign in the two soils
    "bias_and_opposite_speed_trends": (
        lambda a, b: lambda w, v, m: a + (b if m == WET else -b) * (v - 0.5) / 1.5,
        "speed_x_moisture", "speed x moisture", 9),
    # a speed trend in the wet soil only: half of it is the interaction, half a speed trend
    "speed_trend_in_the_wet_soil": (
        lambda a, b: lambda w, v, m: (b if m == WET else 0.0) * (v - 0.5) / 1.5,
        "speed_x_moisture", "speed x moisture", 9),
    # the medium sweep alone is off
    "medium_sweep_only": (lambda a, b: lambda w, v, m: b * (w == 0.23), "tool=medium",
                          "tool=medium", 9),
}


def _named(verdict, effect, term):
    lof = verdict["lack_of_fit"]
    return effect in verdict["effect"] or (lof["detected"] and term in lof["where"])


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_kinds_of_error_are_named(case):
    make, effect, term, least = CASES[case]
    rng = np.random.default_rng(sorted(CASES).index(case) + 60)
    named = 0
    for trial in range(10):
        v = diagnose(_conditions(SPEEDS, rng, make(_size(rng), _size(rng))), n_boot=199,
                     seed=trial).verdict
        named += _named(v, effect, term)
    assert named >= least


def test_an_additive_offset_is_named_with_its_force():
    rng = np.random.default_rng(70)
    named, covered = 0, 0
    for trial in range(10):
        force = _offset(rng)
        data = _conditions(SPEEDS, rng, lambda w, v, m: 0.0)
        data["measured_N"] -= force  # M = S - F: shank drag or a zero drift of the load cell
        v = diagnose(data, n_boot=199, seed=trial).verdict
        if v["effect"] == ["offset"]:
            named += 1
            lo, hi = v["offset_N"][1]
            covered += lo <= force <= hi
    # at 15-50 % of the smallest draught (35-115 N) the misses are the smallest offsets, which
    # read as a uniform bias (the closing note has the rates)
    assert named >= 7 and covered >= named - 1


def test_an_offset_is_not_blamed_on_particle_size():
    data = _conditions(SPEEDS, np.random.default_rng(71), lambda w, v, m: 0.0)
    data["measured_N"] -= 50.0
    d = diagnose(data, n_boot=199)
    assert d.verdict["effect"] == ["offset"] and d.verdict["mechanisms"] == ["tool_adhesion"]
    text = explain(d)
    lo, hi = d.verdict["offset_N"][1]
    assert "the same force at every condition" in text and lo <= 50.0 <= hi
    assert "candidate mechanism: tool_adhesion" in text


def test_three_tools_and_one_tool_level_make_a_group_of_the_other_tool_shapes():
    """With a tool's level kept, the width trend and the other tools' levels add the same
    span: a second tool shape is reported as one group, never picked by order."""
    rng = np.random.default_rng(72)
    truth = lambda w, v, m: 0.3 * (w == 0.23) + 0.3 * (w - 0.1) / 0.2  # noqa: E731
    v = diagnose(_conditions(SPEEDS, rng, truth), n_boot=199).verdict
    every = {"width", "tool=small", "tool=medium", "tool=large"}
    first, second = [e for e in v["effect"] if e != "scale"]
    assert {first, second} <= every
    group = next(g for g in v["ambiguous"] if g[0] == second)
    assert set(group) == every - {first}
    assert all(e in v["cause"] for e in group)


def test_a_width_trend_beside_an_offset_is_diagnosed():
    """The forward steps took two shapes without the intercept and a better set replaced
    them: the intercept check has nothing to check there (this crashed once). The set is the
    width trend alone (with its intercept), not the width + offset of the truth: on these
    conditions 1/S is nearly a mix of the intercept, the width trend and the soils' contrast,
    so the offset adds too little beside the intercept to pay for itself; the measured case
    for the closing note."""
    data = _conditions(SPEEDS, np.random.default_rng(1), lambda w, v, m: 0.2 * (w - 0.1) / 0.2)
    data["measured_N"] -= 60.0
    v = diagnose(data).verdict
    assert v["replaced"] == dict(forward=["width", "offset"], best=["width"])
    assert v["effect"] == ["width"] and v["estimate"][0] < 0  # M grows with the width


@pytest.mark.parametrize("case", ["speed_trend_in_the_wet_soil", "outlier", "offset"])
def test_fifteen_percent_is_named_when_the_scatter_allows_it(case):
    """The smallest size of the range, 15 %, with a replicate scatter of 4 % (n = 5): at 8 %
    the best possible test of one bad condition among 18 (z about 3.9 against a Bonferroni
    bound of 3.2 with known variances) already has only about 75 % power, so the shortfall
    there is the data's, not the detector's (the closing note has the rates at both)."""
    rng = np.random.default_rng(["speed_trend_in_the_wet_soil", "outlier", "offset"].index(case))
    named = 0
    for trial in range(10):
        sign = rng.choice([-1.0, 1.0])
        truth = (lambda w, v, m: sign * np.log(1.15) * (m == WET) * (v - 0.5) / 1.5) \
            if case == "speed_trend_in_the_wet_soil" else (lambda w, v, m: 0.0)
        data = _conditions(SPEEDS, rng, truth, cv=0.04)
        if case == "outlier":
            bad = int(rng.integers(len(data)))
            data.loc[bad, ["measured_N", "measured_std_N"]] *= 1 + 0.15 * sign
        if case == "offset":
            data["measured_N"] -= sign * 0.15 * 2000.0 * 0.10 * (1 + 0.15 * SPEEDS[0])
        v = diagnose(data, n_boot=199, seed=trial).verdict
        if case == "outlier":
            named += [(o["tool"], o["speed_m_s"]) for o in v["outliers"]] == [
                (data.tool[bad], data.speed_m_s[bad])] and v["outliers"][0]["model"] == \
                data.model[bad]
        else:
            named += _named(v, *dict(speed_trend_in_the_wet_soil=("speed_x_moisture",
                                                                  "speed x moisture"),
                                     offset=("offset", "offset"))[case])
    assert named >= 9
